"""Benchmark of the swarm: actor runs against real time, and the batch kernel.

- ``realtime_factor_N``: a lockstep run of N robot processes for ``--ticks`` cycles;
  (cycles x 15 ms) / wall time of the world's tick loop (the baseline is real time itself).
- ``late_fraction_16``, ``late_fraction_32``: the realtime clock at 15 ms with 16 (32) robot
  processes; late actions / (cycles x robots).
- ``bound_*`` (``--bound``): ``realtime_factor_32``, ``late_fraction_16`` and ``_32`` with the
  robots replaced by ``bound_robot.BoundRobot`` (each sensing message answered at once with
  "forward", no rule, no strict codec): what the actor layer allows at best on this machine.
  ``bound_echo_realtime_factor_32``: the world's physics removed as well, the demo world
  (``evomas.world.demo_world``) ticking 32 echo actors in lockstep: the clock, the fan-out and the answers
  alone, the bound of ``realtime_factor_32`` with every rule removed.
- ``launch_s_4``: seconds from the run's start to the world's first tick with 4 robots
  (processes started, compiled cores loaded from the cache, every actor alive).
- ``kernel_robot_steps_per_s``: the batch kernel's stepping (``--runs`` runs of ``--kernel-robots``
  robots, default 500 x 10), set-up excluded; ``kernel_ratio`` is that over the 1 M/s target.
  ``kernel_robot_steps_per_s_30``: ``--runs / 5`` runs of 30 robots (robot-robot sensing and
  collisions grow with the group, so big groups step slower). Both after ``WARM_TICKS`` untimed cycles.
- ``kernel_call_ms``: ms per cycle of a batch holding one 2-robot run (the fixed cost of a
  cycle, which the sweep's ``CALL_SLOTS`` stands for).
- ``mesa_robot_steps_per_s``: the same arena and 10 robots in Mesa (``mesa_swarm.py``, needs
  ``pip install -e '.[bench]'``; null without it), stepped in the same run, and
  ``kernel_vs_mesa``, the kernel's rate over it.

Usage: ``python bench/bench_swarm.py [--ticks 2000] [--kernel-only]``; the last line is JSON.
Medians of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np
from bench_actors import BOUND_ROBOT, answered
from spread import Repeats, rounded

from evomas.bus.keys import robot_name
from evomas.bus.launcher import ActorSpec
from evomas.experiments import demo_cli as demo
from evomas.experiments import registry
from evomas.experiments.runner import RunOptions, RunResult, run_experiment
from evomas.experiments.swarm.swarm_cli import swarm_run
from evomas.experiments.swarm.swarm_kernel import SwarmBatch
from evomas.world.clock import ClockSettings
from evomas.world.demo_world import DemoWorldSettings
from evomas.world.swarm.swarm_actor import SwarmWorldSettings
from evomas.world.swarm.swarm_world import SwarmSettings

SETTINGS = SwarmSettings()
CYCLE_S = 0.015
WARM_TICKS = 600


def actor_run(n: int, ticks: int, clock: str, record: bool, bound: bool = False) -> RunResult:
    """``bound``: the robots replaced by ``bound_robot.BoundRobot`` (rule and strict codec removed)."""
    names = tuple(robot_name(i) for i in range(n))
    plan = swarm_run(SwarmWorldSettings(ClockSettings(names, clock, CYCLE_S, max_ticks=ticks), n, 1, SETTINGS,
                                        until_converged=False))
    if bound:
        plan = replace(plan, robots=[ActorSpec(r.name, BOUND_ROBOT) for r in plan.robots])
    with TemporaryDirectory() as tmp:
        result = run_experiment("bench", plan.topology, plan.world, plan.robots,
                                RunOptions(recordings=Path(tmp), record=record, progress=False))
    return result


def realtime_factor(n: int, ticks: int, record: bool, bound: bool = False) -> float:
    s = answered(actor_run(n, ticks, "lockstep", record, bound).summary, n)
    return s["ticks"] * CYCLE_S / s["wall_s"]


def echo_realtime_factor(n: int, ticks: int) -> float:
    """``realtime_factor_N``'s bound with every rule removed: ``n`` echo actors ticked in
    lockstep by the demo world (no physics, no recording)."""
    topology = demo.topology(n)
    world = registry.world(DemoWorldSettings(ClockSettings(tuple(topology), max_ticks=ticks)))
    with TemporaryDirectory() as tmp:
        result = run_experiment("bench", topology, world, [registry.actor(name) for name in topology],
                                RunOptions(recordings=Path(tmp), record=False, progress=False))
    s = answered(result.summary, n)
    return s["ticks"] * CYCLE_S / s["wall_s"]


def late_fraction(n: int, ticks: int, bound: bool = False) -> float:
    s = actor_run(n, ticks, "realtime", False, bound).summary
    return s["late"] / (s["ticks"] * n)


def launch_s(n: int) -> float:
    """Seconds from the run's start to the world's first tick, ``n`` robot processes."""
    return actor_run(n, 10, "lockstep", False).launch_s


def _stepped_s(runs: int, robots: int, ticks: int, warm: int = WARM_TICKS) -> float:
    """Seconds for ``ticks`` cycles of a batch, after ``warm`` untimed ones (the first 300
    cycles are the refractory period: nobody talks yet, so they would flatter the kernel)."""
    batch = SwarmBatch(SETTINGS, np.arange(runs, dtype=np.uint64), np.full(runs, robots))
    for tick in range(warm):
        batch.step(tick)
    start = time.perf_counter()
    for tick in range(warm, warm + ticks):
        batch.step(tick)
    return time.perf_counter() - start


def kernel_rate(runs: int, robots: int, ticks: int) -> float:
    return runs * robots * ticks / _stepped_s(runs, robots, ticks)


def kernel_call_ms(ticks: int) -> float:
    """ms per cycle of a batch of one 2-robot run: numpy's per-call overhead, which a nearly
    empty batch pays every cycle."""
    return _stepped_s(1, 2, ticks) / ticks * 1e3


def _mesa(rep: Repeats, kernel: float) -> dict:
    """Mesa's rate at 10 robots and the kernel's ratio to it (None without Mesa)."""
    try:
        from mesa_swarm import mesa_rate
    except ImportError:
        return {"mesa_robot_steps_per_s": None, "kernel_vs_mesa": None}
    rate = rep.named("mesa_robot_steps_per_s", mesa_rate, 10, 1000)
    return {"mesa_robot_steps_per_s": rate, "kernel_vs_mesa": kernel / rate}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--kernel-robots", type=int, default=10)
    ap.add_argument("--kernel-only", action="store_true", help="skip the actor runs")
    ap.add_argument("--bound", action="store_true",
                    help="also the 32- and 16-robot runs with the robots' rule and codec removed (bound_*)")
    ns = ap.parse_args()

    rep = Repeats(ns.repeat)
    figures = [] if ns.kernel_only else [
        ("realtime_factor_4", realtime_factor, 4, ns.ticks, False),
        ("realtime_factor_4_recorded", realtime_factor, 4, ns.ticks, True),
        ("realtime_factor_32", realtime_factor, 32, ns.ticks // 4, False),
        ("late_fraction_16", late_fraction, 16, ns.ticks // 2),
        ("late_fraction_32", late_fraction, 32, ns.ticks // 4),
        ("launch_s_4", launch_s, 4)]
    if ns.bound and not ns.kernel_only:
        figures += [("bound_realtime_factor_32", realtime_factor, 32, ns.ticks // 4, False, True),
                    ("bound_echo_realtime_factor_32", echo_realtime_factor, 32, ns.ticks // 4),
                    ("bound_late_fraction_16", late_fraction, 16, ns.ticks // 2, True),
                    ("bound_late_fraction_32", late_fraction, 32, ns.ticks // 4, True)]
    figures += [("kernel_robot_steps_per_s", kernel_rate, ns.runs, ns.kernel_robots, 300),
                ("kernel_robot_steps_per_s_30", kernel_rate, ns.runs // 5, 30, 300),
                ("kernel_call_ms", kernel_call_ms, 2000)]
    out: dict = {name: rep.named(name, fn, *args) for name, fn, *args in figures}
    out["kernel_ratio"] = out["kernel_robot_steps_per_s"] / 1e6
    out.update(_mesa(rep, out["kernel_robot_steps_per_s"]))
    out["spread"] = rep.spread
    print(json.dumps(rounded({k: v for k, v in out.items() if v is not None or k.startswith("mesa")})))


if __name__ == "__main__":
    main()
