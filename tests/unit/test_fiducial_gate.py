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
