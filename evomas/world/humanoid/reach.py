"""The humanoid world's physics and measures, pure and batched (B bodies, A = 22 agents).

The world integrates the agents' speed commands over one time step (default 5 ms, HRP-2's
control period), clamps to the limits and holds still every joint that is *held*: its
agent is dead or its actuator is marked failed. It alone measures the body with its own
model (:mod:`evomas.agents.humanoid.body`): the hand, the centre of mass and its margin inside the
footprint, the right sole's drift and the kinetic energy of eq. 7.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evomas.agents.humanoid import body as hm
from evomas.agents.humanoid.body_core import kinetic_rows, measure_rows
from evomas.agents.humanoid.joint_tree import JointTree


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


def measure(body: hm.Body, tree: JointTree, q: np.ndarray, joints: bool = True) -> Measures:
    """The world's view of the agents' angles ``q (B, A)``; without ``joints`` (the batch
    kernel) the joints' positions, which only drawing reads, are left out (``(B, 0, 3)``)."""
    b, n = len(q), len(body.names) + 1
    hand, com, right_sole, margin = np.empty((b, 3)), np.empty((b, 3)), np.empty((b, 3)), np.empty(b)
    coms, points = np.empty((b, n, 3)), np.empty((b, n if joints else 0, 3))
    measure_rows(body.core, tree.footprint, np.ascontiguousarray(q, float),
                 (hand, com, right_sole, margin, coms, points))
    return Measures(hand, com, right_sole, margin, coms, points)


def kinetic_energy(body: hm.Body, before: Measures, after: Measures, dt: float) -> np.ndarray:
    """(B,) J: one term of eq. 7, ``sum_i 1/2 m_i v_i^2`` with each link's COM speed over the step."""
    energy = np.empty(len(before.coms))
    kinetic_rows(body.core.masses, before.coms, after.coms, dt, energy)
    return energy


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


@dataclass(frozen=True)
class Totals:
    """What a reach has measured so far, per body (B,), after ``steps`` cycles: ``reached_at``
    the first cycle count after which the hand was within the threshold (-1: not yet),
    ``distance`` the hand's distance to the target of the last cycle (m), ``path`` the hand's
    path (m), ``energy`` eq. 7 summed over the cycles (J), ``margin`` the smallest COM margin
    (m, < 0: fell), ``drift`` the right sole's largest displacement from ``start_sole`` (m),
    ``tracking`` the summed hand-target distance after each cycle (m; :attr:`tracking_error`
    is its mean), ``excursion`` the COM projection's largest distance from the footprint's
    centre (m). The world process and the batch kernel both keep one (one implementation)."""

    reached_at: np.ndarray
    distance: np.ndarray
    path: np.ndarray
    energy: np.ndarray
    margin: np.ndarray
    drift: np.ndarray
    tracking: np.ndarray
    excursion: np.ndarray
    start_sole: np.ndarray
    steps: int = 0

    @classmethod
    def start(cls, tree: JointTree, m: Measures, target: np.ndarray) -> Totals:
        """Nothing measured yet but the start posture ``m`` aiming at ``target (B, 3)``."""
        zeros = np.zeros(len(m.hand))
        return cls(np.full(len(m.hand), -1), np.linalg.norm(m.hand - target, axis=-1), zeros, zeros, m.margin.copy(),
                   zeros, zeros, _excursion(tree, m), m.right_sole.copy())

    @property
    def tracking_error(self) -> np.ndarray:
        """(B,) m: the mean hand-target distance over the cycles."""
        return self.tracking / max(self.steps, 1)


def _excursion(tree: JointTree, m: Measures) -> np.ndarray:
    return np.linalg.norm(m.com[:, :2] - tree.footprint_centre, axis=1)


def accumulate(t: Totals, tree: JointTree, before: Measures, after: Measures, target: np.ndarray, energy: np.ndarray,
               threshold: float) -> Totals:
    """``t`` after one more cycle from ``before`` to ``after`` that aimed at ``target (B, 3)``
    and cost ``energy (B,)`` J (:func:`kinetic_energy`); the stop rule is the hand within
    ``threshold`` (m) of the target after the cycle."""
    distance = np.linalg.norm(after.hand - target, axis=-1)
    steps = t.steps + 1
    return Totals(np.where((t.reached_at < 0) & (distance < threshold), steps, t.reached_at), distance,
                  t.path + np.linalg.norm(after.hand - before.hand, axis=-1), t.energy + energy,
                  np.minimum(t.margin, after.margin),
                  np.maximum(t.drift, np.linalg.norm(after.right_sole - t.start_sole, axis=-1)), t.tracking + distance,
                  np.maximum(t.excursion, _excursion(tree, after)), t.start_sole, steps)
