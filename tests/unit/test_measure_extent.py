"""Issue 19, item 7: every length the measurement reports ok carries an uncertainty its precision
check accepted (the extent endpoint included), a noisy edge is still found, and an entity found far
from its prediction (the part not where the planned pose puts it) is flagged, not measured ok."""
from __future__ import annotations

import math

import numpy as np

from controller.measure.crb import polygon_bounds
from controller.measure.edges import EdgeTarget, MeasureOptions, measure_edges, targets_from_cad
from planner.geometry import cam_T_world_look_at, matrix_from_rotvec, transform
from sim.render_polygon import blurred_polygon_image, quantize

LOW, HIGH = 50.0, 210.0


def _rect(rng, c=(200.0, 150.0), half=(90.0, 60.0)):
    a = rng.uniform(0, np.pi / 2)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return np.asarray(c) + rng.uniform(-10, 10, 2) + np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half @ R.T


def test_an_extent_endpoint_has_an_honest_uncertainty_and_is_checked():
    """No adjacent edge given: both ends of a side are extent endpoints. Their reported length sd
    must match the errors of fresh draws (Monte Carlo over noise and sub-pixel placement), and
    at a noise where the ends are too uncertain the side fails with the reason. Before: no sd at
    all for an extent endpoint (length_sd_px missing), and every one reported ok."""
    rng = np.random.default_rng(11)
    z, blur, sd = [], 1.0, 0.025 * (HIGH - LOW)
    for _ in range(16):
        V = _rect(rng)
        img = quantize(blurred_polygon_image(V, 400, 300, low=LOW, high=HIGH, blur_px=blur)
                       + rng.normal(0, sd, (300, 400)))
        P = V + rng.uniform(-1, 1, V.shape)
        m = measure_edges(img, [EdgeTarget("s", tuple(P[0]), tuple(P[1]))])["s"]
        if not m.ok:
            assert "uncertain" in m.reason, m.reason
            continue
        assert m.quality["endpoint_method"] == ["extent", "extent"]
        z.append((m.length_px - np.hypot(*(V[1] - V[0]))) / m.quality["length_sd_px"])
    assert len(z) >= 13
    rms = math.sqrt(float(np.mean(np.square(z))))
    assert 0.35 < rms < 1.5, rms         # not understated (fresh draws: 0.5-0.95 at 2-10 % noise)
    # at 25 % noise an extent end is not known to 0.3 px: failed with the reason, never ok without it
    V = _rect(rng)
    img = quantize(blurred_polygon_image(V, 400, 300, low=LOW, high=HIGH, blur_px=1.5)
                   + rng.normal(0, 0.25 * (HIGH - LOW), (300, 400)))
    m = measure_edges(img, [EdgeTarget("s", tuple(V[0]), tuple(V[1]))])["s"]
    assert not m.ok and "uncertain" in m.reason


def _quad(rng, W=512, H=480):
    c = np.array([W / 2, H / 2]) + rng.uniform(-20, 20, 2)
    ang = rng.uniform(0, 2 * np.pi) + np.array([0, 0.5, 1.0, 1.5]) * np.pi + rng.uniform(-0.25, 0.25, 4)
    r = rng.uniform(110, 190, 4)
    return c + np.stack([r * np.cos(ang), r * np.sin(ang)], -1)


def test_edges_at_ten_percent_noise_are_found_and_measured_near_the_bound():
    """benchmarks/measure_accuracy.py's quadrilaterals at 10 % noise and 2 px blur (the hardest
    group): every side found and measured, RMS length error within 1.5x the Cramer-Rao bound
    (an independent 2-D strip fit: 1.06x; 2.0 here for 12 sides). Before: 'no edge found' on about a third of the sides
    (the 0.5-px difference of the raw caliper profile left the gradient peak under 6 sd)."""
    rng = np.random.default_rng(21)
    sd, r2 = 0.10 * (HIGH - LOW), []
    for _ in range(3):
        V = _quad(rng)
        img = quantize(blurred_polygon_image(V, 512, 480, low=LOW, high=HIGH, blur_px=2.0)
                       + rng.normal(0, sd, (480, 512)))
        P = V + rng.uniform(-1.5, 1.5, V.shape)
        tg = [EdgeTarget(f"s{i}", tuple(P[i]), tuple(P[(i + 1) % 4]), adjacent1_px=tuple(P[(i - 1) % 4]),
                         adjacent2_px=tuple(P[(i + 2) % 4])) for i in range(4)]
        res = measure_edges(img, tg)
        bd = polygon_bounds(V, level_in=HIGH, level_out=LOW, blur_px=2.0, noise_sd=sd, shape=(480, 512))
        for i in range(4):
            m = res[f"s{i}"]
            assert m.ok, m.reason
            r2.append(((m.length_px - np.hypot(*(V[(i + 1) % 4] - V[i]))) / bd["length_sd"][i]) ** 2)
    assert math.sqrt(float(np.mean(r2))) < 2.0       # 12 sides (the benchmark's 144: 1.14x)


def _oblique_rectangle_view(shift_rad):
    """A 100 x 60 mm rectangle on z = 0 seen obliquely from about 500 mm (f 2000 px): the image, K,
    and a planned pose rotated by shift_rad about the camera's x axis (the image moves along the
    foreshortened sides)."""
    K = np.array([[2000.0, 0, 400], [0, 2000.0, 300], [0, 0, 1]])
    X = np.array([[0, 0, 0], [100, 0, 0], [100, 60, 0], [0, 60, 0]], float)
    true = cam_T_world_look_at((50, -320, 380), (50, 30, 0), up=(0, 0, 1))
    planned = transform(matrix_from_rotvec((shift_rad, 0, 0)), (0, 0, 0)) @ true
    Xc = X @ true[:3, :3].T + true[:3, 3]
    uv = (Xc[:, :2] / Xc[:, 2:]) * 2000.0 + [400, 300]
    rng = np.random.default_rng(5)
    img = quantize(blurred_polygon_image(uv, 800, 600, low=LOW, high=HIGH, blur_px=1.0)
                   + rng.normal(0, 1.6, (600, 800)))
    ents = [(f"e{i}", X[i], X[(i + 1) % 4]) for i in range(4)]
    return img, K, planned, ents


def test_a_part_found_far_from_its_prediction_is_flagged_with_the_length_error_it_causes():
    """6 px off (the issue's case): every side fails, naming the offset, the limit applied and the
    mm error the planned pose's back-projection makes of it (those under 0.05 mm pass); 1.5 px
    off: measured ok, with the offset in the record. Before: ok, lengths off by tenths of a mm, no flag."""
    img, K, planned, ents = _oblique_rectangle_view(6.0 / 2000.0)
    res = measure_edges(img, targets_from_cad(ents, planned, K), K, planned)
    flagged = [n for n, *_ in ents if not res[n].ok]
    assert sorted(flagged) == ["e1", "e3"]                 # the foreshortened sides: ~0.33 mm
    for name in flagged:
        assert "px from its prediction (limit 4 px)" in res[name].reason, res[name].reason
        assert "may be off by ~0.3" in res[name].reason
    # the estimate of the mm error against the true error (the same image measured with the limit off)
    res = measure_edges(img, targets_from_cad(ents, planned, K), K, planned, options=MeasureOptions(max_offset_px=10.0))
    for name, A, B in ents:
        m = res[name]
        assert m.ok, m.reason
        err = abs(m.length_mm - float(np.linalg.norm(B - A)))
        assert abs(m.quality["offset_length_mm"] - err) < 0.015 + 0.1 * err
    assert max(abs(res[n].length_mm - float(np.linalg.norm(B - A))) for n, A, B in ents) > 0.25   # the 0.29
    img, K, planned, ents = _oblique_rectangle_view(1.5 / 2000.0)
    res = measure_edges(img, targets_from_cad(ents, planned, K), K, planned)
    for name, A, B in ents:
        m = res[name]
        assert m.ok, m.reason
        assert 1.0 < math.hypot(*m.quality["offset_px"]) < 2.0
        assert abs(m.length_mm - float(np.linalg.norm(B - A))) < 0.1
