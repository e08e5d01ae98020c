"""The joint messages' bytes, compiled: the reading and writing half of a joint's fast path
(:mod:`agents.joint_wave` plays the waves with them).

The readers take ``joint_sense``, ``joint_up`` and ``joint_down`` laid out exactly as
:func:`bus.codec.encode` writes them (body fields in the order the world and the joints write
them), with every check of the codec's reference: the version, the run, the type, the node of
the key the message came on, float64 arrays of their shapes, finite floats. Any other layout is
not taken (the actor then hands the message to the codec). The writers write ``joint_up``,
``joint_down`` and ``joint_act`` byte for byte as the codec would (tests hold them to it:
``tests/agents/test_joint_wave.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from agents import joint_messages as jm
from agents.jit import njit
from agents.joint_tree import JointTree
from agents.wire import (
    array_head,
    as_float,
    chunks,
    fixmap,
    little_endian,
    match,
    msgpack_of,
    put_bytes,
    put_float,
    put_int,
    read_float,
    read_int,
)
from bus.codec import VERSION

SENSE, UP, DOWN = 0, 1, 2  # the kinds of message read
ACT_KEY = -1  # an output's key code: -1 the command, 2 k node k's up, 2 k + 1 its down
MAX_OUT = 256  # messages a call may send
# the parts of the fixed bytes (:func:`wave_chunks`)
(_HEAD, _SENSE_Q, _SENSE_QT, _TARGET, _UP, _MOMENT, _HAND, _LOCAL, _DOWN, _FRAME, _DLOCAL, _DTARGET, _DHAND, _COM,
 _GAMMA, _REACHED, _ACT) = range(17)
_MATRIX = msgpack_of(4, 4) + bytes([0xc4, 128])


def _vector(key: str, n: int) -> bytes:
    return array_head(key, "float64", 1) + msgpack_of(n) + bytes([0xc4, 8 * n])


def _matrix(key: str) -> bytes:
    return array_head(key, "float64", 2) + _MATRIX


def _body(type_: str, fields: int, first: str) -> bytes:
    return msgpack_of("type", type_, "body") + fixmap(fields) + msgpack_of(first)


def wave_chunks(run: str) -> tuple[np.ndarray, np.ndarray]:
    """The fixed bytes of the four joint messages of run ``run`` (the parts above), in the body
    order in which the world and the joints write them."""
    assert tuple(jm.UP.fields) == ("node", "moment", "hand", "local")
    assert tuple(jm.DOWN.fields) == ("node", "frame", "local", "target", "hand", "com", "gamma", "reached")
    head = fixmap(5) + msgpack_of("v", VERSION, "run", run, "tick")
    return chunks(head, _body(jm.SENSE.type, 1, "q"), _body(jm.SENSE.type, 2, "q"), _vector("target", 3),
                  _body(jm.UP.type, 4, "node"), _vector("moment", 4), _vector("hand", 4), _matrix("local"),
                  _body(jm.DOWN.type, 8, "node"), _matrix("frame"), _matrix("local"), _vector("target", 3),
                  _vector("hand", 3), _vector("com", 3), msgpack_of("gamma"), msgpack_of("reached"),
                  _body(jm.ACT.type, 1, "dq"))


def name_chunks(tree: JointTree) -> tuple[np.ndarray, np.ndarray]:
    """Every node's name as msgpack writes it, in node order."""
    return chunks(*(msgpack_of(name) for name in tree.nodes))


class Io(NamedTuple):
    """The fixed bytes (:func:`wave_chunks`, :func:`name_chunks`) and what a call sends:
    ``out`` bytes, each message ending at ``out_ends[i]`` with its key code ``out_keys[i]``,
    ``cursor`` = (messages, bytes) so far."""

    data: np.ndarray
    ends: np.ndarray
    names: np.ndarray
    name_ends: np.ndarray
    out: np.ndarray
    out_ends: np.ndarray
    out_keys: np.ndarray
    cursor: np.ndarray


# ---- reading --------------------------------------------------------------------------------
@njit(cache=True)
def _floats(buf, pos, scratch, at, n) -> int:
    """Past ``n`` finite float64 (little-endian) read at ``pos`` into ``scratch[at:at + n]``, else -1."""
    if pos < 0 or pos + 8 * n > len(buf):
        return -1
    for i in range(n):
        x = as_float(little_endian(buf, pos + 8 * i))
        if not np.isfinite(x):
            return -1
        scratch[at + i] = x
    return pos + 8 * n


@njit(cache=True)
def _field(buf, pos, io, part, scratch, at, n) -> int:
    return _floats(buf, match(buf, pos, io.data, io.ends, part), scratch, at, n)


@njit(cache=True)
def read_message(buf, code, node, io, scratch) -> tuple[int, bool, bool]:
    """(tick, a sensing with the target, taken) of a message of kind ``code`` from ``node``, its
    values into ``scratch``: a sensing's q and target; an up's moment, hand, local; a down's
    frame, local, target, hand, com, gamma, reached (1.0 or 0.0)."""
    tick, pos = read_int(buf, match(buf, 0, io.data, io.ends, _HEAD))
    with_target = False
    if code == SENSE:
        at = match(buf, pos, io.data, io.ends, _SENSE_Q)
        with_target = at < 0
        pos = match(buf, pos, io.data, io.ends, _SENSE_QT) if with_target else at
        scratch[0], pos = read_float(buf, pos)
        if with_target:
            pos = _field(buf, pos, io, _TARGET, scratch, 1, 3)
    elif code == UP:
        pos = match(buf, match(buf, pos, io.data, io.ends, _UP), io.names, io.name_ends, node)
        pos = _field(buf, _field(buf, pos, io, _MOMENT, scratch, 0, 4), io, _HAND, scratch, 4, 4)
        pos = _field(buf, pos, io, _LOCAL, scratch, 8, 16)
    else:
        pos = match(buf, match(buf, pos, io.data, io.ends, _DOWN), io.names, io.name_ends, node)
        pos = _field(buf, _field(buf, pos, io, _FRAME, scratch, 0, 16), io, _DLOCAL, scratch, 16, 16)
        pos = _field(buf, _field(buf, pos, io, _DTARGET, scratch, 32, 3), io, _DHAND, scratch, 35, 3)
        scratch[41], pos = read_float(buf, match(buf, _field(buf, pos, io, _COM, scratch, 38, 3), io.data, io.ends,
                                                 _GAMMA))
        pos = match(buf, pos, io.data, io.ends, _REACHED)
        if pos < 0 or pos >= len(buf) or buf[pos] not in (0xc2, 0xc3):
            return tick, False, False
        scratch[42], pos = (1.0 if buf[pos] == 0xc3 else 0.0), pos + 1
    return tick, with_target, pos == len(buf)


# ---- writing --------------------------------------------------------------------------------
@njit(cache=True)
def _put_floats(out, pos, io, part, values) -> int:
    """Array field ``part`` (head, shape, bin header) then the C-contiguous ``values``' bytes."""
    pos = put_bytes(out, pos, io.data, io.ends, part)
    raw = values.reshape(-1).view(np.uint8)
    out[pos:pos + raw.size] = raw
    return pos + raw.size


@njit(cache=True)
def _open_message(io, tick, part, node) -> int:
    """Starts the next output: the envelope up to the body's first field's value."""
    pos = put_int(io.out, put_bytes(io.out, io.cursor[1], io.data, io.ends, _HEAD), tick)
    pos = put_bytes(io.out, pos, io.data, io.ends, part)
    return put_bytes(io.out, pos, io.names, io.name_ends, node) if node >= 0 else pos


@njit(cache=True)
def _close_message(io, pos, key) -> None:
    io.out_ends[io.cursor[0]], io.out_keys[io.cursor[0]] = pos, key
    io.cursor[0] += 1
    io.cursor[1] = pos


@njit(cache=True)
def write_up(io, w, s, tick, k) -> None:
    """Node k's ``joint_up`` of ``tick``: its moment and hand point ``(4,)`` and local transform
    ``(4, 4)`` from slot ``s`` of the wave state ``w`` (:class:`agents.joint_wave.Wave`)."""
    pos = _open_message(io, tick, _UP, k)
    pos = _put_floats(io.out, _put_floats(io.out, pos, io, _MOMENT, w.moment[s, k]), io, _HAND, w.hand[s, k])
    _close_message(io, _put_floats(io.out, pos, io, _LOCAL, w.t[s, k]), 2 * k)


@njit(cache=True)
def write_down(io, w, s, tick, k) -> None:
    """Node k's ``joint_down`` of ``tick``: its frame ``0T_k`` and local transform ``(4, 4)`` and
    the root's sums (target, hand, COM ``(3,)`` m, gamma, reached) from slot ``s`` of ``w``."""
    pos = _open_message(io, tick, _DOWN, k)
    pos = _put_floats(io.out, _put_floats(io.out, pos, io, _FRAME, w.frames[s, k]), io, _DLOCAL, w.t[s, k])
    pos = _put_floats(io.out, _put_floats(io.out, pos, io, _DTARGET, w.target[s, k]), io, _DHAND, w.ghand[s, k])
    pos = put_float(io.out, put_bytes(io.out, _put_floats(io.out, pos, io, _COM, w.com[s, k]), io.data, io.ends,
                                      _GAMMA), w.gamma[s, k])
    pos = put_bytes(io.out, pos, io.data, io.ends, _REACHED)
    io.out[pos] = 0xc3 if w.reached[s, k] else 0xc2
    _close_message(io, pos + 1, 2 * k + 1)


@njit(cache=True)
def write_act(io, tick, dq) -> None:
    """The joint's ``joint_act`` of ``tick``: its speed command ``dq`` (rad/s)."""
    _close_message(io, put_float(io.out, _open_message(io, tick, _ACT, -1), dq), ACT_KEY)
