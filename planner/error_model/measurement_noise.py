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
