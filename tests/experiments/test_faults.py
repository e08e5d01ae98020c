"""Infrastructure faults are named for what they are: a lost router or world ends the run in one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from evomas.bus.keys import robot_name
from evomas.experiments.runner import RunFailed, RunOptions, run_experiment
from evomas.experiments.swarm.swarm_cli import swarm_run
from evomas.world.clock import FAILOVER_GRACE_S, ClockSettings
from evomas.world.swarm.swarm_actor import SwarmWorldSettings

pytestmark = [pytest.mark.processes, pytest.mark.timeout(180)]


def router_pid(recordings) -> int | None:
    pattern = f"evomas.bus.routing.router {recordings}"
    found = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True).stdout.split()
    return int(found[0]) if found else None


def ticking(rec) -> bool:
    """The run's world has been ticking for a while: its recording part holds more than the
    static arena (a busy machine may take seconds to start a run)."""
    return any(part.stat().st_size > 60_000 for part in rec.glob("*/world.rrd"))


def kill_when(find, rec) -> threading.Thread:
    """SIGKILL the process ``find()`` names once the run in ``rec`` is ticking."""
    def go() -> None:
        end = time.monotonic() + 90
        while not ticking(rec) and time.monotonic() < end:
            time.sleep(0.05)
        if (pid := find()) is not None:
            os.kill(pid, signal.SIGKILL)
    thread = threading.Thread(target=go, daemon=True)
    thread.start()
    return thread


def three_robots():
    names = tuple(robot_name(i) for i in range(3))
    return swarm_run(SwarmWorldSettings(ClockSettings(names, max_ticks=10**6), 3, 1, until_converged=False))


def test_a_lost_router_stops_the_run_and_nobody_is_declared_dead(tmp_path):
    rec = tmp_path / "rec"
    plan = three_robots()
    killer = kill_when(lambda: router_pid(rec.resolve()), rec)
    with pytest.raises(RunFailed, match="the router ended \\(signal 9\\)") as failed:
        run_experiment("swarm", plan.topology, plan.world, plan.robots, RunOptions(recordings=rec, progress=False))
    killer.join(10)
    summary = failed.value.summary
    assert summary["bus_lost_at"] is not None and summary["dead"] == [], "the bus failing is not the robots dying"
    assert summary["ticks"] < 10**6 and "recording so far" in str(failed.value)
    assert list(rec.iterdir()) == [rec / f"{str(failed.value).split()[1].rstrip(':')}.rrd"]  # merged, folder gone


def test_a_lost_world_ends_the_cli_with_one_line_and_exit_code_1(tmp_path):
    rec = tmp_path / "rec"

    def world_pid() -> int | None:
        pids = list(rec.glob("*/pids.json"))
        return json.loads(pids[0].read_text()).get("world") if pids else None
    killer = kill_when(world_pid, rec)
    argv = ["swarm", "--robots", "2", "--no-progress", "--no-until-converged", "--recordings", str(rec)]
    out = subprocess.run([sys.executable, "-m", "evomas.experiments.cli", *argv], capture_output=True, text=True,
                         timeout=120)
    killer.join(10)
    assert out.returncode == 1, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "the world process ended (signal 9)" in lines[0], out.stderr
    assert "Traceback" not in out.stderr and sorted(p.suffix for p in rec.iterdir()) == [".rrd", ".toml"]


def test_a_run_fails_over_to_the_second_router_and_nobody_is_declared_dead(tmp_path):
    """Two routers in a mesh, every client knowing both: SIGKILL the first mid-run and the
    clients fail over; tokens dropped for a moment are not deaths (grace_s), and the run
    completes every tick. Messages in flight at the kill are lost, so a tick may wait up to
    the world's deadline before it goes on."""
    from evomas.experiments.runner import Kill
    from tests.experiments.swarm.test_swarm_actors import swarm_specs

    ticks = 1500
    topology, world, robots = swarm_specs(3, 5, ticks, grace_s=FAILOVER_GRACE_S)
    result = run_experiment("swarm", topology, world, robots, RunOptions(recordings=tmp_path / "rec", progress=False,
                                                                         routers=2, kills=[Kill("router", 500)]))
    s = result.summary
    assert s["ticks"] == ticks and s["dead"] == [] and s["bus_lost_at"] is None
    assert list(result.routers_lost) == [0] and result.routers_lost[0] >= 500
    assert any("router 0 ended" in line for line in result.footer())
    assert s["longest_tick_s"] < 2 * world.settings.clock.deadline_s + 1


def test_an_actor_that_never_comes_alive_fails_the_run_in_one_line(tmp_path, monkeypatch):
    """A process that dies at start (here: no such module) is named with its last log line,
    after the start timeout (shortened here), not as a traceback."""
    import evomas.experiments.runner as runner
    from evomas.bus.launcher import ActorSpec

    monkeypatch.setattr(runner, "START_S", 4.0)
    plan = three_robots()
    robots = [plan.robots[0], ActorSpec("robot/1", "nosuchmodule"), plan.robots[2]]
    with pytest.raises(RunFailed) as err:
        run_experiment("swarm", plan.topology, plan.world, robots, RunOptions(recordings=tmp_path, progress=False,
                                                                              record=False))
    text = str(err.value)
    assert "\n" not in text and "robot/1's last log line" in text and "nosuchmodule" in text
    assert [p for p in tmp_path.iterdir() if p.is_dir()] == []  # no run folder left
