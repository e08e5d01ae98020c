"""The world's clock (docs/design/clock.md): lockstep or realtime, over any kind of actor.

A :class:`ClockedWorld` is the world process's actor. Each tick it sends every live actor
of its kind the tick's sensing, collects the actions, and steps its physics:

- ``lockstep`` (default): it waits until every live actor has answered tick t, or until
  its liveliness token disappears, or until ``deadline_s`` passes (the actor is then set
  aside as unresponsive until it answers again; given up on at most ``deadline_s / 8``
  late). Given the seed, the run is deterministic. The tick whose last answer arrives steps
  and sends the next tick's sensing on the thread that received it (:meth:`ClockedWorld._lockstep`).
- ``realtime``: it steps every ``period_s`` of wall time with the latest action it has; an
  action that has not arrived for the tick is counted late, never waited for.

Subclasses give :meth:`sense`, :meth:`step` and :meth:`finished`; the base counts ticks,
late actions and deaths.

Exact fault injection: ``ClockSettings.hold`` maps ticks to actor names. Before such a tick the
world reports itself held and waits; the launcher kills those actors and sends ``resume``;
the world then waits until their liveliness tokens are gone and runs the tick without them.
Exact restarts: ``ClockSettings.rejoin`` maps ticks to actor names the same way. Before such a
tick the world holds, the launcher starts those actors again, and the world waits until their
tokens are back, tells the subclass (:meth:`ClockedWorld.actor_rejoined`) and runs the tick
with them. A lockstep run with kills and restarts is therefore as deterministic as one without
(and equals the batch kernel given the same schedule). ``held_s`` in the summary is the wall
time the world spent held.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bus.actor import Actor
from bus.codec import Message, encode
from bus.files import write_atomic

START_TIMEOUT_S = 30.0
BUS_GRACE_S = 0.1  # how long a vanished token waits before it counts as a death (see on_liveliness)
FAILOVER_GRACE_S = 1.0  # the same with a second router: a client failing over drops its tokens for a moment
PROGRESS_EVERY = 20  # ticks between progress reports to the launcher (holds report themselves)
SLOW_TICK_S = 0.25  # a lockstep tick that waits longer for its last answer is an event of the recording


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


class ClockedWorld(Actor):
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
        self._task: asyncio.Task | None = None
        self.started_at = 0.0
        self.wall_s = 0.0
        self.hold, self.rejoin = c.hold, c.rejoin
        self.held_s = 0.0
        self.longest_tick_s, self.longest_tick = 0.0, -1  # the slowest tick, holds excluded
        self.slow_ticks = 0  # lockstep ticks that waited more than SLOW_TICK_S (a stopped or lost actor)
        self._resumed = asyncio.Event()
        self.bus_lost_at: int | None = None
        self._dying: set[str] = set()

    # ---- for subclasses -------------------------------------------------------------------
    def sense(self, tick: int, names: list[str]) -> dict[str, tuple[str, dict[str, Any]]]:
        """Per live actor: (message type, body) of the tick's sensing (unless the subclass gives
        :meth:`sense_payloads` itself)."""
        raise NotImplementedError

    def sense_payloads(self, tick: int, names: list[str]) -> list[tuple[str, bytes]]:
        """(name, encoded message) of the tick's sensing of each of ``names``: by default
        :meth:`sense`'s messages through the codec. A world whose fan-out is its hot path writes
        the bytes itself (:class:`world.swarm_actor.SwarmWorld`). All are encoded before the
        first put: answers to the first puts arrive while the later ones go out, and encoding
        in between would compete for the GIL with zenoh's receiving threads."""
        sensed = self.sense(tick, names).items()
        return [(name, encode(self.ctx.run, tick, type_, **body)) for name, (type_, body) in sensed]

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
        if alive:
            self._dying.discard(name)
            self.live.add(name)
            return
        # Judged a moment later: when the router goes, zenoh drops every token first and
        # forgets the router only after some of those callbacks have run (seen here: 2 of 3
        # robots declared dead before the session had no router left).
        self._dying.add(name)
        self._loop.call_later(self.settings.clock.grace_s, self._locked, self._judge, name)

    def _judge(self, name: str) -> None:
        """A token went ``grace_s`` ago (or an exact kill's token went): the bus is gone, or the
        actor is dead."""
        if name not in self._dying:
            return
        self._dying.discard(name)
        if not self.bus_up():
            return self._bus_lost()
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
        if self.bus_up():  # the actors' end of the run (one started by hand elsewhere has no other)
            for name in sorted(self.live | set(self.expected)):
                self.publish(self.keys.control(name), "control", self.tick, command="end")
        if self.settings.clock.summary_path:
            write_atomic(Path(self.settings.clock.summary_path), json.dumps(self.summary()))

    # ---- the clock ------------------------------------------------------------------------
    def _answered(self, name: str) -> None:
        self._pending.discard(name)
        if not self._pending and self._open:
            self._open = False
            self._note_slow(time.monotonic() - self._began, f"the last answer was {name}'s")
            self._run_ticks()

    async def _wait_for_expected(self) -> None:
        end = time.monotonic() + START_TIMEOUT_S
        while not set(self.expected) <= self.live:
            if time.monotonic() > end:
                raise TimeoutError(f"actors never came alive: {set(self.expected) - self.live}")
            await asyncio.sleep(0.005)

    def _publish_sense(self) -> list[str]:
        # Unresponsive actors still get their sensing, so that they can catch up.
        names = sorted(self.live)
        for name, payload in self.sense_payloads(self.tick, names):
            self.send_raw(self.keys.sense(name), payload)
        return names

    async def _lockstep(self) -> None:
        """Lockstep ticks run where their last answer arrives (:meth:`_run_ticks`, on zenoh's
        callback thread, under the actor's lock): the event loop only starts each stretch of
        ticks, holds between stretches and gives up on late answers (:meth:`_deadlines`). Each
        tick through the loop cost the world a wake-up of its thread and of the clock's task,
        most of the world's event-loop CPU at 4 robots (docs/design/clock.md)."""
        deadlines = asyncio.create_task(self._deadlines())
        deadlines.add_done_callback(self._task_done)
        try:
            while self.tick < self.max_ticks and not self.finished(self.tick) and not self.stopping:
                if self.tick in self.hold or self.tick in self.rejoin:
                    await self._held()
                self._stretch = self._loop.create_future()
                with self._lock:
                    self._open_tick()
                    if not self._pending:
                        self._run_ticks()
                await self._stretch
        finally:
            deadlines.cancel()

    def _open_tick(self) -> None:
        """Send tick ``self.tick``'s sensing and await every responsive live actor's answer."""
        self.actions, self._pending = {}, set(self.live - self.unresponsive)
        self._began, self._open = time.monotonic(), True
        self._publish_sense()

    def _run_ticks(self) -> None:
        """The open tick's answers are in, or given up on: step it, then open the next ticks
        while they need nothing of the loop (a hold, a restart, the end), stepping at once those
        with no one to wait for; the stretch ends at the first tick that does."""
        while True:
            self._open = False
            self.step(self.tick, self.actions)
            self._ticked(self._began)
            if self.tick >= self.max_ticks or self.finished(self.tick) or self.tick in self.hold \
                    or self.tick in self.rejoin or self.stopping:
                self._loop.call_soon_threadsafe(self._end_stretch)
                return
            self._open_tick()
            if self._pending:
                return

    def _end_stretch(self) -> None:
        if self._stretch is not None and not self._stretch.done():
            self._stretch.set_result(None)

    def _ticked(self, began: float) -> None:
        """Tick ``self.tick``, begun at ``began``, is done: count it and report progress."""
        if time.monotonic() - began > self.longest_tick_s:
            self.longest_tick_s, self.longest_tick = time.monotonic() - began, self.tick
        self.tick += 1
        if self.tick % PROGRESS_EVERY == 0 or self.tick + 1 in self.hold or self.tick + 1 in self.rejoin:
            self.publish(self.keys.progress(), "progress", self.tick, max_ticks=self.max_ticks, held=False)

    async def _deadlines(self) -> None:
        """Give up on an open tick's missing answers ``deadline_s`` after it began: one task for
        the run, not a timer per tick (each a wake-up of the loop). It looks again when the open
        tick is due, or every eighth of ``deadline_s`` while none is open, so a tick is given up
        on at most ``deadline_s / 8`` late."""
        while True:
            with self._lock:
                wait = self._began + self.deadline_s - time.monotonic() if self._open else self.deadline_s / 8
                if self._open and wait <= 0:
                    self.late += len(self._pending)
                    self.unresponsive |= self._pending
                    self._open = False
                    self._note_slow(time.monotonic() - self._began, f"gave up on {', '.join(sorted(self._pending))}")
                    self._run_ticks()
                    wait = self.deadline_s / 8
            await asyncio.sleep(wait)

    def _note_slow(self, waited_s: float, why: str) -> None:
        """A tick that waited long (a stopped actor, messages lost in a failover) goes into the
        recording's events, so that what a fault did can be seen where it happened."""
        if waited_s > SLOW_TICK_S:
            self.slow_ticks += 1
            self.recorder.text(self.tick, "events", f"tick {self.tick} waited {waited_s:.2f} s: {why}", "WARN")

    async def _realtime(self) -> None:
        """Realtime ticks, every ``period_s`` of wall time, on the event loop."""
        while self.tick < self.max_ticks and not self.finished(self.tick):
            if self.tick in self.hold or self.tick in self.rejoin:
                await self._held()
            began = time.monotonic()
            with self._lock:
                names = self._publish_sense()
            await asyncio.sleep(max(0.0, self.started_at + (self.tick + 1) * self.period_s - time.monotonic()))
            with self._lock:
                self.late += sum(1 for n in names if n not in self.actions or self.actions[n].tick != self.tick)
                self.step(self.tick, {n: m for n, m in self.actions.items() if n in self.live})
                self._ticked(began)

    def on_control(self, command: str) -> None:
        if command == "resume":  # on zenoh's callback thread: the event is the loop's
            self._loop.call_soon_threadsafe(self._resumed.set)

    async def _held(self) -> None:
        """Wait for the launcher's resume, then for the killed actors' tokens to go and the
        restarted ones' to come back."""
        began = time.monotonic()
        self._resumed.clear()
        self.publish(self.keys.progress(), "progress", self.tick, max_ticks=self.max_ticks, held=True)
        await asyncio.wait_for(self._resumed.wait(), START_TIMEOUT_S)
        killed, back = set(self.hold.get(self.tick, ())), set(self.rejoin.get(self.tick, ()))
        end = time.monotonic() + START_TIMEOUT_S
        while (killed & self.live or back - self.live) and time.monotonic() < end:
            for name in sorted(killed & self._dying):  # killed on purpose: no grace to wait
                self._locked(self._judge, name)
            await asyncio.sleep(0.001)
        if back - self.live:
            raise TimeoutError(f"restarted actors never came back at tick {self.tick}: {sorted(back - self.live)}")
        with self._lock:
            for name in sorted(back):
                self.unresponsive.discard(name)
                self.actor_rejoined(name)
        self.held_s += time.monotonic() - began

    async def _run(self) -> None:
        await self._wait_for_expected()
        self.started_at = time.monotonic()
        await (self._realtime() if self.clock == "realtime" else self._lockstep())
        self.wall_s = time.monotonic() - self.started_at
        self.stop()
