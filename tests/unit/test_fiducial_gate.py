"""controller/run_setup.py check_plan_fiducials: a plan whose budget takes the camera pose from the
fixture's markers runs only on a cell that has them (elsewhere the arm's error, which its
distributions leave out, would be in every length: false accepts)."""
from __future__ import annotations

from pathlib import Path

import pytest

from common.errors import ConfigError
from controller.plan_model import Plan
from controller.run_setup import check_plan_fiducials
from drivers.cell_config import load_cell_config

ROOT = Path(__file__).resolve().parents[2]
FID_PLAN = ROOT / "config/plans/sim_fiducial/stepped_block.yaml"


def test_a_fiducial_plan_is_refused_on_a_cell_without_markers():
    plan = Plan.load(str(FID_PLAN))
    with pytest.raises(ConfigError, match="no fiducials: section") as e:
        check_plan_fiducials(plan, load_cell_config(str(ROOT / "config/cells/sim.yaml")), str(FID_PLAN))
    assert e.value.file == str(FID_PLAN) and e.value.field.startswith("model.capability")
    check_plan_fiducials(plan, load_cell_config(str(ROOT / "config/cells/sim_fiducial.yaml")), str(FID_PLAN))


def test_a_plan_without_the_marker_term_runs_anywhere():
    plan = Plan.load(str(ROOT / "config/plans/stepped_block.yaml"))
    check_plan_fiducials(plan, load_cell_config(str(ROOT / "config/cells/sim.yaml")), "p.yaml")


def _moved_marker_cell(tmp_path):
    """sim_fiducial.yaml with marker 2 moved 1 mm along x (nothing else changed)."""
    text = (ROOT / "config/cells/sim_fiducial.yaml").read_text()
    old = "- {id: 2, size_mm: 25, pose: [150, -55, 0, 0, 0, 0]}"
    assert text.count(old) == 1
    path = tmp_path / "sim_fiducial_moved.yaml"
    path.write_text(text.replace(old, "- {id: 2, size_mm: 25, pose: [151, -55, 0, 0, 0, 0]}"))
    return load_cell_config(str(path))


def test_a_fiducial_plan_runs_only_on_the_markers_it_was_planned_with(tmp_path):
    plan = Plan.load(str(FID_PLAN))
    here = load_cell_config(str(ROOT / "config/cells/sim_fiducial.yaml"))
    from controller.measure.fiducial_pose import Fiducials
    assert plan.model["fiducials_digest"] == Fiducials.from_section(here.raw["fiducials"]).digest()
    check_plan_fiducials(plan, here, str(FID_PLAN))
    for cell in (_moved_marker_cell(tmp_path), load_cell_config(str(ROOT / "config/cells/sim_fiducial_pocket.yaml"))):
        with pytest.raises(ConfigError, match="re-plan it for this cell") as e:
            check_plan_fiducials(plan, cell, str(FID_PLAN))
        assert e.value.field == "model.fiducials_digest" and plan.model["fiducials_digest"] in str(e.value)


def test_a_fiducial_plan_that_does_not_record_its_markers_is_refused():
    plan = Plan.load(str(FID_PLAN))
    del plan.model["fiducials_digest"]
    with pytest.raises(ConfigError, match="does not record which") as e:
        check_plan_fiducials(plan, load_cell_config(str(ROOT / "config/cells/sim_fiducial.yaml")), str(FID_PLAN))
    assert e.value.field == "model.fiducials_digest"
