"""Issue 17: the image-referenced measurement keeps its corner fits clear of the fixture's markers
(controller/measure/fiducial_clear.py). The prefix cut against hand-worked geometry, and on the
fiducial cell's committed stepped-block plan the view of e7 (setting 2), where marker 28 stands
in front of the far third of the adjacent edge at e7's first end: rendered at the planned pose
with and without that marker (no sensor noise), measured with the planned pose: with the corner
candidates cut clear of it, the marker moves nothing (:func:`test_a_marker_over_an_adjacent_edge_does_not_move_the_corner`);
with the fit over its quiet zone e7 came out 1.0 um long here, 1.3-2.1 um with sensor noise."""
from __future__ import annotations

import dataclasses
import numpy as np
import pytest
import yaml

from controller.measure.fiducial_clear import STEP_PX, clear_candidates, clear_prefix, outside_distance

SQUARE = np.array([[100.0, 100.0], [200.0, 100.0], [200.0, 200.0], [100.0, 200.0]])


def test_outside_distance_of_a_square():
    P = np.array([[150.0, 150.0], [150.0, 80.0], [230.0, 150.0], [150.0, 260.0], [90.0, 150.0]])
    assert outside_distance(P, SQUARE) == pytest.approx([-50.0, 20.0, 30.0, 60.0, 10.0])
    assert outside_distance(P, SQUARE[::-1]) == pytest.approx([-50.0, 20.0, 30.0, 60.0, 10.0])   # either winding


def test_a_prefix_is_cut_where_it_comes_within_clear_px_of_a_marker():
    far = clear_prefix((0.0, 150.0), (400.0, 150.0), [SQUARE], clear_px=20.0)    # runs into the square
    assert far is not None and 80.0 - STEP_PX <= far[0] <= 80.0 and far[1] == pytest.approx(150.0)
    assert clear_prefix((0.0, 250.0), (400.0, 250.0), [SQUARE], clear_px=20.0) == (400.0, 250.0)  # 50 px clear
    assert clear_prefix((90.0, 150.0), (0.0, 150.0), [SQUARE], clear_px=20.0) is None            # starts too near
    # the candidates: one cut to 80 px is kept, one cut to 6 px (under min_len_px 10) is dropped
    assert clear_candidates((0.0, 150.0), [(400.0, 150.0), (0.0, 400.0)], [SQUARE], 20.0) == \
        (far, (0.0, 400.0))
    assert clear_candidates((74.0, 150.0), [(400.0, 150.0)], [SQUARE], 20.0) == ()


def test_a_marker_over_an_adjacent_edge_does_not_move_the_corner():
    """Two renders at the planned pose, noise off: the part alone, and with marker 28 drawn.
    Measured with the planned pose, the marker frame's e7 is 1.0 um longer than the bare frame's
    (bound 0.7) unless the corner candidates are cut clear of the marker (``keep_out``): then the
    same as the bare frame's cut alike (0.00 um; bound 0.05), 0.2 um from the true 75 mm (bound 0.5)."""
    from controller.measure.edges import measure_edges
    from controller.measure.engine import plan_targets
    from controller.measure.fiducial_clear import marker_outlines
    from controller.recipe import load_recipe
    from controller.run_setup import cell_fiducials
    from drivers.cell_config import load_cell_config
    from planner.geometry import invert, matrix_from_pose6
    from planner.mesh import mesh_from_recipe
    from sim.render import Scene, render

    recipe = load_recipe("config/recipes/stepped_block.yaml")
    cfg = load_cell_config("config/cells/sim_fiducial.yaml")
    fid = cell_fiducials(cfg)
    near = dataclasses.replace(fid, markers=tuple(m for m in fid.markers if m.id == 28))
    s = next(s for s in yaml.safe_load(open("config/plans/sim_fiducial/stepped_block.yaml"))["settings"]
             if list(s["entities"]) == ["e7"])
    X, Y = (matrix_from_pose6(np.asarray(v, float)) for v in (cfg.tcp_T_cam, cfg.base_T_part))
    T = invert(np.array(s["base_T_tcp"]) @ X) @ Y
    D = float(cfg.lens.calibration.distance_from_counts(s["focus_counts"]))
    N = float(cfg.lens.calibration.f_number_from_step(s["aperture_step"]))
    pm = mesh_from_recipe(recipe)
    scene = Scene(np.asarray(pm.mesh.vertices), np.asarray(pm.mesh.faces))
    ents = [(e.name, np.asarray(e.a, float), np.asarray(e.b, float)) for e in recipe.entities]
    shape = (recipe.camera.height_px, recipe.camera.width_px)
    out = {}
    for name, f in (("bare", None), ("marker", near)):
        res = render(scene, recipe.camera, T, focus_distance_mm=D, f_number=N, exposure_us=2000,
                     rng=np.random.default_rng(3), noise=False, fiducials=f)
        K = np.asarray(res.truth["K"])
        for cut in (False, True):
            keep_out = marker_outlines(near, T, K) if cut else None
            targets = plan_targets(ents, ["e7"], T, K, shape, part=pm, keep_out=keep_out)
            m = measure_edges(res.image, targets, K, T)["e7"]
            assert m.ok, (name, cut, m.reason)
            out[name, cut] = m.length_mm
    assert out["marker", False] - out["bare", False] > 0.0007, out    # the premise: the marker moves the corner
    assert abs(out["marker", True] - out["bare", True]) < 0.00005, out
    assert abs(out["marker", True] - 75.0) < 0.0005, out                # the part is the nominal mesh
