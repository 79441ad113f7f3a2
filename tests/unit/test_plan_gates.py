"""controller/run_setup.py plan_gates: the one set of checks before motion of `viper run --plan`,
`viper check --plan --cell` and `viper study` (review report-newuser findings 1-4, 11): the same
refusal from check as from run's gate; the gauge study's certificate against the cell it was
made on; a small study is warned of."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from common.errors import ConfigError
from controller.cli.main import main
from controller.cli.study import certify_plan_file
from controller.plan_model import Plan
from controller.recipe import load_recipe
from controller.run_setup import (SMALL_STUDY_REPEATS, check_plan_certificate, gate_plan, plan_gates,
                                  sd_upper_factor)
from drivers.cell_config import load_cell_config

ROOT = Path(__file__).resolve().parents[2]
RECIPE = ROOT / "config/recipes/stepped_block.yaml"
PLAN = ROOT / "config/plans/stepped_block.yaml"          # planned for config/cells/sim.yaml
FID_PLAN = ROOT / "config/plans/sim_fiducial/stepped_block.yaml"
SIM = ROOT / "config/cells/sim.yaml"
HIL = ROOT / "config/cells/hil.yaml"                     # real drivers (genicam camera)


def collision_cell(tmp_path) -> Path:
    """sim.yaml (the plan's frames) with sim_motion.yaml's collision: section, renamed."""
    sim = yaml.safe_load(SIM.read_text())
    sim["name"] = "sim_coll"
    sim["collision"] = yaml.safe_load((ROOT / "config/cells/sim_motion.yaml").read_text())["collision"]
    path = tmp_path / "sim_with_collision.yaml"
    path.write_text(yaml.safe_dump(sim, sort_keys=False))
    return path


def certified(tmp_path, kind="virtual", n=10, cell_name="sim", cell="config/cells/sim.yaml") -> Path:
    """PLAN with a certificate of one entity at setting 0 (certify_plan_file, as viper study writes it)."""
    plan = Plan.load(PLAN)
    s = plan.settings[0]
    name = next(iter(s.entities))
    sd = s.entities[name].error.sd_mm
    block = {"kind": kind, "date": "2026-12-25T14:00:00Z", "n": n, "cell": cell, "cell_name": cell_name,
             "certifies": "", "settings": [{"index": s.index, "entities": {name: {
                 "mean_mm": 0.0, "sd_mm": sd, "shared_sd_mm": sd * 0.8, "move_sd_mm": sd * 0.5,
                 "independent_sd_mm": sd * 0.6, "n": n}}}]}
    block["seed" if kind == "virtual" else "reference"] = 0 if kind == "virtual" else {name: 150.0}
    out = tmp_path / f"cert_{kind}_{n}_{cell_name}.yaml"
    certify_plan_file(PLAN, out, block)
    return out


def _check(capsys, *argv):
    capsys.readouterr()
    code = main(["check", str(RECIPE), *map(str, argv)])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return code, cap.err


def _run_gate(plan_path, cell_path, **kw):
    """viper run --plan's gate (controller/cli/run.py calls gate_plan), nothing built or moved."""
    return gate_plan(Plan.load(plan_path), str(plan_path), load_recipe(str(RECIPE)), load_cell_config(str(cell_path)),
                     **kw)


@pytest.mark.parametrize("case", ["collision", "fiducial_plan_on_plain_cell", "plain_plan_on_fiducial_cell"])
def test_check_refuses_what_run_refuses(case, tmp_path, capsys):
    plan, cell, field = {
        "collision": (PLAN, collision_cell(tmp_path), "model.motion"),
        "fiducial_plan_on_plain_cell": (FID_PLAN, SIM, "model.capability"),
        "plain_plan_on_fiducial_cell": (PLAN, ROOT / "config/cells/sim_fiducial.yaml", "model.fiducials_digest"),
    }[case]
    with pytest.raises(ConfigError) as e:
        _run_gate(plan, cell)
    assert e.value.field.startswith(field) and "oved" in e.value.reason
    code, err = _check(capsys, "--cell", cell, "--plan", plan)
    assert code == 2 and f"{plan}: {e.value.field}: {e.value.reason}" in err and ": ok" not in err


def test_a_plan_without_markers_is_refused_on_a_fiducial_cell_with_re_plan():
    cell = load_cell_config(str(ROOT / "config/cells/sim_fiducial.yaml"))
    with pytest.raises(ConfigError, match="re-plan it for this cell") as e:
        plan_gates(Plan.load(PLAN), str(PLAN), load_recipe(str(RECIPE)), cell)
    assert e.value.field == "model.fiducials_digest" and "Nothing was moved" in e.value.reason


def test_check_ok_where_run_starts(capsys):
    _run_gate(PLAN, SIM)
    code, err = _check(capsys, "--cell", SIM, "--plan", PLAN)
    assert code == 0 and "WARNING" not in err


def test_a_virtual_certificate_is_refused_on_a_real_cell_unless_accepted(tmp_path, capsys):
    cert = certified(tmp_path)
    with pytest.raises(ConfigError) as e:
        _run_gate(cert, HIL)
    assert e.value.field == "certification.kind" and "virtual" in e.value.reason
    assert "--accept-certificate" in e.value.reason and "Nothing was moved" in e.value.reason
    code, err = _check(capsys, "--cell", HIL, "--plan", cert)
    assert code == 2 and "certification.kind" in err
    _run_gate(cert, HIL, accept_certificate=True)
    warned = capsys.readouterr().err
    assert "WARNING" in warned and "'sim'" in warned and "hil" in warned
    code, err = _check(capsys, "--cell", HIL, "--plan", cert, "--accept-certificate")
    assert code == 0 and "WARNING" in err


def test_a_type1_certificate_of_another_real_cell_is_refused(tmp_path):
    cert = certified(tmp_path, kind="type1", cell_name="hil_other", cell="config/cells/hil_other.yaml")
    with pytest.raises(ConfigError) as e:
        _run_gate(cert, HIL)
    assert e.value.field == "certification.cell_name" and "'hil_other'" in e.value.reason
    # its own cell: no word (n 10)
    own = certified(tmp_path, kind="type1", cell_name="hil", cell="config/cells/hil.yaml")
    _, warnings = plan_gates(Plan.load(own), str(own), load_recipe(str(RECIPE)), load_cell_config(str(HIL)))
    assert warnings == []


def test_a_certificate_of_another_simulated_cell_is_warned_of(tmp_path, capsys):
    cert = certified(tmp_path, cell_name="sim_motion", cell="config/cells/sim_motion.yaml")
    _, warnings = plan_gates(Plan.load(cert), str(cert), load_recipe(str(RECIPE)), load_cell_config(str(SIM)))
    assert len(warnings) == 1 and warnings[0].startswith("WARNING") and "'sim_motion'" in warnings[0]
    assert "sim (" in warnings[0]
    _, same = plan_gates(Plan.load(certified(tmp_path)), "p", load_recipe(str(RECIPE)), load_cell_config(str(SIM)))
    assert same == []


def test_a_small_study_is_warned_of_at_run(tmp_path):
    cert = certified(tmp_path, n=3)
    _, warnings = plan_gates(Plan.load(cert), str(cert), load_recipe(str(RECIPE)), load_cell_config(str(SIM)))
    assert len(warnings) == 1 and "only 3 repeats" in warnings[0] and "6.3 x" in warnings[0]
    assert check_plan_certificate(SimpleNamespace(certification=None), load_cell_config(str(SIM)), "p") == []


def test_sd_upper_factor_against_the_chi_square_table():
    # 95 % upper bound of sigma / s = sqrt((n - 1) / chi2_0.025(n - 1)); chi2_0.025 table values
    # (Abramowitz & Stegun 26.8): 1 dof 0.000982, 2 dof 0.0506, 9 dof 2.700
    for n, q in ((2, 0.000982), (3, 0.0506), (10, 2.700)):
        assert sd_upper_factor(n) == pytest.approx(((n - 1) / q) ** 0.5, rel=2e-3)
    assert SMALL_STUDY_REPEATS == 10 and sd_upper_factor(SMALL_STUDY_REPEATS) < 2.0


def test_viper_run_accept_certificate_passes_the_gate(tmp_path, capsys, monkeypatch):
    """`viper run --accept-certificate` hands the option to the gate: without it the virtual
    certificate on the real cell is refused (exit 2); with it the run goes on to open its store
    (stopped there by the test, before any device is connected)."""
    import controller.cli.run as run_cmd

    def stop_at_store(*a, **k):
        raise run_cmd.RunRefused("reached the store")
    monkeypatch.setattr(run_cmd, "_open_store", stop_at_store)
    cert = certified(tmp_path)
    argv = ["run", str(RECIPE), "--cell", str(HIL), "--plan", str(cert), "--parts", "1", "--db", str(tmp_path / "r.db")]
    assert main(argv) == 2
    assert "certification.kind" in capsys.readouterr().err
    assert main(argv + ["--accept-certificate"]) == 1
    err = capsys.readouterr().err
    assert "reached the store" in err and "WARNING" in err, err
