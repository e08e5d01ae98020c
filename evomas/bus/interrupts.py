"""Ctrl-C and SIGTERM that a process cannot lose.

A Python signal handler runs in the main thread between two bytecodes of whatever runs there,
a finaliser (``__del__``, a weakref callback) included; an exception raised there is printed as
"Exception ignored" and dropped. Loading or compiling numba code runs thousands of finalisers,
so a ``KeyboardInterrupt`` raised by the handler alone was, once in a while, lost: the command
went on as if nothing had been asked. :func:`install` makes the handler also note the signal;
:func:`check`, called wherever a command makes progress (before it starts a process, while it
waits), raises it again if it was lost, so the command stops within one of its waits.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

_received: list[int] = []
_held = [0]  # how deep in :func:`held` blocks the process is


def _interrupted(signum: int, frame: object) -> None:
    _received.append(signum)
    if not _held[0]:
        raise KeyboardInterrupt


@contextlib.contextmanager
def held() -> Iterator[None]:
    """A block that SIGINT and SIGTERM do not cut short, only note: the cleanup after a first
    one (a second Ctrl-C there would leave half the run's processes going)."""
    _held[0] += 1
    try:
        yield
    finally:
        _held[0] -= 1


def _noted(signum: int, frame: object) -> None:
    _received.append(signum)


def defer() -> None:
    """SIGINT and SIGTERM are noted only, for :func:`check` to raise once the command can
    clean up after itself (while it imports, there is nothing yet to clean up)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _noted)


def install() -> None:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt`` in the main thread, and are noted."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _interrupted)


def received() -> bool:
    """Whether SIGINT or SIGTERM came since :func:`install`."""
    return bool(_received)


def delivered() -> None:
    """The interrupts noted so far reached the caller (a call from Python re-raised its
    ``KeyboardInterrupt``): forget them, so that no later :func:`check` raises them again."""
    _received.clear()


def check() -> None:
    """``KeyboardInterrupt`` if SIGINT or SIGTERM came (raised again if its first was lost)."""
    if _received:
        raise KeyboardInterrupt
