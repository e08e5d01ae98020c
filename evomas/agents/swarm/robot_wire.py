"""The robot's tick on the wire, compiled: its sensing message's bytes in, its action's (and
its telemetry's) bytes out.

The chapter's rule's compiled path (``RobotRule.compiled``), taken by its robot process
(:class:`evomas.agents.swarm.robot_actor.RobotActor`). Through the codec and the
rule, a robot's tick touches dozens of Python objects, and in a process that shares two cores
with thirty others every one of them is a cache miss (docs/design/codec.md).
:meth:`RobotWire.tick` makes the tick one compiled call that touches a few buffers:

- it reads a ``robot_sense`` message laid out exactly as :func:`evomas.bus.codec.encode` writes it,
  with every check of the codec's reference, by the generic reader of :mod:`evomas.bus.layout`,
  :mod:`evomas.agents.wire`
  (the layout and the named positions of the values follow from :mod:`evomas.agents.swarm.robot_messages`' schemas);
- it runs the rule, :func:`evomas.agents.swarm.robot_rule._step_rows` (its one implementation), on the
  actor's brain in place (the actor owns it);
- it writes the ``robot_act`` message and, when it is due, the ``robot_telemetry`` message,
  byte for byte as :func:`evomas.bus.codec.encode` would (through the codec, the telemetry of about one
  tick in nine cost more than the rest of the tick).

The world's side of the same messages, :class:`SenseWire`, writes every robot's sensing of a
tick in one compiled call, byte for byte as :func:`evomas.bus.codec.encode` would (through the codec,
the fan-out was a third of the world's event loop at 32 robots, most of it the inbox arrays).

The reader accepts only what the reference accepts. Any other layout (another key order, a
float32, an int where a float is expected), and anything the reference refuses, is not taken:
the actor then hands the message to the codec, which decides, counts and logs as for any
message. Tests hold the two paths to the same verdict and the same outputs.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from evomas.agents.jit import compiled_entry, njit
from evomas.agents.swarm.robot_messages import ACT, INBOX_COLUMNS, SENSE, SENT, TELEMETRY
from evomas.agents.swarm.robot_rule import (
    BRAIN_WORDS,
    Brain,
    RobotParams,
    _step_rows,
    brain_views,
    owned,
    store,
    telemetry_due,
    telemetry_partner,
)
from evomas.agents.swarm.rule import MESSAGE, OBSERVATIONS, Messages, column_spec
from evomas.agents.swarm.tables import N_WORDS, Kind
from evomas.agents.wire import read, write
from evomas.bus.codec import MAX_BYTES, encode
from evomas.bus.layout import Plan

_NONE = Kind.NONE.value
EMPTY_COLUMNS = dict(zip(INBOX_COLUMNS, (a[0] for a in Messages.empty((1, 0))), strict=True))  # no IR message
READ = ("kind", "src", "dst", "fitness", "chrom")  # the message's columns the chapter's rule reads
WRITTEN = ("kind", "dst", "fitness", "chrom")  # and those it sends (any other is sent empty)

# The robot's messages and, after them, its rule's constants (six ints, three floats' bits) and
# where its output starts among its bytes: every position below is a constant of the compiled code.
_RULE_INTS, _RULE_FLOATS = 6, 3
PLAN = Plan([SENSE, ACT, TELEMETRY], extra=_RULE_INTS + _RULE_FLOATS + 1)
_S, _A, _T = range(3)
_RULE, _OUT = PLAN.extra, PLAN.extra + _RULE_INTS + _RULE_FLOATS
_STATE, _FORWARD, _ROWS = PLAN.at(_S, "state"), PLAN.at(_S, "forward"), PLAN.length(_S, "in_kind")
_INBOX = tuple(PLAN.at(_S, f"in_{name}") for name in READ)
_ACTION = PLAN.at(_A, "action")
_OUT_KIND, _OUT_DST, _OUT_FITNESS, _OUT_CHROM = (PLAN.at(_A, f"out_{name}") for name in WRITTEN)
_CHROM, _FITNESS, _CROSSOVERS, _MUTATIONS, _EVENT, _PARTNER = (PLAN.at(_T, f) for f in TELEMETRY.fields)
SENSE_PLAN = Plan([SENSE])  # the world's side
_WORLD_STATE, _WORLD_FORWARD = SENSE_PLAN.at(0, "state"), SENSE_PLAN.at(0, "forward")
_WORLD_ROWS = tuple(SENSE_PLAN.length(0, column) for column in INBOX_COLUMNS)
# Each observation a rule may declare: (where its values go, where its length goes) in the words
_OBSERVED = {name: (SENSE_PLAN.at(0, name), SENSE_PLAN.length(0, name)) for name in OBSERVATIONS}


class ChapterInbox(NamedTuple):
    """The delivered messages' columns the chapter's rule reads (:data:`READ`), ``(1, M)``."""

    kind: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    fitness: np.ndarray
    chrom: np.ndarray


@njit(cache=True)
def _inbox(words, m) -> ChapterInbox:
    """The sensing's inbox ``(1, m)``, views of its values in the words."""
    kind, src, dst, fitness, chrom = _INBOX
    return ChapterInbox(words[kind:kind + m].reshape(1, m), words[src:src + m].reshape(1, m),
                        words[dst:dst + m].reshape(1, m), words[fitness:fitness + m].view(np.float64).reshape(1, m),
                        words[chrom:chrom + m * N_WORDS].reshape(1, m, N_WORDS))


@njit(cache=True)
def _rule(words):
    """The rule's settings (:meth:`RobotParams.core`) from the words."""
    ints, floats = words[_RULE:_RULE + _RULE_INTS], words[_RULE + _RULE_INTS:_OUT].view(np.float64)
    return ints[0], ints[1], ints[2], floats[0], floats[1], floats[2], ints[3], ints[4] != 0


@njit(cache=True)
def _put_words(words, at, values) -> None:
    for i in range(values.size):
        words[at + i] = values[i]


@njit(cache=True)
def robot_tick(buf, mem, words, io) -> tuple[int, int]:
    """One robot's tick: the ``robot_sense`` message ``buf`` (bytes) read, the rule applied to
    the brain ``mem`` (:func:`owned`: in place), its ``robot_act`` message written at the start of
    the output and, when due (:func:`telemetry_due`), its ``robot_telemetry`` message after it,
    with the robot's ``words`` and bytes ``io`` (:class:`RobotWire`). Four arguments: numba's
    dispatcher types each, which costs most in a process woken from idle
    (:meth:`RobotWire.tick` calls the compiled code without the dispatcher, but still unboxes
    each). Returns (the act's length, or -1 if the message was not taken and the brain is
    untouched; the telemetry's length, 0 if none is due)."""
    tick, ok = read(buf, io, words, _S)
    if not ok:
        return -1, 0
    brain, rule = brain_views(mem), _rule(words)
    was_waiting_on = brain.partner[0]
    action, box, event = _step_rows(brain, np.full(1, words[_STATE]), words[_FORWARD:_FORWARD + 1].view(np.float64),
                                    _inbox(words, words[_ROWS]), np.full(1, tick), np.ones(1, np.bool_), rule)
    out_kind, _, out_dst, out_fitness, out_chrom = box
    words[_ACTION], words[_OUT_KIND], words[_OUT_DST] = action[0], out_kind[0], out_dst[0]
    words[_OUT_FITNESS:_OUT_FITNESS + 1].view(np.float64)[0] = out_fitness[0]
    _put_words(words, _OUT_CHROM, out_chrom[0])
    out = io[words[_OUT]:]
    n = write(out, 0, io, words, _A, tick)
    if not telemetry_due(event[0], was_waiting_on, brain.partner[0], tick, words[_RULE + 5]):
        return n, 0
    _put_words(words, _CHROM, brain.chrom[0])
    words[_FITNESS:_FITNESS + 1].view(np.float64)[0] = brain.fitness[0]
    words[_CROSSOVERS], words[_MUTATIONS], words[_EVENT] = brain.crossovers[0], brain.mutations[0], event[0]
    words[_PARTNER] = telemetry_partner(event[0], out_dst[0], was_waiting_on, brain.partner[0])
    return n, write(out, n, io, words, _T, tick) - n


class RobotWire:
    """A robot's fast path for run ``run``: its words (the layouts, the rule's settings) and bytes
    (the messages' fixed bytes, then the output)."""

    def __init__(self, run: str, params: RobotParams, telemetry_every: int) -> None:
        refractory, period, evaluation, p_min, k, r_max, timeout, copy = params.core()
        most = PLAN.most_bytes(run)
        self.words, self.io = PLAN.build(run, out_bytes=2 * most)
        self.words[_RULE:_OUT] = np.concatenate([
            np.array([refractory, period, evaluation, timeout, copy, telemetry_every], np.int64),
            np.array([p_min, k, r_max]).view(np.int64)])
        self.words[_OUT] = fixed = self.io.size - 2 * most
        for name in SENT:
            if name not in WRITTEN:  # a field the chapter's rule does not send: empty, written once
                empty = _as_words(getattr(Messages.empty((1,)), name))[0]
                self.words[PLAN.at(_A, f"out_{name}"):][:empty.size] = empty
        self.out = self.io[fixed:]
        self.run = run
        self._tick = compiled_entry(robot_tick, b"", np.zeros(BRAIN_WORDS, np.int64), self.words, self.io)

    def tick(self, payload: bytes, mem: np.ndarray) -> tuple[bytes, bytes] | None:
        """(the ``robot_act`` payload, the ``robot_telemetry`` payload or ``b""`` if none is
        due) of the sensing ``payload``, the rule applied to the brain ``mem`` (:func:`owned`) in
        place; None, with the brain untouched, if the message is not one this path takes."""
        if len(payload) > MAX_BYTES:
            return None
        n, told = self._tick(bytes(payload), mem, self.words, self.io)  # of the types it was compiled for
        if n < 0:
            return None
        return self.out[:n].tobytes(), self.out[n:n + told].tobytes() if told else b""

    @staticmethod
    def own(brain: Brain) -> tuple[np.ndarray, Brain]:
        """The buffer this path changes in place and ``brain`` as its views (:func:`owned`)."""
        return owned(brain)

    @staticmethod
    def store(views: Brain, brain: Brain) -> None:
        """Write ``brain`` into an owned brain's ``views``."""
        store(views, brain)

    def warm(self, mem: np.ndarray) -> None:
        """Load the compiled code: one tick of an empty sensing on a copy of the brain ``mem``."""
        self.tick(encode(self.run, 0, SENSE(state=0, forward=0.0, **EMPTY_COLUMNS)), mem.copy())


@njit(cache=True)
def _put_inbox(words, block, columns, i, keep) -> None:
    """Robot ``i``'s messages where ``keep (M,)``, in order, into the words: ``block (N, M, W)``
    int64 holds every column's values side by side (floats as their bits); ``columns (C, 3)``
    says for each column where its values go, its first word in ``block`` and its width."""
    for c in range(columns.shape[0]):
        at, first, width = columns[c, 0], columns[c, 1], columns[c, 2]
        for j in range(keep.size):
            if keep[j]:
                for w in range(first, first + width):
                    words[at] = block[i, j, w]
                    at += 1


@njit(cache=True)
def _put_observed(words, extra, fields, i) -> None:
    """Robot ``i``'s observations into the words: ``extra (N, W)`` int64 holds every robot's
    values side by side (floats as their bits), ``fields (F, 5)`` says for each observation sent
    where its values go, where its length goes, its first column in ``extra``, its width and its
    length (an array's size, 1 for a number)."""
    for f in range(fields.shape[0]):
        at, first, width = fields[f, 0], fields[f, 2], fields[f, 3]
        words[fields[f, 1]] = fields[f, 4]
        for w in range(width):
            words[at + w] = extra[i, first + w]


@njit(cache=True)
def write_senses(buffers, words, io, tick, rows, seen) -> int:
    """The ``robot_sense`` messages of ``tick`` for the robots ``rows`` ``(R,)``, one after the
    other into ``buffers = (out, ends)``: ``out`` uint8, large enough (:meth:`SenseWire.write`),
    each message ending at ``ends[j]``; returns the bytes written. ``seen = (state, forward,
    kind, block, columns, extra, fields)``: ``state (N,)``, ``forward (N,)`` m, the inbox
    (its kinds ``(N, M)`` and every column as words, :func:`_put_inbox`) and the observations
    sent (:func:`_put_observed`) are the world's observation; a robot's message carries its
    inbox's entries that are not NONE, in order, as
    :class:`evomas.world.swarm.swarm_actor.SwarmWorld` sends them."""
    (out, ends), (state, forward, kind, block, columns, extra, fields) = buffers, seen
    pos = 0
    for j in range(rows.size):
        i = rows[j]
        keep = kind[i] != _NONE
        m = np.count_nonzero(keep)
        for at in _WORLD_ROWS:
            words[at] = m
        words[_WORLD_STATE] = state[i]
        words[_WORLD_FORWARD:_WORLD_FORWARD + 1].view(np.float64)[0] = forward[i]
        _put_inbox(words, block, columns, i, keep)
        _put_observed(words, extra, fields, i)
        pos = write(out, pos, io, words, 0, tick)
        ends[j] = pos
    return pos


def _as_words(values: np.ndarray) -> np.ndarray:
    """``values (N, ...)`` as ``(N, W)`` int64 words: a float's bits, an int's value."""
    flat = np.ascontiguousarray(values).reshape(len(values), -1)
    return flat.astype(np.float64).view(np.int64) if flat.dtype.kind == "f" else flat.astype(np.int64)


class SenseWire:
    """The world's fan-out for run ``run``: the sensing's words and fixed bytes, and a buffer
    that grows to the largest tick seen; ``observes``: the observations sent, by name
    (:data:`evomas.agents.swarm.rule.OBSERVATIONS`), each taken from the world's observation
    by its name."""

    def __init__(self, run: str, observes: tuple[str, ...] = ()) -> None:
        self.words, self.io = SENSE_PLAN.build(run)
        self.observes = tuple(observes)
        self.arrays = tuple(OBSERVATIONS[name].field.kind == "array" for name in self.observes)
        for name, (_, length) in _OBSERVED.items():
            if name not in self.observes:
                self.words[length] = -1  # not sent
        self.out, self.ends = np.zeros(0, np.uint8), np.zeros(0, np.int64)
        widths = [int(np.prod(column_spec(carried.field)[1])) for carried in MESSAGE.values()]
        self.columns = np.array([(SENSE_PLAN.at(0, column), first, width) for column, first, width
                                 in zip(INBOX_COLUMNS, np.cumsum([0, *widths]), widths, strict=False)], np.int64)

    def write(self, tick: int, rows: np.ndarray, seen: Any) -> list[bytes]:
        """The payloads of ``tick``'s sensing for the robots ``rows``, from ``seen``: one run's
        observation (:class:`evomas.world.swarm.swarm_world.Observation` without its batch
        axis: ``state (N,)``, ``forward (N,)``, ``inbox (N, M)`` and each observation sent)."""
        inbox = seen.inbox
        extra = [_as_words(getattr(seen, name)) for name in self.observes]
        widths = [block.shape[1] for block in extra]
        firsts = np.cumsum([0, *widths])[:-1]
        fields = np.array([(*_OBSERVED[name], first, width, width if array else 1) for name, first, width, array
                           in zip(self.observes, firsts, widths, self.arrays, strict=True)], np.int64).reshape(-1, 5)
        n_robots, entries = inbox.kind.shape
        words = np.concatenate([_as_words(c).reshape(n_robots, entries, -1) for c in inbox], axis=2)
        need = rows.size * (self.io.size + 128 + 8 * (entries * words.shape[2] + sum(widths)))  # 128: values, headers
        if self.out.size < need or self.ends.size < rows.size:
            self.out, self.ends = np.zeros(need, np.uint8), np.zeros(rows.size, np.int64)
        kind = np.ascontiguousarray(inbox.kind)  # a delayed inbox is a view
        block = np.concatenate(extra, axis=1) if extra else np.zeros((n_robots, 0), np.int64)
        n = write_senses((self.out, self.ends), self.words, self.io, tick, rows,
                         (seen.state, seen.forward, kind, words, self.columns, block, fields))
        data, ends = self.out[:n].tobytes(), self.ends[:rows.size].tolist()
        return [data[a:b] for a, b in zip([0, *ends], ends, strict=False)]
