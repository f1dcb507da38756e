"""User-facing errors: each one becomes a one-line message and exit status 2."""


class UserError(Exception):
    """Bad input from the user (file, key, variable or value); message is one line.

    A file name, key or value quoted in the message may hold a newline or another
    control character; such characters are shown escaped (``\\n``), so the message
    stays one line whatever the input."""

    def __init__(self, message: str = ""):
        super().__init__("".join(c if c.isprintable() else repr(c)[1:-1] for c in str(message)))
