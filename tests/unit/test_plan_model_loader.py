"""The one plan loader (controller.plan_model): a plan from the planner reads the same from
YAML, JSON and memory, and the loader refuses, naming file, field and reason, what the two
loaders it replaced (planner.plan.Plan.load, the sequencer's Plan.load) refused."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from common.errors import ConfigError
from controller.plan_model import Plan
from planner import plan as pp


def planned(cell: bool = True) -> pp.PlanBuilder:
    pose = np.eye(4)
    pose[:3, 3] = [100.0, -50.0, 400.0]
    cam = np.eye(4)
    cam[:3, 3] = [-10.0, 5.0, 380.0]
    ents = [pp.PlannedEntity("slot", 0.97, 0.0004, 0.002, 4.2e-6, 0.005, 480.0, "resolution", 0.3, 1.5),
            pp.PlannedEntity("rim", 0.99, 0.0, 0.001, 1e-6, 0.004, 900.0, "focus", 0.1, 2.0)]
    lens = dict(base_T_tcp=pose, focus_counts=812, aperture_step=32) if cell else {}
    setting = pp.PlannedSetting(index=0, cam_T_part=cam, focus_distance_mm=400.0, image_distance_mm=26.7,
                                f_number=8.0, entities=ents, **lens)
    return pp.PlanBuilder("block", "sha256:rec", [setting],
                   [pp.EntityRequirement("slot", 25.0, 0.01, 0.95), pp.EntityRequirement("rim", 80.0, 0.05, 0.95)],
                   model={"error_model": "seed000"}, tcp_T_cam=np.eye(4) if cell else None)


def test_file_dict_and_memory_give_the_same_plan(tmp_path):
    plan = planned()
    mem = Plan.from_planned(plan, source="mem")
    for name in ("p.yaml", "p.json"):
        plan.dump(tmp_path / name)
        f = Plan.load(tmp_path / name)
        assert f.plan_digest == mem.plan_digest == plan.to_dict()["plan_digest"] == f.content_digest()
        assert f.stated_digest and mem.stated_digest and f.entities == mem.entities
        assert f.to_dict() == mem.to_dict()
        (s,), (m,) = f.settings, mem.settings
        np.testing.assert_array_equal(s.cam_T_part, plan.settings[0].cam_T_part)
        np.testing.assert_array_equal(m.cam_T_part, s.cam_T_part)
        assert (s.image_distance_mm, s.focus_distance_mm) == (m.image_distance_mm, m.focus_distance_mm) == (26.7, 400.0)
        assert s.entities["slot"].error.sd_mm == pytest.approx(0.002 * 1.5)   # object mm
    assert mem.recipe_name == "block"


def test_in_memory_plan_does_not_share_state_with_the_planner():
    plan = planned()
    mem = Plan.from_planned(plan)
    plan.settings[0].cam_T_part[0, 3] = 999.0
    plan.model["error_model"] = "changed"
    assert mem.settings[0].cam_T_part[0, 3] == -10.0 and mem.model["error_model"] == "seed000"


def _doc(cell: bool = True) -> dict:
    return planned(cell).to_dict()


def _redigest(d: dict) -> dict:
    d["plan_digest"] = pp.content_digest(d)
    return d


def _edited(d):           # the camera moved by hand after planning; the digest not recomputed
    d["model"]["settings"][0]["cam_T_part"][0][3] = 30.0
    return d


def _foreign_format(d):
    d["model"]["format"] = "viper-plan/0"
    return _redigest(d)


def _bad_camera_pose(d):
    d["model"]["settings"][0]["cam_T_part"] = [[1, 0, 0], [0, 1, 0]]
    return _redigest(d)


def _no_image_distance(d):
    del d["model"]["settings"][0]["image_distance_mm"]
    return _redigest(d)


def _misspelt_key(d):
    d["settings"][0]["focus_count"] = d["settings"][0].pop("focus_counts")
    return _redigest(d)


def _threshold_out_of_range(d):
    d["entities"]["slot"]["threshold"] = 0.4
    return _redigest(d)


def _not_rigid(d):
    d["settings"][0]["base_T_tcp"][0][0] = 2.0
    return _redigest(d)


def _unknown_entity(d):
    d["settings"][0]["entities"]["nope"] = dict(d["settings"][0]["entities"]["slot"])
    return _redigest(d)


# (edit, dotted field, words of the reason): the first four the planner's loader refused (it
# read the rest with KeyErrors or not at all), the others the sequencer's loader refused.
BAD = [
    (_edited, "plan_digest", "does not match the plan's content"),
    (_foreign_format, "model.format", "expected 'viper-plan/1'"),
    (_bad_camera_pose, "model.settings[0].cam_T_part", "expected a 4x4 matrix"),
    (_no_image_distance, "model.settings[0].image_distance_mm", "missing"),
    (_misspelt_key, "settings[0].focus_count", "did you mean 'focus_counts'"),
    (_threshold_out_of_range, "entities.slot.threshold", "below the limit > 0.5"),
    (_not_rigid, "settings[0].base_T_tcp", "not a proper rotation"),
    (_unknown_entity, "settings[0].entities.nope", "not in the plan's entities"),
]


@pytest.mark.parametrize("edit, field, words", BAD, ids=[b[0].__name__.strip("_") for b in BAD])
@pytest.mark.parametrize("motion", [True, False], ids=["run", "measure"])
def test_the_one_loader_refuses_what_both_old_loaders_refused(tmp_path, edit, field, words, motion):
    p = tmp_path / "plan.yaml"
    p.write_text(yaml.safe_dump(edit(_doc())))
    with pytest.raises(ConfigError) as ei:
        Plan.load(p, motion=motion)
    assert (ei.value.file, ei.value.field) == (str(p), field) and words in ei.value.reason, ei.value


def test_a_plan_without_a_cell_reads_for_measure_not_for_motion(tmp_path):
    p = tmp_path / "plan.yaml"
    planned(cell=False).dump(p)
    m = Plan.load(p, motion=False)
    assert m.settings[0].base_T_tcp is None and m.settings[0].focus_counts is None
    assert m.settings[0].cam_T_part is not None and m.stated_digest
    with pytest.raises(ConfigError) as ei:
        Plan.load(p)
    assert (ei.value.field, ei.value.reason) == ("settings[0].focus_counts", "missing")
    d = yaml.safe_load(p.read_text())
    d["settings"][0]["focus_counts"] = 800
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(_redigest(d), str(p))
    assert ei.value.field == "settings[0].base_T_tcp" and "give exactly one of base_T_tcp" in ei.value.reason


def test_a_hand_written_plan_needs_no_planner_record():
    d = copy.deepcopy(_doc())
    d["model"] = {}
    plan = Plan.from_dict(_redigest(d), "p.yaml")
    assert plan.settings[0].cam_T_part is None and plan.settings[0].focus_counts == 812


# ----------------------------------------------------------------- one Plan class (issue 15 item 3)

def test_one_plan_class_under_every_import_path():
    """The plan the planner's builder gives and the plan viper run / check / study / measure read
    are one class, with one set of records, whichever module a caller imports them from."""
    from controller import plan_model as cpm
    from planner import plan_model as ppm, plan_reader, plan_records as rec
    assert cpm.Plan is ppm.Plan is pp.Plan
    for name in ("Setting", "SettingEntity", "ErrorModel", "EntitySpec"):
        assert getattr(cpm, name) is getattr(rec, name), name
    assert cpm.EntitySpec is pp.EntityRequirement is rec.EntityRequirement
    assert cpm.PlanErrors is plan_reader.PlanErrors and cpm.check_plan_for_recipe is ppm.check_plan_for_recipe
    assert pp.content_digest is rec.content_digest and pp.PLAN_FORMAT == rec.PLAN_FORMAT == "viper-plan/1"
    assert not issubclass(pp.PlanBuilder, ppm.Plan) and not hasattr(pp.PlanBuilder, "load")


def test_the_builder_gives_the_plan_in_memory_without_yaml(tmp_path, monkeypatch):
    """PlanBuilder.plan: the same Plan as its file read back, with no YAML written or read."""
    builder = planned()
    builder.dump(tmp_path / "p.yaml")
    from_file = Plan.load(tmp_path / "p.yaml")

    def no_yaml(*a, **k):
        raise AssertionError("the builder's plan went through YAML")

    import common.yamlio
    import planner.plan_model
    for mod, name in ((yaml, "safe_load"), (yaml, "safe_dump"), (yaml, "load"), (yaml, "dump"),
                      (common.yamlio, "load_config_file"), (planner.plan_model, "load_config_file")):
        monkeypatch.setattr(mod, name, no_yaml)
    mem = builder.plan(source="plan.yaml")
    assert isinstance(mem, Plan) and mem.stated_digest
    assert mem.plan_digest == from_file.plan_digest == builder.to_dict()["plan_digest"]
    assert mem.to_dict() == from_file.to_dict() == Plan.from_planned(builder).to_dict()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.yaml"]


def test_the_builder_refuses_what_its_file_would_be_refused_for():
    """An incomplete plan (an entity no setting measures) and a plan made without a cell are no
    plan to run: PlanBuilder.plan refuses them with the loader's file, field and reason."""
    incomplete = planned()
    incomplete.entities.append(pp.EntityRequirement("depth", 12.0, 0.02, 0.95))
    with pytest.raises(ConfigError) as e:
        incomplete.plan(source="mem.yaml")
    assert (e.value.file, e.value.field) == ("mem.yaml", "entities.depth")
    assert "no setting of the plan measures this entity" in e.value.reason
    with pytest.raises(ConfigError) as e:
        planned(cell=False).plan()
    assert e.value.file == "<planned>" and e.value.field.startswith("settings[0].")


def test_the_plan_decides_with_the_shared_distributions():
    """A setting entity's error distribution and split are the planner's distribution types,
    which controller.decision re-exports under its old names and decides with."""
    from controller import decision as dc
    from planner.error_model import distributions as dist
    for name in ("Gaussian", "QuantileTable", "CdfDistribution", "ErrorSplit", "ErrorDistribution",
                 "split_from_fields", "quantile", "IN_PLACE", "MOVE_AWAY", "NEXT_SETTING", "MIN_GAIN"):
        assert getattr(dc, name) is getattr(dist, name), name
    se = planned().plan().settings[0].entities["slot"]
    assert isinstance(se.error.distribution, dist.Gaussian)
    assert se.error.distribution == dist.Gaussian(0.0004 * 1.5, 0.002 * 1.5)
    assert isinstance(se.decision_split, dist.ErrorSplit) and se.decision_split.source == "all-shared fallback"
    assert dc.decide(25.0, 25.0, 0.01, 0.95, se.decision_error.distribution).verdict == dc.ACCEPT
    assert dc.decide(25.02, 25.0, 0.01, 0.95, se.decision_error.distribution).verdict == dc.REJECT
