"""The part_form term in candidate assessment (planner/assessment.py): P with the term
convolved in, and the cover's rule for it (covered_sets).

Checked against a closed form (a recipe with negligible robot error and Gaussian endpoint
noise: the length error is Gaussian with the sub-pixel kernel's variance, the term adds its
own) and against the per-pose part_form function (planner/part_form.py)."""
import textwrap

import numpy as np
from scipy.special import ndtr

from controller.recipe import load_recipe
from planner.assessment import FORM_BAND_P, Assessment, covered_sets, form_probability
from planner.error_model.models import evaluate
from planner.geometry import cam_T_world_look_at
from planner.part_form import part_form_sd, part_form_sd_batch

RECIPE = """
name: t
entities:
  - {name: E1, endpoints: [[0, 0, 0], [100, 0, 0]], nominal_mm: 100, tolerance_mm: 0.5}
  - {name: E2, endpoints: [[0, 0, 0], [0, 0, 40]], nominal_mm: 40, tolerance_mm: 0.1}
requirements: {probability_threshold: 0.95, process_relative_sd: 0.002}
camera: {pixel_pitch_mm: [0.00345, 0.00345], width_px: 2448, height_px: 2048, focal_length_mm: 16}
robot_error: {translation_var_mm2: [1.0e-12, 1.0e-12, 1.0e-12], rotation_var_rad2: [1.0e-18, 1.0e-18, 1.0e-18]}
planner: {measurement_noise: {model: subpixel, sigma_px: 0.3}}
"""


def _recipe(tmp_path):
    p = tmp_path / "config" / "recipes" / "t.yaml"
    p.parent.mkdir(parents=True)
    p.write_text(textwrap.dedent(RECIPE))
    return load_recipe(p)


def _poses():
    eyes = np.array([[300.0, -250.0, 350.0], [-150.0, -300.0, 120.0], [250.0, 200.0, 420.0]])
    return cam_T_world_look_at(eyes, np.tile([50.0, 0.0, 20.0], (3, 1)), (0.0, 0.0, 1.0))


def test_batch_term_is_the_per_pose_term(tmp_path):
    r = _recipe(tmp_path)
    A, B = r.endpoints
    sd = [r.process_sd(k) for k in range(2)]
    T = _poses()
    want = np.array([[part_form_sd(t, A, B, j, sd) for j in range(2)] for t in T])
    np.testing.assert_allclose(part_form_sd_batch(T, A, B, sd), want, rtol=1e-9, atol=1e-12)
    assert np.all(want[:, 1] > 1e-3)                        # E2's corner moves with E1: it reads some


def test_form_probability_against_the_gaussian_closed_form(tmp_path):
    """Robot error negligible, endpoint noise Gaussian (sd s per coordinate): the length
    error is N(0, 2 s^2 pitch^2) on the sensor; with the term (sensor mm: f x image / object
    length) P = Phi((dL) / S) - Phi(-dL / S), S^2 = 2 s^2 pitch^2 + f_img^2."""
    r = _recipe(tmp_path)
    A, B = r.endpoints
    T = _poses()
    E = evaluate(T, A, B, r.camera, r.pose_error, r.planner.measurement_noise, r.accuracy_for(), model="default")
    f = part_form_sd_batch(T, A, B, [r.process_sd(k) for k in range(2)])
    pf = form_probability(T, r, E, f)
    pitch = 0.00345
    f_img = f * E.image_length_mm / np.array([100.0, 40.0])
    S = np.sqrt(2 * 0.3 ** 2 * pitch ** 2 + f_img ** 2)
    want = ndtr(E.dL_mm / S) - ndtr(-E.dL_mm / S)
    np.testing.assert_allclose(pf, want, atol=2e-4)
    assert np.all(pf[:, 1] < E.probability[:, 1] - 1e-3)   # the term costs E2 probability
    # no spread: P unchanged
    np.testing.assert_array_equal(form_probability(T, r, E, np.zeros_like(f)), np.nan_to_num(E.probability))


def _assessment(k, P, PF):
    N = P.shape[0]
    return Assessment(P, np.full((N, k, 8), -1e3), tuple("abcdefgh"), None, [None] * N, np.zeros((N, k)), PF)


def test_cover_needs_the_threshold_with_the_term_or_the_best_view_for_it(tmp_path):
    """Entity 0: candidates 0-2 meet the threshold with the term at 0 and 2 only. Entity 1:
    none does (0.80 best): candidates within FORM_BAND_P of the best cover it. Each candidate
    covers one entity (no depth-of-field pruning)."""
    r = _recipe(tmp_path)
    P = np.zeros((6, 2))
    P[:3, 0] = 1.0
    P[3:, 1] = [0.999, 0.999, 0.94]                            # candidate 5 misses without the term
    PF = np.zeros((6, 2))
    PF[:3, 0] = [0.97, 0.93, 0.99]
    PF[3:, 1] = [0.80, 0.80 - FORM_BAND_P - 0.01, 0.90]        # 5: best P with the term, but not covering
    C = covered_sets(_assessment(2, P, PF), _poses().repeat(2, 0), r, 0.95)
    assert C[:, 0].tolist() == [True, False, True, False, False, False]
    assert C[:, 1].tolist() == [False, False, False, True, False, False]
    # without the term the cover is the error model's
    C0 = covered_sets(_assessment(2, P, None), _poses().repeat(2, 0), r, 0.95)
    assert C0[:, 0].tolist() == [True, True, True, False, False, False]
    assert C0[:, 1].tolist() == [False, False, False, True, True, False]


def test_the_form_aware_plan_meets_the_threshold_with_the_term(tmp_path):
    """plan_recipe(part_form=True) (viper plan --part-form): every planned entity meets the
    threshold with the term at its setting (P re-assessed there); the default plan gives E2 a
    view that does not (it reads 0.014 mm of E1's spread there)."""
    from planner.assessment import assess
    from planner.coverage import plan_recipe

    r = _recipe(tmp_path)
    names = [e.name for e in r.entities]

    def p_form(plan):
        out = {}
        for st in plan.settings:
            a = assess(np.asarray(st.cam_T_part)[None], r, part_form=True)
            for e in st.entities:
                out[e.name] = float(a.form_probability[0, names.index(e.name)])
        return out
    aware, default = p_form(plan_recipe(r, part_form=True)), p_form(plan_recipe(r))
    assert sorted(aware) == sorted(default) == names
    assert min(aware.values()) >= 0.95, aware
    assert default["E2"] < 0.95, default
