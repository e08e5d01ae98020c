"""The joint rule's node steps, compiled: one node of one body per call (chapter eqs. 3-6).

:mod:`evomas.agents.humanoid.joint_rule` documents the rule and wraps these functions for the actors (a
batch of one); :func:`body_cycle_rows` runs every node of every body of a batch, the batch
kernel's cycle, by calling the same node steps. Frames are homogeneous ``(4, 4)``; the
hand travels up the tree as a point ``(4,)``, the translation column of ``i-1T_n``, which is
all that eq. 5 reads of that transform. The tree's arrays arrive as a :class:`TreeCore`.

A node's transform is ``Trans(pre) . Rot(axis, sign q) . Trans(post)``: its rotation block
has one fixed row and column (the axis) and mixes the other two, and its bottom row is
0 0 0 1 (0 for the derivative). The products below multiply only the entries that can be
non-zero, so each costs about half of a dense 4x4 product; skipping an exact zero term
changes nothing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from evomas.agents.humanoid.geometry import edge_distance_one
from evomas.agents.humanoid.joint_messages import SUMS_WIDTH
from evomas.agents.jit import njit

_MIXED = np.array([[1, 2], [2, 0], [0, 1]])  # the two coordinates a turn about x, y, z mixes


class TreeCore(NamedTuple):
    """A :class:`~evomas.agents.humanoid.joint_tree.JointTree` as the compiled loops read it (N nodes, A agents,
    P footprint vertices): ``parent``, ``host``, ``path_child (N,)`` (the child on the hand
    path, -1 if none), ``child_start (N + 1,)`` and ``child_index`` (children of node k are
    ``child_index[child_start[k]:child_start[k + 1]]``), ``on_path (N,)``, ``axis (N,)`` (0, 1,
    2), ``sign (N,)``, ``pre``/``post (N, 3)`` m, ``link (N, 4)``, ``root_moment (4,)``, ``hand_point
    (4,)``, ``footprint (P, 2)``, ``footprint_centre (2,)`` m, ``total_mass`` kg, ``hand_node``,
    ``stability`` and ``agents`` (A)."""

    parent: np.ndarray
    host: np.ndarray
    path_child: np.ndarray
    child_start: np.ndarray
    child_index: np.ndarray
    on_path: np.ndarray
    axis: np.ndarray
    sign: np.ndarray
    pre: np.ndarray
    post: np.ndarray
    link: np.ndarray
    root_moment: np.ndarray
    hand_point: np.ndarray
    footprint: np.ndarray
    footprint_centre: np.ndarray
    total_mass: float
    hand_node: int
    stability: bool
    agents: int


@njit(cache=True, inline="always")
def local_one(axis: int, arms, k: int, angle: float, sign: float, out, s: int) -> None:
    """Writes node k's ``i-1T_i = Trans(pre) . Rot(axis, angle) . Trans(post)`` and its derivative
    by q (4, 4) into ``t[s]``, ``dt[s]``; ``arms`` is ``(pre, post)`` (N, 3) m, ``out`` is ``(t, dt)``
    and ``angle`` = sign q (rad).

    Only the entries that can be non-zero are written: ``t[s]`` and ``dt[s]`` must hold zeros
    elsewhere (allocate them with ``np.zeros``; a slot keeps its node, so its pattern stays).
    The node steps read and write whole arrays at a slot index ``s`` instead of taking row
    views: a view costs a reference count, more than the arithmetic here."""
    (pre, post), (t, dt) = arms, out
    i, j = _MIXED[axis, 0], _MIXED[axis, 1]
    c, si = np.cos(angle), np.sin(angle)
    t[s, axis, axis], t[s, i, i], t[s, j, j], t[s, j, i], t[s, i, j], t[s, 3, 3] = 1.0, c, c, si, -si, 1.0
    dt[s, i, i], dt[s, j, j], dt[s, j, i], dt[s, i, j] = -sign * si, -sign * si, sign * c, -sign * c
    t[s, axis, 3] = pre[k, axis] + post[k, axis]
    t[s, i, 3] = pre[k, i] + (c * post[k, i] - si * post[k, j])
    t[s, j, 3] = pre[k, j] + (si * post[k, i] + c * post[k, j])
    dt[s, i, 3] = sign * (-si * post[k, i] - c * post[k, j])
    dt[s, j, 3] = sign * (c * post[k, i] - si * post[k, j])


@njit(cache=True, inline="always")
def _apply(axis: int, t, s: int, v, out) -> None:
    """``out[s] = t[s] . v[s]`` (4,) for a node transform about ``axis``."""
    i, j = _MIXED[axis, 0], _MIXED[axis, 1]
    x, y, z, w = v[s, axis], v[s, i], v[s, j], v[s, 3]
    out[s, axis] = t[s, axis, axis] * x + t[s, axis, 3] * w
    out[s, i] = t[s, i, i] * y + t[s, i, j] * z + t[s, i, 3] * w
    out[s, j] = t[s, j, i] * y + t[s, j, j] * z + t[s, j, 3] * w
    out[s, 3] = w


@njit(cache=True, inline="always")
def up_one(axis: int, t, subtree, to_hand, on_path: bool, moment, hand, s: int) -> None:
    """The up message of a node with local transform ``t[s]`` (4, 4) about ``axis``: ``moment[s] =
    t . H_i`` from its subtree's mass moment ``subtree[s] (4,)``, and ``hand[s] = t . iP_n`` (zero
    off the hand path) from ``to_hand[s] (4,)``, the hand point in the node's own frame."""
    _apply(axis, t, s, subtree, moment)
    if on_path:
        _apply(axis, t, s, to_hand, hand)
    else:
        for m in range(4):
            hand[s, m] = 0.0


@njit(cache=True, inline="always")
def gamma_one(footprint, centre, stability: bool, x: float, y: float) -> float:
    """The corrected eq. 6 ratio ``D1 / (D1 + D2)`` of a COM at ``(x, y)``: 1 at the footprint's
    centre, 0 on or beyond its edge (1 for a body without stability term)."""
    if not stability:
        return 1.0
    d1 = max(edge_distance_one(footprint, x, y), 0.0)
    d2 = np.sqrt((x - centre[0]) ** 2 + (y - centre[1]) ** 2)
    total = d1 + d2
    return d1 / total if total > 0 else 0.0


@njit(cache=True, inline="always")
def global_one(base, reached_within: float, up, s: int, sums, b: int) -> tuple[float, bool]:
    """The root's sums from its own up message ``up = (moment, hand_point)`` (row ``s``, (4,))
    and the body's ``base = (root_moment (4,), footprint (P, 2), footprint_centre (2,),
    stability)``: writes ``hand[b]`` and ``com[b]`` (3,) of ``sums = (target, hand, com)`` and
    returns (gamma, reached) for ``target[b] (3,)`` within ``reached_within`` m.

    The node steps take the tree's arrays a few at a time, never the :class:`TreeCore` itself:
    the actors call them from Python, where passing a tuple costs a reference count per member."""
    (root_moment, footprint, centre, stability), (moment, hand_point), (target, hand, com) = base, up, sums
    mass = root_moment[3] + moment[s, 3]
    mass = mass if mass > 0 else 1.0
    far = 0.0
    for i in range(3):
        com[b, i] = (root_moment[i] + moment[s, i]) / mass
        hand[b, i] = hand_point[s, i]
        far += (hand[b, i] - target[b, i]) ** 2
    return gamma_one(footprint, centre, stability, com[b, 0], com[b, 1]), np.sqrt(far) < reached_within


@njit(cache=True, inline="always")
def down_one(axis: int, parent_frame, ps: int, t, s: int, frame) -> None:
    """``0T_i = 0T_{i-1} . i-1T_i``: ``frame[s] = parent_frame[ps] . t[s]`` (4, 4), ``t`` about ``axis``."""
    i, j = _MIXED[axis, 0], _MIXED[axis, 1]
    for r in range(3):
        pa, pi, pj = parent_frame[ps, r, axis], parent_frame[ps, r, i], parent_frame[ps, r, j]
        frame[s, r, axis] = pa * t[s, axis, axis]
        frame[s, r, i] = pi * t[s, i, i] + pj * t[s, j, i]
        frame[s, r, j] = pi * t[s, i, j] + pj * t[s, j, j]
        frame[s, r, 3] = pa * t[s, axis, 3] + pi * t[s, i, 3] + pj * t[s, j, 3] + parent_frame[ps, r, 3]
    frame[s, 3, 0], frame[s, 3, 1], frame[s, 3, 2], frame[s, 3, 3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True, inline="always")
def _unit(x: float, y: float, z: float) -> tuple[float, float, float]:
    """``(x, y, z) / |(x, y, z)|``, zero for the zero vector."""
    norm = np.sqrt(x * x + y * y + z * z)
    return (x / norm, y / norm, z / norm) if norm > 0 else (0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def directions(centre, hand, target, com, b: int) -> tuple[float, float, float, float, float]:
    """The unit vectors along which eq. 4's two distances grow, from row ``b`` of the root's sums:
    ``(P_n - P_T) / eps_T`` (3 entries) and, on the floor, ``(C - centre) / eps_COM`` (2 entries).
    Every node of a body shares them, so a body computes them once per tick."""
    tx, ty, tz = _unit(hand[b, 0] - target[b, 0], hand[b, 1] - target[b, 1], hand[b, 2] - target[b, 2])
    cx, cy, _ = _unit(com[b, 0] - centre[0], com[b, 1] - centre[1], 0.0)
    return tx, ty, tz, cx, cy


@njit(cache=True, inline="always")
def _moved(axis: int, parent_frame, ps: int, dt, s: int, vec) -> tuple[float, float, float]:
    """``0T_{i-1} . dT_i . vec`` (3,) for ``parent_frame[ps]``, ``dt[s]`` about ``axis``, ``vec[s]``:
    the derivative moves nothing along the axis, so ``dT . vec`` has two non-zero entries."""
    i, j = _MIXED[axis, 0], _MIXED[axis, 1]
    y, z, w = vec[s, i], vec[s, j], vec[s, 3]
    vi = dt[s, i, i] * y + dt[s, i, j] * z + dt[s, i, 3] * w
    vj = dt[s, j, i] * y + dt[s, j, j] * z + dt[s, j, 3] * w
    return (parent_frame[ps, 0, i] * vi + parent_frame[ps, 0, j] * vj,
            parent_frame[ps, 1, i] * vi + parent_frame[ps, 1, j] * vj,
            parent_frame[ps, 2, i] * vi + parent_frame[ps, 2, j] * vj)


@njit(cache=True, inline="always")
def gradients_one(axis: int, terms: tuple[bool, bool], mass: float, parent, dt, vecs, s: int,
                  u: tuple[float, float, float, float, float]) -> tuple[float, float]:
    """A node's ``d eps_Target/dq`` (eqs. 4-5, corrected sign; if ``on_path``) and ``d eps_COM/dq``
    (if ``stability``; ``mass`` the body's, kg) in m/rad, ``terms = (on_path, stability)``:
    ``0T_{i-1} . dT_i`` applied to the hand point and to the subtree's mass moment ``vecs =
    (subtree, to_hand)`` (row ``s``; positions only, not 4x4 products), along the
    :func:`directions` ``u``; ``parent = (parent_frame, ps)`` is the parent's frame and its row."""
    (on_path, stability), (parent_frame, ps), (subtree, to_hand) = terms, parent, vecs
    g_target, g_com = 0.0, 0.0
    if on_path:
        d0, d1, d2 = _moved(axis, parent_frame, ps, dt, s, to_hand)
        g_target = u[0] * d0 + u[1] * d1 + u[2] * d2
    if stability:
        d0, d1, _ = _moved(axis, parent_frame, ps, dt, s, subtree)
        g_com = (u[3] * d0 + u[4] * d1) / mass
    return g_target, g_com


@njit(cache=True, inline="always")
def own_sums(tree, k: int, q: float, sums, s: int) -> None:
    """Node k's own part of the up wave's sums (:data:`evomas.agents.humanoid.joint_messages.UP_SUMS`),
    added into ``sums[s] (SUMS_WIDTH,)``, from the tree (a :class:`TreeCore`) and its host's
    angle ``q`` (rad): a declared sum's producer. The chapter's rule declares none."""
    return None


@njit(cache=True, inline="always")
def sums_gradient(tree, k: int, parent, dt, sums, s: int) -> float:
    """What node k's subtree's sums ``sums[s] (SUMS_WIDTH,)`` add to its reach gradient (m/rad),
    with ``parent = (parent_frame, ps)`` its parent's frame and ``dt[s]`` its transform's
    derivative: a declared sum's consumer. The chapter's rule declares none: 0."""
    return 0.0


@njit(cache=True, inline="always")
def sum_up(tree, k: int, q: float, own: bool, sums) -> None:
    """``sums[k] (SUMS_WIDTH,)``: node k's subtree's sums, its children's ``sums[c]`` added up
    and, if ``own``, its own part (:func:`own_sums`, ``q`` its host's angle, rad; a dead node
    that its parent bridges has none)."""
    for i in range(sums.shape[1]):
        total = 0.0
        for m in range(tree.child_start[k], tree.child_start[k + 1]):
            total += sums[tree.child_index[m], i]
        sums[k, i] = total
    if own:
        own_sums(tree, k, q, sums, k)


@njit(cache=True, inline="always")
def command_one(speed: float, max_speed: float, gamma: float, reached: bool, alpha_target: float, g_target: float,
                alpha_com: float, g_com: float) -> float:
    """Eq. 6: ``-K_s (gamma a_T g_T + (1 - gamma) a_COM g_COM)`` rad/s, capped at ``max_speed``;
    zero once the target is reached."""
    if reached:
        return 0.0
    dq = -speed * (gamma * alpha_target * g_target + (1.0 - gamma) * alpha_com * g_com)
    return min(max(dq, -max_speed), max_speed)


@njit(cache=True, inline="always")
def _node_up(tree, k: int, q: float, scratch) -> None:
    """Node k's local transform, subtree moment, hand point, sums and up message (the up wave),
    in slot k of the per-body ``scratch = (t, dt, subtree, to_hand, moment, hand, sums)``; ``q``
    is its host's angle (rad). Inlined into the compiled cycle, so the tree costs no call here."""
    t, dt, subtree, to_hand, moment, hand, sums = scratch
    sum_up(tree, k, q, True, sums)
    local_one(tree.axis[k], (tree.pre, tree.post), k, tree.sign[k] * q, tree.sign[k], (t, dt), k)
    path = tree.path_child[k]
    for i in range(4):
        total = tree.link[k, i]
        for m in range(tree.child_start[k], tree.child_start[k + 1]):
            total += moment[tree.child_index[m], i]
        subtree[k, i] = total
        if k == tree.hand_node:
            to_hand[k, i] = tree.hand_point[i]
        else:
            to_hand[k, i] = hand[path, i] if path >= 0 else 0.0
    up_one(tree.axis[k], t, subtree, to_hand, tree.on_path[k], moment, hand, k)


class CycleGains(NamedTuple):
    """The rule's constants of :func:`body_cycle_rows`: ``speed`` K_s, ``reached_within`` m,
    ``max_speed`` rad/s (eq. 6)."""

    speed: float
    reached_within: float
    max_speed: float


class CycleInputs(NamedTuple):
    """What :func:`body_cycle_rows` reads of B bodies: angles ``q (B, A)`` rad, ``target (B, 3)``
    m, coefficients ``alpha_target``, ``alpha_com (B, A)``."""

    q: np.ndarray
    target: np.ndarray
    alpha_target: np.ndarray
    alpha_com: np.ndarray


class CycleOutputs(NamedTuple):
    """What :func:`body_cycle_rows` writes: ``dq (B, A)`` rad/s, the root's ``hand``, ``com (B,
    3)`` m, ``gamma``, ``reached (B,)`` and the gradients ``g_target``, ``g_com (B, A)`` m/rad."""

    dq: np.ndarray
    hand: np.ndarray
    com: np.ndarray
    gamma: np.ndarray
    reached: np.ndarray
    g_target: np.ndarray
    g_com: np.ndarray


@njit(cache=True)
def body_cycle_rows(tree, gains: CycleGains, given: CycleInputs, out: CycleOutputs) -> None:
    """Every agent's command for B bodies (:class:`CycleInputs` to :class:`CycleOutputs`). A
    left-leg agent sums its own node's and its right-leg shadow's gradients in node order."""
    parent, host, on_path, stability = tree.parent, tree.host, tree.on_path, tree.stability
    centre, mass, axis, child_start = tree.footprint_centre, tree.total_mass, tree.axis, tree.child_start
    base = (tree.root_moment, tree.footprint, centre, stability)
    q, target, alpha_target, alpha_com = given
    dq, hand, com, gamma, reached, g_target, g_com = out
    n, agents = len(parent), tree.agents
    t, dt = np.zeros((n, 4, 4)), np.zeros((n, 4, 4))
    frames = np.empty((n + 1, 4, 4))  # slot n: the root's parent frame, the identity
    frames[n] = np.eye(4)
    subtree, to_hand, moment, up_hand = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
    scratch = (t, dt, subtree, to_hand, moment, up_hand, np.zeros((n, SUMS_WIDTH)))
    for b in range(len(q)):
        for k in range(n - 1, -1, -1):
            _node_up(tree, k, q[b, host[k]], scratch)
        gamma[b], reached[b] = global_one(base, gains.reached_within, (moment, up_hand), 0, (target, hand, com), b)
        for a in range(agents):
            g_target[b, a], g_com[b, a] = 0.0, 0.0
        u = directions(centre, hand, target, com, b)
        for k in range(n):
            ps = parent[k] if parent[k] >= 0 else n
            if child_start[k + 1] > child_start[k]:  # a leaf's frame has no reader
                down_one(axis[k], frames, ps, t, k, frames)
            gt, gc = gradients_one(axis[k], (on_path[k], stability), mass, (frames, ps), dt, (subtree, to_hand), k, u)
            g_target[b, host[k]] += gt + sums_gradient(tree, k, (frames, ps), dt, scratch[6], k)
            g_com[b, host[k]] += gc
        for a in range(agents):
            dq[b, a] = command_one(gains.speed, gains.max_speed, gamma[b], reached[b], alpha_target[b, a],
                                   g_target[b, a], alpha_com[b, a], g_com[b, a])
