"""Adding a field is its declaration, its producer and its consumer, nothing else: on a copy of
the package, the world's observation gains a field (``light``, declared in the rule's module,
computed by the world), the IR message one (``glow``, declared there too) and a rule's state
one (its brain's ``glow``); a rule in a package of its own steers by the light, sends its glow
and counts the glows it hears, and its robot processes in lockstep equal the batch kernel
exactly.

The copy runs with numba's JIT off: compiled at a new path, its cores would take minutes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evomas.experiments.humanoid.humanoid_kernel import Humanoid, RolloutOptions, rollout

ROOT = Path(__file__).resolve().parents[1]

# (module of the copy, text there, the text put in its place): the field's declaration and producer
PATCHES = [
    ("evomas/agents/swarm/rule.py", '''    "neighbours": Observed(Field("int", lo=0),''',
     '''    "light": Observed(Field("float"), "(*B,) lux: the light at the robot, brightest at the arena's origin"),
    "neighbours": Observed(Field("int", lo=0),'''),
    ("evomas/agents/swarm/rule.py", '''    neighbours: np.ndarray | None = None
''', '''    neighbours: np.ndarray | None = None
    light: np.ndarray | None = None
'''),
    ("evomas/agents/swarm/rule.py", '''STAMPED = "src"
''', '''MESSAGE["glow"] = Carried(Field("float"), 0.0, "float: how bright the sender has been lately")
STAMPED = "src"
'''),
    ("evomas/world/swarm/swarm_world.py", '''    neighbours: np.ndarray

''', '''    neighbours: np.ndarray
    light: np.ndarray

'''),
    ("evomas/world/swarm/swarm_world.py", "rays, neighbours(links, b, n))",
     "rays, neighbours(links, b, n), np.exp(-np.hypot(s.pos[..., 0], s.pos[..., 1])))"),
    ("evomas/world/swarm/swarm_world.py", "return s, Observation(state, forward, inbox, rays, neighbours)",
     "return s, Observation(state, forward, inbox, rays, neighbours, np.exp(-np.hypot(pos[..., 0], pos[..., 1])))"),
]

# The joints' wave gains a sum over each subtree: its declaration, its producer (a node's own
# part) and its consumer (the gradient it adds to).
WAVE_PATCHES = [
    ("evomas/agents/humanoid/joint_messages.py", "UP_SUMS: dict[str, Summed] = {}",
     'UP_SUMS: dict[str, Summed] = {"bend": Summed(1, "rad: the subtree\'s joints\' angles, added up")}'),
    ("evomas/agents/humanoid/joint_core.py", '''The chapter's rule declares none."""
    return None''', '''The chapter's rule declares none."""
    sums[s, 0] += tree.sign[k] * q'''),
    ("evomas/agents/humanoid/joint_core.py", '''The chapter's rule declares none: 0."""
    return 0.0''', '''The chapter's rule declares none: 0."""
    return 0.05 * sums[s, 0]'''),
]

BENT = '''
import sys
from pathlib import Path
import numpy as np
from evomas.agents.humanoid.coefficients import Coefficients
from evomas.agents.humanoid.joint_rule import ReachParams
from evomas.agents.humanoid.joint_tree import BodySpec, hrp2_tree
from evomas.experiments.cli import build_parser
from evomas.experiments.humanoid.humanoid_cli import body_world, run_body, target_path
from evomas.experiments.humanoid.humanoid_kernel import Humanoid, RolloutOptions, rollout

out, ticks = Path(sys.argv[1]), 40
coeffs = Coefficients(hrp2_tree().agents, np.full(22, 0.8), np.full(22, 0.1))
for path in ([], ["--compiled-joints"]):
    ns = build_parser().parse_args(["humanoid", "reach", "--no-progress", "--no-record", "--recordings",
                                    str(out / "rec"), *path])
    ns.ticks, ns.trace = ticks, out / "bent.npz"
    world = body_world(ns, BodySpec(), ReachParams(), target_path(ns), until_reached=False)
    run_body("humanoid", coeffs, world, ns)
    np.save(out / f"actors{len(path)}.npy", np.load(out / "bent.npz")["q"])
h = Humanoid()
kernel = rollout(h, h.start(1), np.array([ns.target]), coeffs.alpha_target[None], coeffs.alpha_com[None], ticks,
                 RolloutOptions(trace=True))
np.save(out / "kernel.npy", kernel.q[:, 0])
np.save(out / "target.npy", np.array([ns.target]))
'''

# The consumer: a rule of its own package that observes the light and keeps a glow in its brain.
LIT_RULE = '''
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

import evomas

FORWARD, LEFT = evomas.Action.FORWARD.value, evomas.Action.TURN_LEFT.value
BEACON = evomas.Kind.BEACON.value


@dataclass(frozen=True)
class LitParams:
    dim: float = 0.35


class Brain(NamedTuple):
    ids: np.ndarray
    seed: np.ndarray
    chrom: np.ndarray
    fitness: np.ndarray
    glow: np.ndarray
    bright: np.ndarray
    heard: np.ndarray


def new_brains(params, seed, ids, born=0):
    ids = np.asarray(ids, np.int64)
    z = np.zeros(ids.shape, np.int64)
    return Brain(ids, np.array(np.broadcast_to(np.asarray(seed, np.uint64), ids.shape)),
                 np.full(ids.shape + (evomas.N_WORDS,), -1), np.zeros(ids.shape), np.zeros(ids.shape), z, z)


def lit_step(params, brain, sensed):
    live = np.ones(brain.ids.shape, bool) if sensed.active is None else np.asarray(sensed.active)
    light = np.where(live, sensed.light, 0.0)
    inbox = sensed.inbox
    others = np.where(inbox.kind == BEACON, inbox.glow, 0.0).max(axis=-1)
    glow = 0.9 * brain.glow + light + 0.05 * others
    dim = live & (light < params.dim)
    heard = live & (others > 0)
    after = brain._replace(fitness=light, glow=glow, bright=brain.bright + (live & ~dim), heard=brain.heard + heard)
    action = np.where(dim & (glow < 6.0), LEFT, FORWARD)
    out = evomas.Messages(kind=np.where(live, BEACON, 0), glow=np.where(live, glow, 0.0))
    return after, action, out, np.zeros(live.shape, np.int64)


LIT = evomas.RobotRule("lit", LitParams, new_brains, lit_step, counts=("bright", "heard"), observes=("light",),
                       goal=lambda chrom: np.zeros(chrom.shape[:-1], bool))
'''

CHECK = '''
import json, sys
from pathlib import Path
import numpy as np
from evomas.bus.keys import robot_name
from evomas.experiments.runner import RunOptions, run_experiment
from evomas.experiments.swarm.swarm_cli import RuleProcess, swarm_run
from evomas.experiments.swarm.swarm_kernel import KernelOptions, simulate
from evomas.world.clock import ClockSettings
from evomas.world.swarm.arena import ArenaParams
from evomas.world.swarm.swarm_actor import SwarmWorldSettings
from evomas.world.swarm.swarm_world import SwarmSettings
from lit_rule import LIT

out, ticks = Path(sys.argv[1]), 200
small = SwarmSettings(ArenaParams(width=1.2, height=1.2, n_obstacles=2), arena_seed=3)
names = tuple(robot_name(i) for i in range(4))
plan = swarm_run(SwarmWorldSettings(ClockSettings(names, max_ticks=ticks), 4, 5, small, False, str(out / "t.npz")),
                 RuleProcess("lit_rule:LIT"))
result = run_experiment("lit", plan.topology, plan.world, plan.robots,
                        RunOptions(recordings=out / "rec", progress=False))
kernel = simulate(small, [5], 4, ticks, KernelOptions(trace=True, rule=LIT))
actors = np.load(out / "t.npz")
same = {part: bool(np.array_equal(actors[part], np.array(kernel.trace[part]))) for part in ("pos", "heading")}
print(json.dumps({"same": same, "bright": [result.summary["crossovers"], int(kernel.crossovers[0])],
                  "heard": [result.summary["mutations"], int(kernel.mutations[0])]}))
'''


def patched_copy(into: Path) -> Path:
    """The package copied under ``into/src`` with :data:`PATCHES` and :data:`WAVE_PATCHES`
    applied (each exactly once), and the rule's package beside it."""
    src = into / "src"
    shutil.copytree(ROOT / "evomas", src / "evomas", ignore=shutil.ignore_patterns("__pycache__"))
    for module, old, new in PATCHES + WAVE_PATCHES:
        path = src / module
        text = path.read_text()
        assert text.count(old) == 1, (module, old)
        path.write_text(text.replace(old, new))
    (src / "lit_rule.py").write_text(LIT_RULE)
    (src / "check_light.py").write_text(CHECK)
    (src / "check_bend.py").write_text(BENT)
    return src


def run_copy(src: Path, script: str, tmp_path: Path) -> str:
    """``script`` of the copy run with the copy first on the path and numba's JIT off; its stdout."""
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_DISABLE_JIT": "1"}
    done = subprocess.run([sys.executable, str(src / script), str(tmp_path)], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=540)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


@pytest.mark.processes
@pytest.mark.timeout(600)
def test_fields_added_to_the_observation_the_message_and_a_rules_state_reach_robot_processes_and_the_kernel(
        tmp_path):
    got = json.loads(run_copy(patched_copy(tmp_path), "check_light.py", tmp_path).strip().splitlines()[-1])
    assert got["same"] == {"pos": True, "heading": True}
    assert got["bright"][0] == got["bright"][1] and got["heard"][0] == got["heard"][1]
    assert got["bright"][1] > 0  # the light reached the rule
    assert got["heard"][1] > 0  # and a glow was sent, delivered and read


@pytest.mark.processes
@pytest.mark.timeout(600)
def test_a_sum_added_to_the_joints_wave_reaches_joint_processes_and_the_kernel(tmp_path):
    run_copy(patched_copy(tmp_path), "check_bend.py", tmp_path)
    kernel = np.load(tmp_path / "kernel.npy")
    for path in (0, 1):  # the codec's path, the compiled one
        actors = np.load(tmp_path / f"actors{path}.npy")
        assert actors.shape == kernel.shape and np.abs(actors - kernel).max() < 1e-9, path
    h = Humanoid()  # the project as it is: no sum in its wave
    coeffs = np.full((1, 22), 0.8), np.full((1, 22), 0.1)
    without = rollout(h, h.start(1), np.load(tmp_path / "target.npy"), *coeffs, len(kernel) - 1,
                      RolloutOptions(trace=True))
    assert np.abs(without.q[:, 0] - kernel).max() > 1e-6, "the sum must move the body"
