"""The shipped optimizer on seed 000's reconstructed geometry at seed 001's rotation variance:
feasible, its claimed P confirmed by an independent Monte Carlo, deterministic for a seed,
and the coarse search quadrature close to the full model."""
import numpy as np
import pytest

from planner.error_model import models as error_models
from planner.camera import seed_camera
from planner.model import MeasurementNoise, PoseError
from planner.optimize.default import aimed_starts, coarse_problem, optimize_default
from planner.optimize.problem import make_problem

H12 = (np.array([[0.0, 200.0, 400.0]]), np.array([[100.0, 200.0, 400.0]]))
HW = (np.array([[0.0, 200.0, 400.0], [0.0, 200.0, 200.0]]), np.array([[100.0, 200.0, 400.0], [0.0, 200.0, 400.0]]))
PE = PoseError(rotation_var_rad2=(0.003, 0.003, 0.003))


@pytest.mark.parametrize("geom", ["H12", "H12+W10"])
def test_default_optimizer_claims_hold_under_monte_carlo(geom):
    A, B = H12 if geom == "H12" else HW
    cam, nz = seed_camera(), MeasurementNoise()
    P = make_problem(A, B, cam, PE, nz, 0.98)
    r = optimize_default(P, 0)
    assert r.feasible and r.success and np.all(r.margins <= 0)
    T = P.cam_T_world_fn(r.x[None])
    mc = error_models.evaluate(T, A, B, cam, PE, nz, 0.98, model="montecarlo", rng=11, samples=100_000)
    p_claim = -r.objective
    p_mc = mc.probability.min()
    se = float(mc.extra["probability_se"].max())
    assert abs(p_mc - p_claim) < 4 * se + 0.005, (p_mc, p_claim, se)
    # at least as good as the best aimed start (its first stage), up to the coarse search model's
    # ranking resolution
    from planner.optimize.run import best_aimed_start
    f, g = P.evaluate(best_aimed_start(P))
    if np.all(g <= 0):
        assert -r.objective >= -f[0] - 1e-3


def test_default_optimizer_is_deterministic():
    A, B = H12
    P = make_problem(A, B, seed_camera(), PE, MeasurementNoise(), 0.99)
    r1 = optimize_default(P, 5)
    r2 = optimize_default(P, 5)
    assert np.array_equal(r1.x, r2.x) and r1.objective == r2.objective


def test_coarse_quadrature_close_to_full_model():
    A, B = HW
    P = make_problem(A, B, seed_camera(), PE, MeasurementNoise(), 0.98)
    Pc = coarse_problem(P)
    T, _, _ = aimed_starts(A, B, seed_camera(), n_directions=48, max_distance=1500.0)
    from planner.geometry import seed_pose_from_cam_T_world
    X = np.clip(seed_pose_from_cam_T_world(T, 25.0), P.lower, P.upper)
    f, g = P.evaluate(X)
    fc, gc = Pc.evaluate(X)
    ok = np.all(g <= 0, axis=1)
    assert ok.sum() >= 1
    assert np.max(np.abs(f[ok] - fc[ok])) < 1e-2           # search model: a few 1e-3 at poor poses
    assert np.corrcoef(f[ok], fc[ok])[0, 1] > 0.99            # and it ranks poses alike
    assert np.array_equal(g, gc)


def test_aimed_starts_look_at_the_target():
    A, B = HW
    T, D, c = aimed_starts(A, B, seed_camera(), n_directions=10, max_distance=1500.0)
    Xc = np.einsum("nij,j->ni", T[:, :3, :3], c) + T[:, :3, 3]
    assert np.allclose(Xc[:, :2], 0, atol=1e-9) and np.allclose(Xc[:, 2], D)
    assert D.max() <= 1500.0


# H12+W10's least total MSE (paper model, accuracy 0.98, these constraints) known: the least of the
# shipped optimizer, SLSQP from each of the 48 best aimed starts and differential evolution +
# SLSQP (benchmarks/optimizers.py; docs/planning.md "Optimizer comparison")
HW_BEST_TOTAL_MSE = 2.649585e-4


def test_result_independent_of_blas_thread_count():
    """The shipped optimizer on H12+W10 (total MSE, where SLSQP's QP steps are many) gives the
    same setting whether the caller's BLAS runs 1 or 2 threads: the planner pins its own. And
    that setting is within 0.1 % of the least total MSE known (issue 19: 1.0217x with one
    thread, when the planner did not pin the threads)."""
    from threadpoolctl import threadpool_limits
    A, B = HW
    P1 = make_problem(A, B, seed_camera(), PE, MeasurementNoise(), 0.98, objective="total_mse", model="paper")
    P2 = make_problem(A, B, seed_camera(), PE, MeasurementNoise(), 0.98, objective="total_mse", model="paper")
    with threadpool_limits(limits=1):
        r1 = optimize_default(P1, 3)
    with threadpool_limits(limits=2):
        r2 = optimize_default(P2, 3)
    assert np.array_equal(r1.x, r2.x) and r1.objective == r2.objective
    assert r1.feasible and r1.objective <= HW_BEST_TOTAL_MSE * 1.001, r1.objective
