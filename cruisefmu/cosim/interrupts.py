"""SIGINT and SIGTERM during a run: deferred to the master's next safe point.

An FMU whose model runs in this interpreter (a pythonfmu slave under cruisefmu's
runtime) would catch the ``KeyboardInterrupt`` that Python's default SIGINT handler
raises inside its ``fmi2DoStep`` or ``fmi2GetReal`` and report an FMU error. So while a
master has FMUs loaded (a ``Handler`` held), this module's handler takes both signals;
inside a ``section()`` (an FMU call, a step, the end of a run) it only records the
signal, and the master stops at its next check (between communication steps, between
initialization calls: ``check()``) with status ``interrupted``. When the outermost
section ends with a signal recorded, and outside sections at once, the signal goes to
the handler that was there before: Python's own SIGINT handler and ``raise_interrupted``
raise ``Interrupted`` (a ``KeyboardInterrupt``), the default action (SIGTERM's) ends
the process, another handler is called (docs/decisions.md).

Only the main thread takes signals; elsewhere these functions do nothing. A signal
that was ignored (``SIG_IGN``, e.g. SIGINT of a background job) stays ignored.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_MAIN = threading.main_thread().ident


class Interrupted(KeyboardInterrupt):
    """Work stopped by SIGINT or SIGTERM. ``signum``; ``result``, the run's samples so
    far (a ``Result``) when one was being made; ``where``, the results file, if any;
    ``detail``, what was kept, in words (a sweep's finished runs).
    A ``KeyboardInterrupt``, so code written for Ctrl-C handles it."""

    def __init__(self, signum: int = signal.SIGINT, result=None, where=None, detail: str = ""):
        super().__init__(signum)
        self.signum, self.result, self.where, self.detail = signum, result, where, detail

    @property
    def exit_status(self) -> int:
        """128 + the signal number, as a shell reports a process ended by it."""
        return 128 + int(self.signum)

    def __str__(self) -> str:
        text = f"interrupted by {signal.Signals(self.signum).name}"
        state = getattr(self.result, "state", None)
        if state is not None:
            text += f" at t={state.time_s:g} s ({len(self.result.time_s)} samples kept"
            text += f" in {self.where})" if self.where else ")"
        return text + (f"; {self.detail}" if self.detail else "")


RESEND_S = 0.01  # how often a signal put off during an import is sent again
_deferred: list = []  # the signal raise_interrupted put off, while an import runs


def _importing(frame) -> bool:
    """An import is under way in the frame's stack (importlib's frames are in it)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def raise_interrupted(signum, frame):
    """A signal handler raising ``Interrupted(signum)`` (the command line installs it for
    both signals, so SIGTERM ends a command as Ctrl-C does, with exit status 143).

    Not inside an import: a C extension that imports (numpy's own initialization) turns
    the exception into an ImportError with a traceback, and a ``try: import ... except
    ImportError`` loses it. There the signal is put off and sent again to the main thread
    every ``RESEND_S`` until the import has ended, and then raised."""
    if frame is not None and _importing(frame):
        if not _deferred:
            _deferred.append(signum)
            timer = threading.Timer(RESEND_S, _resend, (signum,))
            timer.daemon = True
            timer.start()
        return
    _deferred.clear()
    _state.raised = signum
    raise Interrupted(signum)


def _resend(signum: int) -> None:
    """The put-off signal, again, while a handler of this module still takes it."""
    if _deferred and signal.getsignal(signum) in (raise_interrupted, _handler):
        _deferred.clear()
        assert _MAIN is not None  # the main thread has run since before this module's import
        signal.pthread_kill(_MAIN, signum)


class _State:
    installs = 0  # open masters (and sections) that need the handler
    previous: dict = {}  # signum -> handler before ours
    depth = 0  # nesting of sections
    pending: int | None = None  # signum recorded inside a section
    section: Section | None = None  # the outermost open section
    raised: int | None = None  # signum raise_interrupted raised (check() raises it again, in case
    # some code swallowed it: a library's ``except BaseException``)


_state = _State()


def _in_main() -> bool:
    return threading.get_ident() == _MAIN


def _handler(signum, frame):
    if _state.depth:
        if _state.pending is None:
            _state.pending = signum
        return
    _deliver(signum, None, frame)


def _deliver(signum: int, section, frame=None) -> None:
    previous = _state.previous.get(signum, signal.SIG_DFL)
    if previous is raise_interrupted and section is None:
        raise_interrupted(signum, frame)  # raises, or puts it off while an import runs
        return
    if previous in (signal.default_int_handler, raise_interrupted):
        raise Interrupted(
            signum, getattr(section, "result", None), getattr(section, "where", None)
        ) from None
    if previous == signal.SIG_DFL:  # the default action, now: the process ends
        signal.signal(signum, signal.SIG_DFL)
        signal.raise_signal(signum)
        signal.signal(signum, _handler)  # only if the signal is blocked and did not end it
    elif callable(previous):
        previous(signum, None)


def _install() -> None:
    if not _in_main():
        return
    if _state.installs == 0:
        _state.previous = {}
        for signum in SIGNALS:
            current = signal.getsignal(signum)
            if current in (signal.SIG_IGN, None) or current is _handler:
                continue
            _state.previous[signum] = current
            signal.signal(signum, _handler)
    _state.installs += 1


def _uninstall() -> None:
    if not _in_main() or _state.installs == 0:
        return
    _state.installs -= 1
    if _state.installs == 0:
        for signum, previous in _state.previous.items():
            if signal.getsignal(signum) is _handler:
                signal.signal(signum, previous)
        _state.previous = {}


class Handler:
    """While held, SIGINT and SIGTERM go to this module's handler.
    ``acquire`` and ``release`` pair up; the previous handlers come back at the last
    release."""

    def __init__(self):
        self.held = False

    def acquire(self) -> None:
        if not self.held:
            _install()
            self.held = _in_main()

    def release(self) -> None:
        if self.held:
            self.held = False
            _uninstall()


class Section:
    """A span in which a signal is only recorded; ``result`` and ``where`` go with the
    ``Interrupted`` raised when the outermost section ends with one recorded."""

    result = None
    where = None


@contextmanager
def section():
    """Record SIGINT/SIGTERM instead of acting on them until the block ends; then (the
    outermost block) act on a recorded one, as the previous handler would have."""
    if not _in_main():
        yield Section()
        return
    _install()
    outer = _state.depth == 0
    if outer:
        _state.section = Section()
        _state.pending = None
    current = _state.section
    _state.depth += 1
    try:
        yield current
    finally:
        _state.depth -= 1
        signum = _state.pending if outer else None
        if outer:
            _state.pending = None
            _state.section = None
        try:
            if signum is not None:
                _deliver(signum, current)
        finally:
            _uninstall()


def pending() -> int | None:
    """The signal recorded in the current section, or None (always in another thread)."""
    return _state.pending if _state.pending is None or _in_main() else None


def check() -> None:
    """Raise ``Interrupted`` when a signal was recorded in the current section (the
    master calls this between steps and between initialization calls), or when
    ``raise_interrupted`` raised one that did not end the command (some code swallowed
    it). The signal stays recorded: the outermost section acts on it too. Another
    thread's master runs on."""
    signum = _state.pending if _state.pending is not None else _state.raised
    if signum is not None and _in_main():
        raise Interrupted(signum)


def raised() -> int | None:
    """The signal ``raise_interrupted`` raised since ``forget``, or None."""
    return _state.raised


def forget() -> None:
    """No signal raised or put off any more (the command line, at the start and the end of
    each command)."""
    _state.raised = None
    _deferred.clear()
