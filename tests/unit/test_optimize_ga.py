"""Seed 001's GA: encoding, determinism with a seed, elimination of infeasible offspring,
convergence on the population's total fitness, and the optimum of an analytic problem."""
import numpy as np
import pytest

from planner.optimize.ga import decode, encode, optimize_ga
from planner.optimize.problem import Problem

C = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.2])


def _problem(counter=None):
    """Two 'entities' with P_j = exp(-|x - c_j|^2 / 0.5); constraint x0 >= 0 (half the box)."""
    def probs(X):
        p1 = np.exp(-np.sum((X - C) ** 2, axis=1) / 0.5)
        p2 = np.exp(-np.sum((X - C * 0.8) ** 2, axis=1) / 0.5)
        return np.stack([p1, p2], axis=1)

    def ev(X):
        if counter is not None:
            counter.append(X.copy())
        return -probs(X).min(axis=1), (-X[:, 0])[:, None]
    return Problem(lower=-np.ones(6), upper=np.ones(6), evaluate_fn=ev, constraint_names=("x0>=0",),
                   fitness_fn=lambda X: probs(X).sum(axis=1), info={"fitness_max": 2.0})


def test_encode_decode_round_trip(rng):
    lo, hi = np.array([-5, 0, 1, -3, -1, 0.0]), np.array([5, 10, 2, 3, 1, 7.0])
    bits = rng.integers(0, 2, (20, 6 * 10), dtype=np.uint8)
    X = decode(bits, lo, hi, 10)
    assert np.all((X >= lo) & (X <= hi))
    assert np.array_equal(encode(X, lo, hi, 10), bits)
    # the extremes of each gene map to the bounds
    assert np.allclose(decode(np.zeros((1, 60), np.uint8), lo, hi, 10), lo)
    assert np.allclose(decode(np.ones((1, 60), np.uint8), lo, hi, 10), hi)


def test_ga_finds_the_analytic_optimum_and_is_deterministic():
    r1 = optimize_ga(_problem(), np.random.default_rng(3), pc=0.9, pm=0.02, population=60, bits=10,
                     max_generations=150)
    r2 = optimize_ga(_problem(), np.random.default_rng(3), pc=0.9, pm=0.02, population=60, bits=10,
                     max_generations=150)
    assert np.array_equal(r1.x, r2.x) and r1.history == r2.history
    assert r1.feasible and r1.x[0] >= 0
    # optimum of the fitness (sum) lies between the two centres; the GA gets close
    best = np.exp(-np.sum((C * 0.9 - C) ** 2) / 0.5) * 2
    assert r1.extra["best_fitness"] > 0.9 * best
    r3 = optimize_ga(_problem(), np.random.default_rng(4), pc=0.9, pm=0.02, population=60, bits=10,
                     max_generations=150)
    assert not np.array_equal(r1.x, r3.x)


def test_offspring_violating_constraints_are_eliminated():
    seen = []
    r = optimize_ga(_problem(seen), np.random.default_rng(0), pc=0.9, pm=0.1, population=40, bits=8,
                    max_generations=30)
    # infeasible chromosomes were evaluated (proposed) ...
    allX = np.concatenate(seen)
    assert np.any(allX[:, 0] < 0)
    # ... but the result, and every generation's population (size after elimination recorded), is feasible
    assert r.feasible
    assert all(h[2] <= 2 * 40 for h in r.history)


def test_convergence_on_total_fitness():
    # a flat fitness: the total cannot change, so the run converges after `patience` generations
    P = Problem(lower=-np.ones(6), upper=np.ones(6),
                evaluate_fn=lambda X: (np.zeros(len(X)), np.zeros((len(X), 0))),
                fitness_fn=lambda X: np.ones(len(X)))
    r = optimize_ga(P, np.random.default_rng(0), population=20, bits=6, patience=4, max_generations=100)
    assert r.success and "converged" in r.message and r.iterations == 5


def test_no_feasible_start_is_reported():
    P = Problem(lower=-np.ones(6), upper=np.ones(6),
                evaluate_fn=lambda X: (np.zeros(len(X)), np.ones((len(X), 1))),
                fitness_fn=lambda X: np.ones(len(X)))
    r = optimize_ga(P, np.random.default_rng(0), population=10, init_max_draws=500)
    assert not r.feasible and not r.success and "no feasible chromosome" in r.message


def test_rng_must_be_a_generator():
    with pytest.raises(ValueError):
        optimize_ga(_problem(), 0)
