"""GA operators of the distributed swarm (chapter section 3.4), pure functions over a batch.

Chromosomes are ``(B, 5)`` int64 arrays: one action index (table 2) per sensory state
(table 1); :func:`as_bits` gives the one-hot words of table 3. Fitnesses are running means of
the forward distance per cycle, in metres. Random draws are keyed by (seed, robot id, tick,
purpose) through :mod:`agents.rng`, so nothing here mutates its inputs or holds state.
"""

from __future__ import annotations

import numpy as np

from agents import rng
from agents.tables import N_ACTIONS, N_WORDS, Action, State


def as_bits(chrom: np.ndarray) -> np.ndarray:
    """The table 3 string: ``(..., 5)`` action indices -> ``(..., 20)`` one-hot bits."""
    return np.eye(N_ACTIONS, dtype=np.int8)[chrom].reshape(*chrom.shape[:-1], N_WORDS * N_ACTIONS)


def is_optimal(chrom: np.ndarray) -> np.ndarray:
    """(B,) True for the two optima of section 3.5: F, right, left, left-or-right, backward."""
    word = chrom[..., State.NO_OBSTACLE.value], chrom[..., State.LEFT_OBSTACLE.value], \
        chrom[..., State.RIGHT_OBSTACLE.value], chrom[..., State.FRONT_OBSTACLE.value], chrom[..., State.JAMMED.value]
    right, left = Action.TURN_RIGHT.value, Action.TURN_LEFT.value
    return ((word[0] == Action.FORWARD.value) & (word[1] == right) & (word[2] == left)
            & ((word[3] == right) | (word[3] == left)) & (word[4] == Action.BACKWARD.value))


def initial_chromosomes(seed, ids: np.ndarray, mode: str = "random") -> np.ndarray:
    """(*B, 5) initial chromosomes: random words (section 3.4) or all "go forward"."""
    if mode == "forward":
        return np.zeros((*np.shape(ids), N_WORDS), dtype=np.int64)
    lanes = np.arange(N_WORDS)
    return rng.integers(N_ACTIONS, np.asarray(seed)[..., None], ids[..., None], 0, rng.Purpose.INIT_CHROMOSOME, lanes)


def update_fitness(fitness: np.ndarray, steps: np.ndarray, reward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1: R_N = (1 - a) R_{N-1} + a F_N with a = 1 / (1 + N); returns (R', N + 1)."""
    alpha = 1.0 / (1.0 + steps)
    return (1.0 - alpha) * fitness + alpha * reward, steps + 1


def keep_probability(r_own: np.ndarray, r_other: np.ndarray) -> np.ndarray:
    """Eq. 2: P(i) = R_i / (R_i + R_j), fitnesses clipped at 0, and 0.5 when both are 0."""
    a, b = np.maximum(r_own, 0.0), np.maximum(r_other, 0.0)
    total = a + b
    return np.where(total > 0, a / np.where(total > 0, total, 1.0), 0.5)


def crossover(own: np.ndarray, other: np.ndarray, r_own: np.ndarray, r_other: np.ndarray,
              seed, ids: np.ndarray, tick, mode: str = "uniform") -> np.ndarray:
    """New (B, 5) chromosomes: each word kept from ``own`` with probability P(i) (eq. 2).

    ``mode="copy"`` (ablation) keeps or replaces the whole chromosome with that probability.
    """
    p = keep_probability(r_own, r_other)[:, None]
    lanes = np.arange(N_WORDS)[None] if mode == "uniform" else np.zeros((1, 1), dtype=np.int64)
    u = rng.uniform(np.asarray(seed)[..., None], ids[:, None], np.asarray(tick)[..., None], rng.Purpose.CROSSOVER,
                    lanes)
    return np.where(u < p, own, other)


def mutation_probability(fitness: np.ndarray, r_max: float, p_min: float, k: float) -> np.ndarray:
    """p = p_min + (1 - p_min)(1 - R / R_max)^k, R clipped to [0, R_max] (DESIGN section 8)."""
    low = 1.0 - np.clip(fitness / r_max, 0.0, 1.0)
    return p_min + (1.0 - p_min) * low**k


def mutate(chrom: np.ndarray, seed, ids: np.ndarray, tick) -> np.ndarray:
    """(B, 5) copies with one random word set to a different action (``tick``: int or (B,))."""
    word = rng.integers(N_WORDS, seed, ids, tick, rng.Purpose.MUTATE_WORD)
    shift = 1 + rng.integers(N_ACTIONS - 1, seed, ids, tick, rng.Purpose.MUTATE_ACTION)
    out = chrom.copy()
    rows = np.arange(len(chrom))
    out[rows, word] = (chrom[rows, word] + shift) % N_ACTIONS
    return out
