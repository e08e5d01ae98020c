"""The robot actor: a thin asyncio shell around :func:`evomas.agents.swarm.robot_rule.robot_step`.

It reads only its own ``sense`` key and writes only its own ``act`` and ``telemetry`` keys.
Each sensing message is one call of the rule with a batch of one. Telemetry goes out before
the action (same session, same link: it arrives first), on every event, when a handshake
begins and every ``telemetry_every`` ticks, so the observer knows every chromosome exactly at
every tick.

A restarted robot (incarnation >= 1) is a new brain in the old body: its chromosome is drawn
afresh for the tick of its first sensing and eq. 1 starts again (:func:`new_brains`'s
``born``), as the batch kernel revives a robot; it sends its telemetry at once.

A sensing message takes the compiled path (:mod:`evomas.agents.swarm.robot_wire`: its bytes in, the
action's and the telemetry's bytes out, in one call) when it is laid out as the codec writes
it; any other message, and the first sensing of a restarted robot, takes the codec and
:func:`evomas.agents.swarm.robot_rule.robot_step`. Both run the same rule and send the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from evomas.agents.swarm.robot_messages import INBOX_COLUMNS
from evomas.agents.swarm.robot_rule import (
    Messages,
    RobotParams,
    new_brains,
    owned,
    robot_step,
    store,
    telemetry_due,
    telemetry_partner,
)
from evomas.agents.swarm.robot_wire import RobotWire
from evomas.agents.swarm.rule import Sensed
from evomas.bus.actor import Actor, run_actor
from evomas.bus.codec import Message
from evomas.bus.session import parse_context

# Most sensing messages deliver nothing: they share one empty inbox (robot_step never modifies
# its inputs), which spares each tick five array allocations.
NO_MESSAGES = Messages.empty((1, 1))


def inbox_of(body: dict) -> Messages:
    """The ``(1, M)`` inbox of a checked sensing message (NONE-padded to M >= 1)."""
    if not len(body["in_kind"]):
        return NO_MESSAGES
    return Messages(*(body[k][None].copy() for k in INBOX_COLUMNS))


@dataclass(frozen=True)
class RobotSettings:
    """A robot process: the run's ``seed`` (its draws are keyed by it), the rule's settings,
    and telemetry at least every ``telemetry_every`` ticks (and on every event)."""

    seed: int = 0
    robot: RobotParams = field(default_factory=RobotParams)
    telemetry_every: int = 10


class RobotActor(Actor):
    """One swarm robot: chromosome, fitness, crossover and mutation; never knows its position."""

    Settings = RobotSettings
    inline = True  # its on_message touches no asyncio object

    def __init__(self, ctx) -> None:
        super().__init__(ctx)
        self.params = self.settings.robot
        self.robot_id = int(self.name.split("/")[1])
        # the brain's buffer (the compiled path's) and its twelve arrays, views of it
        self.mem, self.brain = owned(new_brains(self.params, self.settings.seed, np.array([self.robot_id])))
        self.telemetry_every = self.settings.telemetry_every
        self.unborn = ctx.incarnation > 0  # a restart: born at the first sensing's tick
        self.wire = RobotWire(ctx.run, self.params, self.telemetry_every)
        self.sense_key, self.act_key = self.keys.sense(self.name), self.keys.act(self.name)
        self.telemetry_key = self.keys.telemetry(self.name)

    async def on_start(self) -> None:
        self.subscribe(self.sense_key)
        # The first calls load the compiled rule: paid here, on a copy of
        # the brain, before this robot's token tells the world it is ready, not at the first
        # tick, where 16 robots doing it at once made the realtime clock's first periods late.
        robot_step(self.params, self.brain, Sensed(np.zeros(1, np.int64), np.zeros(1), NO_MESSAGES, 0))
        self.wire.warm(self.mem)

    def on_raw(self, key: str, payload: bytes) -> bool:
        """A sensing message's tick by the compiled path, its telemetry included; False if it
        did not take the message (another key or layout, or a restarted robot's first tick)."""
        if key != self.sense_key or self.unborn:
            return False
        answer = self.wire.tick(payload, self.mem)
        if answer is None:
            return False
        act, telemetry = answer
        if telemetry:
            self.send_raw(self.telemetry_key, telemetry)
        self.send_raw(self.act_key, act)
        return True

    def _report(self, tick: int, event: int, dst: int, was_waiting_on: int, first: bool) -> None:
        """The telemetry of the tick just computed by the codec's path, when it is due (a
        restarted robot's first tick always reports)."""
        b = self.brain
        partner = int(b.partner[0])
        if first or telemetry_due(event, was_waiting_on, partner, tick, self.telemetry_every):
            self.publish(self.telemetry_key, "robot_telemetry", tick, chrom=b.chrom[0], fitness=b.fitness[0],
                         crossovers=b.crossovers[0], mutations=b.mutations[0], event=event,
                         partner=telemetry_partner(event, dst, was_waiting_on, partner))

    def on_message(self, key: str, msg: Message) -> None:
        """A sensing message that the compiled path did not take (checked by the codec)."""
        body = msg.body
        first, self.unborn = self.unborn, False
        if first:
            store(self.brain, new_brains(self.params, self.settings.seed, np.array([self.robot_id]), msg.tick))
        was_waiting_on = int(self.brain.partner[0])
        sensed = Sensed(np.array([body["state"]]), np.array([body["forward"]]), inbox_of(body), msg.tick)
        new, action, out, events = robot_step(self.params, self.brain, sensed)
        store(self.brain, new)
        self._report(msg.tick, int(events[0]), int(out.dst[0]), was_waiting_on, first)
        self.publish(self.act_key, "robot_act", msg.tick, action=action[0], out_kind=out.kind[0],
                     out_dst=out.dst[0], out_fitness=out.fitness[0], out_chrom=out.chrom[0])

if __name__ == "__main__":
    run_actor(RobotActor, parse_context())
