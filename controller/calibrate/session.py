"""The cell during a calibration (``viper calibrate hand-eye`` / ``robot``): built from the cell
config through the driver factory, its robot, lens and camera connected (the PLC is not used),
and closed with the arm sent home whatever happened.

On a cell whose camera is ``sim`` the camera is first replaced by the simulated cell's rendering
of the target (entry point ``viper.sim_cell`` ``wire_calibration``, sim/charuco_views.py), as
``viper run`` does for parts; everything after that is the same code as on a real cell.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

import numpy as np

from common.charuco import Target
from common.transforms import matrix_from_pose6


def _wire_sim(cell, cell_cfg, target: Target, fixture_T_target: np.ndarray) -> None:
    from importlib.metadata import entry_points

    wiring = [ep for ep in entry_points(group="viper.sim_cell") if ep.name == "wire_calibration"]
    if not wiring:
        raise ValueError("camera.backend: a sim camera needs the simulated cell (package sim), which is not installed")
    wiring[0].load()(cell, cell_cfg, target=target, fixture_T_target=fixture_T_target)


@contextmanager
def calibration_cell(cell_cfg, target: Target, fixture_T_target: np.ndarray,
                     speed_mm_s: float = 100.0, acceleration_mm_s2: float = 500.0) -> Iterator:
    """The connected cell (module doc); on leaving, the arm moves to ``home_pose`` and every
    device is closed (a failing home move does not keep the devices open)."""
    from drivers.factory import build_cell

    cell = build_cell(cell_cfg)
    try:
        if cell_cfg.camera.backend == "sim":
            _wire_sim(cell, cell_cfg, target, fixture_T_target)
        for dev in (cell.robot, cell.lens, cell.camera):
            dev.connect()
        yield cell
    finally:
        try:
            if cell.robot.state().ready:
                cell.robot.move_to(matrix_from_pose6(cell_cfg.home_pose), speed_mm_s, acceleration_mm_s2,
                                   float(cell_cfg.robot.move_timeout_s))
        finally:
            cell.close()
