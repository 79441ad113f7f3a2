"""Settings with a time window (``window_s``, from `viper plan --window`): the plan file
field, the cycle's wait for t0 through the engine (timed with an injected FAKE clock),
and a missed window rejecting the part with REJECT_SCHEDULE_MISSED."""
from __future__ import annotations

import json

import pytest
import yaml

from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.engine import RunEngine
from controller.sequencer.packml import Command, State
from controller.plan_model import Plan
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.errors import ConfigError
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

# busy_min_s tiny: on this fake clock an inspection takes no time, so the shortest busy
# (test_busy_min.py) would be a wait of its own in every part
CFG = CycleConfig(part_timeout_s=0.5, ack_timeout_s=0.5, max_remeasure=2, busy_min_s=1e-6)
POLL = 0.005


class FakeClock:
    """The engine's and the cycle's clock: time moves only when someone sleeps (or a
    device hook advances it to stand for a slow move)."""

    def __init__(self):
        self.t = 1000.0
        self.slept = 0.0
        self.on_sleep = None          # fn(clock) after every sleep

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt
        self.slept += dt
        if self.on_sleep:
            self.on_sleep(self)


def windowed_plan_dict(windows):
    """The fake plan (width at setting 0, height at setting 1) with window_s per setting."""
    d = make_plan_dict()
    for s, w in zip(d["settings"], windows):
        if w is not None:
            s["window_s"] = list(w)
    return d


@pytest.fixture
def store(tmp_path):
    s = ResultsStore(tmp_path / "results.db")
    yield s
    s.close()


def rig(rng, windows, n_parts=1):
    cell = FakeCell(make_parts(n_parts, lambda k: {"width": 25.0, "height": 12.0}), rng)
    clock = FakeClock()
    eng = RunEngine(cell, measure=FakeMeasure(cell, rng), clock=clock.now, sleep=clock.sleep, poll_s=POLL)
    # the cycle starts when the station reads the part id with the trigger (one consistent read)
    trig, caps = [], []
    read_many = cell.plc.read_many

    def plc_read_many(signals):
        if "part_id" in signals and cell.plc.sig["busy"] == 0 and cell.plc.sig["result_valid"] == 0:
            trig.append(clock.t)
        return read_many(signals)
    cell.plc.read_many = plc_read_many
    cell.camera.hook = lambda n: caps.append(clock.t)
    return cell, eng, clock, trig, caps, Plan.from_dict(windowed_plan_dict(windows))


# ----------------------------------------------------------------- plan file

def test_window_round_trips_in_yaml_and_json(tmp_path):
    p = Plan.from_dict(windowed_plan_dict([(0.5, 4.0), (4.0, 9.5)]))
    assert [s.window_s for s in p.settings] == [(0.5, 4.0), (4.0, 9.5)]
    assert p.to_dict()["settings"][1]["window_s"] == [4.0, 9.5]
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(p.to_dict()))
    (tmp_path / "p.json").write_text(json.dumps(p.to_dict()))
    for f in ("p.yaml", "p.json"):
        q = Plan.load(tmp_path / f)
        assert q.to_dict() == p.to_dict() and q.plan_digest == p.plan_digest
        assert [s.window_s for s in q.settings] == [(0.5, 4.0), (4.0, 9.5)]
    # no window: the setting has none, and the file (and digest) of an unscheduled plan is unchanged
    u = Plan.from_dict(make_plan_dict())
    assert all(s.window_s is None for s in u.settings)
    assert all("window_s" not in s for s in u.to_dict()["settings"])
    assert u.plan_digest != p.plan_digest


@pytest.mark.parametrize("value,field,reason", [
    ("0,5", "settings[0].window_s", "expected [t0, t1]"),
    ([1.0], "settings[0].window_s", "expected [t0, t1]"),
    ([0, 1, 2], "settings[0].window_s", "expected [t0, t1]"),
    (["a", 2], "settings[0].window_s[0]", "expected a number"),
    ([0, True], "settings[0].window_s[1]", "expected a number"),
    ([-1.0, 2.0], "settings[0].window_s[0]", "below the limit >= 0"),
    ([3.0, 3.0], "settings[0].window_s", "must end after it starts"),
    ([5.0, 2.0], "settings[0].window_s", "must end after it starts"),
    ([0.0, float("inf")], "settings[0].window_s[1]", "finite"),
    ([4000.0, 4010.0], "settings[0].window_s[0]", "above the limit"),     # longer than the engine waits
])
def test_bad_window_is_a_config_error_naming_the_field(value, field, reason):
    d = make_plan_dict()
    d["settings"][0]["window_s"] = value
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(d, source="plan.yaml")
    e = ei.value
    assert (e.file, e.field) == ("plan.yaml", field) and reason in e.reason, (e.field, e.reason)


def test_windowed_settings_out_of_time_order_are_refused():
    d = windowed_plan_dict([(5.0, 10.0), (0.0, 5.0)])
    with pytest.raises(ConfigError) as ei:
        Plan.from_dict(d, source="plan.yaml")
    assert ei.value.field == "settings[1].window_s" and "sorted by t0" in ei.value.reason


# ----------------------------------------------------------------- the cycle

def test_cycle_waits_through_the_engine_until_t0(rng, store):
    cell, eng, clock, trig, caps, plan = rig(rng, [(2.0, 3.0), None])
    s = run_parts(cell, plan, None, store, eng.measure, 1, config=CFG, engine=eng)
    assert s.ended_by == "done", s.reason
    o = s.outcomes[0]
    assert o.verdict == "pass" and o.code is RC.OK and o.settings_run == 2
    t_cap = [c - trig[0] for c in caps]
    # the windowed capture starts at t0 (within one poll period of the engine), not before
    assert 2.0 <= t_cap[0] < 2.0 + 2 * POLL, t_cap
    assert t_cap[1] >= t_cap[0]                          # the unwindowed setting after it
    assert 2.0 <= clock.slept < 2.0 + 0.2                # the engine's sleep did the waiting
    assert 2.0 <= o.cycle_time_s < 2.2                   # the cycle time is on the same clock
    # the wait is the engine's delay: it did not poll the PLC meanwhile (one read of
    # part_present with the trigger, two more around the verdict, none during the 2 s wait)
    polls = [c for c in cell.plc.calls
             if c == ("read", "part_present") or (c[0] == "read_many" and "part_present" in c[1])]
    assert polls
    assert len(polls) < int(2.0 / POLL) // 10, len(polls)


def test_no_wait_when_the_window_is_already_open(rng, store):
    cell, eng, clock, trig, caps, plan = rig(rng, [(0.0, 5.0), None])
    s = run_parts(cell, plan, None, store, eng.measure, 1, config=CFG, engine=eng)
    assert s.outcomes[0].verdict == "pass"
    assert caps[0] - trig[0] < POLL and clock.slept < 0.1


def test_operator_stop_interrupts_the_wait(rng, store):
    cell, eng, clock, trig, caps, plan = rig(rng, [(30.0, 40.0), None])

    def stop_after_a_second(c):
        if trig and c.t - trig[0] > 1.0:
            eng.request(Command.STOP)
            c.on_sleep = None
    clock.on_sleep = stop_after_a_second
    s = run_parts(cell, plan, None, store, eng.measure, 1, config=CFG, engine=eng)
    assert s.ended_by == "stopped" and s.state is State.STOPPED
    assert s.outcomes[0].code is RC.STOPPED_OPERATOR and caps == []
    assert clock.t - trig[0] < 1.1                       # not the 30 s of the window


def records(store, entity):
    return [m for m in store.measurements() if m["entity"] == entity]


def test_a_slow_move_misses_the_window_rejects_the_part_and_records_it_once(rng, store):
    cell, eng, clock, trig, caps, plan = rig(rng, [(0.0, 1.0), None], n_parts=2)

    def slow_first_move(n, target):
        if n == 1:                                       # part 1's move to the windowed setting
            clock.t += 1.5
    cell.robot.move_hook = slow_first_move
    s = run_parts(cell, plan, None, store, eng.measure, 2, config=CFG, engine=eng)
    assert s.ended_by == "done", s.reason
    o1, o2 = s.outcomes
    assert o1.verdict == "reject" and o1.code is RC.REJECT_SCHEDULE_MISSED
    assert "width" in o1.reason and "window [0, 1]" in o1.reason
    assert o1.entities["width"].decision == "reject" and o1.entities["height"].decision == "accept"
    assert o1.settings_run == 1 and len(caps) == 1 + 2    # no capture at the missed setting
    assert o2.verdict == "pass"                           # the next part is on time again
    assert not RC.REJECT_SCHEDULE_MISSED.is_fault and s.state is State.COMPLETE
    row1 = store.parts()[0]
    assert row1["result_code"] == int(RC.REJECT_SCHEDULE_MISSED) and row1["verdict"] == "reject"
    assert cell.plc.told[0]["result_code"] == int(RC.REJECT_SCHEDULE_MISSED) and cell.plc.told[0]["fail"] == 1
    miss = [m for m in records(store, "width") if m["part_row"] == row1["id"]]
    assert len(miss) == 1                                 # once, although max_remeasure = 2
    assert miss[0]["decision"] == "failed" and miss[0]["reason"].startswith("REJECT_SCHEDULE_MISSED")


def test_a_window_already_past_is_not_even_moved_to(rng, store):
    # setting 0 (unwindowed) takes 3 s; setting 1's window [0, 2] is over before its move
    d = make_plan_dict()
    d["settings"][1]["window_s"] = [0.0, 2.0]
    cell, eng, clock, trig, caps, _ = rig(rng, [None, None])
    plan = Plan.from_dict(d)
    cell.robot.move_hook = lambda n, target: setattr(clock, "t", clock.t + 3.0)
    s = run_parts(cell, plan, None, store, eng.measure, 1, config=CFG, engine=eng)
    o = s.outcomes[0]
    assert o.code is RC.REJECT_SCHEDULE_MISSED and "already past" in o.reason and "height" in o.reason
    assert cell.robot.n_moves == 1 and len(caps) == 1


def test_remeasure_uses_only_open_windows(rng, store):
    # height is undecided at its windowed setting; by the re-measure the window has closed
    cell, eng, clock, trig, caps, plan = rig(rng, [None, (0.0, 0.5)])
    from controller.measure.records import EntityMeasurement
    eng.measure.hook = lambda name, s: (EntityMeasurement(True, 0.0, 12.0 + 0.02, {})
                                        if name == "height" else None)   # on the limit: undecided
    moves = []

    def move_hook(n, target):
        moves.append(n)
        if n == 2:
            clock.t += 0.4                               # capture at 0.4 s: inside the window
    cell.robot.move_hook = move_hook
    cell.camera.hook = lambda n: (caps.append(clock.t), setattr(clock, "t", clock.t + 0.2 * (n >= 2)))[0]
    s = run_parts(cell, plan, None, store, eng.measure, 1, config=CFG, engine=eng)
    o = s.outcomes[0]
    assert o.code is RC.REJECT_UNDECIDED and o.entities["height"].attempts == 1
    assert len(moves) == 2                               # no re-measure move to the closed window


def test_unwindowed_plan_takes_no_wait(rng, store):
    cell, eng, clock, trig, caps, plan = rig(rng, [None, None], n_parts=3)
    s = run_parts(cell, plan, None, store, eng.measure, 3, config=CFG, engine=eng)
    assert [o.verdict for o in s.outcomes] == ["pass"] * 3
    assert clock.slept < 0.05                            # only the PLC handshake's polls
