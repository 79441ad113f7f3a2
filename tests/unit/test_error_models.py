"""Error models against closed forms, finite differences and the Monte Carlo ground truth."""
import numpy as np
import pytest
from scipy.stats import norm

from planner.error_model import models as em
from planner.camera import seed_camera
from planner.geometry import cam_T_world_look_at
from planner.model import MeasurementNoise, PoseError
from planner.error_model.quantization import cdf_gauss_plus_uniforms, quantization_widths

CAM = seed_camera()
PIXEL = MeasurementNoise()


def head_on(Z=1000.0, half=60.0, obl=0.0, offset=(0.0, 0.0)):
    """Camera on -z looking at the origin; a segment through `offset` (x, y) at obliquity obl."""
    T = cam_T_world_look_at([0.0, 0.0, -Z], [0.0, 0.0, 0.0], up=(0.0, -1.0, 0.0))
    u = np.array([np.cos(obl), 0.0, np.sin(obl)])
    c = np.array([offset[0], offset[1], 0.0])
    return T, (c - half * u)[None], (c + half * u)[None]


# ---------------------------------------------------------------- paper model


def test_lambdas_reproduce_eq6_exactly(rng):
    """zeta/chi (eqs. 7-9 with lambda20 corrected to -(f - C3)) equals u' - u of eq. (6)."""
    f = 25.0
    C = np.array([[12.0, -30.0, 900.0], [-80.0, 45.0, 1300.0]])
    lam = em.paper_lambdas(C, f)
    for _ in range(20):
        xi = rng.normal(size=6) * [0.02, 0.02, 0.02, 0.5, 0.5, 0.5]
        v = np.append(xi, 1.0)
        zeta, xiv, chi = lam @ v.T if lam.ndim == 2 else np.einsum("pij,j->pi", lam, v).T
        Cp = em.displaced(C, xi, "differential")
        u, vv = f * C[:, 0] / (f - C[:, 2]), f * C[:, 1] / (f - C[:, 2])
        up, vp = f * Cp[:, 0] / (f - Cp[:, 2]), f * Cp[:, 1] / (f - Cp[:, 2])
        np.testing.assert_allclose(zeta / chi, up - u, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(xiv / chi, vp - vv, rtol=1e-9, atol=1e-15)


def test_lambda20_as_printed_would_not_reproduce_eq6():
    f, C = 25.0, np.array([[12.0, -30.0, 900.0]])
    lam = em.paper_lambdas(C, f)[0].copy()
    lam[2, 5] = f - C[0, 2]          # the printed sign
    xi = np.array([0, 0, 0, 0, 0, 5.0, 1.0])
    Cp = em.displaced(C, xi[:6], "differential")
    exact = f * Cp[0, 0] / (f - Cp[0, 2]) - f * C[0, 0] / (f - C[0, 2])
    assert abs(lam[0] @ xi / (lam[2] @ xi) - exact) > 1e-3 * abs(exact)


def test_paper_moments_match_finite_difference_propagation():
    """The Jacobian chain (eqs. 7-15) is the first-order derivative of the image length."""
    T, A, B = head_on(900.0, 70.0, obl=0.5, offset=(20.0, -15.0))
    f = CAM.d
    Ca, Cb = em.seed_frame(T[None], A, f)[0], em.seed_frame(T[None], B, f)[0]
    a, M, _ = em.paper_entity_moments(Ca, Cb, f, PoseError().covariance6)

    def length(xi):
        pa, pb = em.displaced(Ca, xi, "differential"), em.displaced(Cb, xi, "differential")
        xa, xb = em.image_xy(pa, f), em.image_xy(pb, f)
        return np.hypot(*(xa - xb)[0])

    h = np.array([1e-6] * 3 + [1e-4] * 3)
    grad = np.array([(length(np.eye(6)[i] * h[i]) - length(-np.eye(6)[i] * h[i])) / (2 * h[i]) for i in range(6)])
    np.testing.assert_allclose(a[0], grad, rtol=1e-5, atol=1e-8)   # FD round-off ~1e-10


def test_eq10_mean_of_the_ratio_against_simulation(rng):
    """eq. (10)'s mean -Cov(x, y)/eta_y^2 of eps_du = zeta/chi, under the differential motion."""
    f = 25.0
    C = np.array([[300.0, 200.0, 400.0]])
    cov6 = np.diag([0.003] * 3 + [0.03] * 3)
    _, mean = em.paper_point_moments(C, f, cov6)
    xi = rng.normal(size=(2_000_000, 6)) * np.sqrt(np.diag(cov6))
    Cp = em.displaced(C[0], xi, "differential")
    du = f * Cp[:, 0] / (f - Cp[:, 2]) - f * C[0, 0] / (f - C[0, 2])
    se = du.std() / np.sqrt(len(du))
    assert abs(du.mean() - mean[0, 0]) < max(0.1 * abs(mean[0, 0]), 5 * se)


@pytest.mark.parametrize("eta,sd,gamma,dL", [
    (0.0, 0.004, 0.3, 0.01), (0.002, 0.001, 1.2, 0.006), (0.0, 1e-9, 0.0, 0.004), (0.0, 1e-9, 0.0, 0.012),
    (-0.003, 0.01, 2.0, 0.02), (0.0, 0.0, 0.7, 0.009), (0.0, 0.002, 0.0, 1e-5)])
def test_eq34_integral_matches_the_closed_form_cdf(eta, sd, gamma, dL):
    rx, ry = 0.01, 0.013
    P = em.probability_within_cf(dL, eta, sd * sd, gamma, rx, ry)
    w = quantization_widths(np.array(gamma), rx, ry)
    ref = (cdf_gauss_plus_uniforms(dL - eta, sd, w) - cdf_gauss_plus_uniforms(-dL - eta, sd, w))
    assert P == pytest.approx(float(ref), abs=2e-6)


def test_total_mse_keeps_the_covariance_between_entities(rng):
    """eq. (17) sums all C_d_ij: compare with the simulated MSE of the summed length errors at
    a rotation variance small enough for the first-order model to hold."""
    T = cam_T_world_look_at([0.0, 0.0, -800.0], [0.0, 0.0, 0.0], up=(0.0, -1.0, 0.0))
    A = np.array([[-40.0, -20.0, 0.0], [-30.0, 25.0, 10.0]])
    B = np.array([[40.0, -20.0, 20.0], [35.0, 20.0, -10.0]])
    pe = PoseError((0.03,) * 3, (1e-6,) * 3)
    noise = MeasurementNoise("subpixel", 1e-6)
    res = em.evaluate(T, A, B, CAM, pe, noise, 0.98, "paper")
    Ca, Cb = em.seed_frame(T[None], A, CAM.d)[0], em.seed_frame(T[None], B, CAM.d)[0]
    eps, ok, okf = em.montecarlo_samples(Ca, Cb, res.image_length_mm[0], CAM, pe, noise, rng, 400_000,
                                         motion="differential")
    tot = eps.sum(1)
    assert res.total_mse_mm2[0] == pytest.approx(np.mean(tot ** 2), rel=0.03)
    # and it is not the sum of the per-entity MSEs: the shared pose error correlates them
    assert abs(res.total_mse_mm2[0] - res.mse_mm2[0].sum()) > 0.05 * res.mse_mm2[0].sum()


# ----------------------------------------------------------- closed-form cases


def test_pixel_quantization_only_matches_the_triangular_law(rng):
    """No pose error, an axis-aligned segment, independent sub-pixel phases per endpoint (seed 000's
    assumption, grid="independent"): P(|T| <= dL) = 1 - (1 - dL/r)^2 (T triangular on [-r, r]).
    The shared grid of a real sensor: tests/unit/test_shared_grid.py."""
    T, A, B = head_on(1000.0, 40.0)            # L = 80 mm * 25/1000 on the sensor
    L = 80.0 * CAM.d / 1000.0
    dL = 0.5 * CAM.pixel_pitch_mm[0]
    acc = 1.0 - dL / L
    pe = PoseError((0.0,) * 3, (0.0,) * 3)
    exact = 1.0 - (1.0 - 0.5) ** 2
    assert em.evaluate(T, A, B, CAM, pe, PIXEL, acc, "paper").probability[0, 0] == pytest.approx(exact, abs=1e-3)
    assert em.evaluate(T, A, B, CAM, pe, PIXEL, acc, "default", grid="independent").probability[0, 0] == \
        pytest.approx(exact, abs=1e-3)
    mc = em.evaluate(T, A, B, CAM, pe, PIXEL, acc, "montecarlo", rng=rng, samples=400_000, grid="independent")
    assert abs(mc.probability[0, 0] - exact) < 4 * mc.extra["probability_se"][0, 0]


def test_subpixel_noise_only_matches_the_gaussian_law(rng):
    T, A, B = head_on(1000.0, 40.0)
    L = 80.0 * CAM.d / 1000.0
    sigma_px = 0.1
    noise = MeasurementNoise("subpixel", sigma_px)
    acc = 0.999
    dL = (1 - acc) * L
    exact = 2 * norm.cdf(dL / (np.sqrt(2) * sigma_px * CAM.pixel_pitch_mm[0])) - 1
    pe = PoseError((0.0,) * 3, (0.0,) * 3)
    for model in ("default", "paper"):
        assert em.evaluate(T, A, B, CAM, pe, noise, acc, model).probability[0, 0] == pytest.approx(exact, abs=1e-4)
    mc = em.evaluate(T, A, B, CAM, pe, noise, acc, "montecarlo", rng=rng, samples=300_000)
    assert abs(mc.probability[0, 0] - exact) < 4 * mc.extra["probability_se"][0, 0] + 1e-4


# ---------------------------------------------------- default vs Monte Carlo


CASES = [
    # (Z, half-length, obliquity, offset, rotation variance, accuracy)
    (300.0, 14.0, 0.0, (2.0, -3.0), 0.003, 0.98),
    (800.0, 45.0, 0.6, (8.0, -10.0), 0.003, 0.99),
    (2000.0, 110.0, 1.1, (25.0, -30.0), 0.003, 0.99),
    (900.0, 50.0, 0.4, (60.0, 10.0), 0.003, 0.98),      # near the sensor edge: many lost endpoints
    (800.0, 45.0, 0.6, (8.0, -10.0), 0.0003, 0.99),
    (300.0, 12.0, 1.1, (1.0, 1.0), 0.0003, 0.99),
]


@pytest.mark.parametrize("Z,half,obl,off,rv,acc", CASES)
def test_default_model_agrees_with_monte_carlo(rng, Z, half, obl, off, rv, acc):
    T, A, B = head_on(Z, half, obl, off)
    pe = PoseError((0.03,) * 3, (rv,) * 3)
    d = em.evaluate(T, A, B, CAM, pe, PIXEL, acc, "default")
    mc = em.evaluate(T, A, B, CAM, pe, PIXEL, acc, "montecarlo", rng=rng, samples=300_000)
    se = mc.extra["probability_se"][0, 0]
    assert abs(d.probability[0, 0] - mc.probability[0, 0]) <= 0.005 + 3 * se
    assert abs(d.p_lost[0, 0] - mc.p_lost[0, 0]) <= 0.005 + 3 * se
    assert d.mse_mm2[0, 0] == pytest.approx(mc.mse_mm2[0, 0], rel=0.05)


# The shipped optimizer's pose for the stepped block's e1 + e2 at 0.003 rad^2, accuracy 0.98
# (benchmarks/optimizers.py case 5): the failure region sits 2-3 sigma out in dpsi, where
# the plain probability-scale Gauss rule had one node; it claimed P = 0.9918 / 0.9921
# against a Monte Carlo 0.9825 / 0.9829 (the optimizer had sought out its error).
STEPPED_OPT_T = np.array([[0.070119392143, 0.06222807522, 0.99559577013, -160.33920089647],
                          [0.663766135678, -0.747940182854, 0.0, -37.2766811211],
                          [0.744646082359, 0.660842757036, -0.09375, 1453.371479882795],
                          [0.0, 0.0, 0.0, 1.0]])


def test_default_model_holds_at_an_optimised_pose(rng):
    from controller.recipe import load_recipe
    from pathlib import Path
    r = load_recipe(Path(__file__).resolve().parents[2] / "config" / "recipes" / "stepped_block.yaml")
    idx = [i for i, e in enumerate(r.entities) if e.name in ("e1", "e2")]
    A, B = (x[idx] for x in r.endpoints)
    pe = PoseError((0.03,) * 3, (0.003,) * 3)
    T = STEPPED_OPT_T[None]
    d = em.evaluate(T, A, B, r.camera, pe, PIXEL, 0.98, "default")
    mc = em.evaluate(T, A, B, r.camera, pe, PIXEL, 0.98, "montecarlo", rng=rng, samples=400_000)
    se = mc.extra["probability_se"][0]
    assert np.all(np.abs(d.probability[0] - mc.probability[0]) <= 0.002 + 3 * se), (d.probability, mc.probability)


def test_paper_model_overstates_p_when_rotations_are_noisy(rng):
    """seed-notes: at seed 001's 0.003 rad^2 the first-order Gaussian overstates P."""
    T, A, B = head_on(800.0, 45.0, 0.6, (8.0, -10.0))
    pe = PoseError((0.03,) * 3, (0.003,) * 3)
    p = em.evaluate(T, A, B, CAM, pe, PIXEL, 0.99, "paper").probability[0, 0]
    mc = em.evaluate(T, A, B, CAM, pe, PIXEL, 0.99, "montecarlo", rng=rng, samples=100_000)
    assert p > mc.extra["probability_no_lost"][0, 0] + 0.05
    assert p > mc.probability[0, 0] + 0.1


def test_exact_and_differential_motion_agree_for_small_rotations(rng):
    T, A, B = head_on(800.0, 45.0, 0.3, (5.0, 5.0))
    pe = PoseError((0.03,) * 3, (1e-6,) * 3)
    r1 = em.evaluate(T, A, B, CAM, pe, PIXEL, 0.995, "montecarlo", rng=np.random.default_rng(1), samples=200_000)
    r2 = em.evaluate(T, A, B, CAM, pe, PIXEL, 0.995, "montecarlo", rng=np.random.default_rng(1), samples=200_000,
                     motion="differential")
    assert r1.probability[0, 0] == pytest.approx(r2.probability[0, 0], abs=3e-3)


# ------------------------------------------------------ defined results, errors


@pytest.mark.parametrize("model", em.MODELS)
def test_camera_looking_away_gives_p_zero_not_nan(rng, model):
    T = cam_T_world_look_at([0.0, 0.0, -1000.0], [0.0, 0.0, -2000.0])   # looking away from the part
    A, B = np.array([[-10.0, 0, 0]]), np.array([[10.0, 0, 0]])
    r = em.evaluate(T, A, B, CAM, PoseError(), PIXEL, 0.98, model, rng=rng, **({"samples": 1000} if model == "montecarlo" else {}))
    assert r.probability[0, 0] == 0.0
    assert not r.measurable[0, 0]
    assert np.isfinite(r.probability).all()


@pytest.mark.parametrize("model", em.MODELS)
def test_a_set_with_an_unmeasurable_entity_has_no_finite_total_mse(rng, model):
    """Nothing measurable (or one entity of the set not measurable) is never a good total MSE:
    +inf, not the 0.0 of an empty sum that a total-MSE objective would take for perfect."""
    kw = {"samples": 2000} if model == "montecarlo" else {}
    away = cam_T_world_look_at([0.0, 0.0, -1000.0], [0.0, 0.0, -2000.0])
    T, A, B = head_on()
    A2, B2 = np.vstack([A, [[0.0, 0, 0]]]), np.vstack([B, [[0.0, 0, 50.0]]])   # + one end-on segment
    r = em.evaluate(np.stack([away, T, T]), A2, B2, CAM, PoseError(), PIXEL, 0.98, model, rng=rng, **kw)
    assert r.total_mse_mm2[0] == np.inf and r.total_mse_mm2[1] == np.inf
    one = em.evaluate(T, A, B, CAM, PoseError(), PIXEL, 0.98, model, rng=rng, **kw)
    assert 0 < one.total_mse_mm2[0] < np.inf


def test_montecarlo_total_mse_is_the_summed_errors_mse(rng):
    """The Monte Carlo's total MSE (it was NaN): the simulated MSE of the summed length errors,
    against the paper model's eq. (17) where the first-order model holds."""
    T = cam_T_world_look_at([0.0, 0.0, -800.0], [0.0, 0.0, 0.0], up=(0.0, -1.0, 0.0))
    A = np.array([[-40.0, -20.0, 0.0], [-30.0, 25.0, 10.0]])
    B = np.array([[40.0, -20.0, 20.0], [35.0, 20.0, -10.0]])
    pe = PoseError((0.03,) * 3, (1e-6,) * 3)
    noise = MeasurementNoise("subpixel", 1e-6)
    paper = em.evaluate(T, A, B, CAM, pe, noise, 0.98, "paper")
    mc = em.evaluate(T, A, B, CAM, pe, noise, 0.98, "montecarlo", rng=rng, samples=200_000, motion="differential")
    assert mc.total_mse_mm2[0] == pytest.approx(paper.total_mse_mm2[0], rel=0.03)


@pytest.mark.parametrize("model", ("default", "paper"))
def test_end_on_segment_cannot_be_measured(model):
    T = cam_T_world_look_at([0.0, 0.0, -1000.0], [0.0, 0.0, 0.0])
    A, B = np.array([[0.0, 0, 0]]), np.array([[0.0, 0, 50.0]])    # along the optical axis
    r = em.evaluate(T, A, B, CAM, PoseError(), PIXEL, 0.98, model)
    assert r.probability[0, 0] == 0.0 and not r.measurable[0, 0]


def test_vectorised_over_poses_and_entities():
    Ts = np.stack([head_on(z)[0] for z in (600.0, 900.0, 1500.0)])
    A = np.array([[-30.0, 0, 0], [0, -20.0, 0]])
    B = np.array([[30.0, 0, 0], [0, 25.0, 5.0]])
    r = em.evaluate(Ts, A, B, CAM, PoseError(), PIXEL, 0.98, "default")
    assert r.probability.shape == (3, 2) and r.total_mse_mm2.shape == (3,)
    single = em.evaluate(Ts[1], A[1:], B[1:], CAM, PoseError(), PIXEL, 0.98, "default")
    assert single.probability[0, 0] == pytest.approx(r.probability[1, 1], abs=1e-12)


def test_bad_inputs_are_refused():
    T, A, B = head_on()
    with pytest.raises(ValueError, match="accuracy"):
        em.evaluate(T, A, B, CAM, PoseError(), PIXEL, 1.5)
    with pytest.raises(ValueError, match="rotation_var_rad2"):
        PoseError((0.03,) * 3, (-1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="model"):
        em.evaluate(T, A, B, CAM, PoseError(), PIXEL, 0.98, "magic")
    with pytest.raises(ValueError, match="same shape"):
        em.evaluate(T, A, np.zeros((2, 3)), CAM, PoseError(), PIXEL, 0.98)


@pytest.mark.parametrize("kw", [{"n_xp": 0}, {"n_scan": 1}, {"n_x": 2.5}, {"kappa": 0.5}, {"window": 0.0},
                                {"tol_y": 0.0}, {"tol_y": float("nan")}])
def test_default_model_refuses_bad_quadrature_settings(kw):
    T, A, B = head_on()
    with pytest.raises(ValueError, match="default model"):
        em.evaluate(T, A, B, CAM, PoseError((0.03,) * 3, (0.003,) * 3), PIXEL, 0.98, "default", **kw)


@pytest.mark.parametrize("model", ["default", "montecarlo"])
def test_a_set_with_an_entity_off_the_sensor_has_no_finite_total_mse(rng, model):
    """An entity in front of the camera but never on the sensor (p_lost 1) is not a small MSE in
    the set's total: +inf (review: `viper evaluate` summed top_front's finite MSE while its lost
    was 1.000). The paper model does not model the sensor's edges (p_lost NaN)."""
    kw = {"samples": 2000} if model == "montecarlo" else {}
    T, A, B = head_on(half=30.0)
    off = np.array([[400.0, 0.0, 0.0]])                      # far beside the field of view
    A2, B2 = np.vstack([A, A[:1] + off]), np.vstack([B, B[:1] + off])
    r = em.evaluate(T, A2, B2, CAM, PoseError(), PIXEL, 0.98, model, rng=rng, **kw)
    assert r.measurable[0].all() and r.p_lost[0, -1] == pytest.approx(1.0) and r.p_lost[0, 0] < 0.01
    assert r.total_mse_mm2[0] == np.inf
    one = em.evaluate(T, A, B, CAM, PoseError(), PIXEL, 0.98, model, rng=rng, **kw)
    assert 0 < one.total_mse_mm2[0] < np.inf
