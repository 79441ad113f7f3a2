"""The PLC heartbeat (controller/sequencer/heartbeat.py) and its cell-config key (plc.heartbeat_period_s):
toggling at the period, pausing while the link is down, surviving failed writes, stopping
cleanly; and over the in-process simulated PLC while a production run shares the driver."""
from __future__ import annotations

import copy
import os
import threading
import time

import numpy as np
import pytest
import yaml

from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.heartbeat import Heartbeat
from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from drivers.cell_config import DEFAULT_HEARTBEAT_PERIOD_S, parse_cell_config
from drivers.errors import ConfigError, DeviceConnectionError
from drivers.factory import build_cell

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def sim_raw() -> dict:
    with open(os.path.join(ROOT, "config", "cells", "sim.yaml")) as fh:
        return yaml.safe_load(fh)


class RecordingPlc:
    """A fake PLC recording every write with its time; ``fail_next`` writes raise."""

    def __init__(self):
        self.connected = True
        self.log: list[tuple[float, str, bool]] = []
        self.fail_next = 0
        self.lock = threading.Lock()

    def spec(self, signal):
        if signal not in ("heartbeat", "busy"):
            raise KeyError(f"unknown PLC signal {signal!r}")

    def write(self, signal, value):
        with self.lock:
            if self.fail_next:
                self.fail_next -= 1
                raise DeviceConnectionError("link down", device="plc")
            self.log.append((time.monotonic(), signal, bool(value)))

    def values(self):
        with self.lock:
            return [v for _, _, v in self.log]


def wait_until(pred, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError("condition not reached in time")
        time.sleep(0.005)


def test_toggles_at_the_period_then_stops_at_rest():
    plc = RecordingPlc()
    hb = Heartbeat(plc, 0.02)
    hb.start()
    time.sleep(0.5)
    hb.stop()
    assert not hb.running and not any(t.name == "heartbeat" for t in threading.enumerate())
    vals = plc.values()
    # 0.5 s / 0.02 s = 25 toggles (+1 at start, +1 rest write); the schedule never bursts
    assert 10 <= len(vals) <= 28, len(vals)
    assert vals[0] is True
    assert all(a != b for a, b in zip(vals, vals[1:]))            # strictly alternating
    assert vals[-1] is False and hb.value is False                 # left at rest
    gaps = np.diff([t for t, _, _ in plc.log[:-1]])
    assert np.median(gaps) == pytest.approx(0.02, abs=0.01)
    n = len(vals)
    time.sleep(0.1)
    assert len(plc.values()) == n                                  # nothing after stop
    hb.stop()                                                       # idempotent


def test_pauses_while_the_link_is_down_and_resumes():
    plc = RecordingPlc()
    plc.connected = False
    with Heartbeat(plc, 0.01) as hb:
        wait_until(lambda: hb.skipped >= 5)
        assert plc.values() == []
        plc.connected = True
        wait_until(lambda: len(plc.values()) >= 5)
    assert hb.failures == 0


def test_a_failed_write_is_counted_and_retried_with_the_same_value():
    plc = RecordingPlc()
    plc.fail_next = 3
    with Heartbeat(plc, 0.01) as hb:
        wait_until(lambda: len(plc.values()) >= 3)
        assert hb.running
        assert hb.failures == 3 and hb.last_error is None            # cleared once a write succeeded
    vals = plc.values()
    assert vals[0] is True and all(a != b for a, b in zip(vals, vals[1:]))


def test_stop_with_the_link_down_does_not_raise():
    plc = RecordingPlc()
    hb = Heartbeat(plc, 0.01).start()
    wait_until(lambda: plc.values()[-1:] == [True])
    plc.fail_next = 100
    wait_until(lambda: hb.failures >= 1)
    hb.stop()
    assert not hb.running and isinstance(hb.last_error, DeviceConnectionError)


def test_a_failed_write_reaches_the_operator_once_per_streak(caplog):
    """A failing link is said at once (log WARNING and on_error, e.g. viper run's stderr, the
    HMI's alarm), once per failure streak, not at every period; the counters stay right."""
    plc = RecordingPlc()
    said = []
    with Heartbeat(plc, 0.01, on_error=said.append) as hb:
        wait_until(lambda: len(plc.values()) >= 2)
        plc.fail_next = 5
        wait_until(lambda: hb.failures >= 5 and len(plc.values()) >= 4)
        assert hb.status()["last_error"] is None and hb.status()["failures"] == 5
        plc.fail_next = 3
        wait_until(lambda: hb.failures >= 8 and len(plc.values()) >= 6)
    assert len(said) == 2 and hb.reported == 2                    # two streaks, two reports
    assert "write of 'heartbeat' failed: DeviceConnectionError" in said[0] and "link down" in said[0]
    assert "watchdog" in said[0]
    warned = [r.getMessage() for r in caplog.records if r.name == "viper.heartbeat" and r.levelname == "WARNING"]
    assert said[0] in warned and any("writing 'heartbeat' again" in w for w in warned)


def test_a_failed_rest_write_at_stop_is_said():
    plc = RecordingPlc()
    said = []
    hb = Heartbeat(plc, 0.01, on_error=said.append).start()
    wait_until(lambda: plc.values()[-1:] == [True])
    plc.fail_next = 1000
    wait_until(lambda: hb.failures >= 1)
    hb.stop()
    assert "rest write of 'heartbeat' (False) at stop failed" in said[-1]
    assert hb.status()["last_error"].startswith("DeviceConnectionError")


def test_a_link_that_drops_under_the_heartbeat_is_said_once_and_its_own_errors_never_kill_it():
    """The engine's call dropped the link (connected False): the pause is said once; a driver
    whose ``connected`` raises, and an on_error that raises, do not end the thread."""
    class Flaky(RecordingPlc):
        boom = 0

        @property
        def connected(self):
            if self.boom:
                self.boom -= 1
                raise RuntimeError("driver state unreadable")
            return self._up

        @connected.setter
        def connected(self, v):
            self._up = v

    def bad_display(text):
        said.append(text)
        raise ValueError("display gone")

    plc, said = Flaky(), []
    with Heartbeat(plc, 0.01, on_error=bad_display) as hb:
        wait_until(lambda: len(plc.values()) >= 2)
        plc.connected = False
        wait_until(lambda: hb.skipped >= 5)
        plc.connected = True
        wait_until(lambda: hb.writes >= 4)
        plc.boom = 3
        wait_until(lambda: hb.failures >= 3)
        n = hb.writes
        wait_until(lambda: hb.writes >= n + 2)
        assert hb.running
    assert sum("paused: the PLC link is down" in t for t in said) == 1
    assert sum("RuntimeError: driver state unreadable" in t for t in said) == 1


@pytest.mark.parametrize("period", [0, -0.5, float("nan"), float("inf"), True, "1"])
def test_bad_period_is_refused(period):
    with pytest.raises(ValueError, match="period_s"):
        Heartbeat(RecordingPlc(), period)


def test_unmapped_signal_is_refused():
    with pytest.raises(KeyError, match="nope"):
        Heartbeat(RecordingPlc(), 0.1, signal="nope")


# ----------------------------------------------------------------------------- cell config
def test_cell_config_period_and_default():
    raw = sim_raw()
    cfg = parse_cell_config(raw, "sim.yaml")
    assert cfg.plc.heartbeat_period_s == 0.5 and cfg.plc.heartbeat_interval_s == 0.5
    del raw["plc"]["heartbeat_period_s"]
    cfg = parse_cell_config(raw, "sim.yaml")
    assert cfg.plc.heartbeat_period_s is None
    assert cfg.plc.heartbeat_interval_s == DEFAULT_HEARTBEAT_PERIOD_S
    assert Heartbeat.for_cell(build_cell(cfg)).period_s == DEFAULT_HEARTBEAT_PERIOD_S
    # a map without 'heartbeat' is refused: the verdict handshake needs it (the PLC watches it)
    del raw["plc"]["signals"]["heartbeat"]
    with pytest.raises(ConfigError, match="plc.signals.heartbeat: missing"):
        parse_cell_config(raw, "sim.yaml")


@pytest.mark.parametrize("value,reason", [(0, "must be > 0, got 0"), (-1.0, "must be > 0, got -1.0"),
                                          ("fast", "must be a number"), (True, "must be a number"),
                                          (float("nan"), "must be finite")])
def test_cell_config_bad_period(value, reason):
    raw = sim_raw()
    raw["plc"]["heartbeat_period_s"] = value
    with pytest.raises(ConfigError) as ei:
        parse_cell_config(raw, "cell.yaml")
    msg = str(ei.value)
    assert "cell.yaml" in msg and "plc.heartbeat_period_s" in msg and reason in msg, msg


def test_cell_config_without_a_heartbeat_signal():
    raw = sim_raw()
    del raw["plc"]["signals"]["heartbeat"]
    with pytest.raises(ConfigError) as ei:
        parse_cell_config(raw, "cell.yaml")
    assert "plc.signals.heartbeat" in str(ei.value) and "needs 'heartbeat'" in str(ei.value)


# ----------------------------------------------------------------------------- in-process sim PLC
class StandInMeasure:
    """Nominal lengths (the measurement is not under test here)."""

    def __init__(self, plan):
        self.plan = plan

    def __call__(self, frame, setting):
        return {n: EntityMeasurement(True, 0.0, self.plan.entities[n].nominal_mm, {}) for n in setting.entities}


def test_heartbeat_on_the_sim_plc_while_parts_run():
    """The heartbeat thread and the production loop share the simulated PLC: every part is
    handled, the heartbeat bit toggled all along, and it rests at 0 after stop."""
    raw = copy.deepcopy(sim_raw())
    raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
    raw["plc"]["heartbeat_period_s"] = 0.005
    raw["plc"]["sim"]["feeder"].update(parts=4, interval_s=0.0)
    cell = build_cell(parse_cell_config(raw, "sim.yaml"))
    cell.robot.connect()
    home = np.asarray(cell.robot.pose())
    settings = []
    for k, name in enumerate(("width", "height")):
        pose = home.copy()
        pose[:3, 3] += [10.0 * k, -5.0, -10.0]
        settings.append(dict(index=k, base_T_tcp=pose.tolist(), focus_counts=600, aperture_step=16,
                             entities={name: dict(mean_mm=0.0, sd_mm=0.001, p_planned=0.99)}))
    plan = Plan.from_dict(dict(recipe_digest="sha256:hb", settings=settings, entities={
        "width": dict(nominal_mm=25.0, tolerance_mm=0.05, threshold=0.9),
        "height": dict(nominal_mm=12.0, tolerance_mm=0.05, threshold=0.9)}))
    from controller.store import ResultsStore
    toggles = []
    hb = Heartbeat.for_cell(cell)
    assert hb.period_s == 0.005
    try:
        hb.start()
        with ResultsStore(":memory:") as store:
            s = run_parts(cell, plan, None, store, StandInMeasure(plan), 4,
                          config=CycleConfig(part_timeout_s=5, ack_timeout_s=5))
            toggles.append(hb.writes)
            assert s.ended_by == "done", s.reason
            assert [r["part_id"] for r in store.parts()] == ["1001", "1002", "1003", "1004"]
            assert all(r["plc_acked"] == 1 for r in store.parts())
        assert cell.plc.table.get("heartbeat") == hb.value
    finally:
        hb.stop()
        cell.close()
    assert toggles[0] >= 3 and hb.failures == 0
    assert cell.plc.table.get("heartbeat") is False


# ----------------------------------------------------------------------------- viper run wiring
def _viper_run(tmp_path, monkeypatch, capsys, during):
    """``viper run`` on the sim cell (heartbeat every 10 ms) with the production loop replaced
    by a stand-in that connects the PLC (as the engine's Reset does) and runs ``during(cell,
    seen)``: this is about the wiring, not the cycle. -> (exit code, captured output, seen)."""
    import controller.sequencer.cycle as cycle
    from controller.cli.main import main

    raw = sim_raw()
    raw["plc"]["heartbeat_period_s"] = 0.01
    cell_path = tmp_path / "cell.yaml"
    cell_path.write_text(yaml.safe_dump(raw))
    # a plan viper run accepts for the recipe and cell (plan_checks): the recipe's digest and
    # entities, a reachable flange pose (the home pose), lens set-points in range, its own digest
    from controller.recipe import load_recipe
    from planner.geometry import matrix_from_pose6
    from planner.plan import content_digest

    recipe_path = os.path.join(ROOT, "config", "recipes", "stepped_block.yaml")
    recipe = load_recipe(recipe_path)
    thr = recipe.requirements.probability_threshold
    doc = dict(recipe_digest=recipe.digest,
               entities={e.name: dict(nominal_mm=e.nominal_mm, tolerance_mm=e.tolerance_mm, threshold=thr)
                         for e in recipe.entities},
               settings=[dict(index=0, base_T_tcp=matrix_from_pose6(np.asarray(raw["home_pose"], float)).tolist(),
                              focus_counts=600, aperture_step=16,
                              entities={e.name: dict(mean_mm=0.0, sd_mm=0.001, p_planned=0.99)
                                        for e in recipe.entities})])
    doc["plan_digest"] = content_digest(doc)
    plan_path = tmp_path / "plan.yaml"
    plan_path.write_text(yaml.safe_dump(doc))
    seen: dict = {}

    def stand_in(cell, plan, recipe, store, measure, n_parts, on_part=None, *, config=None, engine=None,
                 run_id=None, docs=None):
        cell.plc.connect()
        during(cell, seen)
        seen["threads"] = [t.name for t in threading.enumerate()]
        seen["plc"] = cell.plc
        return cycle.RunSummary([], "done", cycle.State.COMPLETE, "", [], "test-run")

    monkeypatch.setattr(cycle, "run_parts", stand_in)
    code = main(["run", recipe_path, "--cell", str(cell_path),
                 "--plan", str(plan_path), "--parts", "1", "--db", str(tmp_path / "r.db")])
    return code, capsys.readouterr(), seen


def test_viper_run_drives_the_heartbeat_while_it_runs(tmp_path, monkeypatch, capsys):
    """`viper run` on the sim cell starts the heartbeat at plc.heartbeat_period_s on the cell's
    PLC, and stops it (bit at rest, thread gone) when the run ends."""
    def watch(cell, seen):
        values = set()
        deadline = time.monotonic() + 5.0
        while len(values) < 2 and time.monotonic() < deadline:
            values.add(cell.plc.table.get("heartbeat"))
            time.sleep(0.002)
        seen["values"] = values

    code, out, seen = _viper_run(tmp_path, monkeypatch, capsys, watch)
    assert code == 0, out.err
    assert "PLC heartbeat every 0.01 s" in out.out
    assert seen["values"] == {True, False}                      # it toggled during the run
    assert "heartbeat" in seen["threads"]
    assert not any(t.name == "heartbeat" for t in threading.enumerate())   # stopped after
    assert seen["plc"].table.get("heartbeat") is False
    assert "PLC heartbeat:" not in out.err


def test_viper_run_says_a_failed_heartbeat_write_while_it_runs(tmp_path, monkeypatch, capsys):
    """The PLC stops answering one heartbeat write: viper run says so on stderr while the run
    goes on (not only in its summary), and the run itself is not faulted by it."""
    def no_answer_once(cell, seen):
        deadline = time.monotonic() + 5.0
        while cell.plc.table.get("heartbeat") is not True and time.monotonic() < deadline:
            time.sleep(0.002)
        cell.plc.inject("no_answer")          # the next request (the heartbeat's write) times out
        hb_err = "PLC heartbeat: write of 'heartbeat' failed: DeviceTimeout"
        while hb_err not in capsys.readouterr().err and time.monotonic() < deadline:
            time.sleep(0.005)
        seen["said_live"] = time.monotonic() < deadline

    code, out, seen = _viper_run(tmp_path, monkeypatch, capsys, no_answer_once)
    assert code == 0, out.err
    assert seen["said_live"]                                  # on stderr before the run ended
    assert "PLC heartbeat: 1 write(s) failed" in out.err      # ... and in the summary


def test_the_hmi_station_raises_an_alarm_for_a_failed_heartbeat_write(tmp_path):
    """The HMI station (controller/hmi/station.py): a heartbeat write the PLC does not answer is
    a plc alarm on the operator's screen, as the devices' faults are; the machine state (Idle)
    is not changed by it."""
    from test_hmi_api import ENG, _served, _wait, login

    gen = _served(tmp_path)
    client, station, _ = next(gen)
    try:
        login(client, ENG)
        r = client.post("/api/select", json={"recipe": "stepped_block.yaml", "plan": "stepped_block.yaml"})
        assert r.status_code == 200, r.text
        assert client.post("/api/command", json={"command": "Reset"}).status_code == 202
        _wait(client, lambda s: s["state"] == "Idle" and not s["busy"])
        hb = station._heartbeat
        wait_until(lambda: hb.writes >= 1, timeout=10.0)
        station.engine.cell.plc.inject("no_answer")          # the next request (the heartbeat's) times out
        s = _wait(client, lambda s: s["alarms"], timeout_s=10.0)
        (alarm,) = s["alarms"]
        assert (alarm["device"], alarm["code"]) == ("plc", "FAULT_PLC")
        assert "PLC heartbeat: write of 'heartbeat' failed: DeviceTimeout" in alarm["text"]
        assert s["state"] == "Idle" and hb.failures == 1
    finally:
        gen.close()
