"""The truth run's per-entity error figures (benchmarks/truthlib/records.py) leave out the readings
the decision rule did not decide on (an imprecise reading re-measured by the guard,
controller.decision.imprecise_reading; a reading whose shared-corner correction had no input) and
count them, and keep every other ok reading."""
from __future__ import annotations

import sqlite3
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from truthlib.records import _database_figures  # noqa: E402


def _db(path, readings):
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE parts (id INTEGER PRIMARY KEY, part_id TEXT, verdict TEXT, result_code INTEGER, "
                "plc_verdict TEXT, plc_result_code INTEGER, plc_part_id TEXT, plc_acked INTEGER)")
    con.execute("CREATE TABLE measurements (id INTEGER PRIMARY KEY, part_row INTEGER, entity TEXT, "
                "setting_index INTEGER, attempt INTEGER, ok INTEGER, length_mm REAL, quality TEXT, "
                "planned_sd_mm REAL, reason TEXT)")
    con.execute("INSERT INTO parts VALUES (1, '1001', 'pass', 0, 'pass', 0, '1001', 1)")
    for i, (length, reason, quality) in enumerate(readings):
        con.execute("INSERT INTO measurements VALUES (?, 1, 'e1', 2, ?, 1, ?, ?, 0.01, ?)",
                    (i + 1, i, length, quality, reason))
    con.commit()
    con.close()


def test_imprecise_and_uncorrected_readings_are_left_out_and_counted(tmp_path):
    rng = np.random.default_rng(3)
    good = list(100.0 + rng.normal(0.0, 0.01, 40))
    readings = [(x, None, "{}") for x in good]
    readings.append((100.0685, "imprecise reading: its fit's length sd 0.0400 mm is 4.0x the certified "
                               "repeat sd 0.0100 mm (limit 2x): not decided on the certificate", "{}"))
    readings.append((100.5, "a neighbour not measured", '{"corner_correction": {"correction_mm": null}}'))
    _db(tmp_path / "r.db", readings)
    supply = SimpleNamespace(true_lengths=lambda pid: {"e1": 100.0})
    cell = SimpleNamespace(plc=SimpleNamespace(feeder=SimpleNamespace(results=[])))
    e = _database_figures(tmp_path / "r.db", supply, cell, [])["measurement_error"]["e1"]
    assert e["n"] == 40 and e["imprecise"] == 1 and e["uncorrected"] == 1
    assert e["sd_mm"] == pytest.approx(float(np.std(np.array(good) - 100.0, ddof=1)))
    assert e["max_abs_z"] < 5                        # the +0.0685 mm reading is not in the figures
