"""``evomas humanoid reach``: the HRP-2-like body as 22 joint processes plus the world (chapter 4.1-4.4).

Defaults: half-sitting start, target (0.35, 0.25, 0.90) m in the left-sole frame (in front of
the left shoulder), uniform coefficients (1, the Jacobian-transpose baseline), K_s = 2 /s,
reached within 1 cm, the lockstep clock, at most 2000 cycles of 5 ms. ``--path line:X,Y,Z``
moves the target to X,Y,Z and back, ``--path circle:R`` turns it on a vertical circle of
radius R around the target; both once per ``--period`` cycles, and the run then lasts the
whole budget and reports the mean tracking error.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from evomas.agents.humanoid.coefficients import Coefficients, load
from evomas.agents.humanoid.joint_actor import JointSettings
from evomas.agents.humanoid.joint_rule import ReachParams
from evomas.agents.humanoid.joint_tree import BodySpec, JointTree, hrp2_tree, make_tree, neighbours
from evomas.bus.keys import joint_name
from evomas.experiments import cores, registry
from evomas.experiments.args import (
    UsageError,
    add_run_options,
    clock_settings,
    positive_float,
    positive_int,
    probability,
    usage_errors,
)
from evomas.experiments.faults import fault_events, fault_lines, from_options, supervised
from evomas.experiments.humanoid import evolve_cli, robustness
from evomas.experiments.humanoid.evolve import failed_mask
from evomas.experiments.runner import ROUTER, RunOptions, RunResult, run_experiment
from evomas.experiments.viewer import live_viewer
from evomas.world.humanoid.body_world_settings import BodyWorldSettings
from evomas.world.humanoid.reach import TargetPath

DEFAULT_TARGET = (0.35, 0.25, 0.9)


def point(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(abs(v) < 10 for v in values):
        raise argparse.ArgumentTypeError(f"expected X,Y,Z in metres, got {text!r}")
    return values  # type: ignore[return-value]


def path_spec(text: str) -> tuple[str, str]:
    kind, sep, arg = text.partition(":")
    if kind not in ("line", "circle") or not sep:
        raise argparse.ArgumentTypeError(f"bad path {text!r}: expected line:X,Y,Z or circle:RADIUS")
    return kind, arg


def target_path(ns: argparse.Namespace) -> TargetPath:
    if ns.path is None:
        return TargetPath("fixed", ns.target)
    kind, arg = ns.path
    try:
        if kind == "line":
            return TargetPath("line", ns.target, point(arg), period=ns.period)
        return TargetPath("circle", centre=ns.target, radius=positive_float(arg), period=ns.period)
    except argparse.ArgumentTypeError as err:
        raise UsageError(f"--path: {err}") from None


def topology(tree: JointTree) -> dict[str, list[str]]:
    """Each joint may read the agents within two hops of its nodes (parents, children, and one
    hop further for healing)."""
    return {joint_name(a): sorted(joint_name(tree.agents[n]) for n in set().union(*neighbours(tree, i)))
            for i, a in enumerate(tree.agents)}


def coefficients(ns: argparse.Namespace, tree: JointTree) -> Coefficients:
    if ns.params is None:
        return Coefficients.uniform(tree.agents)
    with usage_errors():
        return load(ns.params, tree.agents)


def failed_joints(text: str | None, tree: JointTree) -> list[str]:
    with usage_errors():
        mask = failed_mask(text, tree)
    return [] if mask is None else [a for a, f in zip(tree.agents, mask, strict=True) if f]


def body_world(ns: argparse.Namespace, spec: BodySpec, reach: ReachParams, path: TargetPath,
               **extra: Any) -> BodyWorldSettings:
    """The body world of a run: its clock from the run options, waiting for every joint of
    ``spec``, the time step and the trace as the options say; ``extra`` settings beside."""
    names = [joint_name(a) for a in make_tree(spec).agents]
    extra.setdefault("trace_path", str(ns.trace or ""))
    return BodyWorldSettings(clock_settings(ns, names, ns.ticks), spec, reach, ns.dt_ms / 1e3, path, **extra)


def bridgeable(tree: JointTree) -> Callable[[str, set[str]], bool]:
    """Whether joint ``name`` may fail while the joints ``down`` are: its neighbours bridge one
    dead node between two live ones, so not the root's agent (it sums the body), not an agent
    whose own nodes are adjacent (LLEG_JOINT0 hosts both hips), and not while a neighbour
    (one hop) is down."""
    alone = {a for a in range(len(tree.agents)) if int(tree.host[0]) != a
             and not any(int(tree.parent[k]) in tree.hosted(a) for k in tree.hosted(a))}

    def may_fail(name: str, down: set[str]) -> bool:
        a = tree.agents.index(name.split("/", 1)[1])
        near = {joint_name(tree.agents[n]) for n in set().union(*neighbours(tree, a, hops=1))}
        return a in alone and not near & down
    return may_fail


def run_body(experiment: str, coeffs: Coefficients, world: BodyWorldSettings, ns: argparse.Namespace) -> RunResult:
    """Start the ``world`` and one process per agent of its body, with the run's faults and
    restarts; return the run's result (its ``faults``: the plan they followed)."""
    tree = make_tree(world.tree)
    topo = topology(tree)
    for kill in ns.kill:
        if kill.name not in topo and kill.name != ROUTER:
            raise UsageError(f"--kill names {kill.name}, not a joint of this body")
    with usage_errors():
        policy, faults = from_options(ns, list(topo), world.clock.max_ticks, ns.seed, world.clock, bridgeable(tree))
    if ns.link_delay and ns.clock != "lockstep":
        raise UsageError("--link-delay needs the lockstep clock (under realtime the newest message is used anyway)")
    if ns.compiled_joints and (ns.clock != "lockstep" or ns.link_loss or ns.link_delay):
        raise UsageError("--compiled-joints needs the lockstep clock without --link-loss or --link-delay")
    joints = [JointSettings(world.tree, world.reach, *coeffs.of(a), clock=ns.clock, link_loss=ns.link_loss,
                            link_delay=ns.link_delay, seed=ns.seed, death_grace_s=world.clock.grace_s,
                            compiled=ns.compiled_joints)
              for a in tree.agents]
    actors = supervised([registry.actor(joint_name(a), s) for a, s in zip(tree.agents, joints, strict=True)],
                        policy, world.clock)
    if ns.compiled_joints:
        cores.prepare_compiled_joints(ns.progress)
    with live_viewer(ns) as viewer:
        result = run_experiment(experiment, topo, registry.world(world), actors,
                                RunOptions(recordings=ns.recordings, record=ns.record, kills=faults.schedule(),
                                           progress=ns.progress, listen=ns.listen, viewer=viewer, routers=ns.routers,
                                           settings_file=ns.resolved, spawn=ns.spawn or ""))
    result.faults = faults
    return result


def run_reach(ns: argparse.Namespace) -> int:
    tree = hrp2_tree()
    path = target_path(ns)
    world = body_world(ns, BodySpec("hrp2"), ReachParams(speed=ns.speed, reached=ns.threshold), path,
                       until_reached=path.kind == "fixed", failed=tuple(failed_joints(ns.fail, tree)))
    result = run_body("humanoid", coefficients(ns, tree), world, ns)
    print_summary(result, path)
    return 0


def print_summary(result: RunResult, path: TargetPath) -> None:
    s = result.summary
    status = f"reached after {s['reached_at']} cycles" if s["reached_at"] else "not reached"
    print(f"run {result.run}: {status} ({s['ticks']} cycles, {s['clock']}, {s['wall_s']:.1f} s wall, "
          f"{s['ticks'] / max(s['wall_s'], 1e-9):.0f} cycles/s)")
    body = "" if s["com_margin"] == float("inf") else (  # the planar arm has no mass and no feet
        f", energy (eq. 7) {s['energy']:.1f} J, smallest COM margin {100 * s['com_margin']:.1f} cm"
        f"{' (outside the footprint: falls)' if s['com_margin'] < 0 else ''}, "
        f"right-sole drift {100 * s['sole_drift']:.1f} cm")
    print(f"  final distance {100 * s['distance']:.2f} cm, hand path {s['path_length']:.3f} m{body}")
    if path.kind != "fixed":
        print(f"  {path.kind} path: mean tracking error {100 * s['tracking_error']:.2f} cm")
    for line in fault_events(s["dead"], s.get("restarted", []), []):
        print(line)
    if s["late"]:
        print(f"  late or missing commands: {s['late']}")
    if s.get("link_lost"):
        print(f"  wave messages lost on their links: {s['link_lost']}, commands held at 0 for stale values: "
              f"{s['stale_commands']}")
    print("\n".join(fault_lines(result.faults, s, result.events) + result.footer()))


def add_body_options(p: argparse.ArgumentParser, ticks: int) -> None:
    p.add_argument("--ticks", type=positive_int, default=ticks, help="cycle budget")
    p.add_argument("--speed", type=positive_float, default=ReachParams.speed, help="K_s (1/s)")
    p.add_argument("--threshold", type=positive_float, default=ReachParams.reached, help="reached within (m)")
    p.add_argument("--dt-ms", type=positive_float, default=5.0, help="world time step (ms)")
    p.add_argument("--period-ms", type=positive_float, default=5.0, help="realtime clock period (ms)")
    p.add_argument("--trace", type=Path, help="write the joint trajectories (npz) here")
    p.add_argument("--seed", type=int, default=1, help="seed of the chaos schedule and of the link losses")
    p.add_argument("--link-loss", type=probability, default=0.0, metavar="P",
                   help="each wave message lost on its link with probability P, at the receiver (keyed by the "
                        "seed); a lost one is replaced by the last value heard (evomas/agents/humanoid/joint_links.py)")
    p.add_argument("--link-delay", type=int, default=0, choices=range(0, 101), metavar="TICKS",
                   help="each wave message serves the receiver TICKS cycles after it was sent (lockstep)")
    p.add_argument("--compiled-joints", action="store_true",
                   help="the joints play their waves compiled (lockstep, no link faults): in most runs a quarter "
                        "to a half more cycles/s, but each joint loads numba first (5-10 s more at launch on two "
                        "cores): worth it beyond about a thousand cycles (evomas/agents/humanoid/joint_wave.py)")
    add_run_options(p)


def add_parser(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    p = sub.add_parser("humanoid", help="the HRP-2-like body as 22 joint agents (chapter section 4)")
    verbs = p.add_subparsers(dest="verb", required=True, parser_class=type(p))
    r = verbs.add_parser("reach", help="reach a target (or follow a path) with the left hand")
    r.add_argument("--target", type=point, default=DEFAULT_TARGET, metavar="X,Y,Z", help="m, left-sole frame")
    r.add_argument("--params", type=Path, help="coefficients file (evomas humanoid evolve)")
    r.add_argument("--path", type=path_spec, metavar="line:X,Y,Z|circle:R",
                   help='move the target: to X,Y,Z and back, or on a vertical circle of radius R')
    r.add_argument("--period", type=positive_int, default=800, help="cycles per path round trip or turn")
    r.add_argument("--fail", metavar="JOINT[,JOINT...]", help="lock these actuators")
    add_body_options(r, 2000)
    r.set_defaults(func=run_reach)
    evolve_cli.add_parser(verbs)
    robustness.add_parsers(verbs)
    return verbs
