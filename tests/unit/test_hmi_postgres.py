"""The HMI on either results store (controller/store/reader.py, read through the store's
backends): the page's part list and drill-down are what the store recorded, within the
owner's scope (on PostgreSQL its cell; other cells' rows in the same database stay out),
while the owner writes from its own thread. PostgreSQL: the suite's real server
(tests/pg_cluster.py). And ``viper hmi --db postgresql://...`` serves (a server it cannot
reach is one line without the password, exit 2)."""
from __future__ import annotations

import threading

import pytest

from controller.cli.main import main
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import MeasurementRecord, ResultsStore, StoreOpenError
from controller.store.reader import StoreReader
from pg_cluster import _free_port


def _rec(entity: str, length: float, decision: str = "accept") -> MeasurementRecord:
    return MeasurementRecord(entity=entity, setting_index=1, attempt=0, ok=True, length_px=500.0, length_mm=length,
                             quality={"p1_px": [1.0, 2.0], "p2_px": [3.0, 4.0]}, p_conform=0.99, decision=decision,
                             nominal_mm=10.0, tolerance_mm=0.05, threshold=0.95, final=True, final_decision=decision)


def _part(store: ResultsStore, part_id: str, verdict: str = "pass") -> int:
    row = store.begin_part(part_id, recipe_digest="r", plan_digest="p", run_id="run")
    store.finalise_part(row, verdict=verdict, code=RC.OK if verdict == "pass" else RC.REJECT_OUT_OF_TOLERANCE,
                        reason="" if verdict == "pass" else "w out of tolerance",
                        measurements=[_rec("w", 10.01), _rec("h", 5.0, "reject" if verdict != "pass" else "accept")])
    return row


def test_the_reader_sees_what_the_owner_recorded_in_its_scope(store_target):
    pg = store_target.startswith("postgresql")
    owner = ResultsStore(store_target, cell="sim", image_policy="none")
    other = ResultsStore(store_target, cell="line-2", image_policy="none") if pg else None
    reader = StoreReader(store_target, cell="sim")
    try:
        rows = [_part(owner, "A1"), _part(owner, "A2", "reject")]
        if other is not None:
            foreign = _part(other, "B1")
        assert [p["part_id"] for p in reader.last_parts()] == ["A2", "A1"]     # opened on this thread
        rows.append(_part(owner, "A3"))
        seen: list = []
        page = threading.Thread(target=lambda: seen.append(reader.last_parts()))   # read on another (the server's)
        page.start()
        page.join(30)
        shown = seen[0]
        assert [p["id"] for p in shown] == sorted(rows, reverse=True)            # newest first
        assert [(p["part_id"], p["verdict"], p["reason"]) for p in shown] == \
            [(p["part_id"], p["verdict"], p["reason"]) for p in reversed(owner.parts(cell="sim"))]
        assert reader.last_parts(limit=1)[0]["part_id"] == "A3"
        looks = reader.measurements(rows[1])
        assert [(m["entity"], m["decision"], m["length_mm"], m["quality"]) for m in looks] == \
            [(m["entity"], m["decision"], m["length_mm"], m["quality"]) for m in owner.measurements(part_row=rows[1])]
        assert looks[0]["quality"] == {"p1_px": [1.0, 2.0], "p2_px": [3.0, 4.0]} and looks[0]["final"] is True
        assert reader.measurements(10_000) is None and reader.part(10_000) is None
        if other is not None:                    # one database, two cells: the page shows its own
            assert reader.part(foreign) is None and reader.measurements(foreign) is None
            assert foreign not in [p["id"] for p in shown]
    finally:
        reader.close()
        owner.close()
        if other is not None:
            other.close()


def test_a_reader_of_a_server_that_went_away_says_so(tmp_path):
    reader = StoreReader(f"postgresql://viper:s3cret@127.0.0.1:{_free_port()}/results", timeout_s=1.0)
    with pytest.raises(StoreOpenError) as e:
        reader.last_parts()
    assert "cannot connect" in str(e.value) and "s3cret" not in str(e.value)
    reader = StoreReader(tmp_path / "none.db")               # a SQLite file nobody created: not made by a reader
    with pytest.raises(StoreOpenError) as e2:
        reader.last_parts()
    assert not (tmp_path / "none.db").exists() and "none.db" in str(e2.value)


def test_viper_hmi_on_an_unreachable_server_is_one_line_without_the_password(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                              # the users file goes to ./results/
    url = f"postgresql://viper:s3cret@127.0.0.1:{_free_port()}/results"
    assert main(["hmi", "--db", url]) == 2
    err = capsys.readouterr().err
    assert "cannot connect" in err and "s3cret" not in err and "Traceback" not in err
    assert (tmp_path / "results" / "hmi_users.json").is_file()


def test_a_station_on_postgresql_runs_and_shows_the_cells_parts(pg_url, tmp_path):
    """A production order from the API on a PostgreSQL store: the page's table, drill-down and
    stored images are the store's rows of this cell; another cell's part in the same database
    is not shown."""
    from test_hmi_api import ENG, _served, _wait, login

    with ResultsStore(pg_url, cell="line-2", image_policy="none") as other:
        foreign = _part(other, "B1")
    gen = _served(tmp_path, db=pg_url)
    client, station, audit = next(gen)
    try:
        login(client, ENG)
        assert client.post("/api/select", json={"recipe": "stepped_block.yaml",
                                                "plan": "stepped_block.yaml"}).status_code == 200
        assert client.post("/api/command", json={"command": "Reset"}).status_code == 202
        _wait(client, lambda s: s["state"] == "Idle" and not s["busy"])
        assert client.post("/api/command", json={"command": "Start", "parts": 1}).status_code == 202
        s = _wait(client, lambda s: s["state"] == "Complete")
        with ResultsStore(pg_url, cell=station.cell_cfg.name, image_policy="none") as store:
            rows = store.parts(cell=station.cell_cfg.name)
            looks = store.measurements(part_row=rows[0]["id"])
        assert [(p["id"], p["part_id"], p["verdict"]) for p in s["parts"]] == \
            [(p["id"], p["part_id"], p["verdict"]) for p in rows] and len(rows) == 1
        assert foreign not in [p["id"] for p in client.get("/api/parts").json()]
        assert client.get(f"/api/parts/{foreign}/measurements").status_code == 404
        shown = client.get(f"/api/parts/{rows[0]['id']}/measurements").json()
        assert [(m["entity"], m["length_mm"], m["decision"]) for m in shown] == \
            [(m["entity"], m["length_mm"], m["decision"]) for m in looks]
        stored = client.get(f"/api/parts/{rows[0]['id']}/images").json()
        assert stored and any((tmp_path / "images").glob("part*/s*"))
        im = stored[0]
        r = client.get(f"/api/parts/{rows[0]['id']}/images/{im['setting']}/{im['attempt']}.jpg")
        assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
    finally:
        gen.close()
