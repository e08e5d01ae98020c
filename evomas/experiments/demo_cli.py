"""The bus demo: a lockstep world and N echo actors, each its own process over Zenoh."""

from __future__ import annotations

import argparse

from evomas.experiments import registry
from evomas.experiments.args import (
    UsageError,
    add_run_options,
    clock_settings,
    positive_float,
    positive_int,
    usage_errors,
)
from evomas.experiments.faults import from_options, supervised
from evomas.experiments.runner import ROUTER, RunOptions, run_experiment
from evomas.experiments.viewer import live_viewer
from evomas.world.demo_settings import DemoWorldSettings


def topology(n_actors: int) -> dict[str, list[str]]:
    """Each demo actor reads nothing but its own area."""
    return {f"demo/{i}": [] for i in range(n_actors)}


def run(ns: argparse.Namespace) -> int:
    topo = topology(ns.actors)
    for kill in ns.kill:
        if kill.name not in topo and kill.name != ROUTER:
            raise UsageError(f"--kill names {kill.name}, not an actor of this run")
    clock = clock_settings(ns, list(topo), ns.ticks)
    with usage_errors():
        policy, faults = from_options(ns, list(topo), ns.ticks, 0, clock)
    world = registry.world(DemoWorldSettings(clock))
    actors = supervised([registry.actor(name) for name in topo], policy, clock)
    with live_viewer(ns) as viewer:
        result = run_experiment("demo", topo, world, actors, RunOptions(recordings=ns.recordings, record=ns.record,
                                                                        kills=faults.schedule(), progress=ns.progress,
                                                                        listen=ns.listen, viewer=viewer,
                                                                        routers=ns.routers, settings_file=ns.resolved,
                                                                        spawn=ns.spawn or ""))
    s = result.summary
    print(f"run {result.run}: {s['ticks']} ticks in {s['wall_s']:.2f} s ({s['clock']}), "
          f"{s['answers']} answers, {s['mismatches']} mismatches, {s['late']} late")
    if result.recording:
        print(f"recording: {result.recording}  (replay: evomas replay {result.recording})")
    return 0 if s["mismatches"] == 0 else 1


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="world + echo actors over the bus (checks every message)")
    p.add_argument("--actors", type=int, default=2, choices=range(1, 65), metavar="N", help='echo actor processes')
    p.add_argument("--ticks", type=positive_int, default=500, help='ticks to run')
    p.add_argument("--period-ms", type=positive_float, default=15.0, help='realtime clock period')
    add_run_options(p)
    p.set_defaults(func=run)
