"""What the error budget's ``calibration`` term takes from a cell config (issue 17 item 6): the
camera calibration's sd (``camera.calibration.sd``, ``viper calibrate intrinsics``) and the
hand-eye and fixture sd (``hand_eye_calibration.tcp_T_cam_sd`` / ``base_T_part_sd``,
``viper calibrate hand-eye``), as a planner.calibration_term.CalibrationSd. `viper plan`,
`viper run` and `viper plan-batch` read the cell through controller/cli/plan.py planning_cell,
so every plan for the same cell carries the same term."""
from __future__ import annotations

from planner.calibration_term import CalibrationSd


def budget_calibration(cell_cfg) -> CalibrationSd | None:
    """The cell's calibration sd for the budget, or None when the cell has neither a camera
    calibration nor a hand-eye calibration (the term is then 0). The ``hand_eye_calibration``
    section was validated at load (drivers/cell_schema.py HandEyeCalibrationModel)."""
    cam = cell_cfg.camera.calibration
    he = (cell_cfg.raw or {}).get("hand_eye_calibration")
    if cam is None and he is None:
        return None
    return CalibrationSd(camera=cam,
                         tcp_T_cam_sd=None if he is None else tuple(float(v) for v in he["tcp_T_cam_sd"]),
                         base_T_part_sd=None if he is None else tuple(float(v) for v in he["base_T_part_sd"]))
