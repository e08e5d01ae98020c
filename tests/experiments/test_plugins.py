"""Experiments are found by their entry points: the chapter's own, and a package installed beside
evomas (here a distribution on the path, as pip leaves one), which adds a command, a process kind
and a compiled core's warm-up without touching evomas; a broken one is named in one line."""

import subprocess
import sys

import pytest

from evomas.experiments import plugins, registry

pytestmark = pytest.mark.timeout(120)

HELLO = '''
import argparse
from dataclasses import dataclass
from numba import njit
from evomas import Experiment, RobotRule, RuleProcess, add_rule_command

@njit(cache=True)
def square(x):
    return x * x

def warm():
    square(2.0)

@dataclass(frozen=True)
class GreeterSettings:
    greeting: str = "hello"

def run(ns):
    print(f"{ns.greeting}, {ns.name}")
    return 0

def commands(sub):
    p = sub.add_parser("hello", help="say hello")
    p.add_argument("name")
    p.add_argument("--greeting", default="hello")
    p.set_defaults(func=run)

EXPERIMENT = Experiment("hello", commands, actors={"greeter": ("hello_plugin.greeter", GreeterSettings)},
                        warm=warm, cores=(square,))
NOT_ONE = object()


@dataclass(frozen=True)
class ClashParams:
    seed: int = 0  # a rule's field whose option every rule command has


CLASH_RULE = RobotRule("clash", ClashParams, None, None)
CLASH = Experiment("clash", lambda sub: add_rule_command(sub, "clash", "clashes",
                                                         RuleProcess("hello_plugin:CLASH_RULE")))
'''


def _installed(tmp_path, entry: str) -> dict[str, str]:
    """An environment whose path holds the package ``hello_plugin`` and its distribution's
    metadata, with the entry point ``entry``."""
    (tmp_path / "hello_plugin").mkdir()
    (tmp_path / "hello_plugin" / "__init__.py").write_text(HELLO)
    info = tmp_path / "hello_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: hello-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{plugins.GROUP}]\n{entry}\n")
    return {"PYTHONPATH": f"{tmp_path}:{':'.join(sys.path[1:])}"}


def _evomas(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "evomas.experiments.cli", *args], capture_output=True, text=True,
                          timeout=60, env=env)


def test_the_chapters_experiments_are_registered_by_their_entry_points():
    assert {e.name for e in plugins.registered()} >= {"swarm", "humanoid", "demo"}
    assert {"robot", "joint", "demo"} <= set(registry.actors())
    assert registry.actor("robot/3").module == "evomas.agents.swarm.robot_actor"


@pytest.mark.processes
def test_an_installed_experiment_adds_its_command_and_its_kind(tmp_path):
    env = _installed(tmp_path, "hello = hello_plugin:EXPERIMENT")
    done = _evomas(env, "hello", "world", "--greeting", "hi")
    assert (done.returncode, done.stdout) == (0, "hi, world\n"), done.stderr
    helped = _evomas(env, "actor", "--help")
    assert "greeter" in helped.stdout and "robot" in helped.stdout


WARMED = """
from evomas.experiments import cores
from hello_plugin import square
before = cores._in_cache(square)
cores.prepare(progress=False)
print(before, cores._in_cache(square), [e.name for e in cores.due()])
"""


@pytest.mark.processes
def test_a_run_warms_an_experiments_cores_that_are_not_in_the_cache_and_only_those(tmp_path):
    env = _installed(tmp_path, "hello = hello_plugin:EXPERIMENT")
    done = subprocess.run([sys.executable, "-c", WARMED], capture_output=True, text=True, timeout=100, env=env)
    assert done.stdout.split() == ["False", "True", "[]"], done.stderr
    assert list((tmp_path / "hello_plugin" / "__pycache__").glob("*square*.nbc"))


@pytest.mark.processes
@pytest.mark.parametrize(("entry", "says"), [
    ("hello = hello_plugin:NOT_ONE", "is a object, not an evomas Experiment"),
    ("hello = hello_plugin:MISSING", "does not load"),
    ("swarm2 = evomas.experiments.chapter:SWARM", "both bring 'robot'"),
    ("clash = hello_plugin:CLASH", "cannot add its commands: ClashParams.seed would be --seed"),
])
def test_a_broken_experiment_is_one_line_and_exit_2(tmp_path, entry, says):
    done = _evomas(_installed(tmp_path, entry), "swarm", "--help")
    assert done.returncode == 2
    (line,) = done.stderr.splitlines()
    assert line.startswith("evomas: error: the experiment") and says in line, line


def test_the_public_api_is_one_namespace():
    import evomas

    assert evomas.Experiment is plugins.Experiment and callable(evomas.run_experiment)
    assert set(evomas.__all__) == {n for n in dir(evomas) if not n.startswith("_")} - {"experiments"}
