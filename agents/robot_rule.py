"""The swarm robot's rule (chapter section 3.4), written once over a batch of robots.

``robot_step(params, brain, state, forward, inbox, tick) -> (brain', action, outbox, event)``
is a pure function: the robot actor calls it with a batch of one, the batch kernel with
thousands of robots. A robot never knows its position: it sees its sensory state (table 1),
its encoders' forward distance of the last cycle, and the IR messages the world delivered.

Crossover handshake over IR (each robot sends at most one message per cycle; what it sends
with the action of tick t arrives with the sensing of tick t+1, so it takes three cycles):

1. a robot that is free and out of its refractory period broadcasts ``BEACON``;
2. a free robot that hears beacons from robots with a *higher* id proposes to the lowest of
   them: ``PROPOSE(dst, its chromosome, its fitness)``, and waits ``handshake_timeout`` cycles;
3. a free robot that receives proposals takes the one from the lowest id, replaces its own
   chromosome by the crossover (eq. 2) at once, and answers ``ACCEPT(dst, its old chromosome,
   its old fitness)``;
4. the proposer applies its own crossover when the accept arrives, or aborts unchanged at the
   timeout (partner dead, out of range, or engaged elsewhere).

So a robot is never engaged with two partners, and changes its chromosome once or not at all.
Mutation (DESIGN section 8, and the chapter's conditions "not performed a previous mutation
recently and fitness low"): once ``mutation_period`` cycles have passed since its last
mutation and ``evaluation`` cycles since its chromosome last changed, a free robot mutates one
word with probability p(R) per mutation period (a hazard of p(R) / mutation_period per cycle).
The mutation clock is not reset by crossovers: otherwise two poor robots that keep crossing
over would never mutate. A crossover or a mutation resets eq. 1.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from agents import rng
from agents.swarm_ops import crossover, initial_chromosomes, mutate, mutation_probability, update_fitness
from agents.tables import N_WORDS, Event, Kind

_NO_ID = np.iinfo(np.int64).max


@dataclass(frozen=True)
class RobotParams:
    """Settings of the robot rule; defaults are DESIGN section 8's."""

    refractory: int = 300           # cycles after a change before the next crossover
    mutation_period: int = 200      # cycles after a mutation before the next; p(R) is per period
    evaluation: int = 400           # cycles of fitness estimate needed before a mutation
    p_min: float = 1e-4             # mutation probability (per period) of the best robots
    k: float = 2.0                  # steepness of the mutation probability in the fitness
    r_max: float = 0.0045           # m per cycle at full speed: 0.3 m/s x 15 ms
    handshake_timeout: int = 4      # cycles a proposer waits for the accept
    crossover_mode: str = "uniform"  # or "copy" (whole-chromosome ablation)
    init: str = "random"            # or "forward"


@dataclass(frozen=True)
class Brain:
    """State of a batch of robot brains; arrays of the batch shape ``B`` (``(n,)`` or
    ``(runs, n)``) except ``chrom (*B, 5)``."""

    ids: np.ndarray
    seed: np.ndarray
    chrom: np.ndarray
    fitness: np.ndarray
    steps: np.ndarray
    since: np.ndarray
    since_cross: np.ndarray
    since_mutation: np.ndarray
    partner: np.ndarray
    timer: np.ndarray
    crossovers: np.ndarray
    mutations: np.ndarray


@dataclass(frozen=True)
class Messages:
    """IR messages: ``kind, src, dst, fitness`` of shape S and ``chrom`` of shape S + (5,).

    An outbox has S = (B,): one message (or NONE) per robot. An inbox has S = (B, M):
    up to M delivered messages per robot, NONE-padded; their order does not matter.
    """

    kind: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    fitness: np.ndarray
    chrom: np.ndarray

    @classmethod
    def empty(cls, shape: tuple[int, ...]) -> Messages:
        z = np.zeros(shape, dtype=np.int64)
        return cls(z, z - 1, z - 1, np.zeros(shape), np.zeros((*shape, N_WORDS), dtype=np.int64))


def new_brains(params: RobotParams, seed, ids: np.ndarray) -> Brain:
    """Fresh brains for robots ``ids`` of the run(s) ``seed`` (broadcast to ``ids``)."""
    ids = np.asarray(ids, dtype=np.int64)
    seed = np.broadcast_to(np.asarray(seed, dtype=np.uint64), ids.shape).copy()
    z = np.zeros(ids.shape, dtype=np.int64)
    chrom = initial_chromosomes(seed, ids, params.init)
    return Brain(ids, seed, chrom, np.zeros(ids.shape), z, z, z, z, z - 1, z, z, z)


def _pick(mask: np.ndarray, inbox: Messages) -> tuple[np.ndarray, np.ndarray]:
    """Per robot: does any message match, and the index of the matching one with lowest src."""
    src = np.where(mask, inbox.src, _NO_ID)
    return mask.any(axis=-1), np.argmin(src, axis=-1)


def _at(idx: np.ndarray) -> tuple:
    """Index tuple selecting message ``idx[b]`` of each robot b (works on broadcast views)."""
    return (*np.indices(idx.shape, sparse=True), idx)


def _changed(brain: Brain, changed: np.ndarray, make_chrom) -> Brain:
    """Apply a crossover or mutation where ``changed``.

    The refractory clock restarts at every operation; eq. 1 and the evaluation clock restart
    only where the chromosome really changed: two identical robots that cross over keep the
    same policy, and resetting its estimate would let such a pair (stuck side by side) cross
    every refractory period and never mutate. ``make_chrom(rows)`` builds the new chromosomes
    of those rows only: most cycles change nobody, and the draws are keyed per robot, so
    computing just these rows is exact.
    """
    rows = np.nonzero(changed)
    if not len(rows[0]):
        return brain
    chrom = brain.chrom.copy()
    chrom[rows] = make_chrom(rows)
    new = np.zeros(changed.shape, dtype=bool)
    new[rows] = (chrom[rows] != brain.chrom[rows]).any(axis=-1)
    return replace(brain, chrom=chrom, fitness=np.where(new, 0.0, brain.fitness), steps=np.where(new, 0, brain.steps),
                   since=np.where(new, 0, brain.since), since_cross=np.where(changed, 0, brain.since_cross))


def _crossing(p: RobotParams, b: Brain, their: np.ndarray, r_their: np.ndarray, tick: np.ndarray):
    return lambda rows: crossover(b.chrom[rows], their[rows], b.fitness[rows], r_their[rows], b.seed[rows],
                                  b.ids[rows], tick[rows], p.crossover_mode)


def _finish_handshakes(p: RobotParams, b: Brain, inbox: Messages, tick: np.ndarray
                       ) -> tuple[Brain, np.ndarray, np.ndarray]:
    """Proposers: apply the crossover on ACCEPT from the partner, or abort at the timeout."""
    waiting = b.partner >= 0
    if not waiting.any():
        return b, waiting, waiting
    mask = waiting[..., None] & (inbox.kind == Kind.ACCEPT.value) & (inbox.dst == b.ids[..., None]) \
        & (inbox.src == b.partner[..., None])
    got, idx = _pick(mask, inbox)
    at = _at(idx)
    their, r_their = inbox.chrom[at], inbox.fitness[at]
    timer = np.where(waiting & ~got, b.timer - 1, 0)
    aborted = waiting & ~got & (timer <= 0)
    b = _changed(b, got, _crossing(p, b, their, r_their, tick))
    done = got | aborted
    b = replace(b, partner=np.where(done, -1, b.partner), timer=np.where(done, 0, timer),
                crossovers=b.crossovers + got)
    return b, got, aborted


def _answer_or_propose(p: RobotParams, b: Brain, inbox: Messages, tick: np.ndarray, free: np.ndarray):
    """Free robots: accept the lowest proposer, else propose to the lowest higher beacon, else beacon."""
    if not free.any():
        return b, Messages(np.zeros_like(b.ids), np.full_like(b.ids, -1), np.full_like(b.ids, -1), b.fitness.copy(),
                           b.chrom.copy()), free
    me = b.ids[..., None]
    got_prop, i_prop = _pick(free[..., None] & (inbox.kind == Kind.PROPOSE.value) & (inbox.dst == me), inbox)
    at = _at(i_prop)
    prop_src, prop_chrom, prop_r = inbox.src[at], inbox.chrom[at], inbox.fitness[at]
    accept = free & got_prop
    heard, i_beacon = _pick(free[..., None] & (inbox.kind == Kind.BEACON.value) & (inbox.src > me), inbox)
    propose = free & ~accept & heard
    beacon_src = inbox.src[_at(i_beacon)]
    kind = np.where(accept, Kind.ACCEPT.value,
                    np.where(propose, Kind.PROPOSE.value, np.where(free, Kind.BEACON.value, Kind.NONE.value)))
    dst = np.where(accept, prop_src, np.where(propose, beacon_src, -1))
    outbox = Messages(kind, np.where(kind != Kind.NONE.value, b.ids, -1), dst, b.fitness.copy(), b.chrom.copy())
    b = _changed(b, accept, _crossing(p, b, prop_chrom, prop_r, tick))
    b = replace(b, partner=np.where(propose, beacon_src, b.partner),
                timer=np.where(propose, p.handshake_timeout, b.timer), crossovers=b.crossovers + accept)
    return b, outbox, accept


def _mutations(p: RobotParams, b: Brain, tick: np.ndarray, eligible: np.ndarray) -> tuple[Brain, np.ndarray]:
    chance = np.nonzero(eligible & (b.since_mutation >= p.mutation_period) & (b.since >= p.evaluation))
    if not len(chance[0]):
        return b, np.zeros(b.ids.shape, dtype=bool)
    draw = rng.uniform(b.seed[chance], b.ids[chance], tick[chance], rng.Purpose.MUTATE_P)
    hit = np.zeros(b.ids.shape, dtype=bool)
    hit[chance] = draw < mutation_probability(b.fitness[chance], p.r_max, p.p_min, p.k) / p.mutation_period
    b = _changed(b, hit, lambda rows: mutate(b.chrom[rows], b.seed[rows], b.ids[rows], tick[rows]))
    return replace(b, mutations=b.mutations + hit, since_mutation=np.where(hit, 0, b.since_mutation)), hit


def robot_step(params: RobotParams, brain: Brain, state: np.ndarray, forward: np.ndarray, inbox: Messages,
               tick) -> tuple[Brain, np.ndarray, Messages, np.ndarray]:
    """One sensorimotor cycle of a batch of robots (any leading batch shape ``B``).

    ``state (B,)`` int: table 1 reading; ``forward (B,)`` m: encoders' forward distance of the
    last cycle (the instantaneous reward F of eq. 1); ``inbox``: delivered IR messages
    ``(B, M)``. ``tick``: an int, or per robot (anything that broadcasts to ``B``): the
    batch kernel keeps runs that started at different times in one batch. Returns the new
    brains, the action ``(B,)`` (table 2 index), the outbox ``(B,)`` and the event code
    ``(B,)`` (:class:`agents.tables.Event`).
    """
    tick = np.broadcast_to(np.asarray(tick, dtype=np.int64), brain.ids.shape)
    fitness, steps = update_fitness(brain.fitness, brain.steps, forward)
    b = replace(brain, fitness=fitness, steps=steps, since=brain.since + 1, since_cross=brain.since_cross + 1,
                since_mutation=brain.since_mutation + 1)
    b, crossed, aborted = _finish_handshakes(params, b, inbox, tick)
    free = (b.partner < 0) & ~crossed & (b.since_cross >= params.refractory)
    b, outbox, accepted = _answer_or_propose(params, b, inbox, tick, free)
    b, mutated = _mutations(params, b, tick, (b.partner < 0) & ~crossed & ~accepted)
    event = np.where(accepted, Event.ACCEPTED.value, np.where(crossed, Event.CROSSED.value, np.where(
        mutated, Event.MUTATED.value, np.where(aborted, Event.ABORTED.value, Event.NONE.value))))
    action = np.take_along_axis(b.chrom, state[..., None], axis=-1)[..., 0]
    return b, action, outbox, event
