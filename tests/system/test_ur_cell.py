"""The cell path: the hil cell's robot section builds a URRtdeRobot (drivers.factory) that
drives the emulator started with the cell's home pose and positioning error, applied in the
camera frame (tcp_T_cam) as the seeds and the SimRobot of the sim cell apply it."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drivers.cell_config import load_cell_config
from drivers.factory import build_robot
from sim import ur_kinematics as kin
from sim.pose_error import differential_from_poses
from ur_fixtures import ur_emulator  # noqa: F401  (fixture)

HIL = Path(__file__).resolve().parents[2] / "config" / "cells" / "hil.yaml"


def test_hil_cell_robot_against_the_emulator(ur_emulator):
    cfg = load_cell_config(str(HIL))
    err = cfg.robot_error
    csv = lambda v: ",".join(repr(float(x)) for x in v)      # noqa: E731
    emu = ur_emulator("--time-scale", "0", f"--home={csv(cfg.home_pose)}",
                      f"--error-frame={csv(cfg.tcp_T_cam)}",
                      "--translation-sd", str(err["translation_sd_mm"]),
                      "--rotation-sd", str(err["rotation_sd_rad"]), "--seed", str(err["seed"]),
                      "--report", "actual")     # check the error (in the hand-eye frame) on the reported pose
    cfg = dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, host=emu.host))
    robot = build_robot(cfg)
    try:
        robot.connect()
        home = kin.matrix_from_pose_vector(cfg.home_pose)
        np.testing.assert_allclose(robot.pose(), home, atol=1e-6)
        tcp_T_cam = kin.matrix_from_pose_vector(cfg.tcp_T_cam)
        target = home.copy()
        target[:3, 3] += [20.0, -10.0, 5.0]
        d = [differential_from_poses(target, robot.move_to(target, 100.0, 1000.0), tcp_T_cam)
             for _ in range(12)]
        d = np.array(d)
        sd = np.array([err["translation_sd_mm"]] * 3 + [err["rotation_sd_rad"]] * 3)
        # camera-frame differentials of the right size (a loose check; statistics elsewhere)
        assert np.all(d.std(axis=0) > 0.3 * sd) and np.all(d.std(axis=0) < 2.5 * sd)
    finally:
        robot.close()
