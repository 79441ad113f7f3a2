"""planner.contrast: predicted edge contrast under the camera's head-light, against closed forms."""
import numpy as np
import pytest
import trimesh

from planner.contrast import contrast_margin, edge_contrast
from planner.geometry import cam_T_world_look_at
from planner.mesh import mesh_from_arrays

# a 100 mm cube [0,100]^3; the entity is its top-front edge (z = 100, y = 0), between the top
# face (+z) and the front face (-y)
BOX = trimesh.creation.box(extents=(100, 100, 100))
BOX.apply_translation((50, 50, 50))
PART = mesh_from_arrays(BOX.vertices, BOX.faces)
A, B = np.array([[0.0, 0.0, 100.0]]), np.array([[100.0, 0.0, 100.0]])
M = (A[0] + B[0]) / 2
SH = dict(ambient=0.15, diffuse=0.85, albedo=0.8, background=0.08)


def view(direction, dist=800.0):
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    return cam_T_world_look_at(M + dist * d, M)


def lambert(n, l):
    return SH["albedo"] * (SH["ambient"] + SH["diffuse"] * max(float(np.dot(n, l)), 0.0))


def test_bisector_view_shades_both_faces_alike():
    c = edge_contrast(view([0, -1, 1])[None], A, B, PART, **SH)
    assert abs(c[0, 0]) < 1e-3         # a head-on view of the edge: no contrast


def test_oblique_view_gives_the_lambert_difference():
    d = np.array([0.0, -0.4, 1.0])
    T = view(d, dist=5000.0)           # far: every probe sees nearly the same direction
    c = edge_contrast(T[None], A, B, PART, **SH)
    l = d / np.linalg.norm(d)
    want = abs(lambert([0, 0, 1], l) - lambert([0, -1, 0], l))
    assert abs(c[0, 0]) == pytest.approx(want, abs=0.01)


def test_one_face_seen_against_the_background():
    d = np.array([0.0, -1.0, -0.3])    # from the front and below: the top face is hidden
    T = view(d, dist=5000.0)
    c = edge_contrast(T[None], A, B, PART, **SH)
    l = d / np.linalg.norm(d)
    want = abs(lambert([0, -1, 0], l) - SH["background"])
    assert abs(c[0, 0]) == pytest.approx(want, abs=0.01)


def test_margin_sign_follows_the_requirement():
    T = np.stack([view([0, -1, 1]), view([0, -0.4, 1], 5000.0)])
    m = contrast_margin(T, A, B, PART, 0.05, **SH)
    assert m[0, 0] > 0 and m[1, 0] <= 0


def test_an_entity_across_air_is_not_constrained():
    a, b = np.array([[0.0, 0.0, 100.0]]), np.array([[100.0, 100.0, 0.0]])   # a diagonal through the solid
    m = contrast_margin(view([0, -1, 1])[None], a, b, PART, 0.05, **SH)
    assert m[0, 0] <= 0
