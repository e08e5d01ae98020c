"""msgpack's primitives, compiled: the pieces of the messages' fast paths (:mod:`agents.robot_wire`).

A message's fixed bytes (its keys, its run, its type, everything but the values) are built once
in Python (:func:`chunks`); the compiled readers check a buffer against them and read the values
between, the compiled writers write the values between them. Each reader returns the position
after what it read, or -1 (a reader given -1 returns -1: a chain of reads fails once, at its
end); each writer returns the position after what it wrote. A reader's ``buf`` is a uint8
array or a ``bytes`` (numba reads a message's ``bytes`` in place: ``np.frombuffer`` costs more
than the robot's whole rule in a process woken from idle). Ints and floats
are written in the shortest form msgspec writes (:func:`bus.codec.encode`'s encoder), so that a
fast path's bytes equal the codec's (tests hold them to it: ``tests/agents/test_robot_wire.py``).
"""

from __future__ import annotations

import msgspec
import numpy as np

from agents.jit import njit

INT64_MAX = (1 << 63) - 1


def msgpack_of(*values) -> bytes:
    return b"".join(msgspec.msgpack.encode(v) for v in values)


def fixmap(n: int) -> bytes:
    """A msgpack fixmap header of ``n`` entries."""
    return bytes([0x80 | n])


def array_head(key: str, dtype: str, dims: int) -> bytes:
    """An array field's key and the start of its ``[dtype, shape, bytes]``, up to its dims."""
    return msgpack_of(key) + bytes([0x93]) + msgpack_of(dtype) + bytes([0x90 | dims])


def chunks(*parts: bytes) -> tuple[np.ndarray, np.ndarray]:
    """The parts end to end ``(bytes,)`` uint8 and where each ends ``(parts,)``: two arrays,
    because numba's dispatcher types a tuple of arrays several times slower than an array."""
    return np.frombuffer(b"".join(parts), np.uint8), np.cumsum([len(p) for p in parts])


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
    """(value, position after it) of a msgpack int that fits int64, else (0, -1)."""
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
        if b <= 0xcf:  # unsigned
            if v > np.uint64(INT64_MAX):
                return 0, -1
            return np.int64(v), pos + 1 + n
        return signed(v, n), pos + 1 + n
    return 0, -1


@njit(cache=True)
def as_float(bits) -> float:
    return np.array([bits], np.uint64).view(np.float64)[0]


@njit(cache=True)
def read_float(buf, pos) -> tuple[float, int]:
    """(value, position after it) of a finite msgpack float64, else (0, -1)."""
    if pos < 0 or pos + 9 > len(buf) or buf[pos] != 0xcb:
        return 0.0, -1
    x = as_float(big_endian(buf, pos + 1, 8))
    return (x, pos + 9) if np.isfinite(x) else (0.0, -1)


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


@njit(cache=True)
def read_ints(buf, pos, out, lo, hi) -> bool:
    """Fill ``out`` with int64 read at ``pos``; False if one lies outside ``lo..hi``."""
    flat = out.reshape(-1)
    for i in range(flat.size):
        v = np.int64(little_endian(buf, pos + 8 * i))
        if v < lo or v > hi:
            return False
        flat[i] = v
    return True


@njit(cache=True)
def read_floats(buf, pos, out) -> bool:
    """Fill ``out`` with float64 read at ``pos``; False if one is not finite."""
    flat = out.reshape(-1)
    for i in range(flat.size):
        flat[i] = as_float(little_endian(buf, pos + 8 * i))
        if not np.isfinite(flat[i]):
            return False
    return True


# ---- writing --------------------------------------------------------------------------------
@njit(cache=True)
def put_bytes(out, pos, data, ends, i) -> int:
    """Part ``i`` of the fixed bytes ``data, ends`` written at ``pos`` (a loop, not a slice
    assignment: two array views cost more than the few bytes)."""
    start = ends[i - 1] if i else 0
    for j in range(ends[i] - start):
        out[pos + j] = data[start + j]
    return pos + ends[i] - start


@njit(cache=True)
def put_little_endian(out, pos, v) -> int:
    """The int64 ``v`` as its 8 bytes in little-endian order (the machine's, ``ndarray.tobytes``)."""
    u = np.uint64(v)
    for k in range(8):
        out[pos + k] = np.uint8((u >> np.uint64(8 * k)) & np.uint64(0xff))
    return pos + 8


@njit(cache=True)
def put_big_endian(out, pos, v, n) -> int:
    for i in range(n):
        out[pos + n - 1 - i] = np.uint8((v >> np.uint64(8 * i)) & np.uint64(0xff))
    return pos + n


@njit(cache=True)
def put_int(out, pos, v) -> int:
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
    return put_big_endian(out, pos + 1, np.uint64(v & ((1 << (8 * n)) - 1)) if n < 8 else np.uint64(v), n)


@njit(cache=True)
def put_float(out, pos, x) -> int:
    """``x`` as a msgpack float64 (msgspec writes every Python float so)."""
    out[pos] = 0xcb
    return put_big_endian(out, pos + 1, np.array([x]).view(np.uint64)[0], 8)


@njit(cache=True)
def put_bin_header(out, pos, n) -> int:
    """The header of a msgpack bin of ``n`` bytes, in msgspec's shortest form."""
    size = 1 if n <= 0xff else 2 if n <= 0xffff else 4
    out[pos] = 0xc4 if size == 1 else 0xc5 if size == 2 else 0xc6
    return put_big_endian(out, pos + 1, np.uint64(n), size)
