"""The bound joint of :mod:`bound_joint`: a joint agent's waits and sends, with no computation."""

from __future__ import annotations

from dataclasses import dataclass, field

import msgpack
import numpy as np

from evomas.agents.humanoid.joint_actor import JointActor
from evomas.agents.humanoid.joint_messages import ACT, DOWN, UP

_MATRIX, _POINT, _VECTOR = np.zeros((4, 4)), np.zeros(3), np.zeros(4)


@dataclass
class _Tick:
    """What a tick has brought: the encoder, the nodes whose up and down are in, the hosted
    nodes that sent their up and their down, the root's sums."""

    sensed: bool = False
    ups: set[int] = field(default_factory=set)
    downs: set[int] = field(default_factory=set)
    mine: set[int] = field(default_factory=set)
    graded: set[int] = field(default_factory=set)
    glob: bool = False


class BoundJoint(JointActor):
    """A joint agent's waits and sends, with no computation in between."""

    def __init__(self, ctx) -> None:
        super().__init__(ctx)
        self.ticks: dict[int, _Tick] = {}
        self.done = -1

    def on_raw(self, key: str, payload: bytes) -> bool:
        if key == self.keys.control(self.name):
            return False
        raw = msgpack.unpackb(payload)
        tick = raw["tick"]
        if tick > self.done:
            st = self.ticks.setdefault(tick, _Tick())
            if raw["type"] == "joint_sense":
                st.sensed = True
            else:
                (st.ups if raw["type"] == "joint_up" else st.downs).add(self.tree.nodes.index(raw["body"]["node"]))
            self._advance(tick, st)
        return True

    def _advance(self, tick: int, st: _Tick) -> None:
        progress = st.sensed
        while progress:
            progress = False
            for k in self.nodes:
                if k not in st.mine and all(c in st.ups for c in self.tree.children(k)):
                    progress = self._up(k, tick, st)
                elif k in st.mine and k not in st.graded and self._parent_in(k, st):
                    progress = self._down(k, tick, st)
        if st.sensed and len(st.graded) == len(self.nodes):
            self.publish(self.keys.act(self.name), tick, ACT(dq=0.0))
            self.done = tick
            self.ticks = {t: s for t, s in self.ticks.items() if t > tick}

    def _parent_in(self, k: int, st: _Tick) -> bool:
        return st.glob if self.parent[k] < 0 else self.parent[k] in st.downs

    def _up(self, k: int, tick: int, st: _Tick) -> bool:
        st.mine.add(k)
        st.ups.add(k)
        if self.parent[k] >= 0:
            self.publish(self.wave_keys["joint_up", k], tick, UP(node=self.tree.nodes[k], moment=_VECTOR,
                                                                 hand=_VECTOR, local=_MATRIX))
        else:
            st.glob = True
        return True

    def _down(self, k: int, tick: int, st: _Tick) -> bool:
        st.downs.add(k)
        st.graded.add(k)
        if self.tree.children(k):
            down = DOWN(node=self.tree.nodes[k], frame=_MATRIX, local=_MATRIX, target=_POINT, hand=_POINT, com=_POINT,
                        gamma=0.0, reached=False)
            self.publish(self.wave_keys["joint_down", k], tick, down)
        return True
