"""A joint's waves, the one state machine of both its paths (:class:`JointWire`, the waves of
:class:`evomas.agents.humanoid.joint_actor.JointActor`): what a joint holds for each open tick, what a message
does to it, and what it lets the joint send.

:func:`wave_file` files a message's values (in the words of :mod:`evomas.agents.humanoid.joint_wire`) in its
tick's slot of :class:`Wave`, advances that tick as far as it can and writes what goes out. It
plays the up and down waves of :mod:`evomas.agents.humanoid.joint_rule` with the node steps of
:mod:`evomas.agents.humanoid.joint_core` (their one implementation), and bridges over a dead neighbour: a dead
child's up from its children's and its last local transform, a dead parent's frame from the
grandparent's. Under the realtime clock a neighbour's message goes to the slot ``LATEST``, and
a tick starts from the newest of every neighbour. Lost messages and stale values (lossy links)
are marked on their ticks (:func:`wave_mark`) by the actor, which decides them.

A joint started compiled reads each message's bytes into the words and files it in one call
(:func:`joint_hop`); any other joint runs these functions interpreted, the codec reading and
writing the bytes. A tick still open ``SLOTS`` ticks later is given up, its slot reused: the
world stopped waiting for it long before.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from evomas.agents.humanoid.joint_core import (
    command_one,
    directions,
    down_one,
    global_one,
    gradients_one,
    local_one,
    sum_up,
    sums_gradient,
    up_one,
)
from evomas.agents.humanoid.joint_messages import SUMS_WIDTH
from evomas.agents.humanoid.joint_rule import ReachParams
from evomas.agents.humanoid.joint_tree import JointTree
from evomas.agents.humanoid.joint_wire import (
    DOWN_COM,
    DOWN_FRAME,
    DOWN_GAMMA,
    DOWN_HAND,
    DOWN_LOCAL,
    DOWN_REACHED,
    DOWN_TARGET,
    LOST_LENGTH,
    MAX_OUT,
    SENSE,
    STALE_LENGTH,
    TARGET,
    UP,
    UP_HAND,
    UP_LOCAL,
    UP_MOMENT,
    UP_SUMS_AT,
    WITH_TARGET,
    Q,
    new_io,
    read_message,
    values,
    write_act,
    write_down,
    write_up,
)
from evomas.agents.jit import compiled_entry, njit
from evomas.bus.codec import MAX_BYTES

SLOTS = 32  # open ticks a joint keeps (as many as each wave key keeps for late readers)
LATEST = SLOTS  # the slot of the newest message of every neighbour (the realtime clock's)
ADVANCE = 4  # no message (none of the plan's): advance every open tick (a death judged, a return)
HEAR, REALTIME = 1, 2  # how a message is filed (:func:`wave_file`): its local transform kept; realtime
HAVE_UP, HAVE_DOWN, MINE, GRADED = 0, 1, 2, 3  # a node's flags in a slot
HAS_Q, HAS_TARGET, HAS_GLOB = 0, 1, 2  # a slot's flags
_SPEED, _MAX_SPEED, _REACHED_WITHIN, _ALPHA_TARGET, _ALPHA_COM = range(5)  # the rule's floats
class Wave(NamedTuple):
    """A joint's open ticks, ``S`` slots over the tree's ``N`` nodes (``A`` agents): per slot the
    hosted nodes' ``t``, ``dt (S, N, 4, 4)``, ``subtree``, ``to_hand (S, N, 4)``; every node's up
    (``moment``, ``hand (S, N, 4)``), frame (``frames (S, N + 1, 4, 4)``, slot N the root's
    parent, the identity) and root sums (``target``, ``ghand``, ``com (S, N, 3)`` m, ``gamma``,
    ``reached (S, N)``) and the subtree's declared sums ``sums (S, N, SUMS_WIDTH)`` as this joint
    heard, bridged or computed them; the encoder ``q (S,)`` rad,
    the root's ``sense_target (S, 3)``, the hosted nodes' ``grads (S, N, 2)``; ``flags (S, N, 4)``,
    ``slot_flags (S, 3)``, ``tick_of (S,)``, the messages ``lost (S,)`` on their links and whether
    a value too old was used (``stale (S,)``, its command then 0); across ticks each neighbour's
    ``last_local (N, 4, 4)`` and whether it was ``heard (N,)``, the agents judged ``dead (A,)``,
    the last tick answered ``done (1,)``. ``S`` is ``SLOTS + 1``: slot ``LATEST`` holds the
    newest message of every neighbour, whatever its tick."""

    t: np.ndarray
    dt: np.ndarray
    subtree: np.ndarray
    to_hand: np.ndarray
    moment: np.ndarray
    hand: np.ndarray
    frames: np.ndarray
    target: np.ndarray
    ghand: np.ndarray
    com: np.ndarray
    gamma: np.ndarray
    reached: np.ndarray
    q: np.ndarray
    sense_target: np.ndarray
    grads: np.ndarray
    flags: np.ndarray
    slot_flags: np.ndarray
    tick_of: np.ndarray
    last_local: np.ndarray
    heard: np.ndarray
    dead: np.ndarray
    done: np.ndarray
    lost: np.ndarray
    stale: np.ndarray
    sums: np.ndarray


def new_wave(nodes: int, agents: int) -> Wave:
    """No tick open, nothing heard, nobody dead (``t`` and ``dt`` zero: the node steps write only
    their non-zero entries)."""
    n, s = nodes, SLOTS + 1
    frames = np.zeros((s, n + 1, 4, 4))
    frames[:, n] = np.eye(4)
    return Wave(np.zeros((s, n, 4, 4)), np.zeros((s, n, 4, 4)), np.zeros((s, n, 4)), np.zeros((s, n, 4)),
                np.zeros((s, n, 4)), np.zeros((s, n, 4)), frames, np.zeros((s, n, 3)), np.zeros((s, n, 3)),
                np.zeros((s, n, 3)), np.zeros((s, n)), np.zeros((s, n), np.bool_), np.zeros(s), np.zeros((s, 3)),
                np.zeros((s, n, 2)), np.zeros((s, n, 4), np.bool_), np.zeros((s, 3), np.bool_),
                np.full(s, -1, np.int64), np.zeros((n, 4, 4)), np.zeros(n, np.bool_), np.zeros(agents, np.bool_),
                np.full(1, -1, np.int64), np.zeros(s, np.int64), np.zeros(s, np.bool_), np.zeros((s, n, SUMS_WIDTH)))


# ---- filing -------------------------------------------------------------------------------------
@njit(cache=True)
def _slot(w, tick) -> int:
    """The slot of ``tick``, emptied if it held another tick."""
    s = tick % SLOTS
    if w.tick_of[s] != tick:
        w.tick_of[s] = tick
        w.flags[s] = False
        w.slot_flags[s] = False
        w.lost[s], w.stale[s] = 0, False
    return s


@njit(cache=True)
def _from_latest(w, s) -> None:
    """Slot ``s`` starts with the newest message of every neighbour (realtime)."""
    w.moment[s], w.hand[s], w.frames[s] = w.moment[LATEST], w.hand[LATEST], w.frames[LATEST]
    w.target[s], w.ghand[s], w.com[s] = w.target[LATEST], w.ghand[LATEST], w.com[LATEST]
    w.gamma[s], w.reached[s], w.sums[s] = w.gamma[LATEST], w.reached[LATEST], w.sums[LATEST]
    w.flags[s, :, HAVE_UP] = w.flags[LATEST, :, HAVE_UP]
    w.flags[s, :, HAVE_DOWN] = w.flags[LATEST, :, HAVE_DOWN]


@njit(cache=True)
def _file_sense(tree, hosted, w, f, s, with_target) -> None:
    """A tick's encoder (and, at the root, the target), and each hosted node's local transform,
    from the message's values ``f`` (:func:`evomas.agents.humanoid.joint_wire.values`)."""
    q = f[Q]
    w.q[s] = q
    w.slot_flags[s, HAS_Q] = True
    if with_target:
        w.sense_target[s] = f[TARGET:TARGET + 3]
        w.slot_flags[s, HAS_TARGET] = True
    for k in hosted:
        local_one(tree.axis[k], (tree.pre, tree.post), k, tree.sign[k] * q, tree.sign[k], (w.t[s], w.dt[s]), k)


@njit(cache=True)
def _hear(w, f, node, at) -> None:
    """A neighbour's local transform, kept for a bridge (the newest heard, whatever its tick)."""
    w.last_local[node] = f[at:at + 16].reshape(4, 4)
    w.heard[node] = True


@njit(cache=True)
def _file_up(w, f, s, c) -> None:
    w.moment[s, c] = f[UP_MOMENT:UP_MOMENT + 4]
    w.hand[s, c] = f[UP_HAND:UP_HAND + 4]
    for i in range(UP_SUMS_AT.shape[0]):
        at, first, width = UP_SUMS_AT[i, 0], UP_SUMS_AT[i, 1], UP_SUMS_AT[i, 2]
        w.sums[s, c, first:first + width] = f[at:at + width]
    w.flags[s, c, HAVE_UP] = True


@njit(cache=True)
def _file_down(w, f, words, s, p) -> None:
    w.frames[s, p] = f[DOWN_FRAME:DOWN_FRAME + 16].reshape(4, 4)
    _copy_glob(w, s, p, f[DOWN_TARGET:DOWN_TARGET + 3], f[DOWN_HAND:DOWN_HAND + 3], f[DOWN_COM:DOWN_COM + 3],
               f[DOWN_GAMMA], words[DOWN_REACHED] != 0)
    w.flags[s, p, HAVE_DOWN] = True


@njit(cache=True)
def _copy_glob(w, s, k, target, hand, com, gamma, reached) -> None:
    w.target[s, k], w.ghand[s, k], w.com[s, k] = target, hand, com
    w.gamma[s, k], w.reached[s, k] = gamma, reached


# ---- the waves ----------------------------------------------------------------------------------
@njit(cache=True)
def _gather(tree, w, s, k) -> None:
    """Node k's subtree moment and hand point from its children's ups (``joint_rule.node_up``)."""
    path = tree.path_child[k]
    for i in range(4):
        total = tree.link[k, i]
        for m in range(tree.child_start[k], tree.child_start[k + 1]):
            total += w.moment[s, tree.child_index[m], i]
        w.subtree[s, k, i] = total
        if k == tree.hand_node:
            w.to_hand[s, k, i] = tree.hand_point[i]
        else:
            w.to_hand[s, k, i] = w.hand[s, path, i] if path >= 0 else 0.0


@njit(cache=True)
def _dead(tree, w, k) -> bool:
    return w.dead[tree.host[k]]


@njit(cache=True)
def _up_of(tree, w, s, c) -> bool:
    """Whether child ``c``'s up is in, bridged from its children's if its agent is dead."""
    if w.flags[s, c, HAVE_UP] or not _dead(tree, w, c) or not w.heard[c]:
        return w.flags[s, c, HAVE_UP]
    for m in range(tree.child_start[c], tree.child_start[c + 1]):
        if not w.flags[s, tree.child_index[m], HAVE_UP]:
            return False
    _gather(tree, w, s, c)
    sum_up(tree, c, 0.0, False, w.sums[s])
    up_one(tree.axis[c], w.last_local, w.subtree[s], w.to_hand[s], tree.on_path[c], w.moment[s], w.hand[s], c)
    w.flags[s, c, HAVE_UP] = True
    return True


@njit(cache=True)
def _down_of(tree, w, s, p) -> bool:
    """Whether parent ``p``'s frame and sums are in, bridged from the grandparent's if ``p`` is dead."""
    if w.flags[s, p, HAVE_DOWN] or not _dead(tree, w, p) or not w.heard[p]:
        return w.flags[s, p, HAVE_DOWN]
    g = tree.parent[p]
    if g < 0 or not w.flags[s, g, HAVE_DOWN]:
        return False
    down_one(tree.axis[p], w.frames[s], g, w.last_local, p, w.frames[s])
    _copy_glob(w, s, p, w.target[s, g], w.ghand[s, g], w.com[s, g], w.gamma[s, g], w.reached[s, g])
    w.flags[s, p, HAVE_DOWN] = True
    return True


@njit(cache=True)
def _try_up(tree, rule, w, io, s, k) -> bool:
    """Node k's up wave step, once its children's ups (and, at the root, the target) are in."""
    ready = True
    for m in range(tree.child_start[k], tree.child_start[k + 1]):
        ready &= _up_of(tree, w, s, tree.child_index[m])  # every child: each dead one is bridged
    root = tree.parent[k] < 0
    if not ready or (root and not w.slot_flags[s, HAS_TARGET]):
        return False
    _gather(tree, w, s, k)
    sum_up(tree, k, w.q[s], True, w.sums[s])
    up_one(tree.axis[k], w.t[s], w.subtree[s], w.to_hand[s], tree.on_path[k], w.moment[s], w.hand[s], k)
    w.flags[s, k, MINE] = w.flags[s, k, HAVE_UP] = True
    if not root:
        write_up(io, w, s, w.tick_of[s], k)
        return True
    w.target[s, k] = w.sense_target[s]
    base = (tree.root_moment, tree.footprint, tree.footprint_centre, tree.stability)
    w.gamma[s, k], w.reached[s, k] = global_one(base, rule[_REACHED_WITHIN], (w.moment[s], w.hand[s]), k,
                                                (w.target[s], w.ghand[s], w.com[s]), k)
    w.slot_flags[s, HAS_GLOB] = True
    return True


@njit(cache=True)
def _try_down(tree, w, io, s, k) -> bool:
    """Node k's down wave step and gradients, once its parent's frame (at the root, its sums) is in."""
    p = tree.parent[k]
    if not (w.slot_flags[s, HAS_GLOB] if p < 0 else _down_of(tree, w, s, p)):
        return False
    ps = p if p >= 0 else len(tree.parent)
    if p >= 0:
        _copy_glob(w, s, k, w.target[s, p], w.ghand[s, p], w.com[s, p], w.gamma[s, p], w.reached[s, p])
    down_one(tree.axis[k], w.frames[s], ps, w.t[s], k, w.frames[s])
    w.flags[s, k, HAVE_DOWN] = True
    if tree.child_start[k + 1] > tree.child_start[k]:
        write_down(io, w, s, w.tick_of[s], k)
    u = directions(tree.footprint_centre, w.ghand[s], w.target[s], w.com[s], k)
    g_target, g_com = gradients_one(tree.axis[k], (tree.on_path[k], tree.stability), tree.total_mass,
                                    (w.frames[s], ps), w.dt[s], (w.subtree[s], w.to_hand[s]), k, u)
    w.grads[s, k, 0] = g_target + sums_gradient(tree, k, (w.frames[s], ps), w.dt[s], w.sums[s], k)
    w.grads[s, k, 1] = g_com
    w.flags[s, k, GRADED] = True
    return True


@njit(cache=True)
def _act(rule, hosted, w, io, s) -> None:
    """Eq. 6 from the hosted nodes' gradients, summed in node order; the tick is done."""
    g_target, g_com = 0.0, 0.0
    for k in hosted:
        g_target += w.grads[s, k, 0]
        g_com += w.grads[s, k, 1]
    first = hosted[0]
    dq = 0.0 if w.stale[s] else command_one(rule[_SPEED], rule[_MAX_SPEED], w.gamma[s, first], w.reached[s, first],
                                            rule[_ALPHA_TARGET], g_target, rule[_ALPHA_COM], g_com)
    write_act(io, w.tick_of[s], dq, w.lost[s], w.stale[s])
    w.done[0] = w.tick_of[s]


@njit(cache=True)
def _advance(tree, hosted, rule, w, io, s) -> None:
    """Tick of slot ``s`` as far as what it has brought allows."""
    if not w.slot_flags[s, HAS_Q] or w.tick_of[s] <= w.done[0]:
        return
    progress = True
    while progress:
        progress = False
        for k in hosted:
            if not w.flags[s, k, MINE]:
                progress |= _try_up(tree, rule, w, io, s, k)
            elif not w.flags[s, k, GRADED]:
                progress |= _try_down(tree, w, io, s, k)
    for k in hosted:
        if not w.flags[s, k, GRADED]:
            return
    _act(rule, hosted, w, io, s)


@njit(cache=True)
def _advance_open(tree, hosted, rule, w, io) -> None:
    for s in np.argsort(w.tick_of):  # in tick order
        if w.tick_of[s] > w.done[0]:
            _advance(tree, hosted, rule, w, io, s)


@njit(cache=True)
def wave_file(head, tree, hosted, rule, w, io) -> int:
    """Message ``head = (code, node, tick, how)``: ``code`` (``SENSE``, or ``UP``/``DOWN`` from
    ``node``) of ``tick``, its values in
    the words, filed for that tick (``how & REALTIME``: an up or down as the newest of its node,
    a sensing in a tick that starts with the newest of every neighbour, earlier ones given up),
    the neighbour's local transform kept if ``how & HEAR``, and the tick advanced as far as it
    allows, for the joint hosting ``hosted`` nodes of ``tree`` (a
    :class:`~evomas.agents.humanoid.joint_core.TreeCore`) with the rule's floats ``rule`` and its state ``w``:
    returns how many messages it wrote into ``io``. ``ADVANCE``: no message, every open tick."""
    code, node, tick, how = head
    io.cursor[0], io.cursor[1] = 0, 0
    f = values(io)
    if code == ADVANCE:
        _advance_open(tree, hosted, rule, w, io)
    elif code != SENSE and how & HEAR:
        _hear(w, f, node, UP_LOCAL if code == UP else DOWN_LOCAL)
    if code == ADVANCE or tick <= w.done[0] and not (how & REALTIME and code != SENSE):
        return io.cursor[0]
    s = LATEST if how & REALTIME and code != SENSE else _slot(w, tick)
    if code == SENSE:
        if how & REALTIME:
            w.done[0] = tick - 1  # a tick still open is given up: the newest values serve this one
            _from_latest(w, s)
        _file_sense(tree, hosted, w, f, s, io.words[WITH_TARGET] >= 0)
    elif code == UP:
        _file_up(w, f, s, node)
    else:
        _file_down(w, f, io.words, s, node)
    if s != LATEST:
        _advance(tree, hosted, rule, w, io, s)
    return io.cursor[0]


@njit(cache=True)
def wave_mark(tick, lost, stale, w) -> None:
    """Tick ``tick`` lost ``lost`` messages it needed; ``stale``: a value too old stood in."""
    if tick > w.done[0]:
        s = _slot(w, tick)
        w.lost[s] += lost
        w.stale[s] |= stale


@njit(cache=True)
def joint_hop(buf, code, node, tree, hosted, rule, w, io) -> int:
    """:func:`wave_file` of a message's bytes ``buf`` (lockstep, its transform kept); -1 if the
    message was not taken (the state untouched)."""
    tick = -1
    if code != ADVANCE:
        tick, _, taken = read_message(buf, code, node, io)
        if not taken:
            return -1
    return wave_file((code, node, tick, HEAR), tree, hosted, rule, w, io)


class JointWire:
    """A joint's waves: its tree, nodes, rule and coefficients, its open ticks, its buffers;
    ``counts``: its commands carry their tick's lost messages and staleness (lossy links)."""

    def __init__(self, run: str, tree: JointTree, hosted: list[int], params: ReachParams,
                 alpha: tuple[float, float], counts: bool = False) -> None:
        self.tree, self.hosted = tree.core, np.array(hosted, np.int64)
        self.rule = np.array([params.speed, params.max_speed, params.reached, *alpha], float)
        self.wave = new_wave(len(tree.nodes), len(tree.agents))
        # a call sends at most every open tick's ups, downs and command; numba checks no bounds
        most = SLOTS * (2 * len(hosted) + 1)
        assert most <= MAX_OUT
        self.io, self.values = new_io(run, tree, most)
        if counts:
            self.io.words[LOST_LENGTH] = self.io.words[STALE_LENGTH] = 1

    # Each entry is loaded when first used: a joint from the bytes needs only the first, one
    # from the codec's messages the second, one with lossy links the third. Every argument but
    # the message, its kind, node and tick is this wire's, of fixed types.
    @cached_property
    def _hop(self) -> Callable:
        return compiled_entry(joint_hop, b"", SENSE, -1, self.tree, self.hosted, self.rule, self.wave, self.io)

    @cached_property
    def _file(self) -> Callable:
        return compiled_entry(wave_file, (SENSE, -1, 0, HEAR), self.tree, self.hosted, self.rule, self.wave, self.io)

    @cached_property
    def _mark(self) -> Callable:
        return compiled_entry(wave_mark, 0, 0, False, self.wave)

    def hop(self, payload: bytes, code: int, node: int = -1) -> list[tuple[int, bytes]] | None:
        """The (key code, payload) of each message that ``payload`` (of kind ``code``, from
        ``node``) lets the joint send, in order; None if this path does not take it."""
        if len(payload) > MAX_BYTES:
            return None
        return self._sent(self._hop(bytes(payload), int(code), int(node), self.tree, self.hosted, self.rule,
                                    self.wave, self.io))

    def file(self, code: int, node: int, tick: int, body: Any, how: int) -> list[tuple[int, bytes]]:
        """The messages that a message checked by the codec (of kind ``code`` from ``node``, its
        ``body`` filed for ``tick``, ``how``: :func:`wave_file`) lets the joint send."""
        self.values.fill(code, body)
        return self._sent(self._file((int(code), int(node), int(tick), int(how)), self.tree, self.hosted, self.rule,
                                     self.wave, self.io))

    def mark(self, tick: int, lost: int, stale: bool) -> None:
        """Tick ``tick`` lost ``lost`` messages it needed; ``stale``: a value too old stood in."""
        self._mark(int(tick), int(lost), bool(stale), self.wave)

    def advance(self, dead: set[int]) -> list[tuple[int, bytes]]:
        """The messages every open tick can now send, with the agents ``dead`` judged dead."""
        self.wave.dead[:] = False
        self.wave.dead[list(dead)] = True
        return self._sent(self._hop(b"", ADVANCE, -1, self.tree, self.hosted, self.rule, self.wave, self.io))

    def _sent(self, n: int) -> list[tuple[int, bytes]] | None:
        if n < 0:
            return None
        ends = self.io.out_ends[:n].tolist()
        return [(key, self.io.out[a:b].tobytes())
                for key, a, b in zip(self.io.out_keys[:n].tolist(), [0, *ends], ends, strict=False)]

    def warm(self, every: bool = False) -> None:
        """Load the compiled code of the bytes' path (a call that takes nothing), and with
        ``every`` the other two entries' too (:func:`evomas.experiments.cores.prepare_compiled_joints`
        fills numba's cache with all three)."""
        self.hop(b"", SENSE)
        if every:
            _ = self._file, self._mark
