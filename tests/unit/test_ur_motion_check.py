"""The emulated UR controller's motion check (sim/ur_controller.py motion_check, the planner's
planner/collision/contact.py loaded by entry point: docs/motion.md): a commanded move into
contact stops there in a protective stop; the same move unchecked drives through. In process,
instant motion (the wire and `viper sim up`: tests/system/test_ur_contact_stop.py)."""
from __future__ import annotations

import time
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner.collision import CollisionSpec, FixtureBox, build_model
from planner.collision.contact import EmulatorCheck
from planner.collision.links import frames
from planner.collision.model import camera_mesh_tool
from planner.geometry import matrix_from_pose6
from planner.kinematics import Arm, forward
from sim import ur_controller as urc
from sim.pose_error import PoseErrorModel
from sim.ur_dashboard import dashboard_reply
from sim.ur_emulator_check import emulator_args, motion_check

ROOT = Path(__file__).resolve().parents[2]
TCP_T_CAM = matrix_from_pose6([0, 0, 60, 0, 0, 0])
BODY = (60.0, 60.0, 110.0)


def controller(check=None, unlock_delay=0.0):
    ctl = urc.Controller(PoseErrorModel.from_sd(0.0, 0.0), np.random.default_rng(0), time_scale=0.0,
                         unlock_delay=unlock_delay, powered=True, remote=True)
    ctl.motion_check = check
    ctl.load_script("def rtde_control():\nend")
    return ctl


def command(ctl, cmd, p):
    values = {f"input_double_register_{i}": float(x) for i, x in enumerate(p)}
    values.update({"input_double_register_6": 1.0, "input_double_register_7": 2.0,
                   "input_int_register_1": 0, "input_int_register_0": cmd})
    ctl.set_inputs(values)
    ctl.tick()


def test_a_joint_move_into_a_post_stops_at_the_contact_in_a_protective_stop_and_unlocks():
    """A base rotation sweeping the forearm through a post the planner never saw: checked, the
    arm stops where it touches (the post's distance there between 0 and -1 mm, the walk's step
    closer than 1 mm, the walk's finest step; 2 degrees of the base before it, clear), safety bits 2 and 10, the program
    stopped, the dashboard PROTECTIVE_STOP until unlocked (refused for the unlock delay, as on a
    robot); unchecked, it drives through."""
    free = build_model(CollisionSpec(), Arm(), TCP_T_CAM, BODY, np.eye(4), None)
    start = controller().q.copy()
    goal = start + np.array([-1.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    F = frames(start + 0.5 * (goal - start), free.arm)
    p = 0.3 * F[2, :3, 3] + 0.7 * F[3, :3, 3]                          # the forearm half-way round
    post = FixtureBox("post", (40.0, 40.0, 40.0), matrix_from_pose6([p[0], p[1], p[2], 0, 0, 0]))
    m = build_model(CollisionSpec(fixtures=(post,)), free.arm, TCP_T_CAM, BODY, np.eye(4), None)

    ctl = controller(EmulatorCheck(m, None), unlock_delay=0.2)
    command(ctl, urc.CMD_MOVEJ, goal)
    assert ctl.protective_stopped and ctl.runtime_state == urc.RUNTIME_STOPPED
    assert ctl.safety_bits == (1 << urc.SAFETY_PSTOP_BIT) | (1 << urc.SAFETY_STOPPED_DUE_TO_SAFETY_BIT)
    s = float((ctl.q - start)[0] / (goal - start)[0])
    assert 0.05 < s < 0.5                                              # stopped short of the goal
    c = m.clearance(ctl.q)
    assert 0.0 <= c.distance_mm < 1.0 and "post" in c.pair
    assert m.clearance(ctl.q - np.array([-np.radians(2), 0, 0, 0, 0, 0])).distance_mm > 5
    assert dashboard_reply(ctl, "safetystatus") == "Safetystatus: PROTECTIVE_STOP"
    assert dashboard_reply(ctl, "play") == "Failed to execute: play"
    assert dashboard_reply(ctl, "unlock protective stop").startswith("Cannot unlock protective stop until 0.2s")
    time.sleep(0.25)
    assert dashboard_reply(ctl, "unlock protective stop") == "Protective stop releasing"
    assert dashboard_reply(ctl, "safetystatus") == "Safetystatus: NORMAL"
    assert dashboard_reply(ctl, "play") == "Starting program"

    unchecked = controller()
    command(unchecked, urc.CMD_MOVEJ, goal)
    assert not unchecked.protective_stopped
    np.testing.assert_allclose(unchecked.q, goal, atol=1e-12)


def test_a_linear_move_down_onto_the_table_stops_where_the_camera_touches_it():
    """moveL straight down, camera pointing down: the camera body's lowest corner meets the table
    top (z = 0) when the flange is at that corner's height in the tool (closed form); the
    controller stops there (within the walk's 1 mm), its joints the flange pose's."""
    m = build_model(CollisionSpec(table_z_mm=0.0), Arm(), TCP_T_CAM, BODY, np.eye(4), None)
    reach_z = float(camera_mesh_tool(BODY, TCP_T_CAM).vertices[:, 2].max())     # the body's tip, tool z
    ctl = controller(EmulatorCheck(m, None))
    T0 = ctl.T.copy()
    goal = T0.copy()
    goal[2, 3] = 0.05                                                 # flange 50 mm above the table (m)
    assert 1000 * T0[2, 3] > reach_z + 50 and 50 < reach_z
    command(ctl, urc.CMD_MOVEL, list(goal[:3, 3]) + list(urc.rotvec_from_matrix(goal[:3, :3])))
    assert ctl.protective_stopped
    z = 1000 * ctl.T[2, 3]
    assert reach_z <= z <= reach_z + 1.0, (z, reach_z)
    np.testing.assert_allclose(ctl.T[:3, 3] * 1000, [1000 * T0[0, 3], 1000 * T0[1, 3], z], atol=1e-6)
    np.testing.assert_allclose(forward(ctl.q, m.arm)[:3, 3], 1000 * ctl.T[:3, 3], atol=1e-3)


def test_the_check_is_found_by_entry_point_and_built_from_a_cell_file(tmp_path):
    """The emulator's way to the planner's check: the entry point viper.motion_check:ur; a cell
    with a collision section gives the plan's model (its digest), one without none, and the
    emulator's --cell arguments name the model of the section's arm."""
    (ep,) = entry_points(group="viper.motion_check", name="ur")
    assert ep.value == "planner.collision.contact:motion_check"
    cell = ROOT / "config" / "cells" / "sim_motion.yaml"
    plan = yaml.safe_load((ROOT / "config" / "plans" / "sim_motion" / "stepped_block.yaml").read_text())
    check, line = motion_check(str(cell), str(ROOT / "config" / "parts" / "stepped_block.stl"), "UR5e")
    assert check.digest == plan["model"]["motion"]["model_digest"] and check.digest in line
    none, line = motion_check(str(ROOT / "config" / "cells" / "sim.yaml"), None, "UR5e")
    assert none is None and "no collision: section" in line
    with pytest.raises(ValueError, match="--model UR10e"):
        motion_check(str(cell), None, "UR10e")
    from drivers.cell_config import load_cell_config
    raw = yaml.safe_load(cell.read_text())
    raw["collision"]["robot_model"] = "ur10e"
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(raw))
    args, copy = emulator_args(load_cell_config(str(tmp_path / "c.yaml")), "part.stl")
    assert copy is None and args == ["--cell", str(tmp_path / "c.yaml"), "--part-mesh", "part.stl", "--model", "UR10e"]


class Scripted:
    """A motion check that answers every move with one given walk (the controller's branches)."""

    def __init__(self, walk):
        self.walk, self.calls = walk, []

    def movej(self, qa, qb):
        self.calls.append(("movej", qa, qb))
        return self.walk

    def movel(self, qa, Ta, Tb):
        self.calls.append(("movel", qa, Ta, Tb))
        return self.walk


def test_a_clear_linear_move_ends_in_the_checks_joints_and_a_path_it_cannot_follow_stops_the_program():
    from planner.collision.contact import Walk
    from planner.kinematics import solutions_within_limits

    ctl = controller()
    T = ctl.T.copy()
    T[:3, 3] += [0.0, 0.05, -0.05]
    p = list(T[:3, 3]) + list(urc.rotvec_from_matrix(T[:3, :3]))
    branches = solutions_within_limits(_mm(T), Arm())
    other = branches[np.argmax(np.max(np.abs(branches - ctl.q), axis=1))]     # not the nearest branch
    ctl.motion_check = check = Scripted(Walk(True, 1.0, other))
    command(ctl, urc.CMD_MOVEL, p)
    assert check.calls[0][0] == "movel" and not ctl.protective_stopped
    np.testing.assert_allclose(ctl.q, other, atol=1e-12)
    np.testing.assert_allclose(check.calls[0][2][:3, 3], 1000 * controller().T[:3, 3], atol=1e-9)   # mm
    cannot = controller(Scripted(Walk(False, 0.3, ctl.q, "joint 4 jumps 0.8 rad on the line", False)))
    command(cannot, urc.CMD_MOVEL, p)
    assert cannot.runtime_state == urc.RUNTIME_STOPPED and not cannot.protective_stopped
    np.testing.assert_allclose(cannot.q, controller().q, atol=1e-12)                 # never moved


def _mm(T):
    out = np.array(T, float)
    out[:3, 3] *= 1000.0
    return out


def test_the_emulators_copy_of_a_changed_cell_keeps_its_relative_mesh_paths(tmp_path):
    """A cell changed in memory is handed to the emulator as a copy; the copy sits beside the
    cell file, so an obstacle's mesh given relative to the cell file is the same file for the
    emulator (it resolved against /tmp before, motion3's finding); unwritable folder: the
    copy elsewhere with the mesh path made absolute."""
    import os
    import shutil

    from common.errors import ConfigError
    from drivers.cell_config import load_cell_config
    from planner.obstacles import obstacles_from_cell
    from sim.ur_emulator_check import _absolute_meshes

    (tmp_path / "cells").mkdir()
    (tmp_path / "parts").mkdir()
    shutil.copy(ROOT / "config" / "parts" / "stepped_block.stl", tmp_path / "parts" / "bar.stl")
    raw = yaml.safe_load((ROOT / "config" / "cells" / "sim_motion.yaml").read_text())
    raw["obstacles"] = [{"name": "bar", "mesh": "../parts/bar.stl",
                         "trajectory": [{"t": 0.0, "pose": [2000, 2000, 2000, 0, 0, 0]}]}]
    f = tmp_path / "cells" / "c.yaml"
    f.write_text(yaml.safe_dump(raw))
    cell = load_cell_config(str(f))
    cell.raw["plc"]["port"] = 1502                       # changed in memory: a copy is needed
    args, copy = emulator_args(cell, None)
    try:
        assert copy is not None and os.path.dirname(copy) == str(tmp_path / "cells")
        (bar,) = obstacles_from_cell(load_cell_config(copy))   # the emulator's view: the mesh is found
        assert bar.name == "bar" and len(bar.vertices) > 8
    finally:
        os.remove(copy)
    with pytest.raises(ConfigError, match="mesh"):         # what a copy in another folder met
        tmp = tmp_path / "elsewhere.yaml"
        tmp.write_text(yaml.safe_dump(cell.raw))
        obstacles_from_cell(load_cell_config(str(tmp)))
    moved = _absolute_meshes(cell.raw, str(tmp_path / "cells"))
    assert moved["obstacles"][0]["mesh"] == str(tmp_path / "parts" / "bar.stl")
    assert cell.raw["obstacles"][0]["mesh"] == "../parts/bar.stl"       # the original untouched
