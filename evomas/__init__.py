"""evomas's public API: what a package of its own needs to add an experiment (see
``docs/design/plugins.md``), in one namespace, so that it needs none of the layers' modules.

- :class:`Experiment`: what an experiment brings (its commands, process kinds, worlds and
  compiled cores), registered under the entry-point group ``evomas.experiments``;
- :class:`Actor`, :func:`run_actor`, :func:`parse_context`: one process of a run, one message
  at a time, and its ``main``;
- :class:`ActorSpec`, :func:`run_experiment` with its :class:`RunOptions`, :class:`RunResult`,
  :class:`RunFailed`: a run of processes on the bus, supervised, recorded, with its faults;
- :class:`ClockSettings`, :func:`add_run_options`, :func:`clock_settings`: the clock and the
  options every run command shares (``--clock``, ``--record``, ``--kill`` ...);
- a robot rule of the chapter's arena world (``docs/design/rules.md``): :class:`RobotRule`
  (its params, brains and pure step), :class:`RuleActor` (its robot process),
  :class:`RuleProcess` and :func:`add_rule_command` (``evomas NAME`` with every option of
  ``evomas swarm``), :func:`simulate` and :func:`optimal_share` (the batch kernel), and what a
  rule reads and writes: the observations it may declare besides the chapter's
  (``OBSERVATIONS``), :class:`Sensed`, :class:`State`, :class:`Action`, :class:`Messages`, :class:`Kind`,
  :class:`Event`, ``STOPPED``,
  ``N_WORDS``, ``N_ACTIONS``, :func:`update_fitness` (eq. 1), :func:`is_optimal`, the keyed
  draws :func:`uniform` and :func:`integers` with purposes from ``PLUGIN_PURPOSES`` up; the
  chapter's own rule is ``CHAPTER_RULE`` with its settings :class:`RobotParams`, its arena
  world's settings :class:`SwarmSettings`;
- :func:`arena_beside`: a recording's views, the arena beside a rule's own (its blueprint);
- :class:`ReachFitness`: a fitness of the humanoid's reaching (``evomas humanoid evolve
  --fitness package.module:NAME``), a pure measure of the reaches' :class:`ReachTotals`;
- results people look at: :func:`write_csv`, :func:`pyplot` (headless matplotlib) and
  :func:`replacing` (a file written whole or not at all);
- runs from Python: :func:`swarm`, :func:`sweep`, :func:`study`, :func:`reach`, :func:`evolve`
  and :func:`call` for any command (a package's too), each with the command's options as
  keyword arguments, returning a :class:`Run`; bad options raise :class:`UsageError`.

Each name is imported from its module when it is first used (module ``__getattr__``), so that
``import evomas`` loads none of the layers, neither numba's compiled cores nor rerun: a
process forked from a warm parent, or a notebook, pays only for what it uses.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# public name -> (its module, its name there)
_PUBLIC: dict[str, tuple[str, str]] = {
    "Action": ("evomas.agents.swarm.tables", "Action"),
    "Actor": ("evomas.bus.actor", "Actor"),
    "ActorSpec": ("evomas.bus.launcher", "ActorSpec"),
    "CHAPTER_RULE": ("evomas.agents.swarm.robot_rule", "RULE"),
    "ClockSettings": ("evomas.world.clock", "ClockSettings"),
    "Event": ("evomas.agents.swarm.tables", "Event"),
    "Experiment": ("evomas.experiments.plugins", "Experiment"),
    "GROUP": ("evomas.experiments.plugins", "GROUP"),
    "Kind": ("evomas.agents.swarm.tables", "Kind"),
    "Messages": ("evomas.agents.swarm.rule", "Messages"),
    "N_ACTIONS": ("evomas.agents.swarm.tables", "N_ACTIONS"),
    "N_WORDS": ("evomas.agents.swarm.tables", "N_WORDS"),
    "OBSERVATIONS": ("evomas.agents.swarm.rule", "OBSERVATIONS"),
    "PLUGIN_PURPOSES": ("evomas.agents.rng", "PLUGIN_PURPOSES"),
    "PluginError": ("evomas.experiments.plugins", "PluginError"),
    "ReachFitness": ("evomas.world.humanoid.fitness", "ReachFitness"),
    "ReachTotals": ("evomas.world.humanoid.reach", "Totals"),
    "RobotParams": ("evomas.agents.swarm.robot_rule", "RobotParams"),
    "RobotRule": ("evomas.agents.swarm.rule", "RobotRule"),
    "Sensed": ("evomas.agents.swarm.rule", "Sensed"),
    "RuleActor": ("evomas.agents.swarm.rule_actor", "RuleActor"),
    "RuleProcess": ("evomas.experiments.swarm.swarm_cli", "RuleProcess"),
    "RunFailed": ("evomas.experiments.runner", "RunFailed"),
    "RunResult": ("evomas.experiments.runner", "RunResult"),
    "STOPPED": ("evomas.agents.swarm.tables", "STOPPED"),
    "State": ("evomas.agents.swarm.tables", "State"),
    "SwarmSettings": ("evomas.world.swarm.swarm_world", "SwarmSettings"),
    "add_rule_command": ("evomas.experiments.swarm.swarm_cli", "add_rule_command"),
    "add_run_options": ("evomas.experiments.args", "add_run_options"),
    "arena_beside": ("evomas.world.blueprints", "arena_beside"),
    "clock_settings": ("evomas.experiments.args", "clock_settings"),
    "integers": ("evomas.agents.rng", "integers"),
    "is_optimal": ("evomas.agents.swarm.swarm_ops", "is_optimal"),
    "optimal_share": ("evomas.experiments.swarm.swarm_kernel", "optimal_share"),
    "parse_context": ("evomas.bus.session", "parse_context"),
    "pyplot": ("evomas.experiments.outputs", "pyplot"),
    "registered": ("evomas.experiments.plugins", "registered"),
    "replacing": ("evomas.experiments.outputs", "replacing"),
    "run_actor": ("evomas.bus.actor", "run_actor"),
    "KernelOptions": ("evomas.experiments.swarm.swarm_kernel", "KernelOptions"),
    "RunOptions": ("evomas.experiments.runner", "RunOptions"),
    "run_experiment": ("evomas.experiments.runner", "run_experiment"),
    "simulate": ("evomas.experiments.swarm.swarm_kernel", "simulate"),
    "uniform": ("evomas.agents.rng", "uniform"),
    "update_fitness": ("evomas.agents.swarm.swarm_ops", "update_fitness"),
    "write_csv": ("evomas.experiments.outputs", "write_csv"),
    "Run": ("evomas.experiments.cli", "Run"),
    "UsageError": ("evomas.experiments.args", "UsageError"),
    "call": ("evomas.experiments.cli", "call"),
    "evolve": ("evomas.experiments.cli", "evolve"),
    "reach": ("evomas.experiments.cli", "reach"),
    "study": ("evomas.experiments.cli", "study"),
    "sweep": ("evomas.experiments.cli", "sweep"),
    "swarm": ("evomas.experiments.cli", "swarm"),
}
__all__ = sorted(_PUBLIC)

if TYPE_CHECKING:
    from evomas.agents.rng import PLUGIN_PURPOSES, integers, uniform
    from evomas.agents.swarm.robot_rule import RULE as CHAPTER_RULE
    from evomas.agents.swarm.robot_rule import RobotParams
    from evomas.agents.swarm.rule import OBSERVATIONS, Messages, RobotRule, Sensed
    from evomas.agents.swarm.rule_actor import RuleActor
    from evomas.agents.swarm.swarm_ops import is_optimal, update_fitness
    from evomas.agents.swarm.tables import N_ACTIONS, N_WORDS, STOPPED, Action, Event, Kind, State
    from evomas.bus.actor import Actor, run_actor
    from evomas.bus.launcher import ActorSpec
    from evomas.bus.session import parse_context
    from evomas.experiments.args import UsageError, add_run_options, clock_settings
    from evomas.experiments.cli import Run, call, evolve, reach, study, swarm, sweep
    from evomas.experiments.outputs import pyplot, replacing, write_csv
    from evomas.experiments.plugins import GROUP, Experiment, PluginError, registered
    from evomas.experiments.runner import RunFailed, RunOptions, RunResult, run_experiment
    from evomas.experiments.swarm.swarm_cli import RuleProcess, add_rule_command
    from evomas.experiments.swarm.swarm_kernel import KernelOptions, optimal_share, simulate
    from evomas.world.blueprints import arena_beside
    from evomas.world.clock import ClockSettings
    from evomas.world.humanoid.fitness import ReachFitness
    from evomas.world.humanoid.reach import Totals as ReachTotals
    from evomas.world.swarm.swarm_world import SwarmSettings


def __getattr__(name: str) -> Any:
    """The public name ``name``, imported from its module on first use and kept."""
    if name not in _PUBLIC:
        raise AttributeError(f"module 'evomas' has no attribute {name!r}")
    module, attribute = _PUBLIC[name]
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return list(__all__)
