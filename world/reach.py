"""The humanoid world's physics and measures, pure and batched (B bodies, A = 22 agents).

The world integrates the agents' speed commands over one time step (default 5 ms, HRP-2's
control period), clamps to the limits and holds still every joint that is *held*: its
agent is dead or its actuator is marked failed. It alone measures the body with its own
model (:mod:`agents.body`): the hand, the centre of mass and its margin inside the
footprint, the right sole's drift and the kinetic energy of eq. 7.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents import body as hm
from agents.geometry import edge_distance
from agents.joint_tree import JointTree


def integrate(tree: JointTree, q: np.ndarray, dq: np.ndarray, dt: float, held: np.ndarray) -> np.ndarray:
    """(B, A) angles after one step of ``dt`` s at speeds ``dq (B, A)`` rad/s, clamped to the
    limits; where ``held (B, A)`` is true the joint keeps its angle (braked)."""
    moved = np.clip(q + dt * dq, tree.lower, tree.upper)
    return np.where(held, q, moved)


@dataclass(frozen=True)
class Measures:
    """One instant of B bodies (left-sole frame, m): ``hand``, ``com``, ``right_sole (B, 3)``,
    ``margin (B,)`` the COM projection's signed distance to the footprint's closest edge
    (negative: outside, falling), ``coms (B, 31, 3)`` every link's centre of mass,
    ``joints (B, J, 3)`` every joint's position (for drawing)."""

    hand: np.ndarray
    com: np.ndarray
    right_sole: np.ndarray
    margin: np.ndarray
    coms: np.ndarray
    joints: np.ndarray


def measure(body: hm.Body, tree: JointTree, q: np.ndarray) -> Measures:
    """The world's view of the agents' angles ``q (B, A)``."""
    points = hm.link_points(body, hm.full_posture(body, q))
    masses = hm.link_masses(body)
    com = (points["coms"] * masses[:, None]).sum(axis=1) / masses.sum()
    return Measures(points["hand"], com, points["right_sole"], edge_distance(tree.footprint, com[:, :2]),
                    points["coms"], points["joints"])


def kinetic_energy(body: hm.Body, before: Measures, after: Measures, dt: float) -> np.ndarray:
    """(B,) J: one term of eq. 7, ``sum_i 1/2 m_i v_i^2`` with each link's COM speed over the step."""
    v2 = (((after.coms - before.coms) / dt) ** 2).sum(axis=2)
    return 0.5 * (v2 * hm.link_masses(body)).sum(axis=1)


@dataclass(frozen=True)
class TargetPath:
    """Where the target is at each tick (m, root frame). ``fixed``: at ``start``. ``line``: from
    ``start`` to ``end`` and back, one round trip per ``period`` ticks. ``circle``: around
    ``centre`` with ``radius`` in the vertical y-z plane, one turn per ``period`` ticks,
    starting at the top."""

    kind: str = "fixed"
    start: tuple[float, float, float] = (0.35, 0.25, 0.9)
    end: tuple[float, float, float] = (0.35, 0.25, 0.9)
    centre: tuple[float, float, float] = (0.35, 0.25, 0.9)
    radius: float = 0.1
    period: int = 800

    def at(self, tick: int) -> np.ndarray:
        """(3,) the target at ``tick``."""
        phase = (tick % self.period) / self.period
        if self.kind == "line":
            s = 1.0 - abs(1.0 - 2.0 * phase)
            return (1 - s) * np.asarray(self.start, float) + s * np.asarray(self.end, float)
        if self.kind == "circle":
            angle = 2 * np.pi * phase
            return np.asarray(self.centre, float) + self.radius * np.array([0.0, np.sin(angle), np.cos(angle)])
        return np.asarray(self.start, float)


def planar_measure(lengths: np.ndarray, q: np.ndarray) -> Measures:
    """The 3R planar arm (chapter figure 9) as the world sees it: joints and hand in its plane."""
    cum = np.cumsum(q, axis=1)
    steps = np.stack([np.cos(cum), np.sin(cum), np.zeros(cum.shape)], axis=2) * np.asarray(lengths)[None, :, None]
    points = np.concatenate([np.zeros((len(q), 1, 3)), np.cumsum(steps, axis=1)], axis=1)
    zero = np.zeros((len(q), 3))
    return Measures(points[:, -1], zero, zero, np.full(len(q), np.inf), np.zeros((len(q), 0, 3)), points[:, :-1])
