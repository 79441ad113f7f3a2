"""The pocket block measured at the views `viper run config/recipes/pocket_block.yaml` plans
(requirements.min_edge_contrast on), rendered on the recipe's full 2448 x 2048 sensor at the
planned pose with the nominal part: every planned entity is measured corner to corner within
BOUND_MM of the rendered truth. Two failures found there are reproduced with the options that
had them:

- ``height`` (0,0,0)-(0,0,200) from behind and to the left: at its foot the only visible
  adjacent edge (the bottom-left silhouette) leaves it at 14 deg in the image (a 166-deg,
  nearly straight corner). Adjacent edges closer than ~15 deg gave no corner, the extent
  fall-back is biased at a corner 76 deg off square, so the entity failed on every part.
  A corner at 14 deg is well conditioned for a 540-px adjacent edge (its sd is checked).
- ``floor_right`` (10 DN: floor against the right pocket wall) ends 6 px from the image's
  top border, where its one visible adjacent edge (floor_back, ~95 DN) runs 17 px to the
  border. Its 7-px fitted stretch got 3 caliper stations (too few for a line) and its
  leverage (17 px) was below the 20 px asked, so the endpoint fell back to the extent model,
  trusted 8 deg off square, and came out 0.6 px (0.095 mm) off, reported ok. Short lines get
  at least 6 stations now, and 12 px of leverage give a corner (0.04-0.15 px off).
- the renderer's head-light shades a face with a gradient (n . l changes across it): an edge
  fitted with constant levels comes out tilted and shifted, and the two corners of one
  endpoint disagreed (top_front by 1 px, height by 2 px, pocket_depth by 0.4 px). The step
  model's levels vary linearly along the edge now (controller.measure.fit.graded_edge_model).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.measure.edges import MeasureOptions, measure_edges
from controller.measure.engine import plan_targets
from controller.recipe import load_recipe
from planner.geometry import image_distance_thin_lens
from planner.mesh import mesh_from_recipe
from sim.render import Scene, render

ROOT = Path(__file__).resolve().parents[2]
BOUND_MM = 0.03

# (camera centre, optical axis, image down (part frame), focus distance mm, entities)
BEHIND_LEFT = ((-88.89, 919.84, 393.73), (0.3074, -0.8988, -0.3125), (-0.1011, 0.2957, -0.9499), 1022.0,
               ["rim_front", "top_front", "height"])
FROM_RIGHT_BACK = ((387.57, 434.62, 781.85), (-0.5135, -0.3771, -0.7708), (0.6213, 0.4563, -0.637), 762.05,
                   ["pocket_depth", "top_left"])
FROM_LEFT = ((-267.9, 125.83, 601.48), (0.6803, -0.0739, -0.7292), (-0.108, -0.9942, 0.0), 762.05,
             ["floor_right"])


def _pose(eye, axis, down):
    z = np.asarray(axis, float) / np.linalg.norm(axis)
    y = np.asarray(down, float) - (np.asarray(down, float) @ z) * z
    y /= np.linalg.norm(y)
    R = np.stack([np.cross(y, z), y, z])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, -R @ np.asarray(eye, float)
    return T


_CACHE: dict = {}


def shoot(view):
    """(image, targets, K, T, truth) at the view, rendered once per test session."""
    if view[0] in _CACHE:
        return _CACHE[view[0]]
    r = load_recipe(ROOT / "config" / "recipes" / "pocket_block.yaml")
    pm = mesh_from_recipe(r)
    eye, axis, down, D, names = view
    T = _pose(eye, axis, down)
    cam = r.camera
    K = cam.intrinsics(image_distance_thin_lens(cam.focal_length_mm, D))
    ents = {e.name: (e.a, e.b) for e in r.entities}
    res = render(Scene(pm.mesh.vertices, pm.mesh.faces, entities=ents), cam, T, focus_distance_mm=D,
                 f_number=8.0, exposure_us=2000, rng=np.random.default_rng(3))
    targets = plan_targets([(n, a, b) for n, (a, b) in ents.items()], names, T, K, res.image.shape, part=pm)
    _CACHE[view[0]] = (res.image, targets, K, T, res.truth["entities"])
    return _CACHE[view[0]]


@pytest.mark.parametrize("view", [BEHIND_LEFT, FROM_RIGHT_BACK, FROM_LEFT],
                         ids=["behind_left", "from_right_back", "from_left"])
def test_every_planned_entity_is_measured_corner_to_corner(view):
    img, targets, K, T, truth = shoot(view)
    out = measure_edges(img, targets, K, T)
    for name in view[4]:
        m = out[name]
        assert m.ok, (name, m.reason)
        assert m.quality["endpoint_method"] == ["corner", "corner"], name
        assert abs(m.length_mm - truth[name]["length_mm"]) <= BOUND_MM, (name, m.length_mm)


def test_height_needs_the_near_straight_corner():
    img, targets, K, T, truth = shoot(BEHIND_LEFT)
    old = measure_edges(img, targets, K, T, options=MeasureOptions(min_corner_sin=0.25))["height"]
    assert not old.ok and "no adjacent edge found for a corner" in old.reason, old.reason
    m = measure_edges(img, targets, K, T)["height"]
    assert m.ok, m.reason
    assert max(m.quality["endpoint_sd_px"]) < 0.1          # well conditioned, not just accepted


@pytest.mark.parametrize("view, name", [(BEHIND_LEFT, "top_front"), (BEHIND_LEFT, "height"),
                                        (FROM_RIGHT_BACK, "pocket_depth")])
def test_constant_levels_fail_under_the_head_light_gradient(view, name):
    img, targets, K, T, truth = shoot(view)
    flat = measure_edges(img, targets, K, T, options=MeasureOptions(graded_levels=False))[name]
    graded = measure_edges(img, targets, K, T)[name]
    assert graded.ok, graded.reason
    err = abs(graded.length_mm - truth[name]["length_mm"])
    assert err <= BOUND_MM
    # with constant levels the two corners of an endpoint disagree (0.47-2.2 px); graded: <= 0.05 px
    assert not flat.ok and "corners found disagree" in flat.reason, flat.reason
    assert max(graded.quality["corner_spread_px"]) < 0.1


def test_floor_right_short_adjacent_edge_at_the_border_gives_the_corner():
    img, targets, K, T, truth = shoot(FROM_LEFT)
    tr = truth["floor_right"]
    old = measure_edges(img, targets, K, T, options=MeasureOptions(min_corner_leverage_px=20.0))["floor_right"]
    assert old.quality["endpoint_method"][1] == "extent"
    # the extent endpoint is 0.6 px off (it was reported ok, 0.095 mm long); its bias bound
    # (strong edge beyond a weak entity, 8 deg off square) now fails it
    assert float(np.hypot(*(np.asarray(old.quality["p2_px"]) - tr["p2_px"]))) > 0.4
    assert not old.ok and "extent model is biased by" in old.reason, old.reason
    m = measure_edges(img, targets, K, T)["floor_right"]
    assert m.ok, m.reason
    assert m.quality["endpoint_method"] == ["corner", "corner"]
    assert float(np.hypot(*(np.asarray(m.quality["p2_px"]) - tr["p2_px"]))) < 0.2
    assert abs(m.length_mm - tr["length_mm"]) <= BOUND_MM


@pytest.mark.parametrize("rep", [1, 5, 6])
def test_floor_right_at_displaced_poses_never_reports_the_biased_extent(rep):
    """Robot-like pose error (0.1 mm, 0.2 mrad: twice the recipe's) and part scale (0.15 %):
    the prediction is a few px off. The short adjacent line is fitted in its own arc
    positions (the predicted line's were 80 px off along it at x ~ 1600 px), so the corner is
    found; every endpoint reported is within 0.4 px of the truth (the extent was 0.6 px off)."""
    from planner.geometry import matrix_from_pose6
    r = load_recipe(ROOT / "config" / "recipes" / "pocket_block.yaml")
    pm = mesh_from_recipe(r)
    eye, axis, down, D, names = FROM_LEFT
    T = _pose(eye, axis, down)
    cam = r.camera
    K = cam.intrinsics(image_distance_thin_lens(cam.focal_length_mm, D))
    ents = {e.name: (e.a, e.b) for e in r.entities}
    targets = plan_targets([(n, a, b) for n, (a, b) in ents.items()], names, T, K, (cam.height_px, cam.width_px),
                           part=pm)
    g = np.random.default_rng([99, rep])
    dT = matrix_from_pose6(np.r_[g.normal(0, 0.1, 3), g.normal(0, 2e-4, 3)])
    sc = 1 + 0.0015 * g.standard_normal()
    res = render(Scene(pm.mesh.vertices * sc, pm.mesh.faces, entities={n: (a * sc, b * sc) for n, (a, b) in ents.items()}),
                 cam, dT @ T, focus_distance_mm=D, f_number=8.0, exposure_us=2000, rng=g)
    m = measure_edges(res.image, targets, K, T)["floor_right"]
    tr = res.truth["entities"]["floor_right"]
    assert m.ok, m.reason
    assert m.quality["endpoint_method"] == ["corner", "corner"]
    for k in ("p1", "p2"):
        assert float(np.hypot(*(np.asarray(m.quality[k + "_px"]) - tr[k + "_px"]))) < 0.4, k
