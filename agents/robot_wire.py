"""The robot's tick on the wire, compiled: its sensing message's bytes in, its action's (and
its telemetry's) bytes out.

The robot actor's fast path (:class:`agents.robot_actor.RobotActor`). Through the codec and the
rule, a robot's tick touches dozens of Python objects, and in a process that shares two cores
with thirty others every one of them is a cache miss (docs/design/codec.md).
:meth:`RobotWire.tick` makes the tick one compiled call that touches a few buffers:

- it reads a ``robot_sense`` message laid out exactly as :func:`bus.codec.encode` writes it,
  with every check of the codec's reference (:mod:`agents.messages`' schema: the version, the
  run, the table codes' ranges, finite floats, the inbox's sizes and equal columns);
- it runs the rule, :func:`agents.robot_rule._step_rows` (its one implementation), on the
  actor's brain in place (the actor owns it);
- it writes the ``robot_act`` message and, when it is due, the ``robot_telemetry`` message,
  byte for byte as :func:`bus.codec.encode` would (through the codec, the telemetry of about one
  tick in nine cost more than the rest of the tick).

The world's side of the same messages, :class:`SenseWire`, writes every robot's sensing of a
tick in one compiled call, byte for byte as :func:`bus.codec.encode` would (through the codec,
the fan-out was a third of the world's event loop at 32 robots, most of it the inbox arrays).

The robot's reader accepts only what the reference accepts. Any other layout (another key order, a float32, an
int where a float is expected), and anything the reference refuses, is not taken: the actor
then hands the message to the codec, which decides, counts and logs as for any message. Tests
hold the two paths to the same verdict and the same outputs.
"""

from __future__ import annotations

import numpy as np

from agents.jit import compiled_entry, njit
from agents.messages import ACT, INBOX_COLUMNS, MAX_INBOX, SENSE, TELEMETRY
from agents.robot_rule import Brain, Messages, RobotParams, _step_rows
from agents.tables import N_WORDS, Event, Kind
from agents.wire import (
    INT64_MAX,
    array_head,
    chunks,
    fixmap,
    match,
    msgpack_of,
    put_bin_header,
    put_bytes,
    put_float,
    put_int,
    put_little_endian,
    read_bin,
    read_float,
    read_floats,
    read_int,
    read_ints,
)
from bus.codec import MAX_BYTES, VERSION, encode

_STATE = SENSE.fields["state"].lo, SENSE.fields["state"].hi
_KIND = SENSE.fields["in_kind"].lo, SENSE.fields["in_kind"].hi
_WORD = SENSE.fields["in_chrom"].lo, SENSE.fields["in_chrom"].hi
# a chromosome field: (N_WORDS,) int64, a bin of known size
_CHROM_BYTES = N_WORDS * 8
# more than a robot_act and a robot_telemetry message: 145 and 152 bytes and their run ids (64 letters at most)
_OUT_BYTES = 1024
_NONE = Kind.NONE.value
_NO_EVENT, _ACCEPTED, _CROSSED = Event.NONE.value, Event.ACCEPTED.value, Event.CROSSED.value
EMPTY_COLUMNS = dict(zip(INBOX_COLUMNS, (a[0] for a in Messages.empty((1, 0))), strict=True))  # no IR message


# One robot's brain (a :class:`Brain` of batch one) lives in one int64 buffer, its twelve arrays
# views of it: numba's dispatcher types each argument of a call, and twelve arrays cost more
# to type than the tick's work.
_CHROM_AT = 2  # ids, seed, then the chromosome's words, the fitness and eight counters
BRAIN_WORDS = _CHROM_AT + N_WORDS + 1 + 8


@njit(cache=True)
def brain_views(mem):
    """The twelve arrays of :class:`Brain` ``(1,)`` (``chrom (1, N_WORDS)``, the seed uint64,
    the fitness float64) as views of the buffer ``mem (BRAIN_WORDS,)`` int64."""
    fit = _CHROM_AT + N_WORDS
    return (mem[0:1], mem[1:2].view(np.uint64), mem[_CHROM_AT:fit].reshape(1, N_WORDS),
            mem[fit:fit + 1].view(np.float64), mem[fit + 1:fit + 2], mem[fit + 2:fit + 3], mem[fit + 3:fit + 4],
            mem[fit + 4:fit + 5], mem[fit + 5:fit + 6], mem[fit + 6:fit + 7], mem[fit + 7:fit + 8],
            mem[fit + 8:fit + 9])


def owned(brain: Brain) -> tuple[np.ndarray, Brain]:
    """A copy of the batch-of-one ``brain`` in a buffer of its own, for :meth:`RobotWire.tick`,
    which changes it in place: (the buffer ``(BRAIN_WORDS,)``, the :class:`Brain` of its views)."""
    mem = np.zeros(BRAIN_WORDS, np.int64)
    views = Brain(*brain_views(mem))
    store(views, brain)
    return mem, views


def store(views: Brain, brain: Brain) -> None:
    """Copy ``brain``'s values into ``views`` (an :func:`owned` brain)."""
    for view, value in zip(views, brain, strict=True):
        view[...] = value


def sense_parts(run: str) -> tuple[bytes, ...]:
    """The fixed bytes of a ``robot_sense`` message of run ``run``, in order, between its values."""
    head = fixmap(5) + msgpack_of("v", VERSION, "run", run, "tick")
    assert tuple(SENSE.fields) == ("state", "forward", "in_kind", "in_src", "in_dst", "in_fitness", "in_chrom")
    return (head, msgpack_of("type", SENSE.type, "body") + fixmap(len(SENSE.fields)) + msgpack_of("state"),
            msgpack_of("forward"), array_head("in_kind", "int64", 1), array_head("in_src", "int64", 1),
            array_head("in_dst", "int64", 1), array_head("in_fitness", "float64", 1),
            array_head("in_chrom", "int64", 2))


def sense_chunks(run: str) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sense_parts` as :func:`agents.wire.chunks`."""
    return chunks(*sense_parts(run))


def _chrom_head(key: str) -> bytes:
    """A chromosome field's key and everything before its bytes: ``(N_WORDS,)`` int64, a bin."""
    return array_head(key, "int64", 1) + msgpack_of(N_WORDS) + bytes([0xc4, _CHROM_BYTES])


def act_parts(run: str) -> tuple[bytes, ...]:
    """The fixed bytes of a ``robot_act`` message of run ``run``, in order, between its values."""
    head = fixmap(5) + msgpack_of("v", VERSION, "run", run, "tick")
    assert tuple(ACT.fields) == ("action", "out_kind", "out_dst", "out_fitness", "out_chrom")
    return (head, msgpack_of("type", ACT.type, "body") + fixmap(len(ACT.fields)) + msgpack_of("action"),
            msgpack_of("out_kind"), msgpack_of("out_dst"), msgpack_of("out_fitness"), _chrom_head("out_chrom"))


def telemetry_parts(run: str) -> tuple[bytes, ...]:
    """The fixed bytes of a ``robot_telemetry`` message of run ``run``, in order, between its
    values (in the order :meth:`agents.robot_actor.RobotActor._report` gives them to the codec)."""
    head = fixmap(5) + msgpack_of("v", VERSION, "run", run, "tick")
    assert tuple(TELEMETRY.fields) == ("chrom", "fitness", "crossovers", "mutations", "event", "partner")
    return (head, msgpack_of("type", TELEMETRY.type, "body") + fixmap(len(TELEMETRY.fields)) + _chrom_head("chrom"),
            msgpack_of("fitness"), msgpack_of("crossovers"), msgpack_of("mutations"), msgpack_of("event"),
            msgpack_of("partner"))


# Where each message's parts begin among the robot's fixed bytes (:meth:`RobotWire.__init__`).
_ACT_PART = len(sense_parts(""))
_TELEMETRY_PART = _ACT_PART + len(act_parts(""))


@njit(cache=True)
def _read_column(buf, pos, data, ends, i, width) -> tuple[int, int]:
    """(rows, position of the data) of an int64 or float64 array field ``(rows,)``
    (``width`` 0) or ``(rows, width)``, rows at most ``MAX_INBOX``; else (0, -1)."""
    rows, pos = read_int(buf, match(buf, pos, data, ends, i))
    if pos < 0 or not 0 <= rows <= MAX_INBOX:
        return 0, -1
    if width:
        cols, pos = read_int(buf, pos)
        if pos < 0 or cols != width:
            return 0, -1
    return rows, read_bin(buf, pos, rows * max(width, 1) * 8)


@njit(cache=True)
def _read_sense(buf, data, ends):
    """(tick, state, forward, the inbox's five columns ``(1, M)``, ok) of a ``robot_sense``
    message (its parts first among ``data, ends``)."""
    tick, pos = read_int(buf, match(buf, 0, data, ends, 0))
    state, pos = read_int(buf, match(buf, pos, data, ends, 1))
    forward, pos = read_float(buf, match(buf, pos, data, ends, 2))
    m, pos = _read_column(buf, pos, data, ends, 3, 0)
    kind, src, dst = np.zeros((1, m), np.int64), np.zeros((1, m), np.int64), np.zeros((1, m), np.int64)
    fitness, chrom = np.zeros((1, m)), np.zeros((1, m, N_WORDS), np.int64)
    ok = pos >= 0 and _STATE[0] <= state <= _STATE[1] and read_ints(buf, pos, kind, _KIND[0], _KIND[1])
    for part, column in ((4, src), (5, dst)):
        rows, pos = _read_column(buf, pos + 8 * m if ok else -1, data, ends, part, 0)
        ok = pos >= 0 and rows == m and read_ints(buf, pos, column, -INT64_MAX - 1, INT64_MAX)
    rows, pos = _read_column(buf, pos + 8 * m if ok else -1, data, ends, 6, 0)
    ok = pos >= 0 and rows == m and read_floats(buf, pos, fitness)
    rows, pos = _read_column(buf, pos + 8 * m if ok else -1, data, ends, 7, N_WORDS)
    ok = pos >= 0 and rows == m and read_ints(buf, pos, chrom, _WORD[0], _WORD[1])
    ok = ok and pos + 8 * m * N_WORDS == len(buf)
    return tick, state, forward, kind, src, dst, fitness, chrom, ok


@njit(cache=True)
def _put_chrom(out, pos, chrom) -> int:
    for w in range(N_WORDS):
        pos = put_little_endian(out, pos, chrom[w])
    return pos


@njit(cache=True)
def _put_act(out, data, ends, tick, action, kind, dst, fitness, chrom) -> int:
    """The ``robot_act`` message at the start of ``out``; returns its length."""
    a = _ACT_PART
    pos = put_int(out, put_bytes(out, 0, data, ends, a), tick)
    pos = put_int(out, put_bytes(out, pos, data, ends, a + 1), action)
    pos = put_int(out, put_bytes(out, pos, data, ends, a + 2), kind)
    pos = put_int(out, put_bytes(out, pos, data, ends, a + 3), dst)
    pos = put_float(out, put_bytes(out, pos, data, ends, a + 4), fitness)
    return _put_chrom(out, put_bytes(out, pos, data, ends, a + 5), chrom)


@njit(cache=True)
def _put_telemetry(out, pos, data, ends, tick, chrom, fitness, crossovers, mutations, event, partner) -> int:
    """The ``robot_telemetry`` message into ``out`` at ``pos``; returns the position after it."""
    t = _TELEMETRY_PART
    pos = put_int(out, put_bytes(out, pos, data, ends, t), tick)
    pos = _put_chrom(out, put_bytes(out, pos, data, ends, t + 1), chrom)
    pos = put_float(out, put_bytes(out, pos, data, ends, t + 2), fitness)
    pos = put_int(out, put_bytes(out, pos, data, ends, t + 3), crossovers)
    pos = put_int(out, put_bytes(out, pos, data, ends, t + 4), mutations)
    pos = put_int(out, put_bytes(out, pos, data, ends, t + 5), event)
    return put_int(out, put_bytes(out, pos, data, ends, t + 6), partner)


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


# A robot's wire constants, one int64 array: the rule's ints, its floats' bits, the fixed bytes' ends.
_INTS, _FLOATS = 6, 3


@njit(cache=True)
def _wire_views(consts, io):
    """(the ints: refractory, mutation period, evaluation, handshake timeout, copy, telemetry
    period; the floats: p_min, k, r_max; the fixed bytes ``data, ends``; the output buffer) of a
    :class:`RobotWire`'s ``consts`` int64 and ``io`` uint8 (the fixed bytes, then the output)."""
    ends = consts[_INTS + _FLOATS:]
    return consts[:_INTS], consts[_INTS:_INTS + _FLOATS].view(np.float64), io, ends, io[ends[-1]:]


@njit(cache=True)
def robot_tick(buf, mem, consts, io) -> tuple[int, int]:
    """One robot's tick: the ``robot_sense`` message ``buf`` (bytes) read, the rule applied to
    the brain ``mem`` (:func:`owned`: in place), its ``robot_act`` message written at the start of
    the output buffer and, when due (:func:`telemetry_due`), its ``robot_telemetry`` message
    after it, with the constants ``consts, io`` (:func:`_wire_views`). Four arguments: numba's
    dispatcher types each, which costs most in a process woken from idle
    (:meth:`RobotWire.tick` calls the compiled code without the dispatcher, but still unboxes
    each).
    Returns (the act's length, or -1 if the message was not taken and the brain is untouched;
    the telemetry's length, 0 if none is due)."""
    ints, floats, data, ends, out = _wire_views(consts, io)
    tick, state, forward, in_kind, in_src, in_dst, in_fitness, in_chrom, ok = _read_sense(buf, data, ends)
    if not ok:
        return -1, 0
    ids, seed, chrom, fitness, steps, since, since_cross, since_mutation, partner, timer, crossovers, mutations = \
        brain_views(mem)
    was_waiting_on = partner[0]
    action, box, event = _step_rows(ids, seed, chrom, fitness, steps, since, since_cross, since_mutation, partner,
                                    timer, crossovers, mutations, np.full(1, state), np.full(1, forward), in_kind,
                                    in_src, in_dst, in_fitness, in_chrom, np.full(1, tick), np.ones(1, np.bool_),
                                    ints[0], ints[1], ints[2], floats[0], floats[1], floats[2], ints[3], ints[4] != 0)
    n = _put_act(out, data, ends, tick, action[0], box[0][0], box[2][0], box[3][0], box[4][0])
    if not telemetry_due(event[0], was_waiting_on, partner[0], tick, ints[5]):
        return n, 0
    told = telemetry_partner(event[0], box[2][0], was_waiting_on, partner[0])
    return n, _put_telemetry(out, n, data, ends, tick, chrom[0], fitness[0], crossovers[0], mutations[0], event[0],
                             told) - n


class RobotWire:
    """A robot's fast path for run ``run``: the messages' fixed bytes and an output buffer."""

    def __init__(self, run: str, params: RobotParams, telemetry_every: int) -> None:
        data, ends = chunks(*sense_parts(run), *act_parts(run), *telemetry_parts(run))
        refractory, period, evaluation, p_min, k, r_max, timeout, copy = params.core()
        ints = np.array([refractory, period, evaluation, timeout, copy, telemetry_every], np.int64)
        self.consts = np.concatenate([ints, np.array([p_min, k, r_max]).view(np.int64), ends])
        self.io = np.concatenate([data, np.zeros(_OUT_BYTES, np.uint8)])
        self.out = self.io[data.size:]
        self.run = run
        self._tick = compiled_entry(robot_tick, b"", np.zeros(BRAIN_WORDS, np.int64), self.consts, self.io)

    def tick(self, payload: bytes, mem: np.ndarray) -> tuple[bytes, bytes] | None:
        """(the ``robot_act`` payload, the ``robot_telemetry`` payload or ``b""`` if none is
        due) of the sensing ``payload``, the rule applied to the brain ``mem`` (:func:`owned`) in
        place; None, with the brain untouched, if the message is not one this path takes."""
        if len(payload) > MAX_BYTES:
            return None
        n, told = self._tick(bytes(payload), mem, self.consts, self.io)  # of the types it was compiled for
        if n < 0:
            return None
        return self.out[:n].tobytes(), self.out[n:n + told].tobytes() if told else b""

    def warm(self, mem: np.ndarray) -> None:
        """Load the compiled code: one tick of an empty sensing on a copy of the brain ``mem``."""
        self.tick(encode(self.run, 0, SENSE.type, state=0, forward=0.0, **EMPTY_COLUMNS), mem.copy())


@njit(cache=True)
def _put_entries(out, pos, data, ends, part, values, i, keep, m, width, dims) -> int:
    """Array field ``part`` (its fixed bytes ``data, ends``) of row ``i`` of ``values (N, M *
    width)`` int64 (each entry ``width`` words), the entries where ``keep (M,)``, ``m`` of
    them: its shape (``(m,)`` if ``dims`` is 1, else ``(m, width)``), then its bytes."""
    pos = put_int(out, put_bytes(out, pos, data, ends, part), m)
    if dims == 2:
        pos = put_int(out, pos, width)
    pos = put_bin_header(out, pos, m * width * 8)
    for j in range(keep.size):
        if keep[j]:
            for w in range(j * width, (j + 1) * width):
                pos = put_little_endian(out, pos, values[i, w])
    return pos


@njit(cache=True)
def write_senses(out, ends, data, data_ends, tick, rows, state, forward, kind, src, dst, fitness_bits, words) -> int:
    """The ``robot_sense`` messages of ``tick`` for the robots ``rows`` ``(R,)``, one after the
    other into ``out`` (uint8, large enough: :meth:`SenseWire.write`), each ending at
    ``ends[j]``; returns the bytes written. ``state (N,)``, ``forward (N,)`` m and the inbox's
    columns ``(N, M)`` int64 (the fitness as its float64's bits, the chromosomes ``(N, M *
    N_WORDS)``) are the world's observation; a robot's message carries its inbox's entries that
    are not NONE, in order, as :class:`world.swarm_actor.SwarmWorld` sends them."""
    pos = 0
    for j in range(rows.size):
        i = rows[j]
        keep = kind[i] != _NONE
        m = np.count_nonzero(keep)
        pos = put_int(out, put_bytes(out, pos, data, data_ends, 0), tick)
        pos = put_int(out, put_bytes(out, pos, data, data_ends, 1), state[i])
        pos = put_float(out, put_bytes(out, pos, data, data_ends, 2), forward[i])
        for part, column in ((3, kind), (4, src), (5, dst), (6, fitness_bits)):
            pos = _put_entries(out, pos, data, data_ends, part, column, i, keep, m, 1, 1)
        pos = _put_entries(out, pos, data, data_ends, 7, words, i, keep, m, N_WORDS, 2)
        ends[j] = pos
    return pos


class SenseWire:
    """The world's fan-out for run ``run``: the sensing's fixed bytes and a buffer that grows
    to the largest tick seen."""

    def __init__(self, run: str) -> None:
        self.sense = sense_chunks(run)
        self.out, self.ends = np.zeros(0, np.uint8), np.zeros(0, np.int64)

    def write(self, tick: int, rows: np.ndarray, state: np.ndarray, forward: np.ndarray,
              inbox: Messages) -> list[bytes]:
        """The payloads of ``tick``'s sensing for the robots ``rows`` (see :func:`write_senses`)."""
        entries = inbox.kind.shape[1]
        need = rows.size * (int(self.sense[1][-1]) + 128 + entries * 8 * (4 + N_WORDS))  # 128: values and headers
        if self.out.size < need or self.ends.size < rows.size:
            self.out, self.ends = np.zeros(need, np.uint8), np.zeros(rows.size, np.int64)
        kind, src, dst, fitness, chrom = (np.ascontiguousarray(c) for c in inbox)  # a delayed inbox is a view
        n = write_senses(self.out, self.ends, *self.sense, tick, rows, state, forward, kind, src, dst,
                         fitness.view(np.int64), chrom.reshape(len(kind), kind.shape[1] * N_WORDS))
        data, ends = self.out[:n].tobytes(), self.ends[:rows.size].tolist()
        return [data[a:b] for a, b in zip([0, *ends], ends, strict=False)]

