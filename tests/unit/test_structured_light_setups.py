"""Intensity and dynamic range (seed 003 eqs. 1-2), the sec. 4.4 refinement
and grid, and the four setups of Table 1 on the example part."""
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from planner.structured_light import config as slc
from planner.structured_light.gaussian_map import gaussian_map, sample_cap
from planner.structured_light.intensity import OpticalModel, dynamic_range, received_intensity
from planner.structured_light.refine import GridSpec, constrained_grid_search, refine_free_optimal
from planner.structured_light.rig import make_setup, rotation_about
from planner.structured_light.setups import four_setups, table
from planner.structured_light.spherical_hull import spherical_convex_hull
from planner.structured_light.twist import max_chord2, min_max_twist, view_angle_from_chord

RECIPE = Path(__file__).resolve().parents[2] / "config" / "recipes" / "shiny_part.yaml"


def test_intensity_and_dynamic_range_by_hand():
    cos = np.cos(np.radians([0.0, 60.0, 30.0]))
    kd = np.array([1.0, 1.0, 0.05])
    I = received_intensity(cos, kd, k_c=2.0, standoff=300.0, baseline=100.0)
    np.testing.assert_allclose(I, cos ** 2 * 2.0 / (1e5 * kd))
    # DR = (0.75 / 0.05) / 0.25 = 60
    assert dynamic_range(I) == pytest.approx(60.0)
    assert dynamic_range(I, np.array([True, True, False])) == pytest.approx(4.0)
    assert np.isnan(dynamic_range(I, np.zeros(3, bool)))


def _nelder_mead_best(points, setup, rng, starts=25):
    def f(rv):
        a = np.linalg.norm(rv)
        R = np.eye(3) if a < 1e-15 else rotation_about(rv / a, a)
        return max_chord2(points, setup.cameras @ R.T)
    best = f(np.zeros(3))
    for _ in range(starts):
        r = minimize(f, rng.normal(size=3) * 0.3, method="Nelder-Mead",
                     options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 3000})
        best = min(best, r.fun)
    return best


def test_refinement_reaches_an_independent_multistart_optimum(rng):
    for _ in range(2):
        P = sample_cap(rng.normal(size=3), rng.uniform(0.4, 0.9), 200, rng)
        hp = P[spherical_convex_hull(P).vertices]
        start = make_setup(0.6, 0.3, 0.0, 600.0, [220.0, 220.0], np.radians([0.0, 180.0]))
        tw = min_max_twist(hp, start.laser, start.deltas, start.offsets)
        near = start.with_twist(tw.twist)
        res = refine_free_optimal(hp, near, rng, perturbations=4)
        assert res.success
        assert res.max_view_angle <= tw.max_view_angle + 1e-12        # never worse than the start
        ref = _nelder_mead_best(hp, res.setup, rng)
        assert np.degrees(res.max_view_angle - view_angle_from_chord(ref)) < 0.01


@pytest.fixture(scope="module")
def example():
    cfg = slc.load(RECIPE)
    g = slc.check_map(cfg)
    study = four_setups(g, cfg.geometry(g), cfg.existing, cfg.model, cfg.grid, cfg.seed, 4, 10.0)
    return cfg, study


def test_example_four_setups_as_in_table_1(example):
    cfg, study = example
    assert study.hull_agrees
    rows = {r["setup"]: r for r in table(study)}
    assert all(r["available"] for r in rows.values())
    dr = [rows[k]["dynamic_range"] for k in ("existing", "near-optimal", "free-optimal")]
    assert dr[0] > dr[1] > dr[2]                                   # Table 1: 93 > 50.8 > 43.4
    worst = {k: max(r["camera_1_angle_deg"], r["camera_2_angle_deg"]) for k, r in rows.items()}
    assert worst["free-optimal"] <= worst["near-optimal"] + 1e-9
    # near-optimal: the laser at the enclosing-circle centre, so its laser angle is the smallest
    assert rows["near-optimal"]["laser_angle_deg"] == pytest.approx(np.degrees(study.cap.radius), abs=1e-6)
    for k in rows:
        assert rows[k]["laser_angle_deg"] >= rows["near-optimal"]["laser_angle_deg"] - 1e-9
    c = rows["constrained-optimal"]
    assert c["feasible"] and c["delta_dof_mm"] <= cfg.model.depth_of_field_mm
    assert c["magnification_error_pct"] <= cfg.model.max_magnification_error_pct
    assert not rows["free-optimal"]["feasible"]                    # the example's DOF binds


def test_dynamic_range_recomputed_independently(example):
    cfg, study = example
    g = study.gmap
    for name, s in study.setups.items():
        drs = []
        for k, cam in enumerate(s.cameras):
            cos = g.normals @ cam
            I = cos ** 2 * cfg.model.k_c / ((s.standoff ** 2 + s.baselines[k] ** 2) * g.kd)
            drs.append(I.max() / I.min())
        assert study.figures[name]["dynamic_range"] == pytest.approx(max(drs), rel=1e-12)


def test_grid_reports_infeasibility_clearly(example):
    cfg, study = example
    g = study.gmap
    strict = OpticalModel(k_c=1.0, depth_of_field_mm=1.0)
    res = constrained_grid_search((g.normals, g.kd, g.areas), cfg.geometry(g), study.setups["free-optimal"],
                                  strict, GridSpec(half_width_deg=2, step_deg=2))
    assert not res.success and res.setup is None
    assert "depth of field violated by 27" in res.message


def test_all_equal_normals_study_is_defined():
    # a flat patch: every normal is +z; the hull is one point, the circle radius 0
    n = 20
    g = gaussian_map(np.tile([0.0, 0.0, 1.0], (n, 1)), np.ones(n))
    geometry = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0.0]])
    ex = make_setup(np.radians(60), 0.0, 0.0, 600.0, [220.0, 220.0], np.radians([0.0, 180.0]))
    study = four_setups(g, geometry, ex, OpticalModel(), GridSpec(half_width_deg=2, step_deg=2), 0, 2)
    rows = {r["setup"]: r for r in table(study)}
    assert study.cap.radius == pytest.approx(0.0, abs=1e-12)
    assert rows["near-optimal"]["laser_angle_deg"] == pytest.approx(0.0, abs=1e-6)
    assert rows["near-optimal"]["camera_1_angle_deg"] == pytest.approx(np.degrees(np.arctan(220 / 600)))
    assert rows["near-optimal"]["dynamic_range"] == pytest.approx(1.0)


def test_view_dynamic_range_criterion():
    from planner.structured_light.intensity import view_dynamic_range
    a = np.radians([0.0, 45.0, 60.0])
    N = np.stack([np.sin(a), np.zeros(3), np.cos(a)], axis=1)
    dr, worst = view_dynamic_range(N, np.array([1.0, 0.05, 1.0]), np.array([0, 0, 1.0]))
    assert worst == pytest.approx(np.radians(60))
    assert dr == pytest.approx((0.5 / 0.05) / 0.25)
    dr, _ = view_dynamic_range(N, np.ones(3), np.array([1.0, 0, 0]))     # the 0 deg face is edge-on
    assert dr == np.inf
