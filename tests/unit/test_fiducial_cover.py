"""The image-referenced cover (planner/fiducial_assess.py pose_cost, pose_floor, cover_record): on a
cell with fiducials the cover's stage 3 takes the least PnP terms (in tolerance units) down to a
worst-P floor, and the plan records what it chose against what the recipe's cost would have."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.recipe import load_recipe
from planner.fiducial_assess import cover_record, pose_cost, pose_floor
from planner.set_cover import minimum_cover

ROOT = Path(__file__).resolve().parents[2]
RECIPE = load_recipe(ROOT / "config/recipes/stepped_block.yaml")


def _recipe_of(entities):
    """The recipe's fields the cover's functions read, for a few of its entities."""
    return type("Recipe", (), {"entities": entities, "requirements": RECIPE.requirements})()


def test_pose_cost_is_the_pnp_variance_in_tolerances():
    pnp = np.array([[0.004, np.inf, 0.0], [0.04, 0.01, 1e9]])
    c = pose_cost(pnp, _recipe_of(RECIPE.entities[:3]))
    tol = np.array([e.tolerance_mm for e in RECIPE.entities])[:3]
    assert c[0, 0] == pytest.approx((0.004 / tol[0]) ** 2) and c[1, 1] == pytest.approx((0.01 / tol[1]) ** 2)
    assert c[0, 2] == 0.0
    worst = (0.04 / tol[0]) ** 2
    assert c[0, 1] == pytest.approx(10 * worst) and c[1, 2] == pytest.approx(10 * worst)   # none, or absurd


def test_the_cover_takes_the_smaller_pnp_terms_down_to_the_floor():
    """Two entities (e4, e5) and five candidates: A both at the best P with PnP terms of 19 and 11
    um, B and C one each, D both with 2 um terms but at P 0.96 (under the floor, 0.97), E both
    with 4-5 um terms at P 0.975-0.98. One setting is the fewest. The recipe's cost (-P) takes A;
    the pose cost with the floor takes E, not D. The record states both, and the floor, which
    the choice keeps."""
    thr = RECIPE.requirements.probability_threshold
    floor = pose_floor(RECIPE)
    assert floor(0.99) == pytest.approx(thr + 0.5 * (0.99 - thr))
    C = np.array([[1, 1], [1, 0], [0, 1], [1, 1], [1, 1]], bool)
    P = np.array([[0.99, 0.995], [0.98, 0], [0, 0.98], [0.96, 0.96], [0.975, 0.98]])
    pnp = np.array([[0.019, 0.011], [0.003, 0], [0, 0.004], [0.002, 0.002], [0.004, 0.005]])
    two = _recipe_of(RECIPE.entities[3:5])
    cost = pose_cost(pnp, two)
    classic = minimum_cover(C, P, -P)
    got = minimum_cover(C, P, cost, floor=floor)
    assert list(classic.chosen) == [0]
    assert list(got.chosen) == [4] and got.worst_probability >= floor(0.99) - 1e-12      # D (0.96) under the floor
    r = cover_record(got, classic, pnp, P, two)
    assert r["chosen"]["fiducial_pose_mm"] == {"e4": 0.004, "e5": 0.005}
    assert r["recipe_objective"]["fiducial_pose_mm"] == {"e4": 0.019, "e5": 0.011}
    assert r["chosen"]["worst_probability_assessed"] == pytest.approx(0.975)
    assert r["recipe_objective"]["worst_probability_assessed"] == pytest.approx(0.99)
    assert r["floor"] == pytest.approx(floor(0.99)) and r["chosen"]["worst_probability_assessed"] >= r["floor"]
    assert r["chosen"]["fiducial_pose_rms_mm"] < r["recipe_objective"]["fiducial_pose_rms_mm"]


def test_the_committed_fiducial_plan_records_its_cover():
    """config/plans/sim_fiducial/stepped_block.yaml: the record is there, its chosen PnP terms are
    the ones the plan's budget carries (to 10 %: the budget's at the setting's lens commands) and
    smaller than the recipe's cost would have taken, its worst P at or above the floor."""
    import yaml
    plan = yaml.safe_load((ROOT / "config/plans/sim_fiducial/stepped_block.yaml").read_text())
    rec = plan["model"]["fiducial_cover"]
    budget = {e: x["budget"]["fiducial_pose"] for e, x in plan["model"]["capability"]["entities"].items()}
    assert set(rec["chosen"]["fiducial_pose_mm"]) == set(budget)
    for e, sd in rec["chosen"]["fiducial_pose_mm"].items():
        assert sd == pytest.approx(budget[e], rel=0.1), e
    assert rec["chosen"]["fiducial_pose_rms_mm"] < 0.6 * rec["recipe_objective"]["fiducial_pose_rms_mm"]
    assert rec["chosen"]["worst_probability_assessed"] >= rec["floor"] > RECIPE.requirements.probability_threshold
