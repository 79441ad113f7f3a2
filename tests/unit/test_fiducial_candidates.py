"""planner/fiducial_candidates.py: candidate settings framing an entity with the markers of its
side (a fiducial cell's views of an entity must show enough markers; the viewing-sphere candidates
near enough for the entity's P do not). The framing distance is checked by projecting with the
camera's intrinsics; the candidates by the planner's own assessment on the fiducial cell: they give
the stepped block's e6 an image-referenced view meeting the threshold with a measurable corner at
both ends (the viewing-sphere candidates' best was P 0.9493, so `viper plan` exited 3)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.cli.plan import planning_cell
from controller.recipe import load_recipe
from planner import fiducial_candidates as fc
from planner.assessment import assess
from planner.corner_view import corner_mask
from planner.coverage import _part_models
from planner.fiducial_view import usable_markers

ROOT = Path(__file__).resolve().parents[2]
RECIPE = load_recipe(ROOT / "config/recipes/stepped_block.yaml")


@pytest.mark.parametrize("roll", [0.0, np.pi / 2])
def test_the_framing_distance_is_the_nearest_that_keeps_every_point_inside(roll):
    cam = RECIPE.camera
    rng = np.random.default_rng(3)
    pts = rng.uniform(-120.0, 120.0, (40, 3)) + [150.0, 0.0, 100.0]
    u = np.array([0.6, -0.7, 0.4]) / np.linalg.norm([0.6, -0.7, 0.4])
    T, D = fc.framing_pose(pts, u, cam, roll, fill=0.8)
    K = cam.intrinsics()
    Xc = pts @ T[:3, :3].T + T[:3, 3]
    assert np.all(Xc[:, 2] > 0)
    uv = (Xc @ K.T)[:, :2] / Xc[:, 2:3]
    half = np.array([cam.width_px, cam.height_px]) / 2.0
    frac = np.abs(uv - K[:2, 2]) / (0.8 * half)
    assert frac.max() == pytest.approx(1.0, abs=1e-9)       # one point on the bound: no nearer distance frames all
    assert np.allclose(T[2, :3], -u)                        # looking along -u
    eye = -T[:3, :3].T @ T[:3, 3]
    assert np.linalg.norm(eye - pts.mean(axis=0)) > 0.5 * D


def test_e6_gets_an_image_referenced_view_at_the_threshold_with_measurable_corners():
    cell, tables, _ = planning_cell(str(ROOT / "config/cells/sim_fiducial.yaml"))
    layout = cell.fiducials
    pm, vm, pts, cellc = _part_models(RECIPE, cell, 0)
    T = fc.fiducial_candidates(RECIPE, layout, pm, aims=[[5]], n_directions=24, extra=(0,))   # 44 poses
    assert len(T) > 20
    # the markers each candidate was framed with are mostly usable by the constraint's own test
    use = usable_markers(T, layout, RECIPE.camera, part=pm)
    assert np.mean(4 * use.sum(axis=1) >= layout.min_corners) > 0.5
    a = assess(T, RECIPE, visibility_model=vm, cell=cellc, part_points=pts, threshold=0.95, lens_tables=tables)
    ok = a.feasible[:, 5] & (a.probability[:, 5] >= 0.95)
    pairs = np.zeros(a.probability.shape, bool)
    pairs[:, 5] = ok
    good = ok & corner_mask(T, RECIPE, pm, pairs)[:, 5]
    assert good.any(), a.probability[a.feasible[:, 5], 5].max()
    assert a.margins[good, 5, a.names.index("fiducials")].max() <= 0


def test_no_side_with_enough_markers_gives_no_candidates():
    cell, _, _ = planning_cell(str(ROOT / "config/cells/sim_fiducial.yaml"))
    import dataclasses
    few = dataclasses.replace(cell.fiducials, corners=cell.fiducials.corners[:1])    # one marker: 4 < 8 corners
    assert fc.fiducial_candidates(RECIPE, few, None).shape == (0, 4, 4)
