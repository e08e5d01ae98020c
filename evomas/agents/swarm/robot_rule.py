"""The swarm robot's rule (chapter section 3.4), written once over a batch of robots.

``robot_step(params, brain, sensed) -> (brain', action, outbox, event)`` is a pure function:
the robot actor calls it with a batch of one, the batch kernel with thousands of robots. A
robot never knows its position: it sees its sensory state (table 1), its encoders' forward
distance of the last cycle, and the IR messages the world delivered.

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
Mutation (the chapter's conditions "not performed a previous mutation
recently and fitness low"): once ``mutation_period`` cycles have passed since its last
mutation and ``evaluation`` cycles since its chromosome last changed, a free robot mutates one
word with probability p(R) per mutation period (a hazard of p(R) / mutation_period per cycle).
The mutation clock is not reset by crossovers: otherwise two poor robots that keep crossing
over would never mutate. A crossover or a mutation resets eq. 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from evomas.agents import rng
from evomas.agents.jit import njit
from evomas.agents.swarm.rule import MESSAGE, Messages, RobotRule, Sensed
from evomas.agents.swarm.swarm_ops import (
    CROSSOVER_MODES,
    crossover_one,
    fitness_one,
    initial_chromosomes,
    mutate_one,
    mutation_one,
)
from evomas.agents.swarm.tables import N_WORDS, STOPPED, Event, Kind

_BEACON, _PROPOSE, _ACCEPT = Kind.BEACON.value, Kind.PROPOSE.value, Kind.ACCEPT.value
_ACCEPTED, _CROSSED, _MUTATED, _ABORTED = (e.value for e in (Event.ACCEPTED, Event.CROSSED, Event.MUTATED,
                                                             Event.ABORTED))
_NO_EVENT = Event.NONE.value
_MUTATE_P = int(rng.Purpose.MUTATE_P)


@dataclass(frozen=True)
class RobotParams:
    """Settings of the robot rule (the chapter leaves them open: ``docs/design/swarm.md``)."""

    refractory: int = 300           # cycles after a change before the next crossover
    mutation_period: int = 200      # cycles after a mutation before the next; p(R) is per period
    evaluation: int = 400           # cycles of fitness estimate needed before a mutation
    p_min: float = 1e-4             # mutation probability (per period) of the best robots
    k: float = 2.0                  # steepness of the mutation probability in the fitness
    r_max: float = 0.0045           # m per cycle at full speed: 0.3 m/s x 15 ms
    handshake_timeout: int = 4      # cycles a proposer waits for the accept
    crossover_mode: str = "uniform"  # "uniform" (eq. 2), or "copy" (the whole chromosome: an ablation)
    init: str = "random"            # the first chromosomes: "random", or "forward" (every word forward)

    def __post_init__(self) -> None:
        if self.crossover_mode not in CROSSOVER_MODES:
            raise ValueError(f"crossover mode {self.crossover_mode!r}: expected one of {', '.join(CROSSOVER_MODES)}")

    def core(self) -> tuple:
        """The settings as the compiled rule takes them."""
        return (self.refractory, self.mutation_period, self.evaluation, self.p_min, self.k, self.r_max,
                self.handshake_timeout, self.crossover_mode == "copy")


class Brain(NamedTuple):
    """State of a batch of robot brains; arrays of the batch shape ``B`` (``(n,)`` or
    ``(runs, n)``) except ``chrom (*B, 5)``. A named tuple, not a frozen dataclass: the robot
    actor builds one every tick, and a frozen dataclass of twelve fields costs several times as
    much to build (``_replace`` is :func:`dataclasses.replace`'s counterpart)."""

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


# One robot's brain (a :class:`Brain` of batch one) lives in one int64 buffer, its twelve arrays
# views of it: numba's dispatcher types each argument of a call, and twelve arrays cost more
# to type than the tick's work.
_CHROM_AT = 2  # ids, seed, then the chromosome's words, the fitness and eight counters
BRAIN_WORDS = _CHROM_AT + N_WORDS + 1 + 8


@njit(cache=True)
def brain_views(mem) -> Brain:
    """The :class:`Brain` ``(1,)`` (``chrom (1, N_WORDS)``, the seed uint64, the fitness
    float64) of views of the buffer ``mem (BRAIN_WORDS,)`` int64."""
    fit = _CHROM_AT + N_WORDS
    return Brain(mem[0:1], mem[1:2].view(np.uint64), mem[_CHROM_AT:fit].reshape(1, N_WORDS),
                 mem[fit:fit + 1].view(np.float64), mem[fit + 1:fit + 2], mem[fit + 2:fit + 3], mem[fit + 3:fit + 4],
                 mem[fit + 4:fit + 5], mem[fit + 5:fit + 6], mem[fit + 6:fit + 7], mem[fit + 7:fit + 8],
                 mem[fit + 8:fit + 9])


def owned(brain: Brain) -> tuple[np.ndarray, Brain]:
    """A copy of the batch-of-one ``brain`` in a buffer of its own, for
    :meth:`evomas.agents.swarm.robot_wire.RobotWire.tick`,
    which changes it in place: (the buffer ``(BRAIN_WORDS,)``, the :class:`Brain` of its views)."""
    mem = np.zeros(BRAIN_WORDS, np.int64)
    views = brain_views(mem)
    store(views, brain)
    return mem, views


def store(views: Brain, brain: Brain) -> None:
    """Copy ``brain``'s values into ``views`` (an :func:`owned` brain)."""
    for view, value in zip(views, brain, strict=True):
        view[...] = value


@njit(cache=True)
def telemetry_due(event, was_waiting_on, partner, tick, every) -> bool:
    """Whether a robot reports the tick just computed: on an event, when a handshake began
    (it waited on no one and now does: observers may want to know), and every ``every`` ticks."""
    return event != _NO_EVENT or was_waiting_on < 0 <= partner or tick % every == 0


@njit(cache=True)
def telemetry_partner(event, dst, was_waiting_on, partner) -> int:
    """The robot this tick's crossover was with (``dst``: the outbox's), else the one it waits on (or -1)."""
    if event == _ACCEPTED:
        return dst
    if event == _CROSSED:
        return was_waiting_on
    return partner


def new_brains(params: RobotParams, seed, ids: np.ndarray, born=0) -> Brain:
    """Fresh brains for robots ``ids`` of the run(s) ``seed`` (broadcast to ``ids``), started at
    tick ``born`` (a restarted robot's: its chromosome is a fresh draw, eq. 1 starts again)."""
    ids = np.asarray(ids, dtype=np.int64)
    seed = rng.lanes(seed, np.uint64, ids.shape)
    z = np.zeros(ids.shape, dtype=np.int64)
    chrom = initial_chromosomes(seed, ids, params.init, born)
    return Brain(ids, seed, chrom, np.zeros(ids.shape), z, z, z, z, z - 1, z, z, z)


def robot_step(params: RobotParams, brain: Brain, sensed: Sensed) -> tuple[Brain, np.ndarray, Messages, np.ndarray]:
    """One sensorimotor cycle of a batch of robots (any leading batch shape ``B``).

    ``sensed`` (:class:`evomas.agents.swarm.rule.Sensed`): the table 1 state, the forward
    distance (the reward F of eq. 1), the IR messages ``(B, M)``, the tick and the active
    robots. Returns the new brains, the action ``(B,)`` (table 2 index), the outbox ``(B,)``
    and the event code ``(B,)`` (:class:`evomas.agents.swarm.tables.Event`). The inputs are never
    modified. Robots not ``active`` keep their brains, send nothing and act ``STOPPED`` (the
    kernel's dead and empty slots).
    """
    state, forward, inbox, tick, active = sensed[:5]
    if brain.ids.ndim == 1:
        return _step_flat(params, brain, state, forward, inbox, tick, active)
    shape, rows, lead = brain.ids.shape, brain.ids.size, brain.ids.ndim
    new = [a.reshape((rows,) + a.shape[lead:]).copy() for a in brain]
    box = [a.reshape((rows,) + a.shape[lead:]) for a in inbox]
    active = np.ones(rows, bool) if active is None else active.reshape(rows)
    action, out, event = _step_rows(Brain(*new), np.asarray(state, np.int64).reshape(rows),
                                    np.asarray(forward, float).reshape(rows), Messages(*box),
                                    rng.lanes(tick, np.int64, shape).reshape(rows), active, params.core())
    back = (a.reshape(shape + a.shape[1:]) for a in new)
    return Brain(*back), action.reshape(shape), _outbox(a.reshape(shape + a.shape[1:]) for a in out), \
        event.reshape(shape)


_SENT = ("kind", "src", "dst", "fitness", "chrom")  # the columns :func:`_step_rows` returns
_SENT_FIRST = tuple(MESSAGE)[:len(_SENT)] == _SENT  # in MESSAGE's order: given as they are


def _outbox(columns) -> Messages:
    """The outbox of :func:`_step_rows`' columns (any other field of the message empty)."""
    columns = tuple(columns)
    return Messages(*columns) if _SENT_FIRST else Messages(**dict(zip(_SENT, columns, strict=True)))


def _step_flat(params: RobotParams, brain: Brain, state, forward, inbox: Messages, tick,
               active: np.ndarray | None) -> tuple[Brain, np.ndarray, Messages, np.ndarray]:
    """:func:`robot_step` of a batch of one axis ``(n,)``, nothing reshaped: the robot actor's
    path (a batch of one, each tick). In a process that shares a core with 30 others every
    object it touches is a cache miss, so it touches as few as it can."""
    n = brain.ids.shape[0]
    new = Brain(*(a.copy() for a in brain))
    action, out, event = _step_rows(new, np.asarray(state, np.int64), np.asarray(forward, float), inbox,
                                    rng.lanes(tick, np.int64, (n,)),
                                    np.ones(n, bool) if active is None else active, params.core())
    return new, action, _outbox(out), event


@njit(cache=True)
def _lowest(kind, src, dst, want: int, to: int, above: int) -> int:
    """Index of the message of kind ``want`` (to ``to`` unless -1, from a source above
    ``above``) with the lowest source, or -1."""
    best = -1
    for k in range(kind.size):
        if kind[k] == want and (to < 0 or dst[k] == to) and src[k] > above and (best < 0 or src[k] < src[best]):
            best = k
    return best


@njit(cache=True)
def _change(r, chrom, fitness, steps, since, since_cross, child) -> None:
    """Robot ``r`` takes the chromosome ``child (5,)``. The refractory clock restarts at every
    operation; eq. 1 and the evaluation clock restart only where the chromosome really
    changed: two identical robots that cross over keep the same policy, and resetting its
    estimate would let such a pair (stuck side by side) cross every refractory period and
    never mutate."""
    since_cross[r] = 0
    if (child != chrom[r]).any():
        chrom[r] = child
        fitness[r], steps[r], since[r] = 0.0, 0, 0


@njit(cache=True)
def _step_rows(brain, state, forward, inbox, tick, active, rule):
    """The rule for rows ``R`` of robots, in place on the (copied) arrays of ``brain`` (a
    :class:`Brain` ``(R,)``), with their ``state``, ``forward``, ``tick`` and ``active`` ``(R,)``,
    their ``inbox`` (:class:`Messages` ``(R, M)``, or any value with the five columns the rule
    reads) and the settings ``rule`` (:meth:`RobotParams.core`); returns the actions, the
    outbox's ``kind, src, dst, fitness, chrom`` ``(R,)`` (the columns it sends; any other
    field of the message is empty) and the events."""
    ids, seed, chrom, fitness, steps, since, since_cross, since_mutation, partner, timer, crossovers, mutations = brain
    in_kind, in_src, in_dst, in_fitness, in_chrom = inbox.kind, inbox.src, inbox.dst, inbox.fitness, inbox.chrom
    refractory, period, evaluation, p_min, k, r_max, timeout, copy = rule
    n = ids.size
    action, event = np.full(n, STOPPED), np.zeros(n, np.int64)
    out_kind, out_src, out_dst = np.zeros(n, np.int64), np.full(n, -1), np.full(n, -1)
    out_fitness, out_chrom = np.empty(n), np.empty((n, N_WORDS), np.int64)
    child = np.empty(N_WORDS, np.int64)
    for r in range(n):
        if not active[r]:
            out_fitness[r] = fitness[r]
            out_chrom[r] = chrom[r]
            continue
        me, kinds, srcs, dsts = ids[r], in_kind[r], in_src[r], in_dst[r]
        fitness[r], steps[r] = fitness_one(fitness[r], steps[r], forward[r])
        since[r] += 1
        since_cross[r] += 1
        since_mutation[r] += 1
        crossed = aborted = accepted = mutated = False
        if partner[r] >= 0:  # a proposer: crossover on the partner's ACCEPT, or abort at the timeout
            got = _lowest(kinds, srcs, dsts, _ACCEPT, me, partner[r] - 1)
            crossed = got >= 0 and srcs[got] == partner[r]
            if crossed:
                crossover_one(chrom[r], in_chrom[r, got], fitness[r], in_fitness[r, got], (seed[r], me, tick[r]),
                              copy, child)
                _change(r, chrom, fitness, steps, since, since_cross, child)
                crossovers[r] += 1
            timer[r] = 0 if crossed else timer[r] - 1
            aborted = not crossed and timer[r] <= 0
            if crossed or aborted:
                partner[r], timer[r] = -1, 0
        out_fitness[r] = fitness[r]
        out_chrom[r] = chrom[r]
        if partner[r] < 0 and not crossed and since_cross[r] >= refractory:  # free: accept, propose or beacon
            proposal = _lowest(kinds, srcs, dsts, _PROPOSE, me, -2)
            beacon = _lowest(kinds, srcs, dsts, _BEACON, -1, me)
            out_src[r] = me
            if proposal >= 0:
                accepted = True
                out_kind[r], out_dst[r] = _ACCEPT, srcs[proposal]
                crossover_one(chrom[r], in_chrom[r, proposal], fitness[r], in_fitness[r, proposal],
                              (seed[r], me, tick[r]), copy, child)
                _change(r, chrom, fitness, steps, since, since_cross, child)
                crossovers[r] += 1
            elif beacon >= 0:
                out_kind[r], out_dst[r] = _PROPOSE, srcs[beacon]
                partner[r], timer[r] = srcs[beacon], timeout
            else:
                out_kind[r] = _BEACON
        if partner[r] < 0 and not crossed and not accepted and since_mutation[r] >= period and since[r] >= evaluation:
            draw = rng.draw_uniform(seed[r], me, tick[r], _MUTATE_P, 0)
            mutated = draw < mutation_one(fitness[r], r_max, p_min, k) / period
            if mutated:
                mutate_one(chrom[r], seed[r], me, tick[r], child)
                _change(r, chrom, fitness, steps, since, since_cross, child)
                mutations[r] += 1
                since_mutation[r] = 0
        event[r] = _ACCEPTED if accepted else _CROSSED if crossed else _MUTATED if mutated else \
            _ABORTED if aborted else 0
        action[r] = chrom[r, state[r]]
    return action, (out_kind, out_src, out_dst, out_fitness, out_chrom), event


def chapter_telemetry(before: Brain, after: Brain, event: np.ndarray, out: Messages, tick: int,
                      every: int) -> tuple[bool, int]:
    """(due, partner) of a robot's tick, a batch of one: :func:`telemetry_due` and
    :func:`telemetry_partner`, as the compiled path decides them."""
    was, partner, e = int(before.partner[0]), int(after.partner[0]), int(event[0])
    return bool(telemetry_due(e, was, partner, tick, every)), int(telemetry_partner(e, int(out.dst[0]), was, partner))


RULE = RobotRule("chapter", RobotParams, new_brains, robot_step, telemetry=chapter_telemetry,
                 compiled="evomas.agents.swarm.robot_wire:RobotWire")
"""The chapter's rule as a :class:`evomas.agents.swarm.rule.RobotRule` (the batch kernel's default)."""
