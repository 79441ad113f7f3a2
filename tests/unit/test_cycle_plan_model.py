"""Plan file format: round trip, hand-eye conversion, every bad input named."""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml

from controller.sequencer.cycle import CycleConfig
from controller.plan_model import Plan, check_plan_for_recipe
from drivers.errors import ConfigError
from test_cycle_fakes import make_plan_dict


def test_roundtrip_yaml_and_json(tmp_path):
    d = make_plan_dict()
    d["settings"][0]["entities"]["width"]["quantiles"] = [[0.01, -0.004], [0.5, 0.0], [0.99, 0.006]]
    p = Plan.from_dict(d)
    assert p.plan_digest.startswith("sha256:") and p.plan_digest == p.content_digest()
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(p.to_dict()))
    (tmp_path / "p.json").write_text(json.dumps(p.to_dict()))
    for f in ("p.yaml", "p.json"):
        q = Plan.load(tmp_path / f)
        assert q.plan_digest == p.plan_digest and q.to_dict() == p.to_dict()
    w = p.settings[0].entities["width"].error.distribution
    assert abs(w.cdf(0.0) - 0.5) < 1e-12                    # the quantile table is used
    assert p.candidates("width")[0].index == 0


def test_camera_pose_converted_with_hand_eye():
    d = make_plan_dict()
    tcp_T_cam = np.eye(4)
    tcp_T_cam[:3, 3] = [0, 0, 50.0]
    base_T_cam = np.eye(4)
    base_T_cam[:3, 3] = [10, 20, 300]
    d["tcp_T_cam"] = tcp_T_cam.tolist()
    s0 = d["settings"][0]
    del s0["base_T_tcp"]
    s0["base_T_cam"] = base_T_cam.tolist()
    p = Plan.from_dict(d)
    np.testing.assert_allclose(p.settings[0].base_T_tcp @ tcp_T_cam, base_T_cam)


def mutate(path, value=None, delete=False):
    d = make_plan_dict()
    cur = d
    for k in path[:-1]:
        cur = cur[k]
    if delete:
        del cur[path[-1]]
    else:
        cur[path[-1]] = value
    return d


def test_every_setting_problem_is_found_in_one_pass():
    from controller.plan_model import PlanErrors

    d = mutate(["settings", 0, "focus_counts"], 12.5)
    d["settings"][1]["aperture_step"] = -1
    with pytest.raises(PlanErrors) as ei:
        Plan.from_dict(d, source="p.yaml")
    assert [e.field for e in ei.value.errors] == ["settings[0].focus_counts", "settings[1].aperture_step"]
    assert (ei.value.file, ei.value.field) == ("p.yaml", "settings[0].focus_counts")   # reads as the first
    d = mutate(["entities", "width", "threshold"], 2.0)
    d["entities"]["height"]["tolerance_mm"] = -1
    with pytest.raises(PlanErrors) as ei:
        Plan.from_dict(d, source="p.yaml")
    assert [e.field for e in ei.value.errors] == ["entities.width.threshold", "entities.height.tolerance_mm"]


@pytest.mark.parametrize("data,field,reason", [
    (mutate(["recipe_digest"], delete=True), "recipe_digest", "missing"),
    (mutate(["colour"], "red"), "colour", "unknown key"),
    (mutate(["entities", "width", "threshold"], 1.5), "entities.width.threshold", "above the limit"),
    (mutate(["entities", "width", "threshold"], 0.5), "entities.width.threshold", "below the limit"),
    (mutate(["entities", "width", "tolerance_mm"], "0.01"), "entities.width.tolerance_mm", "expected a number"),
    (mutate(["entities", "width", "tolerance_deg"], 1.0), "entities.width.tolerance_deg", "unknown key"),
    (mutate(["settings", 0, "focus_count"], 1000), "settings[0].focus_count", "did you mean 'focus_counts'?"),
    (mutate(["plan_digest"], "sha256:0"), "plan_digest", "does not match the plan's content"),
    (mutate(["model", "base_T_part"], [[1, 0, 0], [0, 1, 0]]), "model.base_T_part", "4x4"),
    (mutate(["settings", 0, "focus_counts"], 12.5), "settings[0].focus_counts", "integer"),
    (mutate(["settings", 0, "base_T_tcp"], [[1, 0], [0, 1]]), "settings[0].base_T_tcp", "4x4"),
    (mutate(["settings", 0, "base_T_tcp"], (np.eye(4) * 2).tolist()), "settings[0].base_T_tcp", "last row"),
    (mutate(["settings", 1, "index"], 0), "settings[1].index", "used twice"),
    (mutate(["settings", 0, "f_number"], 4.0), "settings[0].aperture_step", "exactly one"),
    (mutate(["settings", 0, "entities", "width", "sd_mm"], -1), "settings[0].entities.width.sd_mm", "below"),
    (mutate(["settings", 0, "entities", "length"], {"mean_mm": 0, "sd_mm": 1, "p_planned": 1}),
     "settings[0].entities.length", "not in the plan's entities"),
    (mutate(["settings", 0, "entities", "width", "quantiles"], [[0.5, 0.0], [0.1, 1.0]]),
     "settings[0].entities.width.quantiles", "increase"),
    (mutate(["settings"], []), "settings", "non-empty"),
    ([1, 2], "(top level)", "mapping"),
])
def test_bad_plan_named(data, field, reason):
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(data, source="plans/x.yaml")
    assert ei.value.file == "plans/x.yaml" and ei.value.field == field and reason in ei.value.reason


def test_unmeasured_entity_and_file_errors(tmp_path):
    d = make_plan_dict()
    d["settings"][1]["entities"] = {"width": copy.deepcopy(d["settings"][0]["entities"]["width"])}
    with pytest.raises(ConfigError, match="entities.height: no setting"):
        Plan.from_dict(d)
    with pytest.raises(ConfigError, match="not found"):
        Plan.load(tmp_path / "missing.yaml")
    (tmp_path / "evil.yaml").write_text("!!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError, match=r"line 1, column 1: invalid YAML"):          # safe loading only
        Plan.load(tmp_path / "evil.yaml")


def test_plan_recipe_check():
    p = Plan.from_dict(make_plan_dict())
    check_plan_for_recipe(p, "sha256:recipe-a")
    with pytest.raises(ConfigError, match="made for recipe"):
        check_plan_for_recipe(p, "sha256:other", source="p.yaml")


def test_cycle_config_from_dict():
    c = CycleConfig.from_dict({"pose_tol_mm": 0.05, "max_remeasure": 1, "signals": {"ack": "res_ack"}})
    assert c.pose_tol_mm == 0.05 and c.signals["ack"] == "res_ack" and c.signals["busy"] == "busy"
    for bad, field in [({"ack_timeout_s": 0}, "ack_timeout_s"), ({"max_remeasure": 1.5}, "max_remeasure"),
                       ({"speed": 3}, "speed"), ({"signals": {"bogus": "x"}}, "signals.bogus")]:
        with pytest.raises(ConfigError) as ei:
            CycleConfig.from_dict(bad, source="cell.yaml")
        assert ei.value.field == field


def test_loads_the_planners_plan_file(tmp_path):
    pp = pytest.importorskip("planner.plan")
    pose = np.eye(4)
    pose[:3, 3] = [100.0, -50.0, 400.0]
    setting = pp.PlannedSetting(
        index=0, cam_T_part=np.eye(4), focus_distance_mm=400.0, image_distance_mm=26.7, f_number=8.0,
        base_T_tcp=pose, focus_counts=812, aperture_step=32,
        entities=[pp.PlannedEntity("slot", 0.97, 0.0004, 0.002, 4.2e-6, 0.005, 480.0, "resolution", 0.3)])
    plan = pp.PlanBuilder("block", "sha256:rec", [setting], [pp.EntityRequirement("slot", 25.0, 0.01, 0.95)],
                   model={"error_model": "seed000"}, tcp_T_cam=np.eye(4))
    for name in ("p.yaml", "p.json"):
        plan.dump(tmp_path / name)
        ours = Plan.load(tmp_path / name)
        assert ours.plan_digest == plan.to_dict()["plan_digest"] == ours.content_digest()
        (s,) = ours.settings
        assert (s.focus_counts, s.aperture_step, s.f_number) == (812, 32, None)
        np.testing.assert_array_equal(s.base_T_tcp, pose)
        e = s.entities["slot"]
        assert (e.error.mean_mm, e.error.sd_mm, e.p_planned) == (0.0004, 0.002, 0.97)
        assert ours.entities["slot"].threshold == 0.95 and ours.recipe_digest == "sha256:rec"
