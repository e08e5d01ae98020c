"""The humanoid as 22 joint processes over a real router: equal to the kernel, healing a kill."""

from __future__ import annotations

import numpy as np
import pytest

from evomas.agents.humanoid.coefficients import Coefficients
from evomas.agents.humanoid.joint_rule import ReachParams
from evomas.agents.humanoid.joint_tree import BodySpec, hrp2_tree
from evomas.bus.recorder import summarise
from evomas.experiments.cli import build_parser
from evomas.experiments.humanoid.humanoid_cli import body_world, run_body, target_path
from evomas.experiments.humanoid.humanoid_kernel import Humanoid, RolloutOptions, dead_between, rollout
from evomas.world.humanoid.humanoid_actor import BodyWorldSettings

pytestmark = [pytest.mark.processes, pytest.mark.timeout(300)]


def reach_args(recordings, *extra: str):
    return build_parser().parse_args(["humanoid", "reach", "--no-progress", "--recordings", str(recordings), *extra])


def world_settings(ns, ticks: int, trace, until_reached: bool = True) -> BodyWorldSettings:
    ns.ticks, ns.trace = ticks, trace
    return body_world(ns, BodySpec(), ReachParams(), target_path(ns), until_reached=until_reached)


SUMMARY_OF_TOTALS = {"distance": "distance", "path_length": "path", "energy": "energy", "com_margin": "margin",
                     "sole_drift": "drift", "com_excursion": "excursion"}


def assert_summary_is_the_kernels(s: dict, k) -> None:
    """Every figure of the actor run's summary equals the kernel's (one implementation)."""
    assert s["ticks"] == k.steps
    assert s["reached_at"] == (int(k.reached_at[0]) if k.reached_at[0] >= 0 else None)
    for name, field in SUMMARY_OF_TOTALS.items():
        assert s[name] == pytest.approx(float(getattr(k, field)[0]), rel=1e-9, abs=1e-9), name
    assert s["tracking_error"] == pytest.approx(float(k.tracking_error[0]), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("path", [[], ["--compiled-joints"]], ids=["python", "compiled"])
def test_lockstep_joint_processes_equal_the_kernel(tmp_path, path):
    ticks = 300
    ns = reach_args(tmp_path / "rec", "--no-record", *path)
    rng = np.random.default_rng(4)  # non-uniform coefficients, so that every agent's own pair matters
    coeffs = Coefficients(hrp2_tree().agents, rng.uniform(0.5, 1.0, 22), rng.uniform(-0.2, 0.2, 22))  # reaches at 211
    result = run_body("humanoid", coeffs, world_settings(ns, ticks, tmp_path / "t.npz"), ns)
    actors = np.load(tmp_path / "t.npz")["q"]
    h = Humanoid()
    kernel = rollout(h, h.start(1), np.array([ns.target]), coeffs.alpha_target[None], coeffs.alpha_com[None], ticks,
                     RolloutOptions(trace=True))
    assert result.summary["reached_at"] is not None, "the window must hold the reach and its stop"
    assert actors.shape == kernel.q[:, 0].shape and np.abs(actors - kernel.q[:, 0]).max() < 1e-9
    assert np.ptp(actors, axis=0).max() > 0.05, "the window must hold a real motion"
    assert_summary_is_the_kernels(result.summary, kernel.totals)
    assert result.summary["dropped"] == {} and result.summary["late"] == 0


def test_a_moving_target_is_tracked_as_the_kernel_measures_it(tmp_path):
    ticks = 80
    ns = reach_args(tmp_path / "rec", "--no-record", "--path", "circle:0.1", "--period", "60")
    result = run_body("humanoid", Coefficients.uniform(hrp2_tree().agents),
                      world_settings(ns, ticks, tmp_path / "t.npz", until_reached=False), ns)
    h, path = Humanoid(), target_path(ns)
    kernel = rollout(h, h.start(1), lambda t: path.at(t)[None], np.ones((1, 22)), np.ones((1, 22)), ticks,
                     RolloutOptions(until_reached=False))
    assert result.summary["tracking_error"] > 0.01
    assert_summary_is_the_kernels(result.summary, kernel.totals)


def test_a_joint_killed_mid_reach_is_braked_and_bridged(tmp_path):
    ns = reach_args(tmp_path / "rec", "--kill", "joint/LARM_JOINT2@60")
    uniform = Coefficients.uniform(hrp2_tree().agents)
    result = run_body("humanoid", uniform, world_settings(ns, 1500, tmp_path / "t.npz"), ns)
    q = np.load(tmp_path / "t.npz")["q"]
    s = result.summary
    assert s["dead"] == [[60, "joint/LARM_JOINT2"]]
    assert np.ptp(q[60:, 10]) == 0.0 and np.ptp(q[:61, 10]) > 0.01  # braked from the kill on, moving before
    assert s["reached_at"] is not None and s["distance"] < 0.01 and s["com_margin"] > 0
    assert np.ptp(q[60:], axis=0).max() > 0.05, "the other joints kept reaching"
    h, forever = Humanoid(), 10**9
    kernel = rollout(h, h.start(1), np.array([ns.target]), np.ones((1, 22)), np.ones((1, 22)), 1500,
                     RolloutOptions(trace=True,
                                    dead=dead_between(22, [(hrp2_tree().agents.index("LARM_JOINT2"), 60, forever)])))
    assert q.shape == kernel.q[:, 0].shape and np.abs(q - kernel.q[:, 0]).max() < 1e-9  # the bridge is exact
    summary = summarise(result.recording)
    assert {"/body/links", "/body/com", "/series/distance", "/events"} <= set(summary.entities)
    assert ("3D", "body") in summary.views and ("TextLog", "events") in summary.views  # the blueprint came along


@pytest.mark.parametrize("path", [[], ["--compiled-joints"]], ids=["python", "compiled"])
def test_joints_killed_and_restarted_equal_the_kernel_braking_them_while_dead(tmp_path, path):
    """--chaos every=40 with --restart on-crash and --restart-delay 5: each killed joint is
    braked for 5 cycles, its neighbours bridge it from its last message, then its restarted
    process reads its encoder and commands again; the trajectory is the kernel's given the
    same deaths."""
    from evomas.experiments.humanoid.humanoid_cli import topology
    from evomas.experiments.humanoid.humanoid_kernel import dead_between

    ticks = 200
    ns = reach_args(tmp_path / "rec", "--no-record", "--restart", "on-crash", "--restart-delay", "5",
                    "--chaos", "every=40", "--seed", "3", *path)
    coeffs = Coefficients.uniform(hrp2_tree().agents)
    result = run_body("humanoid", coeffs, world_settings(ns, ticks, tmp_path / "t.npz", until_reached=False), ns)
    faults, s = result.faults, result.summary
    index = {name: i for i, name in enumerate(topology(hrp2_tree()))}
    assert len(faults.kills) == 4 and len(faults.restarts) == 4
    assert s["dead"] == [[k.tick, k.name] for k in faults.kills]
    assert s["restarted"] == [[r.tick, r.name] for r in faults.restarts]
    h = Humanoid()
    lives = zip(faults.kills, faults.restarts, strict=True)
    dead = dead_between(22, [(index[k.name], k.tick, r.tick) for k, r in lives])
    kernel = rollout(h, h.start(1), np.array([ns.target]), np.ones((1, 22)), np.ones((1, 22)), ticks,
                     RolloutOptions(dead=dead, trace=True, until_reached=False))
    q = np.load(tmp_path / "t.npz")["q"]
    assert np.abs(q - kernel.q[:, 0]).max() < 1e-9
    k, r = faults.kills[0], faults.restarts[0]
    a = index[k.name]
    assert np.ptp(q[k.tick:r.tick + 1, a]) == 0.0 and np.ptp(q[r.tick:, a]) > 0, "braked while dead, then moving"
    assert s["late"] == 0 and s["dropped"] == {}


def test_lossy_slow_wave_links_lose_the_same_messages_twice_and_are_counted(tmp_path):
    """--link-loss 0.1 --link-delay 1 under lockstep: each message serves the tick after it
    was sent, and the receivers fall back on the last values heard before a lost one, so the
    run is deterministic: twice the same trajectory and the same count of losses."""
    ticks, runs = 100, []
    for k in range(2):
        ns = reach_args(tmp_path / "rec", "--no-record", "--link-loss", "0.1", "--link-delay", "1", "--seed", "5")
        result = run_body("humanoid", Coefficients.uniform(hrp2_tree().agents),
                          world_settings(ns, ticks, tmp_path / f"t{k}.npz", until_reached=False), ns)
        runs.append((result.summary, np.load(tmp_path / f"t{k}.npz")["q"]))
    (first, q0), (second, q1) = runs
    from evomas.agents.humanoid.joint_actor import links_within

    tree = hrp2_tree()
    needed = sum(len(links_within(tree, a)) for a in range(len(tree.agents)))  # one-hop deliveries a tick
    assert 0.07 * needed * ticks < first["link_lost"] < 0.13 * needed * ticks
    assert first["link_lost"] == second["link_lost"] and np.array_equal(q0, q1)
    h = Humanoid()
    kernel = rollout(h, h.start(1), np.array([ns.target]), np.ones((1, 22)), np.ones((1, 22)), ticks,
                     RolloutOptions(trace=True, until_reached=False))
    assert np.abs(q0 - kernel.q[:, 0]).max() > 1e-6, "stale values must show in the motion"
    assert first["late"] == 0 and first["dropped"] == {}
