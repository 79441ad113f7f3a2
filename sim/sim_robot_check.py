"""The in-process sim robot's motion check (sim/sim_robot.py ``use_motion_check``): on a cell
with a ``collision:`` section every move the simulated arm is commanded is walked against the
cell's collision model and a contact is a protective stop, as in the UR emulator
(sim/ur_emulator_check.py; docs/motion.md "The emulator's contact stop").

The check is the planner's (planner/collision/contact.py, entry point ``viper.motion_check:
ur``), which sim may not import (tests/unit/test_layers.py): loaded by its entry point, handed
plain values only (the cell config's fields, the part's vertex and face arrays).
:func:`install` is called by the in-process cell's wiring (sim/sim_cell.py ``wire_run``) with
the run's part and the joints the arm starts in: the plan's checked home joints, which the
controller hands over as it hands over the recipe's mesh (an operator puts a real arm there
before a run; `viper sim up --home-joints` does it for the emulator). Without them the arm
starts in the home pose's best free IK branch (the branch a plan's check tries first).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from sim.ur_emulator_check import load_plugin

HOME_TOL_MM = 0.01     # the start joints' flange and the arm's home pose must agree this well


def install(robot, cell_cfg, vertices=None, faces=None, start_joints=None) -> str:
    """Give the in-process arm ``robot`` (a SimRobot) the cell's motion check with the part
    (``vertices``, ``faces``: mm, the part frame; None: no part), starting in ``start_joints``
    (rad; None: the best free branch at its home pose) -> the log line saying what is checked.
    ValueError naming the field for start joints that are not the arm's home pose."""
    if cell_cfg.raw.get("collision") is None:
        return f"motion check: none ({cell_cfg.file} has no collision: section; moves are not checked)"
    values: dict[str, Any] = dict(collision=cell_cfg.raw["collision"], obstacles=cell_cfg.raw.get("obstacles"),
                                  home_pose=cell_cfg.home_pose,
                                  tcp_T_cam=cell_cfg.tcp_T_cam, base_T_part=cell_cfg.base_T_part,
                                  camera_body_mm=cell_cfg.camera_body_mm, ur5e_dh=cell_cfg.ur5e_dh,
                                  joint_limits_rad=cell_cfg.joint_limits_rad, file=cell_cfg.file)
    part = None if vertices is None else (np.asarray(vertices, float), np.asarray(faces, np.int64))
    check = load_plugin()(values, part)
    home = robot.commanded_pose()
    if start_joints is None:
        q, how = check.home_joints(home), "the home pose's best free IK branch"
    else:
        q, how = np.asarray(start_joints, float), "the plan's home joints"
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"model.motion.home_joints_rad: expected 6 finite joint angles, got {start_joints!r}")
        d = float(np.linalg.norm(check.forward_mm(q)[:3, 3] - home[:3, 3]))
        if d > HOME_TOL_MM:
            raise ValueError(f"model.motion.home_joints_rad: the flange at these joints is {d:.2f} mm from the "
                             f"cell's home_pose ({cell_cfg.file}): not this cell's home")
    robot.use_motion_check(check, q)
    return f"motion check: {check.describe()}, from {cell_cfg.file}; the arm starts in {how}"
