"""Ctrl-C that survives the C++ solvers. An interrupt raised inside a CasADi solve is caught
by CasADi (it stops the solver, prints a warning, and may or may not leave the exception set),
so the command line installs a SIGINT handler that, while native code runs (``native()``),
only records the request; the solver call raises it once it is back in Python. Elsewhere the
handler raises KeyboardInterrupt at once, as Python's own does."""

from __future__ import annotations

import contextlib
import signal

_requested = False
_in_native = 0


def _handler(signum, frame):
    global _requested
    _requested = True
    if not _in_native:
        raise KeyboardInterrupt


def install() -> None:
    """Use the recording handler for SIGINT (main thread only)."""
    global _requested
    _requested = False
    signal.signal(signal.SIGINT, _handler)


@contextlib.contextmanager
def native():
    """Around a call into native code that must not see a KeyboardInterrupt; raises it after."""
    global _in_native
    _in_native += 1
    try:
        yield
    finally:
        _in_native -= 1
    check()


def check() -> None:
    """Raises KeyboardInterrupt if Ctrl-C was pressed since install()."""
    if _requested:
        raise KeyboardInterrupt
