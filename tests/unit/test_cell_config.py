"""Cell config loading: both shipped cells load; every kind of bad input names file and field."""
from __future__ import annotations

import copy
import os

import numpy as np
import pytest
import yaml

from drivers.cell_config import load_cell_config, parse_cell_config
from drivers.errors import ConfigError
from drivers.factory import build_cell

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HIL = os.path.join(ROOT, "config", "cells", "hil.yaml")
SIM = os.path.join(ROOT, "config", "cells", "sim.yaml")


@pytest.fixture
def raw():
    with open(HIL) as fh:
        return yaml.safe_load(fh)


def test_shipped_cells_load_and_build_without_io():
    for path, backends in ((HIL, ("ur_rtde", "ef232", "genicam", "modbus")), (SIM, ("sim",) * 4)):
        cell = load_cell_config(path)
        assert (cell.robot.backend, cell.lens.backend, cell.camera.backend, cell.plc.backend) == backends
        built = build_cell(cell)
        assert not getattr(built.lens, "connected", False)
        assert not built.plc.connected
    cell = load_cell_config(HIL)
    assert cell.plc.signals["part_id"].width == 2
    assert cell.lens.calibration.focus_count_range == (0, 1520)
    assert cell.raw["lens"]["calibration"]["focus"][0] == [0, 250.0]   # raw dict for other modules
    assert len(cell.home_pose) == 6 and cell.camera.intrinsics.width_px == 2448   # the recipes' 5 MP camera


def parse(raw):
    return parse_cell_config(raw, "cell.yaml")


def expect(raw, field, reason):
    with pytest.raises(ConfigError) as ei:
        parse(raw)
    assert ei.value.file == "cell.yaml"
    assert ei.value.field == field, str(ei.value)
    assert reason in ei.value.reason, str(ei.value)
    return ei.value


def mutate(raw, path, value=None, delete=False):
    d = copy.deepcopy(raw)
    node = d
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = int(keys[-1]) if isinstance(node, list) else keys[-1]
    if delete:
        del node[last]
    else:
        node[last] = value
    return d


@pytest.mark.parametrize("section,value", [("robot", "kuka"), ("lens", "nikon"), ("camera", "gige"),
                                           ("plc", "profinet")])
def test_unknown_backend(raw, section, value):
    expect(mutate(raw, f"{section}.backend", value), f"{section}.backend", "must be one of ")
    expect(mutate(raw, f"{section}.backend", value), f"{section}.backend", f"got '{value}'")


@pytest.mark.parametrize("path", ["robot.host", "lens.port", "plc.host"])
def test_missing_address(raw, path):
    expect(mutate(raw, path, delete=True), path, "missing")


def test_missing_section(raw):
    expect(mutate(raw, "plc", delete=True), "plc", "missing")


def test_overlapping_registers(raw):
    # part_id is a 32-bit input register at 3..4; another signal squeezed in at 4 of the same table
    d = mutate(raw, "plc.signals.extra", {"table": "input_register", "address": 4})
    e = expect(d, "plc.signals.extra.address", "overlaps signal 'part_id'")
    assert "3..4" in e.reason
    d = mutate(raw, "plc.signals.fail", {"table": "coil", "address": 2})
    expect(d, "plc.signals.fail.address", "overlaps signal 'pass'")
    # the handshake's own outputs: the part id echo and the inspection id on the same registers
    d = mutate(raw, "plc.signals.inspection_id", {"table": "holding_register", "address": 2, "width": 2})
    e = expect(d, "plc.signals.inspection_id.address", "overlaps signal 'part_id_out'")
    assert "1..2" in e.reason

def test_same_address_in_different_tables_is_fine(raw):
    d = mutate(raw, "plc.signals.result_code", {"table": "holding_register", "address": 0})
    parse(d)


def test_station_signal_must_be_writable(raw):
    d = mutate(raw, "plc.signals.busy", {"table": "discrete_input", "address": 9})
    expect(d, "plc.signals.busy.table", "must be a coil or holding_register")


def test_missing_handshake_signal(raw):
    expect(mutate(raw, "plc.signals.ack", delete=True), "plc.signals.ack", "missing")


@pytest.mark.parametrize("name,what", [("part_id_out", "the part id echoed with every verdict"),
                                       ("inspection_id", "the inspection id posted with every verdict"),
                                       ("heartbeat", "heartbeat the PLC watches")])
def test_the_verdict_handshake_needs_its_signals(tmp_path, raw, name, what):
    """A register map without a signal the verdict handshake needs: an error naming the
    file and the signal, from load_cell_config as from parse_cell_config."""
    d = mutate(raw, f"plc.signals.{name}", delete=True)
    d["plc"].pop("heartbeat_period_s", None)
    e = expect(d, f"plc.signals.{name}", "missing")
    assert f"needs '{name}'" in e.reason and what in e.reason
    f = tmp_path / "my_cell.yaml"
    f.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError) as ei:
        load_cell_config(f)
    assert str(f) in str(ei.value) and f"plc.signals.{name}" in str(ei.value)


@pytest.mark.parametrize("name,spec,field,reason", [
    ("part_id_out", {"table": "holding_register", "address": 1}, "width", "cannot echo 'part_id' of width 2"),
    ("inspection_id", {"table": "holding_register", "address": 3}, "width", "must be 2"),
    ("part_id_out", {"table": "coil", "address": 7}, "table", "must be a register"),
    ("inspection_id", {"table": "input_register", "address": 7, "width": 2}, "table",
     "must be a coil or holding_register"),
])
def test_handshake_signal_of_the_wrong_kind(raw, name, spec, field, reason):
    expect(mutate(raw, f"plc.signals.{name}", spec), f"plc.signals.{name}.{field}", reason)


def test_repeated_part_id_policy(raw):
    assert parse(raw).plc.repeated_part_id == "reinspect"
    assert parse(mutate(raw, "plc.repeated_part_id", "report_stored")).plc.repeated_part_id == "report_stored"
    assert parse(mutate(raw, "plc.repeated_part_id", delete=True)).plc.repeated_part_id == "reinspect"
    expect(mutate(raw, "plc.repeated_part_id", "ignore"), "plc.repeated_part_id",
           "must be one of reinspect, report_stored, got 'ignore'")


def test_flag_registers_read_as_bools(raw):
    cell = parse(raw)
    sig = cell.plc.signals
    assert sig["start"].table == "input_register" and sig["start"].flag and sig["start"].max_value == 1
    assert not sig["part_id"].flag and not sig["busy"].flag and sig["busy"].boolean


@pytest.mark.parametrize("spec,field,reason", [
    ({"table": "coil", "address": -1}, "address", "must be >= 0, got -1"),
    ({"table": "coil", "address": 70000}, "address", "must be <= 65535, got 70000"),
    ({"table": "coil", "address": 5, "width": 2}, "width", "one bit"),
    ({"table": "relay", "address": 5}, "table", "got 'relay'"),
    ({"table": "coil"}, "address", "missing"),
    ({"table": "coil", "address": 5, "bits": 1}, "bits", "unknown key"),
])
def test_bad_signal_spec(raw, spec, field, reason):
    expect(mutate(raw, "plc.signals.extra", spec), f"plc.signals.extra.{field}", reason)


def test_lens_table_not_monotone(raw):
    d = mutate(raw, "lens.calibration.focus.3", [600, 310.0])
    expect(d, "lens.calibration.focus[3]", "distance_mm 310 breaks monotonicity")


def test_lens_table_beyond_lens_range(raw):
    d = mutate(raw, "lens.calibration.focus.8", [1600, 3000.0])
    expect(d, "lens.calibration.focus", "beyond the simulated lens's focus range 1520")
    d = mutate(raw, "lens.calibration.aperture.8", [70, 32.0])
    expect(d, "lens.calibration.aperture", "beyond the simulated lens's last step 64")


def test_unknown_keys(raw):
    expect(mutate(raw, "lens.baud", 9600), "lens.baud", "unknown key")
    expect(mutate(raw, "colour", "red"), "colour", "unknown key")


def test_unknown_keys_and_values_suggest_the_closest(raw):
    expect(mutate(raw, "lens.baudrat", 9600), "lens.baudrat", "unknown key (did you mean 'baudrate'?)")
    expect(mutate(raw, "pose_tolerence", {}), "pose_tolerence", "did you mean 'pose_tolerance'?")
    expect(mutate(raw, "robot.backend", "ur_rtd"), "robot.backend",
           "must be one of ur_rtde, sim, got 'ur_rtd' (did you mean 'ur_rtde'?)")


@pytest.mark.parametrize("w,h,reason", [(200_000, 200_000, "must be <= 30000"),
                                        (20_000, 20_000, "above the limit of 250 MP")])
def test_sensor_size_is_bounded(raw, w, h, reason):
    expect(mutate(mutate(raw, "camera.intrinsics.width_px", w), "camera.intrinsics.height_px", h),
           "camera.intrinsics.width_px", reason)


@pytest.mark.parametrize("path,value,field,reason", [
    ("home_pose", [1, 2, 3], "home_pose", "list of 6 numbers"),
    ("tcp_T_cam", [0, 0, "x", 0, 0, 0], "tcp_T_cam[2]", "must be a number, got 'x'"),
    ("pose_tolerance.translation_mm", 0, "pose_tolerance.translation_mm", "must be > 0, got 0"),
    ("camera.intrinsics.pixel_pitch_mm", [5.5, 5.5], "camera.intrinsics.pixel_pitch_mm[0]", "in mm"),
    ("camera_body.size_mm", [60, 60, -1], "camera_body.size_mm[2]", "must be > 0, got -1"),
    ("plc.port", 70000, "plc.port", "must be <= 65535, got 70000"),
    ("lens.port", "http://x:1", "lens.port", "unsupported URL scheme"),
    ("lens.port", "socket://localhost", "lens.port", "needs host and port"),
    ("robot.host", "bad host", "robot.host", "not a host"),
    ("robot_error.translation_sd_mm", -1, "robot_error.translation_sd_mm", "must be >= 0, got -1"),
    ("robot_error", {"translation_sd_mm": 1e308}, "robot_error.translation_sd_mm", "must be <= 100"),
    ("robot_error", {"seed": 1e308}, "robot_error.seed", "must be <= 4294967295"),
    ("obstacles", "none", "obstacles", "must be a list"),
    ("camera.gain_db", True, "camera.gain_db", "must be a number, got True"),
    ("camera_body.clearance_mm", -5, "camera_body.clearance_mm", "must be >= 0, got -5"),
    ("joint_limits_rad", {"lower": [0] * 6}, "joint_limits_rad.upper", "missing"),
    ("joint_limits_rad", {"lower": [0] * 5, "upper": [1] * 6}, "joint_limits_rad.lower", "list of 6 numbers"),
    ("joint_limits_rad", {"lower": [0] * 6, "upper": [1, 1, -1, 1, 1, 1]}, "joint_limits_rad.lower[2]", "lower < upper"),
    ("joint_limits_rad", {"lower": [-7] + [0] * 5, "upper": [1] * 6}, "joint_limits_rad.lower[0]", "2 pi"),
])
def test_bad_values(raw, path, value, field, reason):
    expect(mutate(raw, path, value), field, reason)


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_cell_config(tmp_path / "nope.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("robot: [unclosed\n")
    with pytest.raises(ConfigError) as ei:
        load_cell_config(p)
    assert "invalid YAML" in ei.value.reason and ei.value.field.startswith("line")
    p.write_text("")
    with pytest.raises(ConfigError, match="empty"):
        load_cell_config(p)
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="must be a mapping"):
        load_cell_config(p)


def test_replay_source_relative_to_config_file(tmp_path, raw):
    d = mutate(raw, "camera", {"backend": "replay", "source": "recordings/run1",
                               "intrinsics": raw["camera"]["intrinsics"]})
    p = tmp_path / "cells" / "c.yaml"
    p.parent.mkdir()
    p.write_text(yaml.safe_dump(d))
    cell = load_cell_config(p)
    assert cell.camera.source == str(tmp_path / "cells" / "recordings" / "run1")


def test_robot_option_unknown_to_backend(raw):
    d = mutate(raw, "robot.options", {"warp_speed": 9})
    cell = parse(d)
    with pytest.raises(ConfigError) as ei:
        build_cell(cell)
    assert ei.value.field == "robot.options.warp_speed"
    cell = parse(mutate(raw, "robot.options", {"auto_power_o": True}))     # a backend option, misspelt
    with pytest.raises(ConfigError) as ei:
        build_cell(cell)
    assert ei.value.field == "robot.options.auto_power_o" and "(did you mean 'auto_power_on'?)" in ei.value.reason


def test_joint_limits_and_clearance_reach_the_planner(raw):
    """camera_body.clearance_mm and joint_limits_rad: parsed, and `viper plan`'s cell uses them."""
    from planner.kinematics import cell_kinematics_from_config, solutions_within_limits
    d = copy.deepcopy(raw)
    d["camera_body"]["clearance_mm"] = 25.0
    d["joint_limits_rad"] = {"lower": [-3.2, -3.2, -1.2, -3.2, -3.2, -3.2], "upper": [3.2, 3.2, 1.2, 3.2, 3.2, 3.2]}
    c = parse_cell_config(d, "cell.yaml")
    assert c.clearance_mm == 25.0 and c.joint_limits_rad[1][2] == 1.2
    cell = cell_kinematics_from_config(c.home_pose, c.tcp_T_cam, c.base_T_part, c.camera_body_mm, c.ur5e_dh,
                                       joint_limits_rad=c.joint_limits_rad, clearance_mm=c.clearance_mm)
    assert cell.clearance_mm == 25.0
    wide = cell_kinematics_from_config(c.home_pose, c.tcp_T_cam, c.base_T_part, c.camera_body_mm)
    home = cell.home_base_T_tcp
    narrow_sols = solutions_within_limits(home, cell.arm)
    wide_sols = solutions_within_limits(home, wide.arm)
    assert 0 < len(narrow_sols) < len(wide_sols)
    assert (np.abs(narrow_sols[:, 2]) <= 1.2).all() and (np.abs(wide_sols[:, 2]) > 1.2).any()
    # defaults when absent
    plain = parse_cell_config(copy.deepcopy(raw), "cell.yaml")
    assert plain.clearance_mm == 10.0 and plain.joint_limits_rad is None


def test_every_section_problem_is_listed_in_one_pass(raw, tmp_path, capsys):
    from controller.cli.main import main
    from drivers.cell_config import check_cell_config_dict

    d = mutate(raw, "lens.baudrat", 9600)
    d = mutate(d, "camera.gain_db", 99)
    d = mutate(d, "home_pose", [1, 2])
    d = mutate(d, "colour", "red")
    del d["pose_tolerance"]
    cfg, errors = check_cell_config_dict(d, "cell.yaml")
    assert cfg is None
    assert [e.field for e in errors] == ["colour", "pose_tolerance", "lens.baudrat", "camera.gain_db", "home_pose"]
    assert all(e.file == "cell.yaml" for e in errors)
    with pytest.raises(ConfigError, match="colour: unknown key"):
        parse_cell_config(d, "cell.yaml")
    p = tmp_path / "cell.yaml"
    p.write_text(yaml.safe_dump(d))
    recipe = os.path.join(ROOT, "config", "recipes", "stepped_block.yaml")
    assert main(["check", recipe, "--cell", str(p)]) == 2
    err = capsys.readouterr().err
    assert "5 problem(s) found" in err and f"viper: {p}: camera.gain_db: " in err


def test_viper_check_refuses_an_unreachable_home_pose(raw, tmp_path, capsys):
    from controller.cli.main import main

    p = tmp_path / "cell.yaml"
    p.write_text(yaml.safe_dump(mutate(raw, "home_pose", [3000.0, 0.0, 480.0, 0.0, 3.14159, 0.0])))
    recipe = os.path.join(ROOT, "config", "recipes", "stepped_block.yaml")
    assert main(["check", recipe, "--cell", str(p)]) == 2
    assert f"viper: {p}: home_pose: " in capsys.readouterr().err


def test_every_problem_of_one_section_in_one_pass_with_suggestions(raw):
    """The schema lists every problem, several in one section too (the hand-written reader
    stopped at a section's first); misspelt keys and choices get a did-you-mean."""
    from drivers.cell_config import check_cell_config_dict

    d = mutate(raw, "camera.gain_db", -1)
    d = mutate(d, "camera.black_level", 2.5)
    d = mutate(d, "camera.loop", "yes")
    d = mutate(d, "camera.backend", "opencvv")
    d = mutate(d, "plc.signals.busy", {"tabel": "coil", "address": 9})
    d = mutate(d, "plc.retries", 11)
    d = mutate(d, "joint_limits_rad", {"lower": [1] * 6, "upper": [0, 2, 0, 2, 2, 2]})
    cfg, errors = check_cell_config_dict(d, "cell.yaml")
    assert cfg is None
    got = [(e.field, e.reason) for e in errors]
    assert got == [
        ("joint_limits_rad.lower[0]", "joint 1: need -2 pi <= lower < upper <= 2 pi, got [1, 0]"),
        ("joint_limits_rad.lower[2]", "joint 3: need -2 pi <= lower < upper <= 2 pi, got [1, 0]"),
        ("camera.backend", "must be one of opencv, replay, sim, genicam, got 'opencvv' (did you mean 'opencv'?)"),
        ("camera.gain_db", "must be >= 0, got -1"),
        ("camera.black_level", "must be an integer, got 2.5"),
        ("camera.loop", "must be true or false, got 'yes'"),
        ("plc.signals.busy.tabel", "unknown key (did you mean 'table'?) (allowed: address, table, width)"),
        ("plc.signals.busy.table", "missing"),
        ("plc.retries", "must be <= 10, got 11"),
    ], got
    with pytest.raises(ConfigError, match="joint_limits_rad.lower.0.: joint 1"):    # the loader: the first
        parse_cell_config(d, "cell.yaml")


def test_every_handshake_rule_broken_at_once_is_listed(raw):
    from drivers.cell_config import check_cell_config_dict

    d = mutate(raw, "plc.signals.busy", {"table": "discrete_input", "address": 9})
    d = mutate(d, "plc.signals.inspection_id", {"table": "holding_register", "address": 20})
    del d["plc"]["signals"]["ack"]
    d["plc"].pop("host")
    _, errors = check_cell_config_dict(d, "cell.yaml")
    assert [e.field for e in errors] == ["plc.host", "plc.signals.ack", "plc.signals.busy.table",
                                         "plc.signals.inspection_id.width"], errors


def test_an_unknown_plc_signal_is_refused_with_the_closest_name(tmp_path):
    """A signal the handshake does not know (a typo of a real one, or a register nobody reads) is
    refused, naming it and the closest known signal."""
    from pathlib import Path

    text = Path(ROOT, "config", "cells", "sim.yaml").read_text()
    assert "    heartbeat:" in text
    bad = tmp_path / "cell.yaml"
    bad.write_text(text.replace("    heartbeat:", "    heart_beat: {table: coil, address: 40}\n    heartbeat:", 1))
    with pytest.raises(ConfigError) as e:
        load_cell_config(bad)
    assert "plc.signals.heart_beat" in str(e.value) and "did you mean 'heartbeat'" in str(e.value), e.value
