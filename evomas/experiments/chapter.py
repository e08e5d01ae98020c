"""The chapter's experiments, registered as any plugin's are (:mod:`evomas.experiments.plugins`,
evomas's ``pyproject.toml``): the swarm's GA with its studies, the humanoid with the planar arm,
and the bus demo."""

from __future__ import annotations

import argparse

from evomas.agents.humanoid.joint_actor import JointSettings
from evomas.agents.swarm.robot_rule import RobotParams
from evomas.agents.swarm.rule_actor import rule_settings
from evomas.bus.actor import NoSettings
from evomas.experiments import cores
from evomas.experiments import demo_cli as demo
from evomas.experiments.humanoid import humanoid_cli as humanoid
from evomas.experiments.humanoid import planar
from evomas.experiments.plugins import Experiment
from evomas.experiments.swarm import landscape, study, sweep
from evomas.experiments.swarm import swarm_cli as swarm
from evomas.world.demo_settings import DemoWorldSettings
from evomas.world.humanoid.body_world_settings import BodyWorldSettings
from evomas.world.swarm.swarm_world_settings import SwarmWorldSettings


def _swarm_commands(sub: argparse._SubParsersAction) -> None:
    for module in (swarm, sweep, study, landscape):
        module.add_parser(sub)


def _humanoid_commands(sub: argparse._SubParsersAction) -> None:
    humanoid.add_parser(sub)
    planar.add_parser(sub)


SWARM = Experiment("swarm", _swarm_commands, actors={"robot": ("evomas.agents.swarm.robot_actor",
                                                                     rule_settings(RobotParams))},
                   worlds={SwarmWorldSettings: "evomas.world.swarm.swarm_actor"}, warm=cores.warm_swarm,
                   cores=cores.SWARM_CORES)
HUMANOID = Experiment("humanoid", _humanoid_commands,
                      actors={"joint": ("evomas.agents.humanoid.joint_process", JointSettings)},
                      worlds={BodyWorldSettings: "evomas.world.humanoid.humanoid_actor"}, warm=cores.warm_humanoid,
                      cores=cores.HUMANOID_CORES)
DEMO = Experiment("demo", demo.add_parser, actors={"demo": ("evomas.agents.echo", NoSettings)},
                  worlds={DemoWorldSettings: "evomas.world.demo_world"})
