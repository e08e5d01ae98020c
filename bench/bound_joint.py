"""The humanoid's wave with the joint rule and the strict decoder removed: the bound of what the
22 joint processes can give on this machine (``bench/bench_humanoid.py --bound``).

A :class:`BoundJoint` waits for exactly what a joint waits for (its encoder, its children's
``up``, its parent's ``down``) and sends exactly the messages a joint sends, the same types and
sizes, filled with zeros; it computes nothing and reads an incoming message with a bare msgpack
unpack.
"""

from __future__ import annotations

import os
from typing import NoReturn


def main() -> NoReturn:
    os.environ.setdefault("NUMBA_DISABLE_JIT", "1")  # before numba is first imported: the bound computes nothing
    from bound_joint_actor import BoundJoint

    from evomas.bus.actor import run_actor
    from evomas.bus.session import parse_context

    run_actor(BoundJoint, parse_context())


if __name__ == "__main__":
    main()
