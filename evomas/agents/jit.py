"""``njit`` for the rule cores, or the functions themselves in a process that runs them interpreted.

numba's own switch ``NUMBA_DISABLE_JIT=1`` makes ``njit`` return the Python function, but the
import of numba alone costs a process a noticeable share of its start-up. A joint process sets the switch
(:mod:`evomas.agents.humanoid.joint_process`) and runs its waves interpreted, at a batch of one; with it set, this
module does not import numba at all, so 22 joint processes on two cores start as fast as
they did before the cores were compiled.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

COMPILED = os.environ.get("NUMBA_DISABLE_JIT") != "1"  # whether ``njit`` compiles in this process

if not COMPILED:
    def njit(*args: Any, **_options: Any) -> Any:
        """The function itself, used as ``@njit`` or ``@njit(...)``."""
        if len(args) == 1 and callable(args[0]):
            return args[0]

        def keep(function: Callable) -> Callable:
            return function

        return keep
else:
    from numba import njit  # noqa: F401  (re-exported)


def compiled_entry(function: Callable, *args: Any) -> Callable:
    """``function``'s compiled code for arguments of exactly the types of ``args`` (loaded from
    numba's cache, or compiled), to be called only with arguments of those types: it skips
    numba's dispatch, which types every argument of every call: for the joint's waves (50 arrays
    in named tuples) that typing cost several times the call itself, and more in a process woken
    from idle. The function itself in a process that compiles nothing."""
    if not COMPILED:
        return function
    from numba import typeof

    return function.compile(tuple(typeof(a) for a in args))
