"""The humanoid world's physics and measures, pure and batched (B bodies, A = 22 agents).

The world integrates the agents' speed commands over one time step (default 5 ms, HRP-2's
control period), clamps to the limits and holds still every joint that is *held*: its
agent is dead or its actuator is marked failed. It alone measures the body with its own
model (:mod:`world.humanoid`): the hand, the centre of mass and its margin inside the
footprint, the right sole's drift and the kinetic energy of eq. 7.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.joint_rule import edge_distance
from agents.joint_tree import JointTree
from world import humanoid as hm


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
    ``joints (B, 30, 3)`` every joint's position."""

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
