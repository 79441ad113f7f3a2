"""`viper run --db postgresql://...` end to end on the in-process simulated cell (the
stepped block, a plan made beforehand by `viper plan`): two cells of one PostgreSQL
database (config/cells/sim.yaml and a copy named sim-b), two parts each; a run on a cell
whose lease another run holds is refused before anything moves; `viper report --db URL`
across the cells and with `--cell`; the server restarted in the middle of a run."""
from __future__ import annotations

import re
import threading
import time
from pathlib import Path

import pytest

from controller.cli.main import main
from controller.store import ResultsStore

ROOT = Path(__file__).resolve().parents[2]
RECIPE = ROOT / "config" / "recipes" / "stepped_block.yaml"
SIM = ROOT / "config" / "cells" / "sim.yaml"


@pytest.fixture(scope="module")
def plan_and_cells(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pgrun")
    plan = tmp / "plan.yaml"
    assert main(["plan", str(RECIPE), "--cell", str(SIM), "-o", str(plan)]) == 0
    text = SIM.read_text()
    assert "\nname: sim\n" in text
    other = tmp / "sim_b.yaml"
    other.write_text(text.replace("\nname: sim\n", "\nname: sim-b\n"))
    return plan, SIM, other


def run(url, plan, cell, tmp_path, capsys, parts=2):
    capsys.readouterr()
    code = main(["run", str(RECIPE), "--cell", str(cell), "--plan", str(plan), "--parts", str(parts),
                 "--db", url, "--images", "failures", "--image-dir", str(tmp_path / "images")])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "internal error" not in err, err
    return code, out, err


def test_two_cells_run_into_one_database_and_report_across_and_per_cell(pg_url, plan_and_cells, tmp_path,
                                                                         capsys):
    plan, cell_a, cell_b = plan_and_cells
    code, out, err = run(pg_url, plan, cell_a, tmp_path, capsys)
    assert code in (0, 1) and "running 2 part(s) on sim" in out, out + err
    assert f"results -> {pg_url}" in out and re.search(r"against the simulated truth: \d/2", out), out
    code, out, err = run(pg_url, plan, cell_b, tmp_path, capsys)
    assert code in (0, 1) and "running 2 part(s) on sim-b" in out, out + err

    with ResultsStore(pg_url, image_policy="none") as s:
        rows = s.parts()
        assert [(r["cell"], r["state"]) for r in rows] == [("sim", "done")] * 2 + [("sim-b", "done")] * 2
        assert [r["id"] for r in rows] == [1, 2, 3, 4]                   # one sequence across the cells
        # every verdict recorded is the one the PLC was told and acknowledged
        assert all(r["plc_acked"] == 1 and r["plc_verdict"] == r["verdict"] for r in rows), rows
        assert {m["entity"] for m in s.measurements(cell="sim-b")} == {m["entity"] for m in s.measurements(cell="sim")}
        assert len({m["entity"] for m in s.measurements()}) == 7
        assert s.lease_owner() is None                                   # both runs released their leases

    capsys.readouterr()
    assert main(["report", "--db", pg_url, "-o", str(tmp_path / "all")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("parts 4, ") and "by cell: sim 2, sim-b 2" in out, out
    assert main(["report", "--db", pg_url, "--cell", "sim-b", "-o", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("parts 2, ") and "(cell sim-b)" in out and "by cell" not in out, out
    assert main(["report", "--db", pg_url, "--cell", "nope", "-o", str(tmp_path / "n")]) == 2
    err = capsys.readouterr().err
    assert "--cell 'nope': no part of that cell" in err and "'sim', 'sim-b'" in err, err


def test_a_run_on_a_cell_another_run_owns_is_refused_before_anything_moves(pg_url, plan_and_cells, tmp_path,
                                                                            capsys):
    plan, cell_a, cell_b = plan_and_cells
    with ResultsStore(pg_url, cell="sim") as holder:
        holder.acquire_lease("the-other-run")
        code, out, err = run(pg_url, plan, cell_a, tmp_path, capsys, parts=1)
        assert code == 1 and "running" not in out, out + err
        assert "is in use by another run: run the-other-run" in err and "Nothing was moved" in err, err
        assert holder.count_parts() == 0


def test_an_unreachable_server_is_exit_2_before_anything_moves(plan_and_cells, tmp_path, capsys):
    from pg_cluster import _free_port

    plan, cell_a, _ = plan_and_cells
    url = f"postgresql://viper:hunter2@127.0.0.1:{_free_port()}/results"
    code, out, err = run(url, plan, cell_a, tmp_path, capsys, parts=1)
    assert code == 2 and "running" not in out and err.count("\n") == 1, out + err
    assert "cannot connect to the results database" in err and "Nothing was moved" in err, err
    assert "hunter2" not in err and "viper:***@127.0.0.1" in err, err


def test_a_server_restart_during_a_part_is_bridged_and_the_run_goes_on(pg_cluster, plan_and_cells, tmp_path,
                                                                        capsys):
    """PostgreSQL restarts while part 2 is being measured (its row begun, no transaction open):
    the store connects again at the part's verdict, every part is recorded once, the run ends
    Complete and says so."""
    import psycopg

    plan, cell_a, _ = plan_and_cells
    url = pg_cluster.new_database()
    restarted = threading.Event()

    def restart_at_part_2() -> None:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and not restarted.is_set():
            try:
                with psycopg.connect(url, autocommit=True, connect_timeout=5) as c:
                    rows = c.execute("SELECT id, state FROM parts ORDER BY id").fetchall()
            except psycopg.Error:
                rows = []                         # the schema not made yet
            if len(rows) == 2 and rows[1][1] == "in_progress":
                pg_cluster.restart()
                restarted.set()
                return
            time.sleep(0.05)
    watcher = threading.Thread(target=restart_at_part_2, daemon=True)
    watcher.start()
    try:
        code, out, err = run(url, plan, cell_a, tmp_path, capsys, parts=3)
        watcher.join(60)
        assert restarted.is_set(), "the watcher never saw part 2 in progress"
        assert code in (0, 1) and "ended: done; machine state Complete" in out, out + err
        assert re.search(r"connection was lost and made again [12] time", out), out
        with ResultsStore(url) as s:
            parts = s.parts()
            assert [p["part_id"] for p in parts] == ["1001", "1002", "1003"]
            assert all(p["state"] == "done" for p in parts) and s.latched_fault() is None
    finally:
        restarted.set()
        pg_cluster.drop_database(url)
