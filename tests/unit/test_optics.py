"""planner/optics.py: seed 002 eqs. (11)-(12), the depth of field of seed 000 eq. (28), and
seed 002 experiment 1."""
from __future__ import annotations

import numpy as np
import pytest

from planner.camera import CameraModel, seed_camera
from planner.geometry import cam_T_world_look_at, invert, transform
from planner.lens_calibration import depth_range_from_optics
from planner.optics import (depth_of_field, depth_range, fov_angle, image_distance_seed000_eq25,
                            max_aperture, optimal_image_distance, solve_optics)


def blur_diameter(D, a, f, d):
    """Independent geometric blur on a sensor at d of a point at depth D (thin lens):
    the point images at d_D = f D / (D - f); the cone of aperture a cuts the sensor in a
    circle of diameter a |d - d_D| / d_D."""
    dD = f * D / (D - f)
    return a * np.abs(d - dD) / dD


def test_dof_of_eq11_lands_exactly_on_nearest_and_farthest(rng):
    f = 25.0
    c = 0.01
    Dn = rng.uniform(200, 1500, 200)
    Dfar = Dn + rng.uniform(1, 500, 200)
    d = optimal_image_distance(Dn, Dfar, f)
    a = max_aperture(Dn, Dfar, f, c)
    D1, D2 = depth_of_field(a, f, d, c)
    np.testing.assert_allclose(D1, Dfar, rtol=1e-10)
    np.testing.assert_allclose(D2, Dn, rtol=1e-10)
    # and independently: the blur circle at both ends is exactly c
    np.testing.assert_allclose(blur_diameter(Dn, a, f, d), c, rtol=1e-8)
    np.testing.assert_allclose(blur_diameter(Dfar, a, f, d), c, rtol=1e-8)
    # any wider aperture blurs one end beyond c whatever d is (scan d densely)
    i = 0
    ds = np.linspace(d[i] * 0.99, d[i] * 1.01, 20001)
    worst = np.maximum(blur_diameter(Dn[i], a[i] * 1.01, f, ds), blur_diameter(Dfar[i], a[i] * 1.01, f, ds))
    assert worst.min() > c
    assert ds[np.argmin(np.maximum(blur_diameter(Dn[i], a[i], f, ds),
                                   blur_diameter(Dfar[i], a[i], f, ds)))] == pytest.approx(d[i], rel=1e-5)


def test_seed000_eq25_as_printed_misses_the_depth_range():
    f, c = 25.0, 0.01
    Dn, Dfar = 800.0, 1000.0
    d25 = image_distance_seed000_eq25(Dn, Dfar, f)
    d11 = optimal_image_distance(Dn, Dfar, f)
    assert abs(d25 - d11) > 1e-3
    a = max_aperture(Dn, Dfar, f, c)
    D1, D2 = depth_of_field(a, f, d25, c)
    assert not (D2 <= Dn and D1 >= Dfar)     # the printed eq. (25) does not hold the range in focus


def test_degenerate_depths():
    f, c = 25.0, 0.01
    # all points at one depth: any aperture works, d is the thin-lens image distance
    assert max_aperture(500.0, 500.0, f, c) == np.inf
    assert optimal_image_distance(500.0, 500.0, f) == pytest.approx(f * 500 / 475)
    # nearest point inside the focal length: no real image
    assert np.isnan(optimal_image_distance(20.0, 600.0, f))
    assert np.isnan(max_aperture(20.0, 600.0, f, c))
    D1, D2 = depth_of_field(0.1, f, 26.0, c)    # beyond the hyperfocal distance
    assert D1 == np.inf and 0 < D2 < 650


def test_fov_angle_seed000_eq30():
    cam = seed_camera()
    assert min(cam.sensor_mm) == pytest.approx(512 * 0.01)      # I_min of seed 000 sec. 6
    assert fov_angle(25.0, 5.12) == pytest.approx(2 * np.arctan(5.12 / 50))


def test_solve_optics_on_a_tilted_plate():
    cam = CameraModel((0.00345, 0.00345), 2448, 2048, 16.0, f_number=8.0)
    T = cam_T_world_look_at([0, 0, 700.0], [0, 0, 0])
    A = np.array([[-50, -40, -30.0], [-50, 40, 20.0]])
    B = np.array([[50, -40, 0.0], [50, 40, 10.0]])
    o = solve_optics(T, A, B, cam)
    assert o.depth_near_mm[0] == pytest.approx(680.0) and o.depth_far_mm[0] == pytest.approx(730.0)
    assert 1 / 16 - 1 / o.d_optimal_mm[0] == pytest.approx((1 / 680 + 1 / 730) / 2)
    assert o.f_number_min[0] == pytest.approx(16 / o.a_max_mm[0])
    assert o.f_number[0] == max(8.0, o.f_number_min[0])
    assert o.dof_near_mm[0] <= 680.0 + 1e-9 and o.dof_far_mm[0] >= 730.0 - 1e-9
    assert o.focus_distance_mm[0] == pytest.approx(2 / (1 / 680 + 1 / 730))
    assert o.fov_angle_rad[0] == pytest.approx(2 * np.arctan(2048 * 0.00345 / 2 / o.d_optimal_mm[0]))


# Seed 002 sec. 5.1 (experiment 1): 8.5 mm lens, viewpoint (-310.71, 805.19, -235.87), v =
# (0.1264, -0.1584, -0.9792), "d = 8.94 mm and a_max = f/1.16". The features' coordinates are
# not printed. ASSUMED: the camera is the Sony XC-77 of the experiment (11 x 13 um cells, so
# c = 0.011 mm, the smaller side, as sec. 4.5 prescribes), and the eight edges of the two
# strips span depths 167.5 .. 177.5 mm along v (a 10 mm deep strip pair about 17 cm in front
# of the lens). These depths are what the two printed values pin down: inverting eqs. (11)-(12)
# at the printed precision (d in [8.935, 8.945], f/a_max in [1.155, 1.165]) bounds the nearest
# depth to 166-170 mm and the farthest to 175.5-180 mm.
XC77_C = 0.011
EXP1_EYE = np.array([-310.71, 805.19, -235.87])
EXP1_V = np.array([0.1264, -0.1584, -0.9792])


def _exp1_geometry():
    v = EXP1_V / np.linalg.norm(EXP1_V)
    T = cam_T_world_look_at(EXP1_EYE, EXP1_EYE + v, up=(0, 1, 0))
    W = invert(T)
    # two 40 x 6 mm strips on a plane tilted about the camera x axis: depth 167.5 .. 177.5
    pts = []
    for x0 in (-25.0, 5.0):
        corners = [(x0, -20.0), (x0 + 20.0, -20.0), (x0 + 20.0, 20.0), (x0, 20.0)]
        pts.append([(x, y, 172.5 + y / 4.0) for x, y in corners])
    A, B = [], []
    for quad in pts:
        for i in range(4):
            A.append(quad[i])
            B.append(quad[(i + 1) % 4])
    to_world = lambda P: (W[:3, :3] @ np.asarray(P).T).T + W[:3, 3]
    return T, to_world(A), to_world(B)


def test_seed002_experiment1_lens_values():
    cam = CameraModel((0.011, 0.013), 768, 493, 8.5, f_number=1.16, blur_circle_mm=XC77_C)
    T, A, B = _exp1_geometry()
    assert A.shape == (8, 3)
    Dn, Df = depth_range(T, A, B)
    assert Dn[0] == pytest.approx(167.5) and Df[0] == pytest.approx(177.5)
    o = solve_optics(T, A, B, cam)
    assert round(float(o.d_optimal_mm[0]), 2) == 8.94
    assert round(float(8.5 / o.a_max_mm[0]), 2) == 1.16
    # the printed values, inverted, give that depth range to the printed precision
    corners = np.array([depth_range_from_optics(dd, 8.5 / n, 8.5, XC77_C)
                        for dd in (8.935, 8.945) for n in (1.155, 1.165)])
    assert 166.0 < corners[:, 0].min() < 167.5 < corners[:, 0].max() < 170.0
    assert 175.5 < corners[:, 1].min() < 177.5 < corners[:, 1].max() < 180.0


def test_depth_range_uses_endpoints_and_batches():
    T = np.stack([transform(np.eye(3), [0, 0, z]) for z in (100.0, 200.0)])
    A = np.array([[0, 0, 10.0], [0, 0, 50.0]])
    B = np.array([[0, 0, 30.0], [0, 0, -5.0]])
    Dn, Df = depth_range(T, A, B)
    np.testing.assert_allclose(Dn, [95, 195])
    np.testing.assert_allclose(Df, [150, 250])
