"""Received intensity, dynamic range and the optical figures of a setup.

Seed 003 eqs. (1)-(2) plus the optical columns of Table 1 (sensitivity,
depth-of-field difference, magnification error), as defined in
docs/structured_light.md (the paper names these columns without formulas).

Batched over S setups: lasers (S, 3), cameras (S, m, 3), distances (S, m).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


def received_intensity(cos_view: np.ndarray, kd: np.ndarray, k_c: float, standoff: np.ndarray | float,
                       baseline: np.ndarray | float) -> np.ndarray:
    """Seed 003 eq. (1): I = cos^2(theta) k_c / ((D_SD^2 + D_BD^2) k_d).

    cos_view : cosine of the camera view angle (any shape); kd : diffuse
    coefficient (broadcasts); standoff, baseline : mm (broadcast).  Returns I in
    units of k_c / mm^2.  As printed, k_d divides (a shiny spot, k_d = 0.05,
    sends 20 times more light into the camera than a diffuse one at the same
    angle -- the over-saturation of seed 003 Fig. 1); this module follows the
    paper.  Only visible points (cos_view > 0) are meaningful.
    """
    I: np.ndarray = np.asarray(cos_view) ** 2 * k_c / ((np.asarray(standoff) ** 2 + np.asarray(baseline) ** 2) * kd)
    return I


def dynamic_range(intensity: np.ndarray, visible: np.ndarray | None = None, axis: int = -1) -> np.ndarray:
    """Seed 003 eq. (2): DR = max_i I_i / min_i I_i over the visible points.

    intensity : (..., n); visible : same shape bool (default all).  Returns
    (...,); NaN where no point is visible."""
    I = np.asarray(intensity, dtype=float)
    vis = np.ones(I.shape, dtype=bool) if visible is None else np.asarray(visible)
    hi = np.where(vis, I, -np.inf).max(axis=axis)
    lo = np.where(vis, I, np.inf).min(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        dr = hi / lo
    return np.where(np.isfinite(lo) & (lo > 0), dr, np.nan)


def view_dynamic_range(normals: np.ndarray, kd: np.ndarray, view_dir: np.ndarray,
                       light_dir: np.ndarray | None = None) -> tuple[float, float]:
    """Lighting criterion for any camera planner (seed 003 eqs. 1-2 for one view).

    normals : (n, 3) unit face normals of the surfaces the view must measure;
    kd : (n,) diffuse coefficients; view_dir : (3,) unit direction from the
    part to the camera; light_dir : (3,) to the light (default: coaxial).
    Returns (dynamic range over the faces the camera sees and the light hits,
    largest view angle in rad); the range is inf when some face is not seen
    (view angle >= 90 deg) or not lit.  The distance term of eq. (1) is common
    to all faces of one view and cancels in the ratio.
    """
    N = np.asarray(normals, dtype=float)
    cos = N @ np.asarray(view_dir, dtype=float)
    lit = N @ np.asarray(light_dir if light_dir is not None else view_dir, dtype=float) > 1e-12
    worst = float(np.arccos(np.clip(cos.min(initial=1.0), -1, 1)))
    if not np.all((cos > 1e-12) & lit):
        return np.inf, worst
    I = received_intensity(cos, np.asarray(kd, dtype=float), 1.0, 1.0, 0.0)
    return float(dynamic_range(I)), worst


@dataclass(frozen=True)
class OpticalModel:
    """Constants of the sensor used in the figures and constraints.

    k_c : aperture length factor of eq. (1); depth_of_field_mm : camera depth of
    field; max_magnification_error_pct : limit on the magnification spread;
    min_sensitivity : lower limit on the dimmest received intensity (0 = none);
    min_triangulation_deg : lower limit on every laser-camera angle atan(BD/SD)
    (seed 003 sec. 3: the cameras need a sufficiently large angle to the laser
    for the triangulation resolution; 0 = none).
    """

    k_c: float = 1.0
    depth_of_field_mm: float = np.inf
    max_magnification_error_pct: float = np.inf
    min_sensitivity: float = 0.0
    min_triangulation_deg: float = 0.0


@dataclass(frozen=True)
class Figures:
    """Per-setup figures, each (S,) or (S, m).

    camera_angle (S, m): max view angle of camera k over the inspected faces (rad);
    laser_angle (S,): max laser incidence (rad);
    dynamic_range_per_camera (S, m) and dynamic_range (S,) (worst camera);
    sensitivity (S,): dimmest received intensity over cameras and visible faces;
    depth_extent (S, m): depth of the inspected geometry along camera k's axis (mm);
    delta_dof (S,): max depth extent (mm);
    magnification_error_pct (S,): max over cameras of 100 (z_max - z_min) / (D_k - z_max);
    coverage (S,): area fraction lit by the laser and seen by every camera;
    feasible (S,): depth_extent <= DOF, magnification, sensitivity and
    triangulation limits met, all inspected faces covered.
    """

    camera_angle: np.ndarray
    laser_angle: np.ndarray
    dynamic_range_per_camera: np.ndarray
    dynamic_range: np.ndarray
    sensitivity: np.ndarray
    depth_extent: np.ndarray
    delta_dof: np.ndarray
    magnification_error_pct: np.ndarray
    coverage: np.ndarray
    feasible: np.ndarray

    def row(self, s: int) -> dict[str, Any]:
        return {k: np.asarray(getattr(self, k))[s] for k in self.__dataclass_fields__}


def setup_figures(normals: np.ndarray, kd: np.ndarray, areas: np.ndarray, geometry: np.ndarray,
                  lasers: np.ndarray, cameras: np.ndarray, standoffs: np.ndarray, baselines: np.ndarray,
                  model: OpticalModel, chunk: int = 128) -> Figures:
    """Figures of S setups.

    normals (n, 3), kd (n,), areas (n,): the inspected faces; geometry (v, 3):
    their vertices relative to the part reference point (mm); lasers (S, 3);
    cameras (S, m, 3); standoffs (S,); baselines (S, m).  Processed in chunks of
    ``chunk`` setups (memory S * m * n).
    """
    lasers = np.asarray(lasers, dtype=float).reshape(-1, 3)
    cameras = np.asarray(cameras, dtype=float)
    S, m = cameras.shape[:2]
    standoffs = np.broadcast_to(np.asarray(standoffs, dtype=float), (S,))
    baselines = np.broadcast_to(np.asarray(baselines, dtype=float), (S, m))
    out: dict[str, list[np.ndarray]] = {k: [] for k in Figures.__dataclass_fields__}
    total_area = float(np.sum(areas))
    for s0 in range(0, S, chunk):
        sl = slice(s0, min(S, s0 + chunk))
        Ls, Cs = lasers[sl], cameras[sl]
        cosL = Ls @ normals.T                                   # (s, n)
        cosC = np.einsum("skc,nc->skn", Cs, normals)            # (s, m, n)
        lit = cosL > 1e-12
        seen = (cosC > 1e-12) & lit[:, None, :]
        I = received_intensity(cosC, kd[None, None, :], model.k_c, standoffs[sl, None, None],
                               baselines[sl, :, None])
        drk = dynamic_range(I, seen)
        sens = np.where(seen, I, np.inf).min(axis=(1, 2))
        z = np.einsum("skc,vc->skv", Cs, geometry)              # (s, m, v)
        zmax, zmin = z.max(axis=2), z.min(axis=2)
        D = np.hypot(standoffs[sl, None], baselines[sl])
        with np.errstate(divide="ignore", invalid="ignore"):
            mag = np.where(D - zmax > 0, 100.0 * (zmax - zmin) / (D - zmax), np.inf)
        extent = zmax - zmin
        cov = (np.all(seen, axis=1) * areas[None, :]).sum(axis=1) / total_area
        feas = (np.all(extent <= model.depth_of_field_mm, axis=1)
                & (mag.max(axis=1) <= model.max_magnification_error_pct)
                & (sens >= model.min_sensitivity) & (cov >= 1.0 - 1e-12)
                & np.all(np.degrees(np.arctan2(baselines[sl], standoffs[sl, None]))
                         >= model.min_triangulation_deg - 1e-9, axis=1))
        out["camera_angle"].append(np.arccos(np.clip(cosC.min(axis=2), -1, 1)))
        out["laser_angle"].append(np.arccos(np.clip(cosL.min(axis=1), -1, 1)))
        out["dynamic_range_per_camera"].append(drk)
        out["dynamic_range"].append(np.where(np.all(np.isfinite(drk), axis=1), drk.max(axis=1), np.nan))
        out["sensitivity"].append(np.where(np.isfinite(sens), sens, 0.0))
        out["depth_extent"].append(extent)
        out["delta_dof"].append(extent.max(axis=1))
        out["magnification_error_pct"].append(mag.max(axis=1))
        out["coverage"].append(cov)
        out["feasible"].append(feas)
    return Figures(**{k: np.concatenate(v, axis=0) for k, v in out.items()})
