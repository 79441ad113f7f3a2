"""The planner's ``subpixel`` measurement-noise model, calibrated by the edge-measurement benchmark.

An endpoint is found as the corner of two fitted straight edges (controller/measure/edges.py).
For one edge of length L px, contrast c, Gaussian blur sd sigma (px) and pixel noise sd n
(all levels in DN), the Fisher information about the edge's normal offset per unit length
is c^2 / (2 sqrt(pi) sigma_e n_eff^2), with

    sigma_e^2 = sigma^2 + 1/12      (blur plus the square pixel's footprint, any angle)
    n_eff^2   = n^2 + 1/12          (8-bit rounding: 1/12 DN^2)

so a fitted line is known to var(offset at its middle) = 2 sqrt(pi) sigma_e n_eff^2/(c^2 L)
and var(angle) = 12 times that / L^2, and at an end of the line (L/2 from the middle)

    var_end = 4 * 2 sqrt(pi) sigma_e n_eff^2 / (c^2 L) = 8 sqrt(pi) sigma_e n_eff^2 / (c^2 L).

A right-angle corner of two such edges has that variance along each edge normal, i.e. per
image coordinate. This is the Cramer-Rao bound (the position decouples from the levels and
the blur by symmetry); benchmarks/measure_accuracy.py checks the estimator against the
exact bound computed numerically (controller/measure/crb.py) and measures

    pooled RMS error / bound = EFFICIENCY_FACTOR   (quadrilaterals, noise 0.5-2 %, blur 0.5-2 px)

so the model's sigma is the bound times that factor. Corners at angle alpha scale by
1/sin(alpha); pass ``corner_angle_rad``.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from planner.camera import CameraModel
    from planner.model import MeasurementNoise

# measured by benchmarks/measure_accuracy.py (pooled over 9 noise/blur groups, 12 quads each):
# RMS endpoint error / Cramer-Rao bound. See docs/measurement.md for the table.
EFFICIENCY_FACTOR = 1.12


def corner_sd_bound_px(length_px: float, contrast: float, blur_px: float, noise_sd: float, *,
                       quantization: bool = True, corner_angle_rad: float = math.pi / 2) -> float:
    """Cramer-Rao sd (px, per image coordinate) of a corner of two edges of ``length_px``.

    contrast and noise_sd in the same units (DN); blur_px the Gaussian blur sd (px)."""
    for name, v, lo in (("length_px", length_px, 0.0), ("contrast", contrast, 0.0), ("blur_px", blur_px, -1e-300),
                        ("noise_sd", noise_sd, -1e-300)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > lo):
            raise ValueError(f"{name}: must be a finite number > {max(lo, 0)}, got {v!r}")
    s = math.sin(corner_angle_rad)
    if not abs(s) > 1e-3:
        raise ValueError(f"corner_angle_rad: the edges are (nearly) parallel, got {corner_angle_rad!r}")
    sig_e = math.sqrt(blur_px ** 2 + 1.0 / 12.0)
    n2 = noise_sd ** 2 + (1.0 / 12.0 if quantization else 0.0)
    var_end = 8.0 * math.sqrt(math.pi) * sig_e * n2 / (contrast ** 2 * length_px)
    return math.sqrt(var_end) / abs(s)


def subpixel_sigma_px(length_px: float, contrast: float, blur_px: float, noise_sd: float, *,
                      quantization: bool = True, corner_angle_rad: float = math.pi / 2,
                      floor_px: float = 0.0) -> float:
    """sd (px) per endpoint coordinate for the planner's ``subpixel`` MeasurementNoise.

    length_px: length of the edges meeting at the endpoint (px); contrast, noise_sd: DN
    (noise_sd = the sensor's noise at that level, e.g. sqrt(shot + read) in DN); blur_px:
    defocus blur sd (px, e.g. circle of confusion / 4 / pixel pitch). ``floor_px`` adds in
    quadrature what the image model does not hold (lens distortion residue, edge wear)."""
    b = corner_sd_bound_px(length_px, contrast, blur_px, noise_sd, quantization=quantization,
                           corner_angle_rad=corner_angle_rad)
    if not (math.isfinite(floor_px) and floor_px >= 0):
        raise ValueError(f"floor_px: must be >= 0, got {floor_px!r}")
    return math.hypot(EFFICIENCY_FACTOR * b, floor_px)


# ------------------------------------------------------------------ the floor's calibration

FLOOR_MARGIN = 1.25     # x the largest implied floor: an RMS of 10-12 lengths is known to about -30/+40 % (95 %); the largest of 27 already sits high


def floor_from_calibration(data: dict[str, Any], *, margin: float = FLOOR_MARGIN, quantile: float = 1.0) -> dict[str, float]:
    """``floor_px`` from the localisation benchmark's records (benchmarks/localisation_floor.py,
    committed as benchmarks/data/localisation_floor.json): per (setting, entity) the
    measured length errors (px) of viper's edge fit on rendered frames of the sim cell and
    the model's sd there without a floor (``bound_px``: the Cramer-Rao-type bound x
    EFFICIENCY_FACTOR). Each record's observed sd per endpoint coordinate is
    RMS(length error) / sqrt(2) (bias included: an uncertified plan must cover it) and its
    implied floor sqrt(max(observed^2 - bound^2, 0)); the floor is ``margin`` x the
    ``quantile`` (default the largest) of the implied floors, so that with it the planned
    localisation term is at least the observed one at every calibrated setting.
    -> {floor_px, quantile_px, margin, quantile, pooled_px (RMS implied floor), entities, lengths}."""
    if not (math.isfinite(margin) and margin >= 1.0):
        raise ValueError(f"margin: must be >= 1, got {margin!r}")
    if not 0.0 < quantile <= 1.0:
        raise ValueError(f"quantile: must be in (0, 1], got {quantile!r}")
    implied, n_len = [], 0
    for r in data.get("records", []):
        e = np.asarray(r["length_err_px"], float)
        if e.size == 0:
            continue
        obs2 = float(np.mean(e ** 2)) / 2.0
        implied.append(math.sqrt(max(obs2 - float(r["bound_px"]) ** 2, 0.0)))
        n_len += e.size
    if not implied:
        raise ValueError("localisation calibration: no record with a measured length")
    q = float(np.quantile(implied, quantile))
    return dict(floor_px=margin * q, quantile_px=q, margin=margin, quantile=quantile,
                pooled_px=float(np.sqrt(np.mean(np.square(implied)))), entities=len(implied), lengths=n_len)


# ------------------------------------------------------------------ the ``edge`` model

MID_GREY = 0.5      # radiance of the level the sensor noise is taken at (the exposure's mid-grey)


def _noise_dn(noise: "MeasurementNoise", f_number: float) -> float:
    """Sensor noise sd (DN) at mid-grey for the f-number: shot (level / e_per_dn) + read."""
    level = MID_GREY * noise.dn_per_radiance_f8 * (8.0 / f_number) ** 2
    return math.sqrt(level / noise.e_per_dn + (noise.read_noise_e / noise.e_per_dn) ** 2)


def edge_sigma_px(length_px: "ArrayLike", contrast: "ArrayLike", blur_px: "ArrayLike", f_number: "ArrayLike",
                  noise: "MeasurementNoise", exposure_scale: "ArrayLike" = 1.0) -> np.ndarray:
    """sd (px per endpoint coordinate) of viper's edge fit for the ``edge`` noise model:
    :func:`subpixel_sigma_px` (the Cramer-Rao bound of a corner of two edges times the
    fitter's measured EFFICIENCY_FACTOR, with ``noise.floor_px`` in quadrature) for

    - length_px: the entity's image length (px); both edges of the corner are taken that
      long (the adjacent edge is not known to the planner);
    - contrast: the radiance step across the edge (planner.contrast), in DN as
      contrast x dn_per_radiance_f8 x (8 / N)^2 x exposure_scale (exposure_scale 1: the cell's
      exposure at every setting, the image darkens with the f-number squared; else the
      setting's exposure over the cell's, planner/exposure.py);
    - blur_px: the Gaussian blur sd (px) at the setting's focus: circle of confusion / 4;
    - the sensor noise at mid-grey (shot + read, :func:`_noise_dn`).

    Arrays broadcast; non-finite or non-positive inputs (an unmeasurable entity) give +inf.
    Vectorised (the planner asks for tens of thousands of candidate-entity pairs a plan): the
    same arithmetic as :func:`corner_sd_bound_px` at a right angle, in numpy; agrees with the
    scalar functions to a few ulp (tests/unit/test_measurement_noise_edge.py)."""
    L, c, b, N, X = np.broadcast_arrays(*(np.asarray(v, float) for v in (length_px, contrast, blur_px, f_number,
                                                                        exposure_scale)))
    if not (math.isfinite(noise.floor_px) and noise.floor_px >= 0):
        raise ValueError(f"floor_px: must be >= 0, got {noise.floor_px!r}")
    with np.errstate(all="ignore"):
        gain = noise.dn_per_radiance_f8 * (8.0 / N) ** 2 * X
        cdn = np.abs(c) * gain
        ok = (L > 0) & (cdn > 0) & np.isfinite(L) & np.isfinite(cdn) & (b >= 0) & np.isfinite(b)
        n2 = (MID_GREY * gain / noise.e_per_dn + (noise.read_noise_e / noise.e_per_dn) ** 2) + 1.0 / 12.0
        var_end = 8.0 * math.sqrt(math.pi) * np.sqrt(b ** 2 + 1.0 / 12.0) * n2 / (cdn ** 2 * L)
        out = np.hypot(EFFICIENCY_FACTOR * np.sqrt(var_end), noise.floor_px)
    return np.where(ok, out, np.inf)


def blur_px_at(depth_mm: "ArrayLike", focal_length_mm: float, image_distance_mm: float, f_number: float,
               pitch_mm: float) -> np.ndarray:
    """Gaussian blur sd (px) of a point at ``depth_mm`` with the lens at ``image_distance_mm``:
    thin-lens circle of confusion c = (f / N) |d - d_z| / d_z, d_z = f z / (z - f), taken as a
    Gaussian of sd c / 4 (the rendering camera's rule, sim/render.py)."""
    z = np.asarray(depth_mm, float)
    f = focal_length_mm
    dz = f * z / (z - f)
    c = (f / f_number) * np.abs(image_distance_mm - dz) / dz
    return c / 4.0 / pitch_mm


def nominal_edge_sigma_px(noise: "MeasurementNoise", camera: "CameraModel", length_px: float = 500.0) -> float:
    """The edge model's nominal sd (the optimizers' value): a 500 px edge of the fallback
    contrast at the camera's f-number, blurred by the allowed blur circle (camera.c / 4)."""
    blur = camera.c / 4.0 / float(np.mean(camera.pixel_pitch_mm))
    return float(edge_sigma_px(length_px, noise.contrast, blur, camera.f_number, noise))
