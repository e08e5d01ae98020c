"""mEDEA's robot rule (Bredeche and Montanier 2010, 2012) on the chapter's robots: pure, over a
batch axis, as an :class:`evomas.RobotRule`.

Each robot, with no fitness driving anything:

- while it has a genome (the chapter's five words, one action per sensory state) it acts by it
  and broadcasts it to every robot in IR range, every cycle;
- it keeps one genome per other robot heard during its present lifetime (the sender's latest),
  active or not: a robot without a genome stands still and listens;
- at the end of each lifetime (``lifetime`` cycles; the first one cut at a random point, so
  that the robots' generations are not in step) it takes one kept genome at random, each word
  mutated with probability ``mutation``, or has none if it kept none; then it forgets them all.

The random pick is a reservoir over the senders as they are first heard (the k-th new sender
replaces the pick with probability 1/k), so a brain holds one genome however many it hears: it
is the pick among every sender heard, each equally likely. Senders are told apart by a bit each
in one int64, hence at most 63 robots. ``fitness`` is eq. 1's estimate of the forward distance
per cycle over the present lifetime: measured and reported, never used.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import evomas
import numpy as np

OFFSET, GENOME, PICK, MUTATE, ACTION = range(evomas.PLUGIN_PURPOSES, evomas.PLUGIN_PURPOSES + 5)
MAX_ROBOTS = 63
_BEACON, _NONE = evomas.Kind.BEACON.value, evomas.Kind.NONE.value
_ADOPTED, _IDLE = evomas.Event.ADOPTED.value, evomas.Event.IDLE.value


@dataclass(frozen=True)
class MedeaParams:
    """mEDEA's two settings (the lifetime study of the package's README chose them)."""

    lifetime: int = 2000  # cycles per generation: a genome is taken at the end of each
    mutation: float = 0.05  # each word's probability of changing to another action when a genome is taken

    def __post_init__(self) -> None:
        if self.lifetime < 1 or not 0.0 <= self.mutation <= 1.0:
            raise ValueError(f"lifetime {self.lifetime} must be >= 1 and mutation {self.mutation} in [0, 1]")


class Brain(NamedTuple):
    """Arrays of the batch shape ``B``; ``chrom`` and ``pick`` ``(*B, 5)`` (``chrom`` -1 words: no genome)."""

    ids: np.ndarray
    seed: np.ndarray
    chrom: np.ndarray
    fitness: np.ndarray
    steps: np.ndarray
    age: np.ndarray
    heard: np.ndarray      # bit s: a genome of robot s was kept in this lifetime
    kept: np.ndarray       # how many senders were heard
    pick: np.ndarray       # the genome picked so far among them
    pick_src: np.ndarray
    adoptions: np.ndarray
    mutations: np.ndarray


def new_brains(params: MedeaParams, seed, ids: np.ndarray, born=0) -> Brain:
    """Random genomes for robots ``ids`` of run(s) ``seed``, born at ``born``, each at a random
    point of its first lifetime."""
    ids = np.asarray(ids, np.int64)
    if ids.size and ids.max() >= MAX_ROBOTS:
        raise ValueError(f"mEDEA tells senders apart in 63 bits: robot ids below {MAX_ROBOTS}, not {ids.max()}")
    seed = np.broadcast_to(np.asarray(seed, np.uint64), ids.shape)
    born = np.broadcast_to(np.asarray(born, np.int64), ids.shape)
    chrom = evomas.integers(evomas.N_ACTIONS, seed[..., None], ids[..., None], born[..., None], GENOME,
                            np.arange(evomas.N_WORDS))
    z = np.zeros(ids.shape, np.int64)
    age = evomas.integers(params.lifetime, seed, ids, born, OFFSET)
    return Brain(ids, np.array(seed), chrom, np.zeros(ids.shape), z, age, z, z, np.zeros_like(chrom), z - 1, z, z)


def medea_step(params: MedeaParams, brain: Brain, sensed: evomas.Sensed):
    """One cycle of a batch of robots (:class:`evomas.RobotRule`'s step)."""
    state, forward, inbox, tick, active = sensed[:5]
    shape = brain.ids.shape
    rows = int(np.prod(shape))
    b = Brain(*(a.reshape((rows,) + a.shape[len(shape):]).copy() for a in brain))
    box = evomas.Messages(*(a.reshape((rows,) + a.shape[len(shape):]) for a in inbox))
    live = np.ones(rows, bool) if active is None else np.asarray(active).reshape(rows)
    tick = np.broadcast_to(np.asarray(tick, np.int64), shape).reshape(rows)
    carrying = live & (b.chrom[:, 0] >= 0)
    f, n = evomas.update_fitness(b.fitness, b.steps, np.asarray(forward, float).reshape(rows))
    b.fitness[carrying], b.steps[carrying] = f[carrying], n[carrying]
    _listen(b, box, live, tick)
    event = _end_of_life(params, b, live, tick)
    carrying = live & (b.chrom[:, 0] >= 0)
    action = np.where(carrying, b.chrom[np.arange(rows), np.asarray(state).reshape(rows)], evomas.STOPPED)
    out = evomas.Messages(kind=np.where(carrying, _BEACON, _NONE), fitness=b.fitness.copy(),
                          chrom=np.where(carrying[:, None], b.chrom, 0))  # the world stamps the sender
    back = Brain(*(a.reshape(shape + a.shape[1:]) for a in b))
    return back, action.reshape(shape), evomas.Messages(*(a.reshape(shape + a.shape[1:]) for a in out)), \
        event.reshape(shape)


def _listen(b: Brain, box: evomas.Messages, live: np.ndarray, tick: np.ndarray) -> None:
    """Keep the genomes heard (in place): the reservoir of the module's docstring."""
    draws = evomas.uniform(b.seed[:, None], b.ids[:, None], tick[:, None], PICK, np.arange(box.kind.shape[1]))
    for k in range(box.kind.shape[1]):
        src = box.src[:, k]
        got = live & (box.kind[:, k] == _BEACON) & (src >= 0) & (src != b.ids)
        bit = np.left_shift(1, np.clip(src, 0, MAX_ROBOTS - 1))
        new = got & ((b.heard & bit) == 0)
        b.heard[got] |= bit[got]
        b.kept[new] += 1
        take = new & (draws[:, k] * b.kept < 1.0)
        again = got & ~new & (src == b.pick_src)
        b.pick[take | again] = box.chrom[take | again, k]
        b.pick_src[take] = src[take]


def _end_of_life(params: MedeaParams, b: Brain, live: np.ndarray, tick: np.ndarray) -> np.ndarray:
    """Age the live robots; at a lifetime's end take the picked genome, mutated, or none (in
    place). Returns the events ``(R,)``."""
    b.age[live] += 1
    end = live & (b.age >= params.lifetime)
    adopt, idle = end & (b.kept > 0), end & (b.kept == 0) & (b.chrom[:, 0] >= 0)
    lanes = np.arange(evomas.N_WORDS)
    flip = evomas.uniform(b.seed[:, None], b.ids[:, None], tick[:, None], MUTATE, lanes) < params.mutation
    other = (b.pick + 1 + evomas.integers(evomas.N_ACTIONS - 1, b.seed[:, None], b.ids[:, None], tick[:, None],
                                          ACTION, lanes)) % evomas.N_ACTIONS
    b.chrom[adopt] = np.where(flip, other, b.pick)[adopt]
    b.chrom[idle] = -1
    b.mutations[adopt] += flip[adopt].sum(axis=1)
    b.adoptions[adopt] += 1
    b.fitness[end], b.steps[end], b.age[end] = 0.0, 0, 0
    b.heard[end], b.kept[end], b.pick_src[end] = 0, 0, -1
    return np.where(adopt, _ADOPTED, np.where(idle, _IDLE, 0))


def blueprint(width: float, height: float):
    """The arena on the left; on the right the share of robots with a genome and on an optimum,
    the fitness each measures (unused by the rule) and the events."""
    import rerun.blueprint as rrb

    return evomas.arena_beside(width, height, [
        rrb.TimeSeriesView(name="share with a genome, share optimal", origin="/",
                           contents=["/fraction_with_genome", "/fraction_optimal"]),
        rrb.TimeSeriesView(name="forward distance R / R_max (measured, not used)", origin="/fitness"),
        rrb.TextLogView(name="genomes taken and lost", origin="/events")], name="mEDEA: arena")


MEDEA = evomas.RobotRule("medea", MedeaParams, new_brains, medea_step, counts=("adoptions", "mutations"),
                         blueprint=blueprint)
