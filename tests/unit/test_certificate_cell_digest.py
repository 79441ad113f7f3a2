"""A gauge study's certificate records the cell's measurement sections as they were
(certification.cell_digest, controller/run_setup.py cell_measurement_digest); a run on the same
cell after one of them changed (a recalibrated hand-eye, another camera exposure, a new arm error)
is warned of on a simulated cell and refused before motion on a real one unless
--accept-certificate. Timeouts and the PLC do not count."""
from __future__ import annotations

import copy
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from common.errors import ConfigError
from controller.run_setup import MEASUREMENT_SECTIONS, cell_measurement_digest, check_plan_certificate
from drivers.cell_config import load_cell_config

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config/cells/sim.yaml"
HIL = ROOT / "config/cells/hil.yaml"


def _cell(tmp_path, base: Path, edit=None):
    """A copy of ``base`` (same name), edited; its relative paths kept by writing it beside the original's."""
    doc = yaml.safe_load(base.read_text())
    if edit:
        edit(doc)
    out = tmp_path / base.name
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_cell_config(str(out))


def _plan(cell_cfg, kind="virtual", digest=None):
    block = {"kind": kind, "date": "2026-12-25T14:00:00Z", "n": 10, "cell": cell_cfg.file,
             "cell_name": cell_cfg.name, "cell_digest": digest if digest is not None else
             cell_measurement_digest(cell_cfg)}
    return SimpleNamespace(certification=block)


def test_the_digest_covers_what_measures_and_nothing_else(tmp_path):
    base = cell_measurement_digest(load_cell_config(str(SIM)))
    assert {"camera", "lens.calibration", "tcp_T_cam", "base_T_part", "robot_error"} <= set(base)
    assert set(base) <= set(MEASUREMENT_SECTIONS)
    same = [lambda d: d["camera"].update(capture_timeout_s=9.0), lambda d: d["plc"].update(heartbeat_period_s=2.0),
            lambda d: d["robot"].update(move_timeout_s=99.0), lambda d: d.update(obstacles=[])]
    for edit in same:
        assert cell_measurement_digest(_cell(tmp_path, SIM, edit)) == base
    changed = {"camera": lambda d: d["camera"].update(exposure_us=2500),
               "lens.calibration": lambda d: d["lens"]["calibration"]["focus"][0].__setitem__(1, 251.0),
               "tcp_T_cam": lambda d: d["tcp_T_cam"].__setitem__(2, 60.5),
               "robot_error": lambda d: d["robot_error"].update(translation_sd_mm=0.02)}
    for section, edit in changed.items():
        now = cell_measurement_digest(_cell(tmp_path, SIM, edit))
        assert [k for k in base if base[k] != now.get(k)] == [section], section


def test_a_changed_section_is_warned_of_on_a_simulated_cell(tmp_path):
    sim = load_cell_config(str(SIM))
    plan = _plan(sim)
    assert check_plan_certificate(plan, sim, "p.yaml") == []
    noisier = _cell(tmp_path, SIM, lambda d: d["camera"]["sim"].update(noise_dn=2.0))
    (w,) = check_plan_certificate(plan, noisier, "p.yaml")
    assert w.startswith("WARNING") and "camera changed since the study" in w and "decision uses it" in w


def test_a_changed_section_is_refused_on_a_real_cell_unless_accepted(tmp_path):
    hil = load_cell_config(str(HIL))
    plan = _plan(hil, kind="type1")
    assert check_plan_certificate(plan, hil, "p.yaml") == []
    moved = _cell(tmp_path, HIL, lambda d: d.update(robot_error=dict(d.get("robot_error") or {},
                                                                    translation_sd_mm=0.07)))
    with pytest.raises(ConfigError) as e:
        check_plan_certificate(plan, moved, "p.yaml")
    assert e.value.file == "p.yaml" and e.value.field == "certification.cell_digest"
    assert "robot_error changed since the study" in e.value.reason and "Nothing was moved" in e.value.reason
    (w,) = check_plan_certificate(plan, moved, "p.yaml", accept=True)
    assert "--accept-certificate" in w


def test_a_certificate_without_a_digest_is_not_judged(tmp_path):
    """Certificates written before the digest existed: nothing to compare (no word)."""
    hil = load_cell_config(str(HIL))
    plan = _plan(hil, kind="type1")
    del plan.certification["cell_digest"]
    moved = _cell(tmp_path, HIL, lambda d: d.update(tcp_T_cam=[0.0, 0.0, 61.0, 0.0, 0.0, 0.0]))
    assert check_plan_certificate(copy.deepcopy(plan), moved, "p.yaml") == []
