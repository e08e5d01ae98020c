"""The body's measures, compiled: the world's view of one posture per call, over a batch axis.

:mod:`evomas.agents.humanoid.body` describes the model and builds the :class:`BodyCore` that these loops
read. Every joint frame is found in the waist frame (``child = parent . Trans(origin) .
Rot(axis, q)``: a rotation about one frame axis mixes two columns of the parent's rotation),
then every point changes to the left-sole frame at once, ``R5^T (p - s)`` with ``R5`` the
left ankle's rotation and ``s`` the sole point.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from evomas.agents.humanoid.geometry import edge_distance_one
from evomas.agents.jit import njit

_MIXED = np.array([[1, 2], [2, 0], [0, 1]])  # the rotation columns a turn about x, y, z mixes


class BodyCore(NamedTuple):
    """J joints: ``parent (J,)`` (-1: the waist), ``origin (J, 3)`` m, ``axis (J,)`` (0, 1, 2),
    ``com (J, 3)`` m in the joint frames, ``masses (J + 1,)`` kg (the waist last),
    ``waist_com (3,)``, ``source (J,)`` the agent whose angle drives each joint (-1: held at
    zero), ``foot``/``right_foot``/``hand_joint`` joint indices, ``sole (3,)`` and ``hand_point
    (3,)`` in their joints' frames."""

    parent: np.ndarray
    origin: np.ndarray
    axis: np.ndarray
    com: np.ndarray
    masses: np.ndarray
    waist_com: np.ndarray
    source: np.ndarray
    foot: int
    right_foot: int
    hand_joint: int
    sole: np.ndarray
    hand_point: np.ndarray


@njit(cache=True, inline="always")
def _frames(parent, origin, axis, source, q, b: int, cols, trans) -> None:
    """Every joint's rotation columns ``cols (J, 3, 3)`` (column, row) and origin ``trans (J, 3)``
    in the waist frame, for the agents' angles ``q[b] (A,)``."""
    for k in range(len(parent)):
        angle = q[b, source[k]] if source[k] >= 0 else 0.0
        c, s = np.cos(angle), np.sin(angle)
        i, j = _MIXED[axis[k], 0], _MIXED[axis[k], 1]
        p = parent[k]
        for m in range(3):
            for r in range(3):
                cols[k, m, r] = (1.0 if m == r else 0.0) if p < 0 else cols[p, m, r]
        for r in range(3):
            ci, cj = cols[k, i, r], cols[k, j, r]
            cols[k, i, r], cols[k, j, r] = c * ci + s * cj, c * cj - s * ci
            trans[k, r] = origin[k, r] if p < 0 else _at(cols, trans, p, origin, k, r)


@njit(cache=True, inline="always")
def _at(cols, trans, f: int, point, pk: int, r: int) -> float:
    """Row ``r`` of ``point[pk] (3,)`` given in joint ``f``'s frame, in the waist frame."""
    return trans[f, r] + cols[f, 0, r] * point[pk, 0] + cols[f, 1, r] * point[pk, 1] + cols[f, 2, r] * point[pk, 2]


@njit(cache=True, inline="always")
def _to_sole(cols, sole, foot: int, p: tuple[float, float, float], dest) -> None:
    """``out[b, slot] = R5^T (p - s)``: a waist-frame point ``p`` in the left-sole frame, with
    ``dest = (out, b, slot)``."""
    (x, y, z), (out, b, slot) = p, dest
    for m in range(3):
        out[b, slot, m] = (x - sole[0]) * cols[foot, m, 0] + (y - sole[1]) * cols[foot, m, 1] + \
            (z - sole[2]) * cols[foot, m, 2]


@njit(cache=True, inline="always")
def _point_to_sole(cols, trans, f: int, point, pk: int, sole, foot: int, dest) -> None:
    """:func:`_to_sole` of ``point[pk] (3,)``, given in joint ``f``'s frame."""
    p = (_at(cols, trans, f, point, pk, 0), _at(cols, trans, f, point, pk, 1), _at(cols, trans, f, point, pk, 2))
    _to_sole(cols, sole, foot, p, dest)


@njit(cache=True)
def measure_rows(body, footprint, q, out) -> None:
    """The world's measure of B postures ``q (B, A)``: writes ``out = (hand, com, right_sole,
    margin, coms, joints)``, the fields of :class:`evomas.world.humanoid.reach.Measures`: ``hand``, ``com``,
    ``right_sole (B, 3)``, ``margin (B,)`` the COM projection's signed distance to the footprint's closest
    edge, and ``coms (B, J + 1, 3)`` every link's centre of mass (the waist last), ``joints (B,
    J + 1, 3)`` every joint's origin (the waist's last), all in the left-sole frame (m). A
    ``joints`` with no column skips the joints' origins, which only drawing reads.

    The body's arrays are taken out of the tuple once: passing the tuple to a function costs a
    reference count per member and per call (as in :mod:`evomas.agents.humanoid.joint_core`)."""
    hand, com, right_sole, margin, coms, joints = out
    parent, origin, axis, source, masses = body.parent, body.origin, body.axis, body.source, body.masses
    f, rf, h, n = body.foot, body.right_foot, body.hand_joint, len(body.parent)
    points = np.stack((body.sole, body.hand_point, body.waist_com))  # the points fixed to a frame
    cols, trans, sole = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty(3)
    total = masses.sum()
    right, tip = right_sole.reshape(-1, 1, 3), hand.reshape(-1, 1, 3)
    for b in range(len(q)):
        _frames(parent, origin, axis, source, q, b, cols, trans)
        for r in range(3):
            sole[r] = _at(cols, trans, f, points, 0, r)
        for k in range(n):
            _point_to_sole(cols, trans, k, body.com, k, sole, f, (coms, b, k))
            if joints.shape[1]:
                _to_sole(cols, sole, f, (trans[k, 0], trans[k, 1], trans[k, 2]), (joints, b, k))
        _to_sole(cols, sole, f, (points[2, 0], points[2, 1], points[2, 2]), (coms, b, n))
        if joints.shape[1]:
            _to_sole(cols, sole, f, (0.0, 0.0, 0.0), (joints, b, n))
        _point_to_sole(cols, trans, rf, points, 0, sole, f, (right, b, 0))
        _point_to_sole(cols, trans, h, points, 1, sole, f, (tip, b, 0))
        for r in range(3):
            moment = 0.0
            for k in range(n + 1):
                moment += coms[b, k, r] * masses[k]
            com[b, r] = moment / total
        margin[b] = edge_distance_one(footprint, com[b, 0], com[b, 1])


@njit(cache=True)
def kinetic_rows(masses, before, after, dt: float, energy) -> None:
    """One term of eq. 7 per body: ``energy[b] = sum_i 1/2 m_i v_i^2`` (J) with each link's COM
    speed over the step of ``dt`` s, from ``before``, ``after (B, J + 1, 3)`` (m) and ``masses (J + 1,)``."""
    for b in range(len(before)):
        total = 0.0
        for k in range(len(masses)):
            v2 = 0.0
            for r in range(3):
                v = (after[b, k, r] - before[b, k, r]) / dt
                v2 += v * v
            total += v2 * masses[k]
        energy[b] = 0.5 * total
