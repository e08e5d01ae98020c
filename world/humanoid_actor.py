"""The body world process (humanoid or 3R planar): integration, braking, measures, recording.

It is the only process that knows the body's posture. Each tick it sends every live joint
agent its encoder angle (the root agent also the target, which enters the body there),
collects the speed commands and integrates them with :func:`world.reach.integrate`, the
same function the batch kernel calls. A joint whose agent is dead, whose newest command is
older than ``command_ttl`` ticks (realtime clock) or whose actuator is marked failed
(``failed``) is braked: it keeps its angle. The world measures the
hand, the COM margin, the right sole's drift and the energy of eq. 7 with its own model, and
stops once the hand is within the reach threshold (``until_reached``) or at ``max_ticks``.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from agents import body as hm
from agents import joint_messages  # noqa: F401  (registers the joint message types)
from agents.joint_rule import ReachParams, stability_gamma
from agents.joint_tree import agent_posture, make_tree
from bus.actor import run_actor
from bus.codec import Message
from bus.keys import joint_name
from bus.session import parse_context
from world.clock import ClockedWorld
from world.humanoid_record import BodyRecording
from world.reach import TargetPath, integrate, kinetic_energy, measure, planar_measure


class BodyWorld(ClockedWorld):
    kind = "joint"
    leaf = "act"

    def __init__(self, ctx: Any) -> None:
        super().__init__(ctx)
        p = ctx.params
        spec = p.get("tree", {"body": "hrp2"})
        self.planar = spec.get("body") == "planar"
        self.tree = make_tree(spec)
        self.body = None if self.planar else hm.hrp2()
        self.lengths = np.asarray(spec.get("lengths", (1.0, 1.0, 1.0)), float)
        self.params = ReachParams(**p.get("reach", {}))
        self.dt = float(p.get("dt", 0.005))
        self.path = TargetPath(**p.get("target", {}))
        self.until_reached = bool(p.get("until_reached", True))
        self.command_ttl = int(p.get("command_ttl", 2))
        self.failed = {self.tree.agents.index(a) for a in p.get("failed", [])}
        self.q = np.array([p["q0"]], float) if "q0" in p else \
            agent_posture(self.tree, self.body, hm.half_sitting(self.body))
        self.names = [joint_name(a) for a in self.tree.agents]
        self.now = self._measure(self.q)
        self.start_sole = self.now.right_sole.copy()
        self.totals = {"path": 0.0, "energy": 0.0, "margin": float(self.now.margin[0]), "drift": 0.0,
                       "tracking": 0.0}
        self.reached_at: int | None = None
        self.dead: list[tuple[int, str]] = []
        self.trace: dict[str, list] = {"q": [self.q[0].copy()], "hand": [self.now.hand[0].copy()]}
        parents, hand_from = self._drawing()
        self.record = BodyRecording(self.recorder, parents, hand_from, self.tree.footprint)

    def _drawing(self) -> tuple[np.ndarray, int]:
        if self.planar:
            return np.arange(len(self.tree.agents)) - 1, len(self.tree.agents) - 1
        parents = np.append(np.where(self.body.parent < 0, len(self.body.names), self.body.parent), -1)
        return parents, self.body.index("LARM_JOINT5")

    def _measure(self, q: np.ndarray):
        return planar_measure(self.lengths, q) if self.planar else measure(self.body, self.tree, q)

    async def on_start(self) -> None:
        await super().on_start()
        self.record.static()

    def actor_died(self, name: str) -> None:
        self.dead.append((self.tick, name))
        self.record.event(self.tick, f"{name} died: its joint is braked", "WARN")

    def sense(self, tick: int, names: list[str]) -> dict[str, tuple[str, dict[str, Any]]]:
        root = self.names[int(self.tree.host[0])]
        out = {}
        for name in names:
            body: dict[str, Any] = {"q": float(self.q[0, self.names.index(name)])}
            if name == root:
                body["target"] = self.path.at(tick)
            out[name] = ("joint_sense", body)
        return out

    def step(self, tick: int, actions: dict[str, Message]) -> None:
        # A command older than command_ttl ticks (realtime clock) is void: the joint brakes
        # rather than repeat a stale speed.
        fresh = {n: m for n, m in actions.items() if m.tick >= tick - self.command_ttl}
        dq = np.zeros(self.q.shape)
        for name, msg in fresh.items():
            dq[0, self.names.index(name)] = msg.body["dq"]
        held = np.array([[a in self.failed or n not in fresh for a, n in enumerate(self.names)]])
        self.q = integrate(self.tree, self.q, dq, self.dt, held)
        after = self._measure(self.q)
        target = self.path.at(tick)
        energy = 0.0 if self.planar else float(kinetic_energy(self.body, self.now, after, self.dt)[0])
        self._accumulate(after, energy, target)
        self.now = after
        gamma = float(stability_gamma(self.tree, after.com)[0])
        self.record.tick(tick, after, target, gamma, energy)
        self.trace["q"].append(self.q[0].copy())
        self.trace["hand"].append(after.hand[0].copy())
        if self.reached_at is None and np.linalg.norm(after.hand[0] - target) < self.params.reached:
            self.reached_at = tick + 1
            self.record.event(tick, f"reached after {tick + 1} cycles")

    def _accumulate(self, after, energy: float, target: np.ndarray) -> None:
        t = self.totals
        t["path"] += float(np.linalg.norm(after.hand[0] - self.now.hand[0]))
        t["energy"] += energy
        t["margin"] = min(t["margin"], float(after.margin[0]))
        t["drift"] = max(t["drift"], float(np.linalg.norm(after.right_sole[0] - self.start_sole[0])))
        t["tracking"] += float(np.linalg.norm(after.hand[0] - target))

    def finished(self, tick: int) -> bool:
        return self.until_reached and self.reached_at is not None

    async def on_stop(self) -> None:
        if "trace_path" in self.ctx.params:
            np.savez(self.ctx.params["trace_path"], **{k: np.array(v) for k, v in self.trace.items()})
        await super().on_stop()

    def summary(self) -> dict[str, Any]:
        t = self.totals
        distance = float(np.linalg.norm(self.now.hand[0] - self.path.at(self.tick)))
        return {**super().summary(), "reached_at": self.reached_at, "distance": distance,
                "path_length": t["path"], "energy": t["energy"], "com_margin": t["margin"],
                "sole_drift": t["drift"], "tracking_error": t["tracking"] / max(self.tick, 1),
                "hand": self.now.hand[0].tolist(), "dead": self.dead, "q": self.q[0].tolist()}


if __name__ == "__main__":
    sys.exit(run_actor(BodyWorld(parse_context(name="world"))))
