"""One pixel grid for both endpoints (seed-notes): the pixel model's length error of a fixed,
axis-aligned segment takes two values, -alpha r (probability 1 - alpha) and (1 - alpha) r
(probability alpha), variance alpha (1 - alpha) r^2 -- not the r^2 / 6 of independent phases
(seed 000 eq. 20). Closed form against the Monte Carlo and the default model; shared and
independent simulations differ where they should and agree where they should."""
import numpy as np
import pytest

from planner.camera import CameraModel, seed_camera
from planner.error_model.models import evaluate, montecarlo_samples, seed_frame, shared_grid_atoms
from planner.model import MeasurementNoise, PoseError

CAM = seed_camera()                  # r_x 0.01 mm, r_y 0.013 mm, f 25 mm
NOISE = MeasurementNoise("pixel")
STILL = PoseError((0.0,) * 3, (0.0,) * 3)


def _segment(alpha_px: float, n_px: int = 40):
    """A pose looking straight down (OpenCV: z along the optical axis) and an x-aligned segment
    whose image is n_px + alpha_px pixels long."""
    T = np.eye(4)
    T[2, 3] = 500.0
    d = CAM.d
    Z = 500.0
    L_img = (n_px + alpha_px) * CAM.pixel_pitch_mm[0]
    half = 0.5 * L_img * (Z - 0.0) / d      # object half-length: x_img = d X / Z (seed frame C3 - d = Z)
    A = np.array([[-half + 1.3, 0.7, 0.0]])
    B = np.array([[half + 1.3, 0.7, 0.0]])
    return T, A, B


def _mc(T, A, B, pe, grid, n=200_000, seed=0):
    Ca, Cb = seed_frame(T[None], A, CAM.d)[0], seed_frame(T[None], B, CAM.d)[0]
    L = evaluate(T[None], A, B, CAM, STILL, MeasurementNoise("subpixel", 0.0), 0.5, "paper").image_length_mm[0]
    eps, ok, _ = montecarlo_samples(Ca, Cb, L, CAM, pe, NOISE, np.random.default_rng(seed), n, grid=grid)
    assert ok.all()
    return eps[:, 0], L[0]


@pytest.mark.parametrize("alpha", [0.3, 0.5, 0.85])
def test_shared_grid_is_two_valued_with_the_closed_form_law(alpha):
    T, A, B = _segment(alpha)
    r = CAM.pixel_pitch_mm[0]
    eps, L = _mc(T, A, B, STILL, "shared")
    a = (L / r) % 1.0
    assert a == pytest.approx(alpha, abs=1e-6)
    vals = np.unique(np.round(eps / r, 6))
    np.testing.assert_allclose(vals, [-a, 1 - a], atol=1e-5)
    frac_up = np.mean(eps > 0)
    assert frac_up == pytest.approx(a, abs=4 * np.sqrt(a * (1 - a) / eps.size))
    assert np.var(eps) == pytest.approx(a * (1 - a) * r * r, rel=0.02)
    # the closed form the default model uses
    atoms, w = shared_grid_atoms(np.array([L, 0.0]), CAM)
    assert np.sum(w * atoms ** 2) == pytest.approx(a * (1 - a) * r * r, rel=1e-9)
    # independent phases: triangular on [-r, r], variance r^2 / 6 whatever alpha
    eps_i, _ = _mc(T, A, B, STILL, "independent")
    assert np.var(eps_i) == pytest.approx(r * r / 6, rel=0.02)


def test_default_model_shared_grid_probability_matches_the_closed_form_and_mc():
    """alpha = 0.3, dL = 0.5 px: the shared grid gives P = 1 - alpha = 0.7 exactly (the error is
    -0.3 px or +0.7 px); independent phases would give 1 - 0.5^2 = 0.75."""
    T, A, B = _segment(0.3)
    r = CAM.pixel_pitch_mm[0]
    L = 40.3 * r
    acc = 1.0 - 0.5 * r / L
    P = evaluate(T[None], A, B, CAM, STILL, NOISE, acc, "default").probability[0, 0]
    assert P == pytest.approx(0.7, abs=1e-5)
    P_ind = evaluate(T[None], A, B, CAM, STILL, NOISE, acc, "default", grid="independent").probability[0, 0]
    assert P_ind == pytest.approx(0.75, abs=1e-3)
    mc = evaluate(T[None], A, B, CAM, STILL, NOISE, acc, "montecarlo", rng=1, samples=100_000)
    assert abs(mc.probability[0, 0] - 0.7) < 4 * mc.extra["probability_se"][0, 0] + 1e-9


def test_shared_and_independent_differ_for_short_images_and_agree_with_pose_jitter_on_the_mean_square():
    """With a little pose jitter (shop-floor robot) the shared grid still decides P for a
    tolerance under ~1.5 px: the default model follows the shared-grid Monte Carlo, not the
    independent one; the paper model (independent phases, as printed) differs."""
    T, A, B = _segment(0.3, n_px=20)
    pe = PoseError((0.0025,) * 3, (1e-8,) * 3)
    r = CAM.pixel_pitch_mm[0]
    L = 20.3 * r
    acc = 1.0 - 0.5 * r / L
    shared = evaluate(T[None], A, B, CAM, pe, NOISE, acc, "montecarlo", rng=2, samples=200_000)
    indep = evaluate(T[None], A, B, CAM, pe, NOISE, acc, "montecarlo", rng=2, samples=200_000, grid="independent")
    dflt = evaluate(T[None], A, B, CAM, pe, NOISE, acc, "default").probability[0, 0]
    ps, pi = shared.probability[0, 0], indep.probability[0, 0]
    assert abs(ps - pi) > 0.03                        # they differ where they should
    assert abs(dflt - ps) < 0.01 and abs(dflt - pi) > 0.03
    # a long image and a wide tolerance: both give P ~ 1, no difference to see
    T2, A2, B2 = _segment(0.3, n_px=300)
    acc2 = 1.0 - 3.0 * r / (300.3 * r)
    s2 = evaluate(T2[None], A2, B2, CAM, pe, NOISE, acc2, "montecarlo", rng=3, samples=50_000).probability[0, 0]
    i2 = evaluate(T2[None], A2, B2, CAM, pe, NOISE, acc2, "montecarlo", rng=3, samples=50_000,
                  grid="independent").probability[0, 0]
    assert s2 == pytest.approx(1.0) and i2 == pytest.approx(1.0)


def _diagonal(n_px: float, angle_deg: float, Z: float = 600.0):
    """A pose looking straight down and a segment whose image is n_px pixels (x pitch) long at
    angle_deg to the sensor's x axis, off the image centre."""
    T = np.eye(4)
    T[2, 3] = Z
    half = 0.5 * n_px * CAM.pixel_pitch_mm[0] * Z / CAM.d
    u = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg)), 0.0])
    c = np.array([3.1, -2.2, 0.0])
    return T, (c - half * u)[None], (c + half * u)[None]


@pytest.mark.parametrize("n_px, angle, acc", [(120.0, 37.0, 0.99), (61.0, 52.0, 0.99), (84.0, 0.0, 0.99),
                                              (25.0, 45.0, 0.96)])
def test_default_model_on_one_grid_follows_the_monte_carlo_when_the_arm_turns_the_image(n_px, angle, acc):
    """Seed 000's rotation variance (0.0003 rad^2): the turn about the optical axis moves each
    axis length by about a pixel (sd) but the length not at all. The shared lattice still
    decides P; the turn must move both axes together. (Taken as independent Gaussians per axis,
    the default model gave P 0.58 where the shared-grid Monte Carlo gives 0.994, on a 120 px
    image at seed 000's camera.) Also axis-aligned and short images."""
    T, A, B = _diagonal(n_px, angle)
    pe = PoseError((0.03,) * 3, (0.0003,) * 3)
    mc = evaluate(T[None], A, B, CAM, pe, NOISE, acc, "montecarlo", rng=5, samples=200_000)
    p_mc, se = mc.probability[0, 0], mc.extra["probability_se"][0, 0]
    p = evaluate(T[None], A, B, CAM, pe, NOISE, acc, "default").probability[0, 0]
    assert abs(p - p_mc) <= 0.005 + 3 * se, (p, p_mc, se)


@pytest.mark.parametrize("camera, a, b, p_old", [
    ("seed000", [-36.9288, -19.8151, 1875.3438], [-42.4387, -104.908, 2002.7778], 0.7235),   # spread
    ("5MP", [12.065, -28.3139, 825.7166], [12.8316, -33.4553, 831.1106], 0.6007),           # short
    ("seed000", [9.8789, -8.248, 608.8966], [-20.0426, -8.248, 617.0266], 0.7606)])        # axis-aligned
def test_default_model_on_one_grid_at_seed_001s_rotation_variance(camera, a, b, p_old):
    """0.003 rad^2, tolerance about a pixel (accuracy 0.99), benchmark cases (camera frame):
    the turns move the axis lengths by pixels, out of the lattice's range, where the model used
    the independent-phase kernel (the old P, p_old: 0.04-0.09 off the shared-grid Monte Carlo)
    and, for short images, the lattice with lost endpoints taken as independent. Now the nested
    quadrature takes the one-grid table (shared_grid_table)."""
    cam = CAM if camera == "seed000" else CameraModel((0.00345, 0.00345), 2448, 2048, 25.0, f_number=8.0)
    A, B = np.array([a]), np.array([b])
    pe = PoseError((0.03,) * 3, (0.003,) * 3)
    mc = evaluate(np.eye(4)[None], A, B, cam, pe, NOISE, 0.99, "montecarlo", rng=11, samples=400_000)
    p_mc, se = mc.probability[0, 0], mc.extra["probability_se"][0, 0]
    p = evaluate(np.eye(4)[None], A, B, cam, pe, NOISE, 0.99, "default").probability[0, 0]
    assert abs(p_old - p_mc) > 0.03                         # the case tells the old model apart
    assert abs(p - p_mc) <= 0.005 + 3 * se, (p, p_mc, se)


def test_one_grid_table_core_is_the_four_atom_law_averaged_over_the_direction(rng):
    """The compiled table (shared_grid_kernel.table_core) against the same law in numpy,
    directly: the four lattice lengths of floor(q) and floor(q) + 1 per axis with tent weights."""
    from planner.error_model.shared_grid import phi_rule
    from planner.error_model.shared_grid_kernel import table_core
    S, T = 7, 33
    pitch = np.array([0.01, 0.013])
    L = rng.uniform(0.05, 3.0, S)
    dL = 0.01 * L
    R = dL + 0.02
    beta, sb = rng.uniform(0, 2 * np.pi, S), rng.uniform(0.0, 0.06, S)
    t = np.linspace(-1.0, 1.0, T)
    tb, wb = phi_rule(24)
    got = table_core(L, dL, R, beta, sb, t, tb, wb, 0.01, 0.013)
    from test_shared_grid_kernel import _numpy_table           # the same law in numpy (one copy)
    assert np.allclose(got, _numpy_table(L, dL, R, beta, sb, t, tb, wb, pitch), atol=1e-12)
    assert np.all((got >= -1e-12) & (got <= 1 + 1e-12))


FIVE_MP = CameraModel((0.00345, 0.00345), 2448, 2048, 25.0, f_number=8.0)


@pytest.mark.parametrize("rv, acc, a, b, tol", [
    # benchmarks/error_model.py "aligned 5MP 0.003 acc 0.99", cases 2 and 6 (camera frame): the one-grid
    # table has kinks a pixel apart, which the fixed 6-node inner rule missed by 0.007 / 0.009
    (0.003, 0.99, [[-14.930199, -13.735378, 358.754173], [-9.314127, 11.431532, 419.653757]],
     [[19.324667, -13.735378, 361.527045], [18.74714, 11.431532, 426.313072]], 0.003),
    # "spread 5MP 1e-8 acc 0.999", cases 0, 4 and 11: the translations' depth change scales both axes
    # together, which the lattice had taken as independent per axis (P 0.006 over)
    (1e-8, 0.999, [[53.927154, 50.931362, 1130.93795], [104.342622, -130.851165, 1249.098991],
                   [-54.74741, 30.674463, 695.511573]],
     [[-37.1438, -8.904468, 1189.566344], [1.462323, 51.267874, 1441.571692], [61.028776, -41.675377, 740.498731]],
     0.002)])
def test_default_model_holds_at_the_benchmarks_worst_rows(rv, acc, a, b, tol):
    """The default model against the shared-grid Monte Carlo (400,000 samples) at the cases of the
    benchmark's two rows that were over 0.005 (2026-12-24: 0.0089 and 0.0064)."""
    A, B = np.array(a), np.array(b)
    pe = PoseError((0.03,) * 3, (rv,) * 3)
    mc = evaluate(np.eye(4)[None], A, B, FIVE_MP, pe, NOISE, acc, "montecarlo", rng=7, samples=400_000)
    p_mc, se = mc.probability[0], mc.extra["probability_se"][0]
    p = evaluate(np.eye(4)[None], A, B, FIVE_MP, pe, NOISE, acc, "default").probability[0]
    assert np.all(np.abs(p - p_mc) <= tol + 3 * se), (p, p_mc, se)


def test_the_joint_image_motion_splits_into_a_correlated_part_and_independent_axes(rng):
    """split_correlated: r r^T + diag(s^2) is the covariance exactly, s real; a diagonal
    covariance has no correlated part, a rank-one one no independent part."""
    from planner.error_model.shared_grid import split_correlated
    G = rng.normal(size=(50, 2, 2))
    cov = G @ np.swapaxes(G, -1, -2)
    cov[:5, 0, 1] = cov[:5, 1, 0] = 0.0
    v = rng.normal(size=(5, 2))
    cov[5:10] = v[:, :, None] * v[:, None, :]
    r, s = split_correlated(cov)
    back = r[:, :, None] * r[:, None, :] + np.eye(2) * (s ** 2)[:, None, :]
    assert np.allclose(back, cov, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(s)) and np.all(s >= 0)
    assert np.allclose(r[:5], 0.0) and np.allclose(s[5:10], 0.0, atol=1e-7)
