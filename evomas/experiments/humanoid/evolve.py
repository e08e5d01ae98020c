"""``evomas humanoid evolve``: the GA over the 44 coefficients (chapter sections 4.5-4.6).

Each generation evaluates every individual on every target with the batch kernel (B = n x
targets rollouts from half-sitting, up to ``--cycles`` of 5 ms), split over ``--workers``
processes. Fitnesses (:mod:`evomas.world.humanoid.fitness`: the chapter's ``time``, ``distance`` and ``energy``,
or a package's ``module:NAME``) are minimised, per target, penalties included, then averaged
over the targets. The 18 targets (the chapter's figure 11 gives no coordinates) are a 3 x 2 x 3
grid in front of the left shoulder: x 0.25/0.35/0.45, y 0.15/0.35, z 0.7/0.9/1.1 m (left-sole
frame); ``--targets random7`` draws 7 in the box they span. Defaults: 40 individuals and 50
generations (the project's budget: 40 x 18 x 500 cycles a generation), 10 % mutation, no elitism
(as the chapter).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from evomas.agents import ga_ops, rng
from evomas.agents.humanoid.joint_tree import JointTree
from evomas.experiments.humanoid.humanoid_kernel import Humanoid, Rollout, RolloutOptions, rollout
from evomas.experiments.pool import Pool
from evomas.world.humanoid.fitness import fitness_named

GRID = np.array(list(itertools.product([0.25, 0.35, 0.45], [0.15, 0.35], [0.7, 0.9, 1.1])))


def failed_mask(text: str | None, tree: JointTree) -> np.ndarray | None:
    """(A,) the agents named in ``text`` (comma-separated), None for none; ValueError if unknown."""
    names = [n for n in (text or "").split(",") if n]
    unknown = [n for n in names if n not in tree.agents]
    if unknown:
        raise ValueError(f"--fail: unknown joint {unknown[0]!r} (one of {', '.join(tree.agents)})")
    return np.isin(tree.agents, names) if names else None


def targets(kind: str, seed: int = 0) -> np.ndarray:
    """(T, 3) the 18-point grid or 7 random points in the box it spans (m)."""
    if kind == "grid18":
        return GRID.copy()
    u = rng.uniform(seed, np.arange(7)[:, None], 0, rng.Purpose.GA, np.arange(3)[None, :])
    low, high = GRID.min(axis=0), GRID.max(axis=0)
    return low + (high - low) * u


@dataclass(frozen=True)
class Scores:
    """Per individual (n,): the mean ``fitness`` and the share of targets reached; per
    (individual, target) the raw rollout."""

    fitness: np.ndarray
    reached: np.ndarray
    rollout: Rollout


def evaluate(h: Humanoid, population: np.ndarray, points: np.ndarray, kind: str, budget: int,
             held: np.ndarray | None = None) -> Scores:
    """Every individual of ``population (n, 44)`` on every target of ``points (T, 3)`` by the
    fitness named ``kind`` (:func:`evomas.world.humanoid.fitness.fitness_named`: a name travels to a worker
    process, a function may not); ``held (A,)`` marks locked actuators (the same in every rollout)."""
    n, t = len(population), len(points)
    a = len(h.tree.agents)
    alpha_target = np.repeat(population[:, :a], t, axis=0)
    alpha_com = np.repeat(population[:, a:], t, axis=0)
    out = rollout(h, h.start(n * t), np.tile(points, (n, 1)), alpha_target, alpha_com, budget,
                  RolloutOptions(held=None if held is None else np.broadcast_to(held, (n * t, a))))
    f = fitness_named(kind).of(out.totals, budget).reshape(n, t)
    return Scores(f.mean(axis=1), (out.totals.reached_at >= 0).reshape(n, t).mean(axis=1), out)


def _evaluate_chunk(args: tuple) -> tuple[np.ndarray, np.ndarray]:
    h, population, points, kind, budget, held = args
    s = evaluate(h, population, points, kind, budget, held)
    return s.fitness, s.reached


def evaluate_parallel(pool: Pool | None, h: Humanoid, population: np.ndarray, points: np.ndarray, kind: str,
                      budget: int, workers: int, held: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(fitness, reached) of every individual, the population split into ``workers`` tasks, run in
    ``pool`` (:class:`evomas.experiments.pool.Pool`: local processes or a Dask cluster) or here. A
    rollout depends on its individual and target only, so the split changes nothing."""
    chunks = np.array_split(population, workers)
    jobs = [((h, c, points, kind, budget, held),) for c in chunks if len(c)]
    results = pool.map(_evaluate_chunk, jobs) if pool else [_evaluate_chunk(*j) for j in jobs]
    return np.concatenate([r[0] for r in results]), np.concatenate([r[1] for r in results])


TARGET_SETS = ("grid18", "random7")


@dataclass(frozen=True)
class EvolveSettings:
    """One evolution: the ``fitness`` to minimise (a name of :func:`evomas.world.humanoid.fitness.fitness_named`),
    ``population`` individuals over ``generations``, each rollout ``cycles`` long, on the
    ``targets`` set; the share of the population mutated, the ``elite`` kept unchanged, the
    seed of every draw, the evaluation ``workers`` (tasks per generation; on the Dask cluster
    at ``scheduler`` if one is given) and the actuators locked while evolving (comma-separated
    joint names).
    Defaults are the chapter's where it gives them (no elitism) and the project's budget."""

    fitness: str = "time"
    population: int = 40
    generations: int = 50
    cycles: int = 500
    targets: str = "grid18"
    mutation: float = 0.1
    elite: int = 0
    seed: int = 1
    workers: int = 2
    fail: str = ""
    scheduler: str = ""

    def __post_init__(self) -> None:
        fitness_named(self.fitness)
        if self.targets not in TARGET_SETS:
            raise ValueError(f"targets {self.targets!r}: expected one of {', '.join(TARGET_SETS)}")
        if min(self.population, self.generations, self.cycles, self.workers) < 1:
            raise ValueError("--population, --generations, --cycles and --workers must be positive")
        if not 0 <= self.elite < self.population:
            raise ValueError(f"--elite must be between 0 and the population - 1, got {self.elite}")
        if not 0 <= self.mutation <= 1:
            raise ValueError(f"--mutation is a share of the population in [0, 1], got {self.mutation}")
        failed_mask(self.fail, Humanoid().tree)


def evolve(s: EvolveSettings, on_generation: Callable[[dict], None] | None = None
           ) -> tuple[list[dict], np.ndarray, float]:
    """Run the GA; returns the history rows (one per generation: mean, best, the best's share
    of targets reached, seconds), the best individual ever and its fitness."""
    h, points, held = Humanoid(), targets(s.targets, s.seed), failed_mask(s.fail, Humanoid().tree)
    population = ga_ops.initial_population(s.seed, s.population)
    history, best, best_f = [], population[0], np.inf
    remote = s.scheduler or None
    with Pool(remote, s.workers) if s.workers > 1 or remote else nullcontext() as pool:
        for gen in range(s.generations):
            start = time.monotonic()
            fitness, reached = evaluate_parallel(pool, h, population, points, s.fitness, s.cycles, s.workers, held)
            i = int(np.argmin(fitness))
            if fitness[i] < best_f:
                best, best_f = population[i].copy(), float(fitness[i])
            history.append({"generation": gen, "mean": float(fitness.mean()), "best": float(fitness[i]),
                            "best_reached": float(reached[i]), "seconds": time.monotonic() - start})
            if on_generation:
                on_generation(history[-1])
            population = ga_ops.next_generation(s.seed, gen, population, fitness, s.mutation, s.elite)
    return history, best, best_f
