"""The renderer's defocus at depth discontinuities (sim/render_defocus.py, issue 13).

The certified truth run of the stepped block (seed-13 plan, 200 parts) accepted part 1029's e6
at +0.0316 mm (7 robust sd) with an ordinary stated sd. Its setting looks at the riser head-on
from the height of the top face; the part's form lowers the top face at e6's upper corner, so
the camera, 0.07 mm above it there, sees the top face at grazing incidence: a sub-pixel sliver
150 mm deep beside the in-focus riser edge (e2, e6's adjacent edge at that corner). The old
defocus let every pixel gather its neighbours with its own blur: the sliver's pixels (~1 px
blur) gathered the riser's light, the edge rendered 0.2-0.3 px too wide, and the corner moved
0.31 px along e6. Each source now spreads by its own blur, a farther one at most by the blur
of the surface in front of it."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from controller.measure.edges import measure_edges
from planner.camera import CameraModel
from planner.geometry import cam_T_world_look_at
from planner.mesh import mesh_from_recipe
from sim.render import Light, Scene, render
from sim.render_defocus import BEHIND_REL, reference_pass
from sim.render_defocus_kernel import blur_pass, z_table
from stepped_scene import stepped_scene

# the seed-13 plan's setting 1 (e2, e3, e6; focus counts 900, f/8) as planned, and the pose the
# simulated arm reached there for part 1029 in the truth run (frame meta true_cam_T_part)
PLANNED = np.array([[0.0, 0.0, 1.0, -150.0], [0.0, 1.0, 0.0, -100.0], [-1.0, 0.0, 0.0, 653.220612],
                    [0.0, 0.0, 0.0, 1.0]])
REACHED_1029 = np.array([
    [-9.285164037798009e-05, -5.133791728658724e-06, 0.9999999956761085, -149.90745059935804],
    [-0.00013316304933441432, 0.9999999911206866, 5.121427297630636e-06, -99.88118683919743],
    [-0.9999999868230874, -0.00013316257322570533, -9.28523231848836e-05, 653.2435865253599],
    [0.0, 0.0, 0.0, 1.0]])


def test_compiled_pass_is_the_reference():
    rng = np.random.default_rng(4)
    H, W, R = 40, 50, 6
    src = rng.uniform(0, 200, (H, W))
    sig = rng.uniform(0.001, 1.6, (H, W))
    iz = 1.0 / rng.choice([500.0, 503.0, 650.0], (H, W))     # three depths: in front, level, behind
    ys, xs = np.nonzero(rng.random((H, W)) < 0.3)
    table, step = z_table(R, 4.0 * R)
    for axis in (0, 1):
        got = blur_pass(src, ys, xs, axis, R, sig, iz, table, step, BEHIND_REL)
        ref = reference_pass(src, ys, xs, axis, R, sig, iz)
        assert np.max(np.abs(got - ref)) < 2e-3 * 200       # the kernel sum from its table


def test_one_depth_is_the_ordinary_gaussian_and_flat_stays_flat():
    H, W, R = 5, 41, 5
    src = np.zeros((H, W))
    src[:, 20:] = 100.0
    sig = np.full((H, W), 1.3)
    iz = np.full((H, W), 1.0 / 600.0)
    ys, xs = np.nonzero(np.ones((H, W), bool))
    table, step = z_table(R, 4.0 * R)
    got = blur_pass(src, ys, xs, 1, R, sig, iz, table, step, BEHIND_REL).reshape(H, W)
    k = np.arange(-R, R + 1)
    g = np.exp(-0.5 * (k / 1.3) ** 2)
    g /= g.sum()
    pad = np.pad(src[0], R, mode="edge")
    assert got[2] == pytest.approx(np.convolve(pad, g[::-1], mode="valid"), abs=1e-9)
    flat = blur_pass(np.full((H, W), 42.0), ys, xs, 1, R, np.random.default_rng(1).uniform(0.01, 2, (H, W)),
                     1.0 / np.random.default_rng(2).uniform(400, 800, (H, W)), table, step, BEHIND_REL)
    assert flat == pytest.approx(42.0, abs=1e-9)


def test_in_focus_edge_over_a_far_defocused_face_stays_where_it_is(rng):
    """A bright plate in focus 150 mm in front of a dark one: the far face's pixels next to the
    edge do not take the near plate's light (the old gather put it 0.2-0.3 px outward)."""
    cam = CameraModel((0.00345, 0.00345), 400, 300, 16.0, f_number=8.0)
    near = trimesh.creation.box(extents=(40.0, 40.0, 2.0))
    near.apply_translation((-15.0, 0.0, 150.0))
    far = trimesh.creation.box(extents=(200.0, 200.0, 2.0))
    m = trimesh.util.concatenate([near, far])
    scene = Scene.from_trimesh(m, albedo=np.r_[np.full(len(near.faces), 0.9), np.full(len(far.faces), 0.15)],
                               light=Light(direction_part=(0, 0, 1), ambient=0.0, diffuse=1.0), background=0.05)
    T = cam_T_world_look_at(np.array([0.0, 0.0, 651.0]), np.zeros(3), up=(0.0, 1.0, 0.0))
    r = render(scene, cam, T, focus_distance_mm=500.0, f_number=8.0, rng=rng, noise=False, keep_radiance=True)
    K = np.asarray(r.truth["K"])
    Xc = T[:3, :3] @ np.array([5.0, 0.0, 151.0]) + T[:3, 3]
    x_edge = K[0, 0] * Xc[0] / Xc[2] + K[0, 2]              # the near plate's right edge (image column)
    row = r.radiance[150].astype(float)
    hi, lo = 0.9, 0.15
    # the bright coverage summed across the edge: the edge's position from the pixels' mean
    c0 = int(np.floor(x_edge)) - 6
    cover = (row[c0:c0 + 13] - lo) / (hi - lo)
    x_est = c0 - 0.5 + cover.sum()
    assert x_est == pytest.approx(x_edge, abs=0.03)
    # the far face beyond the edge keeps its own level within a pixel and a half of it
    c1 = int(np.floor(x_edge + 0.5)) + 1
    assert np.all(np.abs(row[c1:c1 + 5] - lo) < 0.01 * (hi - lo))


@pytest.fixture(scope="module")
def stepped():
    return stepped_scene(900, ["e2", "e3", "e6"], PLANNED, seed=13)


def test_part_1029_e6_next_to_the_top_face_seen_at_grazing_incidence(stepped):
    r, sup, D, K, tgs = stepped
    V = sup.true_vertices(1029)
    o = -REACHED_1029[:3, :3].T @ REACHED_1029[:3, 3]
    corner = V[int(np.argmin(np.linalg.norm(np.asarray(mesh_from_recipe(r).mesh.vertices) - [150, 0, 150], axis=1)))]
    assert 0.05 < o[2] - corner[2] < 0.1               # the camera just above the lowered corner
    res = render(sup.scene(1029), r.camera, REACHED_1029, focus_distance_mm=D, f_number=8.0, exposure_us=2000.0,
                 rng=np.random.default_rng(5))
    out = measure_edges(res.image, tgs, K, PLANNED)
    m, truth = out["e6"], res.truth["entities"]["e6"]
    assert m.ok, m.reason
    q = m.quality
    assert q["endpoint_method"] == ["corner", "corner"]
    err2 = np.asarray(q["p2_px"]) - np.asarray(truth["p2_px"])
    assert abs(err2[0]) < 0.06                          # along e6 (image x): 0.31 px with the old gather
    assert abs(m.length_px - truth["length_px"]) < 0.06
    assert abs(m.length_mm - truth["length_mm"]) < 0.03 * 0.3   # +0.0376 mm raw before, against 0.3 mm tolerance
