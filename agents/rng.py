"""Counter-based randomness: every draw is a pure function of (seed, agent, tick, purpose).

A splitmix64-style hash over uint64 arrays. Draws therefore do not depend on message
timing, process placement or batch layout: a robot process and the batch kernel that
simulates the same robot draw exactly the same numbers. All arguments broadcast.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_K1, _K2 = np.uint64(0xD6E8FEB86659FD93), np.uint64(0xA0761D6478BD642F)
_K3, _K4 = np.uint64(0xE7037ED1A0B428DB), np.uint64(0x8EBC6AF09C88C6E3)

class Purpose(IntEnum):
    """One counter value per kind of draw, so that no two draws ever share a counter. The
    values are part of every result: never renumber them, only add new ones."""

    PLACE = 1
    OBSTACLE = 2
    INIT_CHROMOSOME = 4
    CROSSOVER = 5
    MUTATE_P = 6
    MUTATE_WORD = 7
    MUTATE_ACTION = 8
    SENSE_NOISE = 9
    SENSE_STATE = 10
    GA = 11
    SENSE_MISS = 12
    GA_INIT = 13
    GA_SELECT = 14
    GA_CROSS = 15
    GA_MUTANT = 16
    GA_GENE = 17
    GA_VALUE = 18
    FAILURES = 19


def _mix(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def bits(seed, agent, tick, purpose, lane=0) -> np.ndarray:
    """64 random bits per broadcast element of (seed, agent, tick, purpose, lane).

    The five counters are folded with distinct odd multipliers, then mixed twice with the
    splitmix64 finaliser (one mix between the run-level and the draw-level parts).
    """
    u = np.uint64
    with np.errstate(over="ignore"):
        z = u(seed) * _GOLDEN if np.ndim(seed) == 0 else np.asarray(seed, dtype=u) * _GOLDEN
        z = _mix(z ^ (_as_u64(agent) * _K1) ^ (_as_u64(tick) * _K2))
        return _mix(z ^ (_as_u64(int(purpose)) * _K3) ^ (_as_u64(lane) * _K4))  # int: numpy is slow on IntEnums


def _as_u64(x) -> np.ndarray:
    return np.asarray(x).astype(np.int64).astype(np.uint64)


def uniform(seed, agent, tick, purpose, lane=0) -> np.ndarray:
    """Floats in [0, 1) with 53 random bits, one per broadcast element."""
    return (bits(seed, agent, tick, purpose, lane) >> np.uint64(11)).astype(np.float64) * 2.0**-53


def integers(n, seed, agent, tick, purpose, lane=0) -> np.ndarray:
    """Integers in [0, n) (n broadcasts too), one per broadcast element."""
    return np.minimum((uniform(seed, agent, tick, purpose, lane) * n).astype(np.int64),
                      np.asarray(n) - 1)
