"""The generic compiled reader and writer of messages laid out by a :class:`evomas.bus.layout.Plan`.

:func:`read` checks a message against its layout, with every check of the codec's reference
(version, run, type, field order, kinds, bounds, shapes, finite floats, equal columns), and puts
its values and lengths in the plan's words; :func:`write` writes a message from them, byte for
byte as :func:`evomas.bus.codec.encode` would (ints in msgspec's shortest form). A message in any other
layout is refused: the caller hands it to the codec, which decides and counts (tests hold the two
to the same verdict and the same bytes: ``tests/agents/test_wire.py``).

The primitives below return the position after what they read or wrote, a reader -1 if the
bytes are not what it reads (and -1 given -1: a chain of reads fails once, at its end). A
reader's ``buf`` is a uint8 array or a ``bytes``: numba reads a message's ``bytes`` in place,
where ``np.frombuffer`` costs more than the robot's whole rule in a process woken from idle.
"""

from __future__ import annotations

import numpy as np

from evomas.agents.jit import njit
from evomas.bus.checks import INT64
from evomas.bus.layout import (
    ARRAY,
    AT,
    BOOL,
    COLUMN,
    DESC,
    DIMS,
    FLOAT,
    FLOATS,
    HI,
    KIND,
    LO,
    MOST,
    REQUIRED,
    ROW,
    STR,
    VARIES,
    WIDTH,
)

INT64_MAX = INT64[1]


# ---- reading --------------------------------------------------------------------------------
@njit(cache=True)
def match(buf, pos, data, ends, i) -> int:
    """Past part ``i`` of the fixed bytes ``data, ends`` (:func:`chunks`) if ``buf`` holds it
    at ``pos``."""
    start = ends[i - 1] if i else 0
    n = ends[i] - start
    if pos < 0 or pos + n > len(buf):
        return -1
    for j in range(n):
        if buf[pos + j] != data[start + j]:
            return -1
    return pos + n


@njit(cache=True)
def big_endian(buf, pos, n) -> np.uint64:
    v = np.uint64(0)
    for i in range(n):
        v = (v << np.uint64(8)) | np.uint64(buf[pos + i])
    return v


@njit(cache=True)
def little_endian(buf, pos) -> np.uint64:
    v = np.uint64(0)
    for i in range(7, -1, -1):
        v = (v << np.uint64(8)) | np.uint64(buf[pos + i])
    return v


@njit(cache=True)
def signed(v, n) -> int:
    """The two's-complement value of the ``n``-byte unsigned ``v``."""
    bits = np.uint64(8 * n)
    if n < 8 and v >> (bits - np.uint64(1)):
        return np.int64(v) - (np.int64(1) << np.int64(bits))
    return np.int64(v)


@njit(cache=True)
def read_int(buf, pos) -> tuple[int, int]:
    """(value, position after it) of a msgpack int that fits int64 written in its shortest
    form (as :func:`put_int` and msgspec write it), else (0, -1): a longer form is read by the
    codec, so that what a fast path takes it writes back byte for byte."""
    if pos < 0 or pos >= len(buf):
        return 0, -1
    b = buf[pos]
    if b <= 0x7f:
        return np.int64(b), pos + 1
    if b >= 0xe0:
        return np.int64(b) - 256, pos + 1
    if 0xcc <= b <= 0xd3:
        n = 1 << ((b - 0xcc) % 4)
        if pos + 1 + n > len(buf):
            return 0, -1
        v = big_endian(buf, pos + 1, n)
        if b <= 0xcf and v > np.uint64(INT64_MAX):
            return 0, -1
        x = np.int64(v) if b <= 0xcf else signed(v, n)
        return (x, pos + 1 + n) if int_head(x)[0] == b else (0, -1)
    return 0, -1


@njit(cache=True)
def read_bin(buf, pos, size) -> int:
    """Position of the data of a msgpack bin of ``size`` bytes, else -1."""
    if pos < 0 or pos >= len(buf):
        return -1
    b = buf[pos]
    if not 0xc4 <= b <= 0xc6:
        return -1
    n = 1 << (b - 0xc4)
    if pos + 1 + n > len(buf) or big_endian(buf, pos + 1, n) != np.uint64(size):
        return -1
    return pos + 1 + n if pos + 1 + n + size <= len(buf) else -1


# ---- writing --------------------------------------------------------------------------------
@njit(cache=True)
def put_bytes(out, pos, data, ends, i) -> int:
    """Part ``i`` of the fixed bytes ``data, ends`` written at ``pos`` (a slice assignment: as
    fast compiled as a loop, and many times faster interpreted)."""
    start, end = ends[i - 1] if i else 0, ends[i]
    out[pos:pos + end - start] = data[start:end]
    return pos + end - start


@njit(cache=True)
def put_big_endian(out, pos, v, n) -> int:
    for i in range(n):
        out[pos + n - 1 - i] = np.uint8((v >> np.uint64(8 * i)) & np.uint64(0xff))
    return pos + n


@njit(cache=True)
def int_head(v) -> tuple[int, int]:
    """(first byte, bytes after it) of ``v`` in msgpack's shortest int form, as msgspec writes it."""
    if 0 <= v <= 0x7f or -32 <= v < 0:
        return int(v & 0xff), 0
    if v > 0:
        return (0xcc, 1) if v <= 0xff else (0xcd, 2) if v <= 0xffff else (0xce, 4) if v <= 0xffffffff else (0xcf, 8)
    return (0xd0, 1) if v >= -0x80 else (0xd1, 2) if v >= -0x8000 else (0xd2, 4) if v >= -0x80000000 else (0xd3, 8)


@njit(cache=True)
def put_int(out, pos, v) -> int:
    """``v`` in msgpack's shortest int form, as msgspec writes it."""
    code, n = int_head(v)
    out[pos] = np.uint8(code)
    if n == 0:
        return pos + 1
    return put_big_endian(out, pos + 1, np.uint64(v & ((1 << (8 * n)) - 1)) if n < 8 else np.uint64(v), n)


@njit(cache=True)
def put_bin_header(out, pos, n) -> int:
    """The header of a msgpack bin of ``n`` bytes, in msgspec's shortest form."""
    size = 1 if n <= 0xff else 2 if n <= 0xffff else 4
    out[pos] = 0xc4 if size == 1 else 0xc5 if size == 2 else 0xc6
    return put_big_endian(out, pos + 1, np.uint64(n), size)


# ---- messages: reading -------------------------------------------------------------------
@njit(cache=True)
def finite(bits) -> bool:
    """Whether the float64 of ``bits`` (uint64) is finite: its exponent is not all ones."""
    return (bits >> np.uint64(52)) & np.uint64(0x7ff) != np.uint64(0x7ff)


@njit(cache=True)
def _read_words(buf, pos, raw, at, n, floats, lo, hi) -> int:
    """Past ``n`` little-endian 8-byte values read at ``pos`` into ``words[at:at + n]``, finite
    floats or ints inside ``lo..hi``; else -1. Byte by byte: the values are the machine's
    (``ndarray.tobytes``), and only a bounded int needs its value."""
    if pos < 0 or pos + 8 * n > len(buf):
        return -1
    bounded = not floats and (lo > INT64[0] or hi < INT64[1])
    for i in range(n):
        p = pos + 8 * i
        if floats and buf[p + 7] & 0x7f == 0x7f and buf[p + 6] >= 0xf0:  # an exponent of all ones
            return -1
        if bounded and not lo <= np.int64(little_endian(buf, p)) <= hi:
            return -1
    for b in range(8 * n):
        raw[8 * at + b] = buf[pos + b]
    return pos + 8 * n


@njit(cache=True)
def _read_array(buf, pos, words, raw, r) -> tuple[int, int]:
    """(rows, position after it) of array field ``r`` (its table row), its values read; else (0, -1)."""
    rows = 1
    if words[r + VARIES]:
        rows, pos = read_int(buf, pos)
        if pos < 0 or not 0 <= rows <= words[r + MOST]:
            return 0, -1
        if words[r + DIMS] == 2:
            cols, pos = read_int(buf, pos)
            if pos < 0 or cols != words[r + WIDTH]:
                return 0, -1
        pos = read_bin(buf, pos, rows * words[r + WIDTH] * 8)
    pos = _read_words(buf, pos, raw, words[r + AT], rows * words[r + WIDTH], words[r + FLOATS],
                      words[r + LO], words[r + HI])
    return rows, pos


@njit(cache=True)
def _read_string(buf, pos, data, ends, first, n) -> tuple[int, int]:
    """(index, position after it) of the first of the ``n`` strings from part ``first`` that
    ``buf`` holds at ``pos``; else (0, -1)."""
    for i in range(n):
        after = match(buf, pos, data, ends, first + i)
        if after >= 0:
            return i, after
    return 0, -1


@njit(cache=True)
def _read_value(buf, pos, data, words, raw, ends, r, d) -> tuple[int, int]:
    """(length, position after it) of the value of field row ``r`` of message ``d``; else (0, -1)."""
    kind, at = words[r + KIND], words[r + AT]
    if pos < 0 or pos >= len(buf):
        return 0, -1
    if kind == ARRAY:
        return _read_array(buf, pos, words, raw, r)
    if kind == STR:
        return _read_string(buf, pos, data, ends, words[d + 6], len(ends) - words[d + 6])
    if kind == BOOL:
        if buf[pos] != 0xc2 and buf[pos] != 0xc3:
            return 0, -1
        words[at] = buf[pos] == 0xc3
        return 1, pos + 1
    if kind == FLOAT:
        if pos + 9 > len(buf) or buf[pos] != 0xcb:
            return 0, -1
        bits = big_endian(buf, pos + 1, 8)
        words[at] = np.int64(bits)
        return 1, pos + 9 if finite(bits) else -1
    v, pos = read_int(buf, pos)
    words[at] = v
    return 1, pos if words[r + LO] <= v <= words[r + HI] else -1


@njit(cache=True)
def read(buf, data, words, message) -> tuple[int, bool]:
    """(tick, taken) of the message in ``buf`` (bytes or uint8) read as message ``message`` of
    the plan whose ``words`` and fixed bytes ``data`` these are (:meth:`Plan.build`); its
    values and lengths are in the words when taken."""
    d = DESC * message
    first, n, table, lengths = words[d], words[d + 1], words[d + 2], words[d + 4]
    ends, raw = words[words[d + 5]:], words.view(np.uint8)
    tick, pos = read_int(buf, match(buf, 0, data, ends, first))
    pos = match(buf, pos, data, ends, first + 1)
    if pos < 0 or pos >= len(buf) or not 0x80 <= buf[pos] <= 0x8f:
        return tick, False
    count, pos, present, rows = buf[pos] - 0x80, pos + 1, 0, -1
    for f in range(n):
        r = table + ROW * f
        at = match(buf, pos, data, ends, first + 2 + f)
        if at < 0:
            if words[r + REQUIRED]:
                return tick, False
            words[lengths + f] = -1
            continue
        words[lengths + f], pos = _read_value(buf, at, data, words, raw, ends, r, d)
        if pos < 0 or words[r + COLUMN] and rows >= 0 and words[lengths + f] != rows:
            return tick, False
        if words[r + COLUMN]:
            rows = words[lengths + f]
        present += 1
    return tick, present == count and pos == len(buf)


# ---- messages: writing -------------------------------------------------------------------
@njit(cache=True)
def _put_array(out, pos, words, raw, r, rows) -> int:
    """Array field row ``r``'s value of ``rows`` rows: its shape and bin header if its rows
    vary, then its words."""
    n = rows * words[r + WIDTH]
    if words[r + VARIES]:
        pos = put_int(out, pos, rows)
        if words[r + DIMS] == 2:
            pos = put_int(out, pos, words[r + WIDTH])
        pos = put_bin_header(out, pos, 8 * n)
    at = 8 * words[r + AT]
    out[pos:pos + 8 * n] = raw[at:at + 8 * n]
    return pos + 8 * n


@njit(cache=True)
def _put_value(out, pos, data, words, raw, ends, field) -> int:
    """Field ``field = (r, d, length)`` (its row in the table, its message's descriptor, its
    length) written at ``pos``; returns the position after it."""
    r, d, length = field
    kind, at = words[r + KIND], words[r + AT]
    if kind == ARRAY:
        return _put_array(out, pos, words, raw, r, length)
    if kind == STR:
        return put_bytes(out, pos, data, ends, words[d + 6] + length)
    if kind == BOOL:
        out[pos] = 0xc3 if words[at] else 0xc2
        return pos + 1
    if kind == FLOAT:  # a float64, big-endian: the machine's bytes reversed
        out[pos] = 0xcb
        out[pos + 1:pos + 9] = raw[8 * at:8 * at + 8][::-1]
        return pos + 9
    return put_int(out, pos, words[at])


@njit(cache=True)
def write(out, pos, data, words, message, tick) -> int:
    """Message ``message`` of tick ``tick`` written into ``out`` at ``pos`` from its values and
    lengths in ``words`` (large enough: :meth:`Plan.most_bytes`); returns the position after it."""
    d = DESC * message
    first, n, table, lengths = words[d], words[d + 1], words[d + 2], words[d + 4]
    ends, raw = words[words[d + 5]:], words.view(np.uint8)
    pos = put_int(out, put_bytes(out, pos, data, ends, first), tick)
    pos = put_bytes(out, pos, data, ends, first + 1)
    count = 0
    for f in range(n):
        count += words[lengths + f] >= 0
    out[pos] = 0x80 | count
    pos += 1
    for f in range(n):
        if words[lengths + f] >= 0:
            pos = put_bytes(out, pos, data, ends, first + 2 + f)
            pos = _put_value(out, pos, data, words, raw, ends, (table + ROW * f, d, words[lengths + f]))
    return pos
