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


# ---------------------------------------------------------------- the pocket block's views
# (the plans `viper run config/recipes/pocket_block.yaml` made: camera centre, optical axis,
# image-down direction in the part frame, mm)

def _pose(eye, axis, down):
    z = np.asarray(axis, float) / np.linalg.norm(axis)
    y = np.asarray(down, float) - (np.asarray(down, float) @ z) * z
    y /= np.linalg.norm(y)
    R = np.stack([np.cross(y, z), y, z])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, -R @ np.asarray(eye, float)
    return T


def _pocket():
    from pathlib import Path
    from controller.recipe import load_recipe
    from planner.mesh import mesh_from_recipe
    r = load_recipe(Path(__file__).resolve().parents[2] / "config" / "recipes" / "pocket_block.yaml")
    return r, mesh_from_recipe(r)


def _lam(n, C, X):
    l = (C - X) / np.linalg.norm(C - X)
    return lambert(n, l)


def test_contrast_changing_along_the_edge_is_caught_by_the_ratio():
    """rim_back (top face against the pocket) seen from behind and to the left: past the rim
    the sight lines hit the pocket's front wall over most of the edge but its right wall near
    (300, 225, 200), which shades much like the top face. The measurement fits one step and
    failed there ("endpoint 2 occluded"); the ratio test rules the view out. The values are
    checked against the Lambert shades of the faces the sight lines hit (ray-plane by hand)."""
    from planner.contrast import edge_contrast_range
    r, pm = _pocket()
    C = np.array([-88.89, 1069.84, 393.73])
    T = _pose(C, (0.3074, -0.8988, -0.3125), (-0.9462, -0.3236, 0.0))
    a, b = np.array([[100.0, 225.0, 200.0]]), np.array([[300.0, 225.0, 200.0]])
    lo, hi = edge_contrast_range(T[None], a, b, pm, **SH)

    def by_hand(t):
        X = a[0] + t * (b[0] - a[0])
        top = _lam([0, 0, 1], C, X)
        D = (X - C) / np.linalg.norm(X - C)
        # past the rim: the first of the front wall (y = 75, n +y) and right wall (x = 300, n -x)
        s_front = (75.0 - X[1]) / D[1]
        s_right = (300.0 - X[0]) / D[0] if D[0] > 0 else np.inf
        if s_front < s_right:
            return top - _lam([0, 1, 0], C, X + s_front * D)
        return top - _lam([-1, 0, 0], C, X + s_right * D)
    want = [abs(by_hand(t)) for t in (0.05, 0.25, 0.5, 0.75, 0.95)]
    assert lo[0, 0] == pytest.approx(min(want), abs=0.01)
    assert hi[0, 0] == pytest.approx(max(want), abs=0.01)
    assert lo[0, 0] / hi[0, 0] < 0.3                      # 0.11 against 0.50
    assert contrast_margin(T[None], a, b, pm, 0.05, **SH)[0, 0] > 0          # ruled out
    assert contrast_margin(T[None], a, b, pm, 0.05, min_ratio=0.0, **SH)[0, 0] <= 0   # enough contrast alone


def test_min_ratio_is_checked():
    with pytest.raises(ValueError, match="min_ratio"):
        contrast_margin(view([0, -0.4, 1])[None], A, B, PART, 0.05, min_ratio=1.5)


def test_rendered_contrast_matches_the_prediction():
    """The renderer's head-light shades every surface point from the camera centre, as the
    prediction does. floor_right (pocket floor against the right pocket wall) at the plan's
    view: predicted 0.059 at the middle; the renderer shaded each face with one value taken at
    a triangle's centroid before, 0.012 there (2 DN for ~10 predicted), and the edge was not
    found."""
    from planner.camera import CameraModel
    from planner.contrast import edge_contrast
    from sim.render import Scene, render
    r, pm = _pocket()
    T = _pose((-267.9, 125.83, 601.48), (0.6803, -0.0739, -0.7292), (-0.108, -0.9942, 0.0))
    a, b = np.array([300.0, 75.0, 100.0]), np.array([300.0, 225.0, 100.0])
    cam = CameraModel(pixel_pitch_mm=(0.0138, 0.0138), width_px=612, height_px=512, focal_length_mm=16.0,
                      f_number=8.0)
    res = render(Scene(pm.mesh.vertices, pm.mesh.faces), cam, T, focus_distance_mm=762.0, noise=False,
                 keep_radiance=True, rng=np.random.default_rng(0))
    K = np.asarray(res.truth["K"])
    for t in (0.3, 0.5, 0.7):
        M = a + t * (b - a)
        want = edge_contrast(T[None], M[None] - 1e-3 * (b - a), M[None] + 1e-3 * (b - a), pm, **SH,
                             probes=(0.5,))[0, 0]
        # the two faces a few pixels either side of the edge point, along the image normal
        Xc = T[:3, :3] @ M + T[:3, 3]
        p = (K @ (Xc / Xc[2]))[:2]
        Xd = T[:3, :3] @ (M + (b - a) * 0.01) + T[:3, 3]
        q = (K @ (Xd / Xd[2]))[:2]
        u = (q - p) / np.linalg.norm(q - p)
        nrm = np.array([-u[1], u[0]])
        v1 = res.radiance[int(round(p[1] + 4 * nrm[1])), int(round(p[0] + 4 * nrm[0]))]
        v2 = res.radiance[int(round(p[1] - 4 * nrm[1])), int(round(p[0] - 4 * nrm[0]))]
        assert abs(float(v1 - v2)) == pytest.approx(abs(want), abs=0.006), t
