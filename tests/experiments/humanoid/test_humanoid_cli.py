"""``evomas humanoid reach`` and ``evomas planar`` from the command line, errors included."""

import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = [pytest.mark.processes, pytest.mark.timeout(240)]


def evomas(*args, cwd):
    return subprocess.run([sys.executable, "-m", "evomas.experiments.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=200)


@pytest.mark.parametrize("args", [
    ["humanoid", "reach", "--target", "1,2"],
    ["humanoid", "reach", "--target", "a,b,c"],
    ["humanoid", "reach", "--fail", "LARM_JOINT9"],
    ["humanoid", "reach", "--params", "missing.json"],
    ["humanoid", "reach", "--params", "bad.json"],
    ["humanoid", "reach", "--path", "spiral:1"],
    ["humanoid", "reach", "--path", "circle:-1"],
    ["humanoid", "reach", "--kill", "robot/1@10"],
    ["humanoid", "reach", "--speed", "0"],
    ["humanoid", "reach", "--compiled-joints", "--clock", "realtime"],
    ["humanoid", "reach", "--compiled-joints", "--link-loss", "0.1"],
    ["humanoid"],
    ["planar", "--ticks", "0"],
    ["humanoid", "evolve", "--fitness", "speed"],
    ["humanoid", "evolve", "--fail", "HEAD_JOINT0"],
    ["humanoid", "evolve", "--elite", "40"],
    ["humanoid", "evolve", "--mutation", "2"],
    ["humanoid", "evolve", "--population", "0"],
    ["humanoid", "failures", "--params", "bad.json"],
    ["humanoid", "compare", "--fail", "X"],
])
def test_bad_humanoid_arguments_give_one_line_and_exit_2(tmp_path, args):
    (tmp_path / "bad.json").write_text(json.dumps({"agents": ["A"], "alpha_target": [1], "alpha_com": [1]}))
    with_rec = args[:2] == ["humanoid", "reach"] or args[0] == "planar"
    out = evomas(*args, *(["--recordings", str(tmp_path / "rec")] if with_rec else []), cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and out.stderr.startswith("evomas: error:"), out.stderr
    assert not (tmp_path / "rec").exists() or not any((tmp_path / "rec").iterdir())
    assert not (tmp_path / "results").exists()


def test_reach_with_a_locked_joint_and_a_params_file(tmp_path):
    from evomas.agents.humanoid import body as hm
    from evomas.agents.humanoid.coefficients import Coefficients

    Coefficients.uniform(hm.AGENTS, 0.8).save(tmp_path / "c.json")
    out = evomas("humanoid", "reach", "--no-progress", "--no-record", "--params", "c.json", "--fail",
                 "LARM_JOINT3", "--trace", "t.npz", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "reached after" in out.stdout and "COM margin" in out.stdout
    q = np.load(tmp_path / "t.npz")["q"]
    assert np.ptp(q[:, hm.AGENTS.index("LARM_JOINT3")]) == 0.0 and np.ptp(q, axis=0).max() > 0.05


def test_planar_gives_the_three_behaviours_of_figure10(tmp_path):
    out = evomas("planar", "--no-progress", "--no-record", "--out", "fig", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "fig" / "figure10.png").stat().st_size > 10_000
    import csv
    rows = {r["setting"]: r for r in csv.DictReader((tmp_path / "fig" / "figure10.csv").open())}
    assert all(int(r["cycles"]) > 0 for r in rows.values()), "every setting reaches"
    last = rows["A3 > A2 > A1"]
    assert float(last["share_A3"]) > max(float(last["share_A1"]), float(last["share_A2"]))  # the last link moves most
    assert float(rows["all equal"]["moved_away"]) > 0.1 > float(rows["A3 > A2 > A1"]["moved_away"])
    assert float(rows["all equal"]["share_A1"]) > float(last["share_A1"])
