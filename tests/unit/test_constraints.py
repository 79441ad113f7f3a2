"""planner/constraints.py against hand-built cases with known answers and against
independent computations (planner.geometry.segment_image, explicit angles, blur circles)."""
from __future__ import annotations

import numpy as np
import pytest

from planner.camera import CameraModel, seed_camera
from planner.constraints import (all_margins, fov_cone_margin, fov_cone_set_margin, focus_margins,
                                 image_distance_for, min_image_length_mm, resolution_margin,
                                 sensor_margin)
from planner.geometry import cam_T_world_look_at, segment_image
from planner.optics import depth_of_field, max_aperture, optimal_image_distance

I4 = np.eye(4)      # camera at the world origin looking along +z (OpenCV axes)


def cam5mp(f_number=8.0):
    return CameraModel((0.00345, 0.00345), 2448, 2048, 16.0, f_number=f_number)


def test_single_edge_head_on_at_known_distance():
    cam = seed_camera()
    D, L = 1000.0, 100.0
    A = np.array([[-L / 2, 0, D]])
    B = np.array([[L / 2, 0, D]])
    w = min_image_length_mm(cam)
    assert w == pytest.approx(np.hypot(0.01, 0.013))
    # fixed d = f: image of 1 mm at 1 m is f/D mm
    for placement in ("seed", "worst"):
        g = resolution_margin(I4, A, B, cam, 1.0, image_distance=25.0, placement=placement)
        assert g.shape == (1, 1)
        assert g[0, 0] == pytest.approx(w - 25.0 * 1.0 / D)
    # default d: the in-focus image distance f D / (D - f) (all points at one depth)
    d = image_distance_for(I4, A, B, cam)
    assert d[0] == pytest.approx(25.0 * D / (D - 25.0))
    assert resolution_margin(I4, A, B, cam, 1.0)[0, 0] == pytest.approx(w - d[0] / D)
    # resolved exactly at D = d l / w; unresolved beyond
    Dlim = 25.0 * 1.0 / w
    for z, sign in ((Dlim * 0.99, -1), (Dlim * 1.01, 1)):
        g = resolution_margin(I4, A * [1, 1, z / D], B * [1, 1, z / D], cam, 1.0, image_distance=25.0)
        assert np.sign(g[0, 0]) == sign
    # the whole edge is in focus (one depth), in the cone and on the sensor
    m = all_margins(I4, A, B, cam, 1.0)
    assert m["focus_near"][0] < 0 and m["focus_far"][0] < 0
    # focused at infinity (d = f) at f/16 the near limit is a d / c = 3906.25 mm: 1 m is blurred
    sn, _ = focus_margins(I4, A, B, cam, image_distance=25.0, form="seed")
    assert sn[0] == pytest.approx(25 / 16 * 25 / 0.01 - D)
    m = all_margins(I4, A, B, cam, 1.0, image_distance=25.0)
    assert m["sensor"][0, 0] == pytest.approx(max(50 * 25 / D / 0.01 - 256, -240))


def test_resolution_against_segment_image(rng):
    cam = cam5mp()
    N, k = 50, 6
    eye = rng.uniform(-300, 300, (N, 3)) + [0, 0, 800]
    T = cam_T_world_look_at(eye, rng.uniform(-30, 30, (N, 3)))
    A = rng.uniform(-100, 100, (k, 3))
    B = A + rng.uniform(-150, 150, (k, 3))
    l, d = 2.0, 16.5
    w = min_image_length_mm(cam)
    seed = resolution_margin(T, A, B, cam, l, image_distance=d, placement="seed")
    worst = resolution_margin(T, A, B, cam, l, image_distance=d, placement="worst")
    full = segment_image(T[:, None], A[None], B[None], d, cam.pixel_pitch_mm)["length_mm"]
    Lk = np.linalg.norm(B - A, axis=1)
    # seed form: (l / L) times the exact image length of the entity
    np.testing.assert_allclose(w - seed, full * l / Lk, rtol=1e-9)
    # worst form: the shortest image of any length-l piece of the entity line (dense scan)
    s = np.linspace(0, 1, 2001)
    u = (B - A) / Lk[:, None]
    P0 = A[None, :, None] + (s[None, None, :, None] * (Lk[None, :, None, None] - l)) * u[None, :, None]
    P1 = P0 + l * u[None, :, None]
    pieces = segment_image(T[:, None, None], P0, P1, d, cam.pixel_pitch_mm)["length_mm"]
    np.testing.assert_allclose(w - worst, pieces.min(axis=2), rtol=1e-6)
    assert np.all(worst >= seed - 1e-12)


def test_focus_margins_switch_sign_at_a_max():
    cam0 = seed_camera()
    T = cam_T_world_look_at([0, -300, 900.0], [0, 0, 0])
    A = np.array([[-80, -60, -40.0]])
    B = np.array([[80, 60, 40.0]])
    from planner.optics import depth_range
    Dn, Df = depth_range(T, A, B)
    amax = max_aperture(Dn, Df, 25.0, cam0.c)[0]
    n_at = 25.0 / amax
    for scale, sign in ((0.97, 1), (1.03, -1)):       # wider than a_max: out of focus
        near, far = focus_margins(T, A, B, cam0, f_number=n_at * scale)
        assert np.sign(near[0]) == sign and np.sign(far[0]) == sign
        sn, sf = focus_margins(T, A, B, cam0, f_number=n_at * scale, form="seed")
        assert np.sign(sn[0]) == sign and np.sign(sf[0]) == sign
        # finite form equals eq. (27) to first order
        assert near[0] == pytest.approx(sn[0], rel=0.05) and far[0] == pytest.approx(sf[0], rel=0.05)
    near, far = focus_margins(T, A, B, cam0, f_number=n_at)
    assert abs(near[0]) < 1e-6 and abs(far[0]) < 1e-6
    # a fixed image distance: seed 000 eq. (27) by hand
    d = 25.9
    sn, sf = focus_margins(T, A, B, cam0, image_distance=d, form="seed")
    D1, D2 = depth_of_field(25 / 16, 25.0, d, cam0.c)
    assert sn[0] == pytest.approx(D2 - Dn[0]) and sf[0] == pytest.approx(Df[0] - D1)


def test_focus_far_beyond_hyperfocal_is_finite_and_satisfied():
    cam = CameraModel((0.01, 0.01), 512, 512, 8.0, f_number=22.0)
    A = np.array([[-10, 0, 3000.0]])
    B = np.array([[10, 0, 90000.0]])
    near, far = focus_margins(I4, A, B, cam, image_distance=8.0 * 1.0005)
    sn, sf = focus_margins(I4, A, B, cam, image_distance=8.0 * 1.0005, form="seed")
    assert np.isneginf(sf[0]) and np.isfinite(far[0]) and far[0] < 0
    assert np.isfinite(near[0])


def test_fov_cone_boundary_by_angle():
    cam = seed_camera()
    d = 25.0
    half = np.arctan(5.12 / 2 / d)
    r = 800.0
    for ang, sign in ((half * 0.98, -1), (half * 1.02, 1)):
        P = np.array([[r * np.sin(ang), 0, r * np.cos(ang)]])
        g = fov_cone_margin(I4, np.zeros((1, 3)) + [0, 0, r], P, cam, image_distance=d)
        assert np.sign(g[0, 0]) == sign
        assert g[0, 0] == pytest.approx(r * (np.cos(half) - np.cos(ang)))
    A = np.array([[0, 0, 500.0], [0, 0, 500.0]])
    B = np.array([[10, 0, 500.0], [200, 0, 500.0]])
    assert fov_cone_set_margin(I4, A, B, cam, 25.0)[0] == fov_cone_margin(I4, A, B, cam, 25.0)[0].max()


def test_edge_just_outside_the_sensor_by_one_pixel():
    cam = cam5mp()
    d, z = 16.4, 700.0
    W, H = cam.width_px, cam.height_px
    rx, ry = cam.pixel_pitch_mm
    # endpoint B one pixel beyond the right edge of the image (u = W - 0.5 + 1)
    xB = (W / 2 + 1) * rx * z / d
    A = np.array([[0.0, 0.0, z]])
    B = np.array([[xB, 0.0, z]])
    g = sensor_margin(I4, A, B, cam, image_distance=d)
    assert g[0, 0] == pytest.approx(1.0)
    u = cam.px_from_mm(np.array([xB * d / z, 0.0]))[0]
    assert u == pytest.approx(W - 0.5 + 1.0)
    # exactly on the edge: 0; one pixel inside: -1; with a 2 px margin: one pixel in is +1
    for du, want, m in ((-1, 0.0, 0.0), (-2, -1.0, 0.0), (-2, 1.0, 2.0)):
        Bi = np.array([[(W / 2 + 1 + du) * rx * z / d, 0, z]])
        assert sensor_margin(I4, A, Bi, cam, d, margin_px=m)[0, 0] == pytest.approx(want)
    # vertical: the sensor is not square, the cone cannot tell this case
    yB = (H / 2 + 1) * ry * z / d
    Bv = np.array([[0.0, yB, z]])
    assert sensor_margin(I4, A, Bv, cam, d)[0, 0] == pytest.approx(1.0)
    Bx = np.array([[yB, 0.0, z]])            # same distance horizontally: well inside
    assert sensor_margin(I4, A, Bx, cam, d)[0, 0] == pytest.approx(-(W - H) / 2 + 1)


def test_behind_the_camera_is_finite_and_violated():
    cam = cam5mp()
    A = np.array([[0, 0, 500.0], [0, 0, -100.0]])
    B = np.array([[10, 0, 500.0], [5, 0, -300.0]])
    m = all_margins(I4, A, B, cam, 1.0)
    for key in ("resolution", "sensor", "fov_cone", "focus_near", "focus_far"):
        assert np.all(np.isfinite(m[key])), key
    assert m["sensor"][0, 1] > 0 and m["resolution"][0, 1] > 0 and m["fov_cone"][0, 1] > 0
    assert m["focus_near"][0] > 0 and not m["satisfied"][0]


def test_all_margins_shapes_and_batch_consistency(rng):
    cam = cam5mp()
    N, k = 20, 4
    T = cam_T_world_look_at(rng.uniform(-200, 200, (N, 3)) + [0, 0, 700], np.zeros(3))
    A = rng.uniform(-60, 60, (k, 3))
    B = A + rng.uniform(-60, 60, (k, 3))
    m = all_margins(T, A, B, cam, 1.0)
    assert m["resolution"].shape == (N, k) and m["sensor"].shape == (N, k) and m["fov_cone"].shape == (N, k)
    assert m["focus_near"].shape == (N,) and m["satisfied"].dtype == bool
    one = all_margins(T[3], A, B, cam, 1.0)
    for key in ("resolution", "sensor", "fov_cone", "focus_near", "focus_far"):
        np.testing.assert_allclose(one[key][0], m[key][3])
    want = (np.all(m["resolution"] <= 0, 1) & (m["focus_near"] <= 0) & (m["focus_far"] <= 0)
            & np.all(m["fov_cone"] <= 0, 1) & np.all(m["sensor"] <= 0, 1))
    np.testing.assert_array_equal(m["satisfied"], want)


def test_sensor_margin_matches_projected_pixels(rng):
    cam = cam5mp()
    T = cam_T_world_look_at(rng.uniform(-300, 300, (30, 3)) + [0, 0, 600], np.zeros(3))
    A = rng.uniform(-150, 150, (5, 3))
    B = rng.uniform(-150, 150, (5, 3))
    d = image_distance_for(T, A, B, cam)
    g = sensor_margin(T, A, B, cam, d)
    seg = segment_image(T[:, None], A[None], B[None], d[:, None], cam.pixel_pitch_mm)
    uv = np.stack([cam.px_from_mm(seg["xy1_mm"]), cam.px_from_mm(seg["xy2_mm"])], -2)   # (N,k,2,2)
    W, H = cam.width_px, cam.height_px
    out = np.maximum.reduce([-0.5 - uv[..., 0], uv[..., 0] - (W - 0.5),
                             -0.5 - uv[..., 1], uv[..., 1] - (H - 0.5)]).max(axis=-1)
    np.testing.assert_allclose(g, out, atol=1e-8)


def test_image_distance_options():
    cam = CameraModel((0.01, 0.01), 100, 100, 25.0, image_distance_mm=26.0)
    A = np.array([[0, 0, 600.0]])
    B = np.array([[0, 10, 700.0]])
    assert image_distance_for(I4, A, B, cam, "camera")[0] == 26.0
    assert image_distance_for(I4, A, B, cam, 27.5)[0] == 27.5
    assert image_distance_for(I4, A, B, cam)[0] == pytest.approx(optimal_image_distance(600, 700, 25.0))
    with pytest.raises(ValueError, match="image_distance"):
        image_distance_for(I4, A, B, cam, "bogus")
    with pytest.raises(ValueError, match="image_distance"):
        image_distance_for(I4, A, B, cam, -1.0)
