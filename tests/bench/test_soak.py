"""The soak's schedules and its checker (``bench/soak.py``), without running anything: the
schedule is the seed, and each check fails on the outcome it is there to catch."""

import importlib.util
import sys
from dataclasses import replace
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"


def _soak():
    spec = importlib.util.spec_from_file_location("soak", BENCH / "soak.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["soak"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


soak = _soak()


def test_a_schedule_is_its_seed_and_seeds_differ():
    assert soak.draw_run(7) == soak.draw_run(7)
    runs = [soak.draw_run(s) for s in range(200)]
    assert len({r.argv for r in runs}) > 150
    faults = [f for r in runs for f in r.faults]
    assert {f.target for f in faults} == set(soak.TARGETS)
    assert {f.signal for f in faults} == set(soak.SIGNALS)
    assert all(0 <= f.at_s <= 15 for f in faults) and any(f.at_s < 1 for f in faults)
    assert all(f.signal != "INT" or f.target == "launcher" for f in faults)


def clean(tmp_path, **changes):
    """The outcome of a run that went well: exit 0, nothing left, nothing injected."""
    run = soak.Run(1, ("swarm",), False, ())
    return replace(soak.Outcome(run, rc=0, folder=tmp_path), **changes)


def test_a_clean_run_passes(tmp_path):
    assert soak.check(clean(tmp_path)) == []
    assert soak.check(clean(tmp_path, rc=130, injected=[("TERM", "launcher")])) == []
    assert soak.check(clean(tmp_path, rc=-9, injected=[("KILL", "launcher")])) == []
    assert soak.check(clean(tmp_path, rc=-9, injected=[("STOP", "launcher"), ("KILL", "launcher")])) == []
    assert soak.check(clean(tmp_path, rc=130, injected=[("STOP", "launcher"), ("TERM", "launcher")])) == []
    assert soak.check(clean(tmp_path, rc=1, stderr="evomas: the world died\n", injected=[("KILL", "world")])) == []
    assert soak.check(clean(tmp_path, stdout="  robot/2 died at cycle 40\n", injected=[("KILL", "robot/2")])) == []


@pytest.mark.parametrize(("changes", "failure"), [
    ({"hung": True, "rc": -9}, "hung"),
    ({"left": ["python -m evomas.agents.swarm.robot_actor --name robot/1"]}, "left behind"),
    ({"rc": 3}, "undocumented exit code"),
    ({"rc": -15}, "killed by a signal it should handle"),
    ({"rc": -15, "injected": [("STOP", "launcher")]}, "killed by a signal it should handle"),
    ({"rc": -2, "injected": [("TERM", "launcher")]}, "killed by a signal it should handle"),
    ({"rc": 0, "injected": [("TERM", "launcher")]}, "an interrupt not reported as one"),
    ({"rc": 1, "stderr": "Traceback (most recent call last):\n  ...\nValueError: x\n"},
     "a failure without its one line"),
    ({"stdout": "  robot/3 died at cycle 12\n", "injected": [("KILL", "robot/2")]}, "a phantom death"),
    ({"unverified": ["r.rrd"]}, "a recording that does not verify"),
])
def test_each_check_fails_on_what_it_catches(tmp_path, changes, failure):
    assert failure in soak.check(clean(tmp_path, **changes))


def test_a_recorded_run_without_its_recording_and_a_temporary_file_fail(tmp_path):
    out = clean(tmp_path)
    out = replace(out, run=replace(out.run, record=True))
    (tmp_path / "recordings").mkdir()
    assert soak.check(out) == ["no recording"]
    (tmp_path / "recordings" / "r.rrd").write_bytes(b"")
    (tmp_path / "summary.json.tmp").write_text("{")
    assert soak.check(out) == ["a temporary file left"]


def test_every_condition_comes_in_200_schedules_and_start_ups_are_interrupted_once():
    seen = {c for s in range(200) for c in soak.conditions_of(soak.draw_run(s))}
    assert {"swarm", "humanoid", "lockstep", "realtime", "lossy links", "two routers", "viewer", "rerun",
            "recorded"} <= seen and any(c.startswith("disk ") for c in seen)
    starts = [soak.draw_startup(s) for s in range(20)]
    assert all(len(r.faults) == 1 and r.faults[0].target == "launcher" and r.faults[0].signal in ("TERM", "INT")
               and 0 <= r.faults[0].at_s <= 15 for r in starts)
    assert 0 < sum(r.fresh_cache for r in starts) < 20


def test_a_rerun_is_exact_faults_only_and_its_kills_are_no_phantoms(tmp_path):
    rerun = next(r for r in map(soak.draw_run, range(200)) if r.repeat)
    assert rerun.faults == () and "--kill" in rerun.argv and "lockstep" in rerun.argv
    killed = rerun.argv[rerun.argv.index("--kill") + 1].split("@")[0]
    out = replace(clean(tmp_path), run=rerun, stdout=f"  {killed} died at cycle 40\n")
    assert soak.check(out) == []
    assert soak.check(replace(out, differs=True)) == ["a rerun differs"]
    assert soak._result("run swarm-1-a: 300 cycles in 1.2 s\n") == soak._result("run swarm-2-b: 300 cycles in 0.9 s\n")


def test_a_runs_ids_come_from_its_output_and_its_recordings_folder(tmp_path):
    (tmp_path / "stdout").write_text("run swarm-20261222-034610-8254: 300 cycles\n")
    (tmp_path / "stderr").write_text("evomas: run humanoid-20261222-034216-d8e1: the router ended\n")
    (tmp_path / "recordings" / "demo-20261222-000000-00ff").mkdir(parents=True)
    assert soak.run_ids(tmp_path) == ("demo-20261222-000000-00ff", "humanoid-20261222-034216-d8e1",
                                      "swarm-20261222-034610-8254")
