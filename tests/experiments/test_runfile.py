"""Experiment files: a file's options become a command line, a command line becomes a resolved
file, and parsing the resolved file gives back the same run (pure); ``evomas run`` of a recorded
run's resolved file repeats it exactly (processes)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from evomas.experiments import runfile
from evomas.experiments.args import UsageError
from evomas.experiments.cli import build_parser

PARSER = build_parser()
RUNS = [
    ["swarm", "--robots", "6", "--seed", "3", "--kill", "robot/2@500", "--kill", "robot/4@900",
     "--set", "robot.p_min=1e-3", "--no-until-converged", "--join", "2@800", "--arena", "inner_wheel=0.2",
     "--clock", "realtime", "--period-ms", "10", "--no-progress", "--chaos", "kill=1e-4,until=5000"],
    ["humanoid", "reach", "--target", "0.45,0.15,1.1", "--kill", "joint/LARM_JOINT2@60", "--ticks", "300",
     "--no-record"],
    ["sweep", "--robots", "2-4", "--runs", "3", "--budget", "20000", "--stop-rule", "each", "--set", "robot.k=3"],
    ["demo"],
]


@pytest.mark.parametrize("given", RUNS, ids=lambda g: g[0])
def test_a_resolved_file_parses_back_to_the_same_run(given, tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(runfile.resolved(PARSER, given))
    again = runfile.words(PARSER, runfile.read(path))
    assert vars(PARSER.parse_args(again)) == vars(PARSER.parse_args(given))
    assert runfile.resolved(PARSER, again) == path.read_text()  # resolving is idempotent


def test_a_files_options_are_the_command_lines():
    table = {"command": "swarm", "options": {"robots": 4, "until-converged": False, "record": True,
                                             "kill": ["robot/1@10", "robot/2@20"], "view": True}}
    assert runfile.words(PARSER, table) == ["swarm", "--robots", "4", "--no-until-converged", "--record",
                                            "--kill", "robot/1@10", "--kill", "robot/2@20", "--view"]
    assert runfile.words(PARSER, {"command": "humanoid failures", "options": {"params": ["a.json", "b.json"]}}) \
        == ["humanoid", "failures", "--params", "a.json", "b.json"]


@pytest.mark.parametrize(("table", "says"), [
    ({"command": "swarn"}, "no command 'swarn' (known: "),
    ({"command": "humanoid walk"}, "no command 'humanoid walk'"),
    ({"command": "swarm", "options": {"robotz": 3}}, "evomas swarm has no option --robotz"),
    ({"command": "swarm", "options": {"robots": True}}, "--robots takes a value, not true"),
    ({"command": "swarm", "options": {"seed": [1, 2]}}, "--seed takes one value, not a list"),
    ({"command": "swarm", "options": {"view": 3}}, "--view is a switch: true or false"),
])
def test_a_bad_file_is_one_usage_error(table, says):
    with pytest.raises(UsageError, match="^" + says.replace("(", r"\(")):
        runfile.words(PARSER, table)


@pytest.mark.parametrize(("text", "says"), [
    ("command = swarm", "is not TOML"),
    ("robots = 3", "expected `command"),
    ('command = "swarm"\nextra = 1', "not 'extra'"),
])
def test_a_file_that_is_not_an_experiment_file_is_one_usage_error(tmp_path, text, says):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(UsageError, match=says):
        runfile.read(path)


@pytest.mark.processes
@pytest.mark.timeout(200)
def test_evomas_run_of_a_recorded_runs_resolved_file_repeats_it(tmp_path):
    (tmp_path / "first.toml").write_text('command = "swarm"\n[options]\nrobots = 3\nseed = 7\nticks = 1500\n'
                                         'until-converged = false\nkill = ["robot/1@700"]\ntrace = "one.npz"\n'
                                         'progress = false\n')

    def run(*words: str) -> str:
        done = subprocess.run([sys.executable, "-m", "evomas.experiments.cli", "run", *words], cwd=tmp_path,
                              capture_output=True, text=True, timeout=150)
        assert done.returncode == 0, done.stderr
        return done.stdout
    first = run("first.toml")
    (resolved,) = (tmp_path / "recordings").glob("swarm-*.toml")
    again = run(str(resolved), "--", "--trace", "two.npz")
    assert f"repeat: evomas run {resolved}" in first
    one, two = np.load(tmp_path / "one.npz"), np.load(tmp_path / "two.npz")
    assert one.files == two.files and all((one[k] == two[k]).all() for k in one.files)
    same = [line for line in first.splitlines()[1:] if line.startswith("  robot/")]
    assert same and same == [line for line in again.splitlines()[1:] if line.startswith("  robot/")]
    assert "robot/1 died at cycle 700" in again
