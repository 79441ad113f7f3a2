"""The truth run (benchmarks/truth_run.py) on 6 parts: ``viper run`` of the stepped block on
the in-process simulated cell with the real renderer and measurement. The parts' size
spread is widened (scale sd 0.004) so that some of the six are truly out of tolerance,
two of them near a limit: no false accept, every part recorded once and done, the
database equal to what the simulated PLC recorded, measured lengths within the plan's
error distribution of the truth."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _truth_run_module():
    spec = importlib.util.spec_from_file_location("truth_run", ROOT / "benchmarks" / "truth_run.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.timeout(300)      # a bound, not a measurement: six parts rendered at 5 MP on a shared machine
def test_truth_run_six_parts_real_renderer(tmp_path):
    tr = _truth_run_module()
    f = tr.truth_run(6, out=tmp_path, scale_sd=0.004, quiet=True)
    text = tr.format_figures(f)
    assert f["exit_code"] == 0 and f["ended_by"] == "done" and f["parts"] == 6, text
    assert f["true_nonconforming"] >= 1, text                  # the test has teeth
    assert f["false_accepts"] == 0, text
    assert f["agree"] == 6 - f["false_reject_count"], text
    # every part recorded once, finished, and the PLC told exactly what the db says
    assert f["db_rows"] == f["db_distinct_ids"] == 6 and not f["db_duplicate_ids"], text
    assert not f["db_not_done"] and f["plc_results"] == 6, text
    assert not f["db_vs_plc_mismatch"] and not f["outcome_vs_db_mismatch"], text
    assert f["failed_measurements"] == 0, text
    # each measured length within 4 planned sd of the truth (the plan's error budget)
    assert all(e["max_abs_z"] < 4.0 for e in f["measurement_error"].values()), text
    # the rule's risks: the exact part-level computation agrees with rule_risks per entity
    for name, m in f["part_risks"]["marginal_false_accept"].items():
        r = f["risks"]["per_entity"][name].false_accept
        assert abs(m - r) <= 0.03 * r + 1e-6, (name, m, r)   # both grids ~1 % off converged
    assert f["binomial_fa"]["consistent"] and f["binomial_fr"]["consistent"], text
