"""Seed 003 eqs. (3)-(7) and Algorithms 3-4: exact envelope and the twist
optimum, checked against direct 3-D geometry and dense scans."""
import numpy as np
import pytest

from planner.structured_light.envelope import sinusoid_values, upper_envelope
from planner.structured_light.gaussian_map import sample_cap
from planner.structured_light.rig import angles_from_rig, make_setup, rig_from_angles, rotation_about
from planner.structured_light.twist import (angle_distance_coefficients, max_chord2, min_max_twist,
                                            reference_axes, rotation_distance_coefficients,
                                            view_angle_from_chord)

DENSE = np.linspace(0.0, 2 * np.pi, 100_001)


def test_view_angle_from_chord_matches_arccos(rng):
    a, b = sample_cap([0, 0, 1], 3.0, 200, rng), sample_cap([1, 0, 0], 3.0, 200, rng)
    d2 = np.sum((a - b) ** 2, axis=1)
    np.testing.assert_allclose(view_angle_from_chord(d2), np.arccos(np.clip(np.sum(a * b, 1), -1, 1)),
                               atol=1e-7)


def test_envelope_equals_dense_maximum(rng):
    for trial in range(150):
        n = int(rng.integers(1, 60))
        A, B, C = rng.normal(size=(3, n))
        if trial % 3 == 1:        # many curves meeting at t = 0 at one value: a min-max optimum
            C = 1.0 - A + rng.normal(size=n) * 1e-10
        if trial % 3 == 2:        # duplicated and rounded curves
            A, B, C = (np.round(np.concatenate([x, x[: n // 2]]), 1) for x in (A, B, C))
        env = upper_envelope(A, B, C)
        grid = DENSE[::4]
        dense = sinusoid_values(A, B, C, grid).max(axis=0)
        np.testing.assert_allclose(env(grid), dense, atol=1e-9)
        t, v = env.minimum()
        assert sinusoid_values(A, B, C, [t]).max() == pytest.approx(v, abs=1e-9)
        assert v <= dense.min() + 1e-12
        assert dense.min() - v < 4e-3
        assert env.curve.size <= 2 * A.size + 1         # Davenport-Schinzel bound (plus wrap)


def test_corrected_eq5_matches_geometry_and_printed_form_does_not(rng):
    L = np.array([0.2, -0.3, 0.93]); L /= np.linalg.norm(L)
    LX, LY = reference_axes(L)
    P = sample_cap(L, np.radians(60), 50, rng)
    delta = np.radians(20)
    theta = np.linspace(0, 2 * np.pi, 73)
    T = np.cos(delta) * L + np.sin(delta) * (np.cos(theta)[:, None] * LX + np.sin(theta)[:, None] * LY)
    direct = np.sum((P[:, None, :] - T[None]) ** 2, axis=2)            # ||PT||^2, (50, 73)
    a, th0, b = angle_distance_coefficients(P, L, delta)
    model = a[:, None] * np.cos(theta[None] - th0[:, None]) + b[:, None]
    np.testing.assert_allclose(model, direct, atol=1e-12)
    # as printed: a = -2 |PL| |LT| cos(beta), b = |PL|^2 + |LT|^2
    pl = np.linalg.norm(P - L, axis=1); lt = 2 * np.sin(delta / 2); beta = np.arcsin(pl / 2)
    printed = (-2 * pl * lt * np.cos(beta))[:, None] * np.cos(theta[None] - th0[:, None]) + (pl ** 2 + lt ** 2)[:, None]
    far = np.arccos(P @ L) > np.radians(45)
    err = np.degrees(np.abs(view_angle_from_chord(printed) - view_angle_from_chord(direct)))[far]
    assert err.max() > 2.0          # the printed eq. (3) is off by degrees at these angles


def test_rotation_coefficients_match_rotated_rig(rng):
    P = sample_cap([0, 0, 1], 1.0, 40, rng)
    s = make_setup(0.9, -0.4, 0.3, 500.0, [150.0, 180.0, 120.0], np.radians([0.0, 120.0, 240.0]))
    u = rng.normal(size=3); u /= np.linalg.norm(u)
    A, B, C = rotation_distance_coefficients(P, s.cameras, u)
    for phi in np.linspace(-3, 3, 13):
        direct = (2 - 2 * s.rotated(u, phi).cameras @ P.T).reshape(-1)
        np.testing.assert_allclose(A * np.cos(phi) + B * np.sin(phi) + C, direct, atol=1e-12)
    # the twist is the rotation about L
    A, B, C = rotation_distance_coefficients(P, s.cameras, s.laser)
    direct = (2 - 2 * s.with_twist(0.3 + 0.7).cameras @ P.T).reshape(-1)
    np.testing.assert_allclose(A * np.cos(0.7) + B * np.sin(0.7) + C, direct, atol=1e-12)


@pytest.mark.parametrize("offsets_deg,baselines", [((0, 180), (200, 200)), ((0, 170), (150, 230)),
                                                   ((0, 120, 240), (180, 180, 180)), ((35,), (200,))])
def test_twist_optimum_against_dense_scan(rng, offsets_deg, baselines):
    for _ in range(4):
        P = sample_cap(rng.normal(size=3), rng.uniform(0.2, 1.0), int(rng.integers(3, 40)), rng)
        el, az = rng.uniform(-1.3, 1.3), rng.uniform(-3, 3)
        s = make_setup(el, az, 0.0, 600.0, baselines, np.radians(offsets_deg))
        r = min_max_twist(P, s.laser, s.deltas, s.offsets)
        # direct geometry over the twist, vectorised: camera k at angle t + o_k about L
        LX, LY = reference_axes(s.laser)
        tk = DENSE[::5][:, None] + s.offsets[None, :]                    # (T, m)
        cams = (np.cos(s.deltas)[None, :, None] * s.laser
                + np.sin(s.deltas)[None, :, None] * (np.cos(tk)[..., None] * LX + np.sin(tk)[..., None] * LY))
        scan = (2 - 2 * np.einsum("tkc,nc->tkn", cams, P)).max(axis=(1, 2))
        assert max_chord2(P, s.with_twist(r.twist).cameras) == pytest.approx(r.max_chord2, abs=1e-10)
        assert r.max_chord2 <= scan.min() + 1e-12
        assert scan.min() - r.max_chord2 < 1e-3
        # the per-camera envelopes of Algorithm 4 are the per-camera maxima
        for k, env in enumerate(r.camera_envelopes):
            a, th0, b = angle_distance_coefficients(P, s.laser, s.deltas[k])
            dense = (a[:, None] * np.cos(DENSE[::50][None] - th0[:, None]) + b[:, None]).max(axis=0)
            np.testing.assert_allclose(env(DENSE[::50]), dense, atol=1e-9)


def test_all_normals_at_the_laser_give_a_free_twist():
    L = np.array([0.0, 0.6, 0.8])
    r = min_max_twist(L[None], L, np.radians([20.0, 20.0]), np.radians([0.0, 180.0]))
    assert r.twist == 0.0
    assert r.max_view_angle == pytest.approx(np.radians(20.0), abs=1e-9)


def test_rig_angles_round_trip(rng):
    for _ in range(50):
        el, az, tw = rng.uniform(-1.5, 1.5), rng.uniform(-3.1, 3.1), rng.uniform(-3.1, 3.1)
        R = rig_from_angles(el, az, tw)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(angles_from_rig(R), (el, az, tw), atol=1e-9)
    s = make_setup(0.5, 0.2, 0.1, 600.0, [220.0, 220.0], np.radians([0.0, 180.0]))
    X, Y = s.slide_axes()
    assert abs(X @ s.laser) < 1e-12 and abs(Y @ s.laser) < 1e-12 and abs(X @ Y) < 1e-12
    assert abs(np.cross(s.laser, s.cameras[0]) @ X) < 1e-12      # X lies in the plane O, L, C1
    np.testing.assert_allclose(np.degrees(np.arccos(s.cameras @ s.laser)), np.degrees(np.arctan(220 / 600)) * np.ones(2))
    assert np.allclose(rotation_about([0, 0, 1], np.pi / 2) @ [1, 0, 0], [0, 1, 0])
