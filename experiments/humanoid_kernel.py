"""The humanoid batch kernel: the joint rule and the world's physics over B rollouts at once.

A rollout is one body with its coefficients reaching one target (or following a moving
one); B of them run side by side, for instance every (individual x target) pair of a GA
generation. Each cycle calls :func:`agents.joint_rule.body_cycle` (the same node functions
the joint actors call) and :func:`world.reach.integrate`, then measures the body as the world
process does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from agents import body as hm
from agents.joint_rule import ReachParams, body_cycle
from agents.joint_tree import JointTree, agent_posture, hrp2_tree
from world.reach import Measures, integrate, kinetic_energy, measure

DT = 0.005  # s, HRP-2's control period (reference S3)


@dataclass(frozen=True)
class Humanoid:
    """The body, the agents' tree, the rule's settings and the time step (s)."""

    body: hm.Body = field(default_factory=hm.hrp2)
    tree: JointTree = field(default_factory=hrp2_tree)
    params: ReachParams = ReachParams()
    dt: float = DT

    def start(self, n: int) -> np.ndarray:
        """(n, A) the half-sitting posture as the agents' angles."""
        return np.repeat(agent_posture(self.tree, self.body, hm.half_sitting(self.body)), n, axis=0)


Targets = np.ndarray | Callable[[int], np.ndarray]


@dataclass
class Rollout:
    """Per rollout (B,): ``reached_at`` the first cycle within the threshold (-1: never),
    ``distance`` final hand-target distance (m), ``path`` hand path length (m), ``energy``
    eq. 7 summed over the motion (J), ``margin`` the smallest COM margin (m, < 0: fell),
    ``drift`` the right sole's largest displacement (m), ``tracking`` mean hand-target distance
    (m), ``excursion`` the COM projection's largest distance from the footprint's centre (m);
    ``q (T+1, B, A)`` and ``hand (T+1, B, 3)`` when traced."""

    reached_at: np.ndarray
    distance: np.ndarray
    path: np.ndarray
    energy: np.ndarray
    margin: np.ndarray
    drift: np.ndarray
    tracking: np.ndarray
    excursion: np.ndarray
    cycles: int
    q: np.ndarray | None = None
    hand: np.ndarray | None = None


def _target(targets: Targets, tick: int) -> np.ndarray:
    return targets(tick) if callable(targets) else targets


def rollout(h: Humanoid, q0: np.ndarray, targets: Targets, alpha_target: np.ndarray, alpha_com: np.ndarray,
            steps: int, held: np.ndarray | None = None, trace: bool = False, until_reached: bool = True,
            on_cycle: Callable[[int, np.ndarray, Measures], None] | None = None) -> Rollout:
    """Run up to ``steps`` cycles from ``q0 (B, A)``; ``targets (B, 3)`` or a function of the tick.

    ``held (B, A)`` marks failed actuators. With ``until_reached`` the batch stops once every
    rollout has reached its target (the rule holds still from then on anyway).
    """
    q = np.array(q0, float)
    held = np.zeros(q.shape, bool) if held is None else held
    now = measure(h.body, h.tree, q)
    start_sole = now.right_sole
    zeros = np.zeros(len(q))
    out = Rollout(np.full(len(q), -1), zeros.copy(), zeros.copy(), zeros.copy(), now.margin.copy(), zeros.copy(),
                  zeros.copy(), _excursion(h, now), 0)
    qs, hands = [q], [now.hand]
    for tick in range(steps):
        target = _target(targets, tick)
        cycle = body_cycle(h.tree, h.params, q, target, alpha_target, alpha_com)
        out.reached_at = np.where((out.reached_at < 0) & cycle.glob.reached, tick, out.reached_at)
        out.tracking += np.linalg.norm(now.hand - target, axis=1)
        out.cycles = tick + 1
        if until_reached and (out.reached_at >= 0).all():
            break
        q = integrate(h.tree, q, cycle.dq, h.dt, held)
        after = measure(h.body, h.tree, q)
        _accumulate(h, out, now, after, start_sole)
        now = after
        if on_cycle:
            on_cycle(tick, q, after)
        if trace:
            qs.append(q)
            hands.append(after.hand)
    out.distance = np.linalg.norm(now.hand - _target(targets, out.cycles), axis=1)
    out.tracking /= max(out.cycles, 1)
    if trace:
        out.q, out.hand = np.array(qs), np.array(hands)
    return out


def _accumulate(h: Humanoid, out: Rollout, before: Measures, after: Measures, start_sole: np.ndarray) -> None:
    out.path += np.linalg.norm(after.hand - before.hand, axis=1)
    out.energy += kinetic_energy(h.body, before, after, h.dt)
    out.margin = np.minimum(out.margin, after.margin)
    out.drift = np.maximum(out.drift, np.linalg.norm(after.right_sole - start_sole, axis=1))
    out.excursion = np.maximum(out.excursion, _excursion(h, after))


def _excursion(h: Humanoid, m: Measures) -> np.ndarray:
    return np.linalg.norm(m.com[:, :2] - h.tree.footprint_centre, axis=1)
