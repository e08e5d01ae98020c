"""The asyncio actor base: one process, one actor, one message at a time.

Lifecycle (pykka-style hooks): ``on_start`` once the session, liveliness token and
subscriptions exist; ``on_message(key, msg)`` (synchronous) for each decoded message, in
arrival order, never two at once; ``on_liveliness(name, alive)`` when a watched token appears or goes;
``on_stop`` before the session closes. The liveliness token is declared after
``on_start``, so whoever sees it may rely on the actor's subscriptions. SIGTERM and
SIGINT, a ``control`` message with ``stop`` or ``end`` (the world's, when the run is over),
the death of the parent process, the router gone for ``ROUTER_LOST_S``, or
:meth:`Actor.stop` end the actor cleanly, and the session is always closed (an unclosed
session hangs the process at exit).

Zenoh-python calls a subscription's callback on a thread of its own. By default the callback
only appends ``(kind, key, bytes)`` to a deque and schedules one drain per burst with
``call_soon_threadsafe``; the drain, on the event loop, empties the deque, decodes strictly (bad
messages are dropped and counted, see :mod:`evomas.bus.codec`) and dispatches. An actor kind with
``inline = True`` (the robots, the joints and the worlds, whose ``on_message`` touches no
asyncio object)
decodes and handles each data message on the callback's thread instead, under the actor's lock:
waking the event loop's thread cost each hop of a tick about a tenth of its time on this
machine's two cores (docs/design/clock.md). Either way one
message is handled at a time, and the loop's own callbacks that touch the actor's state
(liveliness, :meth:`Actor.later`) hold the same lock. The event loop is uvloop's
(``EVOMAS_LOOP=asyncio`` for the standard library's). A heartbeat is published from the event
loop, so a hung loop stops it even though zenoh's own threads keep the session (and its
liveliness token) alive.
"""

from __future__ import annotations

import asyncio
import logging
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, NoReturn

import uvloop
import zenoh
import zenoh.ext

from evomas.bus import (
    messages,
    stages,
)
from evomas.bus.codec import Decoder, Message, encode
from evomas.bus.keys import Keys
from evomas.bus.recorder import Recorder
from evomas.bus.session import ProcessContext, parent_gone
from evomas.bus.settings import SettingsError, from_params

HEARTBEAT_S = 0.1
PARENT_CHECK_S = 0.2
ROUTER_LOST_S = 10.0  # zenoh's default lease: without a router this long, the run is over
log = logging.getLogger(__name__)
DATA, LIVENESS = 0, 1  # the kinds of inbox items: a data sample, a liveliness change


@dataclass(frozen=True)
class NoSettings:
    """The settings of an actor kind that has none."""


class Actor:
    """Base class: subclass it, override the hooks, start it with :func:`run_actor`.

    ``Settings`` is the kind's frozen settings dataclass, rebuilt strictly from the process's
    ``--params`` (:mod:`evomas.bus.settings`) as ``self.settings``; ``records``: whether the kind
    writes a recording part when the run records (the world does; most actors have nothing
    of their own to show).
    """

    Settings: type = NoSettings
    records = False
    inline = False  # handle data messages on zenoh's callback thread (see the module's docstring)

    def __init__(self, ctx: ProcessContext) -> None:
        self.ctx = ctx
        self.name = ctx.name
        self.settings = from_params(self.Settings, ctx.params)
        self.keys = Keys(ctx.run)
        self.decode = Decoder(ctx.run, owner=ctx.name)
        self.recorder = Recorder(ctx.run, ctx.name, ctx.recordings, enabled=self.records, viewer=ctx.viewer)
        self.stages = stages.Stages(ctx.user)
        self.session: zenoh.Session | None = None
        self._inbox: deque[tuple[int, str, Any]] = deque()
        self._wake_pending = False
        # one message, or one of the loop's callbacks into the actor, at a time (reentrant: the
        # loop's thread holds it through on_start, and a drain may run at on_start's awaits)
        self._lock = threading.RLock()
        self._stopping = False
        self._stopped = asyncio.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._declared: list[Any] = []
        self._senders: dict[str, Callable[..., None]] = {}  # key -> the put of its declared expression or publisher
        self.error: BaseException | None = None

    # ---- hooks -------------------------------------------------------------------------
    async def on_start(self) -> None:
        """Declare subscriptions and publish what starts the actor's work."""

    def on_message(self, key: str, msg: Message) -> None:
        """Handle one decoded message (synchronously: in the loop's drain, or for an ``inline``
        kind on the thread that received it; never two at once)."""

    def on_raw(self, key: str, payload: bytes) -> bool:
        """A data message's bytes, before the codec: True if the actor handled them itself (a
        compiled fast path), and the codec then never sees them; False (the default) to have
        them decoded and given to :meth:`on_message`."""
        return False

    def on_liveliness(self, name: str, alive: bool) -> None:
        """A watched actor's liveliness token appeared (``alive``) or disappeared."""

    async def on_stop(self) -> None:
        """Last words before the session closes."""

    # ---- services for subclasses -------------------------------------------------------
    def subscribe(self, key_expr: str, remote_only: bool = False) -> None:
        """Receive data messages on ``key_expr`` (must lie inside what the ACL allows).

        ``remote_only`` skips this process's own puts (a session receives them otherwise).
        """
        origin = zenoh.Locality.REMOTE if remote_only else None
        self._declared.append(self.session.declare_subscriber(key_expr, self._on_sample, allowed_origin=origin))

    def keep_recent(self, key: str, samples: int) -> None:
        """Put on ``key`` from now on through a zenoh-ext advanced publisher that keeps its
        last ``samples`` messages, for a subscriber that comes later
        (:meth:`subscribe_recent`). Its messages carry sequence numbers (zenoh-ext's miss
        detection, no heartbeat), so that the cache needs no timestamps (without either,
        zenoh-ext refuses a cache unless the session stamps every put with its clock)."""
        pub = zenoh.ext.declare_advanced_publisher(
            self.session, key, congestion_control=zenoh.CongestionControl.BLOCK,
            cache=zenoh.ext.CacheConfig(samples),
            sample_miss_detection=zenoh.ext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=None))
        self._declared.append(pub)
        self._senders[key] = pub.put

    def subscribe_recent(self, key: str, samples: int) -> None:
        """:meth:`subscribe` to ``key``, and first receive the last ``samples`` messages that
        its publisher kept (:meth:`keep_recent`)."""
        self._declared.append(zenoh.ext.declare_advanced_subscriber(
            self.session, key, self._on_sample, history=zenoh.ext.HistoryConfig(max_samples=samples)))

    def watch_liveliness(self, key_expr: str) -> None:
        """Receive ``on_liveliness`` for tokens on ``key_expr``, those already present too."""
        sub = self.session.liveliness().declare_subscriber(key_expr, self._on_token, history=True)
        self._declared.append(sub)

    def publish(self, key: str, tick: int, body: Any) -> None:
        """Encode and put one message on ``key``: ``body`` is its type's checked value,
        built by calling the type's schema (:meth:`evomas.bus.codec.Schema.__call__`)."""
        if stages.ON:
            start = stages.now()
            payload = encode(self.ctx.run, tick, body)
            self._timed("encode", start)
            return self._put(key, payload)
        self._put(key, encode(self.ctx.run, tick, body))

    def _timed(self, stage: str, start: int) -> None:
        spent = stages.now() - start
        self.stages.add(stage, spent)
        self.stages.io_ns += spent

    def send_raw(self, key: str, payload: bytes) -> None:
        """Put ``payload``, a message already encoded (by a fast path, byte for byte as the
        codec would), on ``key``."""
        self._put(key, payload)

    def _put(self, key: str, payload: bytes) -> None:
        """``session.put`` on a declared key expression, not a declared publisher: a
        publisher only sends once it has seen a matching subscriber, and the ACL hides a
        wildcard subscription such as the world's ``robot/**`` from a robot whose area is
        ``robot/3/**``, so the publisher would drop everything. BLOCK, not zenoh's default
        DROP: in a burst a full queue would silently lose messages. A key given to
        :meth:`keep_recent` goes through its advanced publisher instead (its readers subscribe
        to the exact key, which the ACL shows)."""
        send = self._senders.get(key) or self._sender(key)
        if stages.ON:
            start = stages.now()
            send(payload, attachment=stages.stamp())
            return self._timed("put", start)
        send(payload)

    def _sender(self, key: str) -> Callable[..., None]:
        expr = self.session.declare_keyexpr(key)
        send = self._senders[key] = partial(self.session.put, expr, congestion_control=zenoh.CongestionControl.BLOCK)
        return send

    def later(self, delay_s: float, fn: Callable[..., None], *args: Any) -> None:
        """Call ``fn(*args)`` on the event loop in ``delay_s`` seconds, under the actor's lock
        (from any thread: an ``inline`` kind's ``on_message`` runs on zenoh's)."""
        self._loop.call_soon_threadsafe(self._loop.call_later, delay_s, self._locked, fn, *args)

    def _locked(self, fn: Callable[..., None], *args: Any) -> None:
        """``fn(*args)`` under the actor's lock, unless the actor is stopping."""
        with self._lock:
            if not self.stopping:
                self._guarded(fn, *args)

    def _guarded(self, fn: Callable[..., None], *args: Any) -> None:
        """``fn(*args)``; an exception in it ends the actor, recorded as its error."""
        try:
            fn(*args)
        except Exception as exc:
            self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        """A bug in a hook ends the process loudly, not leaving it alive and deaf."""
        self.error = exc
        log.error("%s: %r", self.name, exc, exc_info=exc)
        self.stop()

    def stop(self) -> None:
        """Ask the actor to end (idempotent; safe from signal handlers and from any thread)."""
        self._stopping = True
        loop = self._loop
        if loop is None or loop.is_closed():
            self._stopped.set()
        else:
            loop.call_soon_threadsafe(self._stopped.set)

    @property
    def stopping(self) -> bool:
        return self._stopping

    # ---- zenoh's threads: append and wake, or (inline) handle under the lock ----------
    def _push(self, item: tuple[int, str, Any]) -> None:
        self._inbox.append(item)
        if not self._wake_pending:
            self._wake_pending = True
            self._loop.call_soon_threadsafe(self._drain)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if stages.ON:
            item = (DATA, str(sample.key_expr), sample.payload.to_bytes(), self._arrived(sample))
        else:
            item = (DATA, str(sample.key_expr), sample.payload.to_bytes())
        if self.inline:
            return self._locked(self._handle, *item)
        self._push(item)

    def _arrived(self, sample: zenoh.Sample) -> int:
        """(stages on) the hop's duration is recorded; returns the arrival time."""
        arrived, sent = stages.now(), stages.sent_at(sample.attachment)
        if sent is not None:
            self.stages.add("hop", arrived - sent)
        return arrived

    def _on_token(self, sample: zenoh.Sample) -> None:
        self._push((LIVENESS, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    # ---- event loop ---------------------------------------------------------------------
    def _drain(self) -> None:
        """Handle everything the burst brought, in order, one message at a time.

        A plain loop callback, not a task woken by an event: that saves one pass of the
        event loop per message, which is most of the actor layer's share of a round trip.
        """
        self._wake_pending = False
        while self._inbox and not self.stopping:
            self._locked(self._handle, *self._inbox.popleft())

    def _handle(self, kind: int, key: str, value: Any, arrived: int = 0) -> None:
        if kind == LIVENESS:
            self.on_liveliness(self.keys.name_of(key), value)
            return
        if arrived:
            return self._handle_timed(key, value, arrived)
        if self.on_raw(key, value):
            return
        msg = self.decode(value, key)
        if msg is not None:
            self._dispatch(key, msg)

    def _dispatch(self, key: str, msg: Message) -> None:
        if msg.type == "control" and key == self.keys.control(self.name):
            self._on_control(msg)
        else:
            self.on_message(key, msg)

    def _handle_timed(self, key: str, value: bytes, arrived: int) -> None:
        """:meth:`_handle` of a data message with the stages recorded (``EVOMAS_STAGES``)."""
        start = stages.now()
        self.stages.add("queue", start - arrived)
        io = self.stages.io_ns
        if self.on_raw(key, value):
            handled = stages.now() - start
            self.stages.add("handle", handled)
            self.stages.add("compiled", handled - (self.stages.io_ns - io))
            return
        msg = self.decode(value, key)
        decoded = stages.now()
        self.stages.add("decode", decoded - start)
        if msg is None:
            return
        io = self.stages.io_ns
        self._dispatch(key, msg)
        handled = stages.now() - decoded
        self.stages.add("handle", handled)
        self.stages.add("rule", handled - (self.stages.io_ns - io))

    def _on_control(self, msg: Message) -> None:
        if msg.body.command == "stop":
            self.stop()
        elif msg.body.command == "end":
            log.warning("the run has ended (its world stopped at tick %d), stopping", msg.tick)
            self.stop()
        else:
            self.on_control(msg.body.command)

    def on_control(self, command: str) -> None:
        """A lifecycle request other than ``stop`` from the launcher (for example ``resume``)."""

    async def _heartbeat(self) -> None:
        key, seq = self.keys.heartbeat(self.name), 0
        while not self.stopping:
            self.publish(key, seq, messages.HEARTBEAT(seq=seq, pid=os.getpid()))
            seq += 1
            await asyncio.sleep(HEARTBEAT_S)

    async def _watch_run(self) -> None:
        """Stop once the run is over for this process: its parent (the launcher) is gone, or
        no router has been reachable for ``ROUTER_LOST_S`` (an actor started by hand on
        another host has no parent to watch; the world's ``end`` is the usual way out)."""
        lost_since = None
        while not self.stopping:
            if orphaned(self.ctx):
                log.warning("parent %d is gone, stopping", self.ctx.parent_pid)
                self.stop()
            if list(self.session.info.routers_zid()):
                lost_since = None
            elif lost_since is None:
                lost_since = time.monotonic()
            elif time.monotonic() - lost_since > ROUTER_LOST_S:
                log.warning("no router for %.0f s: the run is over, stopping", ROUTER_LOST_S)
                self.stop()
            await asyncio.sleep(PARENT_CHECK_S)

    def _task_done(self, task: asyncio.Task) -> None:
        if not task.cancelled() and task.exception() is not None:
            self._fail(task.exception())

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            self._loop.add_signal_handler(sig, self.stop)
        self.session = self.ctx.open_session()
        tasks: list[asyncio.Task] = []
        try:
            self.subscribe(self.keys.control(self.name))
            with self._lock:  # an inline kind's first messages wait until it has started
                await self.on_start()
            # The token comes last: whoever sees it may rely on our subscriptions existing.
            self._declared.append(self.session.liveliness().declare_token(
                self.keys.alive(self.name)))
            tasks = [asyncio.create_task(c) for c in (self._heartbeat(), self._watch_run())]
            for task in tasks:
                task.add_done_callback(self._task_done)
            await self._stopped.wait()
        finally:
            await self._shutdown(tasks)

    async def _shutdown(self, tasks: list[asyncio.Task]) -> None:
        with self._lock:  # a message being handled on zenoh's thread finishes first; none follows
            self._stopping = True
        self._stopped.set()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        try:
            await self.on_stop()
        finally:
            self.stages.save()
            self.recorder.close()
            for entity in reversed(self._declared):
                entity.undeclare()
            self.session.close()


def run_actor(make: type[Actor], ctx: ProcessContext) -> NoReturn:
    """Build the actor of class ``make``, run it until it stops, and end the process: exit code
    0, 1 if it failed, 2 (with one line on stderr) for settings that do not fit its kind."""
    logging.basicConfig(level=logging.WARNING, format=f"%(levelname)s {ctx.name}: %(message)s")
    try:
        actor = make(ctx)
    except SettingsError as err:
        log.error("bad settings: %s", err)
        _end_process(2)
    if orphaned(ctx):  # the launcher died while this process started: there is no run to join
        log.warning("parent %d is gone before the start, stopping", ctx.parent_pid)
        actor.recorder.close()
        _end_process(0)
    (_serve_profiled if os.environ.get(PROFILE_ENV) else _serve)(actor)
    _end_process(1 if actor.error is not None else 0)


def orphaned(ctx: ProcessContext) -> bool:
    """Whether the run's launcher is gone (never, for an actor started by hand, which has none
    to watch); the launcher is this process's parent only when it was started fresh."""
    return ctx.parent_pid is not None and parent_gone(ctx.parent_pid)


def _end_process(code: int) -> NoReturn:
    """End the process now, its logs flushed and its recording closed (:meth:`Actor._shutdown`):
    what would run after this is the libraries' exit hooks, and rerun's, given a viewer that
    went away, has waited many seconds, long after the run ended."""
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


PROFILE_ENV = "EVOMAS_PROFILE"  # a folder: each actor writes <folder>/<name>.prof (cProfile) when it stops
# Set to "asyncio", the actors run on the standard library's event loop instead of uvloop's (the
# default since it cut the world's CPU per lockstep tick in same-minute pairs: docs/design/clock.md).
LOOP_ENV = "EVOMAS_LOOP"


def _runner() -> Any:
    """The event loop's runner: uvloop's, unless ``EVOMAS_LOOP=asyncio``."""
    if os.environ.get(LOOP_ENV) == "asyncio":
        return asyncio.run
    return uvloop.run


def _serve(actor: Actor) -> None:
    _runner()(actor._serve())


def _serve_profiled(actor: Actor) -> None:
    """Serve under cProfile (a developer's switch, off unless ``EVOMAS_PROFILE`` is set)."""
    import cProfile

    profile = cProfile.Profile()
    try:
        profile.runcall(_runner(), actor._serve())
    finally:
        folder = Path(os.environ[PROFILE_ENV])
        folder.mkdir(parents=True, exist_ok=True)  # the README's command names a folder that need not exist
        profile.dump_stats(folder / f"{actor.name.replace('/', '_')}.prof")
