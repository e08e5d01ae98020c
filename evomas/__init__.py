"""evomas's public API: what a package of its own needs to add an experiment (see
``docs/design/plugins.md``), under one name, so that it imports nothing as generic as
``agents`` or ``world``.

- :class:`Experiment`: what an experiment brings (its commands, process kinds, worlds and
  compiled cores), registered under the entry-point group ``evomas.experiments``;
- :class:`Actor`, :func:`run_actor`, :func:`parse_context`: one process of a run, one message
  at a time, and its ``main``;
- :class:`ActorSpec`, :func:`run_experiment`, :class:`RunResult`, :class:`RunFailed`: a run of
  processes on the bus, supervised, recorded, with its faults;
- :class:`ClockSettings`, :func:`add_run_options`, :func:`clock_settings`: the clock and the
  options every run command shares (``--clock``, ``--record``, ``--kill`` ...);
- a robot rule of the chapter's arena world (``docs/design/rules.md``): :class:`RobotRule`
  (its params, brains and pure step), :class:`RuleActor` (its robot process),
  :class:`RuleProcess` and :func:`add_rule_command` (``evomas NAME`` with every option of
  ``evomas swarm``), :func:`simulate` and :func:`optimal_share` (the batch kernel), and what a
  rule reads and writes: the observations it may declare besides the chapter's
  (``OBSERVATIONS``), :class:`State`, :class:`Action`, :class:`Messages`, :class:`Kind`,
  :class:`Event`, ``STOPPED``,
  ``N_WORDS``, ``N_ACTIONS``, :func:`update_fitness` (eq. 1), :func:`is_optimal`, the keyed
  draws :func:`uniform` and :func:`integers` with purposes from ``PLUGIN_PURPOSES`` up; the
  chapter's own rule is ``CHAPTER_RULE`` with its settings :class:`RobotParams`, its arena
  world's settings :class:`SwarmSettings`;
- :func:`arena_beside`: a recording's views, the arena beside a rule's own (its blueprint);
- :class:`ReachFitness`: a fitness of the humanoid's reaching (``evomas humanoid evolve
  --fitness package.module:NAME``), a pure measure of the reaches' :class:`ReachTotals`;
- results people look at: :func:`write_csv`, :func:`pyplot` (headless matplotlib) and
  :func:`replacing` (a file written whole or not at all).
"""

from agents.rng import PLUGIN_PURPOSES, integers, uniform
from agents.robot_rule import RULE as CHAPTER_RULE
from agents.robot_rule import Messages, RobotParams
from agents.rule import OBSERVATIONS, RobotRule
from agents.rule_actor import RuleActor
from agents.swarm_ops import is_optimal, update_fitness
from agents.tables import N_ACTIONS, N_WORDS, STOPPED, Action, Event, Kind, State
from bus.actor import Actor, run_actor
from bus.launcher import ActorSpec
from bus.session import parse_context
from experiments.args import add_run_options, clock_settings
from experiments.plugins import GROUP, Experiment, PluginError, registered
from experiments.runner import RunFailed, RunResult, run_experiment
from experiments.swarm import RuleProcess, add_rule_command
from experiments.swarm_kernel import optimal_share, simulate
from experiments.tables import pyplot, replacing, write_csv
from world.blueprints import arena_beside
from world.clock import ClockSettings
from world.fitness import ReachFitness
from world.reach import Totals as ReachTotals
from world.swarm import SwarmSettings

__all__ = ["CHAPTER_RULE", "GROUP", "N_ACTIONS", "N_WORDS", "OBSERVATIONS", "PLUGIN_PURPOSES", "STOPPED", "Action",
           "Actor", "ActorSpec", "ClockSettings", "Event", "Experiment", "Kind", "Messages", "PluginError",
           "ReachFitness", "ReachTotals", "RobotParams", "RobotRule", "RuleActor", "RuleProcess", "RunFailed",
           "RunResult", "State", "SwarmSettings", "add_rule_command", "add_run_options", "arena_beside",
           "clock_settings", "integers", "is_optimal", "optimal_share", "parse_context", "pyplot", "registered",
           "replacing", "run_actor", "run_experiment", "simulate", "uniform", "update_fitness", "write_csv"]
