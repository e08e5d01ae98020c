"""The humanoid's wave with the joint rule and the strict decoder removed: the bound of what the
22 joint processes can give on this machine (``bench/bench_humanoid.py --bound``).

A :class:`BoundJoint` waits for exactly what a joint waits for (its encoder, its children's
``up``, its parent's ``down``) and sends exactly the messages a joint sends, the same types and
sizes, filled with zeros; it computes nothing and reads an incoming message with a bare msgpack
unpack.
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__":  # a joint process of its own, as agents/joint_actor.py
    os.environ.setdefault("NUMBA_DISABLE_JIT", "1")

import msgpack  # noqa: E402
import numpy as np  # noqa: E402

from agents.joint_actor import JointActor, _Tick  # noqa: E402
from bus.actor import DATA, run_actor  # noqa: E402
from bus.codec import Message  # noqa: E402
from bus.session import parse_context  # noqa: E402

_MATRIX, _POINT, _VECTOR = np.zeros((4, 4)), np.zeros(3), np.zeros(4)


class BoundJoint(JointActor):
    """A joint agent's waits and sends, with no computation in between."""

    def _handle(self, kind: int, key: str, value, arrived: int = 0) -> None:
        if kind != DATA or key == self.keys.control(self.name):
            return super()._handle(kind, key, value, arrived)
        raw = msgpack.unpackb(value)
        self._dispatch(key, Message(raw["type"], raw["run"], raw["tick"], raw["body"]))

    def _on_wave(self, key: str, msg: Message) -> None:
        """A neighbour's up or down is filed for its tick as a mere presence (the joint's own
        ``_on_wave`` reads the arrays, which a bare unpack leaves as the codec's raw bytes)."""
        if msg.tick <= self.done:
            return
        st = self.ticks.setdefault(msg.tick, _Tick())
        self._file(st, (msg.type, self.tree.nodes.index(msg.body["node"])), True)
        self._advance(msg.tick)

    def _try_up(self, k: int, tick: int, st: _Tick) -> bool:
        if any(c not in st.ups for c in self.tree.children(k)) or (self.parent[k] < 0 and st.target is None):
            return False
        st.mine[k], st.ups[k] = True, True
        if self.parent[k] >= 0:
            self.publish(self.wave_keys["joint_up", k], "joint_up", tick, node=self.tree.nodes[k], moment=_VECTOR,
                         hand=_VECTOR, local=_MATRIX)
        else:
            st.glob = True
        return True

    def _try_down(self, k: int, tick: int, st: _Tick) -> bool:
        p = self.parent[k]
        if (st.glob is None) if p < 0 else (p not in st.downs):
            return False
        st.downs[k] = True
        if self.tree.children(k):
            self.publish(self.wave_keys["joint_down", k], "joint_down", tick, node=self.tree.nodes[k], frame=_MATRIX,
                         local=_MATRIX, target=_POINT, hand=_POINT, com=_POINT, gamma=0.0, reached=False)
        st.grads[k] = True
        return True

    def _act(self, tick: int, st: _Tick) -> None:
        self.publish(self.keys.act(self.name), "joint_act", tick, dq=0.0)
        self.done = tick
        self.ticks = {t: s for t, s in self.ticks.items() if t > tick}


if __name__ == "__main__":
    sys.exit(run_actor(BoundJoint, parse_context()))
