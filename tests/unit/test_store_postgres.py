"""The PostgreSQL results store shared by several cells (on the suite's real server,
tests/pg_cluster.py): cells writing at once lose and double no row and share one id
sequence; the lease is per cell; recovery, the latched fault and the part-id history stay
within the cell; a bad URL, an unreachable server and refused credentials are one clear
line without the password (exit 2 at the command line)."""
from __future__ import annotations

import threading
import time

import pytest

from controller.cli.main import main
from controller.lease import LeaseHeld
from controller.report import build_report
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import MeasurementRecord, ResultsStore, StoreError, StoreOpenError, rows_for_part_id
from pg_cluster import PW_PASSWORD, PW_USER, _free_port

CELLS = ("cell-a", "cell-b", "cell-c")


def rec(entity: str, length: float) -> MeasurementRecord:
    return MeasurementRecord(entity=entity, setting_index=0, attempt=0, ok=True, length_px=500.0,
                             length_mm=length, quality={}, p_conform=0.99, decision="accept", nominal_mm=10.0,
                             tolerance_mm=0.05, threshold=0.95, planned_sd_mm=0.002, final=True,
                             final_decision="accept")


def run_cell(url: str, cell: str, n: int, ids: list, errors: list, go: threading.Event) -> None:
    try:
        with ResultsStore(url, cell=cell, image_policy="none") as s:
            s.acquire_lease(f"run-{cell}", keep_alive=True)
            go.wait(10)
            for k in range(n):
                row = s.begin_part(str(1000 + k), recipe_digest="r", plan_digest="p", run_id=f"run-{cell}")
                s.finalise_part(row, verdict="pass", code=RC.OK, reason="",
                                measurements=[rec("w", 10.0 + k * 1e-4), rec("h", 5.0)])
                s.record_plc(row, verdict="pass", code=RC.OK, part_id=str(1000 + k), acked=True)
                ids.append((cell, row))
    except BaseException as e:              # reported by the test thread
        errors.append((cell, e))


def test_three_cells_writing_at_once_lose_and_double_nothing(pg_url):
    n = 40
    ids: list[tuple[str, int]] = []
    errors: list = []
    go = threading.Event()
    threads = [threading.Thread(target=run_cell, args=(pg_url, c, n, ids, errors, go)) for c in CELLS]
    for t in threads:
        t.start()
    time.sleep(0.3)
    go.set()
    for t in threads:
        t.join(120)
    assert not any(t.is_alive() for t in threads) and errors == []
    with ResultsStore(pg_url, image_policy="none") as s:
        rows = s.parts()
        assert len(rows) == 3 * n and len({r["id"] for r in rows}) == 3 * n          # unique ids
        assert sorted((r["cell"], r["id"]) for r in rows) == sorted(ids)             # what each cell wrote
        for c in CELLS:
            mine = s.parts(cell=c)
            assert [r["part_id"] for r in mine] == [str(1000 + k) for k in range(n)]  # none lost or doubled
            assert [r["id"] for r in mine] == sorted(r["id"] for r in mine)          # increasing in its order
            assert all((r["state"], r["verdict"], r["plc_acked"]) == ("done", "pass", 1) for r in mine)
            assert len(s.measurements(cell=c)) == 2 * n
        assert len(s.measurements()) == 6 * n and s.count_parts() == 3 * n and s.cells() == list(CELLS)
        rep = build_report(s, type1_min=3)
        assert rep.summary["n_parts"] == 3 * n and rep.summary["by_cell"] == {c: n for c in CELLS}
        # part id 1000 of three cells is three parts (one look each), not a type-1 study of 3 looks
        assert rep.summary["entities"]["h"]["type1"] == {}
        one = build_report(s, cell="cell-b")
        assert one.summary["n_parts"] == n and one.summary["by_cell"] == {"cell-b": n}


def test_the_lease_is_per_cell_and_so_are_recovery_faults_and_history(pg_url):
    with ResultsStore(pg_url, cell="A") as a, ResultsStore(pg_url, cell="A") as a2, \
            ResultsStore(pg_url, cell="B") as b:
        a.acquire_lease("run-A")
        with pytest.raises(LeaseHeld, match="is in use by another run: run run-A"):
            a2.acquire_lease("run-A2")                                   # same cell: refused
        b.acquire_lease("run-B")                                         # another cell: its own lease
        assert a.lease_owner()["run_id"] == "run-A" and b.lease_owner()["run_id"] == "run-B"
        ra = a.begin_part("7", recipe_digest="r", plan_digest="p", run_id="run-A")
        rb = b.begin_part("7", recipe_digest="r", plan_digest="p", run_id="run-B")
        assert rb > ra
        with pytest.raises(StoreError, match="run run-A"):               # the refused store may not write
            a2.begin_part("8", recipe_digest="r", plan_digest="p", run_id="run-A2")
        assert [r["id"] for r in rows_for_part_id(a, "7")] == [ra]      # part ids are the cell's
        assert a.last_part()["id"] == ra and b.last_part()["id"] == rb
        b.latch_fault(run_id="run-B", reason="FAULT_ROBOT: protective stop", code=RC.FAULT_ROBOT_CONNECTION)
        assert a.latched_fault() is None and b.latched_fault()["cell"] == "B"
        b.release_lease()
        b.lease = None
        b.acquire_lease("run-B2", keep_alive=False)                     # B restarts: recovers B's row only
        assert [r["id"] for r in b.recover_in_progress()] == [rb]
        assert a.part(ra)["state"] == "in_progress"                      # A's live part untouched
        a.finalise_part(ra, verdict="pass", code=RC.OK, reason="")
        assert [e["event"] for e in a.lease_log()] == ["acquired", "refused"]
        assert [e["event"] for e in b.lease_log()] == ["acquired", "released", "acquired"]
        assert [c["id"] for c in b.clear_fault(run_id="run-B2")] == [b.station_faults()[0]["id"]]


def test_a_take_over_waits_for_the_owners_open_write(pg_url):
    """The fencing read is SELECT ... FOR UPDATE: while a write transaction of the owner is
    open, a take-over of its lease blocks until that write commits (no write can land after
    the lease changed hands)."""
    import psycopg

    with ResultsStore(pg_url, cell="A") as a:
        a.acquire_lease("owner", keep_alive=False)
        with a._tx():                                                    # the owner's write, held open
            a._db.execute("INSERT INTO parts (cell, part_id, run_id, recipe_digest, plan_digest, started_at, "
                          "state) VALUES ('A', '1', 'owner', 'r', 'p', 0, 'in_progress')")
            with psycopg.connect(pg_url, autocommit=True, connect_timeout=10,
                                 options="-c lock_timeout=500") as other:
                with pytest.raises(psycopg.errors.LockNotAvailable):
                    other.execute("UPDATE lease SET token='thief' WHERE name='A'")
        assert a.lease_owner()["token"] == a.lease.token


@pytest.mark.parametrize("kind", ["bad_url", "unknown_scheme", "unreachable", "wrong_password"])
def test_opening_errors_are_one_clear_line_without_the_password(kind, pg_cluster, tmp_path, capsys):
    secret = "Sup3r-S3cret"
    url, expect = {
        "bad_url": (f"postgresql://{PW_USER}:{secret}@[127.0.0.1/viper", "not a valid PostgreSQL URL"),
        "unknown_scheme": (f"mysql://{PW_USER}:{secret}@127.0.0.1/viper", "unknown results-store URL scheme 'mysql'"),
        "unreachable": (f"postgresql://{PW_USER}:{secret}@127.0.0.1:{_free_port()}/postgres", "cannot connect"),
        "wrong_password": (pg_cluster.url("postgres", PW_USER, secret), "password authentication failed"),
    }[kind]
    assert secret != PW_PASSWORD
    t0 = time.monotonic()
    with pytest.raises(StoreOpenError) as ei:
        ResultsStore(url, timeout_s=5.0)
    assert time.monotonic() - t0 < 8.0
    msg = str(ei.value)
    assert expect in msg and secret not in msg and "\n" not in msg, msg
    capsys.readouterr()
    code = main(["report", "--db", url, "-o", str(tmp_path / "rep")])
    out, err = capsys.readouterr()
    assert code == 2 and err.startswith("viper: ") and err.count("\n") == 1, err
    assert expect in err and secret not in err + out and "Traceback" not in err, err


def test_the_right_password_authenticates_and_a_missing_right_is_named(pg_cluster):
    url = pg_cluster.url("postgres", PW_USER, PW_PASSWORD)
    with pytest.raises(StoreOpenError, match="permission denied"):      # authenticated; no CREATE right
        ResultsStore(url)


def _terminate(pg_url: str, pid: int) -> None:
    import psycopg

    with psycopg.connect(pg_url, autocommit=True, connect_timeout=10) as other:
        other.execute("SELECT pg_terminate_backend(%s)", (pid,))


def _backend_pid(s: ResultsStore) -> int:
    return int(s._db.execute("SELECT pg_backend_pid() AS p").fetchone()["p"])


def test_a_connection_lost_between_transactions_is_made_again(pg_url):
    """The server ends the store's idle session (a restart, a killed backend) between parts: the
    next write and the next read find the connection lost before anything of theirs was sent,
    connect again and go on; nothing is lost or doubled."""
    with ResultsStore(pg_url, cell="A", image_policy="none") as s:
        s.acquire_lease("run", keep_alive=False)
        row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="run")
        first = _backend_pid(s)
        _terminate(pg_url, first)
        s.finalise_part(row, verdict="pass", code=RC.OK, reason="", measurements=[rec("w", 10.0)])
        assert s.reconnects == 1 and _backend_pid(s) != first
        _terminate(pg_url, _backend_pid(s))
        assert [r["id"] for r in rows_for_part_id(s, "1")] == [row]          # a read, made again too
        assert s.reconnects == 2
    with ResultsStore(pg_url, cell="A") as again:
        assert again.part(row)["state"] == "done" and again.part(row)["verdict"] == "pass"
        assert len(again.measurements(part_row=row)) == 1 and again.count_parts() == 1


def test_a_connection_lost_inside_a_transaction_is_a_store_error_and_not_repeated(pg_url, monkeypatch):
    """Lost after BEGIN: the transaction died with the session, so the write is a StoreError (the
    cycle rejects the part FAULT_STORE), never repeated on a new connection; the row stays as it
    was (in_progress: recovered ABORTED_RESTART by the next run)."""
    with ResultsStore(pg_url, cell="A", image_policy="none") as s:
        s.acquire_lease("run", keep_alive=False)
        row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="run")
        owner_check = s._check_owner

        def check_then_lose() -> None:
            owner_check()
            _terminate(pg_url, _backend_pid(s))
        monkeypatch.setattr(s, "_check_owner", check_then_lose)
        with pytest.raises(StoreError, match=f"cannot finalise part row {row}"):
            s.finalise_part(row, verdict="pass", code=RC.OK, reason="")
        monkeypatch.undo()
        assert s.reconnects == 0
        s.close()                                       # no error: the lease stays until this process ends
    with ResultsStore(pg_url, cell="A") as again:
        assert again.part(row)["state"] == "in_progress"


def test_a_server_that_stays_away_is_a_store_error_within_the_timeout(pg_cluster):
    """The server restarts (pg_ctl restart) while the store is idle: the next write connects
    again once the server takes connections; a server that does not come back within the
    store's timeout is a StoreError naming it, after about that long."""
    url = pg_cluster.new_database()
    try:
        with ResultsStore(url, cell="A", image_policy="none", timeout_s=20.0) as s:
            s.acquire_lease("run", keep_alive=False)
            pg_cluster.restart()
            row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="run")
            assert s.reconnects == 1 and s.part(row)["state"] == "in_progress"
        with ResultsStore(url, cell="A", image_policy="none", timeout_s=1.0) as s:
            _terminate(url, _backend_pid(s))
            s.backend.url = url.replace(f":{pg_cluster.port}/", f":{_free_port()}/")    # nobody listens
            t0 = time.monotonic()
            with pytest.raises(StoreError, match="could not be made again within 1 s"):
                s.begin_part("2", recipe_digest="r", plan_digest="p", run_id="run")
            assert 0.5 < time.monotonic() - t0 < 15
    finally:
        pg_cluster.drop_database(url)


class CutAtCommit:
    """The store's connection, cut at its next COMMIT: after the server committed
    (``committed``) or before; the client sees the lost connection either way, as it does
    when a server restart ends the session while the COMMIT's answer is on its way."""

    def __init__(self, store: ResultsStore, url: str, committed: bool):
        self.db, self.url, self.committed, self.cut = store._db, url, committed, False
        self.pid = _backend_pid(store)

    def execute(self, sql, args=()):
        import psycopg

        if sql == "COMMIT" and not self.cut:
            if self.committed:
                self.db.execute(sql)
            _terminate(self.url, self.pid)
            self.cut = True
            raise psycopg.OperationalError("server closed the connection unexpectedly (test)")
        return self.db.execute(sql, args)

    def executemany(self, sql, rows):
        return self.db.executemany(sql, rows)

    @property
    def lost(self) -> bool:
        return self.cut or self.db.lost

    def close(self) -> None:
        self.db.close()


@pytest.mark.parametrize("committed", [True, False])
def test_a_commit_whose_answer_is_lost_is_looked_up_before_anything_is_said(pg_url, committed):
    """A verdict's COMMIT cut: committed on the server -> finalise_part returns (the verdict is
    durable, the PLC may be told it), measurements and all; not committed -> StoreError (the
    part faults FAULT_STORE), the row still in progress. Either way the next write goes on."""
    with ResultsStore(pg_url, cell="A", image_policy="none") as s:
        s.acquire_lease("run", keep_alive=False)
        row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="run")
        s._db = CutAtCommit(s, pg_url, committed)
        if committed:
            s.finalise_part(row, verdict="pass", code=RC.OK, reason="", measurements=[rec("w", 10.0)])
        else:
            with pytest.raises(StoreError, match=f"cannot finalise part row {row}"):
                s.finalise_part(row, verdict="pass", code=RC.OK, reason="", measurements=[rec("w", 10.0)])
        assert s.reconnects == 1 and not isinstance(s._db, CutAtCommit)
        state = s.part(row)["state"]
        assert state == ("done" if committed else "in_progress")
        assert len(s.measurements(part_row=row)) == (1 if committed else 0)
        if committed:                                    # the PLC report: the same values written again
            s._db = CutAtCommit(s, pg_url, True)
            s.record_plc(row, verdict="pass", code=RC.OK, part_id="1", acked=True)
            assert s.reconnects == 2 and s.part(row)["plc_acked"] and s.part(row)["plc_verdict"] == "pass"


@pytest.mark.parametrize("committed", [True, False])
def test_the_start_recovery_bridges_a_commit_whose_answer_is_lost(pg_url, committed):
    """recover_in_progress at a station's start, its COMMIT cut (the soak's server outages found
    it: the station exited with CommitUnknown): committed -> the rows it recovered, looked up;
    not committed -> made again on a new connection. Either way every row is rejected
    ABORTED_RESTART once, its reason appended once, and the rows are returned."""
    with ResultsStore(pg_url, cell="A", image_policy="none") as s:
        s.acquire_lease("run", keep_alive=False)
        rows = [s.begin_part(str(k), recipe_digest="r", plan_digest="p", run_id="run") for k in (1, 2)]
        s._db = CutAtCommit(s, pg_url, committed)
        got = s.recover_in_progress()
        assert [r["id"] for r in got] == rows and s.reconnects == 1
        for row in rows:
            p = s.part(row)
            assert (p["state"], p["verdict"], p["result_name"]) == ("done", "reject", "ABORTED_RESTART")
            assert p["reason"].count("controller restarted while the part was in progress") == 1
        assert s.recover_in_progress() == []                     # returned once


def test_the_start_recovery_is_a_store_error_when_the_server_stays_away(pg_url, monkeypatch):
    """Cut at COMMIT, not committed, and cut again on the new connection: a StoreError naming
    the recovery (the run does not start), the rows still in progress for the next start."""
    with ResultsStore(pg_url, cell="A", image_policy="none") as s:
        s.acquire_lease("run", keep_alive=False)
        row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="run")
        s._db = CutAtCommit(s, pg_url, False)
        reconnect = s._reconnect

        def reconnect_cut() -> None:
            reconnect()
            s._db = CutAtCommit(s, pg_url, False)
        monkeypatch.setattr(s, "_reconnect", reconnect_cut)
        with pytest.raises(StoreError, match="cannot recover the parts in progress"):
            s.recover_in_progress()
        monkeypatch.undo()
        s._reconnect()
        assert s.part(row)["state"] == "in_progress"
