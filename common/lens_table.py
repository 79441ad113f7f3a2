"""Per-lens calibration tables: focus counts <-> focus distance, aperture step <-> f-number.

The one implementation of the rule, used by the planner (lens commands of a plan),
the EF-232 driver (focus by distance, f-number by step), the cell config's parser and
the simulated lens (whose focus the renderer uses). The cell config carries two plain
tables (``lens.calibration`` of config/cells/*.yaml)::

    focus:    [[counts, distance_mm], ...]   counts integers >= 0, strictly increasing;
                                             distance > 0, strictly monotone (either
                                             direction); .inf allowed (the infinity stop)
    aperture: [[step, f_number], ...]        step integers >= 0, strictly increasing;
                                             f-number > 0, strictly increasing (as the
                                             EF-232 reports it, ``ma<n>`` -> ``DONE<n>,f<fnum>``)

Interpolation between rows:

- focus: **1/D is piecewise linear in counts** (:func:`inverse_linear`). A focusing
  helicoid moves the lens, i.e. the image distance d, about linearly in counts, and by
  the thin lens 1/D = 1/f - 1/d; over the small extension of a focusing lens 1/D is
  close to linear in d, far closer than D is (D runs off to infinity at the far stop).
  It also admits an ``.inf`` row (1/D = 0).
- aperture: **log N is piecewise linear in step** (:func:`log_linear`): the
  controller's steps are equal fractions of a stop, and a stop is a factor sqrt(2) in N.

Both directions use the same rule, so counts -> distance -> counts round-trips; at a
table row the table's own value comes back exactly. Nothing is extrapolated: a value
outside the table (or NaN) raises :class:`LensRangeError` naming the value and the
limit; a malformed table raises :class:`LensTableError` naming the row.

Distances are object distances from the front nodal point along the axis, the D of the
thin lens 1/f = 1/D + 1/d, in mm. numpy only.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
import numpy.typing as npt

# relative slack on the f-number range check: f_number_from_step is exp(log N), which may
# come back one ulp outside the table at its last row
_F_NUMBER_RANGE_RTOL = 1e-12


class LensTableError(ValueError):
    """A calibration table is malformed: ``"<table>[<row>]: <reason>"``, e.g.
    ``focus[2]: distance_mm 310 breaks monotonicity (...)``."""


class LensRangeError(ValueError):
    """A focus or aperture value is outside what the calibrated lens can do (value and
    limit in the message). The EF-232 driver reports it as ``SetpointOutOfRange``."""


# ---- the interpolation rule ----------------------------------------------------------
def inverse_linear(x: npt.ArrayLike, xp: np.ndarray, yp: np.ndarray) -> np.ndarray:
    """y at x with 1/y piecewise linear in x between rows (the focus rule).

    x: array (...); xp: strictly increasing (N,); yp: > 0, strictly monotone, +inf
    allowed (N,). Returns a float array (...) (+inf where 1/y is 0). At a row the row's
    own y is returned exactly. No range check here.
    """
    xa = np.asarray(x, float)
    with np.errstate(divide="ignore"):
        out = 1.0 / np.interp(xa, xp, 1.0 / yp)
    return _snap_rows(out, xa, xp, yp)


def inverse_linear_x(y: npt.ArrayLike, xp: np.ndarray, yp: npt.ArrayLike) -> np.ndarray:
    """The x at which :func:`inverse_linear` gives y: x is piecewise linear in 1/y.

    y: array (...) > 0 (+inf allowed); xp, yp as in :func:`inverse_linear`. Returns (...).
    """
    with np.errstate(divide="ignore"):
        inv_p = 1.0 / np.asarray(yp, float)
        inv = 1.0 / np.asarray(y, float)
    if inv_p[0] > inv_p[-1]:                 # np.interp needs increasing abscissae
        inv_p, xp = inv_p[::-1], xp[::-1]
    x: np.ndarray = np.interp(inv, inv_p, xp)
    return x


def log_linear(x: npt.ArrayLike, xp: np.ndarray, yp: np.ndarray) -> np.ndarray:
    """y at x with log y piecewise linear in x between rows (the aperture rule).

    x: array (...); xp strictly increasing (N,); yp > 0 strictly increasing (N,).
    Returns (...). At a row the row's own y is returned exactly. No range check here.
    """
    xa = np.asarray(x, float)
    out = np.exp(np.interp(xa, xp, np.log(yp)))
    return _snap_rows(out, xa, xp, yp)


def log_linear_x(y: npt.ArrayLike, xp: np.ndarray, yp: np.ndarray) -> np.ndarray:
    """The x at which :func:`log_linear` gives y: x is piecewise linear in log y. (...) -> (...)."""
    x: np.ndarray = np.interp(np.log(np.asarray(y, float)), np.log(yp), xp)
    return x


def _snap_rows(out: np.ndarray, x: np.ndarray, xp: np.ndarray, yp: np.ndarray) -> np.ndarray:
    """out, except the table's own y where x is exactly a table abscissa (1/(1/y) and
    exp(log y) may be an ulp off y)."""
    idx = np.clip(np.searchsorted(xp, x), 0, len(xp) - 1)
    snapped: np.ndarray = np.where(xp[idx] == x, yp[idx], out)
    return snapped


# ---- the tables ----------------------------------------------------------------------
def _check_table(rows: Any, name: str, *, x_name: str, y_name: str,
                 y_increasing: bool | None, allow_inf_y: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Validate a 2-column table; :class:`LensTableError` names the row on failure.

    Returns (x, y) float arrays of shape (N,), x integers >= 0 strictly increasing, y > 0
    strictly monotone. ``y_increasing`` None: y may be monotone in either direction (but
    strictly, and one direction). ``allow_inf_y`` admits +inf in y (the infinity stop).
    """
    if not isinstance(rows, (list, tuple)) or len(rows) < 2:
        raise LensTableError(f"{name}: needs at least 2 rows of [{x_name}, {y_name}], got {rows!r}")
    xs, ys = [], []
    for i, row in enumerate(rows):
        if (not isinstance(row, (list, tuple)) or len(row) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)):
            raise LensTableError(f"{name}[{i}]: expected [{x_name}, {y_name}] as two numbers, got {row!r}")
        x, y = float(row[0]), float(row[1])
        if not (math.isfinite(x) and (math.isfinite(y) or (allow_inf_y and y == math.inf))):
            raise LensTableError(f"{name}[{i}]: values must be finite, got {row!r}")
        if x != int(x) or x < 0:
            raise LensTableError(f"{name}[{i}]: {x_name} must be an integer >= 0, got {row[0]!r}")
        if not y > 0:
            raise LensTableError(f"{name}[{i}]: {y_name} must be > 0, got {row[1]!r}")
        xs.append(x)
        ys.append(y)
    for i in range(1, len(xs)):
        if not xs[i] > xs[i - 1]:
            raise LensTableError(f"{name}[{i}]: {x_name} {xs[i]:g} is not greater than "
                                 f"the previous row's {xs[i - 1]:g} (must increase strictly)")
    if y_increasing is None:
        y_increasing = ys[1] > ys[0]
    for i in range(1, len(ys)):
        # compare the values, not their difference: inf - inf is nan, inf > inf is False
        if not (ys[i] > ys[i - 1] if y_increasing else ys[i] < ys[i - 1]):
            raise LensTableError(f"{name}[{i}]: {y_name} {ys[i]:g} breaks monotonicity "
                                 f"(previous {ys[i - 1]:g}; must {'increase' if y_increasing else 'decrease'} "
                                 f"strictly)")
    x_arr, y_arr = np.asarray(xs), np.asarray(ys)
    x_arr.setflags(write=False)
    y_arr.setflags(write=False)
    return x_arr, y_arr


@dataclass(frozen=True)
class LensTable:
    """Focus and aperture tables of one lens. Build with :meth:`from_tables`.

    focus_counts, focus_distance_mm: float arrays (N,) (the distance may hold +inf at
    one end, the infinity stop); aperture_steps, aperture_f_numbers: float arrays (M,).
    The conversions take a scalar or an array and return a float or an array of the same
    shape; a value outside the table raises :class:`LensRangeError`, never clipped.
    """

    focus_counts: np.ndarray
    focus_distance_mm: np.ndarray
    aperture_steps: np.ndarray
    aperture_f_numbers: np.ndarray

    @classmethod
    def from_tables(cls, focus_rows: Any, aperture_rows: Any) -> "LensTable":
        """Parse the two plain tables; :class:`LensTableError` names the wrong row."""
        fc, fd = _check_table(focus_rows, "focus", x_name="counts", y_name="distance_mm",
                              y_increasing=None, allow_inf_y=True)
        st, fn = _check_table(aperture_rows, "aperture", x_name="step", y_name="f_number",
                              y_increasing=True)
        return cls(fc, fd, st, fn)

    # ---- ranges -------------------------------------------------------------
    @property
    def focus_count_range(self) -> tuple[int, int]:
        return int(self.focus_counts[0]), int(self.focus_counts[-1])

    @property
    def focus_distance_range_mm(self) -> tuple[float, float]:
        """(nearest, farthest) calibrated focus distance, mm; the far end may be inf."""
        return float(self.focus_distance_mm.min()), float(self.focus_distance_mm.max())

    @property
    def aperture_step_range(self) -> tuple[int, int]:
        return int(self.aperture_steps[0]), int(self.aperture_steps[-1])

    @property
    def f_number_range(self) -> tuple[float, float]:
        return float(self.aperture_f_numbers[0]), float(self.aperture_f_numbers[-1])

    # ---- focus ----------------------------------------------------------------
    @overload
    def distance_from_counts(self, counts: float) -> float: ...

    @overload
    def distance_from_counts(self, counts: np.ndarray) -> np.ndarray: ...

    def distance_from_counts(self, counts: float | np.ndarray) -> float | np.ndarray:
        """Focus distance (mm, inf at an .inf row) at encoder ``counts``, 1/D linear in
        counts between rows; scalar or array (...) -> same shape."""
        lo, hi = self.focus_count_range
        a = _refuse_outside(counts, lo, hi,
                            lambda v: f"focus counts {v:g} outside the calibrated range [{lo}, {hi}]")
        return _out(inverse_linear(a, self.focus_counts, self.focus_distance_mm))

    @overload
    def counts_from_distance(self, distance_mm: float) -> float: ...

    @overload
    def counts_from_distance(self, distance_mm: np.ndarray) -> np.ndarray: ...

    def counts_from_distance(self, distance_mm: float | np.ndarray) -> float | np.ndarray:
        """Encoder counts (float; round before sending) focusing at ``distance_mm``,
        counts linear in 1/D between rows; scalar or array (...) -> same shape."""
        lo, hi = self.focus_distance_range_mm
        a = _refuse_outside(distance_mm, lo, hi,
                            lambda v: f"focus distance {v:g} mm outside the calibrated range "
                                      f"[{lo:g}, {hi:g}] mm")
        return _out(inverse_linear_x(a, self.focus_counts, self.focus_distance_mm))

    # ---- aperture -------------------------------------------------------------
    @overload
    def f_number_from_step(self, step: float) -> float: ...

    @overload
    def f_number_from_step(self, step: np.ndarray) -> np.ndarray: ...

    def f_number_from_step(self, step: float | np.ndarray) -> float | np.ndarray:
        """f-number at aperture ``step``, log N linear in step between rows; scalar or
        array (...) -> same shape."""
        lo, hi = self.aperture_step_range
        a = _refuse_outside(step, lo, hi,
                            lambda v: f"aperture step {v:g} outside the lens range [{lo}, {hi}]")
        return _out(log_linear(a, self.aperture_steps, self.aperture_f_numbers))

    @overload
    def step_from_f_number(self, f_number: float) -> float: ...

    @overload
    def step_from_f_number(self, f_number: np.ndarray) -> np.ndarray: ...

    def step_from_f_number(self, f_number: float | np.ndarray) -> float | np.ndarray:
        """Aperture step (float; round before sending) for ``f_number``, step linear in
        log N between rows; scalar or array (...) -> same shape."""
        lo, hi = self.f_number_range
        a = _refuse_outside(f_number, lo * (1 - _F_NUMBER_RANGE_RTOL), hi * (1 + _F_NUMBER_RANGE_RTOL),
                            lambda v: f"f-number {v:g} outside the lens range [f/{lo:g}, f/{hi:g}]")
        return _out(log_linear_x(a, self.aperture_steps, self.aperture_f_numbers))

    def as_tables(self) -> dict[str, list[list[float]]]:
        """The plain-table form (as in the cell config)."""
        return {
            "focus": [[int(c), float(d)] for c, d in zip(self.focus_counts, self.focus_distance_mm)],
            "aperture": [[int(s), float(f)] for s, f in zip(self.aperture_steps, self.aperture_f_numbers)],
        }


def _refuse_outside(x: npt.ArrayLike, lo: float, hi: float, message: Callable[[float], str]) -> np.ndarray:
    """x as a float array, refusing values outside [lo, hi] (and NaN) with
    LensRangeError(message(first offending value)); never clips."""
    a = np.asarray(x, dtype=float)
    bad = ~((a >= lo) & (a <= hi))
    if np.any(bad):
        raise LensRangeError(message(float(np.atleast_1d(a)[np.atleast_1d(bad)][0])))
    return a


def _out(v: npt.ArrayLike) -> float | np.ndarray:
    """A scalar input's result as a float, an array's as the array."""
    a = np.asarray(v, float)
    return float(a) if a.ndim == 0 else a
