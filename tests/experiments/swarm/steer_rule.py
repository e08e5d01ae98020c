"""A rule that steers by its rays and counts the robots in IR reach: the rule of the tests of a
rule's declared observations and goal, run as robot processes
(``python -m tests.experiments.swarm.steer_rule``) and in the kernel. A robot has no genome until it
first has a robot in reach; it then carries "always forward" (event ``ADOPTED``), and its
goal is to carry one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

import evomas

_FORWARD, _RIGHT, _LEFT, _BACK = (a.value for a in evomas.Action)
_BEACON, _NONE, _JAMMED = evomas.Kind.BEACON.value, evomas.Kind.NONE.value, evomas.State.JAMMED.value
_ADOPTED = evomas.Event.ADOPTED.value


@dataclass(frozen=True)
class SteerParams:
    """``near`` m: a front ray shorter than this turns the robot toward the freer side."""

    near: float = 0.05


class Brain(NamedTuple):
    """Arrays of the batch shape ``B``; ``chrom (*B, 5)`` -1 words (no genome)."""

    ids: np.ndarray
    seed: np.ndarray
    chrom: np.ndarray
    fitness: np.ndarray
    heard: np.ndarray   # robots in IR reach, added up over the cycles
    turns: np.ndarray   # cycles spent turning away


def new_brains(params: SteerParams, seed, ids, born=0) -> Brain:
    ids = np.asarray(ids, np.int64)
    z = np.zeros(ids.shape, np.int64)
    return Brain(ids, np.array(np.broadcast_to(np.asarray(seed, np.uint64), ids.shape)),
                 np.full(ids.shape + (evomas.N_WORDS,), -1), np.zeros(ids.shape), z, z)


def steer_step(params: SteerParams, brain: Brain, sensed: evomas.Sensed):
    """Turn toward the freer side when a front ray is short, back off when jammed, else go
    forward; beacon while anybody is in reach. ``fitness``: the neighbours of the last cycle."""
    state, active, rays, neighbours = sensed.state, sensed.active, sensed.rays, sensed.neighbours
    live = np.ones(brain.ids.shape, bool) if active is None else np.asarray(active)
    right, front, left = rays[..., :2].min(-1), rays[..., 2:5].min(-1), rays[..., 5:].min(-1)
    blocked = live & (front < params.near)
    action = np.where(blocked, np.where(left >= right, _LEFT, _RIGHT), _FORWARD)
    action = np.where(np.asarray(state) == _JAMMED, _BACK, action)
    near = np.where(live, neighbours, 0)
    talk = live & (near > 0)
    met = talk & (brain.chrom[..., 0] < 0)
    after = brain._replace(fitness=near.astype(float), heard=brain.heard + near, turns=brain.turns + blocked,
                           chrom=np.where(met[..., None], _FORWARD, brain.chrom))
    out = evomas.Messages(np.where(talk, _BEACON, _NONE), np.where(talk, brain.ids, -1), np.full(live.shape, -1),
                          after.fitness.copy(), np.zeros(live.shape + (evomas.N_WORDS,), np.int64))
    return after, action, out, np.where(met, _ADOPTED, 0)


def has_met(chrom: np.ndarray) -> np.ndarray:
    """The goal: a genome, taken at the first meeting."""
    return chrom[..., 0] >= 0


STEER = evomas.RobotRule("steer", SteerParams, new_brains, steer_step, counts=("heard", "turns"),
                         observes=("rays", "neighbours"), goal=has_met)


class SteerRobot(evomas.RuleActor):
    rule = STEER


if __name__ == "__main__":
    evomas.run_actor(SteerRobot, evomas.parse_context())
