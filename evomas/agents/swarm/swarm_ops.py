"""GA operators of the distributed swarm (chapter section 3.4), pure and compiled.

Chromosomes are ``(B, 5)`` int64 arrays: one action index (table 2) per sensory state
(table 1); :func:`as_bits` gives the one-hot words of table 3. Fitnesses are running means of
the forward distance per cycle, in metres. Random draws are keyed by (seed, robot id, tick,
purpose) through :mod:`evomas.agents.rng`, so nothing here mutates its inputs or holds state.

Each operator is written once, for one robot (``*_one``, compiled, called by the compiled
robot rule), and the batch functions loop it over a batch axis in compiled code.
"""

from __future__ import annotations

import numpy as np

from evomas.agents import rng
from evomas.agents.jit import njit
from evomas.agents.swarm.tables import N_ACTIONS, N_WORDS, Action, State

_CROSSOVER = int(rng.Purpose.CROSSOVER)
_MUTATE_WORD, _MUTATE_ACTION = int(rng.Purpose.MUTATE_WORD), int(rng.Purpose.MUTATE_ACTION)
CROSSOVER_MODES = ("uniform", "copy")


def as_bits(chrom: np.ndarray) -> np.ndarray:
    """The table 3 string: ``(..., 5)`` action indices -> ``(..., 20)`` one-hot bits."""
    return np.eye(N_ACTIONS, dtype=np.int8)[chrom].reshape(*chrom.shape[:-1], N_WORDS * N_ACTIONS)


def _optima() -> np.ndarray:
    """(2, 5) the two optima of section 3.5, one action index per sensory state."""
    optima = np.zeros((2, N_WORDS), np.int64)
    states = [State.NO_OBSTACLE, State.LEFT_OBSTACLE, State.RIGHT_OBSTACLE, State.FRONT_OBSTACLE, State.JAMMED]
    for optimum, front in zip(optima, (Action.TURN_RIGHT, Action.TURN_LEFT), strict=True):
        actions = [Action.FORWARD, Action.TURN_RIGHT, Action.TURN_LEFT, front, Action.BACKWARD]
        optimum[[s.value for s in states]] = [a.value for a in actions]
    return optima


OPTIMA = _optima()


def is_optimal(chrom: np.ndarray) -> np.ndarray:
    """(B,) True for the two optima of section 3.5 (:data:`OPTIMA`): F, right, left,
    left-or-right, backward. One comparison against both: the kernel asks it every cycle."""
    return (chrom[..., None, :] == OPTIMA).all(-1).any(-1)


def initial_chromosomes(seed, ids: np.ndarray, mode: str = "random", born=0) -> np.ndarray:
    """(*B, 5) initial chromosomes: random words (section 3.4) or all "go forward". ``born``:
    the tick the brains start at (broadcast to ``ids``; 0 at the run's start, a restart's
    tick for a restarted robot, whose draw is then a fresh one)."""
    if mode == "forward":
        return np.zeros((*np.shape(ids), N_WORDS), dtype=np.int64)
    lanes = np.arange(N_WORDS)
    return rng.integers(N_ACTIONS, np.asarray(seed)[..., None], ids[..., None], np.asarray(born)[..., None],
                        rng.Purpose.INIT_CHROMOSOME, lanes)


@njit(cache=True)
def fitness_one(fitness: float, steps: int, reward: float) -> tuple[float, int]:
    """Eq. 1: R_N = (1 - a) R_{N-1} + a F_N with a = 1 / (1 + N); returns (R', N + 1)."""
    alpha = 1.0 / (1.0 + steps)
    return (1.0 - alpha) * fitness + alpha * reward, steps + 1


@njit(cache=True)
def keep_one(r_own: float, r_other: float) -> float:
    """Eq. 2: P(i) = R_i / (R_i + R_j), fitnesses clipped at 0, and 0.5 when both are 0."""
    a, b = max(r_own, 0.0), max(r_other, 0.0)
    total = a + b
    return a / total if total > 0 else 0.5


@njit(cache=True)
def mutation_one(fitness: float, r_max: float, p_min: float, k: float) -> float:
    """p = p_min + (1 - p_min)(1 - R / R_max)^k, R clipped to [0, R_max] (the chapter's "fitness low"
    condition as a probability; ``docs/design/swarm.md``)."""
    low = 1.0 - min(max(fitness / r_max, 0.0), 1.0)
    return p_min + (1.0 - p_min) * (low * low if k == 2.0 else low**k)  # x * x: numpy's own square for k = 2


@njit(cache=True)
def crossover_one(own, other, r_own: float, r_other: float, keys, copy: bool, out) -> None:
    """Write into ``out (5,)`` the child of eq. 2: each word kept from ``own`` with
    probability P(i), one draw per word (``copy``: one draw for the whole chromosome), the
    draws keyed by ``keys = (seed, rid, tick)``."""
    seed, rid, tick = keys
    p = keep_one(r_own, r_other)
    for w in range(N_WORDS):
        u = rng.draw_uniform(seed, rid, tick, _CROSSOVER, 0 if copy else w)
        out[w] = own[w] if u < p else other[w]


@njit(cache=True)
def mutate_one(chrom, seed, rid, tick, out) -> None:
    """Write into ``out (5,)`` a copy of ``chrom`` with one random word set to another action."""
    word = rng.draw_integer(N_WORDS, seed, rid, tick, _MUTATE_WORD, 0)
    shift = 1 + rng.draw_integer(N_ACTIONS - 1, seed, rid, tick, _MUTATE_ACTION, 0)
    out[:] = chrom
    out[word] = (chrom[word] + shift) % N_ACTIONS


@njit(cache=True)
def update_fitness(fitness: np.ndarray, steps: np.ndarray, reward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1 over a batch ``(B,)``: returns (R', N + 1)."""
    r, n = np.empty(fitness.size), np.empty(fitness.size, np.int64)
    for i in range(fitness.size):
        r[i], n[i] = fitness_one(fitness[i], steps[i], reward[i])
    return r, n


@njit(cache=True)
def keep_probability(r_own: np.ndarray, r_other: np.ndarray) -> np.ndarray:
    """Eq. 2 over a batch ``(B,)``."""
    return np.array([keep_one(r_own[i], r_other[i]) for i in range(r_own.size)])


@njit(cache=True)
def mutation_probability(fitness: np.ndarray, r_max: float, p_min: float, k: float) -> np.ndarray:
    """The mutation probability per period over a batch ``(B,)``."""
    return np.array([mutation_one(fitness[i], r_max, p_min, k) for i in range(fitness.size)])


def crossover(own: np.ndarray, other: np.ndarray, r_own: np.ndarray, r_other: np.ndarray,
              seed, ids: np.ndarray, tick, mode: str = "uniform") -> np.ndarray:
    """New (B, 5) chromosomes of eq. 2 (``seed``, ``tick``: one, or one per robot)."""
    seed, tick = (np.broadcast_to(np.asarray(x, t), ids.shape) for x, t in ((seed, np.uint64), (tick, np.int64)))
    return _crossover_rows(own, other, r_own, r_other, seed, ids, tick, CROSSOVER_MODES.index(mode) == 1)


@njit(cache=True)
def _crossover_rows(own, other, r_own, r_other, seed, ids, tick, copy):
    out = np.empty_like(own)
    for i in range(len(own)):
        crossover_one(own[i], other[i], r_own[i], r_other[i], (seed[i], ids[i], tick[i]), copy, out[i])
    return out


def mutate(chrom: np.ndarray, seed, ids: np.ndarray, tick) -> np.ndarray:
    """(B, 5) copies with one random word set to a different action (``tick``: int or (B,))."""
    seed, tick = (np.broadcast_to(np.asarray(x, t), ids.shape) for x, t in ((seed, np.uint64), (tick, np.int64)))
    return _mutate_rows(chrom, seed, ids, tick)


@njit(cache=True)
def _mutate_rows(chrom, seed, ids, tick):
    out = np.empty_like(chrom)
    for i in range(len(chrom)):
        mutate_one(chrom[i], seed[i], ids[i], tick[i], out[i])
    return out
