"""A joint agent's process: decides, before numba is first imported, whether it compiles.

A joint plays its waves from the message bytes, compiled (:mod:`evomas.agents.humanoid.joint_wave`), only when
asked to (``JointSettings.compiled``, ``--compiled-joints``), under the lockstep clock without link
faults; any other joint runs the same waves interpreted (``NUMBA_DISABLE_JIT``: such a process
does not load numba, and 22 of them on two cores start several times faster:
docs/design/performance.md).
"""

from __future__ import annotations

import json
import os
import sys
from typing import NoReturn

from evomas.agents.humanoid.joint_mode import takes_compiled_path

# What main() imports, for the warm parent to import ahead (a forked joint has numba loaded either
# way: the choice below matters for a fresh process's start, not for its results).
WARM_IMPORTS = ("evomas.agents.humanoid.joint_actor",)


def main(argv: list[str]) -> NoReturn:
    params = json.loads(argv[argv.index("--params") + 1]) if "--params" in argv else {}
    os.environ.setdefault("NUMBA_DISABLE_JIT", "0" if takes_compiled_path(params) else "1")
    from evomas.agents.humanoid.joint_actor import JointActor  # only now: its imports load numba, or not
    from evomas.bus.actor import run_actor
    from evomas.bus.session import parse_context

    run_actor(JointActor, parse_context())


if __name__ == "__main__":
    main(sys.argv)
