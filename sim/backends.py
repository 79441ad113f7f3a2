"""The simulated backends (``sim`` for robot, lens, camera and PLC), registered to the driver
factory through the ``viper.backends`` entry point (pyproject.toml)."""
from __future__ import annotations

from typing import Callable

from drivers.factory import accepted_options


def _pose_error(err: dict):
    """The sim arm's positioning error from the cell's robot_error: random repeatability
    (translation_sd_mm, rotation_sd_rad) plus the per-pose systematic part
    (systematic_translation_sd_mm, systematic_rotation_sd_rad), per axis."""
    from dataclasses import replace

    from sim.pose_error import PoseErrorModel
    m = PoseErrorModel.from_sd(err.get("translation_sd_mm", 0.0), err.get("rotation_sd_rad", 0.0))
    st, sr = float(err.get("systematic_translation_sd_mm", 0.0)), float(err.get("systematic_rotation_sd_rad", 0.0))
    return replace(m, systematic_translation_var=(st * st,) * 3, systematic_rotation_var=(sr * sr,) * 3,
                   systematic_seed=int(err.get("seed", 0)))


def _robot(cfg):
    from sim.sim_robot import SimRobot
    from sim.ur_kinematics import matrix_from_pose_vector

    r = cfg.robot
    err = cfg.robot_error or {}
    kw = dict(name="robot", move_timeout=r.move_timeout_s,
              home=matrix_from_pose_vector(cfg.home_pose),      # mm + rotation vector -> 4x4 (mm)
              tcp_T_frame=matrix_from_pose_vector(cfg.tcp_T_cam),  # error applied in the camera frame (seeds)
              error=_pose_error(err),
              seed=err.get("seed", 0))
    kw.update(r.options)
    return SimRobot(**accepted_options(SimRobot, kw, cfg, "robot.options", r.options))


def _lens(cfg):
    from sim.sim_lens import SimLens

    return SimLens.from_lens_config(cfg.lens)


def _camera(cfg, render: Callable | None = None):
    from sim.sim_camera import SimCamera

    return SimCamera.from_camera_config(cfg.camera, render=render)


def _plc(cfg):
    from sim.sim_plc import SimPlc

    return SimPlc.from_plc_config(cfg.plc)


def register(register_backend: Callable) -> None:
    """Entry point of group ``viper.backends``."""
    register_backend("robot", "sim", _robot)
    register_backend("lens", "sim", _lens)
    register_backend("camera", "sim", _camera)
    register_backend("plc", "sim", _plc)
