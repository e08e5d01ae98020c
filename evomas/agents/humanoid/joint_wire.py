"""The joint messages on the wire, compiled: the reading and writing half of a joint's fast path
(:mod:`evomas.agents.humanoid.joint_wave` plays the waves with them).

The layouts and the named positions of the values follow from :mod:`evomas.agents.humanoid.joint_messages`'
schemas (:mod:`evomas.bus.layout`, :mod:`evomas.agents.wire`). :func:`read_message` takes ``joint_sense``,
``joint_up`` and ``joint_down`` laid out exactly as :func:`evomas.bus.codec.encode` writes them, with every check of the
codec's reference, and the node of the key the message came on; any other layout is not taken
(the actor then hands the message to the codec). The writers write ``joint_up``, ``joint_down``
and ``joint_act`` byte for byte as the codec would (tests hold them to it:
``tests/agents/humanoid/test_joint_wave.py``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from evomas.agents.humanoid import joint_messages as jm
from evomas.agents.humanoid.joint_tree import JointTree
from evomas.agents.jit import COMPILED, njit
from evomas.agents.wire import read, write
from evomas.bus.codec import encode
from evomas.bus.layout import Plan, Values

PLAN = Plan([jm.SENSE, jm.UP, jm.DOWN, jm.ACT])
SENSE, UP, DOWN, ACT = range(4)  # the messages, in the plan's order
ACT_KEY = -1  # an output's key code: -1 the command, 2 k node k's up, 2 k + 1 its down
MAX_OUT = 256  # messages a call may send
Q, TARGET, WITH_TARGET = PLAN.at(SENSE, "q"), PLAN.at(SENSE, "target"), PLAN.length(SENSE, "target")
UP_NODE = PLAN.length(UP, "node")
UP_MOMENT, UP_HAND, UP_LOCAL = (PLAN.at(UP, f) for f in ("moment", "hand", "local"))
DOWN_NODE = PLAN.length(DOWN, "node")
DOWN_FRAME, DOWN_LOCAL, DOWN_TARGET, DOWN_HAND, DOWN_COM, DOWN_GAMMA, DOWN_REACHED = (
    PLAN.at(DOWN, f) for f in ("frame", "local", "target", "hand", "com", "gamma", "reached"))
DQ, LOST, STALE = PLAN.at(ACT, "dq"), PLAN.at(ACT, "lost"), PLAN.at(ACT, "stale")
# each declared sum of the up wave (``joint_messages.UP_SUMS``): where its values are in the
# words, its first column in a wave's sums and its width
_FIRSTS = np.cumsum([0, *(summed.width for summed in jm.UP_SUMS.values())])
UP_SUMS_AT = np.array([(PLAN.at(UP, name), first, summed.width)
                       for (name, summed), first in zip(jm.UP_SUMS.items(), _FIRSTS, strict=False)],
                      np.int64).reshape(-1, 3)
LOST_LENGTH, STALE_LENGTH = PLAN.length(ACT, "lost"), PLAN.length(ACT, "stale")


class Io(NamedTuple):
    """The plan's words and fixed bytes (:meth:`evomas.bus.layout.Plan.build`, the tree's node names
    its strings) and what a call sends: ``out`` bytes, each message ending at ``out_ends[i]``
    with its key code ``out_keys[i]``, ``cursor`` = (messages, bytes) so far."""

    data: np.ndarray
    words: np.ndarray
    out: np.ndarray
    out_ends: np.ndarray
    out_keys: np.ndarray
    cursor: np.ndarray
    codec: Any  # a process that compiles nothing: (the run, :class:`evomas.bus.layout.Values`), for the codec


def new_io(run: str, tree: JointTree, most: int) -> tuple[Io, Values]:
    """The buffers of a joint of run ``run`` that sends at most ``most`` messages a call, and
    the values in their words as Python reads and writes them."""
    words, data = PLAN.build(run, tree.nodes)
    words[LOST_LENGTH] = words[STALE_LENGTH] = -1  # sent with lossy links only
    size = PLAN.most_bytes(run, tree.nodes)
    values = PLAN.values_of(words, tree.nodes)
    codec = np.zeros(0) if COMPILED else (run, values)  # a string would cost each compiled call its unboxing
    return Io(data, words, np.zeros(most * size, np.uint8), np.zeros(most, np.int64), np.zeros(most, np.int64),
              np.zeros(2, np.int64), codec), values


@njit(cache=True)
def values(io):
    """The words as float64: the messages' float values at their named positions."""
    return io.words.view(np.float64)


@njit(cache=True)
def read_message(buf, code, node, io) -> tuple[int, bool, bool]:
    """(tick, a sensing with the target, taken) of a message of kind ``code`` from ``node`` (its
    values then at their named positions in the words)."""
    tick, taken = read(buf, io.data, io.words, code)
    if code == UP:
        taken = taken and io.words[UP_NODE] == node
    elif code == DOWN:
        taken = taken and io.words[DOWN_NODE] == node
    return tick, code == SENSE and io.words[WITH_TARGET] >= 0, taken


@njit(cache=True)
def _copy(f, at, values) -> None:
    f[at:at + values.size] = values.reshape(-1)


@njit(cache=True)
def _written(io, code, tick, key) -> None:
    """Message ``code`` of ``tick`` from the values in the words, the next output, on key ``key``."""
    _sent(io, write(io.out, io.cursor[1], io.data, io.words, code, tick), key)


@njit(cache=True)
def _sent(io, pos, key) -> None:
    io.out_ends[io.cursor[0]], io.out_keys[io.cursor[0]] = pos, key
    io.cursor[0] += 1
    io.cursor[1] = pos


def _encoded(io, code, tick, key) -> None:
    """:func:`_written` by the codec, in a process that compiles nothing (the same bytes, tests
    hold them to it; an interpreted writer costs several times the codec)."""
    run, values = io.codec
    payload = np.frombuffer(encode(run, tick, values.body(code)), np.uint8)
    io.out[io.cursor[1]:io.cursor[1] + payload.size] = payload
    _sent(io, io.cursor[1] + payload.size, key)


_send = _written if COMPILED else _encoded


@njit(cache=True)
def write_up(io, w, s, tick, k) -> None:
    """Node k's ``joint_up`` of ``tick``: its moment and hand point ``(4,)``, local transform
    ``(4, 4)`` and declared sums from slot ``s`` of the wave state ``w``
    (:class:`evomas.agents.humanoid.joint_wave.Wave`)."""
    f = values(io)
    io.words[UP_NODE] = k
    _copy(f, UP_MOMENT, w.moment[s, k])
    _copy(f, UP_HAND, w.hand[s, k])
    _copy(f, UP_LOCAL, w.t[s, k])
    for i in range(UP_SUMS_AT.shape[0]):
        at, first, width = UP_SUMS_AT[i, 0], UP_SUMS_AT[i, 1], UP_SUMS_AT[i, 2]
        f[at:at + width] = w.sums[s, k, first:first + width]
    _send(io, UP, tick, 2 * k)


@njit(cache=True)
def write_down(io, w, s, tick, k) -> None:
    """Node k's ``joint_down`` of ``tick``: its frame ``0T_k`` and local transform ``(4, 4)`` and
    the root's sums (target, hand, COM ``(3,)`` m, gamma, reached) from slot ``s`` of ``w``."""
    f = values(io)
    io.words[DOWN_NODE] = k
    _copy(f, DOWN_FRAME, w.frames[s, k])
    _copy(f, DOWN_LOCAL, w.t[s, k])
    _copy(f, DOWN_TARGET, w.target[s, k])
    _copy(f, DOWN_HAND, w.ghand[s, k])
    _copy(f, DOWN_COM, w.com[s, k])
    f[DOWN_GAMMA] = w.gamma[s, k]
    io.words[DOWN_REACHED] = w.reached[s, k]
    _send(io, DOWN, tick, 2 * k + 1)


@njit(cache=True)
def write_act(io, tick, dq, lost, stale) -> None:
    """The joint's ``joint_act`` of ``tick``: its speed command ``dq`` (rad/s) and, with lossy
    links, the tick's ``lost`` messages and whether it was ``stale``."""
    values(io)[DQ] = dq
    io.words[LOST], io.words[STALE] = lost, stale
    _send(io, ACT, tick, ACT_KEY)
