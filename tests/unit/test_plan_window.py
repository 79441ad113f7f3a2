"""`viper plan --window`: settings scheduled around the cell's moving obstacles (seed 002 sec. 3)."""
from pathlib import Path

import pytest
import yaml

from controller.cli import main

ROOT = Path(__file__).resolve().parents[2]
BAR = {"name": "bar", "box": [80, 1400, 60],
       "trajectory": [{"t": 0.0, "pose": [-160, 150, 290, 0, 0, 0]}, {"t": 10.0, "pose": [560, 150, 290, 0, 0, 0]}]}


@pytest.fixture
def cell_with_bar(tmp_path):
    doc = yaml.safe_load((ROOT / "config" / "cells" / "sim.yaml").read_text())
    doc["obstacles"] = [BAR]
    p = tmp_path / "cell.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_moving_bar_window_writes_a_two_setting_schedule(tmp_path, cell_with_bar, capsys):
    out = tmp_path / "plan.yaml"
    code = main(["plan", str(ROOT / "config" / "recipes" / "pocket_block.yaml"), "--cell", str(cell_with_bar),
                 "--window", "0,10", "--min-interval", "1", "--schedule-entities", "floor_right", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    sched = yaml.safe_load(out.read_text())["model"]["schedule"]
    assert sched["complete"]
    assert [(s["t0_s"], s["t1_s"]) for s in sched["settings"]] == [(0.0, 5.0), (5.0, 10.0)]


@pytest.mark.parametrize("argv,needle", [
    (["--window", "0,10", "--min-interval", "0"], "--min-interval"),
    (["--window", "ten"], "--window"),
    (["--window", "0,10", "--schedule-entities", "nope"], "unknown entit"),
])
def test_bad_window_arguments_are_clear_errors(tmp_path, cell_with_bar, capsys, argv, needle):
    out = tmp_path / "plan.yaml"
    code = main(["plan", str(ROOT / "config" / "recipes" / "stepped_block.yaml"), "--cell", str(cell_with_bar),
                 "-o", str(out)] + argv)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and "Traceback" not in err
    assert not out.exists()
