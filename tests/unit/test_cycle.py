"""Part cycle and production loop on FAKE devices (tests/unit/test_cycle_fakes.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from controller import decision as dc
from controller.cycle import CycleConfig, run_parts
from controller.engine import RunEngine
from controller.measurement_types import EntityMeasurement
from controller.packml import Command, IllegalCommand, State
from controller.plan_model import Plan
from controller.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.errors import ConfigError, DeviceConnectionError, DeviceFault, DeviceTimeout
from drivers.protocols import Frame
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2)


@pytest.fixture
def store(tmp_path):
    s = ResultsStore(tmp_path / "results.db", image_policy="failures")
    yield s
    s.close()


def nominal_parts(n, start_id=1):
    return make_parts(n, lambda k: {"width": 25.0, "height": 12.0}, start_id)


def setup(parts, rng, plan_dict=None):
    cell = FakeCell(parts, rng)
    plan = Plan.from_dict(plan_dict or make_plan_dict())
    meas = FakeMeasure(cell, rng)
    return cell, plan, meas


def assert_store_matches_plc(store, cell):
    parts = store.parts()
    told = {t["part_id"]: t for t in cell.plc.told}
    for p in parts:
        assert p["state"] == "done"
        if p["plc_verdict"] is not None:
            t = told[int(p["plc_part_id"])]
            assert (t["pass_"] == 1) == (p["plc_verdict"] == "pass")
            assert t["result_code"] == p["plc_result_code"]


def test_happy_path_all_pass(rng, store):
    cell, plan, meas = setup(nominal_parts(5), rng)
    seen = []
    s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 5, on_part=seen.append, config=CFG)
    assert s.ended_by == "done" and s.state is State.COMPLETE
    assert [o.verdict for o in s.outcomes] == ["pass"] * 5 and len(seen) == 5
    rows = store.parts()
    assert len(rows) == 5 and all(r["verdict"] == "pass" and r["result_code"] == 0 for r in rows)
    assert all(r["plc_acked"] == 1 and r["plc_verdict"] == "pass" for r in rows)
    assert [t["part_id"] for t in cell.plc.told] == [1, 2, 3, 4, 5]
    assert_store_matches_plc(store, cell)
    ms = store.measurements()
    assert {m["entity"] for m in ms} == {"width", "height"}
    assert all(m["image_ref"] is None for m in ms)           # failures-only policy, no failures
    # arm state and pose asked before every move
    calls = cell.robot.calls
    for i, c in enumerate(calls):
        if c == "move":
            assert calls[i - 2:i] == ["state", "pose"]
