"""The swarm world process: arena physics, sensing, the IR medium, observer, recorder, clock.

It is the only process that knows where the robots are. Each tick it sends every live robot its
sensing (state, encoders, delivered IR messages, what else the robots' rule observes), collects
the actions, and calls :func:`evomas.world.swarm.swarm_world.world_tick`, the same function the batch kernel
calls. It observes the robots' telemetry (never shown to other robots) for the stop rule "every
live robot carries one of the two optimal chromosomes" (or the goal of the robots' rule) and
for the recording. A robot whose liveliness token disappears becomes what ``dead_mode`` says; a
robot whose token appears in a free slot is placed at a free spot and joins; a dead robot whose
token comes back (a restarted process) lives again where its body stands
(:func:`evomas.world.swarm.swarm_world.revive`). Under a lockstep schedule (``ClockSettings.rejoin``) both happen
exactly at their tick (the world holds until the process is up); otherwise after the tick its
token came in.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from evomas.agents.swarm.robot_messages import SENT  # and registers the swarm message types
from evomas.agents.swarm.robot_rule import RULE
from evomas.agents.swarm.robot_wire import SenseWire
from evomas.agents.swarm.rule import Messages, load_rule
from evomas.agents.swarm.tables import N_WORDS, STOPPED
from evomas.bus.actor import run_actor
from evomas.bus.codec import Message
from evomas.bus.keys import robot_name
from evomas.bus.session import parse_context
from evomas.world.clock import ClockedWorld
from evomas.world.swarm.arena import make_arena, map_shape, mark_explored
from evomas.world.swarm.swarm_record import SwarmRecording
from evomas.world.swarm.swarm_world import (
    SwarmTrace,
    add_robot,
    carried,
    converged,
    first_observation,
    initial_state,
    joiner_seed,
    kill,
    revive,
    stop_mask,
    world_tick,
)
from evomas.world.swarm.swarm_world_settings import SwarmWorldSettings


class SwarmWorld(ClockedWorld):
    kind = "robot"
    Settings = SwarmWorldSettings

    def __init__(self, ctx: Any) -> None:
        super().__init__(ctx)
        p = self.settings
        self.arena_params = p.swarm.arena
        self.arena = make_arena(self.arena_params, p.swarm.arena_seed)
        self.seed = p.seed
        self.n_slots = p.slots
        self.dead_mode = p.swarm.dead_mode
        self.until_converged = p.until_converged
        present = np.zeros((1, self.n_slots), dtype=bool)
        present[0, [self.slot(n) for n in self.expected]] = True
        self.state = initial_state(self.arena_params, self.arena, [self.seed], self.n_slots, present)
        self.obs = first_observation(self.arena_params, self.arena, self.state, [self.seed])
        self.chrom = np.full((self.n_slots, N_WORDS), -1, dtype=np.int64)
        self.optimal = np.zeros(self.n_slots, dtype=bool)
        self.carried = np.zeros(self.n_slots, dtype=bool)  # has carried an optimum in its present life
        self.stop_rule = p.swarm.stop_rule
        self.fitness = np.zeros(self.n_slots)
        self.counts = np.zeros((self.n_slots, 2), dtype=np.int64)  # crossovers, mutations
        self.past = np.zeros((self.n_slots, 2), dtype=np.int64)  # those of the slot's earlier lives
        self.event = np.zeros(self.n_slots, dtype=np.int64)
        self.partner = np.full(self.n_slots, -1)
        self.explored = mark_explored(self.arena_params, np.zeros(map_shape(self.arena_params), bool),
                                      self.state.pos[0], self.state.solid[0])
        self.converged_at: int | None = None
        self.dead: list[tuple[int, str]] = []
        self.joined: list[tuple[int, str]] = []
        self.restarted: list[tuple[int, str]] = []
        self._joining: list[str] = []
        self.trace = SwarmTrace()
        self.rule = load_rule(p.rule) if p.rule else RULE
        self.sense_wire = SenseWire(ctx.run, self.rule.observes)
        self.record = SwarmRecording(self.recorder, self.arena_params, self.arena, p.swarm.robot.r_max,
                                     blueprint=self.rule.blueprint)

    @staticmethod
    def slot(name: str) -> int:
        return int(name.split("/")[1])

    async def on_start(self) -> None:
        await super().on_start()
        self.record.static()
        # The first tick loads the compiled physics: paid before the
        # clock starts, on a throwaway copy (world_tick is pure), not in the first period.
        action, outbox = self._actions({})
        world_tick(self.arena_params, self.arena, self.state, action, outbox, [self.seed], 0, self.dead_mode)

    def observe(self, name: str, key: str, msg: Message) -> None:
        if msg.type != "robot_telemetry":
            return
        i = self.slot(name)
        if i >= self.n_slots or not self.state.talking[0, i]:
            return
        b = msg.body
        self.chrom[i] = b.chrom
        self.optimal[i] = self.rule.goal(self.chrom[i])  # here, not every tick: chromosomes change seldom
        self.fitness[i] = b.fitness
        self.counts[i] = b.crossovers, b.mutations
        if msg.tick == self.tick:
            self.event[i], self.partner[i] = b.event, b.partner

    def on_liveliness(self, name: str, alive: bool) -> None:
        super().on_liveliness(name, alive)  # first: a restart seen before its death was judged dies here
        if alive and self.slot(name) < self.n_slots and not self.state.talking[0, self.slot(name)] \
                and name not in self._joining:
            self._joining.append(name)

    def actor_rejoined(self, name: str) -> None:
        """A held restart, or a held join (a slot never alive before), before ``self.tick``."""
        if name in self._joining:
            self._joining.remove(name)
        if self._has_died(name):
            return self._revive(self.tick, name)
        self._add(self.tick - 1, name, self.tick)

    def _has_died(self, name: str) -> bool:
        """A token of ``name`` coming back is a restart, not a join."""
        return any(n == name for _, n in self.dead)

    def _revive(self, tick: int, name: str) -> None:
        """Robot ``name``'s restarted process takes its slot back before ``tick``."""
        i = self.slot(name)
        self.state = revive(self.arena_params, self.arena, self.state, 0, i, joiner_seed(self.seed, tick - 1))
        self.past[i] += self.counts[i]
        self.counts[i] = 0
        self.carried[i] = False
        self.restarted.append((tick, name))
        self.record.event(tick, f"{name} restarted: a fresh brain in its body")

    def actor_died(self, name: str) -> None:
        i = self.slot(name)
        if i < self.n_slots and self.state.talking[0, i]:
            self.state = kill(self.state, 0, i, self.dead_mode)
            self.dead.append((self.tick, name))
            self.record.event(self.tick, f"{name} died; it becomes {self.dead_mode}", "WARN")

    def sense_payloads(self, tick: int, names: list[str]) -> list[tuple[str, bytes]]:
        """Each robot's ``robot_sense`` of the tick (its state, forward distance, delivered IR
        messages and what else its rule observes), all written in one compiled call
        (:class:`evomas.agents.swarm.robot_wire.SenseWire`: through the codec, the fan-out was a third of this
        process's event loop at 32 robots)."""
        payloads = self.sense_wire.write(tick, np.array([self.slot(n) for n in names], np.int64), self.obs.of_run(0))
        self.event[:] = 0
        return list(zip(names, payloads, strict=True))

    def _actions(self, actions: dict[str, Message]) -> tuple[np.ndarray, Messages]:
        action = np.full((1, self.n_slots), STOPPED)
        outbox = Messages.empty((1, self.n_slots))
        for name, msg in actions.items():
            i, b = self.slot(name), msg.body
            action[0, i] = b.action
            outbox.src[0, i] = i  # stamped from the key, which the router guarantees
            for name in SENT:
                getattr(outbox, name)[0, i] = getattr(b, f"out_{name}")
        return action, outbox

    def _join(self, tick: int) -> None:
        for name in self._joining:
            if self._has_died(name):  # a restart without a schedule (realtime, by hand)
                self._revive(tick + 1, name)
                continue
            self._add(tick, name, tick)
        self._joining = []

    def _add(self, tick: int, name: str, at: int) -> None:
        """Robot ``name`` is placed at a free spot after ``tick`` (its first sensing is the next
        tick's); ``at``: the tick its join is reported at."""
        self.state = add_robot(self.arena_params, self.arena, self.state, 0, self.slot(name),
                               joiner_seed(self.seed, tick))
        self.joined.append((at, name))
        self.record.event(at, f"{name} joined")

    def step(self, tick: int, actions: dict[str, Message]) -> None:
        action, outbox = self._actions(actions)
        self.state, self.obs = world_tick(self.arena_params, self.arena, self.state, action, outbox, [self.seed],
                                          tick, self.dead_mode)
        self._join(tick)
        live = self.state.talking[0]
        self.explored = mark_explored(self.arena_params, self.explored, self.state.pos[0], self.state.solid[0])
        optimal = self.optimal & live
        self.carried = carried(self.carried, optimal, live)
        if self.converged_at is None and converged(stop_mask(self.stop_rule, optimal, self.carried)[None],
                                                   live[None])[0]:
            self.converged_at = tick + 1
            how = "has carried" if self.stop_rule == "each" else "carries"
            self.record.event(tick, f"converged: every live robot {how} an optimum after {tick + 1} cycles")
        self.record.tick(tick, self.state, self.chrom, self.fitness, self.event, self.partner, optimal, self.explored)
        if self.settings.trace_path:
            self.trace.tick(self.state, self.chrom, self.event)

    def finished(self, tick: int) -> bool:
        return self.until_converged and self.converged_at is not None

    async def on_stop(self) -> None:
        self.record.close(self.tick, self.explored)
        if self.settings.trace_path and len(self.trace):
            self.trace.save(self.settings.trace_path)
        await super().on_stop()

    def summary(self) -> dict[str, Any]:
        live = self.state.talking[0]
        policies = {robot_name(i): self.chrom[i].tolist() for i in np.flatnonzero(self.state.solid[0] | live)}
        counts = self.counts + self.past
        return {**super().summary(), "converged_at": self.converged_at, "crossovers": int(counts[:, 0].sum()),
                "mutations": int(counts[:, 1].sum()), "policies": policies,
                "optimal": {robot_name(i): bool(self.optimal[i]) for i in np.flatnonzero(live)},
                "counted": list(self.rule.counts),
                "changes": {robot_name(i): counts[i].tolist() for i in np.flatnonzero(self.state.solid[0] | live)},
                "dead": self.dead, "joined": self.joined, "restarted": self.restarted,
                "explored_fraction": float(self.explored.mean())}


if __name__ == "__main__":
    run_actor(SwarmWorld, parse_context(name="world"))
