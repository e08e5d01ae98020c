"""The robot process of any :class:`evomas.agents.swarm.rule.RobotRule`: a thin asyncio shell, one sensing
message at a time, as :mod:`evomas.agents.swarm.robot_actor` is for the chapter's rule (which also has a
compiled wire; this one takes the codec's path).

A rule's package writes its process in three lines::

    class MedeaRobot(RuleActor):
        rule = MEDEA

    if __name__ == "__main__":
        run_actor(MedeaRobot, parse_context())

Its settings class, :func:`rule_settings` of the rule's params, is made from the rule. The
actor reads only its own ``sense`` key and writes only its own ``act`` and ``telemetry``
keys, telemetry before the action, on every event or change of its counts, at its first tick
and every ``telemetry_every`` ticks, so the world knows every robot's genome and counts exactly
at every tick. The rule's step gets, besides the chapter's observation, each one its rule
``observes``. A restarted robot (incarnation >= 1) is a fresh brain born at the tick of its first sensing.
"""

from __future__ import annotations

import functools
from dataclasses import field, make_dataclass

import numpy as np

from evomas.agents.swarm.robot_actor import inbox_of
from evomas.agents.swarm.rule import RobotRule, Sensed
from evomas.bus.actor import Actor
from evomas.bus.codec import Message


@functools.cache
def rule_settings(params: type) -> type:
    """The settings of a robot process of a rule whose params class is ``params``: the run's
    ``seed`` (every draw is keyed by it), the rule's ``params`` and ``telemetry_every``."""
    settings = make_dataclass(f"{params.__name__}Robot", [
        ("seed", int, field(default=0)), ("params", params, field(default_factory=params)),
        ("telemetry_every", int, field(default=10))], frozen=True)
    settings.__module__ = params.__module__
    return settings


class RuleActor(Actor):
    """One robot of the arena world driven by the class attribute ``rule``; never knows its position."""

    rule: RobotRule

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls.Settings = rule_settings(cls.rule.params)

    def __init__(self, ctx) -> None:
        super().__init__(ctx)
        self.params = self.settings.params
        self.robot_id = int(self.name.split("/")[1])
        self.brain = self._born(0)
        self.unborn = ctx.incarnation > 0  # a restart: born at the first sensing's tick
        self.sense_key, self.act_key = self.keys.sense(self.name), self.keys.act(self.name)
        self.telemetry_key = self.keys.telemetry(self.name)

    def _born(self, tick: int):
        return self.rule.new_brains(self.params, self.settings.seed, np.array([self.robot_id]), tick)

    async def on_start(self) -> None:
        self.subscribe(self.sense_key)

    def on_message(self, key: str, msg: Message) -> None:
        """A checked sensing message: one step of the rule, its telemetry, its action."""
        restarted, self.unborn = self.unborn, False
        if restarted:
            self.brain = self._born(msg.tick)
        counted = [int(c[0]) for c in self.rule.counters(self.brain)]
        self.brain, action, out, event = self.rule.step(self.params, self.brain, self._sensed(msg))
        recount = counted != [int(c[0]) for c in self.rule.counters(self.brain)]
        if restarted or event[0] or recount or msg.tick % self.settings.telemetry_every == 0:
            self._report(msg.tick, int(event[0]))
        self.publish(self.act_key, "robot_act", msg.tick, action=action[0], out_kind=out.kind[0],
                     out_dst=out.dst[0], out_fitness=out.fitness[0], out_chrom=out.chrom[0])

    def _sensed(self, msg: Message) -> Sensed:
        """The rule's input, a batch of one, from the sensing ``msg``, with the observations the
        rule declares."""
        body = msg.body
        missing = [name for name in self.rule.observes if name not in body]
        if missing:
            raise ValueError(f"the sensing of tick {msg.tick} has no {', '.join(missing)}, which rule "
                             f"{self.rule.name!r} observes: the world runs another rule")
        seen = {name: np.asarray(body[name])[None] for name in self.rule.observes}
        return Sensed(np.array([body["state"]]), np.array([body["forward"]]), inbox_of(body), msg.tick, **seen)

    def _report(self, tick: int, event: int) -> None:
        b = self.brain
        changes, mutations = self.rule.counters(b)
        partner = getattr(b, "partner", np.array([-1]))
        self.publish(self.telemetry_key, "robot_telemetry", tick, chrom=b.chrom[0], fitness=b.fitness[0],
                     crossovers=changes[0], mutations=mutations[0], event=event, partner=partner[0])
