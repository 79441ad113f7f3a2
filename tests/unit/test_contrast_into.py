"""planner.contrast._into_seen: the in-plane direction into the seen face, computed once per
edge (it depends on the two normals, the edge and its kind, not on the camera or the probe).
Checked on a box edge by geometry, and bit for bit against the per-camera rows the contrast
computed before (np.cross of each row's seen normal, the sign of its dot with the hidden one)."""
from __future__ import annotations

import numpy as np

from planner.contrast import _into_seen


def test_a_box_edge_points_into_the_seen_face():
    # a box in x < 0, z < 0: its top (+z) and side (+x) meet in a convex edge along +y at the origin
    top, side, e = np.array([0.0, 0, 1]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    assert np.array_equal(_into_seen(top, side, e, "convex"), [-1.0, 0.0, 0.0])      # into the top, away from the side
    assert np.array_equal(_into_seen(side, top, e, "convex"), [0.0, 0.0, -1.0])      # down the side
    assert np.array_equal(_into_seen(top, side, e, "concave"), [1.0, 0.0, 0.0])


def test_the_same_bits_as_one_row_per_camera():
    rng = np.random.default_rng(7)
    for kind in ("convex", "concave"):
        for _ in range(200):
            n1, n2 = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
            e = np.cross(n1, n2)
            e /= np.linalg.norm(e)
            seen1 = rng.random(37) < 0.5
            ns = np.where(seen1[:, None], n1, n2)
            nh = np.where(seen1[:, None], n2, n1)
            into = np.cross(ns, e)
            sign = np.sign(np.einsum("ij,ij->i", into, nh))
            rows = into * np.where(sign == (-1.0 if kind == "convex" else 1.0), 1.0, -1.0)[:, None]
            got = np.where(seen1[:, None], _into_seen(n1, n2, e, kind), _into_seen(n2, n1, e, kind))
            assert got.tobytes() == rows.tobytes()
