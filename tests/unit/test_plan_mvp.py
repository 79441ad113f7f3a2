"""`viper plan --optimizer mvp`: seed 002's viewpoint synthesis as a planner option."""
from pathlib import Path

import yaml

from controller.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


def test_plan_with_the_mvp_optimizer_is_complete(tmp_path, capsys):
    out = tmp_path / "new" / "plan.yaml"          # a missing folder is made when the plan is written
    code = main(["plan", str(ROOT / "config" / "recipes" / "stepped_block.yaml"), "--cell",
                 str(ROOT / "config" / "cells" / "sim.yaml"), "--optimizer", "mvp", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    doc = yaml.safe_load(out.read_text())
    assert doc["model"]["complete"] and doc["settings"]
    assert doc["model"]["optimizer"] == "mvp"
