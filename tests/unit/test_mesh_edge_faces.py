"""planner.mesh._edge_faces tests every in-plane triangle against the probes in one call: the
same faces as one triangle at a time (the loop it replaced, kept here as the reference), on a
curved part where thousands of triangles lie in the plane of an edge."""
import numpy as np
import trimesh

from planner import mesh as M


def _touching_one_by_one(pm, a, b, n_probe=5):
    tol = max(0.01, 1e-4 * pm.scale)
    probes = a + np.outer((np.arange(n_probe) + 0.5) / n_probe, b - a)
    tri, n = pm.triangles, pm.face_normals
    in_plane = (np.abs(np.einsum("tj,tj->t", n, a - tri[:, 0])) < tol) & \
               (np.abs(np.einsum("tj,tj->t", n, b - tri[:, 0])) < tol)
    out = []
    for t in np.flatnonzero(in_plane):
        cp = trimesh.triangles.closest_point(np.repeat(tri[t][None], n_probe, 0), probes)
        if np.any(np.linalg.norm(cp - probes, axis=1) < tol):
            out.append(int(t))
    return out


def test_batched_triangles_give_the_loops_faces(monkeypatch):
    cyl = trimesh.creation.cylinder(radius=40.0, height=30.0, sections=400)   # 400-gon caps: many in-plane triangles
    pm = M.mesh_from_arrays(cyl.vertices, cyl.faces)
    z = float(pm.mesh.bounds[1, 2])
    ang = np.linspace(0.0, 2 * np.pi, 401)[:2]
    rim_a = np.array([40.0 * np.cos(ang[0]), 40.0 * np.sin(ang[0]), z])
    rim_b = np.array([40.0 * np.cos(ang[1]), 40.0 * np.sin(ang[1]), z])
    cases = [(rim_a, rim_b),                                   # cap rim: cap and one side facet
             (np.array([-20.0, 0.0, z]), np.array([20.0, 3.0, z])),   # across the cap: one face
             (np.array([-40.0, 0.0, 0.0]), np.array([40.0, 0.0, 0.0]))]  # through the body: a span
    seen = []
    real = trimesh.triangles.closest_point
    monkeypatch.setattr(trimesh.triangles, "closest_point", lambda t, p: seen.append(len(t)) or real(t, p))
    kinds = []
    for a, b in cases:
        seen.clear()
        ef = M._edge_faces(pm, a, b, 5)
        calls = list(seen)
        kinds.append(ef.kind)
        ref = _touching_one_by_one(pm, a, b)
        if ef.kind != "span":
            assert len(calls) == 1 and calls[0] >= 5 * 100    # one call for all in-plane triangles
            assert np.array_equal(ef.normals[0], pm.face_normals[ref[0]])
            assert len({tuple(np.round(pm.face_normals[t], 9)) for t in ref}) == len(ef.normals)
    assert kinds == ["convex", "face", "span"]
