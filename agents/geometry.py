"""Geometry that the agents' rules and the world's measures both read: homogeneous transforms,
mass moments, convex hulls and the signed distance to a polygon's edge. Pure numpy; metres."""

from __future__ import annotations

import numpy as np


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


def edge_distance(footprint: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(B,) signed distance (m) of ``xy (B, 2)`` to the closest edge of the counter-clockwise
    convex ``footprint (P, 2)``: positive inside, negative outside (the chapter's D1, eq. 6)."""
    a, b = footprint, np.roll(footprint, -1, axis=0)
    edge = b - a
    rel = xy[:, None, :] - a[None]
    cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
    return (cross / np.linalg.norm(edge, axis=1)).min(axis=1)
