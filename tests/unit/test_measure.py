"""Edge measurement (controller/measure/edges.py) on analytically rendered polygons with known truth."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ndtr

from controller.measure.edges import EdgeTarget, MeasureInputError, back_project_to_line, measure_edges
from controller.measure.crb import polygon_bounds
from controller.measure.model import step_response
from sim.render_polygon import blurred_polygon_image, polygon_coverage, quantize

W, H = 400, 360
LOW, HIGH = 50.0, 210.0


def quad_targets(V, P=None, names=None):
    P = V if P is None else P
    n = len(P)
    names = names or [f"s{i}" for i in range(n)]
    return [EdgeTarget(names[i], tuple(P[i]), tuple(P[(i + 1) % n]),
                       adjacent1_px=tuple(P[(i - 1) % n]), adjacent2_px=tuple(P[(i + 2) % n]))
            for i in range(n)]


def rect(cx, cy, w, h, ang=0.0):
    c, s = np.cos(ang), np.sin(ang)
    pts = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
    return pts @ np.array([[c, s], [-s, c]]) + [cx, cy]


def endpoint_errors(res, V):
    e = []
    for i in range(len(V)):
        m = res[f"s{i}"]
        assert m.ok, m.reason
        e.append(np.hypot(*(np.array(m.quality["p1_px"]) - V[i])))
        e.append(np.hypot(*(np.array(m.quality["p2_px"]) - V[(i + 1) % len(V)])))
    return np.array(e)


# ----------------------------------------------------------------------------- the model

@pytest.mark.parametrize("theta", [0.0, 0.3, np.pi / 4, 1.2])
@pytest.mark.parametrize("sigma", [0.4, 1.0, 2.0])
def test_step_response_matches_quadrature_over_the_pixel(theta, sigma):
    # independent: average Phi(s'/sigma) over a dense grid inside the unit pixel square
    g = (np.arange(200) + 0.5) / 200 - 0.5
    gx, gy = np.meshgrid(g, g)
    n = np.array([np.cos(theta), np.sin(theta)])
    for s in (-2.3, -0.6, 0.0, 0.37, 1.9):
        ref = ndtr((s + gx * n[0] + gy * n[1]) / sigma).mean()
        assert step_response(np.array([s]), theta, sigma)[0] == pytest.approx(ref, abs=2e-5)


def test_polygon_coverage_is_exact_area():
    V = np.array([[10.3, 5.2], [60.7, 8.9], [55.1, 50.4], [8.2, 45.0]])
    cov = polygon_coverage(V, 80, 60)
    x, y = V[:, 0], V[:, 1]
    area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    assert cov.sum() == pytest.approx(area, rel=1e-12)
    # a pixel cut by one edge: half-plane area inside the square, by quadrature
    g = (np.arange(400) + 0.5) / 400 - 0.5
    gx, gy = np.meshgrid(g, g)
    i, j = 5, 30                      # crossed by the top edge (10.3,5.2)-(60.7,8.9)
    p, q = V[0], V[1]
    side = (q[0] - p[0]) * (i + gy - p[1]) - (q[1] - p[1]) * (j + gx - p[0])
    assert cov[i, j] == pytest.approx(np.mean(side > 0), abs=3e-3)


# ----------------------------------------------------------------------- known positions

def test_straight_edges_at_known_subpixel_positions():
    V = np.array([[100.37, 80.81], [300.12, 80.81], [300.12, 260.55], [100.37, 260.55]])
    img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=0.7)
    res = measure_edges(img, quad_targets(V, V + [1.7, -2.2]))
    err = endpoint_errors(res, V)
    assert err.max() < 2e-3
    assert res["s0"].length_px == pytest.approx(300.12 - 100.37, abs=3e-3)
    assert res["s0"].quality["blur_px"] == pytest.approx(0.7, rel=0.05)


def test_rotated_edges_at_many_angles(rng):
    ratios = []
    sd = 1.6
    for ang in np.deg2rad(np.arange(0.0, 180.0, 7.3)):
        V = rect(200.3, 180.6, 220, 170, ang)
        img = quantize(blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=1.0)
                       + rng.normal(0, sd, (H, W)))
        P = V + rng.uniform(-2.0, 2.0, 2)
        res = measure_edges(img, quad_targets(V, P))
        err = endpoint_errors(res, V)
        bound = polygon_bounds(V, level_in=HIGH, level_out=LOW, blur_px=1.0, noise_sd=sd, shape=(H, W))
        b = np.repeat(bound["corner_rms"], 2)
        ratios.append(err / np.roll(b, -1))
    r = np.concatenate(ratios)
    assert np.sqrt(np.mean(r ** 2)) < 1.6          # near the Cramer-Rao bound
    assert r.max() < 6.0


def test_blurred_edge():
    V = rect(200.0, 180.0, 240, 180, 0.21)
    img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=2.5)
    res = measure_edges(img, quad_targets(V, V + [-2.5, 1.5]))
    err = endpoint_errors(res, V)
    assert err.max() < 0.01
    assert res["s1"].quality["blur_px"] == pytest.approx(2.5, rel=0.03)


def test_corner_sd_from_the_fit_tracks_the_bound(rng):
    V = rect(200.0, 180.0, 240, 180, 0.4)
    sd = 3.2
    img = quantize(blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=1.0) + rng.normal(0, sd, (H, W)))
    res = measure_edges(img, quad_targets(V))
    bound = polygon_bounds(V, level_in=HIGH, level_out=LOW, blur_px=1.0, noise_sd=sd, shape=(H, W))
    q = res["s0"].quality
    assert q["length_sd_px"] == pytest.approx(bound["length_sd"][0], rel=0.5)


# ---------------------------------------------------------------- clutter and occlusion

def test_neighbouring_weaker_edge_and_texture_are_rejected(rng):
    V = rect(200.0, 180.0, 240, 170, 0.05)
    img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=1.0)
    # a weaker parallel stripe 9 px outside the top side, and blobs of texture on the face
    stripe = rect(200.0, 180.0, 240, 170 + 18, 0.05)
    img += 0.4 * (blurred_polygon_image(stripe, W, H, low=0, high=HIGH - LOW, blur_px=1.0)
                  - blurred_polygon_image(V, W, H, low=0, high=HIGH - LOW, blur_px=1.0))
    for c in rng.uniform([110, 100], [290, 260], (25, 2)):
        img += 40.0 * polygon_coverage(rect(*c, 3, 3), W, H)
    img = quantize(img + rng.normal(0, 1.6, (H, W)))
    P = V + [0.0, -3.0]                     # the prediction is off toward the stripe
    res = measure_edges(img, quad_targets(V, P))
    err = endpoint_errors(res, V)
    assert err.max() < 0.05


def test_partly_occluded_edge_is_measured_and_flagged(rng):
    V = rect(200.0, 180.0, 240, 170)
    img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=1.0)
    occluder = np.array([[160, 60], [230, 60], [230, 120], [160, 120]], float)   # covers the top side's middle
    cov = blurred_polygon_image(occluder, W, H, low=0.0, high=1.0, blur_px=1.0)
    img = img * (1 - cov) + 120.0 * cov
    img = quantize(img + rng.normal(0, 1.6, (H, W)))
    res = measure_edges(img, quad_targets(V))
    top = res["s0"]
    assert top.ok, top.reason
    assert top.quality["occluded_fraction"] > 0.2
    assert top.length_px == pytest.approx(240.0, abs=0.05)


def test_occluded_endpoint_fails():
    V = rect(200.0, 180.0, 240, 170)
    img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=1.0)
    occluder = rect(V[1, 0], V[1, 1], 50, 50)            # hides the top-right corner
    cov = blurred_polygon_image(occluder, W, H, low=0.0, high=1.0, blur_px=1.0)
    img = img * (1 - cov) + 120.0 * cov
    res = measure_edges(img, quad_targets(V))
    assert not res["s0"].ok and "occluded" in res["s0"].reason
    assert res["s2"].ok, res["s2"].reason                  # the opposite side is unaffected
    assert np.isnan(res["s0"].length_px)


def test_edge_running_off_the_image_is_reported_not_measured():
    V = rect(330.0, 180.0, 200, 170)                      # the right part leaves the image
    img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=1.0)
    res = measure_edges(img, quad_targets(V))
    for name in ("s0", "s2"):                             # top and bottom run off the image
        assert not res[name].ok and "off the image" in res[name].reason
        assert np.isnan(res[name].length_px)
    assert res["s3"].ok, res["s3"].reason                  # the left side is whole
    assert res["s3"].length_px == pytest.approx(170.0, abs=0.01)


def test_endpoint_by_edge_extent_without_adjacent_edges():
    V = rect(200.0, 180.0, 240, 170)
    img = blurred_polygon_image(V, W, H, low=LOW, high=HIGH, blur_px=1.0)
    t = EdgeTarget("top", tuple(V[0] + [2, 1]), tuple(V[1] + [-2, 1]))
    m = measure_edges(img, [t])["top"]
    assert m.ok, m.reason
    assert m.quality["endpoint_method"] == ["extent", "extent"]
    assert m.length_px == pytest.approx(240.0, abs=0.1)


# ----------------------------------------------------------------------------- failures

def test_uniform_image_fails_every_entity():
    V = rect(200.0, 180.0, 240, 170)
    for img in (np.full((H, W), 128, np.uint8), np.zeros((H, W), np.uint8), np.full((H, W), 255, np.uint8)):
        res = measure_edges(img, quad_targets(V))
        assert all(not m.ok and "no edges" in m.reason for m in res.values())


def test_noise_only_image_finds_no_edge(rng):
    V = rect(200.0, 180.0, 240, 170)
    img = quantize(128 + rng.normal(0, 3, (H, W)))
    res = measure_edges(img, quad_targets(V))
    assert all(not m.ok for m in res.values())
    assert all("no edge" in m.reason or "edge" in m.reason for m in res.values())


def test_saturated_edge_fails():
    V = rect(200.0, 180.0, 240, 170)
    img = quantize(blurred_polygon_image(V, W, H, low=120, high=400, blur_px=1.0))
    res = measure_edges(img, quad_targets(V))
    assert all(not m.ok and "saturated" in m.reason for m in res.values())


@pytest.mark.parametrize("bad, what", [
    (np.zeros((0, 0), np.uint8), "empty"),
    (np.zeros((H, W), complex), "dtype"),
    (np.zeros((2, H, W, 5), np.uint8), "shape"),
    ([[1, 2], [3, 4]], "numpy array"),
    (np.full((H, W), np.nan), "NaN"),
])
def test_bad_images_raise_a_clear_error(bad, what):
    with pytest.raises(MeasureInputError, match=what):
        measure_edges(bad, quad_targets(rect(200.0, 180.0, 240, 170)))


def test_wrong_size_is_an_error():
    img = np.zeros((H, W), np.uint8)
    with pytest.raises(MeasureInputError, match="does not match"):
        measure_edges(img, [], expected_shape=(480, 512))


def test_non_finite_prediction_is_a_failed_record():
    img = blurred_polygon_image(rect(200.0, 180.0, 240, 170), W, H, low=LOW, high=HIGH, blur_px=1.0)
    res = measure_edges(img, [EdgeTarget("x", (np.nan, 1.0), (5.0, 5.0))])
    assert not res["x"].ok and "finite" in res["x"].reason


# -------------------------------------------------------------------------- back-projection

def test_back_projection_onto_the_cad_line():
    K = np.array([[2500.0, 0, 255.5], [0, 1923.0, 239.5], [0, 0, 1]])
    ang = 0.3
    R = np.array([[1, 0, 0], [0, np.cos(ang), -np.sin(ang)], [0, np.sin(ang), np.cos(ang)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [-20.0, 10.0, 600.0]
    A, B = np.array([0.0, 0.0, 0.0]), np.array([50.0, 20.0, 5.0])
    X = A + 0.37 * (B - A)
    Xc = R @ X + T[:3, 3]
    uv = (K @ (Xc / Xc[2]))[:2]
    P, dist = back_project_to_line(uv, K, T, A, B)
    assert np.allclose(P, X, atol=1e-8) and dist < 1e-8
