"""``njit`` for the rule cores, or the functions themselves in a process that runs them interpreted.

numba's own switch ``NUMBA_DISABLE_JIT=1`` makes ``njit`` return the Python function, but the
import of numba alone costs a process 0.2-0.3 s of CPU. A joint process sets the switch
(:mod:`agents.joint_actor`) and runs the node steps at a batch of one; with it set, this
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
