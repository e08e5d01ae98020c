"""The bus demo's world: a lockstep counter that checks every answer.

Each tick t it sends every ``demo/<i>`` actor the value t; each actor answers with the
running sum of what it received, so a lost, duplicated or reordered message shows up as a
mismatch against t(t+1)/2. It records the answers (one series per actor) and stops after
``max_ticks``. This is the README's main job until the swarm experiment replaces it.
"""

from __future__ import annotations

from typing import Any

import rerun as rr

from evomas.bus.actor import run_actor
from evomas.bus.codec import Message
from evomas.bus.messages import DEMO_TICK
from evomas.bus.session import parse_context
from evomas.world.clock import ClockedWorld
from evomas.world.demo_settings import DemoWorldSettings


class DemoWorld(ClockedWorld):
    kind = "demo"
    Settings = DemoWorldSettings

    def __init__(self, ctx: Any) -> None:
        super().__init__(ctx)
        self.mismatches = 0

    def sense(self, tick: int, names: list[str]) -> dict[str, Any]:
        return {name: DEMO_TICK(value=float(tick)) for name in names}

    def step(self, tick: int, actions: dict[str, Message]) -> None:
        expected = tick * (tick + 1) / 2
        self.mismatches += sum(msg.body.value != expected for msg in actions.values())
        if not self.recorder.enabled:  # building a rerun archetype costs, recorded or not
            return
        for name, msg in sorted(actions.items()):
            self.recorder.log(tick, f"world/answers/{name}", rr.Scalars(msg.body.value))
        self.recorder.log(tick, "world/answer_count", rr.Scalars(float(len(actions))))

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "mismatches": self.mismatches}


if __name__ == "__main__":
    run_actor(DemoWorld, parse_context(name="world"))
