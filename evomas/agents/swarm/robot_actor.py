"""The chapter's robot process: a :class:`evomas.agents.swarm.rule_actor.RuleActor` of the chapter's
rule (:data:`evomas.agents.swarm.robot_rule.RULE`), whose compiled path is
:class:`evomas.agents.swarm.robot_wire.RobotWire`. It reports a tick on every event, when a handshake
begins and every ``telemetry_every`` ticks (:func:`evomas.agents.swarm.robot_rule.chapter_telemetry`),
so the observer knows every chromosome exactly at every tick.
"""

from __future__ import annotations

from evomas.agents.swarm.robot_rule import RULE
from evomas.agents.swarm.rule_actor import RuleActor
from evomas.bus.actor import run_actor
from evomas.bus.session import parse_context


class RobotActor(RuleActor):
    """One swarm robot: chromosome, fitness, crossover and mutation; never knows its position."""

    rule = RULE


if __name__ == "__main__":
    run_actor(RobotActor, parse_context())
