"""Parameter studies: their samples, their criterion, and points stored once, whole."""

import json

import numpy as np
import pytest

from evomas.experiments import pool
from evomas.experiments.outputs import replacing
from evomas.experiments.swarm import study
from evomas.world.swarm.swarm_world import SwarmSettings

AXES = [study.Axis.parse("robot.p_min=1e-5..1e-2:log"), study.Axis.parse("robot.k=1,2,4")]


def test_a_grid_is_every_combination_in_order():
    points = study.sample([study.Axis.parse("robot.k=1,2"), study.Axis.parse("robot.refractory=150,300")], "grid",
                          0, 0)
    assert points == [{"robot.k": "1", "robot.refractory": "150"}, {"robot.k": "1", "robot.refractory": "300"},
                      {"robot.k": "2", "robot.refractory": "150"}, {"robot.k": "2", "robot.refractory": "300"}]
    with pytest.raises(ValueError, match="a grid needs listed values"):
        study.sample(AXES, "grid", 0, 0)


def test_a_latin_hypercube_draws_each_stratum_of_each_axis_once():
    n = 12
    points = study.sample(AXES, "lhs", n, seed=3)
    logs = np.log([p["robot.p_min"] for p in points])
    strata = np.floor((logs - np.log(1e-5)) / (np.log(1e-2) - np.log(1e-5)) * n).astype(int)
    assert sorted(strata) == list(range(n))
    assert sorted(p["robot.k"] for p in points) == sorted(["1"] * 4 + ["2"] * 4 + ["4"] * 4)
    assert points == study.sample(AXES, "lhs", n, seed=3) and points != study.sample(AXES, "lhs", n, seed=4)


@pytest.mark.parametrize("text", ["robot.k=2..1", "robot.k=0..1:log", "robot.k=a..b", "robot.k=1..2:cube"])
def test_a_bad_range_is_refused(text):
    with pytest.raises(ValueError, match="bad range"):
        study.Axis.parse(text)


def test_the_criterion_counts_censored_runs_from_the_judged_size_then_the_mean_of_means():
    def point(rows):
        return {"rows": [{"robots": n, "cycles": c, "converged": ok} for n, c, ok in rows]}
    quick_but_censored = point([(1, 10, True), (2, 300, False), (2, 20, True)])
    slow_but_whole = point([(1, 300, False), (2, 200, True), (2, 250, True)])
    assert study.score(quick_but_censored, 2) == (1, (10 + 160) / 2)
    assert study.score(slow_but_whole, 2) == (0, (300 + 225) / 2)
    assert study.score(slow_but_whole, 2) < study.score(quick_but_censored, 2)
    assert study.score(quick_but_censored, 3) < study.score(slow_but_whole, 3)  # nobody judged: means decide


def test_a_key_names_everything_a_point_depends_on():
    plan = study.Plan((2, 3), 2, 3000, 5)
    base = plan.key(SwarmSettings())
    assert base == plan.key(SwarmSettings())
    assert base != study.Plan((2, 3), 2, 3001, 5).key(SwarmSettings())
    assert base != plan.key(SwarmSettings(stop_rule="each"))


def test_a_file_written_in_a_failed_block_is_not_left(tmp_path):
    target = tmp_path / "point.json"
    with pytest.raises(RuntimeError), replacing(target) as scratch:
        scratch.write_text('{"half":')
        raise RuntimeError("killed mid-write")
    assert list(tmp_path.iterdir()) == []
    with replacing(target) as scratch:
        scratch.write_text("{}")
    assert json.loads(target.read_text()) == {} and list(tmp_path.iterdir()) == [target]


@pytest.mark.processes
def test_an_interrupted_study_resumes_with_the_points_it_lacks(tmp_path):
    points = study.sample([study.Axis.parse("robot.k=1,2,3")], "grid", 0, 0)
    plan = study.Plan((2, 3), 2, 2500, 5)
    done, ran = study.run_study(SwarmSettings(), points, plan, tmp_path, pool.Dispatch(progress=False))
    assert ran == 3 and [p["changes"] for p in done] == [{"robot.k": 1.0}, {"robot.k": 2.0}, {"robot.k": 3.0}]
    files = sorted((tmp_path / "points").iterdir())
    assert len(files) == 3 and all(len(p["rows"]) == 4 for p in done)
    kept = {f: f.stat().st_mtime_ns for f in files}
    lost = files[1]
    lost.unlink()  # as if the study had been stopped before this point was done
    again, ran = study.run_study(SwarmSettings(), points, plan, tmp_path, pool.Dispatch(progress=False))
    assert ran == 1 and again == done
    assert all(f.stat().st_mtime_ns == t for f, t in kept.items() if f != lost)
    assert study.run_study(SwarmSettings(), points, plan, tmp_path, pool.Dispatch(progress=False))[1] == 0


def test_a_rules_setting_in_a_study_without_a_rule_is_refused():
    with pytest.raises(ValueError, match=r"rule.near: a setting of a rule, and the study has none \(--rule\)"):
        study.Plan((2,), 1, 100, 0).point(SwarmSettings(), None, {"rule.near": "0.1"})


@pytest.mark.processes
def test_a_study_varies_a_rules_settings_and_keeps_them_with_its_points(tmp_path):
    from evomas.experiments.swarm.swarm_kernel import KernelOptions, simulate
    from tests.experiments.swarm.steer_rule import STEER, SteerParams
    from tests.experiments.swarm.test_rule_observations import SMALL

    points = study.sample([study.Axis.parse("rule.near=0.02,0.08")], "grid", 0, 0)
    plan = study.Plan((3,), 2, 1500, 7, "tests.experiments.swarm.steer_rule:STEER")
    done, ran = study.run_study(SMALL, points, plan, tmp_path, pool.Dispatch(workers=1, progress=False))
    assert ran == 2 and [p["changes"] for p in done] == [{"rule.near": 0.02}, {"rule.near": 0.08}]
    assert [p["params"] for p in done] == [{"near": 0.02}, {"near": 0.08}]
    for point, near in zip(done, (0.02, 0.08), strict=True):
        alone = simulate(SMALL, [7, 8], 3, 1500, KernelOptions(rule=STEER, params=SteerParams(near))).converged
        assert [r["cycles"] if r["converged"] else -1 for r in point["rows"]] == alone.tolist()
    assert plan.key(SMALL, SteerParams(0.02)) != plan.key(SMALL, SteerParams(0.08)) != study.Plan(
        (3,), 2, 1500, 7).key(SMALL)
