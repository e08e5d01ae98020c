"""Benchmark of the humanoid: the 22 joint processes, the batch kernel, one agent-style cycle.

- ``actor_cycles_per_s``: a lockstep run of the 22 joint processes (target out of reach, so
  it runs ``--ticks`` cycles), cycles / wall time of the world's tick loop; target 200 (5 ms).
- ``launch_s_22``: seconds from that run's start to its first tick (23 processes started, every
  joint alive).
- ``compiled_cycles_per_s``, ``launch_s_22_compiled``: the same with ``--compiled-joints`` (the
  joints' compiled waves, :mod:`evomas.agents.humanoid.joint_wave`), run right after.
- ``hop_us``: the actor layer's one-way hop, measured in the same run: half the tick time of
  a lockstep world with one echo actor (two hops per tick). ``hop_bound_cycles_per_s`` =
  1 / (hop x wave depth), the depth being encoder + up wave + down wave + command;
  ``actor_to_hop_bound`` is the ratio of the two.
- ``bound_cycles_per_s`` (``--bound``): the same 22-process run with the joints' rule and strict
  decoder removed (:mod:`bound_joint`: the same waits, subscriptions and messages, zeros inside).
- ``kernel_us_per_robot_cycle``: the batch kernel (rule, integration, the world's measures)
  over ``--batch`` rollouts, set-up excluded; target 5 us.
- ``agent_cycle_ms``: one cycle of the whole body computed agent by agent (batch of one, every
  node in turn, as the chapter's Matlab simulator did: 0.68 ms), with its breakdown into
  kinematics, derivative, distances and command (``share_*``).

Usage: ``python bench/bench_humanoid.py``; the last line is JSON. Medians of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
from bench_actors import answered, bare
from spread import medians, rounded

from evomas.agents.humanoid import joint_rule as jr
from evomas.agents.humanoid.coefficients import Coefficients
from evomas.agents.humanoid.joint_actor import JointSettings
from evomas.agents.humanoid.joint_rule import ReachParams
from evomas.agents.humanoid.joint_tree import BodySpec, hrp2_tree, wave_depth
from evomas.bus import stages
from evomas.bus.keys import joint_name
from evomas.bus.launcher import ActorSpec, Launcher
from evomas.experiments import registry
from evomas.experiments.cli import build_parser
from evomas.experiments.humanoid.humanoid_cli import body_world, run_body, topology
from evomas.experiments.humanoid.humanoid_kernel import Humanoid, RolloutOptions, rollout
from evomas.experiments.runner import RunOptions, run_experiment
from evomas.world.clock import ClockSettings
from evomas.world.demo_world import DemoWorldSettings
from evomas.world.humanoid.reach import TargetPath, integrate

UNREACHABLE = "1.5,0.25,0.9"
BOUND_JOINT = str(Path(__file__).with_name("bound_joint.py"))


def hop_s(ticks: int) -> float:
    world = registry.world(DemoWorldSettings(ClockSettings(("demo/0",), max_ticks=ticks)))
    result = run_experiment("bench-hop", {"demo/0": []}, world, [registry.actor("demo/0")],
                            RunOptions(record=False, progress=False))
    return result.summary["wall_s"] / ticks / 2


def reach_run(ticks: int, compiled: bool = False):
    """The options and the body world of a ``ticks``-cycle reach towards an unreachable target."""
    ns = build_parser().parse_args(["humanoid", "reach", "--no-record", "--no-progress", "--target", UNREACHABLE,
                                    *(["--compiled-joints"] if compiled else [])])
    ns.ticks = ticks
    return ns, body_world(ns, BodySpec(), ReachParams(), TargetPath("fixed", ns.target))


def actor_run(ticks: int, compiled: bool = False) -> tuple[float, float]:
    """The 22 joint processes' cycles per second, and seconds from the run's start to its first
    tick; ``compiled``: their compiled waves."""
    ns, world = reach_run(ticks, compiled)
    result = run_body("bench-humanoid", Coefficients.uniform(hrp2_tree().agents), world, ns)
    s = answered(result.summary, len(hrp2_tree().agents))
    return s["ticks"] / s["wall_s"], result.launch_s


def bound_run(ticks: int) -> float:
    """Cycles per second of the same lockstep run with :class:`bound_joint.BoundJoint` processes
    (the waves' messages, no rule, no strict decoder)."""
    _, world = reach_run(ticks)
    tree = hrp2_tree()
    joints = [ActorSpec(joint_name(a), BOUND_JOINT, JointSettings(world.tree, world.reach)) for a in tree.agents]
    result = run_experiment("bench-bound", topology(tree), registry.world(world), joints,
                            RunOptions(record=False, progress=False))
    s = answered(result.summary, len(joints))
    return s["ticks"] / s["wall_s"]


def wave_stages(ticks: int) -> dict[str, float]:
    """The 22-joint lockstep run with ``EVOMAS_STAGES`` on: the p50/p99 of one hop of the wave
    (a neighbour's put to the joint's callback, median over the joints) and of a joint's
    handling of a message (decoding included), the messages delivered to the joints and to the
    world per tick, and a bare zenoh-python hop (half its round trip) through a router measured
    just before; ``compiled_*``: the same with the compiled waves."""
    with Launcher(f"bench-{uuid.uuid4().hex[:6]}", {"demo/0": [], "demo/1": []}, record=False) as launcher:
        _, bare_rtt = bare(launcher, 1000)
    out = {"bare_hop_us": bare_rtt / 2}
    for prefix, compiled in (("", False), ("compiled_", True)):
        joints, world = staged_run(ticks, compiled)
        out.update({f"{prefix}hop_p50_us": statistics.median(t["hop"]["p50_us"] for t in joints),
                    f"{prefix}hop_p99_us": statistics.median(t["hop"]["p99_us"] for t in joints),
                    f"{prefix}handle_p50_us": statistics.median(_handling_p50(t) for t in joints),
                    f"{prefix}deliveries_per_tick": sum(t["queue"]["n"] for t in joints) / ticks})
    out["world_deliveries_per_tick"] = world["queue"]["n"] / ticks
    return out


def staged_run(ticks: int, compiled: bool) -> tuple[list[dict], dict]:
    """The joints' and the world's stage tables of one run with ``EVOMAS_STAGES`` on."""
    with tempfile.TemporaryDirectory() as folder:
        os.environ[stages.ENV] = folder
        try:
            actor_run(ticks, compiled)
        finally:
            os.environ.pop(stages.ENV)
        tables = {p.stem: json.loads(p.read_text()) for p in Path(folder).glob("*.json")}
    return [t for name, t in tables.items() if name.startswith("joint-")], tables["world"]


def _handling_p50(table: dict) -> float:
    """A message's handling (p50, us): decoding and handling by the codec's path, the one call
    (and the puts) by the compiled one."""
    return table["handle"]["p50_us"] + (table["decode"]["p50_us"] if "decode" in table else 0.0)


def kernel_us(batch: int, cycles: int) -> float:
    h = Humanoid()
    rng = np.random.default_rng(0)
    targets = np.array([0.35, 0.25, 0.9]) + rng.uniform(-0.15, 0.15, (batch, 3))
    alphas = rng.uniform(-1, 1, (2, batch, 22))
    rollout(h, h.start(batch), targets, alphas[0], alphas[1], 1)  # load the compiled cores first
    start = time.perf_counter()
    out = rollout(h, h.start(batch), targets, alphas[0], alphas[1], cycles, RolloutOptions(until_reached=False))
    return (time.perf_counter() - start) / (out.totals.steps * batch) * 1e6


def agent_cycle(cycles: int) -> dict[str, float]:
    """The body cycle node by node at batch one, each phase timed (ms per cycle), the node steps
    compiled (a joint process runs them interpreted: ``evomas.agents.humanoid.joint_actor``); the first cycle,
    which loads them, is not timed."""
    h = Humanoid()
    tree, p = h.tree, h.params
    q, target, ones = h.start(1), np.array([[1.5, 0.25, 0.9]]), np.ones((1, 22))
    spent = dict.fromkeys(("kinematics", "derivative", "distances", "command"), 0.0)
    for cycle in range(cycles + 1):
        if cycle == 1:
            spent = dict.fromkeys(spent, 0.0)
        t0 = time.perf_counter()
        loc = [jr.local(tree, k, q[:, tree.host[k]]) for k in range(len(tree.nodes))]
        ups, inner = [None] * len(loc), [None] * len(loc)
        for k in range(len(loc) - 1, -1, -1):
            ups[k], *inner[k] = jr.node_up(tree, k, loc[k][0], [ups[c] for c in tree.children(k)])
        frames = [None] * len(loc)
        for k in range(len(loc)):
            parent = np.eye(4)[None] if tree.parent[k] < 0 else frames[tree.parent[k]]
            frames[k] = jr.node_down(tree, k, parent, loc[k][0])
        t1 = time.perf_counter()
        glob = jr.root_global(tree, p, ups[0], target)
        t2 = time.perf_counter()
        grads = np.zeros((2, 1, 22))
        for k in range(len(loc)):
            parent = np.eye(4)[None] if tree.parent[k] < 0 else frames[tree.parent[k]]
            gt, gc = jr.node_gradients(tree, k, parent, loc[k][1], *inner[k], glob)
            grads[:, :, tree.host[k]] += gt, gc
        t3 = time.perf_counter()
        q = integrate(tree, q, jr.command(p, ones, ones, glob, grads[0], grads[1]), h.dt, np.zeros((1, 22), bool))
        t4 = time.perf_counter()
        for key, dt in zip(spent, (t1 - t0, t3 - t2, t2 - t1, t4 - t3), strict=True):
            spent[key] += dt
    total = sum(spent.values())
    return {"agent_cycle_ms": total / cycles * 1e3, **{f"share_{k}": v / total for k, v in spent.items()}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bound", action="store_true",
                    help="also the joints' path with the rule and the decoder removed (bound_cycles_per_s)")
    args = ap.parse_args()
    runs = []
    for _ in range(args.repeat):
        hop = hop_s(1000)
        cps, launch = actor_run(args.ticks)
        compiled, compiled_launch = actor_run(args.ticks, compiled=True)
        bound = 1 / (hop * wave_depth(hrp2_tree()))
        runs.append({"actor_cycles_per_s": cps, "launch_s_22": launch, "compiled_cycles_per_s": compiled,
                     "launch_s_22_compiled": compiled_launch, "hop_us": hop * 1e6,
                     "hop_bound_cycles_per_s": bound,
                     "actor_to_hop_bound": cps / bound, "kernel_us_per_robot_cycle": kernel_us(args.batch, 50),
                     **agent_cycle(200)})
        if args.bound:
            runs[-1]["bound_cycles_per_s"] = bound_run(args.ticks)
        print(json.dumps({k: round(v, 4) for k, v in runs[-1].items()}), file=sys.stderr)
    median = medians(runs)
    median["wave_depth"] = wave_depth(hrp2_tree())
    median.update({k: round(v, 2) for k, v in wave_stages(args.ticks).items()})
    median["kernel_ratio_to_5us"] = round(5 / median["kernel_us_per_robot_cycle"], 3)
    median["agent_cycle_ratio_to_matlab_0.68ms"] = round(0.68 / median["agent_cycle_ms"], 3)
    print(json.dumps(rounded(median)))


if __name__ == "__main__":
    main()
