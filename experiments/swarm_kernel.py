"""The swarm batch kernel: many runs of many robots in one process, with the same world and
robot functions as the actors (:func:`world.swarm.world_tick`, :func:`agents.robot_rule.robot_step`).

Arrays are ``(runs, N)``: runs are padded to the largest group, and a slot without a robot is
neither solid nor talking. Runs that have converged leave the batch as they finish, so a sweep
costs what its slowest runs cost.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

import numpy as np

from agents.robot_rule import NONE, Brain, RobotParams, new_brains, robot_step
from agents.swarm_ops import is_optimal
from world.arena import ArenaParams, make_arena
from world.swarm import Observation, first_observation, initial_state, kill, world_tick


@dataclass(frozen=True)
class SwarmSettings:
    """Everything that defines a swarm experiment except the run seeds and group sizes."""

    arena: ArenaParams = field(default_factory=ArenaParams)
    robot: RobotParams = field(default_factory=RobotParams)
    arena_seed: int = 0
    dead_mode: str = "obstacle"


@dataclass
class KernelResult:
    """Per run: ``converged (R,)`` cycles until every live robot carried an optimum (-1: not
    within the budget), ``crossovers (R,)`` and ``mutations (R,)`` counts, final ``chrom (R, N, 5)``;
    with ``trace``, per tick ``pos``, ``heading``, ``chrom`` and ``event`` of run 0."""

    converged: np.ndarray
    crossovers: np.ndarray
    mutations: np.ndarray
    chrom: np.ndarray
    ticks: int = 0
    trace: dict[str, list[np.ndarray]] = field(default_factory=dict)


def _keep(obj, keep: np.ndarray):
    """The dataclass ``obj`` with every array field restricted to the runs ``keep``."""
    return type(obj)(**{f.name: getattr(obj, f.name)[keep] for f in fields(obj)})


def _frozen_where_silent(old: Brain, new: Brain, talking: np.ndarray) -> Brain:
    """Dead or absent robots keep their brain as it was."""
    def pick(a, b):
        return np.where(talking.reshape(talking.shape + (1,) * (a.ndim - 2)), b, a)
    return Brain(**{f.name: pick(getattr(old, f.name), getattr(new, f.name)) for f in fields(Brain)})


class _Batch:
    """The live part of a kernel run: brains, world state and observation of the active runs."""

    def __init__(self, settings: SwarmSettings, seeds: np.ndarray, counts: np.ndarray):
        n = int(counts.max())
        self.settings, self.seeds, self.active = settings, seeds, np.arange(len(seeds))
        self.arena = make_arena(settings.arena, settings.arena_seed)
        present = np.arange(n)[None] < counts[:, None]
        self.world = initial_state(settings.arena, self.arena, seeds, n, present)
        self.obs = first_observation(settings.arena, self.arena, self.world, seeds)
        self.brain = new_brains(settings.robot, seeds[:, None], np.broadcast_to(np.arange(n), present.shape))

    def step(self, tick: int) -> np.ndarray:
        """One cycle of every active run; returns the robots' event codes ``(runs, N)``."""
        st = self.settings
        new, action, outbox, event = robot_step(st.robot, self.brain, self.obs.state, self.obs.forward,
                                                self.obs.inbox, tick)
        talking = self.world.talking
        self.brain = _frozen_where_silent(self.brain, new, talking)
        outbox = replace(outbox, kind=np.where(talking, outbox.kind, NONE))
        self.world, self.obs = world_tick(st.arena, self.arena, self.world, action, outbox, self.seeds, tick,
                                          st.dead_mode)
        return np.where(talking, event, 0)

    def converged(self) -> np.ndarray:
        """(runs,) every live robot carries one of the two optima (and some robot lives)."""
        talking = self.world.talking
        return (is_optimal(self.brain.chrom) | ~talking).all(axis=1) & talking.any(axis=1)

    def kill(self, run: int, robot: int) -> None:
        """Robot ``robot`` of original run ``run`` dies (if that run is still active)."""
        where = np.flatnonzero(self.active == run)
        if len(where):
            self.world = kill(self.world, int(where[0]), robot, self.settings.dead_mode)

    def drop(self, keep: np.ndarray) -> None:
        self.brain, self.world = _keep(self.brain, keep), _keep(self.world, keep)
        self.obs = Observation(self.obs.state[keep], self.obs.forward[keep], _keep(self.obs.inbox, keep))
        self.seeds, self.active = self.seeds[keep], self.active[keep]


def _record(out: KernelResult, batch: _Batch, which: np.ndarray, tick: int | None) -> None:
    runs = batch.active[which]
    if tick is not None:
        out.converged[runs] = tick
    out.chrom[runs] = batch.brain.chrom[which]
    out.crossovers[runs] = batch.brain.crossovers[which].sum(axis=1)
    out.mutations[runs] = batch.brain.mutations[which].sum(axis=1)


def simulate(settings: SwarmSettings, seeds, n_robots, max_ticks: int, trace: bool = False,
             on_tick: Callable[[int, int], None] | None = None,
             kills: list[tuple[int, int, int]] = ()) -> KernelResult:
    """Run ``len(seeds)`` independent runs until every live robot is optimal, or ``max_ticks``.

    ``n_robots``: robots per run (an int or one per run); ``on_tick(tick, runs_left)`` reports
    progress; ``kills``: (run, robot, tick) deaths, before that tick, as in an exact actor run.
    With ``trace`` the runs are kept to the budget and run 0's trajectory is kept.
    """
    seeds = np.asarray(seeds, dtype=np.uint64)
    counts = np.broadcast_to(np.asarray(n_robots), seeds.shape)
    batch = _Batch(settings, seeds, counts)
    r, n = len(seeds), int(counts.max())
    out = KernelResult(np.full(r, -1), np.zeros(r, np.int64), np.zeros(r, np.int64), np.zeros((r, n, 5), np.int64))
    tr: dict[str, list[np.ndarray]] = {"pos": [], "heading": [], "chrom": [], "event": []}
    for tick in range(max_ticks):
        for run, robot, when in kills:
            if when == tick:
                batch.kill(run, robot)
        event = batch.step(tick)
        out.ticks = tick + 1
        if trace:
            for key, value in (("pos", batch.world.pos), ("heading", batch.world.heading),
                               ("chrom", batch.brain.chrom), ("event", event)):
                tr[key].append(value[0].copy())
            continue
        done = batch.converged()
        if done.any():
            _record(out, batch, done, tick + 1)
            batch.drop(~done)
        if on_tick is not None:
            on_tick(tick + 1, len(batch.active))
        if not len(batch.active):
            break
    _record(out, batch, np.ones(len(batch.active), dtype=bool), None)
    out.trace = tr if trace else {}
    return out
