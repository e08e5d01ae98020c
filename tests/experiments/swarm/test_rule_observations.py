"""A rule's declared observations (rays, robots in reach) and goal: checked at declaration,
computed by the world, given to the rule's step in the kernel and, as optional fields of the
sensing, in lockstep robot processes that equal the kernel with a kill; the stop rule waits for
the rule's goal."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from evomas.agents.swarm.rule import OBSERVATIONS, RobotRule, Sensed
from evomas.agents.swarm.swarm_ops import is_optimal
from evomas.agents.swarm.tables import Event
from evomas.bus.keys import robot_name
from evomas.experiments.runner import Kill, RunOptions, run_experiment
from evomas.experiments.swarm.swarm_cli import RuleProcess, swarm_run
from evomas.experiments.swarm.swarm_kernel import KernelOptions, SwarmBatch, simulate
from evomas.world.clock import ClockSettings
from evomas.world.swarm.arena import ArenaParams
from evomas.world.swarm.swarm_actor import SwarmWorldSettings
from evomas.world.swarm.swarm_world import Observation, SwarmSettings
from tests.experiments.swarm.steer_rule import STEER, SteerParams, new_brains, steer_step

ROOT = Path(__file__).resolve().parents[3]
SMALL = SwarmSettings(ArenaParams(width=1.2, height=1.2, n_obstacles=2), arena_seed=3)


def test_a_rule_may_observe_only_what_the_world_computes():
    with pytest.raises(ValueError, match="observes light: a rule may observe rays, neighbours"):
        RobotRule("blind", SteerParams, new_brains, steer_step, observes=("rays", "light"))


def test_every_observation_is_a_field_of_the_worlds_observation_and_of_the_steps_input():
    assert set(OBSERVATIONS) <= set(Sensed._fields) and set(OBSERVATIONS) <= {f for f in Observation.__annotations__}
    seen = STEER.sensed(Observation(*range(5)), tick=7)
    assert (seen.state, seen.inbox, seen.tick, seen.rays, seen.neighbours) == (0, 2, 7, 3, 4)
    assert RobotRule("plain", SteerParams, new_brains, steer_step).sensed(Observation(*range(5)), 7).rays is None


def test_the_kernel_gives_the_step_the_rays_and_the_robots_in_reach():
    """Two runs of 6 and 3 robots in one batch: the rays within their range, nobody in reach of
    an empty slot, and the brains count exactly the neighbours each step was given."""
    batch = SwarmBatch(SMALL, np.array([4, 5]), np.array([6, 3]), rule=STEER, params=SteerParams())
    given = 0
    for tick in range(400):
        rays, near = batch.obs.rays, batch.obs.neighbours
        assert rays.shape == (2, 6, 7) and near.shape == (2, 6)
        assert (rays <= 0.1 + 1e-12).all() and (rays > -0.02).all()
        assert (near[1, 3:] == 0).all() and (near.max(axis=1) <= [5, 2]).all()
        given += int(near.sum())
        batch.step(tick)
    assert given > 0 and batch.brain.heard.sum() == given
    assert batch.brain.turns.sum() > 0


def test_the_stop_rule_waits_for_every_live_robot_to_carry_the_rules_goal():
    """Converged at the first tick after which every robot has met another (its goal), not at
    the chapter's optima, which it never carries."""
    seeds, counts = np.array([7, 9]), np.array([5, 5])
    batch, met_at = SwarmBatch(SMALL, seeds, counts, rule=STEER), np.full(2, -1)
    for tick in range(3000):
        batch.step(tick)
        done = (batch.brain.chrom[..., 0] >= 0).all(axis=1)
        met_at = np.where((met_at < 0) & done, tick + 1, met_at)
        if (met_at > 0).all():
            break
    assert (met_at > 1).all(), met_at
    np.testing.assert_array_equal(simulate(SMALL, seeds, 5, 3000, KernelOptions(rule=STEER)).converged, met_at)
    assert (simulate(SMALL, seeds, 5, 600, KernelOptions(rule=replace(STEER, goal=is_optimal))).converged == -1).all()


@pytest.mark.processes
@pytest.mark.timeout(120)
def test_lockstep_robots_of_a_rule_that_observes_rays_equal_the_kernel_with_a_kill(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    seed, ticks, when = 2, 600, 250
    names = tuple(robot_name(i) for i in range(4))
    plan = swarm_run(SwarmWorldSettings(ClockSettings(names, max_ticks=ticks), 4, seed, SMALL, False,
                                        str(tmp_path / "trace.npz")),
                     RuleProcess("tests.experiments.swarm.steer_rule:STEER",
                                 module="tests.experiments.swarm.steer_rule"))
    result = run_experiment("steer", plan.topology, plan.world, plan.robots, RunOptions(recordings=tmp_path / "rec",
                                                                                        progress=False,
                                                                                        kills=[Kill("robot/1", when)]))
    actors = np.load(tmp_path / "trace.npz")
    kernel = simulate(SMALL, [seed], 4, ticks, KernelOptions(trace=True, kills=[(0, 1, when)], rule=STEER))
    assert result.summary["dead"] == [[when, "robot/1"]]
    for part in ("pos", "heading", "chrom", "event"):
        np.testing.assert_array_equal(actors[part], np.array(kernel.trace[part]), err_msg=part)
    assert result.summary["crossovers"] == kernel.crossovers[0] > 0  # the robots in reach, added up
    assert result.summary["mutations"] == kernel.mutations[0] > 0  # the cycles spent turning away
    live = [i for i in range(4) if i != 1]
    assert result.summary["optimal"] == {robot_name(i): bool(STEER.goal(kernel.chrom[0, i])) for i in live}
    assert (np.array(kernel.trace["event"]) == Event.ADOPTED).any()
