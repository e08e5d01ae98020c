"""Counter-based randomness: every draw is a pure function of (seed, agent, tick, purpose).

A splitmix64-style hash of the five counters. Draws therefore do not depend on message
timing, process placement or batch layout: a robot process and the batch kernel that
simulates the same robot draw exactly the same numbers. The scalar draws
(:func:`draw_bits`, :func:`draw_uniform`, :func:`draw_integer`) are compiled and called from
the compiled rule cores; :func:`bits`, :func:`uniform` and :func:`integers` run the same
compiled hash over numpy arrays whose arguments broadcast.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from evomas.agents.jit import njit

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_K1, _K2 = np.uint64(0xD6E8FEB86659FD93), np.uint64(0xA0761D6478BD642F)
_K3, _K4 = np.uint64(0xE7037ED1A0B428DB), np.uint64(0x8EBC6AF09C88C6E3)
_S11, _S27, _S30, _S31 = np.uint64(11), np.uint64(27), np.uint64(30), np.uint64(31)
_UNIT = 2.0**-53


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
    IR_LOSS = 20  # never 15, which GA_CROSS has: two equal values would make an alias, not a purpose
    CHAOS_KILL = 21
    CHAOS_STOP = 22
    CHAOS_VICTIM = 23
    LINK_LOSS = 24


PLUGIN_PURPOSES = 1000  # a plugin's own purposes are this or more: evomas's stay below it


@njit(cache=True, inline="always")
def _mix(z: np.uint64) -> np.uint64:
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True)
def draw_bits(seed: np.uint64, agent: np.int64, tick: np.int64, purpose: np.int64, lane: np.int64) -> np.uint64:
    """64 random bits of (seed, agent, tick, purpose, lane); signed counters wrap to uint64.

    The five counters are folded with distinct odd multipliers, then mixed twice with the
    splitmix64 finaliser (one mix between the run-level and the draw-level parts).
    """
    z = np.uint64(seed) * _GOLDEN
    z = _mix(z ^ (np.uint64(np.int64(agent)) * _K1) ^ (np.uint64(np.int64(tick)) * _K2))
    return _mix(z ^ (np.uint64(np.int64(purpose)) * _K3) ^ (np.uint64(np.int64(lane)) * _K4))


@njit(cache=True)
def draw_uniform(seed: np.uint64, agent: np.int64, tick: np.int64, purpose: np.int64, lane: np.int64) -> float:
    """A float in [0, 1) with 53 random bits."""
    return np.float64(draw_bits(seed, agent, tick, purpose, lane) >> _S11) * _UNIT


@njit(cache=True)
def draw_integer(n: np.int64, seed: np.uint64, agent: np.int64, tick: np.int64, purpose: np.int64,
                 lane: np.int64) -> np.int64:
    """An integer in [0, n)."""
    return min(np.int64(draw_uniform(seed, agent, tick, purpose, lane) * n), n - 1)


@njit(cache=True)
def _bits_flat(seed, agent, tick, purpose, lane):
    out = np.empty(seed.size, dtype=np.uint64)
    for k in range(seed.size):
        out[k] = draw_bits(seed[k], agent[k], tick[k], purpose[k], lane[k])
    return out


def lanes(x, dtype, shape: tuple[int, ...]) -> np.ndarray:
    """A fresh C-contiguous array of ``shape`` holding ``x`` broadcast to it: the key arrays
    (seed, id, tick) that the compiled cores take, always of one array type. At a batch of
    one, ``np.array(np.broadcast_to(...))`` costs several times what these paths do."""
    if type(x) is int:  # the actors' tick: cheaper than through asarray
        return np.full(shape, x, dtype)
    a = np.asarray(x, dtype)
    if a.shape == shape:
        return a.copy()
    if a.size == 1:
        return np.full(shape, a.ravel()[0], dtype)
    return np.array(np.broadcast_to(a, shape))


def bits(seed, agent, tick, purpose, lane=0) -> np.ndarray:
    """64 random bits per broadcast element of (seed, agent, tick, purpose, lane)."""
    args = [np.asarray(seed, dtype=np.uint64),  # int(): numpy is slow on IntEnums
            *(np.asarray(x).astype(np.int64) for x in (agent, tick, int(purpose), lane))]
    shape = np.broadcast_shapes(*(a.shape for a in args))
    return _bits_flat(*(lanes(a, a.dtype, shape).ravel() for a in args)).reshape(shape)


def uniform(seed, agent, tick, purpose, lane=0) -> np.ndarray:
    """Floats in [0, 1) with 53 random bits, one per broadcast element."""
    return (bits(seed, agent, tick, purpose, lane) >> _S11).astype(np.float64) * _UNIT


def integers(n, seed, agent, tick, purpose, lane=0) -> np.ndarray:
    """Integers in [0, n) (n broadcasts too), one per broadcast element."""
    return np.minimum((uniform(seed, agent, tick, purpose, lane) * n).astype(np.int64),
                      np.asarray(n) - 1)
