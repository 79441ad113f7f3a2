"""The camera model the planner uses: a rectangular sensor behind a thin lens."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from common.limits import MAX_SENSOR_PIXELS, MAX_SENSOR_SIDE_PX
from common.pinhole import pinhole_matrix


@dataclass(frozen=True)
class CameraModel:
    """Sensor and lens.

    pixel_pitch_mm: (rx, ry) horizontal and vertical pixel size (mm).
    width_px, height_px: sensor size in pixels.
    focal_length_mm: lens focal length f.
    image_distance_mm: back nodal point to sensor, d (defaults to f: focus at infinity,
        which is also seed 000's projection u = f C1/(f - C3)).
    f_number: aperture N = f / a (seed 000: f/16): the recipe's stop, the widest the planner uses.
    blur_circle_mm: acceptable blur circle c (default: the smaller pixel side).
    f_stops: the f-numbers the lens can be set to, increasing (the cell's aperture table at every
        controller step: :func:`with_lens_stops`). With them the planner may stop the lens down
        from ``f_number`` to the smallest stop that holds an entity set's depth range in focus
        (planner/optics.py :func:`~planner.optics.lens_stop`); None: the lens stays at
        ``f_number`` (no stopping down; the seeds' fixed aperture).
    """

    pixel_pitch_mm: tuple[float, float]
    width_px: int
    height_px: int
    focal_length_mm: float
    image_distance_mm: float | None = None
    f_number: float = 16.0
    blur_circle_mm: float | None = None
    f_stops: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        rx, ry = self.pixel_pitch_mm
        checks = [
            (rx > 0 and ry > 0, "pixel_pitch_mm", f"must be positive, got {self.pixel_pitch_mm}"),
            (self.width_px > 0 and self.height_px > 0, "width_px/height_px",
             f"must be positive, got {self.width_px} x {self.height_px}"),
            (max(self.width_px, self.height_px) <= MAX_SENSOR_SIDE_PX
             and self.width_px * self.height_px <= MAX_SENSOR_PIXELS, "width_px",
             f"{self.width_px} x {self.height_px} px is above the limit of {MAX_SENSOR_SIDE_PX} px a side "
             f"and {MAX_SENSOR_PIXELS / 1e6:g} MP"),
            (self.focal_length_mm > 0, "focal_length_mm", f"must be positive, got {self.focal_length_mm}"),
            (self.f_number > 0, "f_number", f"must be positive, got {self.f_number}"),
        ]
        if self.f_stops is not None:
            st = np.asarray(self.f_stops, float)
            checks.append((st.ndim == 1 and st.size >= 1 and bool(np.all(np.isfinite(st) & (st > 0)))
                           and bool(np.all(np.diff(st) > 0)), "f_stops",
                           f"must be finite f-numbers > 0, strictly increasing, got {self.f_stops!r}"))
        for ok, fld, why in checks:
            if not ok:
                raise ValueError(f"camera.{fld}: {why}")
        if self.image_distance_mm is not None and self.image_distance_mm < self.focal_length_mm:
            raise ValueError(f"camera.image_distance_mm: must be >= focal length "
                             f"{self.focal_length_mm}, got {self.image_distance_mm}")

    @property
    def d(self) -> float:
        return self.focal_length_mm if self.image_distance_mm is None else self.image_distance_mm

    @property
    def c(self) -> float:
        return min(self.pixel_pitch_mm) if self.blur_circle_mm is None else self.blur_circle_mm

    @property
    def aperture_mm(self) -> float:
        return self.focal_length_mm / self.f_number

    @property
    def sensor_mm(self) -> tuple[float, float]:
        """(width, height) of the sensor in mm."""
        return (self.width_px * self.pixel_pitch_mm[0], self.height_px * self.pixel_pitch_mm[1])

    @property
    def half_extent_mm(self) -> np.ndarray:
        w, h = self.sensor_mm
        return np.array([w / 2.0, h / 2.0])

    def intrinsics(self, image_distance_mm: float | None = None) -> np.ndarray:
        """OpenCV K (3x3) in pixels for image distance d (principal point at the centre)."""
        d = self.d if image_distance_mm is None else image_distance_mm
        return pinhole_matrix(d, self.pixel_pitch_mm, self.width_px, self.height_px)

    def px_from_mm(self, xy_mm: npt.ArrayLike) -> np.ndarray:
        """Sensor mm (relative to the principal point) -> pixel coordinates (OpenCV: centre of
        pixel (0,0) at (0,0)). (..., 2) -> (..., 2)."""
        xy = np.asarray(xy_mm, float)
        rx, ry = self.pixel_pitch_mm
        return np.stack([xy[..., 0] / rx + (self.width_px - 1) / 2.0,
                         xy[..., 1] / ry + (self.height_px - 1) / 2.0], -1)

    def mm_from_px(self, uv_px: npt.ArrayLike) -> np.ndarray:
        uv = np.asarray(uv_px, float)
        rx, ry = self.pixel_pitch_mm
        return np.stack([(uv[..., 0] - (self.width_px - 1) / 2.0) * rx,
                         (uv[..., 1] - (self.height_px - 1) / 2.0) * ry], -1)


def with_lens_stops(camera: CameraModel, lens_tables: dict[str, Any]) -> CameraModel:
    """``camera`` with ``f_stops`` the f-numbers of every controller step of the lens's aperture
    table (``lens_tables``: ``{"focus": [[counts, mm], ...], "aperture": [[step, f_number], ...]}``,
    the cell's ``lens.calibration``; the table's log-linear rule, common/lens_table.py): the stops
    planner/lens_calibration.py lens_command can command, so the planner's stop is the lens's.
    A malformed table raises common.lens_table.LensTableError naming the row."""
    import dataclasses

    from common.lens_table import LensTable
    table = LensTable.from_tables(lens_tables["focus"], lens_tables["aperture"])
    lo, hi = table.aperture_step_range
    stops = tuple(float(v) for v in table.f_number_from_step(np.arange(lo, hi + 1)))
    return dataclasses.replace(camera, f_stops=stops)


def seed_camera() -> CameraModel:
    """The camera of seed 000 sec. 6: 512 x 480 pixels of 0.01 x 0.013 mm, f = 25 mm, f/16."""
    return CameraModel(pixel_pitch_mm=(0.01, 0.013), width_px=512, height_px=480,
                       focal_length_mm=25.0, f_number=16.0)
