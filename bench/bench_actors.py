"""Where a tick goes: CPU per tick of each kind of process against bare zenoh-python's own cost.

Measured in one run, on this machine:

- ``bare_cpu_us_per_msg``: the CPU (utime + stime from ``/proc``, start-up excluded) that a
  plain zenoh-python process spends per message it receives and answers through the run's
  router (no codec, no asyncio), measured "in the same run and under
  the same load": through the swarm's router while the swarm goes on, right after the timed
  window (``bare_loaded_*``, the same figure; ``bare_loaded_rtt_us``, the round trip seen by
  its partner). ``bare_alone_*``: the same echo on a quiet machine before the swarm starts
  (its CPU per message differs by a third either way here: an idle core's wake-up costs, and
  so does sharing the cores); ``*_to_bare_alone``, ``world_to_bound_alone`` against it;
- a lockstep swarm of 4 robots (``--robots``; ``--ticks`` timed after ``--warm``): ``cpu_ms_per_tick_robot``
  (mean over the robots), ``_world`` and ``_router``, the world's and robot 0's split by thread
  (``cpu_ms_per_tick_world_main``: its event loop, ``_zenoh``: zenoh's runtime, ``_callbacks``:
  zenoh-python's callback threads; the same for ``robot``), and each against its bound
  (``*_to_bare``: a robot receives and answers one message a tick, the world 4, plus 0.1 ms of
  physics in the target); ``realtime_factor_4`` (``_N`` with ``--robots N``);
- ``--bound``: the same swarm with ``bound_robot.BoundRobot`` robots (rule and strict codec
  removed: ``bound_*``), and ``bound_echo_world_cpu_ms_per_tick``, a world with no physics
  (``evomas.world.demo_world``) ticking 4 echo actors: what the world's clock and messages cost alone;
- with ``EVOMAS_STAGES`` on, a second run of the same swarm: per process kind the p50/p99 of
  each stage of a message's path (:mod:`evomas.bus.stages`) and ``deliveries_per_tick``.

Usage: ``python bench/bench_actors.py [--ticks 3000] [--repeat 3]``; the last line is JSON
(medians of ``--repeat``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import replace
from pathlib import Path

import zenoh
from spread import medians, merged, rounded

from evomas.bus import stages
from evomas.bus.keys import Keys, robot_name
from evomas.bus.launcher import ActorSpec, Launcher
from evomas.bus.routing.config import Endpoint, client_config
from evomas.experiments import cores
from evomas.experiments.runner import START_PER_PROCESS_S, START_S
from evomas.experiments.swarm.swarm_cli import swarm_run
from evomas.world.clock import ClockSettings
from evomas.world.demo_world import DemoWorldSettings
from evomas.world.swarm.swarm_actor import SwarmWorldSettings
from evomas.world.swarm.swarm_world import SwarmSettings

CLK_TCK = os.sysconf("SC_CLK_TCK")
CYCLE_S = 0.015
ROBOTS = 4
BOUND_ROBOT = str(Path(__file__).with_name("bound_robot.py"))


def answered(summary: dict, actors: int) -> dict:
    """``summary`` of a lockstep run, refused unless every one of ``actors`` answered every tick:
    a run whose actors crashed ticks on without them and would flatter its cycles per second."""
    if summary["answers"] < summary["ticks"] * actors:
        raise RuntimeError(f"{summary['answers']} answers for {summary['ticks']} ticks x {actors} actors: "
                           "some actors did not answer (crashed?), the figure would be meaningless")
    return summary


def cpu_s(pid: int) -> float:
    """utime + stime of process ``pid`` (all its threads), seconds."""
    return cpu_s_of(Path(f"/proc/{pid}/stat"))


def bare_pong(endpoint: str, password: str, run: str, rounds: int) -> None:
    """The bare echo: answer ``rounds`` messages with plain zenoh-python, then wait for the end."""
    keys = Keys(run)
    with zenoh.open(client_config(Endpoint(endpoint), "world", password)) as session:
        sub = session.declare_subscriber(keys.act("demo/1"))
        print("ready", flush=True)
        for _ in range(rounds):
            session.put(keys.act("demo/0"), sub.recv().payload)
        sys.stdin.readline()  # stay alive until the partner has read our CPU


def bare(launcher: Launcher, rounds: int, warm: int = 300) -> tuple[float, float]:
    """(CPU us per message of the bare echo, round trip p50 us)."""
    # one JSON argument: a password may begin with "-", which argparse would take for an option
    pong = subprocess.Popen([sys.executable, __file__, "--bare-pong", json.dumps(
        [launcher.endpoint.locator, launcher.passwords["world"], launcher.run, rounds + warm])],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert pong.stdout.readline().strip() == "ready"
        keys = Keys(launcher.run)
        with zenoh.open(client_config(launcher.endpoint, "launcher", launcher.passwords["launcher"])) as s:
            sub = s.declare_subscriber(keys.act("demo/0"))
            time.sleep(0.3)
            rtts = []
            for i in range(rounds + warm):
                if i == warm:
                    before = cpu_s(pong.pid)
                start = time.perf_counter()
                s.put(keys.act("demo/1"), b"x" * 64)
                sub.recv()
                rtts.append(time.perf_counter() - start)
            spent = cpu_s(pong.pid) - before
            sub.undeclare()
        return spent / rounds * 1e6, statistics.median(rtts[warm:]) * 1e6
    finally:
        pong.stdin.close()
        pong.wait(30)


def sample(launcher: Launcher, names: list[str]) -> dict[str, float]:
    return {name: cpu_s(launcher.pid(name)) for name in names}


def thread_kind(pid: int, tid: str) -> str:
    """``main`` (the event loop), ``callbacks`` (zenoh-python's Python threads that run the
    subscriber callbacks) or ``zenoh`` (its runtime's threads)."""
    if tid == str(pid):
        return "main"
    return "callbacks" if Path(f"/proc/{pid}/task/{tid}/comm").read_text().startswith("python") else "zenoh"


def threads_s(pid: int) -> dict[str, float]:
    """utime + stime of process ``pid`` per :func:`thread_kind`, seconds."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            kind, spent = thread_kind(pid, task.name), cpu_s_of(task / "stat")
        except OSError:  # a thread that ended meanwhile
            continue
        out[kind] = out.get(kind, 0.0) + spent
    return out


def cpu_s_of(stat: Path) -> float:
    fields = stat.read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def swarm(ticks: int, warm: int, stage_dir: str = "", bound: bool = False, robots: int = ROBOTS,
          bare_rounds: int = 0) -> dict:
    """One lockstep run of ``robots`` robots: CPU per tick per process kind over the timed window;
    ``bound``: with ``bound_robot.BoundRobot`` instead of the robots; ``bare_rounds``: after the
    timed window, while the swarm goes on, :func:`bare` through the same router
    (``bare_loaded_*``: the baseline under the same load), after which the run is cut short."""
    names = tuple(robot_name(i) for i in range(robots))
    budget = warm + ticks + (10**6 if bare_rounds else 100)  # the swarm runs on until the bare echo is done
    plan = swarm_run(SwarmWorldSettings(ClockSettings(names, max_ticks=budget), robots, 1,
                                        SwarmSettings(), until_converged=False))
    if bound:
        plan = replace(plan, robots=[ActorSpec(n, BOUND_ROBOT) for n in names])
    if stage_dir:
        os.environ[stages.ENV] = stage_dir
    try:
        with Launcher(f"bench-{uuid.uuid4().hex[:6]}", plan.topology, record=False) as launcher:
            for spec in (plan.world, *plan.robots):
                launcher.spawn(spec)
            launcher.wait_alive(["world", *names], START_S + START_PER_PROCESS_S * len(names))
            procs = ["world", "router", *names]
            launcher.wait_for(lambda: launcher.tick >= warm, 120, 0.001)
            split = ("world", names[0])
            t0, c0, w0 = launcher.tick, sample(launcher, procs), time.perf_counter()
            s0 = {n: threads_s(launcher.pid(n)) for n in split}
            launcher.wait_for(lambda: launcher.tick >= warm + ticks, 300, 0.001)
            t1, c1, w1 = launcher.tick, sample(launcher, procs), time.perf_counter()
            s1 = {n: threads_s(launcher.pid(n)) for n in split}
            loaded = bare(launcher, bare_rounds) if bare_rounds else None
            if loaded is None:
                launcher.wait_exit("world", 120)
    finally:
        os.environ.pop(stages.ENV, None)
    per_tick = {n: (c1[n] - c0[n]) / (t1 - t0) * 1e3 for n in procs}
    threads = {f"cpu_ms_per_tick_{n.split('/')[0]}_{kind}": (s1[n][kind] - s0[n].get(kind, 0.0)) / (t1 - t0) * 1e3
               for n in split for kind in ("main", "zenoh", "callbacks") if kind in s1[n]}
    bare_loaded = {"bare_loaded_cpu_us_per_msg": loaded[0], "bare_loaded_rtt_us": loaded[1]} if loaded else {}
    return {"cpu_ms_per_tick_robot": statistics.mean(per_tick[n] for n in names),
            "cpu_ms_per_tick_world": per_tick["world"], "cpu_ms_per_tick_router": per_tick["router"],
            f"realtime_factor_{robots}": (t1 - t0) * CYCLE_S / (w1 - w0), **threads, **bare_loaded}


def echo_world(ticks: int, warm: int, robots: int = ROBOTS) -> dict:
    """The world's bound: a lockstep world with no physics (``evomas.world.demo_world``) and ``robots`` echo
    actors, its CPU per tick over the timed window (the clock, the fan-out and the answers alone)."""
    names = tuple(f"demo/{i}" for i in range(robots))
    clock = ClockSettings(names, max_ticks=warm + ticks + 100)
    world = ActorSpec("world", "evomas.world.demo_world", DemoWorldSettings(clock))
    with Launcher(f"bench-{uuid.uuid4().hex[:6]}", {n: [] for n in names}, record=False) as launcher:
        for spec in (world, *(ActorSpec(n, "evomas.agents.echo") for n in names)):
            launcher.spawn(spec)
        launcher.wait_alive(["world", *names], START_S + START_PER_PROCESS_S * len(names))
        launcher.wait_for(lambda: launcher.tick >= warm, 120, 0.001)
        t0, c0 = launcher.tick, cpu_s(launcher.pid("world"))
        launcher.wait_for(lambda: launcher.tick >= warm + ticks, 300, 0.001)
        t1, c1 = launcher.tick, cpu_s(launcher.pid("world"))
        launcher.wait_exit("world", 120)
    return {"echo_world_cpu_ms_per_tick": (c1 - c0) / (t1 - t0) * 1e3}


def stage_table(folder: Path, ticks: int) -> dict:
    """Per process kind: p50/p99 of every stage (the median over processes of a kind)."""
    out: dict[str, float] = {}
    kinds: dict[str, list[dict]] = {}
    for path in folder.glob("*.json"):
        kinds.setdefault(path.stem.split("-")[0], []).append(json.loads(path.read_text()))
    for kind, tables in kinds.items():
        for stage in sorted({s for t in tables for s in t}):
            for q in ("p50_us", "p99_us"):
                out[f"{kind}_{stage}_{q}"] = statistics.median(t[stage][q] for t in tables if stage in t)
    robots = kinds.get("robot", [])
    out["robot_deliveries_per_tick"] = sum(t.get("queue", {}).get("n", 0) for t in robots) / max(ticks, 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--warm", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=2500)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-stages", action="store_true", help="skip the run with the per-stage split")
    ap.add_argument("--bound", action="store_true", help="also the robots' path with the rule and codec removed")
    ap.add_argument("--robots", type=int, default=ROBOTS, help="robots of the swarm runs (the targets are at 4)")
    ap.add_argument("--bare-pong", type=json.loads, help="(internal) [locator, password, run, rounds]")
    ns = ap.parse_args()
    if ns.bare_pong:
        endpoint, password, run, rounds = ns.bare_pong
        return bare_pong(endpoint, password, run, rounds)
    cores.prepare(progress=False)  # the processes load the compiled cores; none compiles them in the timed runs
    runs, bares, bounds = [], [], []
    for _ in range(ns.repeat):
        with Launcher(f"bench-{uuid.uuid4().hex[:6]}", {"demo/0": [], "demo/1": []}, record=False) as launcher:
            bares.append(bare(launcher, ns.rounds))
        runs.append(swarm(ns.ticks, ns.warm, robots=ns.robots, bare_rounds=ns.rounds))
        if ns.bound:
            bounds.append({**swarm(ns.ticks, ns.warm, bound=True, robots=ns.robots),
                           **echo_world(ns.ticks, ns.warm, ns.robots)})
    out = merged(medians(runs), medians(bounds, "bound_") if bounds else {})
    out["bare_alone_cpu_us_per_msg"] = statistics.median(b[0] for b in bares)
    out["bare_alone_rtt_us"] = statistics.median(b[1] for b in bares)
    out["bare_cpu_us_per_msg"] = out["bare_loaded_cpu_us_per_msg"]  # the baseline: under the same load
    for suffix, bare_us in (("", out["bare_cpu_us_per_msg"]), ("_alone", out["bare_alone_cpu_us_per_msg"])):
        out[f"robot_to_bare{suffix}"] = out["cpu_ms_per_tick_robot"] / (bare_us / 1e3)
        out[f"world_to_bound{suffix}"] = out["cpu_ms_per_tick_world"] / (ns.robots * bare_us / 1e3 + 0.1)
    if not ns.no_stages:
        with tempfile.TemporaryDirectory() as folder:
            swarm(ns.ticks, ns.warm, folder, robots=ns.robots)
            out.update(stage_table(Path(folder), ns.warm + ns.ticks + 100))
    print(json.dumps(rounded(out)))


if __name__ == "__main__":
    main()
