"""mEDEA, a package of its own beside evomas (``examples/medea``): its rule's properties, its
lockstep robot processes equal to the kernel with a kill, and ``evomas medea`` with faults,
installed as pip leaves an editable install (its folder on the path, its distribution's
metadata with the entry point of its own ``pyproject.toml``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from medea.rule import MEDEA, MedeaParams, medea_step, new_brains

from evomas.agents.swarm.rule import Messages, Sensed
from evomas.agents.swarm.tables import STOPPED, Event, Kind
from evomas.bus.keys import robot_name
from evomas.bus.recorder import summarise
from evomas.experiments.runner import Kill, RunOptions, run_experiment
from evomas.experiments.swarm.swarm_cli import RuleProcess, swarm_run
from evomas.experiments.swarm.swarm_kernel import KernelOptions, simulate
from evomas.world.clock import ClockSettings
from evomas.world.swarm.arena import ArenaParams
from evomas.world.swarm.swarm_actor import SwarmWorldSettings
from evomas.world.swarm.swarm_world import SwarmSettings
from tests.examples.installed import installed

PACKAGE = Path(__file__).resolve().parents[2] / "examples" / "medea"  # on the path: conftest.py

pytestmark = pytest.mark.timeout(180)
SMALL = SwarmSettings(ArenaParams(width=1.2, height=1.2, n_obstacles=1))


def _quiet(n: int) -> Messages:
    return Messages.empty((n, 1))


def _heard(genomes: np.ndarray, senders: list[int]) -> Messages:
    """One robot's inbox ``(1, M)``: a beacon from each sender with its genome."""
    m = len(senders)
    return Messages(np.full((1, m), Kind.BEACON.value), np.array([senders]), np.full((1, m), -1), np.zeros((1, m)),
                    genomes[None])


def test_a_robot_that_hears_nobody_in_its_lifetime_has_no_genome_and_stands_still():
    params = MedeaParams(lifetime=50)
    brain = new_brains(params, 7, np.array([0]))
    for tick in range(params.lifetime + 1):
        brain, action, out, event = medea_step(params, brain, Sensed(np.array([0]), np.array([0.004]), _quiet(1), tick))
        if event[0]:
            break
    assert event[0] == Event.IDLE and (brain.chrom == -1).all()
    assert action[0] == STOPPED and out.kind[0] == Kind.NONE
    brain, action, out, event = medea_step(params, brain, Sensed(np.array([0]), np.array([0.0]), _quiet(1), tick + 1))
    assert action[0] == STOPPED and event[0] == 0 and brain.fitness[0] == 0.0


def test_a_robot_takes_one_of_the_genomes_it_heard_each_sender_alike():
    params, senders = MedeaParams(lifetime=20, mutation=0.0), [3, 5, 9]
    genomes = np.array([[0, 1, 2, 3, 0], [1, 1, 1, 1, 1], [2, 2, 3, 3, 0]])
    taken = []
    for seed in range(300):
        brain = new_brains(params, seed, np.array([0]))
        for tick in range(params.lifetime + 1):
            heard = Sensed(np.array([1]), np.array([0.0]), _heard(genomes, senders), tick)
            brain, _, _, event = medea_step(params, brain, heard)
            if event[0]:
                break
        assert event[0] == Event.ADOPTED
        taken.append(int(np.flatnonzero((genomes == brain.chrom[0]).all(axis=1))[0]))
    counts = np.bincount(taken, minlength=3)
    assert (counts > 70).all(), counts  # 100 expected of each; 70 is beyond four standard deviations


def test_a_batch_of_runs_steps_as_each_robot_alone():
    """What makes the actors equal to the kernel: a robot process steps a batch of one."""
    params, runs, n = MedeaParams(lifetime=5, mutation=0.3), 2, 4
    brain = new_brains(params, np.array([[11], [12]]), np.broadcast_to(np.arange(n), (runs, n)))
    draw = np.random.default_rng(0)
    for tick in range(12):
        state, forward = draw.integers(0, 5, (runs, n)), draw.random((runs, n)) * 0.004
        src = np.broadcast_to((np.arange(n) + 1) % n, (runs, n))[..., None]
        inbox = Messages(np.ones((runs, n, 1), np.int64), src.copy(), -np.ones((runs, n, 1), np.int64),
                         np.zeros((runs, n, 1)), draw.integers(0, 4, (runs, n, 1, 5)))
        together = medea_step(params, brain, Sensed(state, forward, inbox, tick))
        for r in range(runs):
            for i in range(n):
                one = type(brain)(*(a[r, i:i + 1] for a in brain))
                box = Messages(*(a[r, i:i + 1] for a in inbox))
                alone = medea_step(params, one, Sensed(state[r, i:i + 1], forward[r, i:i + 1], box, tick))
                for mine, theirs in zip(alone[0], together[0], strict=True):
                    np.testing.assert_array_equal(mine[0], theirs[r, i])
                for k in (1, 3):
                    assert alone[k][0] == together[k][r, i]
        brain = together[0]


def _installed(tmp_path: Path) -> dict[str, str]:
    return installed(PACKAGE, tmp_path / "site")


@pytest.mark.processes
def test_lockstep_medea_robots_equal_the_kernel_with_a_kill(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(PACKAGE), os.environ.get("PYTHONPATH", "")]))
    seed, ticks, when, params = 5, 1500, 700, MedeaParams(lifetime=120, mutation=0.1)
    names = tuple(robot_name(i) for i in range(4))
    plan = swarm_run(SwarmWorldSettings(ClockSettings(names, max_ticks=ticks), 4, seed, SMALL, False,
                                        str(tmp_path / "trace.npz")),
                     RuleProcess("medea.rule:MEDEA", params))
    result = run_experiment("medea", plan.topology, plan.world, plan.robots, RunOptions(recordings=tmp_path / "rec",
                                                                                        progress=False,
                                                                                        kills=[Kill("robot/2", when)]))
    actors = np.load(tmp_path / "trace.npz")
    kernel = simulate(SMALL, [seed], 4, ticks,
                      KernelOptions(trace=True, kills=[(0, 2, when)], rule=MEDEA, params=params))
    assert result.summary["dead"] == [[when, "robot/2"]]
    for part in ("pos", "heading", "chrom", "event"):
        np.testing.assert_array_equal(actors[part], np.array(kernel.trace[part]), err_msg=part)
    events = np.array(kernel.trace["event"])
    assert (events[when:] == Event.ADOPTED).any(), "the window must hold genomes taken after the kill"
    assert result.summary["crossovers"] == kernel.crossovers[0]  # genomes taken, as the summary counts them
    views = summarise(result.recording).views
    assert ("2D", "mEDEA: arena") in views and ("TimeSeries", "share with a genome, share optimal") in views


@pytest.mark.processes
def test_evomas_run_of_medea_toml_runs_eight_robots_with_a_kill_and_chaos(tmp_path):
    evomas = [sys.executable, "-m", "evomas.experiments.cli"]
    done = subprocess.run([*evomas, "run", str(PACKAGE / "medea.toml"), "--", "--ticks", "600", "--kill", "robot/3@300",
                           "--chaos", "kill=6e-4,until=550", "--restart", "on-crash", "--lifetime", "200",
                           "--recordings", str(tmp_path / "rec"), "--no-progress"],
                          env=_installed(tmp_path), capture_output=True, text=True, timeout=150, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("run medea-") and "600 cycles (lockstep)" in done.stdout
    assert "robot/3 died at cycle 300" in done.stdout and "robot/3 restarted at cycle 301" in done.stdout
    assert done.stdout.count(" died at cycle ") >= 2, done.stdout  # the chaos killed others too
    assert len(list((tmp_path / "rec").glob("medea-*.rrd"))) == 1
    (resolved,) = (tmp_path / "rec").glob("medea-*.toml")
    assert "\nlifetime = 200\nmutation = 0.05\n" in resolved.read_text()
    bad = subprocess.run([*evomas, "medea", "--lifetime", "0"], env=_installed(tmp_path / "again"),
                         capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
