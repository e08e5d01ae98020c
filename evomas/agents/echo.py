"""The bus demo's actor: answers each tick with the running sum of the values it received."""

from __future__ import annotations

import rerun as rr

from evomas.bus.actor import Actor, run_actor
from evomas.bus.codec import Message
from evomas.bus.messages import DEMO_ACT
from evomas.bus.session import parse_context


class EchoActor(Actor):
    """Subscribes to its own ``sense`` key only and answers on its own ``act`` key."""

    records = True  # its running total, so that a test can read a part written by an actor
    inline = True  # as the robots and joints: the hop it measures is theirs

    def __init__(self, ctx) -> None:
        super().__init__(ctx)
        self.total = 0.0

    async def on_start(self) -> None:
        self.subscribe(self.keys.sense(self.name))

    def on_message(self, key: str, msg: Message) -> None:
        self.total += msg.body.value
        if self.recorder.enabled:  # building a rerun archetype costs, recorded or not
            self.recorder.log(msg.tick, f"{self.name}/total", rr.Scalars(self.total))
        self.publish(self.keys.act(self.name), msg.tick, DEMO_ACT(value=self.total, name=self.name))


if __name__ == "__main__":
    run_actor(EchoActor, parse_context())
