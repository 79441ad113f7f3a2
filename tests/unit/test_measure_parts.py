"""Edge measurement on the rendered example parts (stepped block, pocket block) at fixed
poses like the planner's: every entity is either measured within BOUND_MM of the rendered
truth or failed with a reason -- never a silently wrong number. The endpoints come from the
CAD's visible feature edges (controller/measure/corners.py) as corners.

Poses: camera centre, optical axis and image-down direction in the part frame (mm), the
rounded poses of the plans `viper run` makes for these recipes. Rendered with a 2x-binned
sensor (1224 x 1024, 6.9 um) to keep the tests quick.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from controller.measure.edges import EdgeTarget, measure_edges, targets_from_cad
from controller.measure.corners import adjacent_candidates, feature_edges
from controller.measure.engine import make_measure
from controller.recipe import load_recipe
from drivers.protocols import Frame
from planner.camera import CameraModel
from planner.geometry import image_distance_thin_lens, invert
from planner.mesh import mesh_from_recipe
from sim.render import Scene, render

ROOT = Path(__file__).resolve().parents[2]
BOUND_MM = 0.03          # achieved at the planned pose here: |measured - truth| <= 0.009 mm (docs/measurement.md)

CAMERA = CameraModel(pixel_pitch_mm=(0.0069, 0.0069), width_px=1224, height_px=1024,
                     focal_length_mm=16.0, f_number=8.0)

# (eye, optical axis, image down, focus distance D (mm), entities)
STEPPED = [
    ((225.0, 963.46, 631.25), (0.0, -0.866, -0.5), (-1.0, 0.0, 0.0), 1076.0, ["e2", "e5"]),
    ((618.29, 803.63, 486.22), (-0.4982, -0.7486, -0.4375), (0.2424, 0.3642, -0.8992), 1022.0,
     ["e1", "e3", "e4", "e6", "e7"]),
]
POCKET = [
    ((200.0, 568.87, 695.61), (0.0, -0.5, -0.866), (-1.0, 0.0, 0.0), 611.4, ["rim_back"]),
    ((-179.19, 891.45, 433.86), (0.3074, -0.8988, -0.3125), (-0.1011, 0.2957, -0.9499), 1040.0,
     ["rim_front", "top_front", "height"]),
    ((-268.16, 189.99, 494.59), (0.6803, -0.0739, -0.7292), (-0.108, -0.9942, 0.0), 696.5, ["floor_right"]),
    ((200.0, -26.61, 535.8), (0.0, 0.5, -0.866), (1.0, 0.0, 0.0), 510.0, ["floor_back"]),
    ((387.57, 434.62, 781.85), (-0.5135, -0.3771, -0.7708), (0.6213, 0.4563, -0.637), 762.05,
     ["pocket_depth", "top_left"]),
    ((237.03, 170.24, 692.74), (-0.0736, -0.1893, -0.9792), (0.3548, 0.9126, -0.2031), 602.2,
     ["floor_front", "floor_left"]),
]


def cam_T_part(eye, axis, down):
    z = np.asarray(axis, float)
    z /= np.linalg.norm(z)
    y = np.asarray(down, float)
    y = y - (y @ z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    R = np.stack([x, y, z])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ np.asarray(eye, float)
    return T


def shoot(recipe_name, view, seed=0, pose_noise=None):
    """Render one view; returns (recipe, mesh, planned T, K, image, truth)."""
    r = load_recipe(ROOT / "config" / "recipes" / f"{recipe_name}.yaml")
    pm = mesh_from_recipe(r)
    eye, axis, down, D, names = view
    T = cam_T_part(eye, axis, down)
    d = image_distance_thin_lens(CAMERA.focal_length_mm, D)
    K = CAMERA.intrinsics(d)
    T_true = T if pose_noise is None else pose_noise @ T
    res = render(Scene(pm.mesh.vertices, pm.mesh.faces, entities={e.name: (e.a, e.b) for e in r.entities}),
                 CAMERA, T_true, focus_distance_mm=D, f_number=8.0, exposure_us=2000,
                 rng=np.random.default_rng(seed))
    return r, pm, T, K, res.image, res.truth["entities"]


def cad_targets(r, pm, T, K, names, shape):
    ents = [(e.name, e.a, e.b) for e in r.entities if e.name in names]
    cands = adjacent_candidates(pm, ents, T, K, shape)
    return [dataclasses.replace(t, corners1_px=cands[t.name][0][0], corners2_px=cands[t.name][0][1],
                                off_square_deg=cands[t.name][1])
            for t in targets_from_cad(ents, T, K, corners=False)]


def measure_view(recipe_name, view):
    r, pm, T, K, img, truth = shoot(recipe_name, view)
    targets = cad_targets(r, pm, T, K, view[4], img.shape)
    return measure_edges(img, targets, K, T), truth


@pytest.fixture(scope="module")
def stepped_results():
    out = {}
    for v in STEPPED:
        res, truth = measure_view("stepped_block", v)
        out.update({n: (res[n], truth[n]) for n in v[4]})
    return out


@pytest.fixture(scope="module")
def pocket_results():
    out = {}
    for v in POCKET:
        res, truth = measure_view("pocket_block", v)
        out.update({n: (res[n], truth[n]) for n in v[4]})
    return out


def _check(results):
    for name, (m, tr) in results.items():
        if m.ok:
            err = m.length_mm - tr["length_mm"]
            assert abs(err) <= BOUND_MM, f"{name}: measured {m.length_mm:.4f}, truth {tr['length_mm']:.4f}"
            assert m.quality["endpoint_method"] == ["corner", "corner"], name
        else:
            assert m.reason, f"{name}: failed without a reason"


def test_stepped_block_every_entity_measured_within_the_bound(stepped_results):
    _check(stepped_results)
    # the fix: all seven are measured (e3 between two faces ~7 DN apart included)
    assert all(m.ok for m, _ in stepped_results.values()), \
        {n: m.reason for n, (m, _) in stepped_results.items() if not m.ok}


def test_pocket_block_measured_or_failed_with_a_reason(pocket_results):
    _check(pocket_results)
    # rim_back's corner at (300, 225, 200) sits between faces of nearly one shade: it may fail.
    # On this 2x-binned sensor top_front's and floor_left's endpoint 2 lie a few px from the
    # image border, their adjacent edges leave the image after ~10-25 px: too short for a
    # trustworthy corner, and the corners are not square (extent model biased), so they may
    # fail -- with that reason. Every other entity is measured.
    may_fail = {"rim_back", "top_front", "floor_left"}
    bad = {n: m.reason for n, (m, _) in pocket_results.items() if not m.ok and n not in may_fail}
    assert not bad, bad
    for n in ("top_front", "floor_left"):
        m = pocket_results[n][0]
        if not m.ok:
            assert m.reason.startswith("endpoint 2:") and "extent model is biased" in m.reason, m.reason


def test_corners_of_one_endpoint_agree(stepped_results):
    for name, (m, _) in stepped_results.items():
        for found, spread in zip(m.quality["corners_found"], m.quality["corner_spread_px"]):
            assert found >= 1
            if found > 1:
                assert spread < 0.3, name


def test_hidden_feature_edges_are_not_candidates():
    # e7 = (300,0,0)-(300,0,75): at its foot the edges to (300,200,0) (silhouette of the
    # x=300 end face) and to (0,0,0) (the hidden y=0 / bottom faces) meet; only the first is
    # a candidate. Its top (300,0,75) has two visible ones: (300,200,75) and (150,0,75).
    r = load_recipe(ROOT / "config" / "recipes" / "stepped_block.yaml")
    pm = mesh_from_recipe(r)
    eye, axis, down, D, _ = STEPPED[1]
    T = cam_T_part(eye, axis, down)
    K = CAMERA.intrinsics(image_distance_thin_lens(16.0, D))
    e7 = [(e.name, e.a, e.b) for e in r.entities if e.name == "e7"]
    (c1, c2), (off1, off2) = adjacent_candidates(pm, e7, T, K, (CAMERA.height_px, CAMERA.width_px))["e7"]

    def px(X):
        Xc = T[:3, :3] @ np.asarray(X, float) + T[:3, 3]
        return (K @ (Xc / Xc[2]))[:2]
    foot, far_ok, far_hidden = px((300, 0, 0)), px((300, 200, 0)), px((0, 0, 0))
    assert len(c1) == 1
    v = (np.asarray(c1[0]) - foot) / np.linalg.norm(np.asarray(c1[0]) - foot)
    w = (far_ok - foot) / np.linalg.norm(far_ok - foot)
    assert abs(v[0] * w[1] - v[1] * w[0]) < 1e-6 and v @ w > 0      # along the visible edge
    h = (far_hidden - foot) / np.linalg.norm(far_hidden - foot)
    assert abs(v[0] * h[1] - v[1] * h[0]) > 0.1                        # not the hidden one
    assert len(c2) == 2
    assert off1 is not None and off2 is not None
    E, _, _ = feature_edges(pm.mesh)
    assert len(E) == 18                       # the L-profile prism: 18 sharp edges, no diagonals


def test_extent_fallback_at_an_oblique_corner_fails_with_a_reason(stepped_results):
    # e1 without its corner candidates at endpoint 1, where the visible adjacent edge meets it
    # ~54 deg off square: the extent model is biased there (it was 2.7 px), so no number
    r, pm, T, K, img, truth = shoot("stepped_block", STEPPED[1])
    t = {t.name: t for t in cad_targets(r, pm, T, K, ["e1"], img.shape)}["e1"]
    assert t.off_square_deg[0] > 30
    blind = dataclasses.replace(t, corners1_px=((float("nan"), float("nan")),))
    m = measure_edges(img, [blind], K, T)["e1"]
    assert not m.ok and "extent model is biased" in m.reason
    # the same endpoint with its corner candidate: measured
    assert measure_edges(img, [t], K, T)["e1"].ok


def test_disagreeing_corners_fail():
    # a synthetic square; beyond its top-right corner a real diagonal edge that misses the
    # corner by 3 px (a mid-grey region outside the square): offered as a second adjacent
    # edge there, its corner lands 4.2 px from the one the right side gives: not trusted
    H = W = 220
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    img = np.full((H, W), 40.0)
    img[(xx >= 150) & (yy - xx >= -95.76)] = 110.0
    img[(xx >= 50) & (xx < 150) & (yy >= 50) & (yy < 150)] = 180.0
    img = img + np.random.default_rng(0).normal(0, 1.0, img.shape)
    top = EdgeTarget("top", (49.5, 49.5), (149.5, 49.5), adjacent1_px=(49.5, 149.5),
                     adjacent2_px=(149.5, 149.5), corners2_px=((199.5, 99.5),))
    m = measure_edges(img, [top])["top"]
    assert not m.ok and "disagree" in m.reason, m.reason
    # without the spurious candidate the side is measured: 100 px
    good = dataclasses.replace(top, corners2_px=())
    g = measure_edges(img, [good])["top"]
    assert g.ok and abs(g.length_px - 100.0) < 0.2, (g.reason, g.length_px)


def test_make_measure_with_the_mesh_measures_a_displaced_pose_within_the_planned_error():
    # the engine adapter at a planned pose, the image from a pose off by 0.1 mm and 1e-4 rad
    # (the length error then is the pose's, which the plan budgets): corners, no failures
    from planner.geometry import matrix_from_pose6
    view = STEPPED[1]
    dT = matrix_from_pose6(np.array([0.1, -0.1, 0.05, 1e-4, -1e-4, 5e-5]))
    r, pm, T, K, img, truth = shoot("stepped_block", view, seed=3, pose_noise=dT)

    class Setting:
        entities = view[4]
        base_T_tcp = invert(T)                 # tcp = camera, base = part
    meas = make_measure({e.name: (e.a, e.b) for e in r.entities}, CAMERA, np.eye(4), np.eye(4),
                        focus_distance_mm=lambda s: view[3], part=pm)
    out = meas(Frame(img, 0, 2000, 0, 0), Setting())
    for n in view[4]:
        assert out[n].ok, out[n].reason
        assert out[n].quality["endpoint_method"] == ["corner", "corner"]
        assert abs(out[n].length_mm - truth[n]["length_mm"]) < 0.15, n
