"""Exposure per setting (camera.exposure_f_number): before each capture the cycle configures the
camera for the f-number the lens read back, exposure_us x (N / N_ref)^2; a refused exposure is
the part's camera fault. On the fakes of test_cycle_fakes.py."""
from __future__ import annotations

import numpy as np
import pytest

from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from drivers.errors import SetpointOutOfRange
from test_cycle_fakes import FakeCamera, FakeCell, FakeMeasure, make_parts, make_plan_dict


class ExposureCamera(FakeCamera):
    """A fake camera that keeps the exposure it is configured with and refuses above max_us."""

    def __init__(self, rng, max_us=1e6):
        super().__init__(rng)
        self.exposure_us, self.gain_db, self.max_us, self.seen = 2000.0, 1.5, max_us, []

    def configure(self, exposure_us, gain_db):
        if exposure_us > self.max_us:
            raise SetpointOutOfRange(f"ExposureTime {exposure_us:g} is outside the camera's range [20, "
                                     f"{self.max_us:g}]", device="camera")
        self.exposure_us, self.gain_db = exposure_us, gain_db

    def capture(self, timeout=None):
        self.seen.append((self.exposure_us, self.gain_db))
        return super().capture(timeout)


def _run(tmp_path, cfg, max_us=1e6, planned=None):
    rng = np.random.default_rng(0)
    cell = FakeCell(make_parts(2, lambda k: {"width": 25.0, "height": 12.0}), rng)
    cell.camera = ExposureCamera(rng, max_us)
    doc = make_plan_dict()
    for st, (scale, n) in zip(doc["settings"], planned or ()):
        st["exposure_scale"], st["exposure_f_number"] = scale, n
    plan = Plan.from_dict(doc)
    with ResultsStore(tmp_path / "r.db") as store:
        s = run_parts(cell, plan, "sha256:recipe-a", store, FakeMeasure(cell, rng), 2, config=cfg)
        return s, cell, plan, store.parts()


def test_each_capture_at_the_exposure_for_the_lens_f_number(tmp_path):
    cfg = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, exposure_us=2000.0, exposure_f_number=8.0)
    s, cell, plan, _ = _run(tmp_path, cfg)
    assert s.ended_by == "done", s.reason
    f = [cell.lens.f_of_step(st.aperture_step) for st in plan.settings]         # what the lens reads back
    want = [(round(2000.0 * (n / 8.0) ** 2, 1), 1.5) for n in f]
    assert len(set(want)) == len(want) > 1                                      # the settings differ
    assert cell.camera.seen[:len(want)] == want and len(cell.camera.seen) >= 2 * len(want)


def test_without_a_reference_f_number_the_exposure_stays(tmp_path):
    s, cell, _, _ = _run(tmp_path, CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))
    assert s.ended_by == "done" and set(cell.camera.seen) == {(2000.0, 1.5)}


def test_a_refused_exposure_rejects_the_part_as_a_camera_fault(tmp_path):
    cfg = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, exposure_us=2000.0, exposure_f_number=8.0)
    s, cell, _, rows = _run(tmp_path, cfg, max_us=1.0)
    assert s.ended_by == "fault" and "FAULT_CAMERA" in s.reason and "ExposureTime" in s.reason, s.reason
    assert rows[0]["verdict"] == "reject" and rows[0]["result_code"] == int(RC.FAULT_CAMERA)
    assert cell.camera.seen == []                                               # no frame taken


def test_a_planned_exposure_scales_the_cells_exposure_at_the_read_back_f_number(tmp_path):
    """planner/exposure.py: a setting's exposure_scale at exposure_f_number, x the cell's
    camera.exposure_us, corrected to the f-number the lens reads back; it wins over the cell's
    exposure_f_number rule."""
    planned = [(1.5, 8.0), (3.2, 11.0)]
    cfg = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, exposure_us=2000.0, exposure_f_number=8.0,
                      camera_exposure_us=2000.0)
    s, cell, plan, _ = _run(tmp_path, cfg, planned=planned)
    assert s.ended_by == "done", s.reason
    assert [st.exposure for st in plan.settings] == planned
    f = [cell.lens.f_of_step(st.aperture_step) for st in plan.settings]
    want = [(round(2000.0 * k * (n / n0) ** 2, 1), 1.5) for (k, n0), n in zip(planned, f)]
    assert cell.camera.seen[:2] == want and cell.camera.seen[2:4] == want


def test_a_planned_exposure_without_the_cells_exposure_rejects_the_part_before_a_frame(tmp_path):
    s, cell, _, rows = _run(tmp_path, CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2),
                            planned=[(1.5, 8.0), (1.5, 8.0)])
    assert s.ended_by == "fault" and "camera.exposure_us" in s.reason, s.reason
    assert rows[0]["verdict"] == "reject" and cell.camera.seen == []


def test_a_plan_file_with_half_an_exposure_names_the_field():
    from common.errors import ConfigError
    doc = make_plan_dict()
    doc["settings"][0]["exposure_scale"] = 1.5
    with pytest.raises(ConfigError, match=r"settings\[0\]\.exposure_scale"):
        Plan.from_dict(doc)


def test_the_cell_config_gives_the_cycle_its_camera_exposure():
    from types import SimpleNamespace
    cam = SimpleNamespace(exposure_us=2500.0, exposure_f_number=None, capture_timeout_s=None)
    cfg = CycleConfig.from_cell_config(SimpleNamespace(camera=cam))
    assert cfg.camera_exposure_us == 2500.0 and cfg.exposure_f_number is None
