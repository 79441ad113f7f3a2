"""Lens commands for a planned (d_optimal, a_max): focus counts and aperture step.

The tables and their interpolation rule (1/D linear in focus counts, log N linear in
aperture step, nothing extrapolated) are common/lens_table.py's, the one rule the driver,
the cell config and the simulated lens use too; :class:`LensRangeError` and
:class:`LensTableError` are re-exported from there. The plain tables are the cell
config's ``lens.calibration`` (``focus: [[counts, distance_mm], ...]``,
``aperture: [[step, f_number], ...]``).

Distances are object distances from the front nodal point along the axis, the D of
the thin lens 1/f = 1/D + 1/d, in mm.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from common.lens_table import LensRangeError, LensTable, LensTableError
from planner.optics import depth_of_field

__all__ = ["LensCommand", "LensRangeError", "LensTableError", "depth_range_from_optics", "lens_command"]


@dataclass(frozen=True)
class LensCommand:
    """What to send to the lens and what it gives.

    focus_counts, aperture_setting: integers for the driver (``fa<n>``, ``ma<n>``).
    focus_distance_mm, image_distance_mm, f_number: what those integers give (tables + thin lens).
    f_number_min: f / a_max, the widest stop that holds the depth range in focus.
    depth_near_mm, depth_far_mm: the entity depth range implied by (d_optimal, a_max).
    dof_near_mm, dof_far_mm: depth of field at the commanded setting (far: inf possible).
    near_slack_mm = depth_near - dof_near >= 0, far_slack_mm = dof_far - depth_far >= 0,
    f_number_slack = f_number - f_number_min >= 0: the safety margins left after rounding.
    """

    focus_counts: int
    aperture_setting: int
    focus_distance_mm: float
    image_distance_mm: float
    f_number: float
    f_number_min: float
    depth_near_mm: float
    depth_far_mm: float
    dof_near_mm: float
    dof_far_mm: float
    near_slack_mm: float
    far_slack_mm: float
    f_number_slack: float

    def as_dict(self) -> dict:
        return asdict(self)


def depth_range_from_optics(d_optimal, a_max, f, c):
    """Invert seed 002 eqs. (11)-(12): the depths (D_near, D_far) that produced (d, a_max).

    From eq. (11), 1/f - 1/d = (1/Dn + 1/Dmax)/2; from eqs. (3)-(4) with a = a_max the DOF
    ends on them, so 1/Dn - 1/Dmax = 2c/(a_max d).
    """
    k = 1.0 / f - 1.0 / d_optimal
    h = 0.0 if not math.isfinite(a_max) else c / (a_max * d_optimal)
    with np.errstate(divide="ignore"):
        return 1.0 / (k + h), (1.0 / (k - h) if k - h > 0 else math.inf)


def lens_command(focus_rows, aperture_rows, d_optimal: float, a_max: float, f: float, c: float,
                 f_number: float | None = None) -> LensCommand:
    """Turn (d_optimal, a_max) of seed 002 eqs. (11)-(12) into lens commands.

    The focus target is the thin-lens distance D = f d / (d - f); the aperture target is
    the larger of ``f_number`` (the recipe's preferred stop; default: none) and
    f / a_max. Rounding goes to the safe side: the aperture step is the smallest integer
    step whose f-number is >= the target (never wider than a_max); of the two integer
    focus counts around the target, the one leaving the larger depth-of-field slack is
    taken; if rounding the focus pushes a depth out of the depth of field, the aperture
    is stopped down step by step until both slacks are >= 0.

    Raises :class:`LensRangeError` when the focus distance is outside the calibrated
    range or the lens cannot stop down far enough, :class:`LensTableError` for bad tables.
    """
    table = LensTable.from_tables(focus_rows, aperture_rows)
    if not (math.isfinite(d_optimal) and d_optimal > f):
        raise LensRangeError(f"d_optimal {d_optimal} mm: no real image (must exceed f = {f} mm)")
    if not a_max > 0:
        raise LensRangeError(f"a_max {a_max} mm: must be > 0")
    Dn, Dfar = depth_range_from_optics(d_optimal, a_max, f, c)
    n_min = f / a_max
    target_n = max(n_min, f_number or 0.0)
    D_target = f * d_optimal / (d_optimal - f)
    cf = float(table.counts_from_distance(D_target))
    lo_c, hi_c = int(table.focus_counts[0]), int(table.focus_counts[-1])
    cands = sorted({min(max(math.floor(cf), lo_c), hi_c), min(max(math.ceil(cf), lo_c), hi_c)},
                   key=lambda k: abs(k - cf))
    steps = np.arange(int(table.aperture_steps[0]), int(table.aperture_steps[-1]) + 1)
    fnums = table.f_number_from_step(steps)
    ok_steps = steps[fnums >= target_n * (1 - 1e-12)]
    if ok_steps.size == 0:
        raise LensRangeError(f"needs f/{target_n:.3g} or smaller, the lens stops down only to f/{fnums[-1]:.3g}")
    for s in ok_steps:
        n = float(table.f_number_from_step(s))
        best = None
        for k in cands:
            D = float(table.distance_from_counts(k))
            d = f * D / (D - f) if math.isfinite(D) else f
            D1, D2 = depth_of_field(f / n, f, d, c)
            near, far = Dn - float(D2), float(D1) - Dfar
            if near >= 0 and far >= 0 and (best is None or min(near, far) > min(best[4], best[5])):
                best = (k, D, d, float(D2), near, far, float(D1))
        if best is not None:
            k, D, d, dof_near, near, far, dof_far = best
            return LensCommand(focus_counts=int(k), aperture_setting=int(s), focus_distance_mm=D,
                               image_distance_mm=d, f_number=n, f_number_min=n_min, depth_near_mm=Dn,
                               depth_far_mm=Dfar, dof_near_mm=dof_near, dof_far_mm=dof_far, near_slack_mm=near,
                               far_slack_mm=far, f_number_slack=n - n_min)
    raise LensRangeError(f"no aperture step up to f/{fnums[-1]:.3g} keeps depths [{Dn:.1f}, {Dfar:.1f}] mm "
                         f"in focus at the nearest focus counts {cands}")
