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
