"""Failures and comparison on the kernel, and evolved coefficients deployed to the joint processes."""

import numpy as np
import pytest

from evomas.agents.ga_ops import initial_population
from evomas.agents.humanoid.coefficients import Coefficients
from evomas.experiments.cli import build_parser
from evomas.experiments.humanoid.evolve import targets
from evomas.experiments.humanoid.humanoid_cli import coefficients, run_body, target_path
from evomas.experiments.humanoid.humanoid_kernel import Humanoid, RolloutOptions, rollout
from evomas.experiments.humanoid.robustness import compare, failure_masks, failures

pytestmark = pytest.mark.timeout(300)


def test_failure_masks_lock_distinct_joints_and_repeat():
    masks = failure_masks(3, 2, 10, 22)
    assert masks.shape == (10, 22) and np.all(masks.sum(axis=1) == 2)
    assert np.array_equal(masks, failure_masks(3, 2, 10, 22)) and len({m.tobytes() for m in masks}) > 5


def test_locked_joints_stay_still_and_failures_count_reached_targets():
    h = Humanoid()
    sets = {"uniform": Coefficients.uniform(h.tree.agents)}
    points = targets("random7", 2)
    rows = failures(h, sets, points, [0, 2], 3, 1, 300)
    none = compare(h, sets, points, 300)[0]
    assert rows[0]["reached_share"] == none["reach_rate"] and rows[1]["draws"] == 3
    held = failure_masks(1, 2, 1, 22)
    out = rollout(h, h.start(1), points[:1], np.ones((1, 22)), np.ones((1, 22)), 100,
                  RolloutOptions(held=held, trace=True))
    assert np.ptp(out.q[:, 0, held[0]], axis=0).max() == 0.0 and np.ptp(out.q[:, 0], axis=0).max() > 0.01


@pytest.mark.processes
def test_a_coefficients_file_deployed_to_the_joint_processes_equals_the_kernel(tmp_path):
    from evomas.agents.humanoid.joint_rule import ReachParams
    from evomas.agents.humanoid.joint_tree import BodySpec
    from evomas.experiments.humanoid.humanoid_cli import body_world
    agents = Humanoid().tree.agents
    genes = np.abs(initial_population(9, 1)[0])  # an individual as evolve would save it
    Coefficients(agents, genes[:22], genes[22:], {"fitness": "time"}).save(tmp_path / "best.json")
    ns = build_parser().parse_args(["humanoid", "reach", "--no-record", "--no-progress", "--params",
                                    str(tmp_path / "best.json"), "--target", "0.45,0.15,0.9"])
    ticks = 80
    ns.ticks = ticks
    world = body_world(ns, BodySpec(), ReachParams(), target_path(ns), trace_path=str(tmp_path / "t.npz"))
    c = coefficients(ns, Humanoid().tree)
    run_body("humanoid", c, world, ns)
    h = Humanoid()
    kernel = rollout(h, h.start(1), np.array([ns.target]), genes[None, :22], genes[None, 22:], ticks,
                     RolloutOptions(trace=True, until_reached=False))
    actors = np.load(tmp_path / "t.npz")["q"]
    assert np.abs(actors - kernel.q[:, 0]).max() < 1e-9 and np.ptp(actors, axis=0).max() > 0.02
