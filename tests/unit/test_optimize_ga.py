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


# ---- the paper's open choices (planner/optimize/ga.py VARIANTS)

def _bits_problem(feasible_x0_min=0.0):
    """One 'entity' with P = exp(-|x - C|^2); constraint x0 >= feasible_x0_min; margins exposed
    as make_problem does (info['margins']) for constraints_first."""
    def margins(X):
        return (feasible_x0_min - np.atleast_2d(X)[:, 0])[:, None]

    def probs(X):
        return np.exp(-np.sum((X - C) ** 2, axis=1))[:, None]
    return Problem(lower=-np.ones(6), upper=np.ones(6), evaluate_fn=lambda X: (-probs(X)[:, 0], margins(X)),
                   constraint_names=("x0",), fitness_fn=lambda X: probs(X).sum(axis=1),
                   info={"fitness_max": 1.0, "margins": margins})


def test_mutation_per_chromosome_flips_one_bit_per_chromosome_and_per_bit_every_bit():
    from planner.optimize.ga import _Assessor, _mutate
    pop = np.random.default_rng(0).integers(0, 2, (30, 36), dtype=np.uint8)
    fit = np.ones(30)
    free = Problem(lower=-np.ones(6), upper=np.ones(6), evaluate_fn=lambda X: (np.zeros(len(X)), np.zeros((len(X), 0))),
                   fitness_fn=lambda X: np.ones(len(X)))
    out, _ = _mutate(np.random.default_rng(1), pop, fit, 1.0, _Assessor(free, 6, 0.0), per_chromosome=True)
    d = (out[:, None, :] != pop[None, :, :]).sum(-1).min(axis=1)      # nearest original
    assert out.shape == pop.shape and np.all(d == 1)
    out, _ = _mutate(np.random.default_rng(1), pop, fit, 1.0, _Assessor(free, 6, 0.0))
    assert {r.tobytes() for r in out} == {(1 - r).astype(np.uint8).tobytes() for r in pop}


def test_infeasible_offspring_die_or_leave_their_parent():
    """Every bit flipped (pm 1 per bit) takes x0 = 0.5 to -0.5, infeasible: eliminated, the
    mutants are gone; reverted, the chromosomes stay as they were."""
    from planner.optimize.ga import _Assessor, _mutate, encode
    P = _bits_problem()
    pop = encode(np.tile([0.5, 0.1, 0, 0, 0, 0], (20, 1)), P.lower, P.upper, 8)
    fit = np.ones(20)
    out_e, _ = _mutate(np.random.default_rng(2), pop, fit, 1.0, _Assessor(P, 8, 0.0))
    out_r, fit_r = _mutate(np.random.default_rng(2), pop, fit, 1.0, _Assessor(P, 8, 0.0), revert=True)
    assert out_e.shape[0] == 0
    assert np.array_equal(out_r, pop) and np.array_equal(fit_r, fit)


def test_result_final_reports_the_last_population_same_dynamics():
    a = optimize_ga(_bits_problem(), np.random.default_rng(5), pm=0.05, population=30, bits=8, max_generations=40)
    b = optimize_ga(_bits_problem(), np.random.default_rng(5), pm=0.05, population=30, bits=8, max_generations=40,
                    result="final")
    assert a.history == b.history                       # reporting only
    assert b.feasible and -b.objective <= -a.objective + 1e-15
    assert "final population" in b.message


def test_constraints_first_same_run_fewer_model_evaluations():
    calls = []
    P1, P2 = _bits_problem(0.3), _bits_problem(0.3)
    for P in (P1, P2):
        fn = P.fitness_fn
        P.fitness_fn = lambda X, fn=fn: (calls.append(len(X)), fn(X))[1]
    a = optimize_ga(P1, np.random.default_rng(7), population=20, bits=8, max_generations=20)
    n_a = sum(calls)
    calls.clear()
    b = optimize_ga(P2, np.random.default_rng(7), population=20, bits=8, max_generations=20, constraints_first=True)
    assert np.array_equal(a.x, b.x) and a.history == b.history
    assert sum(calls) < n_a


def test_random_initial_population_keeps_infeasible_chromosomes():
    """init='random': N chromosomes as drawn (here none feasible): no redraw, the run goes on and
    reports no feasible setting; the default redraws and says so."""
    P = _bits_problem(2.0)                                           # x0 >= 2: nothing feasible
    r = optimize_ga(P, np.random.default_rng(0), population=10, bits=6, max_generations=10, init="random",
                    result="final")
    assert not r.feasible and r.iterations >= 1 and "no feasible chromosome" not in r.message
    r = optimize_ga(P, np.random.default_rng(0), population=10, bits=6, init_max_draws=300)
    assert not r.feasible and "no feasible chromosome" in r.message


def test_unknown_variant_is_a_value_error():
    with pytest.raises(ValueError, match="mutation must be one of bit, chromosome"):
        optimize_ga(_problem(), np.random.default_rng(0), mutation="gene")
