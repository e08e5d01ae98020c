"""The humanoid batch kernel: the joint rule and the world's physics over B rollouts at once.

A rollout is one body with its coefficients reaching one target (or following a moving
one); B of them run side by side, for instance every (individual x target) pair of a GA
generation. Each cycle calls :func:`evomas.agents.humanoid.joint_rule.body_cycle` (the same node functions
the joint actors call) and :func:`evomas.world.humanoid.reach.integrate`, then measures the body as the world
process does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from evomas.agents.humanoid import body as hm
from evomas.agents.humanoid.joint_rule import ReachParams, body_cycle
from evomas.agents.humanoid.joint_tree import JointTree, agent_posture, hrp2_tree
from evomas.world.humanoid.reach import Measures, Totals, accumulate, integrate, kinetic_energy, measure
from evomas.world.trace import Trace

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
    """What B rollouts gave: their :class:`evomas.world.humanoid.reach.Totals` (reached_at, distance, path,
    energy, margin, drift, tracking, excursion per rollout, after ``steps`` cycles), and
    ``q (T+1, B, A)`` and ``hand (T+1, B, 3)`` when traced."""

    totals: Totals
    q: np.ndarray | None = None
    hand: np.ndarray | None = None


def dead_between(agents: int, deaths: list[tuple[int, int, int]]) -> Callable[[int], np.ndarray]:
    """``dead(tick) (1, A)``: agent ``a`` dead over the ticks [died, back) of each (a, died,
    back) of ``deaths`` (back: the tick its restarted process answers again)."""
    def dead(tick: int) -> np.ndarray:
        out = np.zeros((1, agents), bool)
        for a, died, back in deaths:
            out[0, a] |= died <= tick < back
        return out
    return dead


def _with_dead(down: np.ndarray, seen: np.ndarray, q: np.ndarray,
               held: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The angles as heard (the dead agents' from their last live tick) and the braked joints."""
    return np.where(down, seen, q), held | down


def _target(targets: Targets, tick: int) -> np.ndarray:
    return targets(tick) if callable(targets) else targets


@dataclass(frozen=True)
class RolloutOptions:
    """How a rollout runs beyond its start, targets, coefficients and length.

    ``held (B, A)`` marks failed actuators; ``dead(tick) (B, A)`` the agents whose process is
    dead at that tick (:func:`dead_between`): their joints are braked, and the others see them
    as their neighbours' bridge does, at the angle of the last tick they were alive. ``trace``
    keeps q and the hand at every cycle. With ``until_reached`` the batch stops once every
    rollout has reached its target (the rule holds still from then on anyway). ``on_cycle(tick,
    q, measures)`` is called after each cycle.
    """

    held: np.ndarray | None = None
    dead: Callable[[int], np.ndarray] | None = None
    trace: bool = False
    until_reached: bool = True
    on_cycle: Callable[[int, np.ndarray, Measures], None] | None = None


def rollout(h: Humanoid, q0: np.ndarray, targets: Targets, alpha_target: np.ndarray, alpha_com: np.ndarray,
            steps: int, options: RolloutOptions = RolloutOptions()) -> Rollout:
    """Run up to ``steps`` cycles from ``q0 (B, A)``; ``targets (B, 3)`` or a function of the
    tick; ``alpha_target, alpha_com (B, A)`` the coefficients of eq. 6.

    The measures and the stop rule are the world process's
    (:func:`evomas.world.humanoid.reach.accumulate`).
    """
    q = np.array(q0, float)
    held = np.zeros(q.shape, bool) if options.held is None else options.held
    dead, trace, on_cycle = options.dead, options.trace, options.on_cycle
    now = measure(h.body, h.tree, q, joints=False)
    totals = Totals.start(h.tree, now, np.broadcast_to(_target(targets, 0), now.hand.shape))
    path = Trace("q", "hand")
    if trace:
        path.add(q=q, hand=now.hand)
    seen = q  # each agent's angle as its neighbours last heard it
    for tick in range(steps):
        target = _target(targets, tick)
        seen, braked = (q, held) if dead is None else _with_dead(dead(tick), seen, q, held)
        cycle = body_cycle(h.tree, h.params, seen, target, alpha_target, alpha_com)
        q = integrate(h.tree, q, cycle.dq, h.dt, braked)
        after = measure(h.body, h.tree, q, joints=False)
        totals = accumulate(totals, h.tree, now, after, target, kinetic_energy(h.body, now, after, h.dt),
                            h.params.reached)
        now = after
        if on_cycle:
            on_cycle(tick, q, after)
        if trace:
            path.add(q=q, hand=after.hand)
        if options.until_reached and (totals.reached_at >= 0).all():
            break
    out = Rollout(totals)
    if trace:
        arrays = path.arrays()
        out.q, out.hand = arrays["q"], arrays["hand"]
    return out
