"""Per-lens calibration tables: focus counts <-> focus distance, aperture step <-> f-number.

The cell config carries two plain tables (so any module can read them from the
raw dict without importing this one)::

    lens:
      calibration:
        focus:    [[counts, distance_mm], ...]   # counts strictly increasing,
                                                 # distance strictly monotone
        aperture: [[step, f_number], ...]        # step strictly increasing,
                                                 # f-number strictly increasing

Between rows the tables are interpolated piecewise-linearly, both ways (the
tables are strictly monotone so the inverse is a function). Outside the table
range nothing is extrapolated: ``SetpointOutOfRange`` names the value and the
limit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SetpointOutOfRange


def _check_table(rows, name: str, *, x_name: str, y_name: str,
                 y_increasing: bool | None) -> tuple[np.ndarray, np.ndarray]:
    """Validate a 2-column table; raise ValueError naming the row on failure.

    Returns (x, y) float arrays of shape (N,). ``y_increasing`` None means the y
    column may be monotone in either direction (but strictly, and one direction).
    """
    if not isinstance(rows, (list, tuple)) or len(rows) < 2:
        raise ValueError(f"{name}: needs at least 2 rows of [{x_name}, {y_name}]")
    xs, ys = [], []
    for i, row in enumerate(rows):
        if (not isinstance(row, (list, tuple)) or len(row) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)):
            raise ValueError(f"{name}[{i}]: expected [{x_name}, {y_name}] as two numbers, got {row!r}")
        if not all(np.isfinite(float(v)) for v in row):
            raise ValueError(f"{name}[{i}]: values must be finite, got {row!r}")
        xs.append(float(row[0]))
        ys.append(float(row[1]))
    x = np.asarray(xs)
    y = np.asarray(ys)
    for i in range(1, len(x)):
        if not x[i] > x[i - 1]:
            raise ValueError(f"{name}[{i}]: {x_name} {xs[i]:g} is not greater than "
                             f"the previous row's {xs[i - 1]:g} (must increase strictly)")
    dy = np.diff(y)
    if y_increasing is None:
        y_increasing = bool(dy[0] > 0)
    for i in range(1, len(y)):
        ok = dy[i - 1] > 0 if y_increasing else dy[i - 1] < 0
        if not ok:
            direction = "increase" if y_increasing else "decrease"
            raise ValueError(f"{name}[{i}]: {y_name} {ys[i]:g} breaks monotonicity "
                             f"(previous {ys[i - 1]:g}; must {direction} strictly)")
    return x, y


@dataclass(frozen=True)
class LensCalibration:
    """Focus and aperture tables of one lens. Build with ``from_tables``.

    Attributes are float arrays of shape (N,) (focus) and (M,) (aperture).
    """
    focus_counts: np.ndarray
    focus_distance_mm: np.ndarray
    aperture_steps: np.ndarray
    aperture_f_numbers: np.ndarray

    @classmethod
    def from_tables(cls, focus_rows, aperture_rows) -> "LensCalibration":
        """Parse the two tables; ValueError names the row that is wrong."""
        fc, fd = _check_table(focus_rows, "focus", x_name="counts", y_name="distance_mm",
                              y_increasing=None)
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
        return float(self.focus_distance_mm.min()), float(self.focus_distance_mm.max())

    @property
    def aperture_step_range(self) -> tuple[int, int]:
        return int(self.aperture_steps[0]), int(self.aperture_steps[-1])

    @property
    def f_number_range(self) -> tuple[float, float]:
        return float(self.aperture_f_numbers[0]), float(self.aperture_f_numbers[-1])

    # ---- focus ----------------------------------------------------------------
    def distance_from_counts(self, counts):
        """Focus distance (mm) at encoder ``counts``; scalar or array (N,) -> same shape."""
        lo, hi = self.focus_count_range
        return _checked_interp(counts, lo, hi, self.focus_counts, self.focus_distance_mm,
                               lambda v: f"focus counts {v:g} outside the calibrated range [{lo}, {hi}]")

    def counts_from_distance(self, distance_mm):
        """Encoder counts (float; round before sending) focusing at ``distance_mm``."""
        lo, hi = self.focus_distance_range_mm
        return _checked_interp(distance_mm, lo, hi, self.focus_distance_mm, self.focus_counts,
                               lambda v: f"focus distance {v:g} mm outside the calibrated range "
                                         f"[{lo:g}, {hi:g}] mm")

    # ---- aperture -------------------------------------------------------------
    def f_number_from_step(self, step):
        lo, hi = self.aperture_step_range
        return _checked_interp(step, lo, hi, self.aperture_steps, self.aperture_f_numbers,
                               lambda v: f"aperture step {v:g} outside the lens range [{lo}, {hi}]")

    def step_from_f_number(self, f_number):
        """Aperture step (float; round before sending) for ``f_number``."""
        lo, hi = self.f_number_range
        return _checked_interp(f_number, lo, hi, self.aperture_f_numbers, self.aperture_steps,
                               lambda v: f"f-number {v:g} outside the lens range [f/{lo:g}, f/{hi:g}]")

    def as_tables(self) -> dict:
        """The plain-table form (as in the cell config)."""
        return {
            "focus": [[int(c), float(d)] for c, d in zip(self.focus_counts, self.focus_distance_mm)],
            "aperture": [[int(s), float(f)] for s, f in zip(self.aperture_steps, self.aperture_f_numbers)],
        }


def _checked_interp(x, lo, hi, xp, fp, message):
    """Interpolate the table (xp -> fp) at x, refusing values outside [lo, hi] with
    SetpointOutOfRange(message(first offending value)); never extrapolates or clips."""
    a = np.asarray(x, dtype=float)
    bad = (a < lo) | (a > hi)
    if np.any(bad):
        raise SetpointOutOfRange(message(float(np.atleast_1d(a)[np.atleast_1d(bad)][0])), device="lens")
    xp, fp = np.asarray(xp, float), np.asarray(fp, float)
    if xp[0] > xp[-1]:                   # np.interp needs increasing abscissae
        xp, fp = xp[::-1], fp[::-1]
    out = np.interp(a, xp, fp)
    return float(out) if out.ndim == 0 else out
