"""Planning computes each entity's predicted rates once (planner/coverage.py plan_recipe):
with the shared-corner correction, capability_of leaves the rates for correct_plan, which
computes them from the corrected split, and from the unchanged one for an entity without
a correction. The record must be the one computing them twice gave: same values, same
keys in the same order (the plan file is written in insertion order)."""
from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _corrected(plan, recipe, cal, rates, monkeypatch, calls):
    import planner.corner_plan as corner_plan
    import planner.risk as risk
    from planner.capability_record import capability_of

    real = risk.entity_risks

    def counted(*a, **k):
        calls.append(a)
        return real(*a, **k)

    monkeypatch.setattr(risk, "entity_risks", counted)            # capability_of imports it at call time
    monkeypatch.setattr(corner_plan, "entity_risks", counted)
    cap = capability_of(plan.settings, recipe, cal, rates=rates)
    doc = SimpleNamespace(settings=plan.settings, model={"capability": cap})
    corner_plan.correct_plan(doc, recipe, cover=False)
    monkeypatch.undo()
    return cap


@pytest.fixture(scope="module")
def planned():
    from controller.cli.plan import planning_cell
    from controller.recipe import load_recipe
    from planner.coverage import plan_recipe

    recipe = load_recipe(ROOT / "config" / "recipes" / "shiny_part.yaml")
    cell, tables, cal = planning_cell(str(ROOT / "config" / "cells" / "sim.yaml"))
    plan = plan_recipe(recipe, cell=cell, lens_tables=tables, camera_calibration=cal, corner_correction=True)
    assert plan.complete
    return plan, recipe, cal


def test_rates_once_give_the_record_of_rates_twice(planned, monkeypatch):
    plan, recipe, cal = planned
    twice: list = []
    once: list = []
    a = _corrected(plan, recipe, cal, True, monkeypatch, twice)
    b = _corrected(plan, recipe, cal, False, monkeypatch, once)
    n = len(a["entities"])
    corrected = sum("corner_correction" in r for r in a["entities"].values())
    assert corrected >= 1 and len(once) == n and len(twice) == n + corrected
    assert json.dumps(b, default=float) == json.dumps(a, default=float)      # values and key order
    assert json.dumps(plan.model["capability"], default=float) == json.dumps(a, default=float)
    assert all(r["false_reject_rate"] is not None for r in b["entities"].values())
    assert b["false_reject_rate"] == pytest.approx(a["false_reject_rate"], abs=0)


def test_rates_left_out_are_none_in_place_and_no_part_rates(planned):
    from planner.capability_record import capability_of

    plan, recipe, cal = planned
    full = capability_of(plan.settings, recipe, cal)
    left = capability_of(plan.settings, recipe, cal, rates=False)
    assert "false_reject_rate" in full and "false_reject_rate" not in left
    for name, rec in left["entities"].items():
        assert list(rec) == list(full["entities"][name])
        assert rec["false_reject_rate"] is None and rec["p_accept"] is None
