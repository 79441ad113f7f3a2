"""benchmarks/soak.py in small: faults at the PLC boundary at a high rate, the verdict
invariant checked from the PLC's side (the soak itself is a benchmark, run once)."""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import soak  # noqa: E402


def test_small_soak_keeps_the_invariant(tmp_path):
    f = soak.soak(60, fault_rate=0.5, seed=11, policy="reinspect", folder=tmp_path, max_s=90)
    assert not f["unfinished"]
    assert f["faults_total"] >= 15 and len(f["faults"]) >= 5
    assert f["violations"] == [] and f["records_lost"] == []
    assert f["in_progress"] == 0 and f["duplicates"] == 0
    assert f["latched"] >= 50
