"""Coverage: exact minimal set cover (checked by brute force), tie-break by the worst
probability, uncovered entities reported, tour vs. enumeration, candidate generation."""
import itertools

import numpy as np

from planner import coverage as cv


def test_minimum_cover_matches_brute_force(rng):
    for _ in range(40):
        n, k = int(rng.integers(3, 10)), int(rng.integers(1, 7))
        C = rng.random((n, k)) < 0.35
        P = rng.uniform(0.9, 1.0, (n, k))
        res = cv.minimum_cover(C, P)
        size, worst = cv.brute_force_cover(C, P)
        coverable = C.any(axis=0)
        assert set(res.uncovered) == set(np.flatnonzero(~coverable))
        if coverable.any():
            assert len(res.chosen) == size
            assert np.isclose(res.worst_probability, worst)
            # the assignment only uses chosen candidates that measure the entity
            for j in np.flatnonzero(coverable):
                assert res.assignment[j] in res.chosen and C[res.assignment[j], j]


def test_tie_break_prefers_higher_worst_probability():
    # two covers of size 2: {0, 1} (worst 0.951) and {2, 3} (worst 0.99)
    C = np.array([[1, 1, 0], [0, 0, 1], [1, 0, 0], [0, 1, 1]], bool)
    P = np.array([[0.951, 0.96, 0], [0, 0, 0.97], [0.99, 0, 0], [0, 0.995, 0.992]])
    res = cv.minimum_cover(C, P)
    assert list(res.chosen) == [2, 3] and np.isclose(res.worst_probability, 0.99)


def test_uncovered_entity_reported():
    C = np.array([[1, 0], [1, 0]], bool)
    res = cv.minimum_cover(C, np.ones((2, 2)))
    assert list(res.uncovered) == [1] and len(res.chosen) == 1 and res.assignment[1] == -1


def test_tour_is_optimal_on_small_cases(rng):
    for _ in range(10):
        pts = rng.random((8, 2))
        D = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        order = cv.tour(D, start=0)
        assert order[0] == 0 and sorted(order) == list(range(8))
        best = min(cv.tour_length(D, (0,) + p) for p in itertools.permutations(range(1, 8)))
        assert cv.tour_length(D, order) <= best * 1.05    # 2-opt: within 5 % here, usually exact


def test_joint_travel_cost():
    Q = np.array([[0, 0, 0, 0, 0, 0], [0.5, -1, 0, 0, 0, 0.2]])
    assert np.allclose(cv.joint_travel_cost(Q), [[0, 1], [1, 0]])


def test_viewing_sphere_candidates_look_at_targets():
    targets = np.array([[0, 0, 0], [100, 50, 20.0]])
    T = cv.viewing_sphere_candidates(targets, radii=[300, 500], n_directions=20, rolls=(0.0, 1.0))
    assert T.shape == (2 * 2 * 20 * 2, 4, 4)
    R = T[:, :3, :3]
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    # each target sits on the optical axis at the sphere's radius
    tgt = np.tile(np.repeat(targets, 2 * 20, axis=0), (2, 1))
    rad = np.tile(np.repeat(np.tile([300.0, 500.0], 2), 20), 2)
    Xc = np.einsum("nij,nj->ni", R, tgt) + T[:, :3, 3]
    assert np.allclose(Xc[:, :2], 0, atol=1e-9) and np.allclose(Xc[:, 2], rad)
    d = cv.fibonacci_sphere(500)
    assert np.allclose(np.linalg.norm(d, axis=1), 1) and np.abs(d.mean(axis=0)).max() < 0.01
