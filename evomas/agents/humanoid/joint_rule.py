"""The joint agent's rule (chapter figure 8, eqs. 3-6), written once over a batch axis.

Per tick, for node k of a :class:`~evomas.agents.humanoid.joint_tree.JointTree` (batch B, homogeneous 4x4):

1. :func:`local`: its transform ``i-1T_i`` and ``d(i-1T_i)/dq_i`` from its own encoder.
2. Up wave (leaves to root), :func:`node_up`: from its children's :class:`Up` messages, its
   subtree's mass moment ``H_i = [sum m c; sum m]`` in its own frame and ``iT_n`` (its frame to
   the hand); it sends its parent ``i-1T_i . H_i`` and the hand point ``i-1P_n = i-1T_i . iP_n``
   (the translation column of ``i-1T_n``, all that eq. 5 reads of it).
3. The root, :func:`root_global`, now holds the whole body: the hand ``P_n``, the centre of mass
   and gamma; these travel down with the frames. (The up wave needs only the subtree's
   encoders, so it goes first; the COM is a global sum, and one up plus one down wave is the
   least that gets it to every agent at the tick it belongs to.)
4. Down wave, :func:`node_down`: ``0T_i = 0T_{i-1} . i-1T_i`` to its children; then
   :func:`node_gradients`: eq. 5 ``dP_n/dq_i = 0T_{i-1} . d(i-1T_i)/dq_i . iT_n . X0`` into the
   corrected eq. 4 ``d eps/dq_i = (P_n - P_T) . dP_n/dq_i / eps`` (the printed sign is opposite),
   and the same
   product for the COM, ``dC/dq_i = (0T_{i-1} . d(i-1T_i)/dq_i . H_i)[:3] / M`` (the reference's
   subtree mass moment), into ``d eps_COM/dq_i`` on the floor plane.
5. :func:`command`: eq. 6, ``dq_i = -K_s (gamma a_T g_T + (1 - gamma) a_COM g_COM)`` in rad/s,
   with the corrected ``gamma = D1 / (D1 + D2)`` clamped to [0, 1].

An agent hosting several nodes (a left-leg joint and the right-leg joint copying it) sums
their gradients in node order. The node steps are compiled (:mod:`evomas.agents.humanoid.joint_core`); the
functions here are their shells over a batch axis, which the actors call with a batch of
one, node by node. :func:`body_cycle` runs every node of every body in one compiled call
(:func:`evomas.agents.humanoid.joint_core.body_cycle_rows`, the batch kernel's cycle) through the same steps.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from evomas.agents.humanoid import joint_core as core
from evomas.agents.humanoid.joint_tree import JointTree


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
    """What node k sends its parent: ``moment (B, 4)`` its subtree's mass moment and ``hand
    (B, 4)`` the hand point (homogeneous; zero off the hand path), both in the parent's frame,
    and ``local (B, 4, 4)`` its own transform (kept by neighbours for healing)."""

    moment: np.ndarray
    hand: np.ndarray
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
    host's angle ``q (B,)`` rad (figure 8: each agent from its own encoder)."""
    q = np.asarray(q, float)
    t, dt, c = np.zeros((len(q), 4, 4)), np.zeros((len(q), 4, 4)), tree.core
    for b in range(len(q)):
        core.local_one(int(tree.axis[k]), (c.pre, c.post), k, tree.sign[k] * q[b], tree.sign[k], (t, dt), b)
    return t, dt


def node_up(tree: JointTree, k: int, t: np.ndarray, child_ups: Sequence[Up]
            ) -> tuple[Up, np.ndarray, np.ndarray]:
    """Node k's up message, subtree moment ``H_i (B, 4)`` and hand point ``iP_n (B, 4)`` in its
    own frame. ``child_ups`` are its children's messages in :meth:`JointTree.children` order."""
    subtree = np.broadcast_to(tree.link[k], (len(t), 4)).copy()
    for up in child_ups:
        subtree = subtree + up.moment
    if k == tree.hand_node:
        to_hand = np.broadcast_to(tree.hand_point, (len(t), 4)).copy()
    else:
        path = [up for c, up in zip(tree.children(k), child_ups, strict=True) if tree.on_path(c)]
        to_hand = path[0].hand if path else np.zeros((len(t), 4))
    moment, hand = np.empty((len(t), 4)), np.empty((len(t), 4))
    for b in range(len(t)):
        core.up_one(int(tree.axis[k]), t, subtree, to_hand, tree.on_path(k), moment, hand, b)
    return Up(moment, hand, t), subtree, to_hand


def stability_gamma(tree: JointTree, com: np.ndarray) -> np.ndarray:
    """(B,) the corrected eq. 6 ratio ``D1 / (D1 + D2)`` in [0, 1]: 1 at the footprint's centre,
    0 on or beyond its edge (1 everywhere for a body without stability term)."""
    return np.array([core.gamma_one(tree.footprint, tree.footprint_centre, tree.stability, x, y)
                     for x, y in np.asarray(com, float)[:, :2]])


def root_global(tree: JointTree, params: ReachParams, root_up: Up, target: np.ndarray) -> Global:
    """The root's sums: hand ``P_n``, COM, gamma and "reached" for the target ``(B, 3)``."""
    target = np.asarray(target, float)
    b = len(target)
    hand, com, gamma, reached = np.empty((b, 3)), np.empty((b, 3)), np.empty(b), np.empty(b, bool)
    base = (tree.root_moment, tree.footprint, tree.footprint_centre, tree.stability)
    for i in range(b):
        gamma[i], reached[i] = core.global_one(base, params.reached, (root_up.moment, root_up.hand), i,
                                               (target, hand, com), i)
    return Global(target, hand, com, gamma, reached)


def node_down(tree: JointTree, k: int, parent_frame: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Node k's ``0T_i = 0T_{i-1} . i-1T_i`` (B, 4, 4), sent to its children."""
    frame = np.empty(t.shape)
    for b in range(len(t)):
        core.down_one(int(tree.axis[k]), parent_frame, b, t, b, frame)
    return frame


def node_gradients(tree: JointTree, k: int, parent_frame: np.ndarray, dt: np.ndarray, subtree: np.ndarray,
                   to_hand: np.ndarray, glob: Global) -> tuple[np.ndarray, np.ndarray]:
    """Node k's ``d eps_Target/dq`` (eqs. 4-5, corrected sign) and ``d eps_COM/dq`` (B,) in m/rad."""
    c = tree.core
    both = np.array([core.gradients_one(int(tree.axis[k]), (tree.on_path(k), c.stability), c.total_mass,
                                        (parent_frame, b), dt, (subtree, to_hand), b,
                                        core.directions(c.footprint_centre, glob.hand, glob.target, glob.com, b))
                     for b in range(len(dt))])
    return both[:, 0], both[:, 1]


def command(params: ReachParams, alpha_target: np.ndarray, alpha_com: np.ndarray, glob: Global,
            g_target: np.ndarray, g_com: np.ndarray) -> np.ndarray:
    """Eq. 6: the speed command (rad/s) of one agent ``(B,)`` or of a whole body ``(B, A)``, from
    its coefficients and gradients of that shape; zero once the target is reached."""
    g_target = np.asarray(g_target, float)
    if g_target.ndim == 1 and all(np.shape(x) == g_target.shape for x in (alpha_target, alpha_com, g_com)):
        # an agent's (B,), the actors' batch of one: a plain loop, a quarter of the generic walk's cost
        return np.array([core.command_one(params.speed, params.max_speed, glob.gamma[b], glob.reached[b],
                                          alpha_target[b], g_target[b], alpha_com[b], g_com[b])
                         for b in range(len(g_target))])
    at, ac, gc = (np.broadcast_to(x, g_target.shape) for x in (alpha_target, alpha_com, g_com))
    out = np.empty(g_target.shape)
    for index in np.ndindex(g_target.shape):
        out[index] = core.command_one(params.speed, params.max_speed, glob.gamma[index[0]], glob.reached[index[0]],
                                      at[index], g_target[index], ac[index], gc[index])
    return out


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
    b, a = q.shape
    target = np.ascontiguousarray(np.broadcast_to(target, (b, 3)), float)
    dq, g_target, g_com = np.empty((b, a)), np.empty((b, a)), np.empty((b, a))
    hand, com, gamma, reached = np.empty((b, 3)), np.empty((b, 3)), np.empty(b), np.empty(b, bool)
    given = core.CycleInputs(np.ascontiguousarray(q, float), target, _rows(alpha_target, q.shape),
                             _rows(alpha_com, q.shape))
    out = core.CycleOutputs(dq, hand, com, gamma, reached, g_target, g_com)
    core.body_cycle_rows(tree.core, core.CycleGains(params.speed, params.reached, params.max_speed), given, out)
    return Cycle(dq, Global(target, hand, com, gamma, reached), g_target, g_com)


def _rows(x: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(x, shape), float)
