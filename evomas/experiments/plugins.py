"""Experiments as plugins: what one brings to evomas, and how evomas finds them.

An experiment is an :class:`Experiment` object that a package names in its ``pyproject.toml``::

    [project.entry-points."evomas.experiments"]
    medea = "medea:EXPERIMENT"

Installed beside evomas, it adds its commands to ``evomas``, its process kinds to ``evomas
actor`` and to every run's specs (:mod:`evomas.experiments.registry`), and its compiled cores to what
a run loads before it starts processes, without touching evomas. The chapter's own experiments
are registered the same way (:mod:`evomas.experiments.chapter`, in evomas's own ``pyproject.toml``):
nothing in the command line or the registry is a hand-kept list.
"""

from __future__ import annotations

import argparse
import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points

GROUP = "evomas.experiments"


@dataclass(frozen=True)
class Experiment:
    """What one experiment adds.

    ``commands`` adds its subcommands to the ``evomas`` parser (each sets ``func``, which
    returns the exit code); ``actors`` maps each process kind it brings (``robot`` for
    ``robot/3``) to the module run as that process and the settings class it takes; ``worlds``
    maps each world settings class to the module of the world process it drives; ``warm``
    loads (or, the first time, compiles) its numba cores before a run starts processes, so that
    no process of the run compiles them alone, and ``cores`` lists the compiled functions its
    Python code calls (numba dispatchers), whose presence in numba's cache spares that warm-up."""

    name: str
    commands: Callable[[argparse._SubParsersAction], None]
    actors: Mapping[str, tuple[str, type]] = field(default_factory=dict)
    worlds: Mapping[type, str] = field(default_factory=dict)
    warm: Callable[[], None] | None = None
    cores: tuple[Callable, ...] = ()


class PluginError(ValueError):
    """An installed experiment that cannot be used: one line naming it and why."""


@functools.cache
def registered() -> tuple[Experiment, ...]:
    """Every installed experiment, in the order of their names; :class:`PluginError` if one
    cannot be loaded, is not an :class:`Experiment`, or brings a kind or a world another has."""
    found = []
    for point in sorted(entry_points(group=GROUP), key=lambda p: p.name):
        try:
            experiment = point.load()
        except Exception as err:  # noqa: BLE001  (whatever a broken plugin raises, it is named in one line)
            raise PluginError(f"the experiment {point.name!r} ({point.value}) does not load: {err}") from None
        if not isinstance(experiment, Experiment):
            raise PluginError(f"the experiment {point.name!r} ({point.value}) is a {type(experiment).__name__}, "
                              "not an evomas Experiment")
        found.append(experiment)
    _check_unique(found)
    return tuple(found)


def _check_unique(experiments: list[Experiment]) -> None:
    seen: dict[object, str] = {}
    for experiment in experiments:
        for thing in (*experiment.actors, *experiment.worlds):
            if thing in seen:
                raise PluginError(f"the experiments {seen[thing]!r} and {experiment.name!r} both bring "
                                  f"{getattr(thing, '__name__', thing)!r}")
            seen[thing] = experiment.name
