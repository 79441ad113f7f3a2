"""The set cover's dominance pruning and its third, objective stage (planner/set_cover.py),
checked by enumeration."""
import numpy as np
import pytest

from planner.set_cover import brute_force_cover, minimum_cover, objective_cost, undominated


def test_three_stages_match_enumeration(rng):
    """Random small programs with tied probabilities (P on a coarse grid): size, worst P and
    the least summed cost among the covers of that size and worst P, as enumeration finds."""
    for _ in range(40):
        n, k = int(rng.integers(3, 10)), int(rng.integers(1, 6))
        C = rng.random((n, k)) < 0.45
        P = rng.choice([0.96, 0.98, 1.0], (n, k))
        cost = rng.uniform(1e-7, 1e-6, (n, k))        # MSE-sized: below HiGHS' default gaps unscaled
        res = minimum_cover(C, P, cost)
        if not C.any():
            continue
        size, worst, least = brute_force_cover(C, P, cost)
        assert len(res.chosen) == size and res.worst_probability == pytest.approx(worst, abs=1e-12)
        got = sum(cost[res.assignment[j], j] for j in np.flatnonzero(C.any(axis=0)))
        assert got == pytest.approx(least, rel=1e-9)
        for j in np.flatnonzero(C.any(axis=0)):
            assert res.assignment[j] in res.chosen and C[res.assignment[j], j]
            assert P[res.assignment[j], j] >= worst - 1e-12


def test_excluded_covers_are_never_chosen_and_the_rest_stay_optimal(rng):
    """Covers excluded one after another (as the arm-aware choice excludes covers whose moves
    fail): each answer is the enumeration's optimum over all covers but the excluded ones,
    exactly those (a superset of an excluded cover stays allowed), with dominance pruning on
    (its members may not dominate, else a dropped candidate's only way back is lost)."""
    checked = 0
    for _ in range(14):
        n, k = int(rng.integers(4, 8)), int(rng.integers(1, 5))
        C = rng.random((n, k)) < 0.5
        if not C.any():
            continue
        P = rng.choice([0.96, 0.98, 1.0], (n, k))
        cost = rng.choice([1.0, 2.0, 3.0], (n, k)) * 1e-6
        exclude: list = []
        for _ in range(4):
            res = minimum_cover(C, P, cost, exclude=exclude)
            ref = brute_force_cover(C, P, cost, exclude=exclude)
            if not res.chosen.size:
                assert ref[0] == 0 or np.isnan(ref[1])
                break
            assert tuple(res.chosen) not in {tuple(S) for S in exclude}
            assert len(res.chosen) == ref[0] and res.worst_probability == pytest.approx(ref[1], abs=1e-12)
            got = sum(cost[res.assignment[j], j] for j in np.flatnonzero(C.any(axis=0)))
            assert got == pytest.approx(ref[2], rel=1e-9)
            exclude.append(list(res.chosen))
            checked += 1
    assert checked > 20


def test_equal_probability_covers_are_told_apart_by_the_cost():
    """Five candidates measure everything at P = 1: the cover is the cheapest (the old two-stage
    program took whichever HiGHS found first), and each entity the cheapest chosen candidate."""
    C = np.ones((5, 2), bool)
    P = np.ones((5, 2))
    cost = np.array([[4.0, 4.0], [3.0, 3.0], [5.0, 5.0], [1.0, 1.5], [2.0, 2.0]]) * 1e-6
    res = minimum_cover(C, P, cost)
    assert list(res.chosen) == [3] and list(res.assignment) == [3, 3]
    two = minimum_cover(np.array([[1, 0], [1, 0], [0, 1], [0, 1]], bool), np.ones((4, 2)),
                        np.array([[2, 0], [1, 0], [0, 1], [0, 2]], float))
    assert list(two.chosen) == [1, 2]


def test_undominated_keeps_a_dominator_of_every_dropped_candidate(rng):
    for _ in range(30):
        n, k = int(rng.integers(2, 40)), int(rng.integers(1, 6))
        C = rng.random((n, k)) < 0.5
        P = rng.choice([0.95, 0.97, 1.0], (n, k))
        cost = rng.choice([1.0, 2.0], (n, k))
        keep = undominated(C, P, cost)
        assert np.all(np.diff(keep) > 0) and all(C[i].any() for i in keep)
        for a in set(np.flatnonzero(C.any(axis=1))) - set(keep):
            S = C[a]
            ok = [b for b in keep if C[b][S].all() and np.all(P[b][S] >= P[a][S]) and np.all(cost[b][S] <= cost[a][S])]
            assert ok, a


def test_objective_cost_is_the_mse_for_total_mse_and_minus_p_otherwise():
    class E:
        mse_mm2 = np.array([[1e-6, np.nan], [2e-6, 3e-6]])

    class A:
        probability = np.array([[0.99, 0.0], [0.98, 0.97]])
        errors = E()
    c = objective_cost("total_mse", A())
    assert c[0, 0] == 1e-6 and c[1, 1] == 3e-6 and c[0, 1] > 3e-6
    assert np.array_equal(objective_cost("min_probability", A()), -A.probability)


def _floor_reference(C, P, cost, floor):
    """By enumeration: the fewest settings n*, their best worst P t*, then the least summed cost
    over the covers of n* settings with every entity at a chosen candidate of P >= floor(t*),
    each entity at its cheapest such one."""
    from itertools import combinations
    cols = np.flatnonzero(C.any(axis=0))
    size, worst = brute_force_cover(C, P)
    f = min(worst, floor(worst))
    best = np.inf
    for comb in combinations(range(C.shape[0]), size):
        S = list(comb)
        ok = C[S][:, cols] & (P[S][:, cols] >= f - 1e-12)
        if ok.any(axis=0).all():
            best = min(best, sum(np.min(np.where(ok[:, n], cost[S, j], np.inf)) for n, j in enumerate(cols)))
    return size, f, best


def test_a_worst_probability_floor_trades_the_worst_p_for_the_cost(rng):
    """``floor`` (the image-referenced cover): stage 3 may assign an entity anywhere at or above
    floor(t*) instead of t*: the least summed cost over those covers, as enumeration finds; with
    the floor at t* itself the default answer; somewhere the floor buys a lower cost at a lower
    worst P (else the test would not tell the two apart)."""
    half = lambda t: 0.95 + 0.5 * (t - 0.95)                # noqa: E731  (planner/fiducial_assess.py pose_floor)
    traded = 0
    for _ in range(20):
        n, k = int(rng.integers(3, 8)), int(rng.integers(1, 5))
        C = rng.random((n, k)) < 0.5
        if not C.any():
            continue
        P = rng.choice([0.96, 0.98, 1.0], (n, k))
        cost = rng.uniform(0.0, 1.0, (n, k))
        res = minimum_cover(C, P, cost, floor=half)
        size, f, least = _floor_reference(C, P, cost, half)
        assert len(res.chosen) == size
        got = sum(cost[res.assignment[j], j] for j in np.flatnonzero(C.any(axis=0)))
        assert got == pytest.approx(least, rel=1e-9, abs=1e-12)
        assert res.worst_probability >= f - 1e-12
        same = minimum_cover(C, P, cost, floor=lambda t: t)
        plain = minimum_cover(C, P, cost)
        assert np.array_equal(same.chosen, plain.chosen) and np.array_equal(same.assignment, plain.assignment)
        plain_cost = sum(cost[plain.assignment[j], j] for j in np.flatnonzero(C.any(axis=0)))
        assert got <= plain_cost + 1e-12
        traded += got < plain_cost - 1e-9 and res.worst_probability < plain.worst_probability
    assert traded > 0
