"""Inspection ids beyond the PLC's 32-bit inspection_id register pair (the store's row id):
refused before any motion where the next id is known at the run's start, and fail safe per
part (rejected, the reason saying why, nothing told to the PLC) where it is only known when
the part's row is written. The id is never wrapped modulo 2**32."""
from __future__ import annotations

import sqlite3

import pytest

from common.errors import ConfigError
from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.documents import MAX_INSPECTION_ID, Dispatcher
from controller.sequencer.packml import State
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2)


def nominal(n):
    return make_parts(n, lambda k: {"width": 25.0, "height": 12.0}, 1)


def store_with_next_id(tmp_path, next_id: int) -> ResultsStore:
    """A SQLite store whose next row id is ``next_id`` (its AUTOINCREMENT counter set)."""
    path = tmp_path / "results.db"
    ResultsStore(path).close()
    with sqlite3.connect(path) as db:
        db.execute("DELETE FROM sqlite_sequence WHERE name='parts'")
        db.execute("INSERT INTO sqlite_sequence (name, seq) VALUES ('parts', ?)", (next_id - 1,))
    store = ResultsStore(path)
    assert store.next_part_id() == next_id
    return store


def test_the_limit_is_the_32_bit_register_pair():
    assert MAX_INSPECTION_ID == 2**32 - 1


def test_a_store_whose_next_id_is_beyond_the_plc_is_refused_before_motion(tmp_path, rng):
    cell = FakeCell(nominal(1), rng)
    plan = Plan.from_dict(make_plan_dict())
    with store_with_next_id(tmp_path, 2**32) as store:
        with pytest.raises(ConfigError) as ei:
            run_parts(cell, plan, None, store, FakeMeasure(cell, rng), 1, config=CFG)
        assert ei.value.file == store.name and ei.value.field == "parts.id"
        assert "4294967296" in ei.value.reason and "4294967295" in ei.value.reason
        assert "never wrapped" in ei.value.reason and "Nothing was moved" in ei.value.reason
        assert store.count_parts() == 0
    assert cell.robot.calls == [] and cell.plc.told == []


def test_the_last_id_that_fits_runs_and_the_next_part_is_rejected_saying_why(tmp_path, rng):
    """The run starts at 2**32 - 1 (it fits); the second part's row gets 2**32: not armed, not
    inspected, nothing told; its row is a reject that says why, and the cell stops."""
    cell = FakeCell(nominal(3), rng)
    plan = Plan.from_dict(make_plan_dict())
    with store_with_next_id(tmp_path, MAX_INSPECTION_ID) as store:
        s = run_parts(cell, plan, None, store, FakeMeasure(cell, rng), 3, config=CFG)
        rows = store.parts()
    assert [o.verdict for o in s.outcomes] == ["pass", "reject"]
    assert s.ended_by == "fault" and s.state in (State.HELD, State.ABORTED)
    first, second = rows
    assert first["id"] == MAX_INSPECTION_ID and first["plc_acked"] == 1
    assert second["id"] == 2**32 and second["state"] == "done" and second["verdict"] == "reject"
    assert second["result_code"] == int(RC.FAULT_STORE) and second["plc_verdict"] is None
    assert "beyond the PLC's inspection_id" in second["reason"] and "4294967295" in second["reason"]
    # the PLC was told one verdict, under the first row's id; nothing under a wrapped id
    assert cell.plc.told_ids == [(1, MAX_INSPECTION_ID)]
    written = [c[2] for c in cell.plc.calls if c[:2] == ("write", "inspection_id")]
    assert set(written) == {0, MAX_INSPECTION_ID}
    assert s.outcomes[1].settings_run == 0


def test_a_first_inspection_id_beyond_the_plc_is_refused():
    with pytest.raises(ValueError, match=r"first_inspection_id 4294967296 is beyond .* at most 4294967295"):
        Dispatcher(first_inspection_id=2**32)
    assert Dispatcher(first_inspection_id=MAX_INSPECTION_ID).next_inspection_id == MAX_INSPECTION_ID


def test_without_a_store_the_counter_is_checked_at_the_start_and_per_part(rng):
    cell = FakeCell(nominal(2), rng)
    plan = Plan.from_dict(make_plan_dict())
    docs = Dispatcher(first_inspection_id=MAX_INSPECTION_ID)
    s = run_parts(cell, plan, None, None, FakeMeasure(cell, rng), 2, config=CFG, docs=docs)
    assert [o.verdict for o in s.outcomes] == ["pass", "reject"] and s.ended_by == "fault"
    assert "dispatcher's inspection-id counter" in s.outcomes[1].reason
    assert cell.plc.told_ids == [(1, MAX_INSPECTION_ID)]
    docs2 = Dispatcher(first_inspection_id=MAX_INSPECTION_ID)
    docs2.emit("start", part_id="x")                    # the counter is now past the limit
    cell2 = FakeCell(nominal(1), rng)
    with pytest.raises(ConfigError, match="first_inspection_id: the next inspection id is 4294967296"):
        run_parts(cell2, plan, None, None, FakeMeasure(cell2, rng), 1, config=CFG, docs=docs2)
    assert cell2.robot.calls == []


def test_postgres_sequence_set_high_is_refused_before_motion(pg_url, tmp_path, rng):
    import psycopg

    with ResultsStore(pg_url, cell="ids") as store:
        with psycopg.connect(pg_url, autocommit=True) as db:
            db.execute("ALTER TABLE parts ALTER COLUMN id RESTART WITH 4294967296")
        assert store.next_part_id() == 2**32
        cell = FakeCell(nominal(1), rng)
        with pytest.raises(ConfigError) as ei:
            run_parts(cell, Plan.from_dict(make_plan_dict()), None, store, FakeMeasure(cell, rng), 1, config=CFG)
        assert ei.value.field == "parts.id" and "4294967296" in ei.value.reason
        assert cell.robot.calls == []
