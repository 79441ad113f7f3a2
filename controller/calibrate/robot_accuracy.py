"""The arm's accuracy and repeatability at a plan's settings, ISO 9283 style (``viper calibrate robot``).

The ChArUco target lies on the fixture where the part goes. The arm cycles through the plan's
settings ``visits`` times (P1, P2, ..., Pn, P1, ...: ISO 9283's cycle), the lens at each setting's
focus; at every visit two frames are taken and the target's pose in the camera solved by PnP. The
camera's pose error of the visit is the seeds' differential motion (seed 000 eqs. (2)-(3):
cam_T_target' = D cam_T_target) between the pose measured and the one the commanded pose, the
calibrated hand-eye and fixture predict: D = cam_T_target_measured cam_T_target_expected^-1, as
pose6 (dx, dy, dz mm; dpsi, dtheta, dphi rad about the camera's x, y, z).

Per setting:

- systematic (accuracy): the mean of D over the visits (ISO 9283 AP: the distance of the mean
  position from the commanded one, here in the camera frame; it includes the hand-eye and fixture
  calibration's own error, which the budget's systematic part also covers);
- random (repeatability): the sd of D over the visits per component, the camera's own noise
  removed: the two frames of a visit differ by the measurement noise only, so its variance is
  mean((D1 - D2)^2) / 2 and the visits' means carry half of it; ISO 9283 RP = mean(l) + 3 sd(l)
  of the distances l of the visits' positions from their barycentre (with the noise).

D is taken about the target's centre (T_p^-1 D T_p, p the centre in the camera frame), not the
camera's: with a long lens a flat target fixes the image shift well but not how it splits into a
tilt of the camera and a sideways move (sim cell, 25 mm lens at 500 mm, target square on: PnP's tilt
off by up to 8 mrad and the camera-centre translation by 5 mm, frame after frame, for a true
0.03 mm); at the target the translation is the image shift itself, measured to ~0.001 mm. The
tilts (rx, ry) stay as poorly measured and are reported for information only; rz (about the
optical axis) is well measured.

Pooled over the settings: the translation variances per axis, mean over settings of
systematic^2 + random variance, and the repeatability part, the mean random variance. They go
into the recipe's ``robot_error`` (``--write-recipe``: translation_var_mm2 and
repeatability.translation_var_mm2, the error budget's variances, planner/model.py PoseError),
its rotation variances kept: the translation at the target already carries the image shift a tilt
gives, so the budget counts that part twice (conservative).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np

from common.charuco import Target
from common.transforms import invert, pose6_from_matrix
from controller.calibrate.acquire import camera_for_pnp, pnp
from controller.calibrate.intrinsics import detect


@dataclass(frozen=True)
class PoseSetting:
    """A pose to check that is not a plan's setting (``--poses``)."""
    index: int
    base_T_tcp: np.ndarray
    focus_counts: int


class RobotCheckRefused(ValueError):
    """The check cannot give figures; the message says why."""


@dataclass
class SettingAccuracy:
    index: int
    visits: int
    systematic: np.ndarray          # (6,) mean D
    random_sd: np.ndarray           # (6,) sd of D over the visits, measurement noise removed
    measurement_sd: np.ndarray      # (6,) one frame's PnP noise
    ap_mm: float                    # |mean translation|
    rp_mm: float                    # mean(l) + 3 sd(l)


@dataclass
class RobotAccuracy:
    settings: list[SettingAccuracy]
    dropped: list[tuple[str, str]] = field(default_factory=list)

    def variances(self) -> dict[str, Any]:
        """The pooled figures (module doc): ``translation_var_mm2`` and its ``repeatability`` part, in the
        recipe's ``robot_error`` form, and the rotations' as measured (information: see the module doc)."""
        sys2 = np.mean([s.systematic ** 2 for s in self.settings], axis=0)
        rnd = np.mean([s.random_sd ** 2 for s in self.settings], axis=0)
        tot = sys2 + rnd

        def three(v) -> list[float]:
            return [float(f"{x:.4g}") for x in v]
        return {"translation_var_mm2": three(tot[:3]), "repeatability": {"translation_var_mm2": three(rnd[:3])},
                "rotation_var_rad2_measured": three(tot[3:]),
                "rotation_repeatability_var_rad2_measured": three(rnd[3:])}


def differential(measured: np.ndarray, expected: np.ndarray, point: np.ndarray | None = None) -> np.ndarray:
    """Seed 000 eq. (3) read backwards: pose6 of D with cam_T_target_measured = D cam_T_target_expected,
    taken about ``point`` (camera frame, mm; None: the camera's centre): T_p^-1 D T_p."""
    D = np.asarray(measured, float) @ invert(np.asarray(expected, float))
    if point is not None:
        Tp = np.eye(4)
        Tp[:3, 3] = point
        D = invert(Tp) @ D @ Tp
    return pose6_from_matrix(D)


def setting_figures(index: int, D: np.ndarray) -> SettingAccuracy:
    """Figures of one setting from D (visits, 2 frames, 6) (module doc)."""
    Dm = D.mean(axis=1)
    meas_var = np.mean((D[:, 0] - D[:, 1]) ** 2, axis=0) / 2.0
    rnd_var = np.clip(Dm.var(axis=0, ddof=1) - meas_var / 2.0, 0.0, None)
    pos = Dm[:, :3]
    lengths = np.linalg.norm(pos - pos.mean(axis=0), axis=1)
    return SettingAccuracy(index, len(Dm), Dm.mean(axis=0), np.sqrt(rnd_var), np.sqrt(meas_var),
                           float(np.linalg.norm(pos.mean(axis=0))), float(lengths.mean() + 3 * lengths.std(ddof=1)))


def _visit(cell, setting, target: Target, det: Any, X: np.ndarray, Y: np.ndarray,
           speed: float, accel: float) -> np.ndarray | str:
    """(2, 6) D of two frames at one visit, or the reason it gives none."""
    table = cell.config.lens.calibration
    cell.lens.set_focus(int(setting.focus_counts))
    K, dist = camera_for_pnp(cell.config.camera, float(table.distance_from_counts(setting.focus_counts)))
    cell.robot.move_to(np.asarray(setting.base_T_tcp, float), speed, accel, float(cell.config.robot.move_timeout_s))
    expected = invert(np.asarray(setting.base_T_tcp, float) @ X) @ Y
    centre = (expected @ np.r_[np.asarray(target.size_mm) / 2.0, 0.0, 1.0])[:3]
    out = []
    for _ in range(2):
        img = cell.camera.capture(timeout=float(cell.config.camera.capture_timeout_s)).image
        found = detect(img if img.dtype == np.uint8 else cv2.convertScaleAbs(img, alpha=255 / 65535), target, det)
        if found is None or len(found[0]) < 8:
            return f"{0 if found is None else len(found[0])} target corners in view (need >= 8)"
        out.append(differential(pnp(found[0], found[1], K, dist, guess=expected)[0], expected, centre))
    return np.array(out)


def measure_robot(cell, settings: Sequence, target: Target, tcp_T_cam: np.ndarray, base_T_target: np.ndarray,
                  *, visits: int = 10, speed_mm_s: float = 250.0, acceleration_mm_s2: float = 1200.0) -> RobotAccuracy:
    """Cycle ``visits`` times through ``settings`` (plan Settings: base_T_tcp, focus_counts) on the
    connected ``cell``; a setting whose first visit does not see the target is dropped with the reason."""
    if visits < 3:
        raise RobotCheckRefused(f"--visits {visits}: need >= 3 visits per setting for a repeatability")
    det: Any = cv2.aruco.CharucoDetector(target.board())
    cell.lens.initialize()
    live = {s.index: s for s in settings}
    D: dict[int, list] = {i: [] for i in live}
    dropped: list[tuple[str, str]] = []
    for _ in range(visits):
        for i in list(live):
            r = _visit(cell, live[i], target, det, tcp_T_cam, base_T_target, speed_mm_s, acceleration_mm_s2)
            if isinstance(r, str):
                dropped.append((f"setting {i}", r))
                del live[i]
                continue
            D[i].append(r)
    if not live:
        raise RobotCheckRefused("the target was not seen at any setting (" + "; ".join(f"{n}: {w}" for n, w in dropped[:3])
                                + "): place it on the fixture where the part goes")
    return RobotAccuracy([setting_figures(i, np.array(D[i])) for i in live], dropped)


def robot_record(acc: RobotAccuracy, args: Any = None) -> dict[str, Any]:
    """The result file's record: per setting figures, the pooled robot_error, the provenance."""
    import datetime as _dt

    def six(v) -> list[float]:
        return [float(f"{x:.5g}") for x in v]
    return {"robot_error": acc.variances(),
            "settings": [{"index": s.index, "visits": s.visits, "ap_mm": round(s.ap_mm, 5), "rp_mm": round(s.rp_mm, 5),
                          "systematic": six(s.systematic), "random_sd": six(s.random_sd),
                          "measurement_sd": six(s.measurement_sd)} for s in acc.settings],
            "provenance": {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                           "method": "ISO 9283-style cycle, ChArUco PnP, camera-frame differential (seed 000 eq. 3)",
                           "cell": getattr(args, "cell", None), "plan": getattr(args, "plan", None),
                           "dropped": [{"name": n, "why": w} for n, w in acc.dropped]}}


def write_recipe(path: str, measured: dict, date: str) -> None:
    """Set the translation variances (total and repeatability) of the recipe's one-line top-level
    ``robot_error: {...}`` to the measured ones, its rotation variances kept; ValueError naming the
    file when there is no such line or the result would not be a valid robot_error."""
    import os
    import re
    import tempfile

    import yaml

    from planner.model import PoseError

    with open(path, encoding="utf-8") as fh:
        lines = fh.read().splitlines(keepends=True)
    hits = [i for i, ln in enumerate(lines) if re.match(r"robot_error\s*:\s*\{.*\}\s*(#.*)?$", ln.rstrip("\n"))]
    if len(hits) != 1:
        raise ValueError(f"{path}: robot_error: no one-line 'robot_error: {{...}}' to edit; nothing written: set "
                         "translation_var_mm2 and repeatability.translation_var_mm2 by hand from the result file")
    old = yaml.safe_load(lines[hits[0]])["robot_error"]
    new = dict(old, translation_var_mm2=measured["translation_var_mm2"])
    new["repeatability"] = dict(old.get("repeatability") or {},
                                translation_var_mm2=measured["repeatability"]["translation_var_mm2"])
    try:
        rep = new["repeatability"]
        PoseError(tuple(new["translation_var_mm2"]), tuple(new["rotation_var_rad2"]), tuple(rep["translation_var_mm2"]),
                  tuple(rep["rotation_var_rad2"]) if rep.get("rotation_var_rad2") else None)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: robot_error: the measured variances would not be valid ({exc}); nothing written")
    lines[hits[0]] = f"robot_error: {_flow(new)}   # translation measured by viper calibrate robot {date}\n"
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".yaml")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write("".join(lines))
    os.replace(tmp, path)


def _flow(v: Any) -> str:
    """YAML flow text of a mapping of lists of numbers; floats with a mantissa point (PyYAML reads
    ``1e-08`` as a string, ``1.0e-08`` as a number)."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_flow(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_flow(x) for x in v) + "]"
    text = repr(float(v))
    mant, e, exp = text.partition("e")
    return (mant if "." in mant else mant + ".0") + (e + exp if e else "")
