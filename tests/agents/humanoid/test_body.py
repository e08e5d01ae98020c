"""The HRP-2-like body model against the reference file's own checks."""

import numpy as np
import pytest

from evomas.agents.humanoid import body as H
from evomas.agents.humanoid.body_core import measure_rows

BODY = H.hrp2()


def test_the_table_has_30_joints_and_58_kg():
    assert len(BODY.names) == 30 and BODY.total_mass == pytest.approx(58.0)
    assert len(H.AGENTS) == 22 and len(set(H.AGENTS)) == 22
    assert (BODY.lower < BODY.upper).all()


def rotation(axis: int, q: np.ndarray) -> np.ndarray:
    """The reference's convention, written plainly: (..., 3, 3) rotations about a frame axis."""
    c, s = np.cos(q), np.sin(q)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out = np.zeros(np.shape(q) + (3, 3))
    out[..., axis, axis] = 1.0
    out[..., i, i] = out[..., j, j] = c
    out[..., i, j], out[..., j, i] = -s, s
    return out


def test_rotations_are_proper():
    q = np.linspace(-3, 3, 7)
    for axis in range(3):
        r = rotation(axis, q)
        np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(r), 1.0)
    np.testing.assert_allclose(rotation(2, np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_waist_frames_equal_the_plain_chain_of_4x4_products():
    q = np.random.default_rng(5).uniform(-2, 2, (10, 30))
    local = np.zeros((10, 30, 4, 4))
    for k in range(30):
        local[:, k, :3, :3] = rotation(int(BODY.axis[k]), q[:, k])
    local[..., :3, 3], local[..., 3, 3] = BODY.origin, 1.0
    chain = np.empty_like(local)
    for k, p in enumerate(BODY.parent):
        chain[:, k] = local[:, k] if p < 0 else chain[:, p] @ local[:, k]
    np.testing.assert_allclose(H.waist_frames(BODY, q), chain, atol=1e-12)


def test_half_sitting_matches_the_reference_checks():
    q = H.half_sitting(BODY)[None]
    frames = H.waist_frames(BODY, q)[0]
    for side, y in (("LLEG_JOINT5", 0.095), ("RLEG_JOINT5", -0.095)):
        sole = frames[BODY.index(side)][:3, :3] @ np.array(H.SOLE) + frames[BODY.index(side)][:3, 3]
        assert sole[1] == pytest.approx(y, abs=1e-9)
        assert -sole[2] == pytest.approx(0.648702, abs=2e-4)  # the waist height of S3
    com = H.centre_of_mass(BODY, q)[0]
    assert com[2] == pytest.approx(0.818, abs=0.005)  # the reference tuned the chest to about 0.818 m


def test_the_left_sole_is_the_origin_and_the_right_leg_copies_the_left():
    rng = np.random.default_rng(0)
    q22 = rng.uniform(-0.3, 0.3, (5, 22))
    q = H.full_posture(BODY, q22)
    for i in range(6):
        np.testing.assert_array_equal(q[:, BODY.index(f"RLEG_JOINT{i}")], q[:, BODY.index(f"LLEG_JOINT{i}")])
    assert (q[:, BODY.index("HEAD_JOINT0")] == 0).all() and (q[:, BODY.index("HEAD_JOINT1")] == 0).all()
    sole = H.sole_frame(BODY, q) @ H.waist_frames(BODY, q)[:, BODY.index("LLEG_JOINT5")]
    np.testing.assert_allclose(sole[:, :3, :3] @ H.SOLE + sole[:, :3, 3], 0.0, atol=1e-12)


def test_batched_kinematics_equal_one_by_one():
    q = np.random.default_rng(1).uniform(-0.5, 0.5, (4, 30))
    together = H.left_hand(BODY, q)
    for k in range(4):
        np.testing.assert_allclose(H.left_hand(BODY, q[k]), together[k:k + 1], atol=0, rtol=0)


def test_fk_and_com_agree_with_pinocchio_on_random_postures():
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(H.to_urdf(BODY), pin.JointModelFreeFlyer())
    data = model.createData()
    rng = np.random.default_rng(2)
    q = rng.uniform(BODY.lower, BODY.upper, (50, 30))
    frames = H.waist_frames(BODY, q)
    com = H.centre_of_mass_waist(BODY, q)
    for b in range(len(q)):
        q_pin = pin.neutral(model)
        for k, name in enumerate(BODY.names):
            q_pin[model.joints[model.getJointId(name)].idx_q] = q[b, k]
        pin.forwardKinematics(model, data, q_pin)
        for k, name in enumerate(BODY.names):
            np.testing.assert_allclose(data.oMi[model.getJointId(name)].homogeneous, frames[b, k], atol=1e-9)
        np.testing.assert_allclose(pin.centerOfMass(model, data, q_pin), com[b], atol=1e-9)
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(BODY.total_mass)


def test_the_compiled_measure_agrees_with_the_com_hand_and_frames():
    """evomas.agents.humanoid.body_core (the world's measure, compiled) against the numpy model above."""
    body = H.hrp2()
    q22 = np.random.default_rng(1).uniform(-0.5, 0.5, (20, len(H.AGENTS)))
    q = H.full_posture(body, q22)
    hand, com, right_sole, margin = np.empty((20, 3)), np.empty((20, 3)), np.empty((20, 3)), np.empty(20)
    coms, joints = np.empty((20, 31, 3)), np.empty((20, 31, 3))
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    measure_rows(body.core, square, q22, (hand, com, right_sole, margin, coms, joints))
    masses = H.link_masses(body)
    np.testing.assert_allclose(com, H.centre_of_mass(body, q), atol=1e-12)
    np.testing.assert_allclose((coms * masses[:, None]).sum(1) / masses.sum(), com, atol=1e-12)
    np.testing.assert_allclose(hand, H.left_hand(body, q), atol=1e-12)
    frames = H.sole_frame(body, q)[:, None] @ H.waist_frames(body, q)
    np.testing.assert_allclose(joints[:, :30], frames[..., :3, 3], atol=1e-12)
    np.testing.assert_allclose(right_sole, (frames[:, body.index("RLEG_JOINT5")] @ [*H.SOLE, 1.0])[:, :3], atol=1e-12)
    np.testing.assert_allclose(margin, 1.0 - np.abs(com[:, :2]).max(axis=1), atol=1e-12)
    alone = [np.empty(x.shape) for x in (hand, com, right_sole, margin, coms)]
    measure_rows(body.core, square, q22, (*alone, np.empty((20, 0, 3))))  # without the joints, for the kernel
    for got, full in zip(alone, (hand, com, right_sole, margin, coms), strict=True):
        np.testing.assert_array_equal(got, full)
