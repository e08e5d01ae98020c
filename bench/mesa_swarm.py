"""A Mesa baseline for ``bench_swarm.py``: what a Python user would pick instead of evomas.

The same arena (walls and obstacles of :func:`evomas.world.swarm.arena.make_arena`), the same robots (13
cm discs, 4.5 mm a cycle, turning at the same rate) and starting poses, stepped with Mesa's
own ``ContinuousSpace`` and its scheduler (``model.agents.shuffle_do``), with the simplest
obstacle avoidance: go forward unless the next place is blocked by a wall, an obstacle or
another robot, then turn left. No sensing rays, no IR, no GA: a lower bound of what the
same world costs in Mesa, so the ratio flatters Mesa.
"""

from __future__ import annotations

import math
import time

import mesa
import numpy as np
from mesa.space import ContinuousSpace

from evomas.world.swarm.arena import ArenaParams, make_arena, place_robots


class Avoider(mesa.Agent):
    """One robot: forward when free, else a left turn in place."""

    def __init__(self, model: AvoidModel, heading: float) -> None:
        super().__init__(model)
        self.heading = heading

    def step(self) -> None:
        m, p = self.model, self.model.params
        x, y = self.pos
        ahead = (x + p.step * math.cos(self.heading), y + p.step * math.sin(self.heading))
        if m.free(ahead, self):
            m.space.move_agent(self, ahead)
        else:
            self.heading = (self.heading + p.turn_step + math.pi) % (2 * math.pi) - math.pi


class AvoidModel(mesa.Model):
    """``n`` avoiders in the chapter's arena (obstacles of ``arena_seed``, poses of ``seed``)."""

    def __init__(self, n: int, seed: int, params: ArenaParams | None = None, arena_seed: int = 0) -> None:
        super().__init__(seed=seed)
        params = params or ArenaParams()
        self.params, self.arena = params, make_arena(params, arena_seed)
        self.space = ContinuousSpace(params.width, params.height, torus=False)
        pos, heading = place_robots(params, self.arena, seed, range(n))
        for xy, h in zip(pos, heading, strict=True):
            self.space.place_agent(Avoider(self, float(h)), tuple(xy))

    def free(self, xy: tuple[float, float], me: Avoider) -> bool:
        """A robot fits at ``xy``: inside the walls, off every obstacle and every other robot."""
        r, p = self.params.robot_radius, self.params
        if not (r <= xy[0] <= p.width - r and r <= xy[1] <= p.height - r):
            return False
        if (np.hypot(*(self.arena.centers - xy).T) < self.arena.radii + r).any():
            return False
        return all(a is me for a in self.space.get_neighbors(xy, 2 * r, include_center=True))

    def step(self) -> None:
        self.agents.shuffle_do("step")


def mesa_rate(robots: int, ticks: int, seed: int = 1) -> float:
    """Robot-steps per second of one Mesa model of ``robots`` robots over ``ticks`` cycles."""
    model = AvoidModel(robots, seed)
    start = time.perf_counter()
    for _ in range(ticks):
        model.step()
    return robots * ticks / (time.perf_counter() - start)
