"""The joint agent's rule (chapter figure 8, eqs. 3-6), written once over a batch axis.

Per tick, for node k of a :class:`~agents.joint_tree.JointTree` (batch B, homogeneous 4x4):

1. :func:`local`: its transform ``i-1T_i`` and ``d(i-1T_i)/dq_i`` from its own encoder.
2. Up wave (leaves to root), :func:`node_up`: from its children's :class:`Up` messages, its
   subtree's mass moment ``H_i = [sum m c; sum m]`` in its own frame and ``iT_n`` (its frame to
   the hand); it sends its parent ``i-1T_i . H_i`` and ``i-1T_n = i-1T_i . iT_n``.
3. The root, :func:`root_global`, now holds the whole body: the hand ``P_n``, the centre of mass
   and gamma; these travel down with the frames. (The up wave needs only the subtree's
   encoders, so it goes first; the COM is a global sum, and one up plus one down wave is the
   least that gets it to every agent at the tick it belongs to.)
4. Down wave, :func:`node_down`: ``0T_i = 0T_{i-1} . i-1T_i`` to its children; then
   :func:`node_gradients`: eq. 5 ``dP_n/dq_i = 0T_{i-1} . d(i-1T_i)/dq_i . iT_n . X0`` into the
   corrected eq. 4 ``d eps/dq_i = (P_n - P_T) . dP_n/dq_i / eps`` (DESIGN section 8), and the same
   product for the COM, ``dC/dq_i = (0T_{i-1} . d(i-1T_i)/dq_i . H_i)[:3] / M`` (the reference's
   subtree mass moment), into ``d eps_COM/dq_i`` on the floor plane.
5. :func:`command`: eq. 6, ``dq_i = -K_s (gamma a_T g_T + (1 - gamma) a_COM g_COM)`` in rad/s,
   with the corrected ``gamma = D1 / (D1 + D2)`` clamped to [0, 1].

An agent hosting several nodes (a left-leg joint and the right-leg joint copying it) sums
their gradients in node order. :func:`body_cycle` runs every node of the body in one call:
that is the batch kernel's cycle, and the actors call the same functions node by node.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agents.geometry import edge_distance
from agents.joint_tree import JointTree


@dataclass(frozen=True)
class ReachParams:
    """Settings of the rule. ``speed`` is the chapter's K_s (1/s): a joint's speed is
    ``speed * alpha * gradient`` (rad/s, gradients in m/rad). The command stops once the hand
    is within ``reached`` (m) of the target: the gradient of a distance keeps its size near
    zero, so a fixed step would chatter there. ``max_speed`` (rad/s) caps each joint."""

    speed: float = 2.0
    reached: float = 0.01
    max_speed: float = 3.0


@dataclass(frozen=True)
class Up:
    """What node k sends its parent: ``moment (B, 4)`` its subtree's mass moment and
    ``chain (B, 4, 4)`` its frame's transform to the hand (zero off the hand path), both in the
    parent's frame, and ``local (B, 4, 4)`` its own transform (kept by neighbours for healing)."""

    moment: np.ndarray
    chain: np.ndarray
    local: np.ndarray


@dataclass(frozen=True)
class Global:
    """The root's view after the up wave, sent down with the frames: ``target``, ``hand``,
    ``com (B, 3)`` in m (root frame), ``gamma (B,)``, ``reached (B,)`` bool."""

    target: np.ndarray
    hand: np.ndarray
    com: np.ndarray
    gamma: np.ndarray
    reached: np.ndarray


def local(tree: JointTree, k: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Node k's ``i-1T_i = pre . Rot(axis, sign q) . post`` and ``d(i-1T_i)/dq`` (B, 4, 4) at its
    host's angle ``q (B,)`` rad (figure 8: each agent from its own encoder).

    The transform is affine in the angle's cosine and sine (:attr:`JointTree.affine`), so
    both come out of one (B, 3) x (3, 16) product each instead of stacked 4x4 products (the
    kernel's hot path)."""
    angle = tree.sign[k] * np.asarray(q, float)
    cos_sin_one = np.ones((len(angle), 3))
    np.cos(angle, out=cos_sin_one[:, 0])
    np.sin(angle, out=cos_sin_one[:, 1])
    t = cos_sin_one @ tree.affine[k]
    return t.reshape(-1, 4, 4), (cos_sin_one[:, :2] @ tree.affine_derivative[k]).reshape(-1, 4, 4)


def node_up(tree: JointTree, k: int, t: np.ndarray, child_ups: Sequence[Up]
            ) -> tuple[Up, np.ndarray, np.ndarray]:
    """Node k's up message, subtree moment ``H_i (B, 4)`` and ``iT_n (B, 4, 4)``.

    ``child_ups`` are its children's messages in :meth:`JointTree.children` order.
    """
    subtree = np.broadcast_to(tree.link[k], (len(t), 4)).copy()
    for up in child_ups:
        subtree = subtree + up.moment
    if k == tree.hand_node:
        to_hand = np.broadcast_to(_point_frame(tree.hand_point), t.shape).copy()
    else:
        path = [up for c, up in zip(tree.children(k), child_ups, strict=True) if tree.on_path(c)]
        to_hand = path[0].chain if path else np.zeros_like(t)
    chain = t @ to_hand if tree.on_path(k) else np.zeros_like(t)
    return Up(np.einsum("bij,bj->bi", t, subtree), chain, t), subtree, to_hand


def _point_frame(point: np.ndarray) -> np.ndarray:
    frame = np.eye(4)
    frame[:, 3] = point
    return frame


def stability_gamma(tree: JointTree, com: np.ndarray) -> np.ndarray:
    """(B,) the corrected eq. 6 ratio ``D1 / (D1 + D2)`` in [0, 1]: 1 at the footprint's centre,
    0 on or beyond its edge (1 everywhere for a body without stability term)."""
    if not tree.stability:
        return np.ones(len(com))
    d1 = np.maximum(edge_distance(tree.footprint, com[:, :2]), 0.0)
    d2 = np.linalg.norm(com[:, :2] - tree.footprint_centre, axis=1)
    total = d1 + d2
    return np.where(total > 0, d1 / np.where(total > 0, total, 1.0), 0.0)


def root_global(tree: JointTree, params: ReachParams, root_up: Up, target: np.ndarray) -> Global:
    """The root's sums: hand ``P_n``, COM, gamma and "reached" for the target ``(B, 3)``."""
    total = tree.root_moment + root_up.moment
    mass = np.where(total[:, 3] > 0, total[:, 3], 1.0)
    com = total[:, :3] / mass[:, None]
    hand = root_up.chain[:, :3, 3].copy()
    target = np.asarray(target, float)
    reached = np.linalg.norm(hand - target, axis=1) < params.reached
    return Global(target, hand, com, stability_gamma(tree, com), reached)


def node_down(parent_frame: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``0T_i = 0T_{i-1} . i-1T_i`` (B, 4, 4), sent to the node's children."""
    return parent_frame @ t


def _along(diff: np.ndarray, derivative: np.ndarray) -> np.ndarray:
    """``diff . derivative / |diff|`` per row (0 where ``diff`` is zero)."""
    norm = np.sqrt(np.einsum("bi,bi->b", diff, diff))
    return np.where(norm > 0, np.einsum("bi,bi->b", diff, derivative) / np.where(norm > 0, norm, 1.0), 0.0)


def node_gradients(tree: JointTree, k: int, parent_frame: np.ndarray, dt: np.ndarray, subtree: np.ndarray,
                   to_hand: np.ndarray, glob: Global) -> tuple[np.ndarray, np.ndarray]:
    """Node k's ``d eps_Target/dq`` (eqs. 4-5, corrected sign) and ``d eps_COM/dq`` (B,) in m/rad."""
    # Only positions are needed, not 4x4 products: ``0T_{i-1} . dT_i`` applied to the hand
    # point (eq. 5) and to the subtree's mass moment, both vectors in one stacked product.
    on_path, stability = tree.on_path(k), tree.stability
    g_target, g_com = np.zeros(len(dt)), np.zeros(len(dt))
    if not (on_path or stability):
        return g_target, g_com
    vectors = np.empty((len(dt), 4, on_path + stability))
    if on_path:
        vectors[:, :, 0] = to_hand[:, :, 3]
    if stability:
        vectors[:, :, -1] = subtree
    moved = parent_frame[:, :3] @ (dt @ vectors)
    if on_path:
        g_target = _along(glob.hand - glob.target, moved[..., 0])
    if stability:
        g_com = _along(glob.com[:, :2] - tree.footprint_centre, moved[:, :2, -1] / tree.total_mass)
    return g_target, g_com


def command(params: ReachParams, alpha_target: np.ndarray, alpha_com: np.ndarray, glob: Global,
            g_target: np.ndarray, g_com: np.ndarray) -> np.ndarray:
    """Eq. 6: the joint speed command, (B,) or (B, A) rad/s; zero once the target is reached."""
    extra = (1,) * (np.ndim(g_target) - 1)  # one agent (B,) or a whole body (B, A)
    gamma, reached = glob.gamma.reshape(-1, *extra), glob.reached.reshape(-1, *extra)
    dq = -params.speed * (gamma * alpha_target * g_target + (1.0 - gamma) * alpha_com * g_com)
    return np.where(reached, 0.0, np.clip(dq, -params.max_speed, params.max_speed))


@dataclass(frozen=True)
class Cycle:
    """One tick of the whole body: ``dq (B, A)`` rad/s, the root's :class:`Global` and every
    agent's gradients ``g_target``, ``g_com (B, A)`` m/rad."""

    dq: np.ndarray
    glob: Global
    g_target: np.ndarray
    g_com: np.ndarray


def body_cycle(tree: JointTree, params: ReachParams, q: np.ndarray, target: np.ndarray,
               alpha_target: np.ndarray, alpha_com: np.ndarray) -> Cycle:
    """Every agent's command for angles ``q (B, A)``, targets ``(B, 3)``, coefficients ``(B, A)``."""
    n = len(tree.nodes)
    locals_ = [local(tree, k, q[:, tree.host[k]]) for k in range(n)]
    ups: list[Up | None] = [None] * n
    inner: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n
    for k in range(n - 1, -1, -1):
        ups[k], *rest = node_up(tree, k, locals_[k][0], [ups[c] for c in tree.children(k)])
        inner[k] = tuple(rest)
    glob = root_global(tree, params, ups[0], target)
    frames: list[np.ndarray | None] = [None] * n
    g_t, g_c = np.zeros(q.shape), np.zeros(q.shape)
    for k in range(n):
        parent = np.broadcast_to(np.eye(4), (len(q), 4, 4)) if tree.parent[k] < 0 else frames[tree.parent[k]]
        frames[k] = node_down(parent, locals_[k][0])
        gt, gc = node_gradients(tree, k, parent, locals_[k][1], *inner[k], glob)
        g_t[:, tree.host[k]] += gt
        g_c[:, tree.host[k]] += gc
    return Cycle(command(params, alpha_target, alpha_com, glob, g_t, g_c), glob, g_t, g_c)
