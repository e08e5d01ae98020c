"""Fault schedules: chaos drawn from the run's seed, and the restarts a policy gives them.

``--chaos kill=RATE,stop=RATE,every=N,until=TICK,stop_ms=MS`` draws, for every actor and every
cycle before ``until``, a kill with probability ``kill`` and a stop (SIGSTOP, then SIGCONT
``stop_ms`` later) with probability ``stop``, keyed by (seed, actor, tick, purpose); ``every=N``
kills one actor every N cycles instead, the victim drawn among those that may fail. An actor
only fails while it is up, and the experiment says which others may (``may_fail``: a joint
whose neighbour is down cannot be bridged, the root never). Rates are per actor-cycle under
both clocks (per actor-second: RATE / period).

Under the lockstep clock the whole schedule, restarts included, is decided here before the run
starts (the policy's intensity counted in run time, ticks x period): the world holds at every
kill and restart tick, so the same seed and chaos give the same run, and the batch kernel given
:meth:`FaultPlan.kernel_kills` and :meth:`FaultPlan.kernel_restarts` gives the same result.
Under the realtime clock the launcher restarts ended actors itself, in wall time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from evomas.agents import rng
from evomas.bus.launcher import NEVER, ActorSpec
from evomas.bus.supervision import RestartPolicy, within_intensity
from evomas.experiments.runner import ROUTER, Kill, Restart
from evomas.world.clock import ClockSettings

CHAOS_FIELDS = ("kill", "stop", "every", "until", "stop_ms")
MayFail = Callable[[str, set[str]], bool]


def anyone(name: str, down: set[str]) -> bool:
    """Every actor may fail whoever else is down (the swarm's robots)."""
    return True


@dataclass(frozen=True)
class Chaos:
    """Faults at random: ``kill`` and ``stop`` per actor-cycle, or one kill ``every`` N cycles,
    from cycle 1 to ``until`` (None: the whole run); a stop lasts ``stop_ms`` ms of wall time."""

    kill: float = 0.0
    stop: float = 0.0
    every: int = 0
    until: int | None = None
    stop_ms: float = 300.0

    def __post_init__(self) -> None:
        if not (0 <= self.kill < 1 and 0 <= self.stop < 1) or self.every < 0 or self.stop_ms <= 0:
            raise ValueError(f"bad chaos {self}: rates in [0, 1), every >= 0, stop_ms > 0")
        if self.every and self.kill:
            raise ValueError("chaos: give kill=RATE or every=N, not both")

    @classmethod
    def parse(cls, text: str) -> Chaos:
        """``kill=5e-4,until=60000`` and the like (fields: ``CHAOS_FIELDS``)."""
        values: dict[str, float | int] = {}
        for item in text.split(","):
            name, sep, value = item.partition("=")
            if not sep or name not in CHAOS_FIELDS:
                raise ValueError(f"bad chaos {item!r}: expected FIELD=VALUE, FIELD one of {', '.join(CHAOS_FIELDS)}")
            try:
                values[name] = int(value) if name in ("every", "until") else float(value)
            except ValueError:
                raise ValueError(f"bad chaos {item!r}: {value!r} is not a number") from None
        return cls(**values)


@dataclass(frozen=True)
class FaultPlan:
    """A run's faults: the signals (kills and stops, in tick order), the exact restarts of the
    lockstep clock and the kills a policy's intensity leaves dead (tick, name)."""

    kills: tuple[Kill, ...] = ()
    restarts: tuple[Restart, ...] = ()
    stayed_dead: tuple[tuple[int, str], ...] = field(default_factory=tuple)

    def schedule(self) -> list[Kill | Restart]:
        return [*self.kills, *self.restarts]

    def kernel_kills(self, index: dict[str, int]) -> list[tuple[int, int, int]]:
        """The kills as the batch kernels take them: (run 0, ``index[name]``, tick)."""
        return [(0, index[k.name], k.tick) for k in self.kills if k.signal == "kill" and k.name != ROUTER]

    def kernel_restarts(self, index: dict[str, int]) -> list[tuple[int, int, int]]:
        return [(0, index[r.name], r.tick) for r in self.restarts]


def chaos_draws(chaos: Chaos, seed: int, n: int, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """(kill, stop): ``(T, n)`` keyed draws of ticks 1..T (row r is tick r + 1), T the chaos window."""
    until = min(ticks, chaos.until if chaos.until is not None else ticks)
    rows, ids = np.arange(1, max(until, 1))[:, None], np.arange(n)[None]
    kill = _hits(chaos.kill, seed, ids, rows, rng.Purpose.CHAOS_KILL)
    if chaos.every:
        kill = np.zeros_like(kill)
        kill[chaos.every - 1::chaos.every, 0] = True  # one victim, drawn at its tick (_victims)
    return kill, _hits(chaos.stop, seed, ids, rows, rng.Purpose.CHAOS_STOP)


def _hits(rate: float, seed: int, ids: np.ndarray, rows: np.ndarray, purpose: rng.Purpose) -> np.ndarray:
    """(ticks, actors) keyed draws below ``rate``."""
    if not rate:
        return np.zeros((len(rows), ids.shape[1]), bool)
    return rng.uniform(seed, ids, rows, purpose) < rate


@dataclass
class _Planner:
    """The pass over a run's cycles that turns drawn and given faults into a :class:`FaultPlan`."""

    names: list[str]
    policy: RestartPolicy
    restart_delay: int
    period_s: float
    lockstep: bool
    may_fail: MayFail
    kills: list[Kill] = field(default_factory=list)
    restarts: list[Restart] = field(default_factory=list)
    stayed: list[tuple[int, str]] = field(default_factory=list)
    back: dict[str, float] = field(default_factory=dict)  # name -> the tick it is up again (inf: never)
    earlier: dict[str, list[float]] = field(default_factory=dict)  # name -> its restarts' run times (s)

    def down(self, t: int) -> set[str]:
        """The actors down at ``t``, or back only at ``t`` (a fresh actor has not yet heard
        its neighbours, so it cannot bridge one that fails then)."""
        return {n for n, b in self.back.items() if b >= t}

    def kill(self, name: str, t: int, signal: str = "kill") -> None:
        self.kills.append(Kill(name, t, signal))
        if name == ROUTER:  # infrastructure: the mesh fails over, nothing restarts
            return
        if not self.policy.wants(-9 if signal == "kill" else 0):
            self.back[name] = float("inf")
            return
        when = t + self.restart_delay
        recent = self.earlier.setdefault(name, [])
        if not within_intensity(self.policy, tuple(recent), when * self.period_s):
            self.back[name] = float("inf")
            self.stayed.append((t, name))
            return
        recent.append(when * self.period_s)
        self.back[name] = when
        if self.lockstep:
            self.restarts.append(Restart(name, when))

    def chaos_at(self, t: int, chaos: Chaos, seed: int, kill: np.ndarray, stop: np.ndarray) -> None:
        """The drawn faults of tick ``t`` (``kill``, ``stop``: that tick's rows)."""
        down = self.down(t)
        for i in self._victims(chaos, seed, t, kill, down):
            if self.names[i] not in down and self.may_fail(self.names[i], down):
                self.kill(self.names[i], t)
                down.add(self.names[i])
        for i in np.flatnonzero(stop):
            if self.names[i] not in down and self.may_fail(self.names[i], down):
                self.kills.append(Kill(self.names[i], t, "stop", chaos.stop_ms / 1e3))

    def _victims(self, chaos: Chaos, seed: int, t: int, kill: np.ndarray, down: set[str]) -> list[int]:
        """The drawn actors, or (``every``) one drawn among those that may fail."""
        if not chaos.every:
            return list(np.flatnonzero(kill))
        if not kill.any():
            return []
        able = [i for i, n in enumerate(self.names) if n not in down and self.may_fail(n, down)]
        return [able[int(rng.integers(len(able), seed, 0, t, rng.Purpose.CHAOS_VICTIM))]] if able else []


@dataclass(frozen=True)
class FaultSettings:
    """What faults a run has and how it answers them: the restart ``policy``, the given
    ``kills``, the ``chaos`` drawn from ``seed``, the cycles an actor stays down before its
    restart (``restart_delay``) and which actors may fail while others are down (``may_fail``)."""

    policy: RestartPolicy
    kills: tuple[Kill, ...] = ()
    chaos: Chaos | None = None
    seed: int = 0
    restart_delay: int = 1
    may_fail: MayFail = anyone


def plan(names: list[str], ticks: int, settings: FaultSettings, period_s: float, lockstep: bool) -> FaultPlan:
    """The faults of a run of ``ticks`` cycles (of ``period_s`` s) over the actors ``names``:
    the given kills and those the chaos draws, each actor down for the restart delay after a
    kill when the policy restarts it (within its intensity, counted in run time), for good
    otherwise. Under lockstep the plan holds the exact restarts; under realtime the launcher
    restarts."""
    kills, chaos, seed = settings.kills, settings.chaos, settings.seed
    p = _Planner(list(names), settings.policy, settings.restart_delay, period_s, lockstep, settings.may_fail)
    given: dict[int, list[Kill]] = {}
    for k in kills:
        given.setdefault(k.tick, []).append(k)
    draws = chaos_draws(chaos, seed, len(names), ticks) if chaos else (np.zeros((0, 0), bool),) * 2
    drawn = {int(r) + 1 for r in np.flatnonzero(draws[0].any(axis=1) | draws[1].any(axis=1))}
    for t in sorted(set(given) | drawn):
        for k in given.get(t, []):
            if k.name not in p.down(t):
                p.kill(k.name, t, k.signal)
        if t in drawn:
            p.chaos_at(t, chaos, seed, draws[0][t - 1], draws[1][t - 1])
    return FaultPlan(tuple(p.kills), tuple(p.restarts), tuple(p.stayed))


def from_options(ns, names: list[str], ticks: int, seed: int, clock: ClockSettings,
                 may_fail: MayFail = anyone) -> tuple[RestartPolicy, FaultPlan]:
    """The restart policy and fault plan that a run's options (``--kill``, ``--restart``,
    ``--restart-intensity``, ``--restart-delay``, ``--chaos``) give; ValueError on bad ones."""
    policy = RestartPolicy.parse(ns.restart, ns.restart_intensity)
    lockstep = clock.mode == "lockstep"
    if ns.chaos and lockstep and ns.chaos.stop and ns.chaos.stop_ms / 1e3 >= clock.deadline_s:
        raise ValueError(f"chaos stop_ms={ns.chaos.stop_ms:g}: a lockstep stop must be shorter than the world's "
                         f"{clock.deadline_s:g} s deadline, or the stopped actor is set aside")
    settings = FaultSettings(policy, tuple(ns.kill), ns.chaos, seed, ns.restart_delay, may_fail)
    faults = plan(names, ticks, settings, clock.period_s, lockstep)
    return policy, faults


def fault_lines(faults: FaultPlan, summary: dict, events: list) -> list[str]:
    """The run's fault table (per kind: how many, restarted, left dead), for its printed summary;
    only the faults of the cycles the run lasted count (a run that ends early fires no more)."""
    fired = [k for k in faults.kills if k.tick < summary["ticks"]]
    kills = [k for k in fired if k.signal != "stop" and k.name != ROUTER]
    routers = sum(k.name == ROUTER for k in fired)
    stops = len(fired) - len(kills) - routers
    restarted = len(summary.get("restarted", ())) if faults.restarts else sum(e.kind == "restarted" for e in events)
    if not fired and not restarted:
        return []
    gave_up = sum(t < summary["ticks"] for t, _ in faults.stayed_dead) + sum(e.kind == "gave up" for e in events)
    left_dead = gave_up if restarted else len(kills)  # no restart at all: the policy is never (or R = 0)
    lines = ["  fault  count  restarted  left dead",
             f"  kill   {len(kills):5d}  {restarted:9d}  {left_dead:9d}"]
    if stops:
        lines.append(f"  stop   {stops:5d}          -          -")
    if routers:
        lines.append(f"  router {routers:5d}          -          -")
    held = summary.get("held_s", 0.0)
    if held:
        joins = summary.get("joined", ())  # a held join waits for its process to start: no per-kill figure then
        lines.append(f"  the world held {held:.1f} s for kills, restarts{' and joins' if joins else ''}"
                     + (f" ({held / len(kills):.2f} s per kill)" if kills and not joins else ""))
    return lines


def supervised(specs: list[ActorSpec], policy: RestartPolicy, clock: ClockSettings) -> list[ActorSpec]:
    """The actors' specs with the policy the launcher applies: under realtime the launcher
    restarts ended actors itself; under lockstep the plan's exact restarts do instead."""
    return [replace(s, restart=policy if clock.mode == "realtime" else NEVER) for s in specs]


def fault_events(dead: list, restarted: list, joined: list, most: int = 8) -> list[str]:
    """One line per death, restart and join of the run, or counts per actor when there are many."""
    events = [(t, n, "died") for t, n in dead] + [(t, n, "restarted") for t, n in restarted] + \
        [(t, n, "joined") for t, n in joined]
    if len(events) <= most:
        return [f"  {n} {what} at cycle {t}" for t, n, what in sorted(events)]
    per: dict[str, dict[str, int]] = {}
    for _, n, what in events:
        per.setdefault(n, {}).setdefault(what, 0)
        per[n][what] += 1
    return [f"  {n}: " + ", ".join(f"{what} {k} times" for what, k in sorted(c.items()))
            for n, c in sorted(per.items(), key=lambda kv: kv[0])]
