"""benchmarks/soak.py in small: faults at the PLC boundary and in the devices at a high rate,
and a few SIGKILLs of the station process, the verdict invariant checked from the PLC's side
(the soak itself is a benchmark, run once). No timing asserts: under load a kill's moment
may not come (counted, not failed).

Every soak ends on its own condition (the PLC presented every part and the station ended);
``max_s`` and the pytest timeout only bound a hang, and are generous: a kill soak restarts
its station child once per kill, and on a loaded machine (load 9-14 on 2 cores) each start
takes tens of seconds, so the project's default 120 s per test (pyproject) was its budget
and the soak was cut short mid-run. The station child waits ``PART_TIMEOUT_S`` for a part
before it counts a run as starved (two in a row with no part end it): the PLC presents the
next part within milliseconds, so this only lengthens the soak's end, and a child stalled on
a loaded machine is not counted starved (and stopped) while the PLC still has parts."""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import pytest  # noqa: E402

import soak  # noqa: E402
from soaklib.checks import DEVICE_FAULTS  # noqa: E402
from soaklib.kill import kill_soak  # noqa: E402

MAX_S = 900.0                  # a bound for a hang, not a measurement
HANG_S = 1500                  # the pytest timeout of each soak: above MAX_S and the teardown
PART_TIMEOUT_S = 5.0           # the kill soak's station: its wait for a part (soaklib/station.py)


@pytest.mark.timeout(HANG_S)
def test_small_soak_keeps_the_invariant(tmp_path):
    f = soak.soak(60, fault_rate=0.5, seed=11, policy="reinspect", folder=tmp_path, max_s=MAX_S)
    assert not f["unfinished"]
    assert f["faults_total"] >= 15 and len(f["faults"]) >= 8
    device = {k: n for k, n in f["faults"].items() if k in DEVICE_FAULTS}
    assert len(device) >= 3, f["faults"]                  # device faults fired, each kind its own code
    assert f["violations"] == [] and f["records_lost"] == []
    assert f["fail_safe"] == []                           # every device fault: row rejected, PLC no pass
    assert f["in_progress"] == 0 and f["duplicates"] == 0 and f["pass_not_latched"] == []
    assert f["latched"] >= 50


@pytest.mark.timeout(HANG_S)
def test_small_kill_soak_recovers_every_kill(tmp_path):
    f = kill_soak(25, folder=tmp_path, seed=4, fault_rate=0.15, kill_rate=0.3, device_fault_rate=0.15,
                  max_s=MAX_S, part_timeout_s=PART_TIMEOUT_S)
    assert not f["unfinished"] and f["unexpected_exits"] == []
    kills = sum(f["kills"].values())
    assert kills + sum(f["kills_not_reached"].values()) >= 3 and kills >= 1, f["kills"]
    assert f["starts"] == kills + 1                        # one restart per kill, on the same store
    assert f["lease_takeovers"] == kills == f["lease_log_takeovers"] and f["lease_left"] == 0
    assert f["violations"] == [] and f["records_lost"] == [] and f["fail_safe"] == []
    assert f["in_progress"] == 0 and f["duplicates"] == 0 and f["pass_not_latched"] == []


@pytest.mark.timeout(HANG_S)
def test_three_cells_on_one_postgres_database_keep_the_invariant(pg_url, tmp_path):
    """benchmarks/soak.py --cells in small: three stations at once, each a cell of one
    database holding its cell's lease, faults at a high rate; each cell's record checked
    from its PLC's side, the database against the union of the cells."""
    from soaklib.cells import cells_soak

    phases = cells_soak(3, 20, url=pg_url, fault_rate=0.4, seed=3, policy="reinspect", folder=tmp_path,
                        max_s=MAX_S)
    assert len(phases) == 3
    for _, f in phases:
        assert not f["unfinished"] and f["violations"] == [] and f["records_lost"] == []
        assert f["fail_safe"] == [] and f["in_progress"] == 0 and f["duplicates"] == 0
    union = phases[-1][1]["union"]
    assert union["problems"] == [] and set(union["by_cell"]) == {"cell1", "cell2", "cell3"}
    assert union["rows"] == sum(f["rows"] for _, f in phases) == union["report_parts"]


@pytest.mark.timeout(HANG_S)
def test_kill_soak_on_postgres_bridges_results_server_outages(pg_url, tmp_path):
    """The kill/restart soak with its store on PostgreSQL, and the station's sessions ended by
    the server (pg_terminate_backend) at random moments of parts, the station not killed:
    every kill recovered as on SQLite, every outage bridged or its part faulted, nothing lost."""
    from soaklib.cells import pg_database

    with pg_database(pg_url) as (url, outage):
        f = kill_soak(25, folder=tmp_path, seed=5, fault_rate=0.1, kill_rate=0.15, device_fault_rate=0.1,
                      max_s=MAX_S, part_timeout_s=PART_TIMEOUT_S, db_url=url, db_outage=outage,
                      db_outage_rate=0.3)
    assert not f["unfinished"] and f["unexpected_exits"] == []
    assert sum(f["db_outages"].values()) >= 2, f["db_outages"]
    kills = sum(f["kills"].values())
    assert f["starts"] == kills + 1 and f["lease_takeovers"] == kills and f["lease_left"] == 0
    assert f["violations"] == [] and f["records_lost"] == [] and f["fail_safe"] == []
    assert f["in_progress"] == 0 and f["duplicates"] == 0 and f["pass_not_latched"] == []
