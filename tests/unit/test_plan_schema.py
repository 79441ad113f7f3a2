"""The plan file's schema (planner/plan_schema.py): every problem of every section in one pass,
in the plan reader's words, a misspelt key with its did-you-mean first."""
from __future__ import annotations

import copy

import pytest

from controller.plan_model import Plan, PlanErrors
from planner.plan_records import PLANNER_ENTITY_FIELDS
from planner.plan_schema import SettingEntityDoc
from test_cycle_fakes import make_plan_dict
from test_plan_certification import certified_dict
from test_plan_model_loader import _doc


def test_every_problem_of_every_section_in_one_pass():
    d = copy.deepcopy(_doc())
    d["tcp_T_cm"] = d.pop("tcp_T_cam")
    d["entities"]["slot"]["threshold"] = 0.4
    d["entities"]["rim"]["tolerance_mm"] = "0.05"
    d["settings"][0]["focus_counts"] = 12.5
    d["settings"][0]["entities"]["rim"]["sd_mm"] = -1
    d["model"]["settings"][0]["cam_T_part"] = [[1, 0], [0, 1]]
    with pytest.raises(PlanErrors) as ei:
        Plan.from_dict(d, "p.yaml")
    got = [(e.file, e.field, e.reason) for e in ei.value.errors]
    assert got[0][:2] == ("p.yaml", "tcp_T_cm")                              # the misspelt key first
    assert got[0][2].startswith("unknown key (did you mean 'tcp_T_cam'?) (allowed: ")
    assert set(got[1:]) == {
        ("p.yaml", "model.settings[0].cam_T_part", "expected a 4x4 matrix, got shape (2, 2)"),
        ("p.yaml", "entities.slot.threshold", "0.4 below the limit > 0.5"),
        ("p.yaml", "entities.rim.tolerance_mm", "expected a number, got str '0.05'"),
        ("p.yaml", "settings[0].focus_counts", "expected an integer, got float 12.5"),
        ("p.yaml", "settings[0].entities.rim.sd_mm", "-1 below the limit >= 0")}, got
    assert (ei.value.field, ei.value.reason) == (got[0][1], got[0][2])          # reads as the first


def test_the_rules_between_sections_in_one_pass():
    d = make_plan_dict()
    d["settings"][1]["index"] = d["settings"][0]["index"]
    d["settings"][0]["entities"]["ghost"] = copy.deepcopy(d["settings"][0]["entities"]["width"])
    d["settings"][0]["window_s"] = [5.0, 6.0]
    d["settings"][1]["window_s"] = [1.0, 2.0]
    with pytest.raises(PlanErrors) as ei:
        Plan.from_dict(d, "p.yaml")
    got = {e.field: e.reason for e in ei.value.errors}
    assert got["settings[1].index"] == "index 0 used twice"
    assert got["settings[0].entities.ghost"].startswith("entity 'ghost' is not in the plan's entities")
    assert got["settings[1].window_s"].startswith("opens at 1 s, before settings[0] (opens at 5 s)")
    assert len(got) == 3, got


def test_certification_problems_in_one_pass():
    d = certified_dict()
    d["certification"]["kind"] = "virtul"
    d["certification"]["n"] = 1
    d["certification"]["settings"][0]["entities"]["width"]["move_sd_mm"] = 1.0
    with pytest.raises(PlanErrors) as ei:
        Plan.from_dict(d, "p.yaml")
    got = [(e.field, e.reason.partition(" shared_sd_mm")[0]) for e in ei.value.errors]
    assert got == [("certification.kind", "expected virtual or type1, got 'virtul'"),
                   ("certification.n", "1 below the limit >= 2"),
                   ("certification.settings[0].entities.width.move_sd_mm", "1.0 exceeds")], got


def test_a_key_with_no_value_is_not_a_default():
    for path in (("tcp_T_cam",), ("settings", 0, "aperture_step"), ("settings", 0, "base_T_tcp")):
        d = make_plan_dict()
        d.setdefault("tcp_T_cam", [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = None
        with pytest.raises(Exception) as ei:
            Plan.from_dict(d, "p.yaml")
        assert ei.value.reason == "missing (the key has no value)", (path, ei.value)


def test_the_planners_entity_fields_are_the_schemas():
    """PLANNER_ENTITY_FIELDS (kept as written, planner/plan_records.py) are the fields the schema
    accepts beside the error model: one list."""
    own = {"mean_mm", "sd_mm", "p_planned", "quantiles"}
    assert set(SettingEntityDoc.model_fields) - own == PLANNER_ENTITY_FIELDS
