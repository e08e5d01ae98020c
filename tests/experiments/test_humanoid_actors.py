"""The humanoid as 22 joint processes over a real router: equal to the kernel, healing a kill."""

from __future__ import annotations

import numpy as np
import pytest

from agents.coefficients import Coefficients
from agents.joint_tree import hrp2_tree
from bus.recorder import summarise
from experiments.cli import build_parser
from experiments.humanoid import run_body, target_path
from experiments.humanoid_kernel import Humanoid, rollout

pytestmark = pytest.mark.timeout(300)


def reach_args(recordings, *extra: str):
    return build_parser().parse_args(["humanoid", "reach", "--no-progress", "--recordings", str(recordings), *extra])


def world_params(ns, ticks: int, trace) -> dict:
    from dataclasses import asdict

    from agents.joint_rule import ReachParams
    return {"reach": asdict(ReachParams()), "target": asdict(target_path(ns)), "max_ticks": ticks,
            "until_reached": True, "trace_path": str(trace)}


def test_lockstep_joint_processes_equal_the_kernel(tmp_path):
    ticks = 120
    ns = reach_args(tmp_path / "rec", "--no-record")
    rng = np.random.default_rng(4)  # non-uniform coefficients, so that every agent's own pair matters
    coeffs = Coefficients(hrp2_tree().agents, rng.uniform(0.2, 1.0, 22), rng.uniform(-1.0, 1.0, 22))
    result = run_body("humanoid", {"body": "hrp2"}, coeffs, world_params(ns, ticks, tmp_path / "t.npz"), ns)
    actors = np.load(tmp_path / "t.npz")["q"]
    h = Humanoid()
    kernel = rollout(h, h.start(1), np.array([ns.target]), coeffs.alpha_target[None], coeffs.alpha_com[None],
                     ticks, trace=True, until_reached=False)
    assert result.summary["ticks"] == ticks and actors.shape == (ticks + 1, 22)
    assert np.abs(actors - kernel.q[:, 0]).max() < 1e-9
    assert np.ptp(actors, axis=0).max() > 0.05, "the window must hold a real motion"
    assert result.summary["dropped"] == {} and result.summary["late"] == 0


def test_a_joint_killed_mid_reach_is_braked_and_bridged(tmp_path):
    ns = reach_args(tmp_path / "rec", "--kill", "joint/LARM_JOINT2@60")
    uniform = Coefficients.uniform(hrp2_tree().agents)
    result = run_body("humanoid", {"body": "hrp2"}, uniform, world_params(ns, 1500, tmp_path / "t.npz"), ns)
    q = np.load(tmp_path / "t.npz")["q"]
    s = result.summary
    assert s["dead"] == [[60, "joint/LARM_JOINT2"]]
    assert np.ptp(q[60:, 10]) == 0.0 and np.ptp(q[:61, 10]) > 0.01  # braked from the kill on, moving before
    assert s["reached_at"] is not None and s["distance"] < 0.01 and s["com_margin"] > 0
    assert np.ptp(q[60:], axis=0).max() > 0.05, "the other joints kept reaching"
    summary = summarise(result.recording)
    assert {"/body/links", "/body/com", "/series/distance", "/events"} <= set(summary.entities)
