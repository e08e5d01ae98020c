"""The humanoid's fitnesses (chapter section 4.6), each one value: what ``evomas humanoid
evolve`` minimises and ``evomas humanoid robustness`` reports, the chapter's three and any a
package brings (``--fitness package.module:NAME``).

A fitness is a pure measure of a batch of reaches' :class:`evomas.world.humanoid.reach.Totals` ``(B,)`` after
a budget of cycles, minimised, plus the chapter's penalties in the fitness's own unit: a
target not reached within the budget adds ``penalty * (1 + final distance / 0.1 m)``, and a
COM projection that left the footprint (the robot falls) adds ``penalty`` once more.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from evomas.agents.swarm.rule import load_named
from evomas.world.humanoid.reach import Totals

MISS_SCALE = 0.1  # m: a missed target's penalty grows by one penalty per 10 cm left to go


@dataclass(frozen=True)
class ReachFitness:
    """A fitness: its ``name`` (a file name), ``measure(totals, budget) -> (B,)`` its raw value
    per reach, the ``penalty`` in the same ``unit``."""

    name: str
    measure: Callable[[Totals, int], np.ndarray]
    penalty: float
    unit: str

    def of(self, out: Totals, budget: int) -> np.ndarray:
        """``(B,)`` the minimised fitness of each reach, penalties included."""
        missed = out.reached_at < 0
        return self.measure(out, budget) + self.penalty * (missed * (1 + out.distance / MISS_SCALE) + (out.margin < 0))


def cycles_to_reach(out: Totals, budget: int) -> np.ndarray:
    """Cycles until the hand was within the threshold (the budget if it never was)."""
    return np.where(out.reached_at >= 0, out.reached_at, budget).astype(float)


def hand_path(out: Totals, budget: int) -> np.ndarray:
    """The hand's path length, m."""
    return out.path


def kinetic_energy(out: Totals, budget: int) -> np.ndarray:
    """Eq. 7: every link's kinetic energy summed over the motion's cycles, J."""
    return out.energy


TIME = ReachFitness("time", cycles_to_reach, 500.0, "cycles")
DISTANCE = ReachFitness("distance", hand_path, 2.0, "m")
ENERGY = ReachFitness("energy", kinetic_energy, 500.0, "J")
CHAPTER = {f.name: f for f in (TIME, DISTANCE, ENERGY)}


def fitness_named(text: str) -> ReachFitness:
    """One of the chapter's fitnesses by name, or a package's as ``package.module:NAME``;
    ValueError in one line if there is none."""
    if text in CHAPTER:
        return CHAPTER[text]
    if ":" not in text:
        raise ValueError(f"no fitness {text!r}: expected one of {', '.join(CHAPTER)} or package.module:NAME")
    return load_named(text, ReachFitness, "fitness")
