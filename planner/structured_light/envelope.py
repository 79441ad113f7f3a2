"""Exact upper envelope of sinusoids f_k(t) = A_k cos t + B_k sin t + C_k on [0, 2 pi).

Seed 003 sec. 4.3 Step 2 and Algorithm 3 ("maximum angle distance function
sorting"): the angle-distance functions of the hull points are all of this
form; the maximum over them is found by walking from the curve that is highest
at t = 0 to the curve it meets next, using the intersection relation (the
"conjugate curve") instead of sorting all O(n^2) intervals.

Each step intersects the current curve with all others in closed form
(seed 003: theta = +-acos(C) + atan(B/A), written here with atan2 so the
quadrant is right) and keeps the first crossing *upwards* after the current
angle -- of the two roots of A cos t + B sin t = c exactly one is an upward
crossing, so no sorting is needed.  Each step is O(n) and the envelope has
O(n) pieces (two sinusoids meet at most twice: a Davenport-Schinzel sequence
of order 2, at most 2n - 1 pieces), hence O(n^2) overall as in the paper.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Envelope:
    """Upper envelope as pieces: ``start`` (k,), ``end`` (k,) with start[0] = 0,
    end[-1] = 2 pi, ``curve`` (k,) index of the maximal sinusoid on each piece;
    A, B, C the sinusoid coefficients (n,)."""

    start: np.ndarray
    end: np.ndarray
    curve: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Envelope value at angles t (any shape), evaluated piecewise."""
        t = np.mod(np.asarray(t, dtype=float), TWO_PI)
        k = np.clip(np.searchsorted(self.end, t, side="right"), 0, self.curve.size - 1)
        c = self.curve[k]
        v: np.ndarray = self.A[c] * np.cos(t) + self.B[c] * np.sin(t) + self.C[c]
        return v

    def minimum(self, prefer: float | None = None) -> tuple[float, float]:
        """(t*, value) of the envelope minimum, exact per piece (end points and
        the interior minimum of each piece's sinusoid).  Among equal minima
        (within 1e-12, e.g. two identical cameras 180 deg apart) the one
        nearest to ``prefer`` (rad) is returned."""
        a, b = self.A[self.curve], self.B[self.curve]
        tmin = np.mod(np.arctan2(b, a) + np.pi, TWO_PI)  # minimum of R cos(t - phi)
        inside = (tmin > self.start) & (tmin < self.end)
        cand_t = np.concatenate([self.start, self.end, tmin[inside]])
        cand_c = np.concatenate([self.curve, self.curve, self.curve[inside]])
        vals = self.A[cand_c] * np.cos(cand_t) + self.B[cand_c] * np.sin(cand_t) + self.C[cand_c]
        k = int(np.argmin(vals))
        if prefer is not None:
            ties = np.nonzero(vals <= vals[k] + 1e-12 * max(1.0, abs(float(vals[k]))))[0]
            gap = np.abs(np.mod(cand_t[ties] - prefer + np.pi, TWO_PI) - np.pi)
            k = int(ties[np.argmin(gap)])
        return float(np.mod(cand_t[k], TWO_PI)), float(vals[k])


def sinusoid_values(A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike, t: npt.ArrayLike) -> np.ndarray:
    """(n, len(t)) values of the sinusoids at angles t (for dense scans)."""
    tt = np.asarray(t, dtype=float)
    v: np.ndarray = (np.asarray(A)[:, None] * np.cos(tt) + np.asarray(B)[:, None] * np.sin(tt)
                     + np.asarray(C)[:, None])
    return v


def _highest_at(t: float, A: np.ndarray, B: np.ndarray, C: np.ndarray, cand: np.ndarray, tol: float) -> int:
    """Index in ``cand`` of the curve highest just after t: by value, then slope, then curvature."""
    ct, st = np.cos(t), np.sin(t)
    keys = [A[cand] * ct + B[cand] * st + C[cand],
            -A[cand] * st + B[cand] * ct,
            -A[cand] * ct - B[cand] * st]
    sel = cand
    for key_all in keys:
        key = key_all[np.isin(cand, sel)]
        keep = key >= key.max() - tol
        sel = sel[keep]
        if sel.size == 1:
            break
    return int(sel[0])


def upper_envelope(A: np.ndarray, B: np.ndarray, C: np.ndarray, tol: float = 1e-10) -> Envelope:
    """Seed 003 Algorithm 3: the exact maximum of n sinusoids over one turn.

    A, B, C : (n,) coefficients of f_k(t) = A_k cos t + B_k sin t + C_k.
    Returns an :class:`Envelope`; pieces of zero length are not produced.
    Raises RuntimeError if the walk does not close (it is bounded by 6n + 8
    steps; the true number of pieces is at most 2n - 1).
    """
    A = np.asarray(A, dtype=float).reshape(-1)
    B = np.asarray(B, dtype=float).reshape(-1)
    C = np.asarray(C, dtype=float).reshape(-1)
    n = A.size
    if n == 0 or B.size != n or C.size != n:
        raise ValueError("upper_envelope: need n >= 1 sinusoids with equal-length A, B, C")
    scale = max(1.0, float(np.max(np.abs(np.concatenate([A, B, C])))))
    vtol = tol * scale
    all_idx = np.arange(n)
    cur = _highest_at(0.0, A, B, C, all_idx, vtol)
    t = 0.0
    ang_tol = 1e-9
    starts, ends, curves = [], [], []
    for _ in range(6 * n + 8):
        dA, dB, dC = A - A[cur], B - B[cur], C - C[cur]
        R = np.hypot(dA, dB)
        ok = R > vtol
        ratio = np.where(ok, -dC / np.where(ok, R, 1.0), 2.0)
        ok &= np.abs(ratio) < 1.0 - 1e-14          # tangency is not a crossing
        ok[cur] = False
        phi = np.arctan2(dB, dA)
        root = phi - np.arccos(np.clip(ratio, -1, 1))  # the upward crossing of f_k - f_cur
        dt = np.mod(root - t, TWO_PI)
        # a crossing at t itself (either side, numerically): switch at once if
        # the other curve really rises faster here; otherwise it is not ahead
        at_t = ok & ((dt < ang_tol) | (dt > TWO_PI - ang_tol))
        slope = -dA * np.sin(t) + dB * np.cos(t)
        now = np.nonzero(at_t & (slope > 1e-12 * scale))[0]
        if now.size:  # all of them meet cur at t: the steepest (then most curved) leads
            curv = -dA[now] * np.cos(t) - dB[now] * np.sin(t)
            top = now[slope[now] >= slope[now].max() - 1e-12 * scale]
            cur = int(top[np.argmax(curv[np.isin(now, top)])])
            continue
        dt = np.where(ok & ~at_t, dt, np.inf)
        step = float(dt.min()) if n > 1 else np.inf
        if not np.isfinite(step) or t + step >= TWO_PI - ang_tol:
            starts.append(t); ends.append(TWO_PI); curves.append(cur)
            return Envelope(np.asarray(starts), np.asarray(ends), np.asarray(curves, dtype=int), A, B, C)
        nxt_cand = np.nonzero(dt <= step + ang_tol)[0]
        t_new = t + step
        nxt = _highest_at(t_new, A, B, C, np.append(nxt_cand, cur), vtol)
        if nxt == cur:  # numerical tie: nothing really overtakes; advance
            nxt = int(nxt_cand[0])
        starts.append(t); ends.append(t_new); curves.append(cur)
        t, cur = t_new, nxt
    raise RuntimeError("upper envelope walk did not close")


def envelope_minimum(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[float, float, Envelope]:
    """argmin over t of max_k f_k(t): returns (t*, min value, envelope)."""
    env = upper_envelope(A, B, C)
    t, v = env.minimum()
    return t, v, env
