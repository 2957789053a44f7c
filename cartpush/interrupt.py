"""Ctrl-C that survives the C++ solvers. CasADi catches a KeyboardInterrupt raised during a
solve (it stops the solver and may or may not leave the exception set), so the command line
installs a SIGINT handler that also records the request, and the solver call raises it again
once it is back in Python."""

from __future__ import annotations

import signal

_requested = False


def _handler(signum, frame):
    global _requested
    _requested = True
    raise KeyboardInterrupt


def install() -> None:
    """Use the recording handler for SIGINT (main thread only)."""
    global _requested
    _requested = False
    signal.signal(signal.SIGINT, _handler)


def check() -> None:
    """Raises KeyboardInterrupt if Ctrl-C was pressed since install()."""
    if _requested:
        raise KeyboardInterrupt
