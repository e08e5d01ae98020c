"""Geometry that the agents' rules and the world's measures both read: homogeneous transforms,
mass moments, convex hulls and the signed distance to a polygon's edge (compiled); metres."""

from __future__ import annotations

import numpy as np

from evomas.agents.jit import njit


def trans(xyz) -> np.ndarray:
    """(4, 4) the homogeneous translation by ``xyz (3,)`` m."""
    t = np.eye(4)
    t[:3, 3] = xyz
    return t


def moment(mass: float, com) -> np.ndarray:
    """(4,) the homogeneous mass moment ``[m c; m]`` (kg m, kg m, kg m, kg) of a link."""
    return np.array([*(mass * np.asarray(com, float)), mass])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(P, 2) counter-clockwise hull of ``points (K, 2)`` (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.round(points, 12)))

    def turn(o, a, b) -> float:  # > 0: o -> a -> b turns counter-clockwise
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        out: list[tuple] = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


@njit(cache=True)
def edge_distance_one(footprint, x: float, y: float) -> float:
    """Signed distance (m) of ``(x, y)`` to the closest edge of the counter-clockwise convex
    ``footprint (P, 2)``: positive inside, negative outside (the chapter's D1, eq. 6).
    Compiled: the joint rule's stability term and the world's COM margin call it every tick."""
    best = np.inf
    p = len(footprint)
    for i in range(p):
        ax, ay = footprint[i, 0], footprint[i, 1]
        ex, ey = footprint[(i + 1) % p, 0] - ax, footprint[(i + 1) % p, 1] - ay
        best = min(best, (ex * (y - ay) - ey * (x - ax)) / np.sqrt(ex * ex + ey * ey))
    return best
