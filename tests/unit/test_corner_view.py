"""planner/corner_view.py: the planner's model of the measurement's corner search, on a box,
checked against the measurement's own search (controller/measure/corners.py
adjacent_candidates) at the same poses."""
from __future__ import annotations

import math

import numpy as np
import trimesh

from controller.measure import targets
from controller.measure.corners import adjacent_candidates
from planner import corner_view as cv
from planner.camera import seed_camera
from planner.geometry import cam_T_world_look_at
from planner.mesh import mesh_from_arrays

BOX = trimesh.creation.box(extents=(100.0, 100.0, 100.0))
BOX.apply_translation((50.0, 50.0, 50.0))
PART = mesh_from_arrays(BOX.vertices, BOX.faces)
# the box's top front edge; endpoint 2, B = (100, 0, 100), has the top face's edge to
# (100, 100, 100) and the vertical edge to (100, 0, 0) as adjacent edges
A, B = np.array([[0.0, 0.0, 100.0]]), np.array([[100.0, 0.0, 100.0]])
CAM = seed_camera()
SHAPE = (CAM.height_px, CAM.width_px)


def _pose(eye):
    T = cam_T_world_look_at(eye, (50.0, 50.0, 90.0))
    d = float(np.linalg.norm(np.asarray(eye) - (50.0, 50.0, 90.0)))
    return T, CAM.intrinsics(CAM.focal_length_mm * d / (d - CAM.focal_length_mm))


def _measurement(T, K):
    (c1, c2), offs = adjacent_candidates(PART, [("e", A[0], B[0])], T, K, SHAPE)["e"]
    return (c1, c2), offs


def _corner_ok(T, K, cands, k):
    """The measurement's own acceptance of a corner from its candidates at endpoint k (the
    predicted adjacent line: angle to the entity, length, leverage: targets.MeasureOptions)."""
    opt = targets.MeasureOptions()
    uv = [(K @ (T[:3, :3] @ X + T[:3, 3]))[:2] / (T[2, :3] @ X + T[2, 3]) for X in (A[0], B[0])]
    P, Q = (uv[0], uv[1]) if k == 0 else (uv[1], uv[0])
    u = (Q - P) / np.linalg.norm(Q - P)
    for c in cands:
        w = np.asarray(c) - P
        sin = abs(u[0] * w[1] - u[1] * w[0]) / np.linalg.norm(w)
        if sin >= opt.min_corner_sin and np.linalg.norm(w) * sin >= opt.min_corner_leverage_px:
            return True
    return False


def test_oblique_view_with_collinear_or_hidden_edges_is_refused():
    # low from (-x, +y): the x and y axes image nearly parallel, so B's top-face edge runs
    # along the entity in the image; its vertical edge (faces +x, -y) is hidden
    T, K = _pose((-900.0, 1000.0, 180.0))
    ok = cv.corners_measurable(T, K, SHAPE, PART, A, B, cv.endpoint_edges(PART, A, B), [0])
    (c1, c2), (off1, off2) = _measurement(T, K)
    assert not ok[0, 1]
    assert not _corner_ok(T, K, c2, 1)                     # the measurement finds no corner either
    assert off2 is not None and off2 > targets.MeasureOptions().extent_right_deg   # nor trusts the extent
    assert ok[0, 0] == (_corner_ok(T, K, c1, 0) or off1 is None or off1 <= cv.EXTENT_RIGHT_DEG)


def test_view_with_visible_adjacent_edges_passes():
    T, K = _pose((50.0, -700.0, 800.0))
    ok = cv.corners_measurable(T, K, SHAPE, PART, A, B, cv.endpoint_edges(PART, A, B), [0])
    (c1, c2), _ = _measurement(T, K)
    assert ok.all()
    assert _corner_ok(T, K, c1, 0) and _corner_ok(T, K, c2, 1)


def test_endpoint_edges_leave_out_the_entity_and_keep_both_adjacent_edges():
    (far_a, _, _), (far_b, _, _) = cv.endpoint_edges(PART, A, B)[0]
    assert sorted(map(tuple, far_b.round(6))) == [(100.0, 0.0, 0.0), (100.0, 100.0, 100.0)]
    assert sorted(map(tuple, far_a.round(6))) == [(0.0, 0.0, 0.0), (0.0, 100.0, 100.0)]
    # the box's triangulation adds face diagonals, between coplanar triangles: not feature edges
    assert math.isclose(cv.FEATURE_MIN_DIHEDRAL_DEG, 20.0)


def test_the_measurement_uses_the_planners_thresholds():
    opt = targets.MeasureOptions()
    assert opt.extent_right_deg == cv.EXTENT_RIGHT_DEG
    assert opt.min_corner_leverage_px == cv.CORNER_LEVERAGE_PX
    assert opt.min_corner_sin == cv.MIN_CORNER_SIN


def test_the_cover_is_chosen_again_without_a_refused_setting_and_binding_is_corner():
    from types import SimpleNamespace

    from planner.assessment import Assessment, binding_constraint
    from planner.corner_choice import corner_choice
    recipe = SimpleNamespace(endpoints=(A, B), camera=CAM)
    bad, _ = _pose((-900.0, 1000.0, 180.0))
    good, _ = _pose((50.0, -700.0, 800.0))
    names = ("resolution", "visibility")

    def asm(n):
        return Assessment(np.full((n, 1), 0.99), np.full((n, 1, 2), -1.0), names, None, [None] * n)

    def choose(C):        # the first row that covers the entity (a stand-in for the MILP)
        r = np.flatnonzero(C[:, 0])
        return (SimpleNamespace(assignment=np.array([r[0] if len(r) else -1])),)

    a2 = asm(2)
    got = corner_choice(np.ones((2, 1), bool), np.arange(2), a2, np.array([bad, good]), recipe, PART, choose)
    assert got[0].assignment.tolist() == [1] and a2.corner[:, 0].tolist() == [False, True]
    a1 = asm(1)
    got = corner_choice(np.ones((1, 1), bool), np.arange(1), a1, np.array([bad]), recipe, PART, choose)
    assert got[0].assignment.tolist() == [-1]
    assert binding_constraint(a1, 0, 0.95)[0] == "corner"
    a0 = asm(1)                        # a setting that passes: chosen at once, nothing marked
    got = corner_choice(np.ones((1, 1), bool), np.arange(1), a0, np.array([good]), recipe, PART, choose)
    assert got[0].assignment.tolist() == [0] and a0.corner is None
