"""planner/collision/motion.py scans each exact linear move once per model memo: a chain that
repeats a segment (a move's via chains share theirs) gets the first scan's answer, and that
answer is the one a fresh scan gives."""
import numpy as np

from planner.collision import CollisionSpec, build_model
from planner.collision import motion
from planner.geometry import matrix_from_pose6
from planner.kinematics import Arm

A = matrix_from_pose6([600, -150, 200, 0, np.pi, 0])
B = matrix_from_pose6([150, -600, 200, 0, np.pi, 0])
C = matrix_from_pose6([450, -450, 350, 0, np.pi, 0])


def test_a_repeated_segment_is_scanned_once_with_a_fresh_scans_answer(monkeypatch):
    m = build_model(CollisionSpec(clearance_mm=5.0), Arm(), matrix_from_pose6([0, 0, 60, 0, 0, 0]),
                    (60.0, 60.0, 110.0), np.eye(4), None)
    qa = motion.home_branch(m, A)
    calls = []
    real = motion.scan_movel
    monkeypatch.setattr(motion, "scan_movel", lambda *a, **k: calls.append(1) or real(*a, **k))
    first = motion._refuted(m, A, qa, [C, B])
    n_first = len(calls)
    assert n_first == 2 and first[0] is None               # two segments, both pass
    again = motion._refuted(m, A, qa, [C, A])               # the same first segment, a new second
    assert len(calls) == n_first + 1
    fresh = real(m, A, C, qa)
    kept = m.memo[("scan", A.tobytes(), C.tobytes(), np.asarray(qa, float).tobytes())]
    assert kept[0] is None and fresh[0] is None and kept[2] == fresh[2]
    assert kept[1].tobytes() == fresh[1].tobytes()          # the same joints at the end, bit for bit
    assert again[1] > kept[2]                                # the chain counts the kept segment's samples too
