"""Versioned schema (controller/store/schema.py): a SQLite store written by the
schema-version-1 code migrates forward on open, its rows intact; a store of a version
newer than this code is refused, with nothing written, on both backends and at the
command line (exit 2, one line, before anything moves)."""
from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from controller.cli.main import main
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import SCHEMA_VERSION, ResultsStore, StoreOpenError
from controller.store.schema import MIGRATIONS

ROOT = Path(__file__).resolve().parents[2]
V1_DUMP = ROOT / "tests" / "data" / "store_v1.sql"
RECIPE = ROOT / "config" / "recipes" / "stepped_block.yaml"


def v1_db(path: Path) -> Path:
    con = sqlite3.connect(path)
    con.executescript(V1_DUMP.read_text())
    con.close()
    return path


def columns(db: Path, table: str) -> list[str]:
    con = sqlite3.connect(db)
    try:
        return [r[1] for r in con.execute(f"PRAGMA table_info({table})")]
    finally:
        con.close()


def test_a_v1_sqlite_store_migrates_forward_on_open_and_keeps_its_rows(tmp_path):
    db = v1_db(tmp_path / "old.db")
    assert "cell" not in columns(db, "parts")
    with ResultsStore(db, image_policy="none", cell="line-2") as s:
        assert s.schema_found == 1
        assert "cell" in columns(db, "parts") and "cell" in columns(db, "station_fault")
        rows = s.parts()
        assert [(r["id"], r["part_id"], r["state"], r["verdict"], r["cell"]) for r in rows] == [
            (1, "101", "done", "pass", ""), (2, "102", "done", "reject", ""), (3, "103", "in_progress", None, "")]
        assert [m["quality"] for m in s.measurements()] == [{"contrast": 0.5}, {"contrast": 0.5}]
        assert s.latched_fault()["code_name"] == "FAULT_PLC"          # still latched: needs --clear
        assert [e["event"] for e in s.lease_log()] == ["acquired", "released"]
        # the old in-progress row is recovered once, the next row continues the ids
        s.acquire_lease("new-run", keep_alive=False)
        assert [r["part_id"] for r in s.recover_in_progress()] == ["103"]
        row = s.begin_part("104", recipe_digest="r", plan_digest="p", run_id="new-run")
        s.finalise_part(row, verdict="pass", code=RC.OK, reason="")
        assert row == 4 and s.part(row)["cell"] == "line-2"
        assert s.count_parts(cell="line-2") == 1 and s.count_parts(cell="") == 3 and s.count_parts() == 4
    con = sqlite3.connect(db)
    assert con.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone() == (str(SCHEMA_VERSION),)
    con.close()
    with ResultsStore(db) as s:                                       # already current: nothing to do
        assert s.schema_found == SCHEMA_VERSION and s.count_parts() == 4


def test_every_version_has_its_migration():
    assert sorted(MIGRATIONS) == list(range(2, SCHEMA_VERSION + 1))


def _set_version(target: str, version: int) -> None:
    if target.startswith("postgresql://"):
        import psycopg

        with psycopg.connect(target, autocommit=True, connect_timeout=10) as con:
            con.execute("UPDATE meta SET value=%s WHERE key='schema_version'", (str(version),))
    else:
        con = sqlite3.connect(target, isolation_level=None)
        con.execute("UPDATE meta SET value=? WHERE key='schema_version'", (str(version),))
        con.close()


def test_a_newer_schema_is_refused_with_nothing_written(store_target):
    with ResultsStore(store_target, image_policy="none") as s:
        s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="x")
    _set_version(store_target, SCHEMA_VERSION + 1)
    with pytest.raises(StoreOpenError) as ei:
        ResultsStore(store_target, image_policy="none")
    msg = str(ei.value)
    assert f"schema version {SCHEMA_VERSION + 1} is newer than this viper's {SCHEMA_VERSION}" in msg
    assert "upgrade viper" in msg and "nothing was changed" in msg
    _set_version(store_target, SCHEMA_VERSION)                       # untouched: opens again as it was
    with ResultsStore(store_target, image_policy="none") as s:
        assert [r["part_id"] for r in s.parts()] == ["1"] and s.lease_log() == []


def test_viper_run_and_report_refuse_a_newer_schema_before_anything_moves(store_target, tmp_path, capsys):
    ResultsStore(store_target, image_policy="none").close()
    _set_version(store_target, 99)
    capsys.readouterr()
    code = main(["run", str(RECIPE), "--parts", "1", "--db", store_target, "--images", "none"])
    out, err = capsys.readouterr()
    assert code == 2 and "running" not in out and "planning" not in err, (out, err)
    assert err.count("\n") == 1 and "schema version 99 is newer" in err and "Nothing was moved" in err, err
    code = main(["report", "--db", store_target, "-o", str(tmp_path / "rep")])
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "schema version 99 is newer" in err, err
    assert "Traceback" not in err and not (tmp_path / "rep").exists()
