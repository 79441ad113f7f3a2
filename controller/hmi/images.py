"""The images the page shows: a setting's image with its measured edges drawn.

The drawing is controller/measure/overlay.py's :func:`draw_overlay` (the one overlay: fitted
edges and endpoints, labels that do not overlap, lengths in mm, reasons), given each look as
the page means it, by its decision:

- accept: the measured edge, green, with its length in mm (and px);
- reject: the measured edge, red, labelled with its length in mm and P(conform);
- undecided (re-measure): the measured edge and its label amber, labelled "undecided";
- failed: red at the edge the plan predicted, labelled with the measurement's reason.

Two sources: :class:`LastImages`, a subscriber of the run's document stream, keeps the last
frame of each setting (a ``descriptor`` carries the frame in process) and the looks measured
on it (``event`` documents), so the run screen shows them as the part progresses; and the
stored images of a recorded part (the store's ``image_ref``: PGM/PPM files under its image
folder, written by the store's image policy), drawn from the part's recorded measurements
(:func:`stored_overlay`).
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

AMBER = (0, 170, 255)          # BGR


@dataclass
class _Result:
    """What draw_overlay reads of a measurement (controller/measure/records.py's fields)."""
    ok: bool
    length_mm: float
    length_px: float
    reason: str | None
    quality: dict


@dataclass
class _Target:
    name: str
    p1_px: tuple
    p2_px: tuple


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _measured(q: dict) -> tuple | None:
    p1, p2 = q.get("p1_px"), q.get("p2_px")
    if p1 is None or p2 is None:
        return None
    pts = (tuple(_num(v) for v in p1), tuple(_num(v) for v in p2))
    return pts if all(math.isfinite(v) for p in pts for v in p) else None


def look_label(look: dict) -> tuple[_Result, tuple | None]:
    """One look (a measurement record's fields) -> (what draw_overlay draws, the measured
    segment or None). The decision picks the colour (module doc)."""
    q = dict(look.get("quality") or {})
    seg = _measured(q)
    decision, mm, p = look.get("decision"), _num(look.get("length_mm")), _num(look.get("p_conform"))
    if decision == "accept" and seg is not None:
        return _Result(True, mm, _num(look.get("length_px")), None, q), seg
    if decision in ("reject", "undecided") and seg is not None:
        word = "rejected" if decision == "reject" else "undecided"
        return _Result(False, mm, math.nan, f"{word} {mm:.3f} mm, P(conform) {p:.3f}", q), seg
    reason = look.get("reason") or f"{decision or 'failed'}: no reason recorded"
    return _Result(False, mm, math.nan, reason, q), None


def draw_looks(image, looks: list[dict], predicted: list) -> np.ndarray:
    """The image (BGR uint8) with every look drawn by draw_overlay; ``predicted``: the plan's
    EdgeTargets of the setting (where a failed look's edge should have been)."""
    from controller.measure.overlay import draw_overlay

    where = {t.name: (tuple(t.p1_px), tuple(t.p2_px)) for t in predicted}
    nowhere = ((math.nan, math.nan), (math.nan, math.nan))     # draw_overlay lists it top-left
    results, targets, amber = {}, [], {}
    for look in looks:
        name = look["entity"]
        res, seg = look_label(look)
        p1, p2 = seg or where.get(name) or nowhere      # a failed edge is drawn at its target's points
        results[name] = res
        targets.append(_Target(name, tuple(p1), tuple(p2)))
        if look.get("decision") == "undecided" and seg is not None:
            amber[name] = AMBER                         # edge and label amber
    return draw_overlay(image, results, targets, edge_colours=amber)


class SettingGeometry:
    """Where the plan predicts each entity in a setting's image, and the image as the
    measurement saw it (undistorted with the cell's camera calibration, when it has one): the
    pose and lens arithmetic of controller/measure/engine.py:make_measure, for drawing only."""

    def __init__(self, plan, recipe, cell_cfg):
        from controller.measure.calibrated import CalibratedCamera
        from planner.geometry import matrix_from_pose6

        self.plan, self.camera = plan, recipe.camera
        self.ents = [(e.name, np.asarray(e.a, float), np.asarray(e.b, float)) for e in recipe.entities]
        self.tcp_T_cam = matrix_from_pose6(np.asarray(cell_cfg.tcp_T_cam, float))
        self.base_T_part = matrix_from_pose6(np.asarray(cell_cfg.base_T_part, float))
        self.lens = cell_cfg.lens.calibration
        cal = cell_cfg.camera.calibration
        size = (self.camera.width_px, self.camera.height_px)
        self.cal = CalibratedCamera(cal, self.camera.focal_length_mm, size) if cal is not None else None

    def _K(self, setting) -> np.ndarray:
        from controller.measure.calibrated import thin_lens_image_distance

        d = thin_lens_image_distance(self.camera.focal_length_mm,
                                     float(self.lens.distance_from_counts(setting.focus_counts)))
        return self.camera.intrinsics(d) if self.cal is None else self.cal.intrinsics(d)

    def targets(self, index: int, names: list) -> list:
        from controller.measure.engine import plan_targets
        from planner.geometry import invert

        st = self.plan.settings[index]
        cam_T_part = invert(np.asarray(st.base_T_tcp, float) @ self.tcp_T_cam) @ self.base_T_part
        shape = (self.camera.height_px, self.camera.width_px)
        return plan_targets(self.ents, list(names), cam_T_part, self._K(st), shape)

    def image(self, index: int, image: np.ndarray) -> np.ndarray:
        if self.cal is None:
            return image
        return self.cal.undistort(image, self._K(self.plan.settings[index]))

    def draw(self, index: int, image, looks: list[dict]) -> bytes:
        """The setting's image with ``looks`` drawn, as JPEG."""
        predicted = self.targets(index, [m["entity"] for m in looks]) if looks else []
        return jpeg(draw_looks(self.image(index, np.asarray(image)), looks, predicted))


JPEG_QUALITY = 90       # a 2448 x 2048 drawing: ~0.25 MB (PNG: ~3 MB and 4x the time)


def jpeg(image: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError("cannot encode the drawing as JPEG")
    return buf.tobytes()


@dataclass
class _Shot:
    part_id: str
    attempt: int
    frame: Any
    uid: str
    looks: dict = field(default_factory=dict)
    version: int = 0


class LastImages:
    """Dispatcher subscriber: per setting, its last frame and the looks measured on it, drawn
    on request (cached until a look changes it). Thread-safe (the run thread writes)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._shots: dict[int, _Shot] = {}
        self._by_uid: dict[str, int] = {}
        self._part_id = ""
        self._geometry: SettingGeometry | None = None
        self._cache: dict[int, tuple[int, bytes]] = {}
        self._version = 0

    def set_geometry(self, geometry: SettingGeometry | None) -> None:
        """A new selection (its plan's geometry); the images of the old one go."""
        with self._lock:
            self._geometry = geometry
            self._shots, self._by_uid, self._cache = {}, {}, {}

    def __call__(self, doc: dict) -> None:
        kind = doc["type"]
        with self._lock:
            if kind == "start":
                self._part_id = str(doc.get("part_id"))
            elif kind == "descriptor" and doc.get("frame") is not None:
                self._version += 1
                i = int(doc["setting_index"])
                self._shots[i] = _Shot(self._part_id, int(doc.get("attempt") or 0), doc["frame"], doc["uid"],
                                       version=self._version)
                self._by_uid = {s.uid: k for k, s in self._shots.items()}
            elif kind == "event":
                at = self._by_uid.get(doc.get("descriptor") or "")
                if at is not None:
                    self._version += 1
                    data = doc["data"]
                    self._shots[at].looks[data["entity"]] = data
                    self._shots[at].version = self._version

    def describe(self) -> list[dict]:
        """Per setting with an image: its key (changes when the drawing would), part, look."""
        with self._lock:
            return [{"setting": i, "version": s.version, "part_id": s.part_id, "attempt": s.attempt,
                     "looks": len(s.looks)} for i, s in sorted(self._shots.items())]

    def jpeg(self, setting: int) -> bytes | None:
        with self._lock:
            shot = self._shots.get(setting)
            if shot is None:
                return None
            hit = self._cache.get(setting)
            if hit is not None and hit[0] == shot.version:
                return hit[1]
            looks, version, frame, geo = list(shot.looks.values()), shot.version, shot.frame, self._geometry
        image = np.asarray(getattr(frame, "image", frame))
        data = geo.draw(setting, image, looks) if geo is not None else jpeg(draw_looks(image, looks, []))
        with self._lock:
            self._cache[setting] = (version, data)
        return data


def stored_images(looks: list[dict]) -> list[dict]:
    """A recorded part's stored images: one per (setting, attempt) with an image_ref."""
    seen: dict[tuple[int, int], dict] = {}
    for m in looks:
        if m.get("image_ref"):
            key = (int(m["setting_index"]), int(m["attempt"]))
            seen.setdefault(key, {"setting": key[0], "attempt": key[1], "entities": []})["entities"].append(m["entity"])
    return [seen[k] for k in sorted(seen)]


def stored_overlay(image_dir: Path, looks: list[dict], setting: int, attempt: int,
                   geometry: SettingGeometry | None) -> bytes | None:
    """The stored image of (setting, attempt) with that acquisition's looks drawn; None: no
    such image (not kept by the image policy, or its file is gone)."""
    import cv2

    mine = [m for m in looks if int(m["setting_index"]) == setting and int(m["attempt"]) == attempt]
    refs = sorted({str(m["image_ref"]) for m in mine if m.get("image_ref")})
    if not refs:
        return None
    path = (image_dir / refs[0]).resolve()
    if image_dir.resolve() not in path.parents:          # a reference outside the image folder: not ours
        return None
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        return None
    if geometry is not None and setting < len(geometry.plan.settings):
        return geometry.draw(setting, image, mine)
    return jpeg(draw_looks(image, mine, []))
