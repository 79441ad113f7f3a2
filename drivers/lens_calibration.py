"""Per-lens calibration tables: focus counts <-> focus distance, aperture step <-> f-number.

The cell config carries two plain tables (so any module can read them from the
raw dict without importing this one)::

    lens:
      calibration:
        focus:    [[counts, distance_mm], ...]   # counts strictly increasing,
                                                 # distance strictly monotone;
                                                 # .inf allowed (the infinity stop)
        aperture: [[step, f_number], ...]        # step strictly increasing,
                                                 # f-number strictly increasing

Interpolation rule between rows -- the same rule as the planner's twin,
planner/lens_calibration.py (the driver may not import the planner, so it is
implemented here again; tests/unit/test_lens_calibration.py checks that the two
agree to 1e-9 relative, both ways):

- focus: **1/D is piecewise linear in counts.** A focusing helicoid moves the lens,
  i.e. the image distance d, about linearly in counts, and by the thin lens
  1/D = 1/f - 1/d; over the small extension of a focusing lens 1/D is close to
  linear in d, far closer than D is (D runs off to infinity at the far stop). It
  also admits an ``.inf`` row (1/D = 0). See :func:`_interp_inverse`.
- aperture: **log N is piecewise linear in step** (the controller's steps are equal
  fractions of a stop, and a stop is a factor sqrt(2) in N). See :func:`_interp_log`.

Both directions use the same rule, so counts -> distance -> counts round-trips. At
a table row the table's own value is returned exactly. Outside the table range
nothing is extrapolated: ``SetpointOutOfRange`` names the value and the limit (NaN
is refused the same way).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import SetpointOutOfRange

# relative slack on the f-number range check (as in the planner): f_number_from_step is
# exp(log N), which may come back one ulp outside the table at its last row
_F_NUMBER_RANGE_RTOL = 1e-12


def _check_table(rows, name: str, *, x_name: str, y_name: str,
                 y_increasing: bool | None, allow_inf_y: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Validate a 2-column table; raise ValueError naming the row on failure.

    Returns (x, y) float arrays of shape (N,). ``y_increasing`` None means the y
    column may be monotone in either direction (but strictly, and one direction).
    ``allow_inf_y`` admits +inf in the y column (a focus distance at the infinity stop).
    """
    if not isinstance(rows, (list, tuple)) or len(rows) < 2:
        raise ValueError(f"{name}: needs at least 2 rows of [{x_name}, {y_name}]")
    xs, ys = [], []
    for i, row in enumerate(rows):
        if (not isinstance(row, (list, tuple)) or len(row) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)):
            raise ValueError(f"{name}[{i}]: expected [{x_name}, {y_name}] as two numbers, got {row!r}")
        x, y = float(row[0]), float(row[1])
        y_ok = math.isfinite(y) or (allow_inf_y and y == math.inf)
        if not (math.isfinite(x) and y_ok):
            raise ValueError(f"{name}[{i}]: values must be finite, got {row!r}")
        xs.append(x)
        ys.append(y)
    x = np.asarray(xs)
    y = np.asarray(ys)
    for i in range(1, len(x)):
        if not x[i] > x[i - 1]:
            raise ValueError(f"{name}[{i}]: {x_name} {xs[i]:g} is not greater than "
                             f"the previous row's {xs[i - 1]:g} (must increase strictly)")
    if y_increasing is None:
        y_increasing = bool(y[1] > y[0])
    for i in range(1, len(y)):
        # compare the values, not their difference: inf - inf is nan, inf > inf is False
        ok = y[i] > y[i - 1] if y_increasing else y[i] < y[i - 1]
        if not ok:
            direction = "increase" if y_increasing else "decrease"
            raise ValueError(f"{name}[{i}]: {y_name} {ys[i]:g} breaks monotonicity "
                             f"(previous {ys[i - 1]:g}; must {direction} strictly)")
    return x, y


# ---- the interpolation rule (twin of planner/lens_calibration.py) ---------------------
def _interp_inverse(x, xp, yp):
    """y at x with 1/y piecewise linear in x between rows (the focus rule).

    x: array (...); xp: strictly increasing (N,); yp: > 0, strictly monotone, +inf
    allowed (N,). Returns float array (...) (+inf where 1/y is 0). At a row the row's
    own y is returned exactly. No range check here.
    """
    with np.errstate(divide="ignore"):
        inv = np.interp(x, xp, 1.0 / yp)
        out = 1.0 / inv
    return _snap_rows(out, x, xp, yp)


def _interp_inverse_x(y, xp, yp):
    """The x at which :func:`_interp_inverse` gives y: x is piecewise linear in 1/y.

    y: array (...) > 0 (+inf allowed); xp, yp as in :func:`_interp_inverse`."""
    with np.errstate(divide="ignore"):
        inv_p = 1.0 / yp
        inv = 1.0 / y
    if inv_p[0] > inv_p[-1]:                 # np.interp needs increasing abscissae
        inv_p, xp = inv_p[::-1], xp[::-1]
    return np.interp(inv, inv_p, xp)


def _interp_log(x, xp, yp):
    """y at x with log y piecewise linear in x between rows (the aperture rule).

    x: array (...); xp strictly increasing (N,); yp > 0 strictly increasing (N,).
    At a row the row's own y is returned exactly. No range check here.
    """
    out = np.exp(np.interp(x, xp, np.log(yp)))
    return _snap_rows(out, x, xp, yp)


def _interp_log_x(y, xp, yp):
    """The x at which :func:`_interp_log` gives y: x is piecewise linear in log y."""
    return np.interp(np.log(y), np.log(yp), xp)


def _snap_rows(out, x, xp, yp):
    """Replace out where x is exactly a table abscissa by the table's y (1/(1/y) and
    exp(log y) may be an ulp off y)."""
    idx = np.clip(np.searchsorted(xp, x), 0, len(xp) - 1)
    hit = xp[idx] == x
    return np.where(hit, yp[idx], out)


@dataclass(frozen=True)
class LensCalibration:
    """Focus and aperture tables of one lens. Build with ``from_tables``.

    Attributes are float arrays of shape (N,) (focus) and (M,) (aperture).
    ``focus_distance_mm`` may hold +inf at one end (the infinity stop).
    """
    focus_counts: np.ndarray
    focus_distance_mm: np.ndarray
    aperture_steps: np.ndarray
    aperture_f_numbers: np.ndarray

    @classmethod
    def from_tables(cls, focus_rows, aperture_rows) -> "LensCalibration":
        """Parse the two tables; ValueError names the row that is wrong."""
        fc, fd = _check_table(focus_rows, "focus", x_name="counts", y_name="distance_mm",
                              y_increasing=None, allow_inf_y=True)
        if np.any(fd <= 0):
            i = int(np.argmax(fd <= 0))
            raise ValueError(f"focus[{i}]: distance_mm must be > 0, got {fd[i]:g}")
        if np.any(fc < 0):
            i = int(np.argmax(fc < 0))
            raise ValueError(f"focus[{i}]: counts must be >= 0, got {fc[i]:g}")
        for i, c in enumerate(fc):
            if c != int(c):
                raise ValueError(f"focus[{i}]: counts must be an integer, got {c:g}")
        ast, af = _check_table(aperture_rows, "aperture", x_name="step", y_name="f_number",
                               y_increasing=True)
        for i, s in enumerate(ast):
            if s != int(s) or s < 0:
                raise ValueError(f"aperture[{i}]: step must be an integer >= 0, got {s:g}")
        if np.any(af <= 0):
            i = int(np.argmax(af <= 0))
            raise ValueError(f"aperture[{i}]: f_number must be > 0, got {af[i]:g}")
        for a in (fc, fd, ast, af):
            a.setflags(write=False)
        return cls(fc, fd, ast, af)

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
    def distance_from_counts(self, counts):
        """Focus distance (mm, inf at an .inf row) at encoder ``counts``, 1/D linear in
        counts between rows; scalar or array (N,) -> same shape."""
        lo, hi = self.focus_count_range
        a = _refuse_outside(counts, lo, hi,
                            lambda v: f"focus counts {v:g} outside the calibrated range [{lo}, {hi}]")
        return _out(_interp_inverse(a, self.focus_counts, self.focus_distance_mm))

    def counts_from_distance(self, distance_mm):
        """Encoder counts (float; round before sending) focusing at ``distance_mm``,
        counts linear in 1/D between rows; scalar or array (N,) -> same shape."""
        lo, hi = self.focus_distance_range_mm
        a = _refuse_outside(distance_mm, lo, hi,
                            lambda v: f"focus distance {v:g} mm outside the calibrated range "
                                      f"[{lo:g}, {hi:g}] mm")
        return _out(_interp_inverse_x(a, self.focus_counts, self.focus_distance_mm))

    # ---- aperture -------------------------------------------------------------
    def f_number_from_step(self, step):
        """f-number at aperture ``step``, log N linear in step between rows."""
        lo, hi = self.aperture_step_range
        a = _refuse_outside(step, lo, hi,
                            lambda v: f"aperture step {v:g} outside the lens range [{lo}, {hi}]")
        return _out(_interp_log(a, self.aperture_steps, self.aperture_f_numbers))

    def step_from_f_number(self, f_number):
        """Aperture step (float; round before sending) for ``f_number``, step linear in
        log N between rows."""
        lo, hi = self.f_number_range
        a = _refuse_outside(f_number, lo * (1 - _F_NUMBER_RANGE_RTOL), hi * (1 + _F_NUMBER_RANGE_RTOL),
                            lambda v: f"f-number {v:g} outside the lens range [f/{lo:g}, f/{hi:g}]")
        return _out(_interp_log_x(a, self.aperture_steps, self.aperture_f_numbers))

    def as_tables(self) -> dict:
        """The plain-table form (as in the cell config)."""
        return {
            "focus": [[int(c), float(d)] for c, d in zip(self.focus_counts, self.focus_distance_mm)],
            "aperture": [[int(s), float(f)] for s, f in zip(self.aperture_steps, self.aperture_f_numbers)],
        }


def _refuse_outside(x, lo, hi, message) -> np.ndarray:
    """x as a float array, refusing values outside [lo, hi] (and NaN) with
    SetpointOutOfRange(message(first offending value)); never clips."""
    a = np.asarray(x, dtype=float)
    bad = ~((a >= lo) & (a <= hi))
    if np.any(bad):
        raise SetpointOutOfRange(message(float(np.atleast_1d(a)[np.atleast_1d(bad)][0])), device="lens")
    return a


def _out(v):
    v = np.asarray(v, float)
    return float(v) if v.ndim == 0 else v
