"""Benchmark of the actor layer against bare zenoh-python, through the same router, same run.

- ``raw_rtt_us``: median round trip of a bare zenoh-python ping-pong (blocking FIFO receive,
  no codec) between two processes through the run's router.
- ``rtt_us``: median round trip between two evomas actors (asyncio shell, strict codec).
- ``msgs_per_s``: one-way messages per second from one actor to another, counted at the
  receiver between its first and last message (``delivered`` says how many arrived).
- ``bound_rtt_us`` (``--bound``): the same two actors' round trip with the codec removed (each
  side puts the bytes it got, or a ready-made payload): what the asyncio shell alone costs on top
  of bare zenoh (zenoh's callback thread, the hand-off to the event loop, the put), and
  ``bound_rtt_ratio``, that over ``raw_rtt_us``; with ``--gap-ms``, ``bound_rtt_p99_us`` too.
- ``*_p99_us``, ``rtt_max_us``: the tails; ``rtt_p99_ratio``, the actors' p99 over bare's.
  ``--gap-ms 15`` idles between round trips as a realtime clock does: measured here, the tails
  then grow to tens of ms for bare zenoh too (an OS socket pair stays under 1 ms), which is
  what the realtime clock's late actions are.

Usage: ``python bench/bench_bus.py [--rounds 2000] [--flood 100000] [--gap-ms 0] [--repeat 3] [--bound]
[--listen tcp/H:P]``; the last line is JSON: every figure the median of ``--repeat`` runs (each
with a router of its own: bare zenoh first, then the actors).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import zenoh
from spread import medians, rounded

from evomas.bus.actor import Actor, run_actor
from evomas.bus.codec import Message, encode
from evomas.bus.keys import Keys
from evomas.bus.launcher import ActorSpec, Launcher
from evomas.bus.messages import DEMO_ACT, DEMO_TICK
from evomas.bus.routing.config import Endpoint, client_config
from evomas.bus.session import parse_context

PING, PONG = "bench/ping", "bench/pong"
BOUND_PING, BOUND_PONG = "bench/bping", "bench/bpong"
TOPOLOGY = {PING: [PONG], PONG: [PING], BOUND_PING: [BOUND_PONG], BOUND_PONG: [BOUND_PING]}


@dataclass(frozen=True)
class BenchSettings:
    """The ping-pong pair: ``role`` (a key of ``ROLES``), the ``peer``'s name; the ping's rounds,
    flood size, idle gap (s) between round trips and result file."""

    role: str
    peer: str
    rounds: int = 0
    flood: int = 0
    gap_s: float = 0.0
    out: str = ""


class PongActor(Actor):
    """Answers every ping; counts a flood and reports its rate when the flood ends."""

    Settings = BenchSettings
    inline = True  # it answers as a robot does

    async def on_start(self) -> None:
        self.subscribe(self.keys.act(self.settings.peer))
        self.flood_count, self.first = 0, 0.0

    def on_message(self, key: str, msg: Message) -> None:
        if msg.type == "demo_tick":
            self.publish(self.keys.act(self.name), msg.tick, DEMO_TICK(value=msg.body.value))
        elif msg.body.name == "flood":
            self.first = self.first or time.perf_counter()
            self.flood_count += 1
            self.last = time.perf_counter()
        else:  # end of flood
            rate = (self.flood_count - 1) / max(self.last - self.first, 1e-9)
            self.publish(self.keys.act(self.name), self.flood_count, DEMO_ACT(value=rate, name="end"))


class PingActor(Actor):
    """Measures round trips, then floods; writes its figures to ``BenchSettings.out``."""

    Settings = BenchSettings

    async def on_start(self) -> None:
        self.subscribe(self.keys.act(self.settings.peer))
        self.watch_liveliness(self.keys.alive(self.settings.peer))
        self.reply = asyncio.Event()
        self.pong_alive = asyncio.Event()
        self.result: dict = {}
        asyncio.create_task(self.measure()).add_done_callback(self._task_done)

    def on_liveliness(self, name: str, alive: bool) -> None:
        if alive:
            self.pong_alive.set()

    def on_message(self, key: str, msg: Message) -> None:
        if msg.type == "demo_act":
            self.result.update(msgs_per_s=msg.body.value, delivered=msg.tick)
        self.reply.set()

    async def round_trip(self, i: int) -> float:
        self.reply.clear()
        start = time.perf_counter()
        self.publish(self.keys.act(self.name), i, DEMO_TICK(value=float(i)))
        await self.reply.wait()
        return time.perf_counter() - start

    async def measure(self) -> None:
        await asyncio.wait_for(self.pong_alive.wait(), 30)
        await asyncio.sleep(0.3)
        p = self.settings
        rtts = []
        for i in range(p.rounds + 200):
            rtts.append(await self.round_trip(i))
            if p.gap_s:
                await asyncio.sleep(p.gap_s)
        rtts = rtts[200:]
        key = self.keys.act(self.name)
        for i in range(p.flood):
            self.publish(key, i, DEMO_ACT(value=0.0, name="flood"))
            if i % 2000 == 0:
                await asyncio.sleep(0)  # let the heartbeat run
        self.reply.clear()
        self.publish(key, 0, DEMO_ACT(value=0.0, name="end"))
        await asyncio.wait_for(self.reply.wait(), 60)
        q = statistics.quantiles(rtts, n=100)
        self.result.update(rtt_us=statistics.median(rtts) * 1e6, rtt_p99_us=q[98] * 1e6, rtt_max_us=max(rtts) * 1e6,
                           sent=p.flood)
        Path(p.out).write_text(json.dumps(self.result))
        self.stop()


class BoundPong(PongActor):
    """The pong with the codec removed: every ping's bytes are put back as they came."""

    def on_raw(self, key: str, payload: bytes) -> bool:
        if key != self.keys.act(self.settings.peer):
            return False
        self.send_raw(self.keys.act(self.name), payload)
        return True


class BoundPing(PingActor):
    """The ping with the codec removed: a ready-made payload out, any answer's bytes a reply."""

    async def on_start(self) -> None:
        self.payload = encode(self.ctx.run, 1, DEMO_TICK(value=1.0))
        await super().on_start()

    def on_raw(self, key: str, payload: bytes) -> bool:
        if key != self.keys.act(self.settings.peer):
            return False
        self.reply.set()
        return True

    async def round_trip(self, i: int) -> float:
        self.reply.clear()
        start = time.perf_counter()
        self.send_raw(self.keys.act(self.name), self.payload)
        await self.reply.wait()
        return time.perf_counter() - start


ROLES = {"ping": PingActor, "pong": PongActor, "bound_ping": BoundPing, "bound_pong": BoundPong}


def raw_pong(endpoint: str, user: str, password: str, run: str, rounds: int) -> None:
    keys = Keys(run)
    with zenoh.open(client_config(Endpoint(endpoint), user, password)) as session:
        sub = session.declare_subscriber(keys.act(PING) + "/raw")
        print("ready", flush=True)
        for _ in range(rounds):
            session.put(keys.act(PONG) + "/raw", sub.recv().payload)


def raw_ping(session: zenoh.Session, run: str, rounds: int, gap_s: float = 0.0) -> tuple[float, float]:
    keys = Keys(run)
    sub = session.declare_subscriber(keys.act(PONG) + "/raw")
    time.sleep(0.3)
    payload = encode(run, 1, DEMO_TICK(value=1.0))
    rtts = []
    for _ in range(rounds):
        start = time.perf_counter()
        session.put(keys.act(PING) + "/raw", payload)
        sub.recv()
        rtts.append(time.perf_counter() - start)
        if gap_s:
            time.sleep(gap_s)
    sub.undeclare()
    rtts = rtts[200:]
    return statistics.median(rtts) * 1e6, statistics.quantiles(rtts, n=100)[98] * 1e6


def measure_raw(launcher: Launcher, rounds: int, gap_s: float = 0.0) -> tuple[float, float]:
    pw = launcher.passwords
    # one JSON argument: a password may begin with "-", which argparse would take for an option
    pong = subprocess.Popen([sys.executable, __file__, "--raw-pong", json.dumps(
        [launcher.endpoint.locator, "world", pw["world"], launcher.run, rounds + 200])],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert pong.stdout.readline().strip() == "ready"
        with zenoh.open(client_config(launcher.endpoint, "launcher", pw["launcher"])) as s:
            return raw_ping(s, launcher.run, rounds + 200, gap_s)
    finally:
        pong.wait(30)


def ping_pong(launcher: Launcher, names: tuple[str, str], rounds: int, flood: int, gap_s: float,
              role: str = "") -> dict:
    """Round trips (then a flood) between the actors ``names`` (ping, pong) of kind ``role``
    ("" or "bound_"); returns the ping's figures."""
    ping, pong = names
    out = Path(f"/tmp/evomas-bench-{uuid.uuid4().hex[:6]}.json")
    launcher.spawn(ActorSpec(pong, __file__, BenchSettings(role + "pong", ping)))
    launcher.spawn(ActorSpec(ping, __file__, BenchSettings(role + "ping", pong, rounds, flood, gap_s, str(out))))
    launcher.wait_exit(ping, 300)
    result = json.loads(out.read_text())
    out.unlink()
    return result


def measure(ns: argparse.Namespace) -> dict:
    """One repeat: the bare round trips, then the actors' (and with ``--bound`` the bound
    actors'), through one router."""
    listen = Endpoint.parse(ns.listen) if ns.listen else None
    with Launcher(f"bench-{uuid.uuid4().hex[:6]}", TOPOLOGY, record=False, listen=listen) as launcher:
        raw, raw_p99 = measure_raw(launcher, ns.rounds, ns.gap_ms / 1e3)
        result = ping_pong(launcher, (PING, PONG), ns.rounds, ns.flood, ns.gap_ms / 1e3)
        if ns.bound:
            bound = ping_pong(launcher, (BOUND_PING, BOUND_PONG), ns.rounds, 0, ns.gap_ms / 1e3, "bound_")
            result.update(bound_rtt_us=bound["rtt_us"], bound_rtt_ratio=bound["rtt_us"] / raw,
                          **({"bound_rtt_p99_us": bound["rtt_p99_us"]} if ns.gap_ms else {}))
    result.update(raw_rtt_us=raw, raw_rtt_p99_us=raw_p99, rtt_ratio=result["rtt_us"] / raw,
                  rtt_p99_ratio=result["rtt_p99_us"] / raw_p99)
    return result


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=2000)
    ap.add_argument("--flood", type=int, default=100_000)
    ap.add_argument("--gap-ms", type=float, default=0.0, help="idle time between round trips")
    ap.add_argument("--repeat", type=int, default=3, help="repeats; every figure is their median")
    ap.add_argument("--bound", action="store_true", help="also the actors' round trip with the codec removed")
    ap.add_argument("--raw-pong", type=json.loads, help="(internal) [locator, user, password, run, rounds]")
    ap.add_argument("--listen", help="router endpoint (default: a Unix socket), e.g. tcp/127.0.0.1:7447")
    ns, rest = ap.parse_known_args()
    if ns.raw_pong:
        endpoint, user, password, run, rounds = ns.raw_pong
        return raw_pong(endpoint, user, password, run, rounds)
    runs = [measure(ns) for _ in range(ns.repeat)]
    print(json.dumps(rounded(medians(runs), 2)))


if __name__ == "__main__":
    if "--name" in sys.argv:
        ctx = parse_context()
        run_actor(ROLES[ctx.params["role"]], ctx)
    main()
