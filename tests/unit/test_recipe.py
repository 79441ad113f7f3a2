"""Recipe loading and validation: every problem names the file, the field and the reason."""
import textwrap
from pathlib import Path

import pytest

from controller.recipe import check_recipe, load_recipe
from drivers.errors import ConfigError

GOOD = """
name: t
entities:
  - {name: E1, endpoints: [[0, 0, 0], [100, 0, 0]], nominal_mm: 100, tolerance_mm: 0.5}
requirements: {basis: relative, accuracy: 0.98, probability_threshold: 0.95}
camera: {pixel_pitch_mm: [0.01, 0.013], width_px: 512, height_px: 480, focal_length_mm: 25}
robot_error: {translation_var_mm2: [0.03, 0.03, 0.03], rotation_var_rad2: [0.0003, 0.0003, 0.0003]}
"""


def write(tmp_path, text, name="r.yaml"):
    p = tmp_path / "config" / "recipes" / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(textwrap.dedent(text))
    return p


def test_good_recipe_loads(tmp_path):
    r = load_recipe(write(tmp_path, GOOD))
    assert r.entities[0].name == "E1" and r.camera.d == 25 and r.planner.model == "default"
    assert len(r.digest) == 64


@pytest.mark.parametrize("mutate,field,reason", [
    (lambda s: s.replace("probability_threshold: 0.95", "probability_threshold: 1.5"),
     "requirements.probability_threshold", "< 1"),
    (lambda s: s.replace("accuracy: 0.98", "accuracy: 0"), "requirements.accuracy", "> 0"),
    (lambda s: s + "colour: red\n", "colour", "unknown key"),
    (lambda s: s.replace("[0.0003, 0.0003, 0.0003]", "[-0.0003, 0.0003, 0.0003]"),
     "robot_error.rotation_var_rad2[0]", ">= 0"),
    (lambda s: s.replace("width_px: 512", "width_px: '512'"), "camera.width_px", "must be a number"),
    (lambda s: s.replace("[[0, 0, 0], [100, 0, 0]]", "[[0, 0, 0], [0, 0, 0]]"), "endpoints", "degenerate"),
    (lambda s: s.replace("nominal_mm: 100", "nominal_mm: 180"), "nominal_mm", "disagrees"),
    (lambda s: s.replace("camera:", "kamera:"), "camera", "missing"),
    (lambda s: s + "planner: {model: magic}\n", "planner.model", "must be one of"),
    # values that used to be accepted and used
    (lambda s: s.replace("tolerance_mm: 0.5", "tolerance_mm: 120"), "(E1).tolerance_mm", "not smaller than the nominal"),
    (lambda s: s + "planner: {optimizer: defualt}\n", "planner.optimizer", "did you mean 'default'?"),
    (lambda s: s.replace("width_px: 512, height_px: 480", "width_px: 200000, height_px: 200000"),
     "camera.width_px", "<= 30000"),
    (lambda s: s.replace("width_px: 512, height_px: 480", "width_px: 20000, height_px: 20000"),
     "camera.width_px", "above the limit of 250 MP"),
    (lambda s: s + "planner: {measurement_noise: {model: gauss}}\n", "planner.measurement_noise.model", "subpixel"),
    # the threshold's one range, (0.5, 1), checked here and nowhere looser
    (lambda s: s.replace("probability_threshold: 0.95", "probability_threshold: 0.4"),
     "requirements.probability_threshold", "must be > 0.5"),
    (lambda s: s.replace("probability_threshold: 0.95", "probability_threshold: 0.5"),
     "requirements.probability_threshold", "must be > 0.5"),
    # an empty value is not a silent default: the entity (or the camera) would vanish
    (lambda s: s.replace("tolerance_mm: 0.5", "tolerance_mm: null"), "entities[0] (E1).tolerance_mm", "missing"),
    (lambda s: s.replace("width_px: 512", "width_px: null"), "camera.width_px", "missing"),
    (lambda s: s.replace("[[0, 0, 0], [100, 0, 0]]", "[[0, null, 0], [100, 0, 0]]"), "endpoints[0][1]",
     "must be a number, got None"),
    (lambda s: s.replace("[0.01, 0.013]", "[10, 13]"), "camera.pixel_pitch_mm", "given in mm"),
    # did-you-mean for unknown keys
    (lambda s: s.replace("tolerance_mm: 0.5", "tolerence_mm: 0.5"), "entities[0] (E1).tolerence_mm",
     "unknown key (did you mean 'tolerance_mm'?)"),
    (lambda s: s.replace("requirements:", "requirments:"), "requirments", "did you mean 'requirements'?"),
])
def test_bad_recipes_name_field_and_reason(tmp_path, mutate, field, reason):
    p = write(tmp_path, mutate(GOOD))
    recipe, errors = check_recipe(p)
    assert recipe is None and errors
    assert any(field in e.field and reason in e.reason for e in errors), [str(e) for e in errors]
    assert all(str(p) == e.file for e in errors)
    with pytest.raises(ConfigError):
        load_recipe(p)


def test_all_problems_are_listed_at_once(tmp_path):
    text = GOOD.replace("accuracy: 0.98", "accuracy: 2").replace("width_px: 512", "width_px: -1") + "extra: 1\n"
    _, errors = check_recipe(write(tmp_path, text))
    assert len(errors) >= 3


def test_mesh_path_outside_the_config_folder_is_refused(tmp_path):
    (tmp_path / "evil.stl").write_text("solid x\nendsolid x\n")
    p = write(tmp_path, GOOD + "part: {mesh: ../../evil.stl}\n")
    _, errors = check_recipe(p)
    assert any(e.field == "part.mesh" and "outside the config folder" in e.reason for e in errors)


def test_yaml_is_loaded_safely(tmp_path):
    p = write(tmp_path, GOOD + "x: !!python/object/apply:os.system ['echo pwned']\n")
    recipe, errors = check_recipe(p)
    assert recipe is None and errors and "invalid YAML" in errors[0].reason


def test_missing_file(tmp_path):
    _, errors = check_recipe(tmp_path / "nope.yaml")
    assert errors[0].reason == "not found"


def test_shipped_recipes_are_valid():
    root = Path(__file__).resolve().parents[2] / "config" / "recipes"
    for p in sorted(root.glob("*.yaml")):
        recipe, errors = check_recipe(p)
        assert not errors, [str(e) for e in errors]


def test_entity_off_the_mesh_is_named(tmp_path):
    root = Path(__file__).resolve().parents[2] / "config"
    cfg = tmp_path / "config"
    (cfg / "parts").mkdir(parents=True)
    (cfg / "parts" / "pocket_block.stl").write_bytes((root / "parts" / "pocket_block.stl").read_bytes())
    text = (root / "recipes" / "pocket_block.yaml").read_text().replace(
        "[[100, 75, 100], [300, 75, 100]]", "[[120, 150, 150], [320, 150, 150]]")   # air, then inside the solid
    p = cfg / "recipes" / "r.yaml"
    p.parent.mkdir()
    p.write_text(text)
    recipe, errors = check_recipe(p)
    assert recipe is None
    assert any("floor_front" in e.field and "from the part surface" in e.reason for e in errors), errors


INLINE = """
part:
  vertices: [[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 100, 0], [0, 0, 50], [100, 0, 50], [100, 100, 50], [0, 100, 50]]
  faces: [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
          [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]
"""


def test_nan_vertex_in_an_inline_mesh_is_refused(tmp_path):
    p = write(tmp_path, GOOD + INLINE.replace("[100, 100, 50]", "[.nan, 100, 50]"))
    recipe, errors = check_recipe(p)
    assert recipe is None
    assert [(e.field, e.reason) for e in errors] == [("part.vertices[6]", "must be finite numbers, got [nan, 100.0, 50.0]")]
    assert check_recipe(write(tmp_path, GOOD + INLINE))[1] == []


def test_a_mesh_with_a_hole_is_planned_with_a_warning(tmp_path, capsys):
    from controller.cli.main import main

    holed = INLINE.replace("[4, 5, 6], [4, 6, 7], ", "")          # the top face is missing
    p = write(tmp_path, GOOD + holed)
    recipe, errors = check_recipe(p)
    assert not errors and any("not watertight" in w for w in recipe.extra["mesh_warnings"])
    main(["plan", str(p), "-o", str(tmp_path / "plan.yaml")])
    err = capsys.readouterr().err
    assert f"viper: warning: {p}: part.mesh: " in err and "not watertight" in err, err


def test_did_you_mean_is_only_offered_when_close(tmp_path):
    _, errors = check_recipe(write(tmp_path, GOOD + "zzz: 1\n"))
    (e,) = errors
    assert e.field == "zzz" and e.reason.startswith("unknown key (allowed: ") and "did you mean" not in e.reason


def test_threshold_and_sensor_limits_are_the_same_everywhere(tmp_path):
    """One range per quantity (common/limits.py): the planner's own value objects agree with the
    recipe loader, so no later stage accepts what the recipe refused (or the reverse)."""
    from common.limits import THRESHOLD_RANGE
    from controller.decision import check_threshold
    from planner.camera import CameraModel
    from planner.model import Requirements

    assert THRESHOLD_RANGE == (0.5, 1.0)
    for t in (0.4, 0.5, 1.0):
        with pytest.raises(ValueError, match="probability_threshold"):
            Requirements(0.98, t)
        with pytest.raises(ValueError):
            check_threshold(t)
    with pytest.raises(ValueError, match="camera.width_px: 200000 x 200000 px is above the limit"):
        CameraModel((0.01, 0.01), 200_000, 200_000, 25.0)
    CameraModel((0.00345, 0.00345), 14204, 10652, 25.0)        # a 151 MP sensor is fine


def test_every_problem_of_every_section_in_one_pass(tmp_path):
    """One recipe, a problem in each section: each is reported, in the sections' order, with
    did-you-mean for the misspelt key and the misspelt choice."""
    text = (GOOD.replace("width_px: 512", "width_px: -1")
            .replace("rotation_var_rad2:", "rotation_var_rad:")
            .replace("probability_threshold: 0.95", "probability_threshold: 0.4")
            .replace("nominal_mm: 100", "nominal_mm: 'ten'")
            + "planner: {optimizer: defualt, seed: 1.5}\n")
    recipe, errors = check_recipe(write(tmp_path, text))
    assert recipe is None
    got = [(e.field, e.reason) for e in errors]
    assert got == [
        ("camera.width_px", "must be >= 1, got -1"),
        ("robot_error.rotation_var_rad2", "missing"),
        ("robot_error.rotation_var_rad", "unknown key (did you mean 'rotation_var_rad2'?) "
                                         "(allowed: repeatability, rotation_var_rad2, translation_var_mm2)"),
        ("requirements.probability_threshold", "must be > 0.5, got 0.4"),
        ("planner.optimizer", "must be one of default, nlp, ga, de, mvp, got 'defualt' (did you mean 'default'?)"),
        ("planner.seed", "must be an integer, got 1.5"),
        ("entities[0] (E1).nominal_mm", "must be a number, got 'ten'"),
    ], got


def test_cross_field_rules_of_several_sections_in_one_pass(tmp_path):
    """The rules between fields (basis vs accuracy, the noise model's parameters, tolerance <
    nominal, nominal vs the endpoint distance) of several sections, all at once."""
    ents = ("  - {name: E1, endpoints: [[0, 0, 0], [100, 0, 0]], nominal_mm: 100, tolerance_mm: 0.5}\n"
            "  - {name: E2, endpoints: [[0, 0, 0], [0, 50, 0]], nominal_mm: 5, tolerance_mm: 6}\n"
            "  - {name: E3, endpoints: [[0, 0, 0], [0, 50, 0]], nominal_mm: 80, tolerance_mm: 1}\n")
    text = (GOOD.replace("basis: relative, accuracy: 0.98, ", "accuracy: 0.98, process_relative_sd: 0.001, ")
            .replace("  - {name: E1, endpoints: [[0, 0, 0], [100, 0, 0]], nominal_mm: 100, tolerance_mm: 0.5}\n", ents)
            + "planner: {measurement_noise: {model: pixel, floor_px: 0.1}}\n")
    recipe, errors = check_recipe(write(tmp_path, text))
    assert recipe is None
    got = [(e.field, e.reason.split(" (")[0]) for e in errors]
    assert got == [("requirements.accuracy", "only used with basis: relative"),
                   ("planner.measurement_noise.floor_px", "only used by the edge model"),
                   ("entities[1] (E2).tolerance_mm", "6 mm is not smaller than the nominal 5 mm"),
                   ("entities[2] (E3).nominal_mm", "80.0 mm disagrees with the endpoint distance 50.0000 mm by "
                                                   "more than 10 tolerances")], got


def test_did_you_mean_on_choices_and_keys(tmp_path):
    for text, field, reason in (
            (GOOD + "planner: {model: papr}\n", "planner.model",
             "must be one of default, paper, montecarlo, got 'papr' (did you mean 'paper'?)"),
            (GOOD.replace("basis: relative", "basis: relativ"), "requirements.basis",
             "must be one of tolerance, relative, got 'relativ' (did you mean 'relative'?)"),
            (GOOD + "planner: {measurement_noise: {model: edg}}\n", "planner.measurement_noise.model",
             "must be one of pixel, subpixel, edge, got 'edg' (did you mean 'edge'?)"),
            (GOOD.replace("focal_length_mm: 25", "focal_length_mm: 25, f_numbr: 8"), "camera.f_numbr",
             "unknown key (did you mean 'f_number'?) (allowed: blur_circle_mm, f_number, focal_length_mm, "
             "height_px, image_distance_mm, pixel_pitch_mm, width_px)")):
        recipe, errors = check_recipe(write(tmp_path, text))
        assert recipe is None and [(e.field, e.reason) for e in errors] == [(field, reason)], errors


def test_process_spread_and_duplicate_names_are_checked_against_the_entities(tmp_path):
    text = GOOD.replace("basis: relative, accuracy: 0.98, ", "process_sd_mm: {E1: 0.1, ghost: 0.2}, ")
    text = text.replace("tolerance_mm: 0.5}", "tolerance_mm: 0.5}\n  - {name: E1, endpoints: [[0, 0, 0], "
                                              "[100, 0, 0]], nominal_mm: 100, tolerance_mm: 0.5}")
    _, errors = check_recipe(write(tmp_path, text))
    assert [(e.field, e.reason) for e in errors] == [
        ("entities[1].name", "duplicate entity name 'E1'"),
        ("requirements.process_sd_mm.ghost", "no entity named 'ghost'")]


@pytest.mark.parametrize("t", [0.4, 0.5, 0.5000001, 0.95, 0.9999999, 1.0, 1.2])
def test_recipe_plan_and_decision_agree_on_the_threshold(tmp_path, t):
    """The threshold's one range (common/limits.py): a value `viper check` accepts in the recipe
    is accepted in the plan file and by the decision, and one it refuses is refused by both."""
    from controller.decision import check_threshold
    from controller.plan_model import Plan
    from test_cycle_fakes import make_plan_dict

    _, errors = check_recipe(write(tmp_path, GOOD.replace("probability_threshold: 0.95",
                                                          f"probability_threshold: {t!r}")))
    recipe_ok = not errors
    d = make_plan_dict()
    for spec in d["entities"].values():
        spec["threshold"] = t
    try:
        Plan.from_dict(d, "p.yaml")
        plan_ok = True
    except ConfigError as exc:
        assert exc.field.endswith(".threshold"), exc
        plan_ok = False
    try:
        check_threshold(t)
        decision_ok = True
    except ValueError:
        decision_ok = False
    assert recipe_ok == plan_ok == decision_ok == (0.5 < t < 1.0), (errors, plan_ok, decision_ok)


def test_the_exposure_policy_is_checked_and_reaches_the_noise_model(tmp_path):
    """planner.measurement_noise.exposure (planner/exposure.py): the edge model's, its fields
    named when wrong; a good one reaches the MeasurementNoise."""
    bad = GOOD + "planner: {measurement_noise: {model: edge, exposure: auto, peak_level: 1.2}}\n"
    recipe, errors = check_recipe(write(tmp_path, bad))
    assert recipe is None
    got = {e.field: e.reason for e in errors}
    assert "planner.measurement_noise.exposure" in got and "fixed, peak" in got["planner.measurement_noise.exposure"]
    assert "planner.measurement_noise.peak_level" in got
    recipe, errors = check_recipe(write(tmp_path, GOOD + "planner: {measurement_noise: {model: pixel, exposure: peak}}\n"))
    assert recipe is None and [(e.field, e.reason) for e in errors] == [
        ("planner.measurement_noise.exposure", "only used by the edge model")]
    recipe, errors = check_recipe(write(tmp_path, GOOD + "planner: {measurement_noise: {model: edge, exposure: peak, "
                                        "exposure_scale_max: 4}}\n"))
    assert not errors, errors
    n = recipe.planner.measurement_noise
    assert (n.exposure, n.peak_level, n.exposure_scale_max) == ("peak", 0.8, 4.0)
