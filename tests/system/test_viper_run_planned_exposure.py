"""`viper plan` + `viper run` with the planned exposure (planner.measurement_noise.exposure: peak,
planner/exposure.py) on the in-process simulated cell: the plan file carries each setting's
exposure scale, the run's rendered images peak near 80 % of full scale with nothing clipped
(the fixed exposure leaves them at about 140 DN), and the part is measured and decided."""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import cv2
import pytest
import yaml

from controller.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.timeout(240)
def test_a_peak_exposure_plan_runs_at_its_planned_levels(tmp_path, capsys):
    rdir = tmp_path / "recipes"
    rdir.mkdir()
    shutil.copy(ROOT / "config" / "parts" / "stepped_block.stl", rdir / "stepped_block.stl")
    text = (ROOT / "config" / "recipes" / "stepped_block.yaml").read_text()
    text = text.replace("../parts/stepped_block.stl", "stepped_block.stl").replace(
        "measurement_noise: {model: edge, floor_px: 0.2}",
        "measurement_noise: {model: edge, floor_px: 0.2, exposure: peak, exposure_scale_max: 20}").replace(
        "objective: min_probability,", "objective: min_probability, stop_down: true,")
    # (the scale bound raised: the f/21 setting needs x 14.4; stop_down: the planner may stop the
    # lens down to hold focus, so the exposures are checked at stops other than the recipe's f/8)
    assert "exposure: peak" in text and "stop_down: true" in text
    recipe = rdir / "stepped_peak.yaml"
    recipe.write_text(text)
    cell = str(ROOT / "config" / "cells" / "sim.yaml")
    plan = tmp_path / "plan.yaml"
    assert main(["plan", str(recipe), "--cell", cell, "-o", str(plan)]) == 0, capsys.readouterr().out
    settings = yaml.safe_load(plan.read_text())["settings"]
    scales = [s["exposure_scale"] for s in settings]
    # each setting's exposure is for the stop its lens is set to (stopped down to hold focus:
    # planner/optics.py lens_stop), the light lost there made up: (N / 8)^2 x the f/8 scale
    from common.lens_table import LensTable
    lens = yaml.safe_load(Path(cell).read_text())["lens"]["calibration"]
    table = LensTable.from_tables(lens["focus"], lens["aperture"])
    stops = [float(table.f_number_from_step(s["aperture_step"])) for s in settings]
    assert [s["exposure_f_number"] for s in settings] == pytest.approx(stops, rel=1e-12)
    assert all(1.3 < k / (n / 8.0) ** 2 < 2.2 for k, n in zip(scales, stops)) and max(stops) > 8.0
    capsys.readouterr()
    code = main(["run", str(recipe), "--cell", cell, "--plan", str(plan), "--parts", "1",
                 "--db", str(tmp_path / "r.db"), "--images", "all", "--image-dir", str(tmp_path / "img")])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    assert re.search(r"against the simulated truth: 1/1 verdicts right, 0 false accept", out), out
    images = sorted((tmp_path / "img").rglob("s*_0.pgm"))
    assert len(images) == len(settings)
    for p, k in zip(images, scales):
        im = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        assert 195 <= int(im.max()) <= 230 and int(im.max()) < 255, (p.name, int(im.max()))   # 204 + noise
        side = json.loads(p.with_suffix(".json").read_text())     # what the camera reported for the frame
        # sim.yaml's exposure_us x scale x (N_read / N)^2: the lens reads back its f-number to 0.1
        # (f/21.1 for the planned f/21.14), the cycle's correction (controller/sequencer/device_steps.py)
        assert side["exposure_us"] == pytest.approx(2000.0 * k, rel=6e-3)
