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


def _stepped_e6():
    from controller.recipe import load_recipe
    from planner.mesh import mesh_from_recipe
    r = load_recipe("config/recipes/stepped_block.yaml")
    A6, B6 = r.endpoints
    return r, mesh_from_recipe(r), A6, B6


def _image_angle_deg(T, K, P, Q1, Q2):
    """The image angle at P between the rays to Q1 and Q2, projected by cv2 (independent of the
    planner's projection)."""
    import cv2
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv, _ = cv2.projectPoints(np.array([P, Q1, Q2], float), rvec, T[:3, 3], K, None)
    p, q1, q2 = uv.reshape(3, 2)
    a, b = q1 - p, q2 - p
    return math.degrees(math.acos(float(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))))


def test_a_face_seen_edge_on_at_the_corner_refuses_the_endpoint():
    """The fiducial cell's e6 seen from +x just above the step (camera 5 mm above its top face,
    z 80): at e6's lower end, e3 and e4 (the edges of the step's top face, seen edge-on) leave the
    corner 4 deg apart in the image, a wedge the measurement's line fits cannot separate: rendered
    with the arm's error (0.3 mm / 0.6 mrad), `corner uncertain` at 5 of 6 poses. Refused; seen
    from higher up (z 200) the wedge opens and the endpoint passes."""
    r, pm, A6, B6 = _stepped_e6()
    cam = r.camera
    edges = cv.endpoint_edges(pm, A6, B6)
    lower, e3_far, e4_far = A6[5], B6[2], B6[3]
    for z, refused in ((79.9, True), (200.0, False)):
        eye = np.array([533.8, -71.0, z])
        T = cam_T_world_look_at(eye, (150.0, 0.0, 112.5))
        K = cam.intrinsics(cam.focal_length_mm * 400.0 / (400.0 - cam.focal_length_mm))
        ok = cv.corners_measurable(T, K, (cam.height_px, cam.width_px), pm, A6, B6, edges, [5])
        ang = _image_angle_deg(T, K, lower, e3_far, e4_far)
        assert (ang < math.degrees(math.asin(cv.MIN_CORNER_SIN))) == refused, ang
        assert ok[0, 0] == (not refused) and ok[0, 1]


def test_collinear_edges_leaving_the_corner_opposite_ways_are_not_a_wedge():
    assert cv._merged([np.array([1.0, 0.0]), np.array([0.999, 0.04])])
    assert not cv._merged([np.array([1.0, 0.0]), np.array([-0.999, 0.04])])
    assert not cv._merged([np.array([1.0, 0.0]), np.array([0.0, 1.0])])
