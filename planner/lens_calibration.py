"""Lens calibration model: focus counts <-> focus distance, aperture step <-> f-number,
and the lens commands for a planned (d_optimal, a_max).

Pure functions of the cell config's plain tables (``lens.calibration`` of
config/cells/*.yaml; the driver side parses the same tables in
drivers/lens_calibration.py)::

    focus:    [[counts, distance_mm], ...]   counts strictly increasing, distance strictly
                                             monotone (either direction); .inf allowed
    aperture: [[step, f_number], ...]        step strictly increasing, f-number strictly
                                             increasing (as the EF-232 reports it, ``ma<n>``
                                             -> ``DONE<n>,f<fnum>``)

Interpolation: focus counts are linear in 1/D between rows (a focusing helicoid moves
the lens, i.e. the image distance, about linearly, and 1/d = 1/f - 1/D), which also
admits an ``.inf`` row. Aperture: f-number is log-linear in step between rows (the
controller's steps are equal fractions of a stop). Nothing is extrapolated: values
outside the table raise :class:`LensRangeError` naming the value and the limit.

Distances are object distances from the front nodal point along the axis, the D of
the thin lens 1/f = 1/D + 1/d, in mm.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from planner.optics import depth_of_field


class LensTableError(ValueError):
    """A calibration table is malformed; the message names the table and the row."""


class LensRangeError(ValueError):
    """A requested focus or aperture is outside what the calibrated lens can do."""


def _table(rows, name, xname, yname, allow_inf_y=False):
    if not isinstance(rows, (list, tuple)) or len(rows) < 2:
        raise LensTableError(f"{name}: needs at least 2 rows of [{xname}, {yname}], got {rows!r}")
    xs, ys = [], []
    for i, row in enumerate(rows):
        if (not isinstance(row, (list, tuple)) or len(row) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in row)):
            raise LensTableError(f"{name}[{i}]: expected [{xname}, {yname}] as two numbers, got {row!r}")
        x, y = float(row[0]), float(row[1])
        if not math.isfinite(x) or math.isnan(y) or (math.isinf(y) and not (allow_inf_y and y > 0)):
            raise LensTableError(f"{name}[{i}]: values must be finite, got {row!r}")
        if x != int(x) or x < 0:
            raise LensTableError(f"{name}[{i}]: {xname} must be an integer >= 0, got {row[0]!r}")
        if not y > 0:
            raise LensTableError(f"{name}[{i}]: {yname} must be > 0, got {row[1]!r}")
        xs.append(x)
        ys.append(y)
    for i in range(1, len(xs)):
        if not xs[i] > xs[i - 1]:
            raise LensTableError(f"{name}[{i}]: {xname} {xs[i]:g} does not increase "
                                 f"(previous row has {xs[i - 1]:g})")
    return np.array(xs), np.array(ys)


@dataclass(frozen=True)
class LensTable:
    """Validated calibration tables (float arrays)."""

    focus_counts: np.ndarray
    focus_inv_distance: np.ndarray      # 1/D (1/mm), strictly monotone
    aperture_steps: np.ndarray
    log_f_numbers: np.ndarray           # log N, strictly increasing

    @property
    def focus_distance_mm(self) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return 1.0 / self.focus_inv_distance

    @property
    def f_numbers(self) -> np.ndarray:
        return np.exp(self.log_f_numbers)


def lens_table_from_rows(focus_rows, aperture_rows) -> LensTable:
    """Parse and check both tables; :class:`LensTableError` names the offending row.

    The focus distance must be strictly monotone in counts (one direction throughout),
    the f-number strictly increasing in step.
    """
    fc, fd = _table(focus_rows, "lens.calibration.focus", "counts", "distance_mm", allow_inf_y=True)
    inv = 1.0 / fd
    sgn = np.sign(inv[1] - inv[0])
    for i in range(1, len(inv)):
        s = np.sign(inv[i] - inv[i - 1])
        if s == 0 or s != sgn:
            raise LensTableError(
                f"lens.calibration.focus[{i}]: distance {fd[i]:g} mm breaks the monotone order "
                f"(row {i - 1} has {fd[i - 1]:g} mm, rows 0-1 go {'down' if sgn > 0 else 'up'})")
    st, fn = _table(aperture_rows, "lens.calibration.aperture", "step", "f_number")
    for i in range(1, len(fn)):
        if not fn[i] > fn[i - 1]:
            raise LensTableError(f"lens.calibration.aperture[{i}]: f-number {fn[i]:g} does not increase "
                                 f"(row {i - 1} has f/{fn[i - 1]:g})")
    return LensTable(fc, inv, st, np.log(fn))


def _as_table(table_or_rows) -> LensTable:
    return table_or_rows if isinstance(table_or_rows, LensTable) else lens_table_from_rows(*table_or_rows)


def distance_from_counts(table: LensTable, counts):
    """Focus distance (mm) at encoder ``counts`` (interpolated in 1/D). Scalar or array."""
    c = np.asarray(counts, float)
    lo, hi = table.focus_counts[0], table.focus_counts[-1]
    if np.any((c < lo) | (c > hi)):
        raise LensRangeError(f"focus counts {c} outside the calibrated range [{lo:g}, {hi:g}]")
    inv = np.interp(c, table.focus_counts, table.focus_inv_distance)
    with np.errstate(divide="ignore"):
        return 1.0 / inv


def counts_from_distance(table: LensTable, distance_mm):
    """Encoder counts (float) that focus at ``distance_mm`` (interpolated in 1/D)."""
    D = np.asarray(distance_mm, float)
    with np.errstate(divide="ignore"):
        inv = 1.0 / D
    xi, xc = table.focus_inv_distance, table.focus_counts
    if xi[0] > xi[-1]:
        xi, xc = xi[::-1], xc[::-1]
    if np.any((inv < xi[0]) | (inv > xi[-1])) or np.any(D <= 0):
        dmin, dmax = 1.0 / xi[-1], (1.0 / xi[0] if xi[0] > 0 else np.inf)
        raise LensRangeError(f"focus distance {D} mm outside the calibrated range [{dmin:g}, {dmax:g}] mm")
    return np.interp(inv, xi, xc)


def f_number_from_step(table: LensTable, step):
    """f-number at aperture ``step`` (log-linear between rows)."""
    s = np.asarray(step, float)
    lo, hi = table.aperture_steps[0], table.aperture_steps[-1]
    if np.any((s < lo) | (s > hi)):
        raise LensRangeError(f"aperture step {s} outside the lens range [{lo:g}, {hi:g}]")
    return np.exp(np.interp(s, table.aperture_steps, table.log_f_numbers))


def step_from_f_number(table: LensTable, f_number):
    """Aperture step (float) giving ``f_number``."""
    n = np.asarray(f_number, float)
    lo, hi = table.f_numbers[0], table.f_numbers[-1]
    if np.any((n < lo * (1 - 1e-12)) | (n > hi * (1 + 1e-12))):
        raise LensRangeError(f"f-number {n} outside the lens range [f/{lo:g}, f/{hi:g}]")
    return np.interp(np.log(n), table.log_f_numbers, table.aperture_steps)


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
    table = lens_table_from_rows(focus_rows, aperture_rows)
    if not (math.isfinite(d_optimal) and d_optimal > f):
        raise LensRangeError(f"d_optimal {d_optimal} mm: no real image (must exceed f = {f} mm)")
    if not a_max > 0:
        raise LensRangeError(f"a_max {a_max} mm: must be > 0")
    Dn, Dfar = depth_range_from_optics(d_optimal, a_max, f, c)
    n_min = f / a_max
    target_n = max(n_min, f_number or 0.0)
    D_target = f * d_optimal / (d_optimal - f)
    cf = float(counts_from_distance(table, D_target))
    lo_c, hi_c = int(table.focus_counts[0]), int(table.focus_counts[-1])
    cands = sorted({min(max(math.floor(cf), lo_c), hi_c), min(max(math.ceil(cf), lo_c), hi_c)},
                   key=lambda k: abs(k - cf))
    steps = np.arange(int(table.aperture_steps[0]), int(table.aperture_steps[-1]) + 1)
    fnums = f_number_from_step(table, steps)
    ok_steps = steps[fnums >= target_n * (1 - 1e-12)]
    if ok_steps.size == 0:
        raise LensRangeError(f"needs f/{target_n:.3g} or smaller, the lens stops down only to f/{fnums[-1]:.3g}")
    for s in ok_steps:
        n = float(f_number_from_step(table, s))
        best = None
        for k in cands:
            D = float(distance_from_counts(table, k))
            d = f * D / (D - f) if math.isfinite(D) else f
            D1, D2 = depth_of_field(f / n, f, d, c)
            near, far = Dn - float(D2), float(D1) - Dfar
            if near >= 0 and far >= 0 and (best is None or min(near, far) > min(best[4], best[5])):
                best = (k, D, d, float(D2), near, far, float(D1))
        if best is not None:
            k, D, d, D2, near, far, D1 = best
            return LensCommand(focus_counts=int(k), aperture_setting=int(s), focus_distance_mm=D,
                               image_distance_mm=d, f_number=n, f_number_min=n_min, depth_near_mm=Dn,
                               depth_far_mm=Dfar, dof_near_mm=D2, dof_far_mm=D1, near_slack_mm=near,
                               far_slack_mm=far, f_number_slack=n - n_min)
    raise LensRangeError(f"no aperture step up to f/{fnums[-1]:.3g} keeps depths [{Dn:.1f}, {Dfar:.1f}] mm "
                         f"in focus at the nearest focus counts {cands}")
