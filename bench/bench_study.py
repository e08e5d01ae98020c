"""A parameter study of at least 100 points on a real Dask cluster against the same study run
locally, with a worker killed midway.

- ``points``: the study's points (a grid over ``robot.k`` and ``robot.refractory``, each a
  small sweep: ``--sizes`` robots, ``--runs`` runs each, ``--budget`` cycles);
- ``local_s``: the study in two local worker processes (the baseline);
- ``dask_s``: the same study through ``dask scheduler`` and two ``dask worker`` processes on
  loopback, one of which is SIGKILLed once a third of the points are stored; ``dask_to_local``
  is their ratio;
- ``equal``: every stored point of the Dask study equals the local one; ``stored``: points on
  disk after the Dask study (each once: ``lost`` = points - stored);
- ``tasks_run``: tasks the cluster ran (at least the points; a task of the killed worker runs
  again elsewhere), ``cpu_s_parent``: this process's CPU over both studies.

Usage: ``python bench/bench_study.py [--grid 10] [--budget 2000]``; the last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import tempfile
import threading
import time
from pathlib import Path

from evomas.experiments import cores, pool
from evomas.experiments.swarm import study
from evomas.world.swarm.swarm_world import SwarmSettings


def _kill_when(folder: Path, count: int, worker, at: list[int]) -> None:
    """SIGKILL ``worker`` once ``count`` points are stored under ``folder``."""
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and len(list((folder / "points").glob("*.json"))) < count:
        time.sleep(0.05)
    os.kill(worker.pid, signal.SIGKILL)
    at.append(len(list((folder / "points").glob("*.json"))))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=10, help="values per setting: grid x grid points")
    ap.add_argument("--sizes", default="2,3")
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--budget", type=int, default=2000)
    ns = ap.parse_args()
    cores.prepare(progress=False)
    axes = [study.Axis("robot.k", tuple(f"{1 + 0.25 * i:g}" for i in range(ns.grid))),
            study.Axis("robot.refractory", tuple(str(100 + 25 * i) for i in range(ns.grid)))]
    points = study.sample(axes, "grid", 0, 0)
    plan = study.Plan(tuple(int(n) for n in ns.sizes.split(",")), ns.runs, ns.budget, 1000)
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        start = time.perf_counter()
        local, _ = study.run_study(SwarmSettings(), points, plan, folder / "local", pool.Dispatch(progress=False))
        local_s = time.perf_counter() - start
        with pool.loopback_cluster(folder) as (address, workers):
            at: list[int] = []
            killer = threading.Thread(target=_kill_when, args=(folder / "dask", len(points) // 3, workers[0], at))
            killer.start()
            start = time.perf_counter()
            with pool.Pool(address, 2) as cluster:
                remote, _ = study.run_study(SwarmSettings(), points, plan, folder / "dask",
                                            pool.Dispatch(progress=False), where=cluster)
            dask_s = time.perf_counter() - start
            killer.join(timeout=60)
        stored = len(list((folder / "dask" / "points").glob("*.json")))
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"points": len(points), "local_s": round(local_s, 2), "dask_s": round(dask_s, 2),
                      "dask_to_local": round(dask_s / local_s, 3), "killed_at_points": at[0] if at else None,
                      "equal": remote == local, "stored": stored, "lost": len(points) - stored,
                      "tasks_run": len(cluster.seen), "cpu_s_parent": round(usage.ru_utime + usage.ru_stime, 2)}))


if __name__ == "__main__":
    main()
