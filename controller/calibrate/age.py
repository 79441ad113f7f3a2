"""How old the cell's calibrations are: the warning ``viper run`` and ``viper check --cell``
print (docs/commissioning.md, "When to recalibrate").

The camera calibration is due after :data:`MAX_AGE_DAYS` days (a lens knocked, refocused or
re-seated moves its principal point and distortion; half a year is the usual interval for a
fixed-focus machine-vision camera); the hand-eye and fixture calibration after
:data:`HAND_EYE_MAX_AGE_DAYS` (the camera bracket on the flange and the fixture's location are
mechanical joints that a collision, a tool change or a re-seated fixture moves; a quarter is the
usual re-check interval of a robot cell's frames). One dated more than a day ahead of the clock
is as untraceable. A calibration without provenance never gets here: the cell schema refuses it
(camera.calibration.provenance and hand_eye_calibration.provenance are required). A cell with no
calibration at all measures with the nominal pinhole and the typed frames, which is not warned
about (the simulated cell is exact); a cell whose camera is calibrated but whose frames are not
(no ``hand_eye_calibration``) is: its frames are typed numbers with no provenance.
"""
from __future__ import annotations

import datetime as _dt

MAX_AGE_DAYS = 180
HAND_EYE_MAX_AGE_DAYS = 90


def _aware(v) -> _dt.datetime:
    """The schema-validated date of a raw section (ISO string, date or datetime) -> aware datetime."""
    if isinstance(v, str):
        v = _dt.datetime.fromisoformat(v)
    elif isinstance(v, _dt.date) and not isinstance(v, _dt.datetime):
        v = _dt.datetime(v.year, v.month, v.day)
    return v if v.tzinfo is not None else v.replace(tzinfo=_dt.timezone.utc)


def _age_line(file, section: str, date: _dt.datetime, now: _dt.datetime, max_age_days: float, command: str):
    age = now - date
    when = date.date().isoformat()
    if age > _dt.timedelta(days=max_age_days):
        return (f"viper: warning: {file}: {section} is {age.days} days old (from {when}; due after "
                f"{max_age_days:g} days): recalibrate with `{command}` (docs/commissioning.md)")
    if age < -_dt.timedelta(days=1):
        return (f"viper: warning: {file}: {section} is dated {when}, in the future: check the "
                f"clock of the machine that calibrated it, and recalibrate")
    return None


def hand_eye_warning(cell_cfg, now: _dt.datetime | None = None,
                     max_age_days: float = HAND_EYE_MAX_AGE_DAYS) -> str | None:
    """One line saying the cell's hand-eye calibration is too old, dated in the future, or
    missing on a cell whose camera is calibrated; or None."""
    now = now or _dt.datetime.now(_dt.timezone.utc)
    he = (cell_cfg.raw or {}).get("hand_eye_calibration")
    if he is None:
        if cell_cfg.camera.calibration is None:
            return None
        return (f"viper: warning: {cell_cfg.file}: tcp_T_cam and base_T_part have no hand_eye_calibration "
                f"(typed values, no provenance or sd) while the camera is calibrated: calibrate them with "
                f"`viper calibrate hand-eye --write-cell` (docs/commissioning.md)")
    return _age_line(cell_cfg.file, "hand_eye_calibration", _aware(he["provenance"]["date"]), now, max_age_days,
                     "viper calibrate hand-eye")


def calibration_warning(cell_cfg, now: _dt.datetime | None = None, max_age_days: float = MAX_AGE_DAYS) -> str | None:
    """The lines (one per calibration) saying the cell's camera calibration or its hand-eye
    calibration is too old, dated in the future or missing (:func:`hand_eye_warning`), or None."""
    now = now or _dt.datetime.now(_dt.timezone.utc)
    lines = []
    cal = cell_cfg.camera.calibration
    if cal is not None:
        lines.append(_age_line(cell_cfg.file, "camera.calibration", cal.date, now, max_age_days,
                               "viper calibrate intrinsics"))
    lines.append(hand_eye_warning(cell_cfg, now))
    out = [x for x in lines if x]
    return "\n".join(out) if out else None
