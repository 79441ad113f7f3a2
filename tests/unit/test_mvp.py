"""MVP-style viewpoint synthesis (seed 002 secs. 4-5): candidate volume vs the constraint
functions, the minimal cone, the 10 steps, the lens diagnostics."""
from __future__ import annotations

import os

import numpy as np
import pytest

from controller.recipe import load_recipe
from planner import mvp
from planner.camera import CameraModel, seed_camera
from planner.constraints import evaluate_constraints, fov_cone_margin, resolution_margin
from planner.geometry import cam_T_world_look_at
from planner.mesh import mesh_from_recipe
from planner.optimize.mvp import optimize_mvp
from planner.optimize.problem import problem_from_recipe
from planner.visibility import VisibilityModel

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
POCKET = os.path.join(ROOT, "config", "recipes", "pocket_block.yaml")
FLOOR = [0, 1, 2, 3]


@pytest.fixture(scope="module")
def pocket():
    r = load_recipe(POCKET)
    return r, mesh_from_recipe(r)


def _random_unit(rng, n):
    U = rng.normal(size=(n, 3))
    return U / np.linalg.norm(U, axis=1, keepdims=True)


@pytest.mark.parametrize("camera", [seed_camera(), load_recipe(POCKET).camera])
def test_seed_eqs_9_10_equal_the_angle_form(camera):
    w = float(np.hypot(*camera.pixel_pitch_mm))
    lam, alpha = mvp.resolution_angle(camera, w)
    R, H = mvp.torus_radii(1.0, lam)
    Rs, Hs = mvp.torus_radii_seed(1.0, w, camera)
    assert Rs == pytest.approx(R, rel=1e-9) and Hs == pytest.approx(H, rel=1e-9)
    # eq. (7): a unit segment seen from the torus' generating circle subtends lambda
    S0, S1 = np.array([0.0, 0, -0.5]), np.array([0.0, 0, 0.5])
    P = np.array([[H + R * np.cos(t), 0.0, R * np.sin(t)] for t in np.linspace(-2.0, 2.0, 9)])
    assert np.allclose(mvp.subtended_angle(P, S0, S1), lam, rtol=1e-6)


def _witness(p, S0, S1, alpha, eps=1e-4):
    """The orientation of the V_FR argument: far endpoint on the cone, the other inward."""
    u0 = (S0 - p) / np.linalg.norm(S0 - p)
    u1 = (S1 - p) / np.linalg.norm(S1 - p)
    lam = np.arccos(np.clip(u0 @ u1, -1, 1))
    t = u1 - (u1 @ u0) * u0
    t /= np.linalg.norm(t)
    a = alpha / 2 * (1 - eps)
    v = np.cos(a) * u0 + np.sin(a) * t
    return cam_T_world_look_at(p, p + v, np.cross(v, t) if abs(v[2]) > 0.99 else (0, 0, 1.0)), lam


def test_v_fr_membership_agrees_with_constraint_functions(rng):
    cam = load_recipe(POCKET).camera
    w = float(np.hypot(*cam.pixel_pitch_mm))
    S0, S1 = np.array([0.0, 0, 0]), np.array([1.0, 0, 0])       # a length-l feature, l = 1 mm
    cv = mvp.CandidateVolume(S0[None], S1[None], cam, 1.0)
    lam_min, alpha = cv.lam, cv.alpha
    seg = cv.segments[0]
    P = (rng.uniform(-1, 1, size=(6000, 3)) * (seg.H + seg.R) * 1.1)
    P = P[np.linalg.norm(P, axis=1) > 3 * cv.near_radius]
    lam = mvp.subtended_angle(P, S0, S1)
    band = (np.abs(lam / lam_min - 1) > 1e-3) & (np.abs(lam / alpha - 1) > 1e-3)
    P, lam = P[band], lam[band]
    inside = cv.fr_exact(P)
    assert 200 < inside.sum() < len(P) - 200
    # the distance estimates have the exact sign
    assert np.array_equal(cv.fr_terms(P)[:, :2].min(axis=1) > 0, inside)
    # inside: the witness orientation satisfies resolution and field of view (constraint functions)
    for p in P[inside][:300]:
        T, _ = _witness(p, S0, S1, alpha)
        r = resolution_margin(T, S0[None], S1[None], cam, 1.0, w, image_distance="camera", placement="seed")
        f = fov_cone_margin(T, S0[None], S1[None], cam, image_distance="camera")
        assert r[0, 0] <= 0 and f[0, 0] <= 0
    # outside: no orientation among 3000 random ones in the field-of-view cap meets both; and the
    # image length never beats the analytic maximum d (tan(alpha/2) - tan(alpha/2 - lambda_p))
    rho = min(cam.sensor_mm) / 2
    for p, lp in zip(P[~inside][:60], lam[~inside][:60]):
        m = 0.5 * (S0 + S1) - p
        m /= np.linalg.norm(m)
        V = _random_unit(rng, 20000)
        V = V[V @ m > np.cos(alpha / 2 + lp)][:3000]
        T = cam_T_world_look_at(np.broadcast_to(p, V.shape), p + V)
        r = resolution_margin(T, S0[None], S1[None], cam, 1.0, w, image_distance="camera", placement="seed")[:, 0]
        f = fov_cone_margin(T, S0[None], S1[None], cam, image_distance="camera")[:, 0]
        assert not np.any((r <= 0) & (f <= 0))
        if lp <= alpha:
            best = cam.d * (rho / cam.d - np.tan(np.arctan(rho / cam.d) - lp))
            assert np.max(np.where(f <= 0, w - r, 0.0)) <= best * (1 + 1e-9)


def test_candidate_volume_parts_agree_with_visibility_and_fov(pocket, rng):
    r, mesh = pocket
    A, B = r.endpoints
    A, B = A[FLOOR], B[FLOOR]
    vm = VisibilityModel(mesh, A, B)
    cv = mvp.CandidateVolume(A, B, r.camera, 1.0, None, vm)
    U = _random_unit(rng, 3000)
    U[:1500] = U[:1500] * 0.3 + np.array([0, 0, 1.0])             # half of them above the pocket
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    P = cv.centre + U * rng.uniform(100, 3000, size=(3000, 1))
    T = cam_T_world_look_at(P, np.broadcast_to(cv.centre, P.shape))
    front = cv.front_terms(P)
    clear = np.abs(front).min(axis=1) > 1.0
    assert np.array_equal((front > 0).all(axis=1)[clear], vm.front_side(T).all(axis=1)[clear])
    assert np.array_equal(cv.visible(P), vm.visible(T).all(axis=1))
    inside = cv.contains(P)
    assert inside.sum() > 20
    # outside the field-of-view sphere, aiming at its centre keeps every endpoint in the cone
    assert np.all(fov_cone_margin(T[inside], A, B, r.camera, image_distance="camera") <= 1e-9)
    # the combined estimate is positive exactly on V_c (away from a thin band)
    D = cv.distance(P)
    assert np.all(D[inside] > 0)
    assert np.all(D[~inside] <= 0)


def test_minimal_cone_against_brute_force(rng):
    apex = np.array([10.0, -20.0, 500.0])
    pts = rng.uniform(-50, 50, size=(12, 3))
    v, half = mvp.minimal_cone(apex, pts)
    U = (pts - apex) / np.linalg.norm(pts - apex, axis=1, keepdims=True)
    assert np.min(U @ v) == pytest.approx(np.cos(half), abs=1e-9)
    W = _random_unit(rng, 200000)
    W = W[W @ v > np.cos(0.2)]
    brute = np.arccos(np.clip((U @ W.T).min(axis=0), -1, 1)).min()
    assert half <= brute + 1e-9 and half >= brute - 2e-3


def test_optimize_mvp_plans_a_verified_viewpoint(pocket):
    r, mesh = pocket
    A, B = r.endpoints
    names = [r.entities[i].name for i in FLOOR]
    vm = VisibilityModel(mesh, A[FLOOR], B[FLOOR], names)
    prob = problem_from_recipe(r, entities=FLOOR, visibility_model=vm)
    res = optimize_mvp(prob, 0)
    assert res.method == "mvp" and res.feasible and res.success
    assert np.all(res.margins <= 0)
    assert res.extra["boundary_distance_mm"] > 0
    # every constraint holds at the returned pose with the real d (step 10), independently checked
    T = prob.cam_T_world_fn(res.x[None])[0]
    ev = evaluate_constraints(T, _subset(r, FLOOR), mesh)
    assert ev["constraints"]["satisfied"]
    assert ev["optics"]["d_optimal_mm"] > r.camera.focal_length_mm
    assert res.extra["optics"]["d_optimal_mm"] == pytest.approx(ev["optics"]["d_optimal_mm"], rel=1e-6)


def _subset(recipe, idx):
    from dataclasses import replace
    return replace(recipe, entities=tuple(recipe.entities[i] for i in idx))


def test_lens_diagnostics_too_short(pocket):
    r, mesh = pocket
    A, B = r.endpoints
    coarse = CameraModel(pixel_pitch_mm=(0.05, 0.05), width_px=100, height_px=100, focal_length_mm=16.0)
    cv = mvp.CandidateVolume(A[FLOOR], B[FLOOR], coarse, 1.0, None, VisibilityModel(mesh, A[FLOOR], B[FLOOR]))
    assert cv.reach <= cv.sphere_radius
    msgs = mvp.lens_diagnostics(cv)
    assert any("focal length too short" in m and "more pixels" in m for m in msgs)
    prob = problem_from_recipe(_with_camera(r, coarse), entities=FLOOR)
    res = optimize_mvp(prob, 0, visibility_model=VisibilityModel(mesh, A[FLOOR], B[FLOOR]))
    assert not res.feasible and "too short" in res.message


def _with_camera(recipe, cam):
    from dataclasses import replace
    return replace(recipe, camera=cam)


def test_lens_diagnostics_too_long(pocket):
    r, mesh = pocket
    A, B = r.endpoints
    tele = CameraModel(pixel_pitch_mm=(0.00345, 0.00345), width_px=2448, height_px=2048, focal_length_mm=100.0)
    c = 0.5 * (A[FLOOR] + B[FLOOR]).mean(axis=0)
    ws = (c - 900.0, c + 900.0)           # the robot reaches 900 mm around the pocket
    cv = mvp.CandidateVolume(A[FLOOR], B[FLOOR], tele, 1.0, None, VisibilityModel(mesh, A[FLOOR], B[FLOOR]),
                             workspace=ws)
    assert cv.sphere_radius > 1600
    msgs = mvp.lens_diagnostics(cv)
    assert any("focal length too long" in m and "shorter lens" in m for m in msgs)


def test_no_diagnostics_for_a_good_lens(pocket):
    r, mesh = pocket
    A, B = r.endpoints
    cv = mvp.CandidateVolume(A[FLOOR], B[FLOOR], r.camera, 1.0, None, VisibilityModel(mesh, A[FLOOR], B[FLOOR]))
    assert mvp.lens_diagnostics(cv) == []


def test_resolution_angle_rejects_an_impossible_w():
    with pytest.raises(ValueError, match="exceeds the sensor"):
        mvp.resolution_angle(seed_camera(), 10.0)
