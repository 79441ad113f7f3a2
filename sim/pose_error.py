"""Robot positioning error: the pose reached differs from the pose asked.

Seed 000 (Crosby et al. 1997) sec. 2.1, eqs. (2)-(3), and seed 001 model the
error of each of the six degrees of freedom as an independent zero-mean
Gaussian, composed with the nominal camera transform as a *differential motion*:

    Delta = [[ 0,    -dphi,  dtheta, dx],
             [ dphi,  0,    -dpsi,   dy],
             [-dtheta, dpsi,  0,     dz],
             [ 0,     0,      0,     0 ]]          (seed 000 eq. (2))

    Q' = Q + Delta Q = (I + Delta) Q                 (seed 000 eq. (3))

where Q maps world coordinates into the perturbed frame (the camera, Q =
cam_T_world). So the rotation part of Delta is skew(w) with w = (dpsi, dtheta,
dphi): dpsi about x, dtheta about y, dphi about z of that frame.

I + Delta is only first-order rigid (its rotation block is not orthonormal), so
a simulated arm cannot reach it. Here it is replaced by the exact rigid motion
with the same first-order expansion, D = [[exp(skew(w)), (dx, dy, dz)], [0, 1]]
(``rigid_from_differential``); D = I + Delta + O(|w|^2). Then frame_T_world'
= D frame_T_world, i.e. for the pose the robot reports

    base_T_frame' = base_T_frame D^-1.

By default the frame is the TCP (``tcp_T_frame = I``); pass the hand-eye
transform tcp_T_cam to apply the error in the camera frame exactly as the seeds
do. Units: mm and radians; translation variances in mm^2, rotation variances in
rad^2, per axis.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.transforms import (invert, matrix_from_pose6, matrix_from_rotvec,  # noqa: F401 (re-exported)
                               pose6_from_matrix, rotvec_from_matrix)


def _check_var(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,):
        raise ValueError(f"{name} must be a scalar or 3 per-axis values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite and >= 0, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class PoseErrorModel:
    """Independent zero-mean Gaussian errors of the six degrees of freedom.

    translation_var: (3,) variances of (dx, dy, dz) in mm^2;
    rotation_var: (3,) variances of the rotations about x, y, z (dpsi, dtheta,
    dphi of seed 000 eq. (2)) in rad^2.
    """
    translation_var: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_var: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # The per-pose systematic part (kinematic model, hand-eye, fixture): a fixed differential for
    # each commanded pose, the same every time the arm returns there (drawn from a generator
    # seeded by systematic_seed and the pose rounded to 0.01 mm / 1e-5 rad), on top of the
    # random repeatability above.
    systematic_translation_var: tuple[float, float, float] = (0.0, 0.0, 0.0)
    systematic_rotation_var: tuple[float, float, float] = (0.0, 0.0, 0.0)
    systematic_seed: int = 0

    def __post_init__(self):
        for fld in ("translation_var", "rotation_var", "systematic_translation_var", "systematic_rotation_var"):
            object.__setattr__(self, fld, tuple(_check_var(fld, getattr(self, fld)).tolist()))

    def systematic(self, base_T_tcp: np.ndarray) -> np.ndarray:
        """The systematic differential (6,) of the commanded pose (zeros without one)."""
        sd = np.sqrt(np.r_[self.systematic_translation_var, self.systematic_rotation_var])
        if not np.any(sd):
            return np.zeros(6)
        T = np.asarray(base_T_tcp, float)
        key = np.r_[np.round(T[:3, 3] / 0.01), np.round(rotvec_from_matrix(T[:3, :3]) / 1e-5)].astype(np.int64)
        rng = np.random.default_rng([int(self.systematic_seed), *[int(k) & 0x7FFFFFFF for k in key]])
        return rng.standard_normal(6) * sd

    @classmethod
    def from_sd(cls, translation_sd_mm: float = 0.0, rotation_sd_rad: float = 0.0) -> "PoseErrorModel":
        """Same standard deviation on every axis (mm, rad)."""
        t = _check_var("translation_sd_mm", translation_sd_mm)
        r = _check_var("rotation_sd_rad", rotation_sd_rad)
        return cls(tuple((t ** 2).tolist()), tuple((r ** 2).tolist()))

    @property
    def is_zero(self) -> bool:
        return not any(self.translation_var + self.rotation_var + self.systematic_translation_var
                       + self.systematic_rotation_var)

    @property
    def sd(self) -> np.ndarray:
        """(6,) standard deviations of (dx, dy, dz, dpsi, dtheta, dphi)."""
        return np.sqrt(np.r_[self.translation_var, self.rotation_var])

    def sample(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Draw differentials (dx, dy, dz, dpsi, dtheta, dphi): shape (6,) or (size, 6)."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng must be a numpy.random.Generator")
        shape = (6,) if size is None else (int(size), 6)
        return rng.standard_normal(shape) * self.sd


def differential_matrix(d: np.ndarray) -> np.ndarray:
    """Seed 000 eq. (2): the differential matrix Delta.

    d: (..., 6) = (dx, dy, dz, dpsi, dtheta, dphi) -> (..., 4, 4).
    """
    d = np.asarray(d, dtype=float)
    dx, dy, dz, dpsi, dth, dphi = np.moveaxis(d, -1, 0)
    out = np.zeros(d.shape[:-1] + (4, 4))
    out[..., 0, 1], out[..., 0, 2], out[..., 0, 3] = -dphi, dth, dx
    out[..., 1, 0], out[..., 1, 2], out[..., 1, 3] = dphi, -dpsi, dy
    out[..., 2, 0], out[..., 2, 1], out[..., 2, 3] = -dth, dpsi, dz
    return out


def rigid_from_differential(d: np.ndarray) -> np.ndarray:
    """Exact rigid motion D with D = I + Delta (seed 000 eq. (2)) to first order.

    d: (..., 6) = (dx, dy, dz, dpsi, dtheta, dphi) -> (..., 4, 4); rotation
    exp(skew(dpsi, dtheta, dphi)), translation (dx, dy, dz): d read as a pose6 whose rotation
    vector is (dpsi, dtheta, dphi).
    """
    return matrix_from_pose6(d)


def apply_differential(base_T_tcp: np.ndarray, d: np.ndarray,
                       tcp_T_frame: np.ndarray | None = None) -> np.ndarray:
    """Seed 000 eq. (3) as a rigid motion: the pose reached for differential d.

    frame_T_world' = D frame_T_world  <=>  base_T_frame' = base_T_frame D^-1.
    base_T_tcp: (4, 4) mm; d: (6,) or (n, 6); returns (4, 4) or (n, 4, 4).
    """
    base_T_tcp = np.asarray(base_T_tcp, dtype=float)
    f = np.eye(4) if tcp_T_frame is None else np.asarray(tcp_T_frame, dtype=float)
    d_inv = invert(rigid_from_differential(d))
    return base_T_tcp @ f @ d_inv @ invert(f)


def differential_from_poses(base_T_cmd: np.ndarray, base_T_reached: np.ndarray,
                            tcp_T_frame: np.ndarray | None = None) -> np.ndarray:
    """Inverse of ``apply_differential``: the (6,) differential between two poses."""
    f = np.eye(4) if tcp_T_frame is None else np.asarray(tcp_T_frame, dtype=float)
    # base_T_reached = base_T_cmd f D^-1 f^-1  ->  D = f^-1 base_T_reached^-1 base_T_cmd f
    dmat = invert(f) @ invert(base_T_reached) @ np.asarray(base_T_cmd, float) @ f
    return pose6_from_matrix(dmat)


def perturb_pose(base_T_tcp: np.ndarray, model: PoseErrorModel, rng: np.random.Generator,
                 tcp_T_frame: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sample one positioning error and apply it: returns (reached base_T_tcp, d (6,))."""
    d = model.sample(rng) + model.systematic(base_T_tcp)
    if model.is_zero:
        return np.array(base_T_tcp, dtype=float), d
    return apply_differential(base_T_tcp, d, tcp_T_frame), d
