"""The robot's message path with its rule and its codec removed: the bound of what the actor
layer costs (``bench/bench_actors.py --bound``, ``bench/bench_swarm.py --bound``).

Each sensing message is answered at once with "forward" and no IR message, because the world
takes an action only for the tick it is at. Only the tick is read: the int that follows the
message's fixed head (the version, the run, the key "tick": as :func:`evomas.bus.codec.encode` writes
them); the answer is a ready-made ``robot_act`` message with that tick put in. The robot's own
compiled path (:mod:`evomas.agents.swarm.robot_wire`) reads and writes the same bytes with every check and
the rule besides, so this is what remains of a robot's tick without them. The module imports
no more than a robot process does, so that the bound's processes start as fast as the robots'.
"""

from __future__ import annotations

import msgspec
import numpy as np

from evomas.agents.swarm import robot_messages  # noqa: F401  (registers robot_act)
from evomas.agents.swarm.robot_messages import ACT
from evomas.bus.actor import Actor, run_actor
from evomas.bus.codec import encode
from evomas.bus.session import parse_context

INT_BYTES = {0xcc: 1, 0xcd: 2, 0xce: 4, 0xcf: 8}  # msgpack's unsigned ints after their first byte


def answer_parts(run: str) -> tuple[bytes, bytes, int]:
    """(the answer up to its tick, the answer after it, the length of a sensing's head) of run ``run``."""
    tick = 2**40  # a tick no run reaches, to find it in the bytes
    answer = encode(run, tick, ACT(action=0, out_kind=0, out_dst=-1, out_fitness=0.0, out_chrom=np.zeros(5, np.int64)))
    mark = msgspec.msgpack.encode(tick)
    at = answer.index(mark)
    return answer[:at], answer[at + len(mark):], at


def tick_at(payload: bytes, at: int) -> int:
    """The msgpack unsigned int at ``at``."""
    first = payload[at]
    if first < 0x80:
        return first
    n = INT_BYTES[first]
    return int.from_bytes(payload[at + 1:at + 1 + n], "big")


class BoundRobot(Actor):
    """A robot that answers every sensing message with "forward" and computes nothing."""

    inline = True  # as the robot

    async def on_start(self) -> None:
        self.sense_key, self.act_key = self.keys.sense(self.name), self.keys.act(self.name)
        self.before, self.after, self.at = answer_parts(self.ctx.run)  # a sensing's head is as long as an act's
        self.subscribe(self.sense_key)

    def on_raw(self, key: str, payload: bytes) -> bool:
        if key != self.sense_key:
            return False
        self.send_raw(self.act_key, self.before + msgspec.msgpack.encode(tick_at(payload, self.at)) + self.after)
        return True


if __name__ == "__main__":
    run_actor(BoundRobot, parse_context())
