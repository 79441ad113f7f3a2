"""Plain data the planner works on (no I/O: the YAML loader is controller/recipe.py)."""
from __future__ import annotations

from collections.abc import Sequence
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


# UR5e (ISO 9283) pose repeatability +-0.03 mm (about 3 sd): sd 0.01 mm per axis; in rotation
# the same 0.01 mm over a 300 mm lever, sd 3.3e-5 rad (1.1e-9 rad^2).
UR5E_REPEATABILITY_TRANSLATION_VAR_MM2 = (1.0e-4, 1.0e-4, 1.0e-4)
UR5E_REPEATABILITY_ROTATION_VAR_RAD2 = (1.1e-9, 1.1e-9, 1.1e-9)


@dataclass(frozen=True)
class PoseError:
    """Robot positioning error as seeds 000/001 model it: independent zero-mean Gaussian
    translations (dx, dy, dz) and rotations (dpsi about x, dtheta about y, dphi about z) of
    the camera, in the camera frame, about the image-plane centre (seed 000 eqs. 2-3)."""

    translation_var_mm2: tuple[float, float, float] = (0.03, 0.03, 0.03)
    rotation_var_rad2: tuple[float, float, float] = (0.0003, 0.0003, 0.0003)
    # The random (repeatability) part of the totals above, new at every move; the rest is the
    # systematic per-pose part (kinematic model, hand-eye, fixture), the same every time the
    # arm returns to the pose. None: the UR5e-class default (UR5E_REPEATABILITY_*), capped at
    # the totals.
    repeatability_translation_var_mm2: tuple[float, float, float] | None = None
    repeatability_rotation_var_rad2: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for fld in ("translation_var_mm2", "rotation_var_rad2", "repeatability_translation_var_mm2",
                    "repeatability_rotation_var_rad2"):
            if getattr(self, fld) is None:
                continue
            v = np.asarray(getattr(self, fld), float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"robot_error.{fld}: must be three finite variances >= 0, got {getattr(self, fld)}")
        for tot, rep in (("translation_var_mm2", "repeatability_translation_var_mm2"),
                         ("rotation_var_rad2", "repeatability_rotation_var_rad2")):
            if getattr(self, rep) is not None and np.any(np.asarray(getattr(self, rep)) > np.asarray(getattr(self, tot))):
                raise ValueError(f"robot_error.repeatability.{tot}: the random part cannot exceed the total "
                                 f"robot_error.{tot} {list(getattr(self, tot))}, got {list(getattr(self, rep))}")

    @property
    def random(self) -> "PoseError":
        """The repeatability part (drawn anew at every move)."""
        def part(given: tuple[float, float, float] | None, total: tuple[float, float, float],
                 default: tuple[float, float, float]) -> tuple[float, float, float]:
            v = np.minimum(total, default) if given is None else np.asarray(given, float)
            return (float(v[0]), float(v[1]), float(v[2]))
        return PoseError(part(self.repeatability_translation_var_mm2, self.translation_var_mm2,
                              UR5E_REPEATABILITY_TRANSLATION_VAR_MM2),
                         part(self.repeatability_rotation_var_rad2, self.rotation_var_rad2,
                              UR5E_REPEATABILITY_ROTATION_VAR_RAD2))

    @property
    def systematic(self) -> "PoseError":
        """The per-pose systematic part: the totals minus the repeatability."""
        r = self.random

        def diff(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
            return (float(a[0] - b[0]), float(a[1] - b[1]), float(a[2] - b[2]))
        return PoseError(diff(self.translation_var_mm2, r.translation_var_mm2),
                         diff(self.rotation_var_rad2, r.rotation_var_rad2))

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
    # ``edge``: viper's sub-pixel edge fit, sd per setting and entity from the Cramer-Rao bound
    # (planner.error_model.measurement_noise.edge_sigma_px) of the predicted contrast, blur at
    # the setting's focus and f-number, sensor noise and the edge's length in px. sigma_px is
    # then the nominal value the optimizers use; the image formation:
    dn_per_radiance_f8: float = 166.0     # DN per unit radiance at f/8 (the sim cell: 2000 us, 0 dB)
    e_per_dn: float = 47.06               # electrons per DN (shot noise)
    read_noise_e: float = 8.0
    contrast: float = 0.3                 # radiance step where no part mesh predicts it
    floor_px: float = 0.0                 # added in quadrature: what the image model does not hold
    # Exposure per setting (planner/exposure.py): ``fixed`` keeps the cell's exposure_us at
    # every setting (the image darkens with N^2); ``peak`` sets each setting's exposure so the
    # brightest predicted edge side of its entities reaches ``peak_level`` x ``full_scale_dn``,
    # within [exposure_scale_min, exposure_scale_max] x the cell's exposure_us.
    exposure: str = "fixed"
    peak_level: float = 0.8
    full_scale_dn: float = 255.0
    exposure_scale_min: float = 0.1
    exposure_scale_max: float = 10.0

    def __post_init__(self) -> None:
        if self.exposure not in EXPOSURE_POLICIES:
            raise ValueError(f"planner.measurement_noise.exposure: must be one of {', '.join(EXPOSURE_POLICIES)}, "
                             f"got {self.exposure!r}")
        if not (np.isfinite(self.peak_level) and 0.0 < self.peak_level <= 1.0):
            raise ValueError(f"planner.measurement_noise.peak_level: must be in (0, 1], got {self.peak_level}")
        if not (np.isfinite(self.full_scale_dn) and self.full_scale_dn > 0):
            raise ValueError(f"planner.measurement_noise.full_scale_dn: must be > 0, got {self.full_scale_dn}")
        if not (0.0 < self.exposure_scale_min <= self.exposure_scale_max < np.inf):
            raise ValueError("planner.measurement_noise.exposure_scale_min/max: must be 0 < min <= max, got "
                             f"{self.exposure_scale_min}, {self.exposure_scale_max}")
        if self.model not in NOISE_MODELS:
            raise ValueError(f"planner.measurement_noise.model: must be one of {', '.join(NOISE_MODELS)}, "
                             f"got {self.model!r}")
        for fld in ("sigma_px", "floor_px"):
            v = getattr(self, fld)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"planner.measurement_noise.{fld}: must be >= 0, got {v}")
        for fld in ("dn_per_radiance_f8", "e_per_dn", "contrast"):
            v = getattr(self, fld)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"planner.measurement_noise.{fld}: must be > 0, got {v}")
        if not (np.isfinite(self.read_noise_e) and self.read_noise_e >= 0):
            raise ValueError(f"planner.measurement_noise.read_noise_e: must be >= 0, got {self.read_noise_e}")


BASES = ("tolerance", "relative")
NOISE_MODELS = ("pixel", "subpixel", "edge")
EXPOSURE_POLICIES = ("fixed", "peak")
DEFAULT_CAPABILITY = 0.25   # U95 <= tolerance / 4: a test-uncertainty ratio of 4 (docs/planning.md)


@dataclass(frozen=True)
class Requirements:
    """What the plan must certify per entity.

    ``basis`` ``tolerance`` (default): P(|eps| <= capability x tolerance_mm) >= threshold,
    eps the object-length error (mm); with threshold 0.95 that is U95 <= k x tolerance_mm.
    ``relative`` (the seeds'): P(|eps| <= dL) >= threshold with dL = (1 - accuracy) x the
    image length (seed 000 eq. 40), used to reproduce seed 000 Tables 1-2."""

    accuracy: float = 0.98                 # dL = (1 - accuracy) L, seed 000 eq. (40) (relative basis)
    probability_threshold: float = 0.95
    min_feature_mm: float = 1.0            # l of seed 000 eq. (26)
    min_image_length_mm: float | None = None  # w of eq. (26); default: pixel diagonal
    min_edge_contrast: float = 0.0         # radiance difference across an edge (planner.contrast); 0: off
    basis: str = "tolerance"               # tolerance | relative
    capability: float = DEFAULT_CAPABILITY  # k: the requirement is |eps| <= k x tolerance_mm
    # the production spread the predicted false-reject / false-accept rates assume: sd of the
    # true length about nominal, per entity (mm) or recipe-wide as a fraction of the nominal
    process_sd_mm: dict[str, float] | None = None
    process_relative_sd: float | None = None

    def __post_init__(self) -> None:
        if not (0.0 < self.accuracy < 1.0):
            raise ValueError(f"requirements.accuracy: must be in (0, 1), got {self.accuracy}")
        if self.basis not in BASES:
            raise ValueError(f"requirements.basis: must be one of {', '.join(BASES)}, got {self.basis!r}")
        if not (0.0 < self.capability <= 1.0):
            raise ValueError(f"requirements.capability: must be in (0, 1], got {self.capability}")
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
    stop_down: bool = False                # may stop the lens down from camera.f_number to hold focus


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

    def accuracy_for(self, entities: "Sequence[int] | None" = None) -> np.ndarray:
        """Per-entity ``accuracy`` for the error models (dL = (1 - accuracy) x image length).

        Relative basis: the recipe's accuracy for every entity (seed 000 eq. 40). Tolerance
        basis: 1 - k tolerance_mm / length_mm, so that dL on the sensor is k tolerance_mm
        scaled by the entity's image-to-object ratio (image length / object length), i.e.
        the bound is k tolerance_mm on the object length. entities: indices (default all).
        -> (k,)."""
        idx = range(len(self.entities)) if entities is None else entities
        ents = [self.entities[int(i)] for i in idx]
        req = self.requirements
        if req.basis == "relative":
            return np.full(len(ents), float(req.accuracy))
        return np.array([1.0 - req.capability * e.tolerance_mm / e.length_mm for e in ents], float)

    def process_sd(self, j: int) -> float | None:
        """The process sd (mm) of entity j: requirements.process_sd_mm[name], else
        process_relative_sd x nominal_mm, else None (no risks predicted)."""
        req, e = self.requirements, self.entities[int(j)]
        if req.process_sd_mm and e.name in req.process_sd_mm:
            return float(req.process_sd_mm[e.name])
        if req.process_relative_sd is not None:
            return float(req.process_relative_sd * e.nominal_mm)
        return None

    @property
    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) arrays of shape (k, 3)."""
        return (np.array([e.a for e in self.entities], float).reshape(-1, 3),
                np.array([e.b for e in self.entities], float).reshape(-1, 3))
