"""A study on a real Dask cluster (a scheduler and two workers, each its own process on
loopback) equals the same study run locally, also when a worker is killed midway."""

import os
import signal
import threading
import time

import numpy as np
import pytest

from evomas.experiments import pool
from evomas.experiments.swarm import study
from evomas.world.swarm.swarm_world import SwarmSettings

pytestmark = [pytest.mark.processes, pytest.mark.timeout(300)]
POINTS = study.sample([study.Axis.parse("robot.k=1,2,3"), study.Axis.parse("robot.refractory=150,300")], "grid", 0,
                      0)
PLAN = study.Plan((2, 3), 2, 2500, 5)


def _kill_after_first_point(folder, worker, stored_then, timeout_s=120.0):
    """SIGKILL ``worker`` once the first point is stored; ``stored_then`` gets the count then."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not list((folder / "points").glob("*.json")):
        time.sleep(0.02)
    os.kill(worker.pid, signal.SIGKILL)
    stored_then.append(len(list((folder / "points").glob("*.json"))))


def test_a_study_on_a_dask_cluster_survives_a_killed_worker_and_equals_the_local_one(tmp_path):
    with pool.loopback_cluster(tmp_path) as (address, workers):
        stored_then = []
        killer = threading.Thread(target=_kill_after_first_point, args=(tmp_path / "dask", workers[0], stored_then))
        killer.start()
        remote, ran = study.run_study(SwarmSettings(), POINTS, PLAN, tmp_path / "dask",
                                      pool.Dispatch(scheduler=address, progress=False), chunks=2)
        killer.join(timeout=130)
        assert workers[0].wait(timeout=10) == -signal.SIGKILL and workers[1].poll() is None
    assert 1 <= stored_then[0] < len(POINTS), "the worker must die with points still to run"
    assert ran == len(POINTS) == len(list((tmp_path / "dask" / "points").glob("*.json")))
    local, _ = study.run_study(SwarmSettings(), POINTS, PLAN, tmp_path / "local", pool.Dispatch(progress=False))
    assert remote == local  # every point whole, its runs those of the local study whatever ran where
    assert all(len(p["rows"]) == len(PLAN.sizes) * PLAN.runs for p in remote)


def test_a_scheduler_that_does_not_answer_is_one_line(monkeypatch):
    monkeypatch.setenv("EVOMAS_SCHEDULER_TIMEOUT_S", "1")
    with pytest.raises(ValueError, match="no Dask scheduler answers at tcp://127.0.0.1:9"):
        list(pool.run_tasks(len, [("x",)], scheduler="tcp://127.0.0.1:9"))


def test_a_landscape_and_an_evolution_on_the_cluster_equal_the_local_ones(tmp_path):
    from dataclasses import replace

    from evomas.experiments.humanoid.evolve import EvolveSettings, evolve
    from evomas.experiments.swarm.landscape import landscape_rows, near_optima

    small = EvolveSettings(population=6, generations=2, cycles=60, targets="random7", workers=2)
    chroms, seeds = near_optima()[:6], np.arange(2)
    local_rows = landscape_rows(SwarmSettings(), chroms, 2, seeds, 300)
    local_history, local_best, _ = evolve(small)
    with pool.loopback_cluster(tmp_path) as (address, _):
        with pool.Pool(address, 3) as cluster:
            assert landscape_rows(SwarmSettings(), chroms, 2, seeds, 300, cluster) == local_rows
            assert {host for _, host in cluster.seen} and len(cluster.seen) == 3
        history, best, _ = evolve(replace(small, scheduler=address))
    assert [h["best"] for h in history] == [h["best"] for h in local_history]
    assert np.array_equal(best, local_best)


@pytest.mark.parametrize("command", [
    ["study", "--vary", "robot.k=1,2", "--robots", "2", "--runs", "1", "--budget", "100"],
    ["sweep", "--robots", "2", "--runs", "1", "--budget", "100"],
    ["landscape", "--seeds", "1", "--ticks", "10"],
    ["humanoid", "evolve", "--generations", "1", "--population", "4", "--cycles", "10"],
], ids=["study", "sweep", "landscape", "evolve"])
def test_every_command_with_a_scheduler_that_does_not_answer_exits_2_in_one_line(tmp_path, monkeypatch, capsys,
                                                                                 command):
    from evomas.experiments import cli

    monkeypatch.setenv("EVOMAS_SCHEDULER_TIMEOUT_S", "1")
    handlers = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGPIPE)}  # cli.main sets both
    try:
        with pytest.raises(SystemExit) as end:
            cli.main([*command, "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9", "--no-progress"])
    finally:
        for number, handler in handlers.items():
            signal.signal(number, handler)
    assert end.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("evomas: error: no Dask scheduler answers at")
    assert not (tmp_path / "out" / "points").exists() or not list((tmp_path / "out" / "points").iterdir())
