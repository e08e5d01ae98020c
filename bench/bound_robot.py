"""The robot's message path with its rule and the strict codec removed: the bound of what the
actor layer costs (``bench/bench_actors.py --bound``, ``bench/bench_swarm.py --bound``).

Each sensing message is answered at once with "forward" and no IR message. Only its tick is
read (a bare msgpack unpack) and the answer encoded, because the world takes an action only for
the tick it is at. The module imports no more than a robot process does, so that the bound's
processes start as fast as the robots'.
"""

from __future__ import annotations

import sys

import msgpack
import numpy as np

from agents import messages  # noqa: F401  (registers robot_act)
from bus.actor import DATA, Actor, run_actor
from bus.session import parse_context

CHROM = np.zeros(5, np.int64)


class BoundRobot(Actor):
    """A robot that answers every sensing message with "forward" and computes nothing."""

    inline = True  # as the robot

    async def on_start(self) -> None:
        self.sense_key, self.act_key = self.keys.sense(self.name), self.keys.act(self.name)
        self.subscribe(self.sense_key)

    def _handle(self, kind: int, key: str, value, arrived: int = 0) -> None:
        if kind != DATA or key != self.sense_key:
            return super()._handle(kind, key, value, arrived)
        self.publish(self.act_key, "robot_act", msgpack.unpackb(value)["tick"], action=0, out_kind=0, out_dst=-1,
                     out_fitness=0.0, out_chrom=CHROM)


if __name__ == "__main__":
    sys.exit(run_actor(BoundRobot, parse_context()))
