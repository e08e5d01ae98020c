"""The swarm batch kernel: many runs of many robots in one process, with the same world and
robot functions as the actors (:func:`evomas.world.swarm.swarm_world.world_tick`, and the rule's step: by default
the chapter's, :func:`evomas.agents.swarm.robot_rule.robot_step`, or any :class:`evomas.agents.swarm.rule.RobotRule`).

Arrays are ``(runs, N)``: runs are padded to the largest group, and a slot without a robot is
neither solid nor talking. Runs that have converged leave the batch as they finish, so a sweep
costs what its slowest runs cost.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Any

import numpy as np

from evomas.agents.swarm.robot_rule import RULE
from evomas.agents.swarm.rule import MESSAGE, Messages, RobotRule
from evomas.agents.swarm.swarm_ops import is_optimal
from evomas.world.swarm.arena import make_arena, ray_caps
from evomas.world.swarm.swarm_world import (
    Observation,
    SwarmSettings,
    SwarmState,
    SwarmTrace,
    carried,
    converged,
    first_observation,
    initial_state,
    joiner_seed,
    kill,
    revive,
    stop_mask,
    world_tick,
)


@dataclass
class KernelResult:
    """Per run: ``converged (R,)`` cycles until every live robot carried an optimum (-1: not
    within the budget), ``crossovers (R,)`` and ``mutations (R,)`` counts, final ``chrom (R, N, 5)``
    (-1 in the slots beyond the run's group);
    with ``trace``, run 0's ``pos (T, N, 2)``, ``heading``, ``chrom`` and ``event`` per tick."""

    converged: np.ndarray
    crossovers: np.ndarray
    mutations: np.ndarray
    chrom: np.ndarray
    ticks: int = 0
    trace: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def empty(cls, runs: int, slots: int) -> KernelResult:
        """Nothing converged yet, no counts, every chromosome -1."""
        return cls(np.full(runs, -1), np.zeros(runs, np.int64), np.zeros(runs, np.int64), np.full((runs, slots, 5), -1))



def _parts(obj) -> dict[str, Any]:
    """The named arrays of a batch structure: a dataclass (the world's state) or a named tuple
    (the brains, the messages)."""
    return obj._asdict() if isinstance(obj, tuple) else {f.name: getattr(obj, f.name) for f in fields(obj)}


def _nested(obj) -> bool:
    return isinstance(obj, tuple) or is_dataclass(obj)


def _keep(obj, keep: np.ndarray):
    """The structure ``obj`` with every array (nested structures too) restricted to the runs ``keep``."""
    return type(obj)(**{name: _keep(v, keep) if _nested(v) else v[keep] for name, v in _parts(obj).items()})


def _join(a, b):
    """Two structures of the same type, their runs one after the other (nested message sets
    NONE-padded to the same width first)."""
    def both(x, y):
        if isinstance(x, Messages):
            return _join(*_same_size(x, y))
        return _join(x, y) if _nested(x) else np.concatenate([x, y])
    return type(a)(**{name: both(x, y) for (name, x), y in zip(_parts(a).items(), _parts(b).values(), strict=True)})


def _same_size(a: Messages, b: Messages) -> tuple[Messages, Messages]:
    """Two message sets NONE-padded to the larger width."""
    m = max(a.kind.shape[-1], b.kind.shape[-1])
    return a.padded(m), b.padded(m)


def _slots(obj, m: int, axes: tuple[int, ...]):
    """The structure ``obj`` (nested ones too) with its slot axes cut to the first ``m`` robots."""
    def cut(a):
        if _nested(a):
            return _slots(a, m, axes)
        index = [slice(None)] * a.ndim
        for axis in axes:
            if axis < a.ndim and a.shape[axis] > m:
                index[axis] = slice(m)
        return a[tuple(index)]
    return type(obj)(**{name: cut(a) for name, a in _parts(obj).items()})


@dataclass(frozen=True)
class KernelOptions:
    """How kernel runs go beyond their settings, seeds, group sizes and budget.

    ``rule`` and its ``params`` (default: the chapter's, with ``settings.robot``; another
    rule's default params): the robots' rule. ``kills``: (run, robot, tick) deaths, before
    that tick of the run, as in an exact actor run; ``restarts``: (run, robot, tick) dead
    robots restarted before that tick (fresh brains, as a restarted process). ``width``: at
    most this many runs step together (default all). ``trace``: the runs are kept to the
    budget and run 0's trajectory is kept. ``on_tick(tick, runs_left)`` reports progress.
    """

    rule: RobotRule = RULE
    params: Any = None
    kills: tuple[tuple[int, int, int], ...] | list[tuple[int, int, int]] = ()
    restarts: tuple[tuple[int, int, int], ...] | list[tuple[int, int, int]] = ()
    width: int | None = None
    trace: bool = False
    on_tick: Callable[[int, int], None] | None = None


class SwarmBatch:
    """The live part of a kernel run: brains, world state and observation of the active runs.

    Each run keeps its own clock (``start``: the global tick it joined at), so runs can join a
    batch that is already going and still draw exactly what they would draw alone; slots are
    padded to the largest group present and cut back when the largest groups have left.
    """

    def __init__(self, settings: SwarmSettings, seeds: np.ndarray, counts: np.ndarray, tick: int = 0,
                 runs: np.ndarray | None = None, rule: RobotRule = RULE, params: Any = None):
        self.settings, self.arena = settings, make_arena(settings.arena, settings.arena_seed)
        self.rule, self.params = rule, params
        if params is None:  # the rule's defaults; the chapter's are the settings'
            self.params = settings.robot if rule is RULE else rule.params()
        self.seeds, self.counts = seeds, counts
        self.active = np.arange(len(seeds)) if runs is None else runs
        self.start = np.full(len(seeds), tick)
        self.world, self.obs, self.brain = self._fresh(seeds, counts, int(counts.max()))
        # (runs, N): :func:`evomas.world.swarm.swarm_world.carried`
        self.carried = np.zeros(self.world.solid.shape, bool)

    def _fresh(self, seeds: np.ndarray, counts: np.ndarray, n: int) -> tuple[SwarmState, Observation, Any]:
        st = self.settings
        present = np.arange(n)[None] < counts[:, None]
        world = initial_state(st.arena, self.arena, seeds, n, present)
        return world, first_observation(st.arena, self.arena, world, seeds), \
            self.rule.new_brains(self.params, seeds[:, None], np.broadcast_to(np.arange(n), present.shape), 0)

    def local(self, tick: int) -> np.ndarray:
        """(runs,) each active run's own tick."""
        return tick - self.start

    def step(self, tick: int) -> np.ndarray:
        """One cycle of every active run; returns the robots' event codes ``(runs, N)``."""
        st, local = self.settings, self.local(tick)[:, None]
        obs = self.obs
        sensed = self.rule.sensed(obs, local, self.world.talking)
        self.brain, action, outbox, event = self.rule.step(self.params, self.brain, sensed)
        self.world, self.obs = world_tick(st.arena, self.arena, self.world, action, outbox, self.seeds, local,
                                          st.dead_mode)
        return event

    @property
    def width(self) -> int:
        """Robot slots per run."""
        return self.world.solid.shape[1]

    def admit(self, runs: np.ndarray, seeds: np.ndarray, counts: np.ndarray, tick: int) -> None:
        """Runs ``runs`` (original indices) join at global ``tick``, with their own clocks at 0."""
        self.merge(SwarmBatch(self.settings, seeds, counts, tick, runs, self.rule, self.params))

    def merge(self, other: SwarmBatch) -> None:
        """Take over the runs of ``other`` (same settings), each keeping its clock and state."""
        m = max(self.width, other.width)
        for batch in (self, other):
            if batch.width < m:
                batch._widen(m)
        self.world, self.brain = _join(self.world, other.world), _join(self.brain, other.brain)
        self.obs = _join(self.obs, other.obs)
        self.seeds, self.counts = np.concatenate([self.seeds, other.seeds]), np.concatenate([self.counts, other.counts])
        self.active = np.concatenate([self.active, other.active])
        self.start = np.concatenate([self.start, other.start])
        self.carried = np.concatenate([self.carried, other.carried])

    def _widen(self, m: int) -> None:
        """Add empty slots up to ``m``: bodies absent, brains as a fresh run of ``m`` slots has them."""
        w, n = self.world, self.width
        extra = (len(self.seeds), m - n)

        def pad(a: np.ndarray, value) -> np.ndarray:
            return np.pad(a, [(0, m - n) if i == 1 else (0, 0) for i in range(a.ndim)], constant_values=value)
        def pad_box(box: Messages) -> Messages:
            columns = zip(box, MESSAGE.values(), strict=True)
            return Messages(*(pad(column, carried.empty) for column, carried in columns))
        self.world = SwarmState(pad(w.pos, 0.0), pad(w.heading, 0.0), pad(w.solid, False), pad(w.talking, False),
                                pad(w.last_action, -1), pad(w.jammed, False), pad_box(w.flight))
        more = self.rule.new_brains(self.params, self.seeds[:, None], np.broadcast_to(np.arange(n, m), extra), 0)
        self.brain = type(self.brain)(*(np.concatenate(pair, axis=1) for pair in zip(self.brain, more, strict=True)))
        o = self.obs  # an empty slot as an absent robot's: "no obstacle", every ray free, nobody in reach, 0 else
        rays = np.concatenate([o.rays, np.broadcast_to(ray_caps(self.settings.arena),
                                                       (len(o.rays), m - n, o.rays.shape[2]))], axis=1)
        empty = {"inbox": pad_box(o.inbox), "rays": rays}
        self.obs = Observation(**{f.name: empty[f.name] if f.name in empty else pad(getattr(o, f.name), 0)
                                  for f in fields(o)})
        self.carried = pad(self.carried, False)

    def converged(self) -> np.ndarray:
        """(runs,) the stop rule (:func:`evomas.world.swarm.swarm_world.converged`, under the settings' reading)
        holds after this tick; call once per tick, after :meth:`step` (it updates who has
        carried an optimum)."""
        optimal = self.rule.goal(self.brain.chrom)
        self.carried = carried(self.carried, optimal, self.world.talking)
        return converged(stop_mask(self.settings.stop_rule, optimal, self.carried), self.world.talking)

    def kill(self, run: int, robot: int) -> None:
        """Robot ``robot`` of original run ``run`` dies (if that run is still active)."""
        where = np.flatnonzero(self.active == run)
        if len(where):
            self.world = kill(self.world, int(where[0]), robot, self.settings.dead_mode)

    def revive(self, run: int, robot: int, born: int) -> None:
        """Dead robot ``robot`` of original run ``run`` restarts at its tick ``born``: its body
        lives again (:func:`evomas.world.swarm.swarm_world.revive`) and its brain is a fresh one born then."""
        where = np.flatnonzero(self.active == run)
        if not len(where):
            return
        r = int(where[0])
        st = self.settings
        self.world = revive(st.arena, self.arena, self.world, r, robot, joiner_seed(int(self.seeds[r]), born - 1))
        fresh = self.rule.new_brains(self.params, self.seeds[r], np.array([robot]), born)

        def put(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            a = a.copy()
            a[r, robot] = b[0]
            return a
        # the counts are the slot's record over its lives (the world adds them up the same way)
        self.brain = type(self.brain)(*(mine if name in self.rule.counts else put(mine, new)
                                        for name, mine, new in zip(self.brain._fields, self.brain, fresh, strict=True)))
        self.carried[r, robot] = False

    def drop(self, keep: np.ndarray) -> None:
        """Keep only the runs ``keep``; cut the slots no remaining run uses."""
        self.brain, self.world = _keep(self.brain, keep), _keep(self.world, keep)
        self.obs = _keep(self.obs, keep)
        self.seeds, self.counts, self.active, self.start = (a[keep] for a in (self.seeds, self.counts, self.active,
                                                                               self.start))
        self.carried = self.carried[keep]
        m = int(self.counts.max()) if len(self.counts) else 0
        if len(self.counts) and m < self.world.solid.shape[1]:
            self.world, self.brain = _slots(self.world, m, (1,)), _slots(self.brain, m, (1,))
            self.carried = self.carried[:, :m]
            self.obs = _slots(self.obs, m, (1,))


def _record(out: KernelResult, batch: SwarmBatch, which: np.ndarray, ticks: np.ndarray | None) -> None:
    runs = batch.active[which]
    if ticks is not None:
        out.converged[runs] = ticks
    m = batch.brain.chrom.shape[1]
    present = np.arange(m) < batch.counts[which, None]
    out.chrom[runs, :m] = np.where(present[..., None], batch.brain.chrom[which], -1)
    changes, mutations = batch.rule.counters(batch.brain)
    out.crossovers[runs] = changes[which].sum(axis=1)
    out.mutations[runs] = mutations[which].sum(axis=1)


class RunQueue:
    """Runs waiting in order, at most ``width`` of them stepping together in one batch, each on
    its own clock until it converges or has spent ``max_ticks`` cycles. ``kills``: (run, robot,
    tick) deaths before that tick of the run; ``restarts``: (run, robot, tick) dead robots that
    live again, with fresh brains, before that tick. ``advance`` steps the batch once; several queues
    can advance side by side (the figure 4 sweep keeps one per band of group sizes, so that a
    small group never pays for the padding of a large one), writing into one shared ``out``
    where run k of this queue is ``index[k]`` (default: its position), and a queue can take
    over another's runs (:meth:`absorb`) when stepping them apart costs more than together."""

    def __init__(self, settings: SwarmSettings, seeds, n_robots, max_ticks: int,
                 options: KernelOptions = KernelOptions(), out: KernelResult | None = None, index=None):
        self.settings, self.max_ticks = settings, max_ticks
        self.kills, self.restarts = list(options.kills), list(options.restarts)
        self.rule, self.params, width = options.rule, options.params, options.width
        self.seeds = np.asarray(seeds, dtype=np.uint64)
        self.counts = np.broadcast_to(np.asarray(n_robots), self.seeds.shape)
        r = len(self.seeds)
        self.index = np.arange(r) if index is None else np.asarray(index)
        self.out = KernelResult.empty(r, int(self.counts.max())) if out is None else out
        self.width = r if width is None else width
        self.queued = min(self.width, r)
        self.batch = SwarmBatch(settings, self.seeds[:self.queued], self.counts[:self.queued],
                                runs=self.index[:self.queued], rule=self.rule, params=self.params)

    @property
    def waiting(self) -> int:
        """Runs not started yet."""
        return len(self.seeds) - self.queued

    @property
    def left(self) -> int:
        """Runs not finished yet (stepping or waiting)."""
        return len(self.batch.active) + self.waiting

    @property
    def slots(self) -> int:
        """Robot slots stepped per cycle: what a cycle of this queue costs beyond numpy's per-call overhead."""
        return len(self.batch.active) * self.batch.width

    def absorb(self, other: RunQueue) -> None:
        """Step the runs of ``other`` in this queue's batch from now on; ``other`` is left empty.
        Both must have nothing waiting and write into the same result."""
        if self.waiting or other.waiting or other.out is not self.out or other.max_ticks != self.max_ticks:
            raise ValueError("only queues with nothing waiting, one result and one budget can be merged")
        self.batch.merge(other.batch)
        self.kills += other.kills
        self.restarts += other.restarts
        other.batch.drop(np.zeros(len(other.batch.active), dtype=bool))

    def advance(self, tick: int, keep_all: bool = False,
                seen: Callable[[SwarmBatch, np.ndarray], None] | None = None) -> None:
        """One cycle at global ``tick``. ``keep_all``: no run leaves before its budget;
        ``seen(batch, events)`` looks at the batch and the robots' events ``(runs, N)`` right
        after the step, before finished runs leave (for traces)."""
        batch = self.batch
        local = batch.local(tick)
        for run, robot, when in self.kills:
            if np.any((batch.active == run) & (local == when)):
                batch.kill(run, robot)
        for run, robot, when in self.restarts:
            if np.any((batch.active == run) & (local == when)):
                batch.revive(run, robot, when)
        event = batch.step(tick)
        if seen is not None:
            seen(batch, event)
        self.out.ticks = tick + 1
        done = np.zeros(len(batch.active), bool) if keep_all else batch.converged()
        spent = batch.local(tick + 1) >= self.max_ticks
        if done.any() or spent.any():  # most cycles nobody finishes: skip the bookkeeping
            _record(self.out, batch, done, batch.local(tick + 1)[done])
            _record(self.out, batch, spent & ~done, None)
            batch.drop(~(done | spent))
            self._fill(tick + 1)

    def _fill(self, tick: int) -> None:
        """Let waiting runs join until ``width`` step together."""
        k = min(self.width - len(self.batch.active), self.waiting)
        if k <= 0:
            return
        runs = np.arange(self.queued, self.queued + k)
        if len(self.batch.active):
            self.batch.admit(self.index[runs], self.seeds[runs], self.counts[runs], tick)
        else:
            self.batch = SwarmBatch(self.settings, self.seeds[runs], self.counts[runs], tick, self.index[runs],
                                    self.rule, self.params)
        self.queued += k


def simulate(settings: SwarmSettings, seeds, n_robots, max_ticks: int,
             options: KernelOptions = KernelOptions()) -> KernelResult:
    """Run ``len(seeds)`` independent runs, each until every live robot is optimal or for
    ``max_ticks`` of its own cycles.

    ``n_robots``: robots per run (an int or one per run). Runs beyond ``options.width`` wait
    in order and join as runs finish, each with its own clock, so a run's result does not
    depend on the width or on its neighbours.
    """
    trace, on_tick = options.trace, options.on_tick
    runs = RunQueue(settings, seeds, n_robots, max_ticks, replace(options, width=None) if trace else options)
    path = SwarmTrace()

    def keep(b: SwarmBatch, event: np.ndarray) -> None:
        path.tick(b.world, b.brain.chrom[0], event[0])
    tick = 0
    while runs.left:
        runs.advance(tick, keep_all=trace, seen=keep if trace else None)
        tick += 1
        if on_tick is not None:
            on_tick(tick, runs.left)
    runs.out.trace = path.arrays() if trace else {}
    return runs.out


def optimal_share(settings: SwarmSettings, seeds, n_robots, ticks: int, every: int = 100,
                  options: KernelOptions = KernelOptions(),
                  carries: Callable[[np.ndarray], np.ndarray] = is_optimal) -> np.ndarray:
    """``(ticks // every, runs)`` the share of each run's live robots that carry one of the two
    optima of table 3 (or whose genome ``carries(chrom (runs, N, 5)) -> (runs, N)`` holds: the
    same measure for every rule, whatever its own goal) after cycles ``every, 2 every, ...``:
    every run stepped for its whole budget (none stops when it converges), with the rule, faults
    and ``on_tick`` of ``options`` as in :func:`simulate`."""
    runs = RunQueue(settings, seeds, n_robots, ticks, replace(options, width=None))
    share = np.zeros((ticks // every, len(runs.seeds)))

    def look(b: SwarmBatch, event: np.ndarray) -> None:
        if (tick + 1) % every == 0:
            live = b.world.talking
            on = (carries(b.brain.chrom) & live).sum(axis=1)
            share[(tick + 1) // every - 1, b.active] = on / np.maximum(live.sum(axis=1), 1)
    for tick in range(ticks):
        runs.advance(tick, keep_all=True, seen=look)
        if options.on_tick is not None:
            options.on_tick(tick + 1, runs.left)
    return share
