"""The sequencer never makes a re-measure move the cell's collision model refuses
(controller/sequencer/remeasure.py MoveCheck, docs/motion.md "Re-measure moves"): on FAKE
devices (tests/unit/test_cycle_fakes.py) with a table of refused moves, and the check itself
on the committed pocket plan against config/cells/sim_motion.yaml."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller import decision as dc
from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.remeasure import MoveCheck, away_pose
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts

ROOT = Path(__file__).resolve().parents[2]
# an error whose per-look part is mostly the arm's repeatability: moving away and back is the
# rule's choice, and capturing again in place still helps (less, and correlated)
SPLIT = dict(shared_sd_mm=0.0005, independent_sd_mm=0.0019, budget={"robot_repeatability": 0.0013})


class TableCheck(MoveCheck):
    """A MoveCheck whose verdicts are a table: every move allowed but ``refused``."""

    def __init__(self, refused):
        self.refused_pairs, self.asked = set(refused), []

    def allowed(self, plan, a, s, away_mm=None):
        self.asked.append((a, s))
        return (a, s) not in self.refused_pairs, "contact: camera / post (a fake verdict)"


def _scaled(f):
    return dict(shared_sd_mm=f * SPLIT["shared_sd_mm"], independent_sd_mm=f * SPLIT["independent_sd_mm"],
                budget={"robot_repeatability": f * SPLIT["budget"]["robot_repeatability"]})


def _plan():
    """Three settings: height at 0 (best) and 2, width at 1 only; both with SPLIT."""
    ents = {"height": dict(nominal_mm=12.0, tolerance_mm=0.02, threshold=0.9),
            "width": dict(nominal_mm=25.0, tolerance_mm=0.01, threshold=0.95)}
    where = {0: {"height": (0.0, 0.003, 0.99)}, 1: {"width": (0.0005, 0.002, 0.97)}, 2: {"height": (0.0, 0.003, 0.9)}}
    settings = []
    for i in range(3):
        pose = np.eye(4)
        pose[:3, 3] = [100.0 + 10 * i, -50.0, 400.0]
        e = {n: dict(mean_mm=m, sd_mm=sd, p_planned=p, **_scaled(sd / 0.002)) for n, (m, sd, p) in where[i].items()}
        settings.append(dict(index=i, base_T_tcp=pose.tolist(), focus_counts=1000 + 37 * i, aperture_step=8 + i,
                             entities=e))
    return Plan.from_dict(dict(recipe_digest="sha256:recipe-a", model={"name": "fake"}, entities=ents,
                               settings=settings))


def _run(tmp_path, rng, moves):
    plan = _plan()
    cell = FakeCell(make_parts(1, lambda k: {"width": 25.01, "height": 12.01}), rng)
    meas = FakeMeasure(cell, rng)
    seen = {"height": 0}

    def hook(e, s):
        if e == "width":                       # on the tolerance limit: undecided every look
            return EntityMeasurement(True, 0.0, 25.0105, {})
        seen["height"] += 1                    # undecided at both settings of the pass, then clear
        return EntityMeasurement(True, 0.0, 12.0205 if seen["height"] <= 2 else 12.0, {})
    meas.hook = hook
    targets = []
    cell.robot.move_hook = lambda n, T: targets.append(np.array(T, float))
    cfg = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2, moves=moves)
    store = ResultsStore(tmp_path / "results.db", image_policy="failures")
    try:
        (o,) = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=cfg).outcomes
        rows = store.measurements()
    finally:
        store.close()
    return plan, o, rows, targets, cfg


def _same(T, P):
    return np.allclose(T, P, atol=1e-9)


def test_refused_re_measure_moves_are_not_made(tmp_path, rng, caplog):
    """Away and back at setting 1 and the revisit 2 -> 0 refused: the robot never receives
    them; width is looked at again in place at 1 (decided with the in-place split: its looks
    share the arm's pose error), height's best setting 0 is skipped for its other setting 2;
    the part's record and the log say so once; the part ends on the last setting, the next
    part's move 1 -> 0 being refused. Without a check (no collision section) the same part
    makes both moves."""
    check = TableCheck({(1, 1), (2, 0), (1, 0)})
    plan, o, rows, targets, _ = _run(tmp_path / "a", rng, check)
    T = {s.index: s.base_T_tcp for s in plan.settings}
    away1 = away_pose(T[1], 20.0)
    assert not any(_same(X, away1) for X in targets)
    assert not any(_same(X, T[0]) for X in targets[3:])         # after the pass: never back to 0
    # the pass, 2 -> 1 once, and at the end on to 2 (the next part's 1 -> 0 is refused)
    assert len(targets) == 5 and _same(targets[3], T[1]) and _same(targets[4], T[2])
    w = [r for r in rows if r["entity"] == "width"]
    notes = [(r["quality"] or {}).get("remeasure") for r in w]
    assert [n and n["mode"] for n in notes] == [None, "move_away", "in_place"]   # revisit, then in place
    split = plan.settings[1].entities["width"].decision_split
    assert notes[2]["decision_sd_mm"] == pytest.approx(split.looks_sd(3, dc.IN_PLACE))
    assert split.looks_sd(3, dc.IN_PLACE) > split.looks_sd(3, dc.MOVE_AWAY) * 1.05   # the correlated split
    assert any("away and back at setting 1 refused" in m for m in notes[2]["moves_refused"])
    h = [r for r in rows if r["entity"] == "height"]
    assert [r["setting_index"] for r in h] == [0, 2, 2] and h[-1]["decision"] == "accept"
    assert o.verdict == "reject" and "re-measure moves refused" in o.reason and "setting 1" in o.reason
    logged = [r.getMessage() for r in caplog.records if r.getMessage().startswith("re-measure of")]
    assert len(logged) == 2 and any("revisit 2 -> 0 refused" in m for m in logged)
    assert (1, 1) in check.asked and (2, 0) in check.asked
    # no check: today's behaviour, both moves made
    _, _, _, free, _ = _run(tmp_path / "b", rng, None)
    assert any(_same(X, away1) for X in free)


def test_mode_without_away_keeps_the_rule_honest():
    """mode_without_away: move_away becomes in_place where staying helps by MIN_GAIN, else
    next_setting; other modes stay; correlated_rule_risks scored in place is worse than moving
    away (the figures the rule as run has)."""
    split = dc.split_from_fields(0.0005, 0.002, **SPLIT)
    assert split.remeasure_mode() == dc.MOVE_AWAY and dc.mode_without_away(split) == dc.IN_PLACE
    rep_only = dc.split_from_fields(0.0, 0.002, 0.0005, 0.0019, {"robot_repeatability": 0.0019})
    assert rep_only.remeasure_mode() == dc.MOVE_AWAY and dc.mode_without_away(rep_only) == dc.NEXT_SETTING
    stay = dc.ErrorSplit(0.0, 0.001, 0.0, 0.01)
    assert dc.mode_without_away(stay) == stay.remeasure_mode() == dc.IN_PLACE
    prior = dc.Gaussian(25.0, 0.006)
    a = dc.correlated_rule_risks(25.0, 0.01, 0.95, prior, split, 2, mode=dc.MOVE_AWAY)
    b = dc.correlated_rule_risks(25.0, 0.01, 0.95, prior, split, 2, mode=dc.mode_without_away(split))
    assert b.false_reject > a.false_reject


def test_pocket_plans_move_check_matches_remeasure_moves():
    """On the committed pocket plan and sim_motion.yaml, MoveCheck (as build_run_cell makes it,
    from the gate's model) gives remeasure_moves' verdicts: a contact (6 -> 1), the away and
    back at 0 (no IK on the line), a tour move (6 -> 0, allowed); a refused revisit goes along
    the tour, and so does the arm at the end of a part whose next first move is refused."""
    from controller.recipe import load_recipe
    from controller.run_setup import cell_collision_model
    from drivers.cell_config import load_cell_config
    from planner.collision.remeasure import remeasure_moves

    cfg = load_cell_config(str(ROOT / "config" / "cells" / "sim_motion.yaml"))
    recipe = load_recipe(str(ROOT / "config" / "recipes" / "pocket_block.yaml"))
    plan = Plan.load(str(ROOT / "config" / "plans" / "sim_motion" / "pocket_block.yaml"))
    model = cell_collision_model(cfg, recipe)
    assert cell_collision_model(cfg, recipe) is model                 # built once for gate and cycle
    check = MoveCheck(model, CycleConfig().remeasure_away_mm)
    pairs = [(6, 1), (0, 0), (6, 0)]
    joints = [np.asarray(plan.model["settings"][s.index]["joints_rad"], float) for s in plan.settings]
    ref = remeasure_moves(model, [s.base_T_tcp for s in plan.settings], joints,
                          [list(s.via_base_T_tcp) for s in plan.settings], pairs=pairs)
    got = [check.allowed(plan, a, s) for a, s in pairs]
    assert [g[0] for g in got] == [m.ok for m in ref] == [False, False, True]
    assert [g[1] for g in got] == [m.reason for m in ref]
    assert got[0][1].startswith("contact:") and "inverse kinematics" in got[1][1]
    assert check.refused(plan, 6, 0, dc.NEXT_SETTING) is None
    hops, why = check.path(plan, 6, 1, dc.NEXT_SETTING)             # refused directly: along the tour
    assert hops == [0] and "revisit 6 -> 1 refused" in why and check.refused(plan, 6, 1, dc.NEXT_SETTING) is None
    assert check.path(plan, 5, 6, dc.NEXT_SETTING) == ([], None)      # the tour's own move
    assert "away and back at setting 0" in check.refused(plan, 0, 0, dc.MOVE_AWAY)
    assert check.refused(plan, 0, 0, dc.IN_PLACE) is None              # in place: no move
    # the next part's first move from 3 (3 -> 0) has no IK on the line: on along the tour to 6
    hops, why = check.park(plan, 3)
    assert hops == [4, 5, 6] and "3 -> 0 refused" in why and check.park(plan, 6) == ([], None)
