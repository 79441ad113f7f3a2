"""UR5e kinematics: FK against the published DH chain computed independently, analytic IK
round trip over random reachable poses, joint limits, cell frames, camera-body clearance."""
import numpy as np
import pytest

from planner import kinematics as K
from planner.geometry import invert, matrix_from_pose6


def _fk_reference(q):
    """Independent FK: UR5e DH in metres with 3x3 rotations + vectors (not the 4x4 code path)."""
    d = [0.1625, 0, 0, 0.1333, 0.0997, 0.0996]
    a = [0, -0.425, -0.3922, 0, 0, 0]
    al = [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]
    R, p = np.eye(3), np.zeros(3)
    for i in range(6):
        cz, sz = np.cos(q[i]), np.sin(q[i])
        Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        ca, sa = np.cos(al[i]), np.sin(al[i])
        Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
        p = p + R @ (np.array([0, 0, d[i]]) + Rz @ np.array([a[i], 0, 0]))
        R = R @ Rz @ Rx
    return R, p * 1000.0


def test_forward_matches_reference(rng):
    for q in rng.uniform(-np.pi, np.pi, (50, 6)):
        T = K.forward(q)
        R, p = _fk_reference(q)
        assert np.allclose(T[:3, :3], R, atol=1e-12)
        assert np.allclose(T[:3, 3], p, atol=1e-9)


def test_forward_home_zero():
    # all joints zero: flange at x = a2 + a3, y = -(d4 + d6), z = d1 - d5 (UR DH)
    T = K.forward(np.zeros(6))
    assert np.allclose(T[:3, 3], [-425.0 - 392.2, -(133.3 + 99.6), 162.5 - 99.7], atol=1e-9)


def test_ik_round_trip_random_reachable(rng):
    n_sol = []
    for q in rng.uniform(-np.pi, np.pi, (300, 6)):
        T = K.forward(q)
        S = K.inverse(T)
        n_sol.append(len(S))
        assert len(S) >= 1
        for s in S:                                 # every solution reproduces the pose
            Ts = K.forward(s)
            assert np.allclose(Ts[:3, 3], T[:3, 3], atol=1e-6)
            assert np.allclose(Ts[:3, :3], T[:3, :3], atol=1e-9)
        dq = np.abs((S - q + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        assert dq.min() < 1e-6                      # the generating configuration is among them
    assert max(n_sol) == 8 and np.mean(n_sol) > 6


def test_unreachable_pose_has_no_solution():
    T = np.eye(4)
    T[:3, 3] = [2000.0, 0, 0]                     # beyond the 850 mm reach
    assert len(K.inverse(T)) == 0
    ok, sols = K.reachable(K.Cell(), invert(T))
    assert not ok and sols.shape == (0, 6)


def test_joint_limits_filter(rng):
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.57, 0.2])
    T = K.forward(q)
    arm = K.Arm(q_min=(-np.pi,) * 2 + (-0.1,) + (-np.pi,) * 3, q_max=(np.pi,) * 6)
    inside = K.solutions_within_limits(T, arm)
    assert len(inside) < len(K.inverse(T))
    assert np.all(K.within_limits(inside, arm))


def test_bad_dh_rejected():
    with pytest.raises(ValueError, match="UR-type"):
        K.Arm(alpha=(0,) * 6)


def test_cell_frames_round_trip(rng):
    cell = K.cell_kinematics_from_config(home_pose=(300, -200, 400, 3.1, 0.1, 0), tcp_T_cam=(0, 50, 80, 0, 0, 0.2),
                                         base_T_part=(500, 0, 0, 0, 0, 1.0), camera_body_mm=(60, 60, 120))
    cam_T_part = matrix_from_pose6([10, -20, 600, 2.9, 0.2, 0.1])
    b = cell.base_T_tcp_from_cam_T_part(cam_T_part)
    assert np.allclose(cell.cam_T_part_from_base_T_tcp(b), cam_T_part, atol=1e-9)
    # camera origin in the base frame two ways
    cam_in_base = cell.base_T_part @ invert(cam_T_part)
    assert np.allclose((b @ cell.tcp_T_cam)[:3, 3], cam_in_base[:3, 3], atol=1e-9)


def test_box_distance_and_clearance():
    lo, hi = K.body_box_cam((60, 40, 100))
    assert np.allclose(lo, [-30, -20, -100]) and np.allclose(hi, [30, 20, 0])
    pts = np.array([[0, 0, 10.0], [0, 0, -50], [50, 0, -50], [40, 30, 5]])
    d = K.box_distance(pts, lo, hi)
    assert np.allclose(d, [10, -20, 20, np.sqrt(10 ** 2 + 10 ** 2 + 5 ** 2)])
    # a unit-square plate 200 mm in front of a camera looking at it
    V = np.array([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    pts = K.surface_samples(V, F, spacing_mm=2.0)
    cam_T_part = np.eye(4)
    cam_T_part[2, 3] = 200.0
    assert np.isclose(K.body_clearance(cam_T_part[None], pts, (60, 40, 100))[0], 200.0)
    cam_T_part[2, 3] = -20.0                       # plate cuts through the body
    assert K.body_clearance(cam_T_part[None], pts, (60, 40, 100))[0] < 0


def test_clearance_checker_matches_brute_force(rng):
    V = np.array([[0, 0, 0], [200, 0, 0], [200, 150, 0], [0, 150, 0], [0, 0, 100], [200, 0, 100],
                  [200, 150, 100], [0, 150, 100]], float)
    F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
                  [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    pts = K.surface_samples(V, F, spacing_mm=8.0)
    from planner.geometry import cam_T_world_look_at
    eye = np.array([100, 75, 50]) + rng.normal(0, 1, (60, 3)) * [150, 150, 150] + [0, 0, 120]
    T = cam_T_world_look_at(eye, np.broadcast_to([100, 75, 50.0], eye.shape))
    brute = K.body_clearance(T, pts, (60, 60, 110))
    fast = K.ClearanceChecker(pts, (60, 60, 110)).clearance(T, 10.0)
    close = brute < 10.0 + 1e-9
    assert np.allclose(fast[close], brute[close])
    assert np.all(fast[~close] >= 10.0 - 1e-9) and np.all(fast <= brute + 1e-9)
