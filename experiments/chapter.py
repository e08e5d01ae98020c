"""The chapter's experiments, registered as any plugin's are (:mod:`experiments.plugins`,
evomas's ``pyproject.toml``): the swarm's GA with its studies, the humanoid with the planar arm,
and the bus demo."""

from __future__ import annotations

import argparse

from agents.joint_actor import JointSettings
from agents.robot_actor import RobotSettings
from bus.actor import NoSettings
from experiments import cores, demo, humanoid, landscape, planar, study, swarm, sweep
from experiments.plugins import Experiment
from world.demo import DemoWorldSettings
from world.humanoid_actor import BodyWorldSettings
from world.swarm_actor import SwarmWorldSettings


def _swarm_commands(sub: argparse._SubParsersAction) -> None:
    for module in (swarm, sweep, study, landscape):
        module.add_parser(sub)


def _humanoid_commands(sub: argparse._SubParsersAction) -> None:
    humanoid.add_parser(sub)
    planar.add_parser(sub)


SWARM = Experiment("swarm", _swarm_commands, actors={"robot": ("agents.robot_actor", RobotSettings)},
                   worlds={SwarmWorldSettings: "world.swarm_actor"}, warm=cores.warm_swarm, cores=cores.SWARM_CORES)
HUMANOID = Experiment("humanoid", _humanoid_commands, actors={"joint": ("agents.joint_process", JointSettings)},
                      worlds={BodyWorldSettings: "world.humanoid_actor"}, warm=cores.warm_humanoid,
                      cores=cores.HUMANOID_CORES)
DEMO = Experiment("demo", demo.add_parser, actors={"demo": ("agents.echo", NoSettings)},
                  worlds={DemoWorldSettings: "world.demo"})
