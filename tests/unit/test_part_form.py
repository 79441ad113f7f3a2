"""The error budget's part_form term (planner/part_form.py): the other entities' process spread
moves shared corners off the CAD line the measurement back-projects onto.

Checked against a closed form (a corner seen in the plane of both lines) and against the
real measurement of rendered images of a deviated part (the sim's own deviation model,
sim/sim_cell.py PartSupply, and the measurement, controller/measure)."""
from pathlib import Path

import numpy as np
import pytest

from planner.part_form import deviation_basis, form_sensitivity, part_form_sd

ROOT = Path(__file__).resolve().parents[2]


def _camera_at(C):
    T = np.eye(4)
    T[:3, 3] = -np.asarray(C, float)          # part -> camera: X - C (orientation does not matter)
    return T


def test_corner_in_the_plane_of_view_closed_form():
    """Entity 0 along z from the origin, entity 1 along x from the origin; the camera at
    (cx, 0, cz). Entity 1 longer by e moves the shared corner by -e/2 along x (minimum norm);
    the ray from the camera through it meets the z axis at z = cz (e/2) / (cx + e/2), i.e.
    above the corner for cz > 0, so entity 0 reads shorter by (cz / (2 cx)) e to first order. Entity 0's own deviation moves
    its ends along its line: read exactly (g = 0)."""
    A = np.array([[0, 0, 0], [0, 0, 0]], float)
    B = np.array([[0, 0, 100], [200, 0, 0]], float)
    for cx, cz in ((400.0, 300.0), (600.0, -150.0), (250.0, 900.0)):
        g = form_sensitivity(_camera_at([cx, 0.0, cz]), A, B, 0)
        assert g[0] == pytest.approx(0.0, abs=1e-6)
        assert g[1] == pytest.approx(-cz / (2 * cx), rel=1e-5)
        assert part_form_sd(_camera_at([cx, 0.0, cz]), A, B, 0, [0.1, 0.2]) == pytest.approx(0.2 * abs(cz) / (2 * cx),
                                                                                                 rel=1e-5)
    # a ray at right angles to the line at the shared corner reads nothing of a sideways move
    assert form_sensitivity(_camera_at([500.0, 0.0, 0.0]), A, B, 0)[1] == pytest.approx(0.0, abs=1e-6)
    assert part_form_sd(_camera_at([400.0, 0.0, 300.0]), A, B, 0, [None, None]) == 0.0


def test_basis_is_the_minimum_norm_length_map():
    A = np.array([[0, 0, 0], [0, 0, 0], [200, 0, 0]], float)
    B = np.array([[0, 0, 100], [200, 0, 0], [200, 0, 50]], float)
    P, idx, basis = deviation_basis(A, B)
    assert len(P) == 4                                       # the shared corners are one point each
    for k in range(3):                                       # each column changes its entity alone
        X = P + basis[:, k].reshape(P.shape) * 1e-4
        L = np.linalg.norm(X[idx[:, 1]] - X[idx[:, 0]], axis=1) - np.linalg.norm(P[idx[:, 1]] - P[idx[:, 0]], axis=1)
        np.testing.assert_allclose(L / 1e-4, np.eye(3)[k], atol=1e-6)


def test_rendered_measurement_of_a_deviated_neighbour():
    """Stepped block, its committed plan's setting of e4: a part whose e3 is 0.5 mm long (the
    sim's deviation model) and the nominal part, rendered without robot error and measured by
    viper's measurement; e4's error changes by g x 0.5 mm as the term predicts."""
    from common.transforms import invert
    from controller.measure.engine import make_measure
    from controller.plan_model import Plan
    from controller.recipe import load_recipe
    from drivers.cell_config import load_cell_config
    from planner.geometry import matrix_from_pose6
    from planner.mesh import mesh_from_recipe
    from sim.render import render
    from sim.sim_cell import PartSupply

    recipe = load_recipe(ROOT / "config" / "recipes" / "stepped_block.yaml")
    plan = Plan.load(ROOT / "config" / "plans" / "stepped_block.yaml")
    cell = load_cell_config(ROOT / "config" / "cells" / "sim.yaml")
    mesh = mesh_from_recipe(recipe)
    names = [e.name for e in recipe.entities]
    st = plan.candidates("e4")[0]
    A, B = recipe.endpoints
    g = form_sensitivity(np.asarray(st.cam_T_part), A, B, names.index("e4"))
    assert abs(g[names.index("e3")]) > 0.1                   # a view where it matters
    ents = {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in recipe.entities}
    supply = PartSupply(np.asarray(mesh.mesh.vertices), np.asarray(mesh.mesh.faces), ents, scale_sd=0.0,
                        entity_sd={n: 1.0 for n in names})
    dev = {1: np.zeros(len(names)), 2: 0.5 * np.eye(len(names))[names.index("e3")]}
    supply.deviations = lambda pid: dev[pid]                 # type: ignore[method-assign]
    tcp_T_cam = matrix_from_pose6(np.asarray(cell.tcp_T_cam, float))
    base_T_part = matrix_from_pose6(np.asarray(cell.base_T_part, float))
    cal = cell.lens.calibration
    measure = make_measure({e.name: (e.a, e.b) for e in recipe.entities}, recipe.camera, tcp_T_cam, base_T_part,
                           focus_distance_mm=lambda s: cal.distance_from_counts(s.focus_counts), part=mesh)
    cam_T_part = invert(np.asarray(st.base_T_tcp, float) @ tcp_T_cam) @ base_T_part
    err = {}
    for pid in (1, 2):
        res = render(supply.scene(pid), recipe.camera, cam_T_part,
                     focus_distance_mm=float(cal.distance_from_counts(st.focus_counts)),
                     f_number=float(st.f_number or recipe.camera.f_number), exposure_us=2000.0,
                     rng=np.random.default_rng(pid))

        class Frame:
            image = res.image
        m = measure(Frame, st)["e4"]
        assert m.ok, m.reason
        err[pid] = m.length_mm - supply.true_lengths(pid)["e4"]
    assert supply.true_lengths(2)["e3"] - supply.true_lengths(1)["e3"] == pytest.approx(0.5, abs=0.01)
    predicted = g[names.index("e3")] * 0.5
    print(f"e4 error: nominal part {err[1]:+.4f} mm, e3 +0.5 mm {err[2]:+.4f} mm; change {err[2] - err[1]:+.4f}, "
          f"predicted {predicted:+.4f}")
    assert err[2] - err[1] == pytest.approx(predicted, rel=0.1, abs=0.008), (err, predicted)
