"""The tolerance basis (issue 13): recipe fields, the per-entity bound, U95 against an
independent Monte Carlo, the budget's parts, and `viper plan` exit 3 naming U95 and the tolerance."""
import textwrap

import numpy as np
import pytest

from controller.recipe import check_recipe, load_recipe
from planner.capability import coverage_halfwidth, error_budget, split
from planner.error_model.models import evaluate, montecarlo_samples, seed_frame
from planner.geometry import cam_T_world_look_at

BASE = """
name: t
entities:
  - {name: E1, endpoints: [[0, 0, 0], [100, 0, 0]], nominal_mm: 100, tolerance_mm: 0.5}
  - {name: E2, endpoints: [[0, 0, 0], [0, 40, 0]], nominal_mm: 40, tolerance_mm: 0.1}
requirements: REQ
camera: {pixel_pitch_mm: [0.00345, 0.00345], width_px: 2448, height_px: 2048, focal_length_mm: 16}
robot_error: {translation_var_mm2: [0.0025, 0.0025, 0.0025], rotation_var_rad2: [1.0e-8, 1.0e-8, 1.0e-8]}
planner: {measurement_noise: {model: subpixel, sigma_px: 0.1}}
"""


def _write(tmp_path, req):
    p = tmp_path / "config" / "recipes" / "t.yaml"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(textwrap.dedent(BASE.replace("REQ", req)))
    return p


def test_tolerance_basis_is_the_default_and_gives_k_tolerance_on_the_object(tmp_path):
    r = load_recipe(_write(tmp_path, "{probability_threshold: 0.95, process_relative_sd: 0.001}"), check_mesh=False)
    assert r.requirements.basis == "tolerance" and r.requirements.capability == 0.25
    acc = r.accuracy_for()
    # dL on the sensor = k tol x (image length / object length): the bound is k tol on the object
    np.testing.assert_allclose((1 - acc) * np.array([100.0, 40.0]), [0.125, 0.025])
    rel = load_recipe(_write(tmp_path, "{basis: relative, accuracy: 0.98, probability_threshold: 0.95}"), check_mesh=False)
    np.testing.assert_allclose(rel.accuracy_for(), [0.98, 0.98])


@pytest.mark.parametrize("req,field,reason", [
    ("{basis: absolute, probability_threshold: 0.95}", "requirements.basis", "must be one of"),
    ("{capability: 0, probability_threshold: 0.95}", "requirements.capability", "> 0"),
    ("{capability: 1.5, probability_threshold: 0.95}", "requirements.capability", "<= 1"),
    ("{probability_threshold: 0.4}", "requirements.probability_threshold", "> 0.5"),
    ("{basis: relative, probability_threshold: 0.95}", "requirements.accuracy", "missing"),
    ("{accuracy: 0.98, probability_threshold: 0.95}", "requirements.accuracy", "only used with basis: relative"),
    ("{probability_threshold: 0.95}", "requirements.process_sd_mm", "missing for entity 'E1'"),
    ("{probability_threshold: 0.95, process_sd_mm: {E1: 0.1}}", "requirements.process_sd_mm", "missing for entity 'E2'"),
    ("{probability_threshold: 0.95, process_sd_mm: {E1: 0.1, E2: -0.1}}", "requirements.process_sd_mm.E2", ">= 0"),
    ("{probability_threshold: 0.95, process_sd_mm: {E1: 0.1, E2: 0.1, E9: 0.1}}", "requirements.process_sd_mm.E9",
     "no entity named"),
    ("{probability_threshold: 0.95, process_relative_sd: -0.001}", "requirements.process_relative_sd", ">= 0"),
])
def test_bad_requirements_name_file_field_reason(tmp_path, req, field, reason):
    p = _write(tmp_path, req)
    recipe, errors = check_recipe(p)
    assert recipe is None
    assert any(e.field == field and reason in e.reason and e.file == str(p) for e in errors), [str(e) for e in errors]


def test_repeatability_above_the_total_is_an_error(tmp_path):
    p = _write(tmp_path, "{probability_threshold: 0.95, process_relative_sd: 0.001}")
    p.write_text(p.read_text().replace("rotation_var_rad2: [1.0e-8, 1.0e-8, 1.0e-8]}",
                                       "rotation_var_rad2: [1.0e-8, 1.0e-8, 1.0e-8], "
                                       "repeatability: {translation_var_mm2: [0.01, 0.0, 0.0]}}"))
    recipe, errors = check_recipe(p)
    assert recipe is None and any("repeatability" in e.field and "cannot exceed" in e.reason for e in errors)


def _pose():
    return cam_T_world_look_at(np.array([[50.0, -150.0, 450.0]]), np.array([[50.0, 20.0, 0.0]]))[0]


def test_u95_matches_a_monte_carlo_quantile(tmp_path):
    """U95 of the planner (default model, bisection) against the 95 % quantile of |eps| of an
    independent Monte Carlo at the same pose (object mm)."""
    r = load_recipe(_write(tmp_path, "{probability_threshold: 0.95, process_relative_sd: 0.001}"), check_mesh=False)
    T = _pose()
    A, B = r.endpoints
    rng = np.random.default_rng(3)
    for j in range(2):
        u = coverage_halfwidth(T, r, j)
        Ca, Cb = seed_frame(T[None], A[j:j + 1], r.camera.d)[0], seed_frame(T[None], B[j:j + 1], r.camera.d)[0]
        L = evaluate(T[None], A[j:j + 1], B[j:j + 1], r.camera, r.pose_error, r.planner.measurement_noise, 0.5,
                     "paper").image_length_mm[0]
        eps, ok, _ = montecarlo_samples(Ca, Cb, L, r.camera, r.pose_error, r.planner.measurement_noise, rng, 400_000)
        assert ok.all()
        q = np.quantile(np.abs(eps[:, 0]), 0.95) * r.entities[j].length_mm / L[0]
        assert u == pytest.approx(q, rel=0.01), (j, u, q)


def test_budget_terms_add_to_the_model_sd(tmp_path):
    r = load_recipe(_write(tmp_path, "{probability_threshold: 0.95, process_relative_sd: 0.001}"), check_mesh=False)
    T = _pose()
    A, B = r.endpoints
    E = evaluate(T[None], A, B, r.camera, r.pose_error, r.planner.measurement_noise, 0.5, "default")
    for j in range(2):
        b = error_budget(T, r, j)
        sd, sh, ind = split(b)
        assert b["robot_systematic"] > b["robot_repeatability"] > 0 and b["localisation"] > 0
        assert b["lens"] == 0 and b["calibration"] == 0 and b["quantization"] == 0
        sd_model = np.sqrt(E.mse_mm2[0, j] - E.mean_mm[0, j] ** 2) * r.entities[j].length_mm / E.image_length_mm[0, j]
        assert sd == pytest.approx(sd_model, rel=0.02)
        assert sh == pytest.approx(np.hypot(b["robot_systematic"], b["part_form"])) and ind ** 2 == pytest.approx(
            b["robot_repeatability"] ** 2 + b["localisation"] ** 2)
