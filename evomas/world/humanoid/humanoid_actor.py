"""The body world process (humanoid or 3R planar): integration, braking, measures, recording.

It is the only process that knows the body's posture. Each tick it sends every live joint
agent its encoder angle (the root agent also the target, which enters the body there),
collects the speed commands and integrates them with :func:`evomas.world.humanoid.reach.integrate`, the
same function the batch kernel calls. A joint whose agent is dead, whose newest command is
older than ``command_ttl`` ticks (realtime clock) or whose actuator is marked failed
(``failed``) is braked: it keeps its angle. The world measures the
hand, the COM margin, the right sole's drift and the energy of eq. 7 with its own model, and
stops once the hand is within the reach threshold (``until_reached``) or at ``max_ticks``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from evomas.agents.humanoid import body as hm
from evomas.agents.humanoid.joint_messages import SENSE
from evomas.agents.humanoid.joint_rule import stability_gamma
from evomas.agents.humanoid.joint_tree import agent_posture, make_tree
from evomas.bus.actor import run_actor
from evomas.bus.codec import Message
from evomas.bus.keys import joint_name
from evomas.bus.session import parse_context
from evomas.world.clock import ClockedWorld
from evomas.world.humanoid.body_world_settings import BodyWorldSettings
from evomas.world.humanoid.humanoid_record import BodyRecording
from evomas.world.humanoid.reach import (
    Measures,
    Totals,
    accumulate,
    integrate,
    kinetic_energy,
    measure,
    planar_measure,
)
from evomas.world.trace import Trace


class BodyWorld(ClockedWorld):
    kind = "joint"
    leaf = "act"
    Settings = BodyWorldSettings

    def __init__(self, ctx: Any) -> None:
        super().__init__(ctx)
        p = self.settings
        self.planar = p.tree.planar
        self.tree = make_tree(p.tree)
        self.body = None if self.planar else hm.hrp2()
        self.lengths = np.asarray(p.tree.lengths, float)
        self.failed = {self.tree.agents.index(a) for a in p.failed}
        self.q = np.array([p.q0], float) if p.q0 is not None else \
            agent_posture(self.tree, self.body, hm.half_sitting(self.body))
        self.names = [joint_name(a) for a in self.tree.agents]
        self.now = self._measure(self.q)
        self.totals = Totals.start(self.tree, self.now, p.target.at(0)[None])
        self.dead: list[tuple[int, str]] = []
        self.restarted: list[tuple[int, str]] = []
        self.link_lost = self.stale_commands = 0  # as the joints report them (lossy links)
        self.trace = Trace("q", "hand")
        self.trace.add(q=self.q[0], hand=self.now.hand[0])
        parents, hand_from = self._drawing()
        self.record = BodyRecording(self.recorder, parents, hand_from, self.tree.footprint, planar=self.planar,
                                    agents=self.tree.agents)
        self.joint_of = np.arange(len(self.tree.agents)) if self.planar else \
            np.array([self.body.index(a) for a in self.tree.agents])  # each agent's joint among the drawn ones

    def _drawing(self) -> tuple[np.ndarray, int]:
        if self.planar:
            return np.arange(len(self.tree.agents)) - 1, len(self.tree.agents) - 1
        parents = np.append(np.where(self.body.parent < 0, len(self.body.names), self.body.parent), -1)
        return parents, self.body.index("LARM_JOINT5")

    def _measure(self, q: np.ndarray) -> Measures:
        return planar_measure(self.lengths, q) if self.planar else measure(self.body, self.tree, q)

    async def on_start(self) -> None:
        await super().on_start()
        self.record.static()

    def actor_died(self, name: str) -> None:
        self.dead.append((self.tick, name))
        self.record.event(self.tick, f"{name} died: its joint is braked", "WARN")

    def actor_rejoined(self, name: str) -> None:
        self.restarted.append((self.tick, name))
        self.record.event(self.tick, f"{name} restarted: it reads its encoder and commands its joint again")

    def sense(self, tick: int, names: list[str]) -> dict[str, Any]:
        root, target = self.names[int(self.tree.host[0])], self.settings.target.at(tick)
        return {name: SENSE(q=float(self.q[0, self.names.index(name)]), target=target if name == root else None)
                for name in names}

    def step(self, tick: int, actions: dict[str, Message]) -> None:
        # A command older than command_ttl ticks (realtime clock) is void: the joint brakes
        # rather than repeat a stale speed.
        fresh = {n: m for n, m in actions.items() if m.tick >= tick - self.settings.command_ttl}
        for msg in fresh.values():
            self.link_lost += msg.body.lost or 0
            self.stale_commands += bool(msg.body.stale)
        dq = np.zeros(self.q.shape)
        for name, msg in fresh.items():
            dq[0, self.names.index(name)] = msg.body.dq
        held = np.array([[a in self.failed or n not in fresh for a, n in enumerate(self.names)]])
        self.q = integrate(self.tree, self.q, dq, self.settings.dt, held)
        after = self._measure(self.q)
        target = self.settings.target.at(tick)
        energy = np.zeros(1) if self.planar else kinetic_energy(self.body, self.now, after, self.settings.dt)
        was_reached = self.totals.reached_at[0] >= 0
        self.totals = accumulate(self.totals, self.tree, self.now, after, target[None], energy,
                                 self.settings.reach.reached)
        self.now = after
        self.record.tick(tick, after, target, float(stability_gamma(self.tree, after.com)[0]), float(energy[0]),
                         self.joint_of[held[0]], dq[0])
        if self.settings.trace_path:
            self.trace.add(q=self.q[0], hand=after.hand[0])
        if not was_reached and self.totals.reached_at[0] >= 0:
            self.record.event(tick, f"reached after {tick + 1} cycles")

    @property
    def reached_at(self) -> int | None:
        return int(self.totals.reached_at[0]) if self.totals.reached_at[0] >= 0 else None

    def finished(self, tick: int) -> bool:
        return self.settings.until_reached and self.reached_at is not None

    async def on_stop(self) -> None:
        if self.settings.trace_path:
            self.trace.save(self.settings.trace_path)
        await super().on_stop()

    def summary(self) -> dict[str, Any]:
        t = self.totals
        return {**super().summary(), "reached_at": self.reached_at, "distance": float(t.distance[0]),
                "path_length": float(t.path[0]), "energy": float(t.energy[0]), "com_margin": float(t.margin[0]),
                "sole_drift": float(t.drift[0]), "tracking_error": float(t.tracking_error[0]),
                "com_excursion": float(t.excursion[0]), "hand": self.now.hand[0].tolist(), "dead": self.dead,
                "restarted": self.restarted, "link_lost": self.link_lost, "stale_commands": self.stale_commands,
                "q": self.q[0].tolist()}


if __name__ == "__main__":
    run_actor(BodyWorld, parse_context(name="world"))
