"""planner/kinematics_batch.py: the IK of many flange poses at once is bit for bit the per-pose
IK of planner/kinematics.py (plans are content-addressed: a changed last bit of a joint angle
changes a plan), on reachable, wrist- and elbow-singular, out-of-reach and inside-the-shoulder
poses, three arms and joint limits that drop and move solutions; and the assessment's reach
margins and joints are those of planner.kinematics.reachable pose by pose."""
import numpy as np
import pytest

from planner import kinematics as K
from planner import kinematics_batch as KB


def _poses(arm, rng, n=120):
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    q[: n // 6, 4] = 0.0                      # wrist singular: q4 and q6 on one axis
    q[n // 6: n // 3, 2] = 0.0                # elbow stretched: the two elbow branches meet
    T = K.forward(q, arm)
    far = T.copy()
    far[:, :3, 3] *= rng.uniform(0.5, 2.0, (n, 1))           # some beyond reach
    near = T.copy()
    near[:, :2, 3] = rng.uniform(-150.0, 150.0, (n, 2))      # some inside the shoulder's cylinder
    return np.concatenate([T, far, near])


def _same(a, b):
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


ARMS = [K.Arm(), K.ur_arm("ur10e"),
        K.Arm(q_min=(-3.0, -3.2, -2.8, -6.0, -1.0, -6.3), q_max=(3.0, 0.1, 2.8, 6.0, 1.0, 6.3))]


@pytest.mark.parametrize("arm", ARMS, ids=["ur5e", "ur10e", "narrow-limits"])
def test_batch_is_the_per_pose_ik_bit_for_bit(arm, rng):
    T = _poses(arm, rng)
    inv = KB.inverse_batch(T, arm)
    lim = KB.solutions_within_limits_batch(T, arm)
    assert len(inv) == len(lim) == len(T)
    for t, a, b in zip(T, inv, lim):
        assert _same(a, K.inverse(t, arm))
        assert _same(b, K.solutions_within_limits(t, arm))
    counts = [len(s) for s in inv]
    assert 0 in counts and 8 in counts and any(0 < c < 8 for c in counts)     # every kind of pose met
    if arm is ARMS[2]:
        assert sum(map(len, lim)) < sum(counts)         # the limits drop some solutions


def test_duplicate_filter_runs_on_singular_branches():
    """A pose whose branches coincide (wrist singular, q5 = 0 exactly): the sequential filter
    removes the copies as inverse() does."""
    arm = K.Arm()
    T = K.forward(np.array([0.3, -1.2, 1.0, -0.5, 0.0, 0.7]), arm)
    ref = K.inverse(T, arm)
    q, exists = KB._branches(T[None], arm)
    assert exists[0].sum() > len(ref)       # more branches than distinct solutions: the filter matters
    assert _same(KB.inverse_batch(T[None], arm)[0], ref)


def test_empty_and_unreachable():
    arm = K.Arm()
    T = np.eye(4)[None].repeat(3, 0)
    T[:, 0, 3] = [5000.0, 0.0, 10.0]        # too far; on the base axis; inside the shoulder
    out = KB.solutions_within_limits_batch(T, arm)
    assert [s.shape for s in out] == [(0, 6)] * 3
    assert KB.inverse_batch(np.zeros((0, 4, 4)), arm) == []


def test_assessment_reach_matches_reachable(rng):
    """assessment._pose_margins (batched) gives each pose the reach margin and the joint
    solutions planner.kinematics.reachable gives it alone."""
    from planner.assessment import NE, _pose_margins
    from planner.geometry import cam_T_world_look_at
    cell = K.Cell(base_T_part=np.array([[1, 0, 0, 400.0], [0, 1, 0, 100.0], [0, 0, 1, 50.0], [0, 0, 0, 1]]),
                  tcp_T_cam=np.array([[1, 0, 0, 0.0], [0, 1, 0, 40.0], [0, 0, 1, 60.0], [0, 0, 0, 1]]))
    n = 60
    eye = rng.normal(size=(n, 3)) * 300 + [0, 0, 250]
    T = cam_T_world_look_at(eye, np.zeros((n, 3)), (0.0, 0.0, 1.0))
    M = np.full((n, 2, NE + 2), -1e3)
    M[::7, :, 0] = 1.0                      # some poses measure nothing: not checked
    joints = _pose_margins(M, np.ones((n, 2)), T, cell, None, None)
    reach = M[:, 0, NE]
    assert set(np.unique(reach)) == {-1e3, 0.0, 1.0}
    for i in range(n):
        if i % 7 == 0:
            assert joints[i] is None and reach[i] == 0.0
            continue
        above = min((cell.base_T_part @ K.invert(T[i]))[2, 3],
                    K.Cell.base_T_tcp_from_cam_T_part(cell, T[i])[2, 3]) >= cell.base_T_part[2, 3] + 30.0
        ok, sols = K.reachable(cell, T[i]) if above else (False, np.empty((0, 6)))
        assert reach[i] == (-1e3 if ok else 1.0)
        assert _same(joints[i], sols)
