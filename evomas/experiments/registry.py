"""The one registry of process kinds: which module runs each, and with which settings class,
gathered from the registered experiments (:mod:`evomas.experiments.plugins`).

``evomas actor KIND`` (a hand-started actor) and every experiment build their processes'
:class:`evomas.bus.launcher.ActorSpec` from here, so that a kind's module and its settings are
named once, by the experiment that brings it.
"""

from __future__ import annotations

from typing import Any

from evomas.bus.launcher import ActorSpec
from evomas.experiments.plugins import registered


def actors() -> dict[str, tuple[str, type]]:
    """Every process kind: kind -> (the module run as its process, its settings class)."""
    return {kind: spec for experiment in registered() for kind, spec in experiment.actors.items()}


def worlds() -> dict[type, str]:
    """Every world: its settings class -> the module of its process."""
    return {cls: module for experiment in registered() for cls, module in experiment.worlds.items()}


def actor(name: str, settings: Any = None) -> ActorSpec:
    """The spec of actor ``name`` (``kind/id``) with its kind's ``settings`` (default: the kind's defaults)."""
    module, cls = actors()[name.split("/")[0]]
    settings = cls() if settings is None else settings
    if not isinstance(settings, cls):
        raise TypeError(f"{name}: expected {cls.__name__}, got {type(settings).__name__}")
    return ActorSpec(name, module, settings)


def world(settings: Any) -> ActorSpec:
    """The spec of the world process driven by ``settings`` (one of :func:`worlds`)."""
    return ActorSpec("world", worlds()[type(settings)], settings)
