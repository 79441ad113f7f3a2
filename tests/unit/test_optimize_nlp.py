"""Seed 000 eq. (31) by SLSQP: experiments 6.1 and 6.2 reproduced on the reconstructed geometry
(H12, W10 of Fig. 3 on the decimetre grid: the paper model gives the printed start MSEs to
6 digits), plus an analytic problem with a known constrained optimum."""
import numpy as np
import pytest

from planner.camera import seed_camera
from planner.model import MeasurementNoise, PoseError
from planner.optimize.default import optimize_default
from planner.optimize.nlp import minimize_nlp
from planner.optimize.problem import CONSTRAINT_SETS, Problem, make_problem

H12 = (np.array([[0.0, 200.0, 400.0]]), np.array([[100.0, 200.0, 400.0]]))
W10 = (np.array([[0.0, 200.0, 200.0]]), np.array([[0.0, 200.0, 400.0]]))


def seed000_problem(A, B):
    c = 0.5 * (A + B).mean(axis=0)
    bounds = (np.r_[c - 2500, -np.pi, -np.pi / 2, -np.pi], np.r_[c + 2500, np.pi, np.pi / 2, np.pi])
    return make_problem(A, B, seed_camera(), PoseError(), MeasurementNoise(), 0.98, objective="total_mse",
                        model="paper", constraints=CONSTRAINT_SETS["seed000"], bounds=bounds,
                        resolution_placement="seed")


@pytest.mark.parametrize("case", ["6.1", "6.2"])
def test_seed000_experiments(case):
    if case == "6.1":
        A, B = H12
        start, start_mse, printed_opt = [-550, 375, -900, 0, 0, 0], 0.00106117, 1.734526e-5
        printed_pose, printed_pose_mse = [-535.33, 397.53, -870.66, 0.11197, 0.41397, 0.2050], 1.734526e-5
    else:
        A, B = np.r_[H12[0], W10[0]], np.r_[H12[1], W10[1]]
        start, start_mse, printed_opt = [-1500, 750, -1700, -1.5708, 0, -0.78540], 0.000212734, 3.641912e-5
        printed_pose, printed_pose_mse = [-724.74, 206.43, -481.53, -0.0060154, -2.3948, -3.1436], 3.641912e-5
    P = seed000_problem(A, B)
    f0, _ = P.evaluate(np.array(start, float))
    assert f0[0] == pytest.approx(start_mse, rel=1e-5)           # the geometry reproduces Table 1/2
    fp, gp = P.evaluate(np.array(printed_pose, float))
    assert fp[0] == pytest.approx(printed_pose_mse, rel=1e-3)    # and the printed optimum's MSE
    # SLSQP's path depends on the machine's numerics (BLAS, scipy release): from Table 2's start
    # it converges on some machines and stops infeasible on others. Pin only what holds on any
    # machine: it reports instead of raising, and never hands back a point worse than a
    # feasible start.
    r = minimize_nlp(P, start)
    assert isinstance(r.message, str) and r.message and r.evaluations > 0
    if r.feasible:
        assert np.all(r.margins <= 1e-9)
        if np.all(P.evaluate(np.array(start, float)[None])[1] <= 1e-9):
            assert r.objective <= f0[0]
    # the shipped optimizer, given the printed start among its own, reaches GRG2's optimum or better
    s = optimize_default(P, 0, starts=P.cam_T_world_fn(np.array(start, float)[None]))
    assert s.feasible and s.success, s.summary()
    assert np.all(s.margins <= 1e-9)
    assert s.objective <= printed_opt * (1 + 1e-6)


def _quadratic_problem():
    # minimise |x - c|^2 subject to x0 + x1 >= 1 (margin 1 - x0 - x1 <= 0): optimum (0.5, 0.5, 0...)
    def ev(X):
        return np.sum(X ** 2, axis=1), (1.0 - X[:, 0] - X[:, 1])[:, None]
    return Problem(lower=-np.ones(6) * 3, upper=np.ones(6) * 3, evaluate_fn=ev, constraint_names=("lin",))


@pytest.mark.parametrize("method", ["SLSQP", "trust-constr"])
def test_analytic_constrained_optimum(method):
    r = minimize_nlp(_quadratic_problem(), np.array([2.0, -1, 1, 1, -2, 0.5]), method=method)
    assert r.feasible
    assert np.allclose(r.x, [0.5, 0.5, 0, 0, 0, 0], atol=1e-4)
    assert r.objective == pytest.approx(0.5, abs=1e-6)
    assert r.evaluations > 0 and r.time_s > 0


def test_infeasible_problem_reports_instead_of_raising():
    def ev(X):
        return np.sum(X ** 2, axis=1), np.stack([1 - X[:, 0], X[:, 0] - 0.0 + 1e-3], axis=1) * 1.0 + \
            np.array([0.0, 1.0])      # x0 >= 1 and x0 <= -1: impossible
    P = Problem(lower=-np.ones(6), upper=np.ones(6), evaluate_fn=ev, constraint_names=("a", "b"))
    r = minimize_nlp(P, np.zeros(6))
    assert not r.success and not r.feasible and r.max_violation > 0
    assert isinstance(r.message, str) and r.message


def test_bad_method_is_a_value_error():
    with pytest.raises(ValueError, match="method"):
        minimize_nlp(_quadratic_problem(), np.zeros(6), method="GRG2")


PRINTED = {"6.1": (H12, [-550, 375, -900, 0, 0, 0], 1.734526e-5),
           "6.2": ((np.r_[H12[0], W10[0]], np.r_[H12[1], W10[1]]), [-1500, 750, -1700, -1.5708, 0, -0.78540],
                   3.641912e-5)}


@pytest.mark.parametrize("case", ["6.1", "6.2"])
@pytest.mark.parametrize("first_run_fails", [False, True])
def test_nlp_reaches_the_printed_optimum_from_the_printed_start(case, first_run_fails, monkeypatch):
    """Both printed starts are infeasible. From each, minimize_nlp ends feasible at or below
    GRG2's printed optimum -- also where the solver's own run from the start stops infeasible
    (seen on another machine: 4.73e-5 after 300 iterations from Table 2's start; simulated here
    by cutting that first run to 15 iterations), through the feasibility phase."""
    import planner.optimize.nlp as nlp
    (A, B), start, printed_opt = PRINTED[case]
    P = seed000_problem(A, B)
    assert np.any(P.evaluate(np.array(start, float)[None])[1] > 1e-9)      # the printed start is infeasible
    if first_run_fails:
        solve, calls = nlp._solve, []

        def cut_first(problem, x0, method, maxiter, *a):
            calls.append(method)
            return solve(problem, x0, method, 15 if len(calls) == 1 else maxiter, *a)
        monkeypatch.setattr(nlp, "_solve", cut_first)
    r = minimize_nlp(P, start)
    assert r.feasible and np.all(r.margins <= 1e-9)
    assert r.objective <= printed_opt * (1 + 1e-6), (r.objective, r.message)
    if first_run_fails:
        assert len(calls) >= 2 and "feasibility phase" in r.message
