"""The world's clock (docs/design/clock.md): lockstep or realtime, over any kind of actor.

A :class:`ClockedWorld` is the world process's actor. Each tick it sends every live actor of its
kind the tick's sensing, collects the actions, and steps its physics, under one of two clocks:
``lockstep`` (default, :mod:`evomas.world.lockstep`: every tick waits for every answer, or a death, or
a deadline; deterministic given the seed) or ``realtime`` (:mod:`evomas.world.realtime`: a tick every
``period_s`` of wall time with the latest actions). Exact kills and restarts hold the world
before their ticks (:mod:`evomas.world.schedule`).

Subclasses give :meth:`sense`, :meth:`step` and :meth:`finished`; the base counts ticks,
late actions and deaths.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evomas.bus.actor import Actor
from evomas.bus.codec import Message, encode
from evomas.bus.files import write_atomic
from evomas.bus.messages import CONTROL, PROGRESS
from evomas.world.lockstep import LockstepTicks
from evomas.world.realtime import RealtimeTicks
from evomas.world.schedule import START_TIMEOUT_S, FaultSchedule

BUS_GRACE_S = 0.1  # how long a vanished token waits before it counts as a death (see on_liveliness)
FAILOVER_GRACE_S = 1.0  # the same with a second router: a client failing over drops its tokens for a moment
PROGRESS_EVERY = 20  # ticks between progress reports to the launcher (holds report themselves)


CLOCKS = ("lockstep", "realtime")
log = logging.getLogger(__name__)


class BusLost(RuntimeError):
    """The world's session lost the router: the run cannot go on."""


@dataclass(frozen=True)
class ClockSettings:
    """The clock of a world process. ``actors``: the names it waits for before the first
    tick; ``mode``: lockstep or realtime; ``period_s``: the realtime period (s);
    ``deadline_s``: how long a lockstep tick waits for an answer (s); ``grace_s``: how long a
    vanished liveliness token may take to come back before its actor counts as dead (s: a
    router's loss or failover drops tokens for a moment); ``max_ticks``: the
    budget; ``hold``: tick -> actors killed before it (exact kills, see above); ``rejoin``:
    tick -> actors restarted before it; ``summary_path``: where the run's summary is written
    at the end ('' for nowhere)."""

    actors: tuple[str, ...]
    mode: str = "lockstep"
    period_s: float = 0.015
    deadline_s: float = 2.0
    grace_s: float = BUS_GRACE_S
    max_ticks: int = 1000
    hold: dict[int, tuple[str, ...]] = field(default_factory=dict)
    rejoin: dict[int, tuple[str, ...]] = field(default_factory=dict)
    summary_path: str = ""

    def __post_init__(self) -> None:
        if self.mode not in CLOCKS:
            raise ValueError(f"clock {self.mode!r}: expected one of {', '.join(CLOCKS)}")


class ClockedWorld(LockstepTicks, RealtimeTicks, FaultSchedule, Actor):
    """Base class of world actors; ``kind`` is the actor kind it drives (``robot``...)."""

    kind = "actor"
    records = True
    # Messages are handled on zenoh's callback thread, and a lockstep tick's last answer runs the
    # next tick there (:meth:`_lockstep`); the loop's own work on the actor's state holds the lock.
    inline = True
    # None: every key of the kind (actions and telemetry); else only this leaf, e.g. "act",
    # so that the world does not receive the traffic the actors exchange among themselves.
    leaf: str | None = None

    def __init__(self, ctx: Any) -> None:
        super().__init__(ctx)
        c: ClockSettings = self.settings.clock
        self.clock, self.period_s, self.deadline_s, self.max_ticks = c.mode, c.period_s, c.deadline_s, c.max_ticks
        self.expected = list(c.actors)
        self.live: set[str] = set()
        self.unresponsive: set[str] = set()
        self.tick = 0
        self.late = 0
        self.answers = 0
        self.actions: dict[str, Message] = {}
        self._pending: set[str] = set()
        self._open = False  # a lockstep tick's sensing is out and its answers are awaited
        self._began = 0.0  # when the open tick began (time.monotonic)
        self._stretch: asyncio.Future | None = None  # done when a stretch of lockstep ticks ends
        self._deadline: asyncio.TimerHandle | None = None  # the open lockstep tick's deadline
        self._task: asyncio.Task | None = None
        self.started_at = 0.0
        self.wall_s = 0.0
        self.hold, self.rejoin = c.hold, c.rejoin
        self.held_s = 0.0
        self.restart_holds_s: list[float] = []  # per held tick with restarts or joins, its hold
        self.longest_tick_s, self.longest_tick = 0.0, -1  # the slowest tick, holds excluded
        self.slow_ticks = 0  # lockstep ticks that waited more than SLOW_TICK_S (a stopped or lost actor)
        self._resumed = asyncio.Event()
        self._tokens = asyncio.Event()  # set at every change of a driven actor's token
        self._all_here = asyncio.Event()  # set once every expected actor is alive
        if not self.expected:
            self._all_here.set()
        self.bus_lost_at: int | None = None
        self._dying: dict[str, frozenset[str]] = {}  # a token that went -> the routers then

    # ---- for subclasses -------------------------------------------------------------------
    def sense(self, tick: int, names: list[str]) -> dict[str, Any]:
        """Per live actor: the body of the tick's sensing, its type's checked value (unless the
        subclass gives :meth:`sense_payloads` itself)."""
        raise NotImplementedError

    def sense_payloads(self, tick: int, names: list[str]) -> list[tuple[str, bytes]]:
        """(name, encoded message) of the tick's sensing of each of ``names``: by default
        :meth:`sense`'s messages through the codec. A world whose fan-out is its hot path writes
        the bytes itself (:class:`evomas.world.swarm.swarm_actor.SwarmWorld`). All are encoded before the
        first put: answers to the first puts arrive while the later ones go out, and encoding
        in between would compete for the GIL with zenoh's receiving threads."""
        return [(name, encode(self.ctx.run, tick, body)) for name, body in self.sense(tick, names).items()]

    def step(self, tick: int, actions: dict[str, Message]) -> None:
        """Advance the physics by one tick with the actions received."""
        raise NotImplementedError

    def finished(self, tick: int) -> bool:
        """True when the experiment's stop rule holds after ``tick``."""
        return False

    def actor_died(self, name: str) -> None:
        """A driven actor's liveliness token disappeared."""

    def actor_rejoined(self, name: str) -> None:
        """A driven actor restarted for this tick (``ClockSettings.rejoin``) is alive again."""

    def summary(self) -> dict[str, Any]:
        """What the run reports at the end (written to ``ClockSettings.summary_path``)."""
        return {"ticks": self.tick, "late": self.late, "answers": self.answers,
                "clock": self.clock, "wall_s": self.wall_s, "first_tick_at": self.started_at,
                "dropped": dict(self.decode.dropped), "bus_lost_at": self.bus_lost_at, "held_s": self.held_s,
                "restart_holds_s": self.restart_holds_s,
                "longest_tick_s": self.longest_tick_s, "longest_tick": self.longest_tick,
                "slow_ticks": self.slow_ticks}

    # ---- actor hooks ----------------------------------------------------------------------
    async def on_start(self) -> None:
        # One subscription for everything the actors write: Zenoh keeps one sender's messages
        # in order within a subscription, not across two, and the world relies on an actor's
        # telemetry of tick t arriving before its action of tick t.
        key = self.keys.kind_area(self.kind) if self.leaf is None else self.keys.all_leaves(self.kind, self.leaf)
        self.subscribe(key, remote_only=True)
        self.watch_liveliness(self.keys.all_leaves(self.kind, "alive"))
        self._task = asyncio.create_task(self._run())
        self._task.add_done_callback(self._task_done)

    def on_liveliness(self, name: str, alive: bool) -> None:
        self._tokens.set()
        if alive:
            if self._dying.pop(name, None) == self._routers():  # a new process of it, before its death was judged
                self._declare_dead(name)
            self.live.add(name)
            if set(self.expected) <= self.live:
                self._all_here.set()
            return
        # Judged a moment later: when the router goes, zenoh drops every token first and
        # forgets the router only after some of those callbacks have run (seen here: 2 of 3
        # robots declared dead before the session had no router left). A token back within
        # that moment over the same routers is a restarted process (a warm start takes
        # milliseconds): its death is declared then; over other routers, a failover.
        self._dying[name] = self._routers()
        self._loop.call_later(self.settings.clock.grace_s, self._locked, self._judge, name)

    def _routers(self) -> frozenset[str]:
        return frozenset(str(z) for z in self.session.info.routers_zid())

    def _judge(self, name: str) -> None:
        """A token went ``grace_s`` ago (or an exact kill's token went): the bus is gone, or the
        actor is dead."""
        if name not in self._dying:
            return
        del self._dying[name]
        if not self.bus_up():
            return self._bus_lost()
        self._declare_dead(name)

    def _declare_dead(self, name: str) -> None:
        self.live.discard(name)
        self._answered(name)
        self.actor_died(name)

    def bus_up(self) -> bool:
        """True while the session is connected to the router. When the router goes, every
        token goes with it: that is the bus failing, not the actors dying."""
        return bool(list(self.session.info.routers_zid()))

    def _bus_lost(self) -> None:
        if self.bus_lost_at is None:
            self.bus_lost_at = self.tick
            log.error("the router is gone at tick %d: the run stops (no actor is declared dead)", self.tick)
            self.error = BusLost(f"router lost at tick {self.tick}")
            self.stop()

    def observe(self, name: str, key: str, msg: Message) -> None:
        """A message from a live actor on a key other than ``act`` (telemetry, heartbeat)."""

    def on_message(self, key: str, msg: Message) -> None:
        name = self.keys.name_of(key)
        if name not in self.live:
            return
        if self.keys.leaf_of(key) != "act":
            return self.observe(name, key, msg)
        self.unresponsive.discard(name)
        if self.clock == "realtime" or msg.tick == self.tick:
            self.actions[name] = msg
        if msg.tick == self.tick:
            self.answers += 1
            self._answered(name)

    async def on_stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
        self._cancel_deadline()
        if self.bus_up():  # the actors' end of the run (one started by hand elsewhere has no other)
            for name in sorted(self.live | set(self.expected)):
                self.publish(self.keys.control(name), self.tick, CONTROL(command="end"))
        if self.settings.clock.summary_path:
            write_atomic(Path(self.settings.clock.summary_path), json.dumps(self.summary()))

    # ---- the clock ------------------------------------------------------------------------
    async def _wait_for_expected(self) -> None:
        try:
            await asyncio.wait_for(self._all_here.wait(), START_TIMEOUT_S)
        except TimeoutError:
            raise TimeoutError(f"actors never came alive: {set(self.expected) - self.live}") from None

    def _publish_sense(self) -> list[str]:
        # Unresponsive actors still get their sensing, so that they can catch up.
        names = sorted(self.live)
        for name, payload in self.sense_payloads(self.tick, names):
            self.send_raw(self.keys.sense(name), payload)
        return names

    def _ticked(self, began: float) -> None:
        """Tick ``self.tick``, begun at ``began``, is done: count it and report progress."""
        if time.monotonic() - began > self.longest_tick_s:
            self.longest_tick_s, self.longest_tick = time.monotonic() - began, self.tick
        self.tick += 1
        if self.tick % PROGRESS_EVERY == 0 or self.tick + 1 in self.hold or self.tick + 1 in self.rejoin:
            self.publish(self.keys.progress(), self.tick, PROGRESS(max_ticks=self.max_ticks, held=False))

    async def _run(self) -> None:
        await self._wait_for_expected()
        self.started_at = time.monotonic()
        await (self._realtime() if self.clock == "realtime" else self._lockstep())
        self.wall_s = time.monotonic() - self.started_at
        self.stop()
