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
  options every run command shares (``--clock``, ``--record``, ``--kill`` ...).
"""

from bus.actor import Actor, run_actor
from bus.launcher import ActorSpec
from bus.session import parse_context
from experiments.args import add_run_options, clock_settings
from experiments.plugins import GROUP, Experiment, PluginError, registered
from experiments.runner import RunFailed, RunResult, run_experiment
from world.clock import ClockSettings

__all__ = ["GROUP", "Actor", "ActorSpec", "ClockSettings", "Experiment", "PluginError", "RunFailed", "RunResult",
           "add_run_options", "clock_settings", "parse_context", "registered", "run_actor", "run_experiment"]
