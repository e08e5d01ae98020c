"""The one registry of process kinds: which module runs each, and with which settings class.

``evomas actor KIND`` (a hand-started actor) and every experiment build their processes'
:class:`bus.launcher.ActorSpec` from here, so that a kind's module and its settings are
named once.
"""

from __future__ import annotations

from typing import Any

from agents.joint_actor import JointSettings
from agents.robot_actor import RobotSettings
from bus.actor import NoSettings
from bus.launcher import ActorSpec
from world.demo import DemoWorldSettings
from world.humanoid_actor import BodyWorldSettings
from world.swarm_actor import SwarmWorldSettings

ACTORS: dict[str, tuple[str, type]] = {
    "robot": ("agents.robot_actor", RobotSettings),
    "joint": ("agents.joint_process", JointSettings),
    "demo": ("agents.echo", NoSettings),
}
WORLDS: dict[type, str] = {
    SwarmWorldSettings: "world.swarm_actor",
    BodyWorldSettings: "world.humanoid_actor",
    DemoWorldSettings: "world.demo",
}


def actor(name: str, settings: Any = None) -> ActorSpec:
    """The spec of actor ``name`` (``kind/id``) with its kind's ``settings`` (default: the kind's defaults)."""
    module, cls = ACTORS[name.split("/")[0]]
    settings = cls() if settings is None else settings
    if not isinstance(settings, cls):
        raise TypeError(f"{name}: expected {cls.__name__}, got {type(settings).__name__}")
    return ActorSpec(name, module, settings)


def world(settings: Any) -> ActorSpec:
    """The spec of the world process driven by ``settings`` (one of ``WORLDS``)."""
    return ActorSpec("world", WORLDS[type(settings)], settings)
