"""``evomas swarm``: the distributed GA of chapter section 3, one process per robot; and the
same command for any other robot rule of the arena world (:func:`add_rule_command`).

Defaults: 4 robots (the real experiment), the 4.80 x 3.60 m arena with 8 obstacles, the
lockstep clock, until every live robot carries an optimum or 300000 cycles (75 minutes of
robot time at 15 ms). Robot slots for late joiners are part of the access-control list from
the start (``--join`` and ``--spare``), since the router's policy cannot change while it runs.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from evomas.agents.swarm.robot_rule import RobotParams
from evomas.agents.swarm.rule import RobotRule, load_rule
from evomas.agents.swarm.rule_actor import rule_settings
from evomas.agents.swarm.swarm_ops import as_bits
from evomas.agents.swarm.tables import ACTION_NAMES
from evomas.bus.keys import robot_name
from evomas.bus.launcher import ActorSpec
from evomas.experiments import overrides, registry
from evomas.experiments.args import (
    UsageError,
    add_arena_settings,
    add_run_options,
    add_stop_rule,
    clock_settings,
    positive_float,
    positive_int,
    probability,
    usage_errors,
)
from evomas.experiments.faults import FaultPlan, fault_events, fault_lines, from_options, supervised
from evomas.experiments.runner import ROUTER, RunOptions, Spawn, run_experiment
from evomas.experiments.viewer import live_viewer
from evomas.world.swarm.arena import ArenaParams
from evomas.world.swarm.swarm_world import DEAD_MODES, SwarmSettings
from evomas.world.swarm.swarm_world_settings import SwarmWorldSettings


def join_spec(text: str) -> tuple[int, int]:
    count, sep, tick = text.partition("@")
    if not sep or not count.isdigit() or not tick.isdigit() or int(count) < 1:
        raise argparse.ArgumentTypeError(f"bad join {text!r}: expected COUNT@TICK, e.g. 2@5000")
    return int(count), int(tick)


def settings_from(ns: argparse.Namespace) -> SwarmSettings:
    arena = replace(ArenaParams(n_obstacles=ns.obstacles, sense_noise=ns.sense_noise, ir_loss=ns.ir_loss,
                                 ir_delay=ns.ir_delay),
                    **dict(ns.arena))
    with usage_errors():
        return overrides.apply(SwarmSettings(arena=arena, arena_seed=ns.arena_seed, dead_mode=ns.dead,
                                             stop_rule=ns.stop_rule),
                               {path: v for path, v in _changes(ns) if not path.startswith("rule.")})


def _changes(ns: argparse.Namespace) -> list[tuple[str, Any]]:
    """The settings' changes: the options made from the settings classes, then ``--set``'s."""
    return overrides.field_changes(ns, ns.field_options)


def _plan(ns: argparse.Namespace) -> tuple[list[str], list[tuple[int, str]]]:
    """Initial robot names and (tick, name) of the late joiners."""
    names = [robot_name(i) for i in range(ns.robots)]
    late, nxt = [], ns.robots
    for count, tick in ns.join:
        late += [(tick, robot_name(nxt + k)) for k in range(count)]
        nxt += count
    return names, late


RULE_PROCESS = "evomas.agents.swarm.rule_actor"  # the robot process of the rule its settings name


@dataclass(frozen=True)
class RuleProcess:
    """The robot processes of a rule other than the chapter's: the rule (``package.module:NAME``
    of its :class:`evomas.agents.swarm.rule.RobotRule`, which the world imports too, for its
    blueprint), its ``params`` (None: the defaults), and the ``module`` run as each robot: ""
    for evomas's own (:mod:`evomas.agents.swarm.rule_actor`), else a package's
    :class:`evomas.agents.swarm.rule_actor.RuleActor` ``main``."""

    rule: str
    params: Any = None
    module: str = ""

    @property
    def robot_rule(self) -> RobotRule:
        return load_rule(self.rule)

    def spec(self, name: str, seed: int) -> ActorSpec:
        kind = self.robot_rule.params
        params = kind() if self.params is None else self.params
        if self.module:
            return ActorSpec(name, self.module, rule_settings(kind)(seed, params))
        return ActorSpec(name, RULE_PROCESS, rule_settings(kind, True)(seed, params, rule=self.rule))


@dataclass(frozen=True)
class SwarmRun:
    """The processes of one swarm run: the ACL's topology (one area per robot slot), the world,
    the robots that start, and the spec of robot ``name`` (any later joiner's)."""

    topology: dict[str, list[str]]
    world: ActorSpec
    robots: list[ActorSpec]
    robot: Callable[[str], ActorSpec]


def swarm_run(world: SwarmWorldSettings, rule: RuleProcess | None = None) -> SwarmRun:
    """The run of ``world``: its clock's actors start, every slot has an area in the ACL; the
    robots run the chapter's rule, or ``rule``."""
    if rule is None:
        robot = partial(registry.actor, settings=rule_settings(RobotParams)(world.seed, world.swarm.robot))
    else:
        robot, world = partial(rule.spec, seed=world.seed), replace(world, rule=rule.rule)
    return SwarmRun({robot_name(i): [] for i in range(world.slots)}, registry.world(world),
                    [robot(n) for n in world.clock.actors], robot)


def rule_ref(text: str) -> RuleProcess:
    """argparse type of ``--rule PACKAGE.MODULE:NAME``: that rule, for the batch kernel (no
    robot processes)."""
    try:
        load_rule(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return RuleProcess(text)


def rule_process(ns: argparse.Namespace) -> RuleProcess | None:
    """The rule a command runs (None: the chapter's), its params as its options and ``--set
    rule.*`` changed them."""
    if ns.rule is None:
        return None
    changes = {path.removeprefix("rule."): v for path, v in _changes(ns) if path.startswith("rule.")}
    with usage_errors():
        return replace(ns.rule, params=overrides.apply(ns.rule.robot_rule.params(), changes))


def run(ns: argparse.Namespace) -> int:
    names, late = _plan(ns)
    slots = len(names) + len(late) + ns.spare
    clock = clock_settings(ns, names, ns.ticks)
    plan = swarm_run(SwarmWorldSettings(clock, slots, ns.seed, settings_from(ns), ns.until_converged,
                                        str(ns.trace or "")), rule_process(ns))
    for kill in ns.kill:
        if kill.name not in plan.topology and kill.name != ROUTER:
            raise UsageError(f"--kill names {kill.name}, not a robot of this run")
    with usage_errors():
        policy, faults = from_options(ns, names, ns.ticks, ns.seed, clock)
    robots = supervised(plan.robots, policy, clock)
    schedule = faults.schedule() + [Spawn(replace(plan.robot(n), restart=robots[0].restart), t) for t, n in late]
    with live_viewer(ns) as viewer:
        result = run_experiment(ns.command, plan.topology, plan.world, robots,
                                RunOptions(recordings=ns.recordings, record=ns.record, kills=schedule,
                                           progress=ns.progress, listen=ns.listen, viewer=viewer, routers=ns.routers,
                                           settings_file=ns.resolved, spawn=ns.spawn or ""))
    print_summary(result, faults)
    return 0


def policy_text(chrom: list[int]) -> str:
    if min(chrom) < 0:
        return "no genome"
    bits = "".join(map(str, as_bits(np.array(chrom))))
    words = " ".join(bits[i:i + 4] for i in range(0, 20, 4))
    return f"{words}  ({', '.join(ACTION_NAMES[a] for a in chrom)})"


def counts_text(summary: dict) -> str:
    """The run's two counts, named as its rule names them (the chapter's: crossover changes
    and mutations)."""
    names = summary.get("counted", ["crossovers", "mutations"])
    words = [("crossover changes" if n == "crossovers" else n.replace("_", " ")) for n in names]
    return f"{summary['crossovers']} {words[0]}, {summary['mutations']} {words[1]}"


def print_summary(result, faults: FaultPlan | None = None) -> None:
    s = result.summary
    conv = s["converged_at"]
    print(f"run {result.run}: {s['ticks']} cycles ({s['clock']}) in {s['wall_s']:.1f} s, "
          f"{'converged after ' + str(conv) + ' cycles' if conv else 'not converged'}; "
          f"{counts_text(s)}, {s['late']} late actions, "
          f"explored {100 * s['explored_fraction']:.0f} % of the arena")
    for name, chrom in sorted(s["policies"].items(), key=lambda kv: int(kv[0].split("/")[1])):
        mark = "optimal" if s["optimal"].get(name) else ("dead" if name not in s["optimal"] else "")
        print(f"  {name:9s} {policy_text(chrom)} {mark}")
    for line in fault_events(s["dead"], s.get("restarted", []), s["joined"]):
        print(line)
    print("\n".join(fault_lines(faults or FaultPlan(), s, result.events) + result.footer()))


def add_parser(sub: argparse._SubParsersAction) -> None:
    _add_command(sub, "swarm", "the distributed GA of chapter section 3, one process per robot", None)


def add_rule_command(sub: argparse._SubParsersAction, name: str, help: str, rule: RuleProcess,
                     until_converged: bool = False) -> None:
    """Add ``evomas NAME``: a run of ``rule``'s robot processes in the chapter's arena world,
    with every option of ``evomas swarm`` (faults, clocks, recording, joins ...) and one option
    per field of the rule's params, with the help its source gives each field
    (:func:`evomas.experiments.overrides.add_field_options`; ``--set rule.<field>=V`` too); by
    default for its whole cycle budget. ValueError if a field's option is one of those."""
    _add_command(sub, name, help, rule, until_converged)


def _add_command(sub: argparse._SubParsersAction, name: str, help: str, rule: RuleProcess | None,
                 until_converged: bool = True) -> None:
    p = sub.add_parser(name, help=help)
    p.add_argument("--robots", type=positive_int, default=4,
                   help='robot processes at the start (default 4, the real experiment)')
    p.add_argument("--seed", type=int, default=1, help="seed of the placement and of every robot's draws")
    p.add_argument("--obstacles", type=int, default=ArenaParams.n_obstacles, choices=range(0, 31), metavar="K",
                   help='circular obstacles in the arena')
    p.add_argument("--arena-seed", type=int, default=0, help="seed of the obstacles' layout")
    add_arena_settings(p)
    add_stop_rule(p)
    overrides.add_set_option(p)
    p.add_argument("--ticks", type=positive_int, default=300_000, help="cycle budget")
    p.add_argument("--until-converged", action=argparse.BooleanOptionalAction, default=until_converged,
                   help="stop once every live robot carries an optimum (default: %(default)s)")
    p.add_argument("--period-ms", type=positive_float, default=15.0, help="realtime clock period")
    p.add_argument("--dead", choices=DEAD_MODES, default="obstacle", help="what a dead robot becomes")
    p.add_argument("--join", type=join_spec, action="append", default=[], metavar="COUNT@TICK",
                   help="start COUNT more robots once the world reaches TICK (lockstep: the world holds "
                        "until they are up, so they take part from TICK exactly)")
    p.add_argument("--spare", type=int, default=0, help="free robot slots for robots started by hand")
    p.add_argument("--sense-noise", type=probability, default=0.0,
                   help='probability that a state reading is replaced at random')
    p.add_argument("--ir-loss", type=probability, default=0.0,
                   help="probability that one IR message is lost on its link (keyed by the seed)")
    p.add_argument("--ir-delay", type=int, default=0, choices=range(0, 101), metavar="CYCLES",
                   help="every IR message arrives CYCLES cycles later than the next one (a slow relay)")
    p.add_argument("--trace", type=Path, help="write the trajectories (npz) here")
    add_run_options(p)
    params, path = (rule.robot_rule.params, "rule") if rule else (RobotParams, "robot")
    made = overrides.add_field_options(p, params, path, f"the robots' rule ({params.__name__}; "
                                                        f"--set {path}.<field>=V too)")
    p.set_defaults(func=run, rule=rule, command=name, field_options=made)
