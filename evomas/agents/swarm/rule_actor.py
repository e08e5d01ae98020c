"""The robot process of any :class:`evomas.agents.swarm.rule.RobotRule`, the chapter's included: a
thin asyncio shell, one sensing message at a time.

Run as a module (``python -m evomas.agents.swarm.rule_actor``), it is the robot process of the
rule its settings name (``rule``: ``module:NAME``), so a rule's package needs no process of its
own. A package may still write one, to add to the actor::

    class MedeaRobot(RuleActor):
        rule = MEDEA

    if __name__ == "__main__":
        run_actor(MedeaRobot, parse_context())

Its settings class, :func:`rule_settings` of the rule's params, is made from the rule. The
actor reads only its own ``sense`` key and writes only its own ``act`` and ``telemetry``
keys, telemetry before the action (same session, same link: it arrives first), at its first
tick and whenever the rule's ``telemetry`` says (by default on every event or change of its
counts and every ``telemetry_every`` ticks), so the world knows every robot's genome and
counts exactly at every tick. The rule's step gets, besides the chapter's observation, each
one its rule ``observes``. A restarted robot (incarnation >= 1) is a fresh brain born at the
tick of its first sensing.

A rule with a compiled path (``RobotRule.compiled``) answers a sensing message by it (its bytes
in, the action's and the telemetry's bytes out, in one call) when the message is laid out as
the codec writes it; any other message, and the first sensing of a restarted robot, takes the
codec and the rule's step. Both run the same rule and send the same bytes.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import field, make_dataclass
from typing import Any, NoReturn

import numpy as np

from evomas.agents.swarm.robot_messages import ACT, INBOX_COLUMNS, SENT, TELEMETRY
from evomas.agents.swarm.rule import Messages, RobotRule, Sensed, load_named, load_rule
from evomas.bus.actor import Actor, run_actor
from evomas.bus.codec import Message
from evomas.bus.session import parse_context

# Most sensing messages deliver nothing: they share one empty inbox (a step never modifies its
# inputs), which spares each tick five array allocations.
NO_MESSAGES = Messages.empty((1, 1))


def inbox_of(body: Any) -> Messages:
    """The ``(1, M)`` inbox of a checked sensing body (NONE-padded to M >= 1)."""
    if not len(body.in_kind):
        return NO_MESSAGES
    return Messages(*(getattr(body, k)[None].copy() for k in INBOX_COLUMNS))


@functools.cache
def rule_settings(params: type, named: bool = False) -> type:
    """The settings of a robot process of a rule whose params class is ``params``: the run's
    ``seed`` (every draw is keyed by it), the rule's ``params`` and ``telemetry_every``, and
    with ``named`` the ``rule`` itself (``module:NAME``, for this module's own process). Named
    after the params (``MedeaParams``: ``MedeaSettings``)."""
    fields = [("seed", int, field(default=0)), ("params", params, field(default_factory=params)),
              ("telemetry_every", int, field(default=10))]
    settings = make_dataclass(f"{params.__name__.removesuffix('Params')}Settings",
                              fields + ([("rule", str, field(default=""))] if named else []), frozen=True)
    settings.__module__ = params.__module__
    return settings


class RuleActor(Actor):
    """One robot of the arena world driven by the class attribute ``rule``; never knows its position."""

    rule: RobotRule
    named = False  # whether its settings name the rule (this module's own process)
    inline = True  # its on_message touches no asyncio object

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls.Settings = rule_settings(cls.rule.params, cls.named)

    def __init__(self, ctx) -> None:
        super().__init__(ctx)
        self.params, self.every = self.settings.params, self.settings.telemetry_every
        self.robot_id = int(self.name.split("/")[1])
        self.unborn = ctx.incarnation > 0  # a restart: born at the first sensing's tick
        self.sense_key, self.act_key = self.keys.sense(self.name), self.keys.act(self.name)
        self.telemetry_key = self.keys.telemetry(self.name)
        self.fast = self._compiled(ctx.run)
        brain = self._born(0)
        self.mem, self.brain = self.fast.own(brain) if self.fast else (None, brain)

    def _compiled(self, run: str) -> Any:
        """The rule's compiled path for this robot, or None."""
        if not self.rule.compiled:
            return None
        return load_named(self.rule.compiled, type, "compiled path")(run, self.params, self.every)

    def _born(self, tick: int):
        return self.rule.new_brains(self.params, self.settings.seed, np.array([self.robot_id]), tick)

    async def on_start(self) -> None:
        self.subscribe(self.sense_key)
        if self.fast:
            # The first calls load the compiled rule: paid here, on a copy of the brain, before
            # this robot's token tells the world it is ready, not at the first tick, where many
            # robots doing it at once made the realtime clock's first periods late.
            self.rule.step(self.params, self.brain, Sensed(np.zeros(1, np.int64), np.zeros(1), NO_MESSAGES, 0))
            self.fast.warm(self.mem)

    def on_raw(self, key: str, payload: bytes) -> bool:
        """A sensing message's tick by the compiled path, its telemetry included; False if it
        did not take the message (no compiled path, another key or layout, or a restarted
        robot's first tick)."""
        if self.fast is None or key != self.sense_key or self.unborn:
            return False
        answer = self.fast.tick(payload, self.mem)
        if answer is None:
            return False
        act, telemetry = answer
        if telemetry:
            self.send_raw(self.telemetry_key, telemetry)
        self.send_raw(self.act_key, act)
        return True

    def on_message(self, key: str, msg: Message) -> None:
        """A checked sensing message: one step of the rule, its telemetry, its action."""
        first, self.unborn = self.unborn, False
        if first:
            self._keep(self._born(msg.tick))
        new, action, out, event = self.rule.step(self.params, self.brain, self._sensed(msg))
        due, partner = self.rule.reports(self.brain, new, event, out, msg.tick, self.every)
        self._keep(new)
        if first or due:
            self._report(msg.tick, int(event[0]), partner)
        self.publish(self.act_key, msg.tick, ACT(action=action[0], **{f"out_{name}": getattr(out, name)[0]
                                                                      for name in SENT}))

    def _keep(self, brain) -> None:
        """``brain`` is the robot's now (written into the compiled path's buffer, if any)."""
        if self.fast:
            self.fast.store(self.brain, brain)
        else:
            self.brain = brain

    def _sensed(self, msg: Message) -> Sensed:
        """The rule's input, a batch of one, from the sensing ``msg``, with the observations the
        rule declares."""
        body = msg.body
        missing = [name for name in self.rule.observes if getattr(body, name) is None]
        if missing:
            raise ValueError(f"the sensing of tick {msg.tick} has no {', '.join(missing)}, which rule "
                             f"{self.rule.name!r} observes: the world runs another rule")
        seen = {name: np.asarray(getattr(body, name))[None] for name in self.rule.observes}
        return Sensed(np.array([body.state]), np.array([body.forward]), inbox_of(body), msg.tick, **seen)

    def _report(self, tick: int, event: int, partner: int) -> None:
        b = self.brain
        changes, mutations = self.rule.counters(b)
        self.publish(self.telemetry_key, tick, TELEMETRY(chrom=b.chrom[0], fitness=b.fitness[0], crossovers=changes[0],
                                                         mutations=mutations[0], event=event, partner=partner))


@functools.cache
def actor_of(ref: str) -> type[RuleActor]:
    """The robot process of the rule ``ref`` (``module:NAME``); ValueError in one line if there
    is none."""
    rule = load_rule(ref)
    return type(f"{rule.name.title()}Robot", (RuleActor,), {"rule": rule, "named": True, "__module__": __name__})


def main() -> NoReturn:
    """The robot process of the rule its settings name: exit code 2, in one line, for none."""
    ctx = parse_context()
    try:
        make = actor_of(str(ctx.params.get("rule", "")))
    except ValueError as err:
        print(f"ERROR {ctx.name}: bad settings: rule: {err}", file=sys.stderr)
        sys.exit(2)
    run_actor(make, ctx)


if __name__ == "__main__":
    main()
