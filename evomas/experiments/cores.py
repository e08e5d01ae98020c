"""The compiled rule cores, loaded (or compiled, the first time) before a run starts.

numba compiles each core on its first call and caches the machine code next to the source
(``__pycache__``), keyed by the source and the argument types. :func:`warm` calls every
core with the argument types that the actors and the kernels pass, so that the first run
compiles them once, in one process, and every actor process it then spawns loads them
from the cache instead of compiling them again (loading costs a small part of compiling:
``docs/benchmarks.md``). Which cores there are, and how to warm them, each registered experiment says
(:class:`evomas.experiments.plugins.Experiment`'s ``cores`` and ``warm``): the chapter's are
:data:`SWARM_CORES` with :func:`warm_swarm` and :data:`HUMANOID_CORES` with :func:`warm_humanoid`.

numba checks a cached core against its own file only: a constant it reads from another module
(a draw's ``rng.Purpose``, a table of :mod:`evomas.agents.swarm.tables`) is frozen into the machine code,
and a change to it would go unseen. :func:`drop_stale_cache` therefore keeps a digest of every
module that compiled code reads (:func:`core_sources`, found from the cores by their imports)
and empties the cores' caches when it changes.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import re
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.console import Console

from evomas.agents import rng
from evomas.agents.humanoid import body_core, joint_core, joint_wave
from evomas.agents.humanoid import joint_rule as jr
from evomas.agents.humanoid.joint_tree import hrp2_tree
from evomas.agents.swarm import robot_rule as rule
from evomas.agents.swarm import robot_wire, swarm_ops
from evomas.agents.swarm.robot_rule import RobotParams, new_brains, robot_step
from evomas.agents.swarm.rule import OBSERVATIONS, Messages, Sensed
from evomas.experiments import plugins
from evomas.experiments.humanoid.humanoid_kernel import Humanoid, rollout
from evomas.world.swarm import arena_core
from evomas.world.swarm.arena import make_arena, map_shape, mark_explored
from evomas.world.swarm.swarm_world import SwarmSettings, first_observation, initial_state, world_tick

SLOW_S = 1.0  # a warm-up longer than this compiled something: say so
# The cores that the actors' and kernels' Python code calls (the others are compiled into these).
SWARM_CORES = (rng._bits_flat, rule._step_rows, arena_core.move_core, arena_core.sense_core, arena_core.links_core,
               arena_core.deliver_core, arena_core.gather_core, arena_core.tick_core, arena_core.neighbours_core,
               arena_core.explored_core,
               robot_wire.robot_tick, robot_wire.write_senses, rule.brain_views, rule.telemetry_due,
               rule.telemetry_partner, swarm_ops.update_fitness)
HUMANOID_CORES = (rng._bits_flat, joint_core.body_cycle_rows, joint_core.gamma_one, body_core.measure_rows,
                  body_core.kinetic_rows)


JOINT_WAVE_CORES = (joint_wave.joint_hop, joint_wave.wave_file, joint_wave.wave_mark)  # --compiled-joints
ROOT = Path(__file__).resolve().parents[2]  # the folder that holds the package evomas
COMPILED_PACKAGES = ("evomas.agents", "evomas.bus", "evomas.world")  # where compiled code and what it reads live
STAMP = ROOT / "evomas" / "agents" / "__pycache__" / "cores.sha256"


def _compiled(module: str) -> bool:
    """Whether ``module`` (dotted) lies in one of :data:`COMPILED_PACKAGES`."""
    return any(module == p or module.startswith(p + ".") for p in COMPILED_PACKAGES)


@functools.cache
def core_sources() -> tuple[Path, ...]:
    """Every module with compiled code or constants that compiled code reads: the modules of
    the registered experiments' cores and of the joints' compiled waves, and every module of
    :data:`COMPILED_PACKAGES` they import, through each other (a plugin's own modules numba
    checks itself), sorted."""
    seeds = [core.__module__ for e in plugins.registered() for core in e.cores] \
        + [core.__module__ for core in JOINT_WAVE_CORES]
    found, todo = set(), [m for m in seeds if _compiled(m)]
    while todo:
        module = todo.pop()
        if module not in found:
            found.add(module)
            todo += _project_imports(module)
    return tuple(sorted(Path(importlib.util.find_spec(m).origin) for m in found))


_FROM = re.compile(r"^[ \t]*from ([\w.]+) import (\([^)]*\)|[^\n]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import ([\w., \t]+)", re.M)


def _project_imports(module: str) -> list[str]:
    """The modules of :data:`COMPILED_PACKAGES` that ``module`` imports (``from a import b``
    counts ``a.b`` when that is a module). Read by two patterns, not parsed: parsing the
    modules cost a run's start several times more."""
    text = Path(importlib.util.find_spec(module).origin).read_text()
    names = [n.split()[0] for m in _IMPORT.finditer(text) for n in m.group(1).split(",") if n.strip()]
    for m in _FROM.finditer(text):
        package, listed = m.group(1), re.sub(r"#[^\n]*", "", m.group(2)).strip("() \n")
        names += [package] + [f"{package}.{n.split()[0]}" for n in listed.split(",") if n.strip()
                              and (ROOT / package.replace(".", "/") / f"{n.split()[0]}.py").is_file()]
    return [n for n in names if _compiled(n)]


def source_digest() -> str:
    """A digest of every module that compiled code reads (:func:`core_sources`): what a result
    of the cores depends on besides its inputs."""
    return hashlib.sha256(b"".join(path.read_bytes() for path in core_sources())).hexdigest()


def drop_stale_cache() -> bool:
    """Empty numba's caches of the core modules if any of :func:`core_sources` changed since
    they were filled (True then); the next call of each core compiles it afresh."""
    digest = source_digest()
    if STAMP.is_file() and STAMP.read_text() == digest:
        return False
    for folder in {path.parent / "__pycache__" for path in core_sources()}:
        for cached_file in [*folder.glob("*.nbi"), *folder.glob("*.nbc")]:
            cached_file.unlink(missing_ok=True)
    STAMP.parent.mkdir(exist_ok=True)
    STAMP.write_text(digest)
    return True


def warm_swarm() -> None:
    """The swarm's cores, at every argument type its actors and kernels pass."""
    _swarm(1, 4)
    _swarm(2, 3)


def _swarm(runs: int, robots: int) -> None:
    """One cycle of the robot rule and of the swarm world for ``runs`` runs of ``robots``."""
    st = SwarmSettings()
    arena = make_arena(st.arena, 0)
    seeds = np.arange(runs)
    world = initial_state(st.arena, arena, seeds, robots, np.ones((runs, robots), bool))
    obs = first_observation(st.arena, arena, world, seeds)
    brain = new_brains(RobotParams(), seeds[:, None], np.broadcast_to(np.arange(robots), (runs, robots)))
    _, action, outbox, _ = robot_step(RobotParams(), brain, Sensed(obs.state, obs.forward, obs.inbox, 0))
    _, after = world_tick(st.arena, arena, world, action, outbox, seeds, 0)
    for seen in (obs, after):  # the first observation's inbox, and one of a tick
        robot_wire.SenseWire("warm", tuple(OBSERVATIONS)).write(0, np.arange(robots), seen.of_run(0))
    mark_explored(st.arena, np.zeros(map_shape(st.arena), bool), world.pos[0], world.solid[0])
    one = new_brains(RobotParams(), 0, np.array([0]))
    robot_step(RobotParams(), one, Sensed(np.array([0]), np.array([0.0]), Messages.empty((1, 1)), 0))
    robot_wire.RobotWire("warm", RobotParams(), 10).warm(rule.owned(one)[0])
    rule.telemetry_due(0, -1, -1, 0, 10)  # the codec path's report (a restarted robot's first tick)
    rule.telemetry_partner(0, -1, -1, -1)
    swarm_ops.update_fitness(np.zeros(robots), np.zeros(robots, np.int64), np.zeros(robots))  # a rule may call it


def warm_humanoid() -> None:
    """Two cycles of the humanoid kernel, and the world process's measures of one body. (A joint
    process runs the node steps interpreted unless asked for its compiled waves:
    :func:`prepare_compiled_joints`.)"""
    h = Humanoid()
    q, ones = h.start(1), np.ones((1, len(h.tree.agents)))
    rollout(h, q, np.array([[0.35, 0.25, 0.9]]), ones, ones, 2)
    jr.stability_gamma(h.tree, np.zeros((1, 3)))


def warm(say: Callable[[str], None] | None = None,
         experiments: tuple[plugins.Experiment, ...] | None = None) -> float:
    """Load or compile the cores of ``experiments`` (default: every registered one); returns
    the seconds it took. ``say`` gets one line if it compiled (took longer than ``SLOW_S``)."""
    start = time.perf_counter()
    drop_stale_cache()
    for experiment in plugins.registered() if experiments is None else experiments:
        if experiment.warm is not None:
            experiment.warm()
    took = time.perf_counter() - start
    if say is not None and took > SLOW_S:
        say(f"compiled the rule cores in {took:.1f} s; later runs load them from numba's cache")
    return took


def due() -> tuple[plugins.Experiment, ...]:
    """The registered experiments whose cores are not all in numba's cache, current with their
    source (numba's own check of the cache index; every one, when a module that compiled code
    reads has changed). The others' processes load them side by side, and nothing needs
    compiling first, which saves a launch the loading here."""
    fresh = STAMP.is_file() and STAMP.read_text() == source_digest()
    return tuple(e for e in plugins.registered() if e.warm is not None
                 and not (fresh and all(_in_cache(f) for f in e.cores)))


def cached() -> bool:
    """True when no experiment's cores are :func:`due`."""
    return not due()


def _in_cache(core: Callable) -> bool:
    try:
        return bool(core._cache._cache_file._load_index())  # numba 0.68's cache index
    except Exception:  # another numba: warm up to be safe
        return False


def prepare(progress: bool = True) -> None:
    """:func:`warm` the experiments whose cores are :func:`due`, with a status line on the
    terminal while it works if ``progress``."""
    todo = due()
    if not todo:
        return
    if not progress:
        warm(experiments=todo)
        return
    console = Console(stderr=True)
    with console.status("loading the compiled rule cores (the first run compiles them)"):
        warm(console.print, todo)


def prepare_compiled_joints(progress: bool = True) -> None:
    """:func:`prepare`, then the joints' compiled waves (``--compiled-joints``,
    :mod:`evomas.agents.humanoid.joint_wave`) unless numba's cache holds them: compiled here, once, so that no
    joint process compiles them. Not part of :func:`warm`: compiling them costs more than all the
    other cores together, which a first run without that option should not pay."""
    prepare(progress)
    if joint_waves_cached():
        return
    if not progress:
        warm_joint_waves()
        return
    with Console(stderr=True).status("compiling the joints' waves (the first run with --compiled-joints does)"):
        warm_joint_waves()


def joint_waves_cached() -> bool:
    """Whether numba's cache holds the joints' compiled waves."""
    return all(_in_cache(f) for f in JOINT_WAVE_CORES)


def warm_joint_waves() -> None:
    """Load (or compile) the joints' compiled waves at every node position."""
    tree = hrp2_tree()
    joint_wave.JointWire("warm", tree, tree.hosted(0), jr.ReachParams(), (1.0, 1.0)).warm(every=True)
