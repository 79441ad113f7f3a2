"""benchmarks/soak.py in small: faults at the PLC boundary and in the devices at a high rate,
and a few SIGKILLs of the station process, the verdict invariant checked from the PLC's side
(the soak itself is a benchmark, run once). No timing asserts: under load a kill's moment
may not come (counted, not failed)."""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import soak  # noqa: E402
from soaklib.checks import DEVICE_FAULTS  # noqa: E402
from soaklib.kill import kill_soak  # noqa: E402


def test_small_soak_keeps_the_invariant(tmp_path):
    f = soak.soak(60, fault_rate=0.5, seed=11, policy="reinspect", folder=tmp_path, max_s=90)
    assert not f["unfinished"]
    assert f["faults_total"] >= 15 and len(f["faults"]) >= 8
    device = {k: n for k, n in f["faults"].items() if k in DEVICE_FAULTS}
    assert len(device) >= 3, f["faults"]                  # device faults fired, each kind its own code
    assert f["violations"] == [] and f["records_lost"] == []
    assert f["fail_safe"] == []                           # every device fault: row rejected, PLC no pass
    assert f["in_progress"] == 0 and f["duplicates"] == 0 and f["pass_not_latched"] == []
    assert f["latched"] >= 50


def test_small_kill_soak_recovers_every_kill(tmp_path):
    f = kill_soak(25, folder=tmp_path, seed=4, fault_rate=0.15, kill_rate=0.3, device_fault_rate=0.15,
                  max_s=120)
    assert not f["unfinished"] and f["unexpected_exits"] == []
    kills = sum(f["kills"].values())
    assert kills + sum(f["kills_not_reached"].values()) >= 3 and kills >= 1, f["kills"]
    assert f["starts"] == kills + 1                        # one restart per kill, on the same store
    assert f["lease_takeovers"] == kills == f["lease_log_takeovers"] and f["lease_left"] == 0
    assert f["violations"] == [] and f["records_lost"] == [] and f["fail_safe"] == []
    assert f["in_progress"] == 0 and f["duplicates"] == 0 and f["pass_not_latched"] == []


def test_three_cells_on_one_postgres_database_keep_the_invariant(pg_url, tmp_path):
    """benchmarks/soak.py --cells in small: three stations at once, each a cell of one
    database holding its cell's lease, faults at a high rate; each cell's record checked
    from its PLC's side, the database against the union of the cells."""
    from soaklib.cells import cells_soak

    phases = cells_soak(3, 20, url=pg_url, fault_rate=0.4, seed=3, policy="reinspect", folder=tmp_path,
                        max_s=90)
    assert len(phases) == 3
    for _, f in phases:
        assert not f["unfinished"] and f["violations"] == [] and f["records_lost"] == []
        assert f["fail_safe"] == [] and f["in_progress"] == 0 and f["duplicates"] == 0
    union = phases[-1][1]["union"]
    assert union["problems"] == [] and set(union["by_cell"]) == {"cell1", "cell2", "cell3"}
    assert union["rows"] == sum(f["rows"] for _, f in phases) == union["report_parts"]


def test_kill_soak_on_postgres_bridges_results_server_outages(pg_url, tmp_path):
    """The kill/restart soak with its store on PostgreSQL, and the station's sessions ended by
    the server (pg_terminate_backend) at random moments of parts, the station not killed:
    every kill recovered as on SQLite, every outage bridged or its part faulted, nothing lost."""
    from soaklib.cells import pg_database

    with pg_database(pg_url) as (url, outage):
        f = kill_soak(25, folder=tmp_path, seed=5, fault_rate=0.1, kill_rate=0.15, device_fault_rate=0.1,
                      max_s=150, db_url=url, db_outage=outage, db_outage_rate=0.3)
    assert not f["unfinished"] and f["unexpected_exits"] == []
    assert sum(f["db_outages"].values()) >= 2, f["db_outages"]
    kills = sum(f["kills"].values())
    assert f["starts"] == kills + 1 and f["lease_takeovers"] == kills and f["lease_left"] == 0
    assert f["violations"] == [] and f["records_lost"] == [] and f["fail_safe"] == []
    assert f["in_progress"] == 0 and f["duplicates"] == 0 and f["pass_not_latched"] == []
