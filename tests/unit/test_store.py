"""Results store: durability settings, life of a part row, recovery, images; on both backends
(``db``: a SQLite file, then a database on the suite's PostgreSQL server, tests/pg_cluster.py)."""
from __future__ import annotations


import numpy as np
import pytest

from controller.sequencer.result_codes import ResultCode as RC
from controller.store import MeasurementRecord, ResultsStore, StoreError, write_pnm


def rec(entity="w", decision="accept", key=(0, 0), **kw):
    base = dict(entity=entity, setting_index=key[0], attempt=key[1], ok=decision != "failed",
                length_px=500.0, length_mm=10.001, quality={"contrast": np.float32(0.5), "bad": float("nan")},
                p_conform=0.99, decision=decision, nominal_mm=10.0, tolerance_mm=0.01, threshold=0.95,
                planned_mean_mm=0.0, planned_sd_mm=0.002, final=True,
                final_decision=decision if decision in ("accept", "reject") else "reject", frame_key=key)
    base.update(kw)
    return MeasurementRecord(**base)


@pytest.fixture
def db(store_target):
    return store_target


def test_pragmas(tmp_path):
    with ResultsStore(tmp_path / "a.db") as s:
        assert s.pragma("journal_mode") == "wal"
        assert s.pragma("synchronous") == 2           # FULL


def test_postgres_commits_durably_with_timeouts(pg_url):
    with ResultsStore(pg_url) as s:
        assert s.setting("synchronous_commit") == "on"  # COMMIT returns once the WAL is flushed
        assert s.setting("statement_timeout") == "10s" and s.setting("lock_timeout") == "10s"
        assert s.setting("transaction_isolation") == "read committed"


def test_part_life_and_readback(db):
    with ResultsStore(db, image_policy="none") as s:
        row = s.begin_part("17", recipe_digest="r", plan_digest="p", run_id="run1", started_at=100.0)
        assert s.part(row)["state"] == "in_progress"
        s.finalise_part(row, verdict="pass", code=RC.OK, reason="", measurements=[rec()], ended_at=101.0)
        s.record_plc(row, verdict="pass", code=RC.OK, part_id="17", acked=True)
    with ResultsStore(db) as s:                # durable across connections
        p = s.part(row)
        assert (p["state"], p["verdict"], p["result_code"], p["plc_acked"]) == ("done", "pass", 0, 1)
        (m,) = s.measurements()
        assert m["quality"] == {"contrast": 0.5, "bad": None} and m["final_decision"] == "accept"
        assert s.parts(since=100.5) == [] and len(s.parts(since=99)) == 1


def test_finalise_is_once_and_atomic(db):
    with ResultsStore(db, image_policy="none") as s:
        row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="x")
        with pytest.raises(ValueError, match="result code OK"):
            s.finalise_part(row, verdict="pass", code=RC.REJECT_UNDECIDED, reason="")
        bad = rec(nominal_mm=None)                          # NOT NULL violated mid-transaction
        with pytest.raises((StoreError, TypeError)):
            s.finalise_part(row, verdict="reject", code=RC.REJECT_UNDECIDED, reason="", measurements=[bad])
        assert s.part(row)["state"] == "in_progress" and s.measurements() == []   # rolled back
        s.finalise_part(row, verdict="reject", code=RC.REJECT_UNDECIDED, reason="u", measurements=[rec()])
        with pytest.raises(StoreError, match="not in progress"):
            s.finalise_part(row, verdict="reject", code=RC.REJECT_UNDECIDED, reason="u")
        assert len(s.measurements()) == 1


def test_recover_exactly_once(db):
    with ResultsStore(db) as s:
        done = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="x")
        s.finalise_part(done, verdict="pass", code=RC.OK, reason="")
        lost = s.begin_part("2", recipe_digest="r", plan_digest="p", run_id="x")
    with ResultsStore(db) as s:
        got = s.recover_in_progress()
        assert [r["id"] for r in got] == [lost]
        assert s.recover_in_progress() == []
        p = s.part(lost)
        assert (p["verdict"], p["result_name"], p["recovered"]) == ("reject", "ABORTED_RESTART", 1)
        assert s.part(done)["verdict"] == "pass" and s.count_parts() == 2


def test_amend_fault_same_row(db):
    with ResultsStore(db) as s:
        row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="x")
        s.finalise_part(row, verdict="pass", code=RC.OK, reason="")
        s.amend_fault(row, code=RC.FAULT_PLC, reason="no ack")
        p = s.part(row)
        assert (p["verdict"], p["result_name"], p["reason"]) == ("reject", "FAULT_PLC", "; no ack")
        assert s.count_parts() == 1


@pytest.mark.parametrize("policy,verdict,expect", [
    ("none", "reject", 0), ("failures", "pass", 0), ("failures", "reject", 2), ("all", "pass", 2)])
def test_image_policy(db, tmp_path, policy, verdict, expect):
    img = np.arange(12, dtype=np.uint16).reshape(3, 4) * 1000
    frames = {(0, 0): img, (1, 0): img}
    with ResultsStore(db, image_policy=policy, image_dir=tmp_path / "images") as s:
        row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="x")
        code = RC.OK if verdict == "pass" else RC.REJECT_OUT_OF_TOLERANCE
        ms = [rec(key=(0, 0)), rec(key=(1, 0), entity="h")]
        s.finalise_part(row, verdict=verdict, code=code, reason="", measurements=ms, frames=frames)
        refs = [m["image_ref"] for m in s.measurements() if m["image_ref"]]
        assert len(refs) == expect
        for r in refs:
            data = (s.image_dir / r).read_bytes()
            assert data.startswith(b"P5\n4 3\n65535\n")
            back = np.frombuffer(data[len(b"P5\n4 3\n65535\n"):], dtype=">u2").reshape(3, 4)
            np.testing.assert_array_equal(back, img)


def test_bad_policy_and_pnm_shape(db, tmp_path):
    with pytest.raises(ValueError, match="image_policy"):
        ResultsStore(db, image_policy="some")
    with pytest.raises(ValueError, match="shape"):
        write_pnm(tmp_path / "x.pgm", np.zeros((2, 2, 2), np.uint8))


def test_closed_store_refuses_writes_as_a_store_error(db):
    # a write after close() is a StoreError (the part is rejected), not an AttributeError
    s = ResultsStore(db)
    s.close()
    s.close()                                                   # idempotent
    with pytest.raises(StoreError, match="cannot record the start of part 1"):
        s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="run1")
