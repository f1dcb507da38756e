"""User-facing errors: each one becomes a one-line message and exit status 2."""


class UserError(Exception):
    """Bad input from the user (file, key, variable or value); message is one line."""
