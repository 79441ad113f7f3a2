"""A missed time window makes no unchecked move (controller/sequencer/inspection.py
_past_skipped; docs/motion.md "What the sequencer guarantees"): the setting whose window is over
is not moved to, so the arm would go from the setting before it to the one after, a move the
plan never checked. On a cell with a collision model that move is checked (MoveCheck, the
re-measure moves' check); refused, the arm goes along the plan's tour through the skipped
setting's pose, no capture. FAKE devices and clock (tests/unit/test_cycle_fakes.py,
test_cycle_schedule.py)."""
from __future__ import annotations

import logging

import numpy as np

from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.engine import RunEngine
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict
from test_cycle_schedule import FakeClock
from test_remeasure_moves import TableCheck


def _plan(windows):
    """Three settings (width at 0, height at 1, depth at 2) with windows."""
    ents = {"width": dict(nominal_mm=25.0, tolerance_mm=0.01, threshold=0.95, mean_mm=0.0005, sd_mm=0.002),
            "height": dict(nominal_mm=12.0, tolerance_mm=0.02, threshold=0.9, mean_mm=0.0, sd_mm=0.003),
            "depth": dict(nominal_mm=5.0, tolerance_mm=0.02, threshold=0.9, mean_mm=0.0, sd_mm=0.003)}
    d = make_plan_dict(ents, n_settings=3)
    for s, w in zip(d["settings"], windows):
        if w is not None:
            s["window_s"] = list(w)
    return Plan.from_dict(d)


def _run(tmp_path, rng, windows, moves, slow_move=1, n_parts=1):
    """One run; move number ``slow_move`` takes 2 s (so a window ending at 1 s is over)."""
    plan = _plan(windows)
    cell = FakeCell(make_parts(n_parts, lambda k: {"width": 25.0, "height": 12.0, "depth": 5.0}), rng)
    clock = FakeClock()
    eng = RunEngine(cell, measure=FakeMeasure(cell, rng), clock=clock.now, sleep=clock.sleep, poll_s=0.005)
    targets, caps = [], []

    def hook(n, T):
        targets.append(np.array(T, float))
        if n == slow_move:
            clock.t += 2.0
    cell.robot.move_hook = hook
    cell.camera.hook = lambda n: caps.append(len(targets))
    cfg = CycleConfig(part_timeout_s=0.5, ack_timeout_s=0.5, max_remeasure=2, moves=moves)
    store = ResultsStore(tmp_path / "results.db")
    try:
        s = run_parts(cell, plan, None, store, eng.measure, n_parts, config=cfg, engine=eng)
        rows = store.measurements()
    finally:
        store.close()
    assert s.ended_by == "done", s.reason
    return plan, s.outcomes, rows, targets, caps


def _visits(plan, targets):
    """The settings the robot was sent to, in order (every target is a setting's pose here)."""
    poses = {s.index: s.base_T_tcp for s in plan.settings}
    out = []
    for T in targets:
        hit = [i for i, P in poses.items() if np.allclose(T, P, atol=1e-9)]
        assert len(hit) == 1, T
        out.append(hit[0])
    return out


def test_a_refused_move_past_a_missed_window_goes_along_the_tour(tmp_path, rng, caplog):
    """Setting 1's window [0, 1] s is over when the slow first move ends: with 0 -> 2 refused the
    robot is sent 0, 1 (no capture there), 2, never 0 -> 2; with it allowed, 0 then 2, the check
    asked once; without a collision model, 0 then 2 unchecked (as before)."""
    caplog.set_level(logging.INFO, "viper.remeasure")
    windows = [None, (0.0, 1.0), None]
    check = TableCheck({(0, 2)})
    plan, (o,), rows, targets, caps = _run(tmp_path / "a", rng, windows, check)
    assert _visits(plan, targets) == [0, 1, 2]
    assert caps == [1, 3]                                   # captured at 0 and 2, not at 1
    assert o.code is RC.REJECT_SCHEDULE_MISSED and "window [0, 1]" in o.reason
    assert [r["decision"] for r in rows if r["entity"] == "height"] == ["failed"]   # recorded once
    assert (0, 2) in check.asked
    logged = [r.getMessage() for r in caplog.records if "past a missed window" in r.getMessage()]
    assert len(logged) == 1 and "0 -> 2 refused" in logged[0] and "through [1]" in logged[0]

    allowed = TableCheck(set())
    _, (o2,), _, targets2, caps2 = _run(tmp_path / "b", rng, windows, allowed)
    assert _visits(plan, targets2) == [0, 2] and caps2 == [1, 2] and allowed.asked == [(0, 2)]
    assert o2.code is RC.REJECT_SCHEDULE_MISSED

    _, _, _, targets3, _ = _run(tmp_path / "c", rng, windows, None)
    assert _visits(plan, targets3) == [0, 2]


def test_a_missed_first_window_at_the_part_start_goes_through_the_first_setting(tmp_path, rng):
    """Setting 0's window [0, 1] s is over before the part's first move (the station is 2 s late
    after the trigger). Where the arm is at a part's start is checked only to the first setting, so
    the arm goes there (no capture) and on to setting 1; no move from an unknown place is asked."""
    plan = _plan([(0.0, 1.0), None, None])
    cell = FakeCell(make_parts(1, lambda k: {"width": 25.0, "height": 12.0, "depth": 5.0}), rng)
    clock = FakeClock()
    eng = RunEngine(cell, measure=FakeMeasure(cell, rng), clock=clock.now, sleep=clock.sleep, poll_s=0.005)
    write = cell.plc.write

    def late(signal, value):             # the station's busy, after the trigger: 2 s pass
        if signal == "busy" and value:
            clock.t += 2.0
        return write(signal, value)
    cell.plc.write = late
    targets, caps = [], []
    cell.robot.move_hook = lambda n, T: targets.append(np.array(T, float))
    cell.camera.hook = lambda n: caps.append(len(targets))
    check = TableCheck(set())
    cfg = CycleConfig(part_timeout_s=0.5, ack_timeout_s=0.5, max_remeasure=2, moves=check)
    store = ResultsStore(tmp_path / "late.db")
    try:
        s = run_parts(cell, plan, None, store, eng.measure, 1, config=cfg, engine=eng)
    finally:
        store.close()
    assert s.outcomes[0].code is RC.REJECT_SCHEDULE_MISSED and "setting 0" in s.outcomes[0].reason
    assert _visits(plan, targets) == [0, 1, 2] and caps == [2, 3]   # through 0, no capture there
    assert all(a is not None for a, _ in check.asked)
