"""Progress on the terminal (controller/cli/progress.py): the notice before numba's first
compilation, the planning bar (tqdm), the time left of a run or a study."""
from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

from controller.cli.progress import Eta, PlanningBar, compile_notice

ROOT = Path(__file__).resolve().parents[2]

_PROBE = ("import sys; from controller.cli.progress import compile_notice; "
          "print(compile_notice(sys.argv[1]), compile_notice('report'))")


def _probe(command: str, cache_dir: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    return subprocess.run([sys.executable, "-c", _PROBE, command], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)


def test_a_cold_numba_cache_is_announced_once_before_a_model_command(tmp_path):
    """An empty numba cache (the first command after an install): `viper plan` says on stderr
    that it compiles; `viper report`, which evaluates no model, says nothing."""
    r = _probe("plan", tmp_path / "empty")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "False"]
    assert r.stderr.count("compiling the error model") == 1 and "about 20 s" in r.stderr


def test_no_notice_for_a_command_without_the_model():
    out = io.StringIO()
    assert compile_notice("check", out) is False and out.getvalue() == ""


def test_the_planning_bar_follows_the_planner_and_ends_at_100_percent():
    out = io.StringIO()
    bar = PlanningBar(out, desc="planning small")
    for frac, text in ((0.1, "candidates"), (0.05, "a step back is not a step back"), (0.6, "cover"),
                       (1.0, "done")):
        bar(frac, text)
    text = out.getvalue()
    assert "planning small" in text and "100%" in text and "done" in text
    assert bar.bar.n == 100                          # never past the end, never backwards
    bar.close()                                      # closing twice is harmless


def test_eta_counts_from_the_start_at_the_mean_pace():
    t = iter([10.0, 20.0, 40.0, 70.0])
    eta = Eta(4, clock=lambda: next(t))
    eta.start()
    assert eta.step() == "1/4, 0:10 elapsed, ~0:30 left"
    assert eta.step() == "2/4, 0:30 elapsed, ~0:30 left"
    assert eta.step() == "3/4, 1:00 elapsed, ~0:20 left"
    assert Eta(1, clock=lambda: 4000.0).step() == "1/1, 0:00 elapsed"
