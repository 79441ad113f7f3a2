"""How old the cell's camera calibration is: the warning ``viper run`` and ``viper check --cell``
print (docs/commissioning.md, "When to recalibrate").

A calibration is due after :data:`MAX_AGE_DAYS` days (a lens knocked, refocused or re-seated
moves its principal point and distortion; half a year is the usual interval for a fixed-focus
machine-vision camera); one dated more than a day ahead of the clock is as untraceable. A
calibration without provenance never gets here: the cell schema refuses it
(camera.calibration.provenance is required). A cell with no calibration measures with the
nominal pinhole, which is not warned about (the simulated cell's camera is ideal).
"""
from __future__ import annotations

import datetime as _dt

MAX_AGE_DAYS = 180


def calibration_warning(cell_cfg, now: _dt.datetime | None = None, max_age_days: float = MAX_AGE_DAYS) -> str | None:
    """One line saying the cell's camera calibration is too old or dated in the future, or None."""
    cal = cell_cfg.camera.calibration
    if cal is None:
        return None
    now = now or _dt.datetime.now(_dt.timezone.utc)
    age = now - cal.date
    when = cal.date.date().isoformat()
    if age > _dt.timedelta(days=max_age_days):
        return (f"viper: warning: {cell_cfg.file}: camera.calibration is {age.days} days old (from {when}; due after "
                f"{max_age_days:g} days): recalibrate with `viper calibrate intrinsics` (docs/commissioning.md)")
    if age < -_dt.timedelta(days=1):
        return (f"viper: warning: {cell_cfg.file}: camera.calibration is dated {when}, in the future: check the "
                f"clock of the machine that calibrated it, and recalibrate")
    return None
