"""Plain data the planner works on (no I/O: the YAML loader is controller/recipe.py)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from common.limits import THRESHOLD_RANGE
from planner.camera import CameraModel


@dataclass(frozen=True)
class Entity:
    """A line entity to gauge: endpoints a, b in the part frame (mm)."""

    name: str
    a: np.ndarray
    b: np.ndarray
    nominal_mm: float
    tolerance_mm: float

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(np.asarray(self.b) - np.asarray(self.a)))


@dataclass(frozen=True)
class PoseError:
    """Robot positioning error as seeds 000/001 model it: independent zero-mean Gaussian
    translations (dx, dy, dz) and rotations (dpsi about x, dtheta about y, dphi about z) of
    the camera, in the camera frame, about the image-plane centre (seed 000 eqs. 2-3)."""

    translation_var_mm2: tuple[float, float, float] = (0.03, 0.03, 0.03)
    rotation_var_rad2: tuple[float, float, float] = (0.0003, 0.0003, 0.0003)

    def __post_init__(self) -> None:
        for fld in ("translation_var_mm2", "rotation_var_rad2"):
            v = np.asarray(getattr(self, fld), float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"robot_error.{fld}: must be three finite variances >= 0, got {getattr(self, fld)}")

    @property
    def covariance6(self) -> np.ndarray:
        """Covariance of (dpsi, dtheta, dphi, dx, dy, dz), the order of seed 000 eq. (7)."""
        rv = self.rotation_var_rad2
        tv = self.translation_var_mm2
        return np.diag([rv[0], rv[1], rv[2], tv[0], tv[1], tv[2]])


@dataclass(frozen=True)
class MeasurementNoise:
    """How endpoints are localised in the image.

    ``pixel``: whole-pixel localisation (seed 000 eqs. 18-20, 37: triangular length error
    per axis, variance r^2/6). ``subpixel``: Gaussian noise of ``sigma_px`` per endpoint
    coordinate (to be calibrated by the edge-measurement benchmark)."""

    model: str = "pixel"
    sigma_px: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in ("pixel", "subpixel"):
            raise ValueError(f"planner.measurement_noise.model: must be 'pixel' or 'subpixel', got {self.model!r}")
        if not (np.isfinite(self.sigma_px) and self.sigma_px >= 0):
            raise ValueError(f"planner.measurement_noise.sigma_px: must be >= 0, got {self.sigma_px}")


@dataclass(frozen=True)
class Requirements:
    accuracy: float = 0.98                 # dL = (1 - accuracy) L, seed 000 eq. (40)
    probability_threshold: float = 0.95
    min_feature_mm: float = 1.0            # l of seed 000 eq. (26)
    min_image_length_mm: float | None = None  # w of eq. (26); default: pixel diagonal
    min_edge_contrast: float = 0.0         # radiance difference across an edge (planner.contrast); 0: off

    def __post_init__(self) -> None:
        if not (0.0 < self.accuracy < 1.0):
            raise ValueError(f"requirements.accuracy: must be in (0, 1), got {self.accuracy}")
        lo, hi = THRESHOLD_RANGE            # the one range (common/limits.py), as the recipe checks it
        if not (lo < self.probability_threshold < hi):
            raise ValueError(f"requirements.probability_threshold: must be in ({lo:g}, {hi:g}), "
                             f"got {self.probability_threshold}")
        if not self.min_feature_mm > 0:
            raise ValueError(f"requirements.min_feature_mm: must be > 0, got {self.min_feature_mm}")
        if not (0.0 <= self.min_edge_contrast < 1.0):
            raise ValueError(f"requirements.min_edge_contrast: must be in [0, 1), got {self.min_edge_contrast}")


@dataclass(frozen=True)
class PlannerOptions:
    model: str = "default"                 # default | paper | montecarlo
    measurement_noise: MeasurementNoise = field(default_factory=MeasurementNoise)
    objective: str = "min_probability"     # min_probability | total_mse | sum_probability
    optimizer: str = "default"
    seed: int = 0


@dataclass(frozen=True)
class Recipe:
    name: str
    entities: tuple[Entity, ...]
    camera: CameraModel
    pose_error: PoseError
    requirements: Requirements
    planner: PlannerOptions
    mesh_path: str | None = None           # absolute path of the part mesh, if any
    mesh_vertices: np.ndarray | None = None
    mesh_faces: np.ndarray | None = None
    source: str = ""                       # file the recipe came from
    digest: str = ""                       # sha256 of the canonical recipe content
    extra: dict[str, Any] = field(default_factory=dict)   # validated sections owned by other modules

    def entity(self, name: str) -> Entity:
        for e in self.entities:
            if e.name == name:
                return e
        raise KeyError(name)

    @property
    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) arrays of shape (k, 3)."""
        return (np.array([e.a for e in self.entities], float).reshape(-1, 3),
                np.array([e.b for e in self.entities], float).reshape(-1, 3))
