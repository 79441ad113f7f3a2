"""sim.ur_kinematics: UR DH forward kinematics (checked by hand) and inverse kinematics."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim import ur_kinematics as kin


@pytest.mark.parametrize("model", ["UR3e", "UR5e", "UR10e"])
def test_zero_configuration_by_hand(model):
    """At q = 0 a UR arm is stretched along -x: x = a2 + a3, y = -(d4 + d6), z = d1 - d5,
    tool z axis along -y (independent of the DH product)."""
    p = kin.UR_MODELS[model]
    t = kin.forward(np.zeros(6), model)
    np.testing.assert_allclose(t[:3, 3], [p.a[1] + p.a[2], -(p.d[3] + p.d[5]), p.d[0] - p.d[4]], atol=1e-12)
    np.testing.assert_allclose(t[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)


def test_base_joint_rotates_the_whole_arm_about_z():
    q = np.array([0.0, -1.2, 1.0, -0.5, 0.7, 0.3])
    t0 = kin.forward(q)
    q2 = q.copy()
    q2[0] += 0.4
    rz = np.eye(4)
    rz[:3, :3] = Rotation.from_euler("z", 0.4).as_matrix()
    np.testing.assert_allclose(kin.forward(q2), rz @ t0, atol=1e-12)


def test_inverse_kinematics_round_trip(rng):
    for _ in range(20):
        q = kin.HOME_Q + rng.uniform(-0.4, 0.4, 6)
        goal = kin.forward(q)
        sol = kin.inverse(goal, kin.HOME_Q)
        assert sol is not None
        np.testing.assert_allclose(kin.forward(sol), goal, atol=1e-9)


def test_unreachable_pose_has_no_solution():
    goal = kin.forward(kin.HOME_Q)
    goal[:3, 3] = [2.0, 0.0, 0.3]
    assert kin.inverse(goal, kin.HOME_Q) is None


def test_pose_vector_round_trip(rng):
    for _ in range(20):
        t = np.eye(4)
        t[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        t[:3, 3] = rng.uniform(-1, 1, 3)
        np.testing.assert_allclose(kin.matrix_from_pose_vector(kin.pose_vector(t)), t, atol=1e-12)


@pytest.mark.parametrize("model", ["UR3e", "UR5e", "UR10e"])
def test_closed_form_inverse_finds_the_configuration_and_only_true_solutions(rng, model):
    """Checked through forward kinematics (the DH product): every solution reproduces the
    pose, and the configuration the pose came from is among them."""
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 6)
        goal = kin.forward(q, model)
        sols = kin.inverse_all(goal, model)
        assert 1 <= len(sols) <= 8
        for s in sols:
            np.testing.assert_allclose(kin.forward(s, model), goal, atol=1e-9)
        wrapped = (sols - q + np.pi) % (2 * np.pi) - np.pi
        assert np.abs(wrapped).max(axis=1).min() < 1e-7


def test_inverse_keeps_the_seed_turn_within_the_joint_limits(rng):
    """A seed beyond pi (base at 5 rad, wrist at -5.5 rad) gets its own turn back, not the
    wrapped angle; a joint cannot leave +-2 pi."""
    q = np.array([5.0, -1.3, 1.4, -1.6 - 2 * np.pi + 2.0, -1.5, -5.5])
    for _ in range(10):
        seed = q + rng.uniform(-0.05, 0.05, 6)
        np.testing.assert_allclose(kin.inverse(kin.forward(q), seed), q, atol=1e-9)
    near_limit = kin.inverse(kin.forward(q), q + [1.5, 0, 0, 0, 0, 0])   # 6.5 rad is outside
    assert np.all(np.abs(near_limit) <= kin.JOINT_LIMIT_RAD)
    np.testing.assert_allclose(near_limit[0], 5.0, atol=1e-9)


def test_inverse_at_the_wrist_singularity_keeps_the_seed_wrist():
    q = np.array([0.3, -1.2, 1.5, -1.9, 0.0, 0.7])          # q5 = 0: q4 and q6 share one axis
    sol = kin.inverse(kin.forward(q), q)
    assert sol is not None
    np.testing.assert_allclose(kin.forward(sol), kin.forward(q), atol=1e-9)
    np.testing.assert_allclose(sol, q, atol=1e-7)
