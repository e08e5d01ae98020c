"""The robot's tick on the wire, compiled: its sensing message's bytes in, its action's bytes out.

The robot actor's fast path (:class:`agents.robot_actor.RobotActor`). With 32 robots on two
cores, each robot's tick cost about 0.2 ms of CPU more than the same path with no rule and no
codec, for about 40 us of Python that costs that much only when it runs alone: in a process
that shares the cores with 34 others, every object the tick touches is a cache miss
(docs/decisions.md, "The robot's tick in one compiled call"). :meth:`RobotWire.tick` makes the
tick one compiled call that touches a few buffers:

- it reads a ``robot_sense`` message laid out exactly as :func:`bus.codec.encode` writes it,
  with every check of the codec's reference (:mod:`agents.messages`' schema: the version, the
  run, the table codes' ranges, finite floats, the inbox's sizes and equal columns);
- it runs the rule, :func:`agents.robot_rule._step_rows` (its one implementation), on the
  actor's brain in place (the actor owns it);
- it writes the ``robot_act`` message, byte for byte as :func:`bus.codec.encode` would.

It accepts only what the reference accepts. Any other layout (another key order, a float32, an
int where a float is expected), and anything the reference refuses, is not taken: the actor
then hands the message to the codec, which decides, counts and logs as for any message. Tests
hold the two paths to the same verdict and the same outputs.
"""

from __future__ import annotations

import msgspec
import numpy as np

from agents.jit import njit
from agents.messages import ACT, INBOX_COLUMNS, MAX_INBOX, SENSE
from agents.robot_rule import Brain, Messages, RobotParams, _step_rows
from agents.tables import N_WORDS
from bus.codec import MAX_BYTES, VERSION, encode

_STATE = SENSE.fields["state"].lo, SENSE.fields["state"].hi
_KIND = SENSE.fields["in_kind"].lo, SENSE.fields["in_kind"].hi
_WORD = SENSE.fields["in_chrom"].lo, SENSE.fields["in_chrom"].hi
_INT64_MAX = (1 << 63) - 1
# the act's out_chrom: (N_WORDS,) int64, a bin of known size
_CHROM_BYTES = N_WORDS * 8
_ACT_BYTES = 512  # more than any robot_act message: 145 bytes and its run id (64 letters at most)
EMPTY_COLUMNS = dict(zip(INBOX_COLUMNS, (a[0] for a in Messages.empty((1, 0))), strict=True))  # no IR message


def owned(brain: Brain) -> Brain:
    """A copy of ``brain`` whose arrays share nothing (:func:`agents.robot_rule.new_brains`
    shares its zeros), for :meth:`RobotWire.tick`, which changes them in place."""
    return Brain(*(a.copy() for a in brain))


def _msgpack(*values) -> bytes:
    return b"".join(msgspec.msgpack.encode(v) for v in values)


def _map(n: int) -> bytes:
    """A msgpack fixmap header of ``n`` entries."""
    return bytes([0x80 | n])


def _array(key: str, dtype: str, dims: int) -> bytes:
    """An array field's key and the start of its ``[dtype, shape, bytes]``, up to its dims."""
    return _msgpack(key) + bytes([0x93]) + _msgpack(dtype) + bytes([0x90 | dims])


def _chunks(*parts: bytes) -> tuple[np.ndarray, np.ndarray]:
    """The parts end to end ``(bytes,)`` uint8 and where each ends ``(parts,)``: two arrays,
    because numba's dispatcher types a tuple of arrays several times slower than an array."""
    return np.frombuffer(b"".join(parts), np.uint8), np.cumsum([len(p) for p in parts])


def sense_chunks(run: str) -> tuple[np.ndarray, np.ndarray]:
    """The fixed bytes of a ``robot_sense`` message of run ``run``, in order, between its values."""
    head = _map(5) + _msgpack("v", VERSION, "run", run, "tick")
    assert tuple(SENSE.fields) == ("state", "forward", "in_kind", "in_src", "in_dst", "in_fitness", "in_chrom")
    return _chunks(head, _msgpack("type", SENSE.type, "body") + _map(len(SENSE.fields)) + _msgpack("state"),
                   _msgpack("forward"), _array("in_kind", "int64", 1), _array("in_src", "int64", 1),
                   _array("in_dst", "int64", 1), _array("in_fitness", "float64", 1), _array("in_chrom", "int64", 2))


def act_chunks(run: str) -> tuple[np.ndarray, np.ndarray]:
    """The fixed bytes of a ``robot_act`` message of run ``run``, in order, between its values."""
    head = _map(5) + _msgpack("v", VERSION, "run", run, "tick")
    assert tuple(ACT.fields) == ("action", "out_kind", "out_dst", "out_fitness", "out_chrom")
    chrom = _array("out_chrom", "int64", 1) + _msgpack(N_WORDS) + bytes([0xc4, _CHROM_BYTES])
    return _chunks(head, _msgpack("type", ACT.type, "body") + _map(len(ACT.fields)) + _msgpack("action"),
                   _msgpack("out_kind"), _msgpack("out_dst"), _msgpack("out_fitness"), chrom)


# ---- reading: each returns the position after what it read, or -1 -------------------------
@njit(cache=True)
def _match(buf, pos, data, ends, i) -> int:
    """Past part ``i`` of the fixed bytes ``data, ends`` (:func:`_chunks`) if ``buf`` holds it
    at ``pos``."""
    start = ends[i - 1] if i else 0
    n = ends[i] - start
    if pos < 0 or pos + n > buf.size:
        return -1
    for j in range(n):
        if buf[pos + j] != data[start + j]:
            return -1
    return pos + n


@njit(cache=True)
def _big_endian(buf, pos, n) -> np.uint64:
    v = np.uint64(0)
    for i in range(n):
        v = (v << np.uint64(8)) | np.uint64(buf[pos + i])
    return v


@njit(cache=True)
def _little_endian(buf, pos) -> np.uint64:
    v = np.uint64(0)
    for i in range(7, -1, -1):
        v = (v << np.uint64(8)) | np.uint64(buf[pos + i])
    return v


@njit(cache=True)
def _signed(v, n) -> int:
    """The two's-complement value of the ``n``-byte unsigned ``v``."""
    bits = np.uint64(8 * n)
    if n < 8 and v >> (bits - np.uint64(1)):
        return np.int64(v) - (np.int64(1) << np.int64(bits))
    return np.int64(v)


@njit(cache=True)
def _read_int(buf, pos) -> tuple[int, int]:
    """(value, position after it) of a msgpack int that fits int64, else (0, -1)."""
    if pos < 0 or pos >= buf.size:
        return 0, -1
    b = buf[pos]
    if b <= 0x7f:
        return np.int64(b), pos + 1
    if b >= 0xe0:
        return np.int64(b) - 256, pos + 1
    if 0xcc <= b <= 0xd3:
        n = 1 << ((b - 0xcc) % 4)
        if pos + 1 + n > buf.size:
            return 0, -1
        v = _big_endian(buf, pos + 1, n)
        if b <= 0xcf:  # unsigned
            if v > np.uint64(_INT64_MAX):
                return 0, -1
            return np.int64(v), pos + 1 + n
        return _signed(v, n), pos + 1 + n
    return 0, -1


@njit(cache=True)
def _as_float(bits) -> float:
    return np.array([bits], np.uint64).view(np.float64)[0]


@njit(cache=True)
def _read_float(buf, pos) -> tuple[float, int]:
    """(value, position after it) of a finite msgpack float64, else (0, -1)."""
    if pos < 0 or pos + 9 > buf.size or buf[pos] != 0xcb:
        return 0.0, -1
    x = _as_float(_big_endian(buf, pos + 1, 8))
    return (x, pos + 9) if np.isfinite(x) else (0.0, -1)


@njit(cache=True)
def _read_bin(buf, pos, size) -> int:
    """Position of the data of a msgpack bin of ``size`` bytes, else -1."""
    if pos < 0 or pos >= buf.size:
        return -1
    b = buf[pos]
    if not 0xc4 <= b <= 0xc6:
        return -1
    n = 1 << (b - 0xc4)
    if pos + 1 + n > buf.size or _big_endian(buf, pos + 1, n) != np.uint64(size):
        return -1
    return pos + 1 + n if pos + 1 + n + size <= buf.size else -1


@njit(cache=True)
def _read_column(buf, pos, data, ends, i, width) -> tuple[int, int]:
    """(rows, position of the data) of an int64 or float64 array field ``(rows,)``
    (``width`` 0) or ``(rows, width)``, rows at most ``MAX_INBOX``; else (0, -1)."""
    rows, pos = _read_int(buf, _match(buf, pos, data, ends, i))
    if pos < 0 or not 0 <= rows <= MAX_INBOX:
        return 0, -1
    if width:
        cols, pos = _read_int(buf, pos)
        if pos < 0 or cols != width:
            return 0, -1
    return rows, _read_bin(buf, pos, rows * max(width, 1) * 8)


@njit(cache=True)
def _ints(buf, pos, out, lo, hi) -> bool:
    """Fill ``out`` with int64 read at ``pos``; False if one lies outside ``lo..hi``."""
    flat = out.reshape(-1)
    for i in range(flat.size):
        v = np.int64(_little_endian(buf, pos + 8 * i))
        if v < lo or v > hi:
            return False
        flat[i] = v
    return True


@njit(cache=True)
def _floats(buf, pos, out) -> bool:
    """Fill ``out`` with float64 read at ``pos``; False if one is not finite."""
    flat = out.reshape(-1)
    for i in range(flat.size):
        flat[i] = _as_float(_little_endian(buf, pos + 8 * i))
        if not np.isfinite(flat[i]):
            return False
    return True


@njit(cache=True)
def _read_sense(buf, data, ends):
    """(tick, state, forward, the inbox's five columns ``(1, M)``, ok) of a ``robot_sense`` message."""
    tick, pos = _read_int(buf, _match(buf, 0, data, ends, 0))
    state, pos = _read_int(buf, _match(buf, pos, data, ends, 1))
    forward, pos = _read_float(buf, _match(buf, pos, data, ends, 2))
    m, pos = _read_column(buf, pos, data, ends, 3, 0)
    kind, src, dst = np.zeros((1, m), np.int64), np.zeros((1, m), np.int64), np.zeros((1, m), np.int64)
    fitness, chrom = np.zeros((1, m)), np.zeros((1, m, N_WORDS), np.int64)
    ok = pos >= 0 and _STATE[0] <= state <= _STATE[1] and _ints(buf, pos, kind, _KIND[0], _KIND[1])
    for part, column in ((4, src), (5, dst)):
        rows, pos = _read_column(buf, pos + 8 * m if ok else -1, data, ends, part, 0)
        ok = pos >= 0 and rows == m and _ints(buf, pos, column, -_INT64_MAX - 1, _INT64_MAX)
    rows, pos = _read_column(buf, pos + 8 * m if ok else -1, data, ends, 6, 0)
    ok = pos >= 0 and rows == m and _floats(buf, pos, fitness)
    rows, pos = _read_column(buf, pos + 8 * m if ok else -1, data, ends, 7, N_WORDS)
    ok = pos >= 0 and rows == m and _ints(buf, pos, chrom, _WORD[0], _WORD[1])
    ok = ok and pos + 8 * m * N_WORDS == buf.size
    return tick, state, forward, kind, src, dst, fitness, chrom, ok


# ---- writing: each returns the position after what it wrote ---------------------------------
@njit(cache=True)
def _put_bytes(out, pos, data, ends, i) -> int:
    """Part ``i`` of the fixed bytes ``data, ends`` written at ``pos``."""
    start = ends[i - 1] if i else 0
    n = ends[i] - start
    out[pos:pos + n] = data[start:start + n]
    return pos + n


@njit(cache=True)
def _put_big_endian(out, pos, v, n) -> int:
    for i in range(n):
        out[pos + n - 1 - i] = np.uint8((v >> np.uint64(8 * i)) & np.uint64(0xff))
    return pos + n


@njit(cache=True)
def _put_int(out, pos, v) -> int:
    """``v`` in msgpack's shortest int form, as msgspec writes it."""
    if 0 <= v <= 0x7f or -32 <= v < 0:
        out[pos] = np.uint8(v & 0xff)
        return pos + 1
    if v > 0:
        n, code = (1, 0xcc) if v <= 0xff else (2, 0xcd) if v <= 0xffff else (4, 0xce) if v <= 0xffffffff else (8, 0xcf)
    else:
        n, code = (1, 0xd0) if v >= -0x80 else (2, 0xd1) if v >= -0x8000 else (4, 0xd2) if v >= -0x80000000 \
            else (8, 0xd3)
    out[pos] = code
    return _put_big_endian(out, pos + 1, np.uint64(v & ((1 << (8 * n)) - 1)) if n < 8 else np.uint64(v), n)


@njit(cache=True)
def _put_act(out, data, ends, tick, action, kind, dst, fitness, chrom) -> int:
    """The ``robot_act`` message into ``out``; returns its length."""
    pos = _put_int(out, _put_bytes(out, 0, data, ends, 0), tick)
    pos = _put_int(out, _put_bytes(out, pos, data, ends, 1), action)
    pos = _put_int(out, _put_bytes(out, pos, data, ends, 2), kind)
    pos = _put_int(out, _put_bytes(out, pos, data, ends, 3), dst)
    pos = _put_bytes(out, pos, data, ends, 4)
    out[pos] = 0xcb
    pos = _put_big_endian(out, pos + 1, np.array([fitness]).view(np.uint64)[0], 8)
    pos = _put_bytes(out, pos, data, ends, 5)
    out[pos:pos + _CHROM_BYTES] = chrom.view(np.uint8)
    return pos + _CHROM_BYTES


@njit(cache=True)
def robot_tick(buf, sense, sense_ends, act, act_ends, out, ids, seed, chrom, fitness, steps, since, since_cross,
               since_mutation, partner, timer, crossovers, mutations, refractory, period, evaluation, p_min, k, r_max,
               timeout, copy):
    """One robot's tick: the ``robot_sense`` message ``buf`` (uint8) read with the fixed bytes
    ``sense, sense_ends`` (:func:`sense_chunks`), the rule on the brain's twelve arrays ``(1,)``
    (in place) with the settings :meth:`RobotParams.core`, the ``robot_act`` message written
    into ``out`` with ``act, act_ends`` (:func:`act_chunks`). Returns (its length, or -1 if the
    message was not taken and the brain is untouched; the tick; the event; the outbox's
    ``dst``)."""
    tick, state, forward, in_kind, in_src, in_dst, in_fitness, in_chrom, ok = _read_sense(buf, sense, sense_ends)
    if not ok:
        return -1, 0, 0, 0
    action, box, event = _step_rows(ids, seed, chrom, fitness, steps, since, since_cross, since_mutation, partner,
                                    timer, crossovers, mutations, np.full(1, state), np.full(1, forward), in_kind,
                                    in_src, in_dst, in_fitness, in_chrom, np.full(1, tick), np.ones(1, np.bool_),
                                    refractory, period, evaluation, p_min, k, r_max, timeout, copy)
    n = _put_act(out, act, act_ends, tick, action[0], box[0][0], box[2][0], box[3][0], box[4][0])
    return n, tick, event[0], box[2][0]


class RobotWire:
    """A robot's fast path for run ``run``: the messages' fixed bytes and an output buffer."""

    def __init__(self, run: str, params: RobotParams) -> None:
        self.sense, self.act = sense_chunks(run), act_chunks(run)
        self.core = params.core()
        self.run, self.out = run, np.zeros(_ACT_BYTES, np.uint8)

    def tick(self, payload: bytes, brain: Brain) -> tuple[bytes, int, int, int] | None:
        """(the ``robot_act`` payload, the tick, the event, the outbox's ``dst``) of the sensing
        ``payload``, the rule applied to ``brain``'s arrays (a batch of one) in place; None,
        with ``brain`` untouched, if the message is not one this path takes."""
        if len(payload) > MAX_BYTES:
            return None
        n, tick, event, dst = robot_tick(np.frombuffer(payload, np.uint8), *self.sense, *self.act, self.out,
                                         *brain, *self.core)
        return None if n < 0 else (self.out[:n].tobytes(), tick, event, dst)

    def warm(self, brain: Brain) -> None:
        """Load the compiled code: one tick of an empty sensing on a copy of ``brain``."""
        self.tick(encode(self.run, 0, SENSE.type, state=0, forward=0.0, **EMPTY_COLUMNS), owned(brain))

