"""The humanoid GA's operators (chapter section 4.5), small pure functions in DEAP's families.

A population is ``(n, 44)``: 22 alpha^Target then 22 alpha^COM (table 4, corrected: the
chapter's text calls the second half alpha^COM), each in [-1, 1]. Every draw is counter-based,
keyed by (seed, individual, generation, purpose, gene), so an evolution is repeatable whatever the batch layout; no
operator touches its inputs.

- init: :func:`initial_population`, uniform in [-1, 1].
- selection: :func:`roulette` on :func:`selection_score` = 1 / (1 + F), a positive score that
  grows as the minimised fitness F falls (roulette needs a score to maximise).
- crossover: :func:`uniform_crossover`, one child per pair, each gene from either parent with
  probability 1/2.
- mutation: :func:`mutate`, ``rate`` of the population (10 %) gets one random gene redrawn
  in [-1, 1].
- :func:`next_generation` chains them, with ``elite`` best individuals copied unchanged
  (0 reproduces the chapter).
"""

from __future__ import annotations

import numpy as np

from evomas.agents import rng

LOW, HIGH = -1.0, 1.0


def initial_population(seed: int, n: int, genes: int = 44) -> np.ndarray:
    """(n, genes) coefficients drawn uniformly in [-1, 1]."""
    u = rng.uniform(seed, np.arange(n)[:, None], 0, rng.Purpose.GA_INIT, np.arange(genes)[None, :])
    return LOW + (HIGH - LOW) * u


def selection_score(fitness: np.ndarray) -> np.ndarray:
    """(n,) roulette weights 1 / (1 + F) of minimised fitnesses ``F >= 0``."""
    return 1.0 / (1.0 + np.maximum(np.asarray(fitness, float), 0.0))


def roulette(seed: int, generation: int, score: np.ndarray, n_pairs: int) -> np.ndarray:
    """(n_pairs, 2) parent indices, each drawn with probability ``score / score.sum()``."""
    cumulative = np.cumsum(score)
    u = rng.uniform(seed, np.arange(n_pairs)[:, None], generation, rng.Purpose.GA_SELECT, np.arange(2)[None, :])
    return np.minimum(np.searchsorted(cumulative, u * cumulative[-1], side="right"), len(score) - 1)


def uniform_crossover(seed: int, generation: int, mothers: np.ndarray, fathers: np.ndarray) -> np.ndarray:
    """(P, genes) one child per pair: each gene from the mother or the father with probability 1/2."""
    pairs, genes = mothers.shape
    lanes = np.arange(genes)[None, :]
    pick = rng.uniform(seed, np.arange(pairs)[:, None], generation, rng.Purpose.GA_CROSS, lanes) < 0.5
    return np.where(pick, mothers, fathers)


def mutate(seed: int, generation: int, population: np.ndarray, rate: float = 0.1,
           protected: int = 0) -> np.ndarray:
    """A copy where ``round(rate * n)`` distinct individuals (not among the first ``protected``)
    have one random gene redrawn uniformly in [-1, 1]."""
    out = population.copy()
    candidates = np.arange(protected, len(out))
    count = min(int(round(rate * len(out))), len(candidates))
    order = np.argsort(rng.uniform(seed, candidates, generation, rng.Purpose.GA_MUTANT), kind="stable")
    chosen = candidates[order[:count]]
    gene = rng.integers(out.shape[1], seed, chosen, generation, rng.Purpose.GA_GENE)
    out[chosen, gene] = LOW + (HIGH - LOW) * rng.uniform(seed, chosen, generation, rng.Purpose.GA_VALUE)
    return out


def next_generation(seed: int, generation: int, population: np.ndarray, fitness: np.ndarray,
                    rate: float = 0.1, elite: int = 0) -> np.ndarray:
    """The population of ``generation + 1``: elites, then children of roulette pairs, mutated."""
    n = len(population)
    parents = roulette(seed, generation, selection_score(fitness), n - elite)
    children = uniform_crossover(seed, generation, population[parents[:, 0]], population[parents[:, 1]])
    best = population[np.argsort(fitness, kind="stable")[:elite]]
    return mutate(seed, generation, np.vstack([best, children]), rate, protected=elite)
