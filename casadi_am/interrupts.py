"""Stopping a command cleanly on Ctrl-C (SIGINT) and SIGTERM.

Both end up as a :class:`KeyboardInterrupt` in the main thread (SIGTERM as its subclass
:class:`Terminated`, by :func:`sigterm_raises`), so that one ``except``/``finally`` path
cancels queued runs, stops worker processes and removes half-written output, whatever the
signal. The command line then prints one line and exits ``128 + signal`` (130, 143).
Pool workers ignore SIGINT (:func:`ignore_interrupts`): a terminal's Ctrl-C reaches the
whole process group, and the main process, not each worker, decides what stops.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

_STOP = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM (or another terminating signal) received by the main process.

    Attributes:
        signum: the signal's number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def exit_code(exc: KeyboardInterrupt) -> int:
    """The shell's exit code for a command stopped by ``exc``: ``128 + signal``."""
    return 128 + (exc.signum if isinstance(exc, Terminated) else int(signal.SIGINT))


def signal_name(exc: KeyboardInterrupt) -> str:
    """``SIGINT`` or the name of the terminating signal."""
    return signal.Signals(exc.signum).name if isinstance(exc, Terminated) else "SIGINT"


def _raise_terminated(signum: int, _frame: FrameType | None) -> None:
    raise Terminated(signum)


@contextmanager
def sigterm_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` and SIGINT
    :class:`KeyboardInterrupt` in the main thread, even where SIGINT was ignored when the
    process started (a command run in the background by a script: ``kill -INT`` then still
    stops it). Elsewhere, where no handler can be installed, nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {
        signal.SIGTERM: signal.signal(signal.SIGTERM, _raise_terminated),
        signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
    }
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back for the block (a few renames that must happen together);
    one that arrives meanwhile is delivered when it ends."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def ignore_interrupts() -> None:
    """A pool worker's initializer: SIGINT ignored, SIGTERM back to its default (the process
    ends), so that only the main process reacts to Ctrl-C and can stop its workers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


__all__ = [
    "Terminated",
    "exit_code",
    "ignore_interrupts",
    "signal_name",
    "signals_deferred",
    "sigterm_raises",
]
