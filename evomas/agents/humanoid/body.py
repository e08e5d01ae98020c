"""The HRP-2-like body: kinematics and masses (its sources: ``docs/design/humanoid.md``).

Conventions of the reference: x forward, y left, z up; at q = 0 every frame is parallel to
the waist frame; each joint's frame is ``parent * Trans(origin) * Rot(axis, q)``; a joint's
mass and COM belong to the link it moves, in its own frame. Batched over a leading axis:
``q (B, 30)`` radians in the table's order, transforms ``(B, 30, 4, 4)``.

The chapter's chain is rooted at the left sole, which stays on the floor: :func:`sole_frame`
gives everything in that frame (origin under the left ankle, on the ground). The right leg
copies the left leg's angles and the head stays at zero (:func:`full_posture`).

This is the body model only (the joint agents, the world process and the URDF export build on
it); it is checked against the half-sitting figures of its sources.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from evomas.agents.humanoid.body_core import BodyCore

# name, parent, origin xyz (m), axis, lower, upper (rad), mass (kg), COM in the joint frame (m)
_TABLE = [
    ("RLEG_JOINT0", "WAIST", (0, -0.06, 0), "z", -0.785398, 0.523599, 1.25, (0, 0, -0.02)),
    ("RLEG_JOINT1", "RLEG_JOINT0", (0, -0.035, 0), "x", -0.610865, 0.349066, 0.8, (0, 0, 0)),
    ("RLEG_JOINT2", "RLEG_JOINT1", (0, 0, 0), "y", -2.18166, 0.733038, 2.95, (0, 0, -0.15)),
    ("RLEG_JOINT3", "RLEG_JOINT2", (0, 0, -0.3), "y", -0.0349066, 2.61799, 2.0, (0, 0, -0.15)),
    ("RLEG_JOINT4", "RLEG_JOINT3", (0, 0, -0.3), "y", -1.309, 0.733038, 0.65, (0, 0, 0)),
    ("RLEG_JOINT5", "RLEG_JOINT4", (0, 0, 0), "x", -0.349066, 0.610865, 1.7, (0.015, 0, -0.07)),
    ("LLEG_JOINT0", "WAIST", (0, 0.06, 0), "z", -0.523599, 0.785398, 1.25, (0, 0, -0.02)),
    ("LLEG_JOINT1", "LLEG_JOINT0", (0, 0.035, 0), "x", -0.349066, 0.610865, 0.8, (0, 0, 0)),
    ("LLEG_JOINT2", "LLEG_JOINT1", (0, 0, 0), "y", -2.18166, 0.733038, 2.95, (0, 0, -0.15)),
    ("LLEG_JOINT3", "LLEG_JOINT2", (0, 0, -0.3), "y", -0.0349066, 2.61799, 2.0, (0, 0, -0.15)),
    ("LLEG_JOINT4", "LLEG_JOINT3", (0, 0, -0.3), "y", -1.309, 0.733038, 0.65, (0, 0, 0)),
    ("LLEG_JOINT5", "LLEG_JOINT4", (0, 0, 0), "x", -0.610865, 0.349066, 1.7, (0.015, 0, -0.07)),
    ("CHEST_JOINT0", "WAIST", (0.032, 0, 0.3507), "z", -0.785398, 0.785398, 2.0, (0, 0, 0)),
    ("CHEST_JOINT1", "CHEST_JOINT0", (0, 0, 0), "y", -0.0872665, 1.0472, 18.3, (-0.04, 0, 0.16)),
    ("HEAD_JOINT0", "CHEST_JOINT1", (-0.007, 0, 0.2973), "z", -0.785398, 0.78539, 0.4, (0, 0, 0)),
    ("HEAD_JOINT1", "HEAD_JOINT0", (0, 0, 0), "y", -0.523599, 0.785398, 2.1, (0.01, 0, 0.08)),
    ("RARM_JOINT0", "CHEST_JOINT1", (0.008, -0.25, 0.181), "y", -3.14159, 1.0472, 0.8, (0, 0, 0)),
    ("RARM_JOINT1", "RARM_JOINT0", (0, 0, 0), "x", -1.65806, 0.174533, 0.6, (0, 0, -0.05)),
    ("RARM_JOINT2", "RARM_JOINT1", (0, 0, 0), "z", -1.6057, 1.6057, 1.4, (0, 0, -0.15)),
    ("RARM_JOINT3", "RARM_JOINT2", (0, 0, -0.25), "y", -2.3911, 0.0349066, 1.0, (0, 0, -0.12)),
    ("RARM_JOINT4", "RARM_JOINT3", (0, 0, -0.25), "z", -1.6057, 1.6057, 0.4, (0, 0, 0)),
    ("RARM_JOINT5", "RARM_JOINT4", (0, 0, 0), "y", -1.6057, 1.6057, 0.5, (0, 0, -0.05)),
    ("RARM_JOINT6", "RARM_JOINT5", (0, -0.03, -0.06), "x", -1.0, 1.0, 0.3, (0, 0, -0.06)),
    ("LARM_JOINT0", "CHEST_JOINT1", (0.008, 0.25, 0.181), "y", -3.14159, 1.0472, 0.8, (0, 0, 0)),
    ("LARM_JOINT1", "LARM_JOINT0", (0, 0, 0), "x", -0.174533, 1.65806, 0.6, (0, 0, -0.05)),
    ("LARM_JOINT2", "LARM_JOINT1", (0, 0, 0), "z", -1.6057, 1.6057, 1.4, (0, 0, -0.15)),
    ("LARM_JOINT3", "LARM_JOINT2", (0, 0, -0.25), "y", -2.3911, 0.0349066, 1.0, (0, 0, -0.12)),
    ("LARM_JOINT4", "LARM_JOINT3", (0, 0, -0.25), "z", -1.6057, 1.6057, 0.4, (0, 0, 0)),
    ("LARM_JOINT5", "LARM_JOINT4", (0, 0, 0), "y", -1.6057, 1.6057, 0.5, (0, 0, -0.05)),
    ("LARM_JOINT6", "LARM_JOINT5", (0, 0.03, -0.06), "x", -1.0, 1.0, 0.3, (0, 0, -0.06)),
]
WAIST_MASS, WAIST_COM = 6.5, (0.0, 0.0, 0.05)
SOLE = (0.0, 0.0, -0.105)          # in each JOINT5 frame (S1, S3)
SOLE_SIZE = (0.2172, 0.138)        # length along x, width along y (S1)
LEFT_HAND = (0.0, 0.0, -0.17)      # in the LARM_JOINT5 frame (EST)
HALF_SITTING_LEG = (0.0, 0.0, -0.453786, 0.872665, -0.418879, 0.0)
HALF_SITTING_ARM = (0.261799, -0.17453, 0.0, -0.523599, 0.0, 0.0, 0.1)


@dataclass(frozen=True)
class Body:
    """The model as arrays: ``parent (30,)`` (-1: the waist), ``origin (30, 3)``, ``axis (30,)``
    (0, 1, 2 for x, y, z), ``lower``/``upper (30,)``, ``mass (30,)``, ``com (30, 3)``."""

    names: tuple[str, ...]
    parent: np.ndarray
    origin: np.ndarray
    axis: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    mass: np.ndarray
    com: np.ndarray

    def index(self, name: str) -> int:
        return self.names.index(name)

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum() + WAIST_MASS)

    @cached_property
    def core(self) -> BodyCore:
        """The body as :func:`evomas.agents.humanoid.body_core.measure_rows` reads it (built once)."""
        return _core(self)


def hrp2() -> Body:
    """The 30-joint body of the reference table."""
    names = tuple(row[0] for row in _TABLE)
    parent = np.array([names.index(row[1]) if row[1] != "WAIST" else -1 for row in _TABLE])
    def column(i: int, dtype=float) -> np.ndarray:
        return np.array([row[i] for row in _TABLE], dtype)

    axis = np.array(["xyz".index(row[3]) for row in _TABLE])
    return Body(names, parent, column(2), axis, column(4), column(5), column(6), column(7))


def _chain(body: Body, q: np.ndarray) -> tuple[list[list[np.ndarray]], list[np.ndarray]]:
    """Every joint frame in the waist frame as contiguous pieces: per joint, the three columns
    of its rotation and its origin, each (B, 3).

    ``child = parent . Trans(origin) . Rot(axis, q)`` written out: a rotation about one frame
    axis only mixes two columns of the parent's rotation, so a joint costs a few products of
    (B, 3) arrays instead of a stacked 4x4 matrix product (the batch kernel's hot path)."""
    q = np.atleast_2d(q)
    eye = [np.broadcast_to(np.eye(3)[:, m], (len(q), 3)) for m in range(3)]
    cols: list[list[np.ndarray]] = []
    trans: list[np.ndarray] = []
    for k, p in enumerate(body.parent):
        i, j = [(1, 2), (2, 0), (0, 1)][int(body.axis[k])]
        c, s = np.cos(q[:, k])[:, None], np.sin(q[:, k])[:, None]
        rp = eye if p < 0 else cols[p]
        r = list(rp)
        r[i], r[j] = c * rp[i] + s * rp[j], c * rp[j] - s * rp[i]
        cols.append(r)
        trans.append(np.broadcast_to(body.origin[k], (len(q), 3)) if p < 0 else _at(rp, trans[p], body.origin[k]))
    return cols, trans


def _at(cols: list[np.ndarray], origin: np.ndarray, point) -> np.ndarray:
    """(B, 3) a point given in a frame (its rotation's columns and origin), in the outer frame."""
    return origin + sum(cols[m] * point[m] for m in range(3) if point[m])


def waist_frames(body: Body, q: np.ndarray) -> np.ndarray:
    """(B, 30, 4, 4) every joint frame in the waist frame (parents come first in the table)."""
    cols, trans = _chain(body, q)
    out = np.zeros((len(trans[0]), len(body.names), 4, 4))
    for m in range(3):
        out[..., :3, m] = np.stack([r[m] for r in cols], axis=1)
    out[..., :3, 3] = np.stack(trans, axis=1)
    out[..., 3, 3] = 1.0
    return out


def full_posture(body: Body, q22: np.ndarray) -> np.ndarray:
    """(B, 30) angles from the chapter's 22 agents: the right leg copies the left, head at 0.

    ``q22 (B, 22)`` is ordered as :data:`AGENTS`.
    """
    q22 = np.atleast_2d(q22)
    q = np.zeros((len(q22), len(body.names)))
    for k, name in enumerate(AGENTS):
        q[:, body.index(name)] = q22[:, k]
    for i in range(6):
        q[:, body.index(f"RLEG_JOINT{i}")] = q[:, body.index(f"LLEG_JOINT{i}")]
    return q


# The 22 agents, from the left sole to the left hand, then the left gripper and the right arm.
AGENTS = tuple([f"LLEG_JOINT{i}" for i in range(5, -1, -1)] + ["CHEST_JOINT0", "CHEST_JOINT1"]
               + [f"LARM_JOINT{i}" for i in range(6)] + ["LARM_JOINT6"] + [f"RARM_JOINT{i}" for i in range(7)])


def _point(frame: np.ndarray, p) -> np.ndarray:
    return frame[..., :3, :3] @ np.asarray(p, float) + frame[..., :3, 3]


def sole_frame(body: Body, q: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
    """(B, 4, 4) the waist in the left-sole frame (origin on the ground under the left ankle);
    ``frames`` are the posture's :func:`waist_frames` if already computed."""
    frames = waist_frames(body, q) if frames is None else frames
    sole = frames[:, body.index("LLEG_JOINT5")].copy()
    sole[:, :3, 3] = _point(sole, SOLE)
    return np.linalg.inv(sole)


def centre_of_mass_waist(body: Body, q: np.ndarray) -> np.ndarray:
    """(B, 3) whole-body centre of mass in the waist frame, waist link included."""
    frames = waist_frames(body, q)
    points = np.einsum("bkij,kj->bki", frames[..., :3, :3], body.com) + frames[..., :3, 3]
    moment = (points * body.mass[None, :, None]).sum(axis=1) + WAIST_MASS * np.asarray(WAIST_COM)
    return moment / body.total_mass


def centre_of_mass(body: Body, q: np.ndarray) -> np.ndarray:
    """(B, 3) whole-body centre of mass in the left-sole frame, waist link included."""
    com_waist = centre_of_mass_waist(body, q)
    w = sole_frame(body, q)
    return np.einsum("bij,bj->bi", w[:, :3, :3], com_waist) + w[:, :3, 3]


def link_masses(body: Body) -> np.ndarray:
    """(31,) the masses of the measured links' ``coms`` (kg; the waist last)."""
    return np.append(body.mass, WAIST_MASS)


def _core(body: Body) -> BodyCore:
    """The body as :func:`evomas.agents.humanoid.body_core.measure_rows` reads it, driven by the 22 agents of
    :data:`AGENTS` (the right leg copies the left, the head stays at zero: :func:`full_posture`)."""
    def source(name: str) -> int:
        name = name.replace("RLEG", "LLEG")
        return AGENTS.index(name) if name in AGENTS else -1

    return BodyCore(body.parent, body.origin, body.axis, body.com, link_masses(body), np.asarray(WAIST_COM, float),
                    np.array([source(n) for n in body.names]), body.index("LLEG_JOINT5"), body.index("RLEG_JOINT5"),
                    body.index("LARM_JOINT5"), np.asarray(SOLE, float), np.asarray(LEFT_HAND, float))


def left_hand(body: Body, q: np.ndarray) -> np.ndarray:
    """(B, 3) the left-hand point in the left-sole frame."""
    hand = _point(waist_frames(body, q)[:, body.index("LARM_JOINT5")], LEFT_HAND)
    w = sole_frame(body, q)
    return np.einsum("bij,bj->bi", w[:, :3, :3], hand) + w[:, :3, 3]


def half_sitting(body: Body) -> np.ndarray:
    """(30,) the half-sitting posture of S3."""
    q = np.zeros(len(body.names))
    for i in range(6):
        q[body.index(f"RLEG_JOINT{i}")] = q[body.index(f"LLEG_JOINT{i}")] = HALF_SITTING_LEG[i]
    for i in range(7):
        q[body.index(f"RARM_JOINT{i}")] = HALF_SITTING_ARM[i]
        q[body.index(f"LARM_JOINT{i}")] = HALF_SITTING_ARM[i] * (-1 if i == 1 else 1)
    return q


def _link(name: str, mass: float, com) -> str:
    x, y, z = com
    # FK and COM need mass and COM only; a small diagonal inertia keeps URDF readers happy.
    return (f'  <link name="{name}"><inertial><origin xyz="{x} {y} {z}" rpy="0 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>')


def to_urdf(body: Body) -> str:
    """The model as a URDF string: link ``WAIST`` and one link per joint, named like the joint."""
    parts = ['<?xml version="1.0"?>', '<robot name="hrp2_like">', _link("WAIST", WAIST_MASS, WAIST_COM)]
    for k, name in enumerate(body.names):
        parent = "WAIST" if body.parent[k] < 0 else f"{body.names[body.parent[k]]}_LINK"
        axis = " ".join("1" if i == body.axis[k] else "0" for i in range(3))
        x, y, z = body.origin[k]
        parts.append(_link(f"{name}_LINK", float(body.mass[k]), body.com[k]))
        parts.append(f'  <joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{name}_LINK"/>'
                     f'<origin xyz="{x} {y} {z}" rpy="0 0 0"/><axis xyz="{axis}"/>'
                     f'<limit lower="{body.lower[k]}" upper="{body.upper[k]}" effort="100" velocity="10"/></joint>')
    parts.append("</robot>")
    return "\n".join(parts)
