"""planner/visibility.py: exact ray-cast visibility and the smooth margin, on the shipped
pocket block and stepped block."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from planner.geometry import cam_T_world_look_at
from planner.mesh import MeshError, MeshWarning, load_mesh, mesh_from_arrays
from planner.visibility import VisibilityModel

PARTS = Path(__file__).resolve().parents[2] / "config" / "parts"
FLOOR_FRONT = ([100, 75, 100], [300, 75, 100])     # pocket floor along the front wall (concave)
RIM_BACK = ([100, 225, 200], [300, 225, 200])      # inner rim edge over the back wall (convex)
TOP_FRONT = ([0, 0, 200], [400, 0, 200])           # outer top edge (convex)
FLOOR_LINE = ([150, 100, 100], [250, 200, 100])    # a line drawn on the pocket floor (face)


@pytest.fixture(scope="module")
def pocket():
    return load_mesh(PARTS / "pocket_block.stl")


def model(pm, *edges, names=None):
    A = np.array([e[0] for e in edges], float)
    B = np.array([e[1] for e in edges], float)
    return VisibilityModel(pm, A, B, names or [f"e{i}" for i in range(len(edges))])


def look(eyes, target=(200, 150, 100)):
    return cam_T_world_look_at(np.asarray(eyes, float), np.asarray(target, float))


def test_slot_floor_edge_hidden_from_low_angle_visible_from_above(pocket):
    vm = model(pocket, FLOOR_FRONT)
    # camera behind the back wall (y > 300) looking down at 20 deg: the back rim hides the floor
    # edge (the sight line to it has to clear the rim at elevation atan(100/150) = 33.7 deg)
    def at(elev_deg, r=900.0):
        e = np.radians(elev_deg)
        return [200, 75 + r * np.cos(e), 100 + r * np.sin(e)]
    T = look([at(20), at(30), at(40), at(60), [200, 150, 900]], target=(200, 75, 100))
    vis = vm.visible(T)[:, 0]
    np.testing.assert_array_equal(vis, [False, False, True, True, True])
    sm = vm.smooth_margin(T)[:, 0]
    assert np.all(sm[:2] > 0) and np.all(sm[2:] < 0)
    # from the front, low: behind the front wall's plane (the edge's other face) -> hidden
    Tf = look([[200, -800, 150]], target=(200, 75, 100))
    assert not vm.front_side(Tf)[0, 0] and not vm.visible(Tf)[0, 0]


def test_smooth_margin_is_the_angular_clearance_over_the_rim(pocket):
    # the middle half of the floor edge, away from the pocket corners
    vm = model(pocket, ([150, 75, 100], [250, 75, 100]), FLOOR_FRONT)
    rim = np.arctan2(100, 150)          # elevation of the back rim seen from the floor edge
    r = 1e5                              # far camera: every sample sees the same directions
    for elev in np.radians([40.0, 45.0, 50.0]):
        T = look([[200, 75 + r * np.cos(elev), 100 + r * np.sin(elev)]], target=(200, 75, 100))
        # clearance to the back rim; the faces' own margins (-min(elev, 90 deg - elev)) and the
        # side rims are farther (hand-computed: >= 16 deg at 40 deg elevation)
        g = vm.smooth_margin(T)[0]
        assert g[0] == pytest.approx(-(elev - rim), abs=1e-6)
        # the whole edge ends in the pocket corners, whose sight lines graze the end walls
        # (the camera is in the plane x = 200, 1e5 mm away): clearance ~ 100 mm / 1e5 mm
        assert g[1] == pytest.approx(-1e-3, rel=1e-2)
        assert vm.visible(T)[0, 0]      # (the grazing corners are at float32 precision here)
    T = look([[200, 75 + r * np.cos(0.4), 100 + r * np.sin(0.4)]], target=(200, 75, 100))
    g = vm.smooth_margin(T)[0, 0]
    assert 0 < g <= rim - 0.4 + 1e-9     # inside the silhouette: a lower bound on the depth


def test_silhouette_and_back_facing_convex_edges(pocket):
    vm = model(pocket, TOP_FRONT, RIM_BACK)
    # seen from the front, level with the top face: only the front face is seen -> still visible
    T = look([[200, -900, 200.0 + 1e-3], [200, 150, -900], [200, 150, 900]], target=(200, 0, 200))
    v = vm.visible(T)
    assert v[0, 0]                        # silhouette edge
    assert not v[1, 0] and not v[1, 1]    # from below: behind both faces of both edges
    assert v[2, 0] and v[2, 1]


def test_edge_on_a_face_needs_the_front_half_space(pocket):
    vm = model(pocket, FLOOR_LINE)
    assert vm.faces[0].kind == "face"
    T = look([[200, 150, 900], [200, 150, 50]], target=(200, 150, 100))   # above / below the floor
    np.testing.assert_array_equal(vm.visible(T)[:, 0], [True, False])


def test_exact_and_smooth_agree_in_sign_on_random_poses(pocket, rng):
    edges = [FLOOR_FRONT, RIM_BACK, TOP_FRONT, FLOOR_LINE, ([100, 75, 100], [100, 75, 200])]
    vm = model(pocket, *edges)
    d = rng.normal(size=(300, 3))
    d[:, 2] = np.abs(d[:, 2])
    eyes = np.array([200, 150, 100]) + 900 * d / np.linalg.norm(d, axis=1, keepdims=True)
    T = look(eyes)
    vis = vm.visible(T, n_samples=17)
    sm = vm.smooth_margin(T, n_samples=17)
    clear = np.abs(sm) > 0.01            # away from the boundary (0.6 deg)
    assert vis.mean() > 0.2 and (~vis).mean() > 0.2
    assert np.mean((sm[clear] <= 0) == vis[clear]) > 0.99


def test_smooth_margin_is_continuous(pocket, rng):
    vm = model(pocket, FLOOR_FRONT, RIM_BACK)
    e = np.array([200.0, 700.0, 500.0])
    T0 = look([e])
    for _ in range(5):
        dx = rng.normal(size=3) * 1e-3
        g0 = vm.smooth_margin(T0)
        g1 = vm.smooth_margin(look([e + dx]))
        assert np.all(np.abs(g1 - g0) < 1e-5)


def test_engines_agree(rng):
    pe = load_mesh(PARTS / "pocket_block.stl", engine="embree")
    pr = load_mesh(PARTS / "pocket_block.stl", engine="rtree")
    pn = load_mesh(PARTS / "pocket_block.stl", engine="numpy")
    edges = [FLOOR_FRONT, RIM_BACK, TOP_FRONT, FLOOR_LINE]
    d = rng.normal(size=(100, 3))
    d[:, 2] = np.abs(d[:, 2])
    T = look(np.array([200, 150, 100]) + 800 * d / np.linalg.norm(d, axis=1, keepdims=True))
    ref = model(pe, *edges).visible(T)
    np.testing.assert_array_equal(model(pr, *edges).visible(T), ref)
    np.testing.assert_array_equal(model(pn, *edges).visible(T), ref)


def test_stepped_block_inner_corner(rng):
    pm = load_mesh(PARTS / "stepped_block.stl")
    e3 = ([150, 0, 75], [150, 200, 75])       # foot of the riser: concave
    e2 = ([150, 0, 150], [150, 200, 150])     # top of the riser: convex
    vm = model(pm, e3, e2)
    assert [f.kind for f in vm.faces] == ["concave", "convex"]
    T = look([[700, 100, 500], [-400, 100, 600], [700, 100, 90]], target=(150, 100, 75))
    v = vm.visible(T)
    assert v[0, 0] and v[0, 1]                # from over the low side: both seen
    assert not v[1, 0] and v[1, 1]            # from over the high side: the riser hides its foot
    assert v[2, 0]                            # low over the lower top face, in front of the riser


def test_entity_not_on_mesh_names_it(pocket):
    with pytest.raises(MeshError, match="entity 'floaty'"):
        VisibilityModel(pocket, np.array([[100, 75, 100.0]]), np.array([[200, 150, 150.0]]), ["floaty"])


def test_flipped_and_open_meshes_still_behave(pocket, rng):
    v, f = pocket.mesh.vertices, pocket.mesh.faces
    with pytest.warns(MeshWarning, match="flipped"):
        flipped = mesh_from_arrays(v, f[:, ::-1], "flipped")
    bottom = np.all(np.isclose(pocket.triangles[:, :, 2], 0.0), axis=1)
    with pytest.warns(MeshWarning, match="not watertight"):
        open_ = mesh_from_arrays(v, f[~bottom], "no bottom")
    edges = [FLOOR_FRONT, RIM_BACK, TOP_FRONT]
    d = rng.normal(size=(80, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.1
    T = look(np.array([200, 150, 100]) + 900 * d / np.linalg.norm(d, axis=1, keepdims=True))
    ref = model(pocket, *edges).visible(T)
    np.testing.assert_array_equal(model(flipped, *edges).visible(T), ref)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        np.testing.assert_array_equal(model(open_, *edges).visible(T), ref)   # seen from above only


def test_all_margins_visibility_options(pocket):
    from planner.camera import CameraModel
    from planner.constraints import all_margins
    cam = CameraModel((0.00345, 0.00345), 2448, 2048, 16.0, f_number=16.0)
    vm = model(pocket, FLOOR_FRONT, RIM_BACK)
    T = look([[200, 150, 900], [200, 900, 250]], target=(200, 150, 150))
    A, B = vm.A, vm.B
    exact = all_margins(T, A, B, cam, 1.0, visibility_model=vm, visibility="exact")
    smooth = all_margins(T, A, B, cam, 1.0, visibility_model=vm, visibility="smooth")
    both = all_margins(T, A, B, cam, 1.0, visibility_model=vm, visibility="both")
    assert "visibility" not in exact and "visible" not in smooth
    np.testing.assert_array_equal(both["visible"], exact["visible"])
    np.testing.assert_allclose(both["visibility"], smooth["visibility"])
    np.testing.assert_array_equal(exact["visible"], [[True, True], [False, True]])
    assert not exact["satisfied"][1] and not smooth["satisfied"][1]
    with pytest.raises(ValueError, match="visibility"):
        all_margins(T, A, B, cam, 1.0, visibility_model=vm, visibility="maybe")


def test_stepped_block_exact_and_smooth_agree(rng):
    from controller.recipe import load_recipe
    r = load_recipe(PARTS.parent / "recipes" / "stepped_block.yaml")
    A, B = r.endpoints
    vm = VisibilityModel(load_mesh(r.mesh_path), A, B, [e.name for e in r.entities])
    d = rng.normal(size=(300, 3))
    d[:, 2] = np.abs(d[:, 2]) * 0.8 + 0.05
    T = look(np.array([150, 100, 75]) + 800 * d / np.linalg.norm(d, axis=1, keepdims=True), (150, 100, 75))
    vis = vm.visible(T, n_samples=17)
    sm = vm.smooth_margin(T, n_samples=17)
    clear = np.abs(sm) > 0.01
    assert 0.2 < vis.mean() < 0.9
    assert np.mean((sm[clear] <= 0) == vis[clear]) > 0.99


def test_no_false_occlusion_at_grazing_sight_lines():
    """A camera 0.2 mm above the top face's plane, 800 mm out (elevation 2.5e-4 rad): the top
    edges are in front of both their faces and nothing lies between; float32 rays used to
    count the top face itself as the occluder (issue: `viper evaluate pocket_block
    --look-from=200,800,200.2` said top_front and top_left hidden)."""
    eng = {e: load_mesh(PARTS / "pocket_block.stl", engine=e) for e in ("embree", "numpy")}
    left = ([0, 0, 200], [0, 300, 200])
    for e, pm in eng.items():
        vm = model(pm, TOP_FRONT, left)
        T = look([[200, 800, 200.2]], target=(200, 150, 200))
        assert vm.visible(T).tolist() == [[True, True]], e
        assert (vm.smooth_margin(T) <= 0).all()


def test_engines_agree_at_grazing_heights(rng):
    """Float32 (Embree) against float64 (numpy) on sight lines skimming the top face and the
    pocket rim at 0.01-1 mm above or below their planes, from far and near."""
    eng = {e: load_mesh(PARTS / "pocket_block.stl", engine=e) for e in ("embree", "numpy")}
    n = 4000
    far = rng.uniform(300, 3000, n)
    ang = rng.uniform(0, 2 * np.pi, n)
    z = 200 + rng.choice([-1, 1], n) * 10 ** rng.uniform(-2, 0, n)
    O = np.c_[200 + far * np.cos(ang), 150 + far * np.sin(ang), z]
    P = np.c_[rng.uniform(0, 400, n), rng.uniform(0, 300, n), np.full(n, 200.0)]
    on_rim = rng.random(n) < 0.5                       # targets on the top face's edges and the rim
    P[on_rim, 1] = rng.choice([0.0, 300.0, 75.0, 225.0], on_rim.sum())
    res = {e: pm.occluded(O, P) for e, pm in eng.items()}
    assert 0.1 < res["numpy"].mean() < 0.9             # both outcomes are exercised
    assert (res["embree"] == res["numpy"]).mean() >= 0.999, np.flatnonzero(res["embree"] != res["numpy"])[:10]
