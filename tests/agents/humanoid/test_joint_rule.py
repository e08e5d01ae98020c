"""The joint rule against the world's model and central finite differences (no network)."""

from __future__ import annotations

import numpy as np
import pytest

from evomas.agents.humanoid import body as hm
from evomas.agents.humanoid.joint_rule import ReachParams, body_cycle, stability_gamma
from evomas.agents.humanoid.joint_tree import agent_posture, hrp2_tree, planar_tree

BODY = hm.hrp2()
TREE = hrp2_tree(BODY)
PARAMS = ReachParams()


def random_postures(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = agent_posture(TREE, BODY, hm.half_sitting(BODY)) + rng.uniform(-0.3, 0.3, (n, len(TREE.agents)))
    return np.clip(q, TREE.lower, TREE.upper)


def cycle(q: np.ndarray, target: np.ndarray, tree=TREE):
    ones = np.ones(q.shape)
    return body_cycle(tree, PARAMS, q, np.broadcast_to(target, (len(q), 3)), ones, ones)


def test_the_agents_tree_sees_the_worlds_hand_and_centre_of_mass():
    q = random_postures(20, 0)
    glob = cycle(q, np.zeros(3)).glob
    full = hm.full_posture(BODY, q)
    assert np.abs(glob.hand - hm.left_hand(BODY, full)).max() < 1e-12
    assert np.abs(glob.com - hm.centre_of_mass(BODY, full)).max() < 1e-12


def central_difference(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    out = np.zeros(q.shape)
    for a in range(q.shape[1]):
        step = np.zeros(q.shape)
        step[:, a] = h
        out[:, a] = (f(q + step) - f(q - step)) / (2 * h)
    return out


@pytest.mark.parametrize("seed", [1, 2])
def test_each_agents_target_and_com_derivatives_match_central_differences(seed):
    q = random_postures(5, seed)
    target = np.array([0.35, 0.25, 0.9])
    got = cycle(q, target)
    centre = TREE.footprint_centre

    def eps_target(x):
        return np.linalg.norm(hm.left_hand(BODY, hm.full_posture(BODY, x)) - target, axis=1)

    def eps_com(x):
        return np.linalg.norm(hm.centre_of_mass(BODY, hm.full_posture(BODY, x))[:, :2] - centre, axis=1)

    np.testing.assert_allclose(got.g_target, central_difference(eps_target, q), atol=1e-7)
    np.testing.assert_allclose(got.g_com, central_difference(eps_com, q), atol=1e-7)
    # the right arm and the gripper do not move the hand; the right arm does move the COM
    right_arm = [TREE.agents.index(f"RARM_JOINT{i}") for i in range(7)]
    assert np.all(got.g_target[:, right_arm] == 0) and np.abs(got.g_com[:, right_arm]).max() > 1e-4


def test_gamma_is_one_at_the_footprint_centre_and_zero_at_its_edge():
    centre = TREE.footprint_centre
    edge_x = TREE.footprint[:, 0].max()
    com = np.array([[*centre, 0.8], [edge_x, centre[1], 0.8], [edge_x + 0.05, centre[1], 0.8],
                    [edge_x / 2, centre[1], 0.8]])
    np.testing.assert_allclose(stability_gamma(TREE, com), [1.0, 0.0, 0.0, 0.5], atol=1e-12)


def planar_jacobian(q: np.ndarray, lengths=(1.0, 1.0, 1.0)) -> np.ndarray:
    """(B, 2, 3) the analytic Jacobian of the 3R planar arm's end point."""
    cum = np.cumsum(q, axis=1)
    jac = np.zeros((len(q), 2, 3))
    for i in range(3):
        for j in range(i, 3):
            jac[:, 0, i] -= lengths[j] * np.sin(cum[:, j])
            jac[:, 1, i] += lengths[j] * np.cos(cum[:, j])
    return jac


def test_planar_eq5_derivative_equals_the_analytic_jacobian():
    tree = planar_tree()
    q = np.random.default_rng(3).uniform(-2, 2, (10, 3))
    target = np.array([0.5, 1.5, 0.0])
    got = cycle(q, target, tree)
    cum = np.cumsum(q, axis=1)
    hand = np.stack([np.cos(cum).sum(axis=1), np.sin(cum).sum(axis=1)], axis=1)
    np.testing.assert_allclose(got.glob.hand[:, :2], hand, atol=1e-12)
    diff = hand - target[:2]
    expected = np.einsum("bk,bki->bi", diff, planar_jacobian(q)) / np.linalg.norm(diff, axis=1)[:, None]
    np.testing.assert_allclose(got.g_target, expected, atol=1e-12)
    assert np.all(got.glob.gamma == 1.0) and np.all(got.g_com == 0.0)
