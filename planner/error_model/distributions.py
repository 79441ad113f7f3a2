"""The error distributions the decision rule uses, and the split of one entity's error by what
repeated looks share: pure numerics, shared by the planner and the plan as read
(planner/plan_model.py) and the decision (controller/decision.py re-exports every name).

Distributions are small objects with a vectorised ``cdf(x)``, ``ppf(p)`` and a ``mean``
(:class:`Gaussian`, :class:`QuantileTable`, :class:`CdfDistribution`); anything with ``cdf``
and ``mean`` works (:class:`ErrorDistribution`). :class:`ErrorSplit` is one entity's error at
one setting, e = mean + F + M + I (docs/planning.md,
"The capability record"), and :func:`split_from_fields` reads it from a plan's fields.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Protocol, runtime_checkable

import numpy as np
from scipy import optimize, special

@runtime_checkable
class ErrorDistribution(Protocol):
    @property
    def mean(self) -> float: ...

    def cdf(self, x): ...


# --------------------------------------------------------------------------- distributions

@dataclass(frozen=True)
class Gaussian:
    """Normal distribution N(mean, sd^2) (mm). sd = 0 is a point mass at mean."""
    mean: float
    sd: float

    def __post_init__(self):
        if not math.isfinite(self.mean):
            raise ValueError(f"Gaussian: mean must be finite, got {self.mean!r}")
        if not (math.isfinite(self.sd) and self.sd >= 0):
            raise ValueError(f"Gaussian: sd must be finite and >= 0, got {self.sd!r}")

    def cdf(self, x):
        x = np.asarray(x, dtype=float)
        if self.sd == 0:
            out = (x >= self.mean).astype(float)
        else:
            out = special.ndtr((x - self.mean) / self.sd)
        return out if out.ndim else float(out)

    def ppf(self, p):
        p = np.asarray(p, dtype=float)
        out = self.mean + self.sd * special.ndtri(p)
        return out if out.ndim else float(out)

    def sample(self, rng: np.random.Generator, size) -> np.ndarray:
        return rng.normal(self.mean, self.sd, size)


class QuantileTable:
    """Distribution given by quantiles: ``p`` (increasing, in [0, 1]) and ``x`` (mm,
    increasing). The CDF is piecewise linear through the points; below the
    first and above the last point the end segments are extended linearly to
    probability 0 and 1 (so the tails are bounded, and stated, not guessed)."""

    def __init__(self, p, x, mean: float | None = None):
        p = np.asarray(p, dtype=float)
        x = np.asarray(x, dtype=float)
        if p.ndim != 1 or p.shape != x.shape or p.size < 2:
            raise ValueError(f"QuantileTable: need two equal-length 1-D arrays of at least 2 points, "
                             f"got shapes {p.shape} and {x.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(x))):
            raise ValueError("QuantileTable: quantiles must be finite")
        if p[0] < 0 or p[-1] > 1 or np.any(np.diff(p) <= 0):
            raise ValueError(f"QuantileTable: probabilities must increase strictly within [0, 1], got {p.tolist()}")
        if np.any(np.diff(x) <= 0):
            raise ValueError(f"QuantileTable: quantile values must increase strictly, got {x.tolist()}")
        ps, xs = list(p), list(x)
        if ps[0] > 0:
            slope = (x[1] - x[0]) / (p[1] - p[0])
            ps.insert(0, 0.0)
            xs.insert(0, x[0] - p[0] * slope)
        if ps[-1] < 1:
            slope = (x[-1] - x[-2]) / (p[-1] - p[-2])
            ps.append(1.0)
            xs.append(x[-1] + (1 - p[-1]) * slope)
        self._p = np.array(ps)
        self._x = np.array(xs)
        table_mean = float(np.sum(np.diff(self._p) * (self._x[1:] + self._x[:-1]) / 2))
        self.mean = table_mean if mean is None else float(mean)

    def cdf(self, x):
        out = np.interp(np.asarray(x, dtype=float), self._x, self._p, left=0.0, right=1.0)
        return out if np.ndim(out) else float(out)

    def ppf(self, p):
        out = np.interp(np.asarray(p, dtype=float), self._p, self._x)
        return out if np.ndim(out) else float(out)

    def sample(self, rng: np.random.Generator, size) -> np.ndarray:
        return self.ppf(rng.uniform(0.0, 1.0, size))

    def __repr__(self) -> str:
        return f"QuantileTable({len(self._p)} points, mean={self.mean:.6g})"


class CdfDistribution:
    """Wraps a planner-supplied ``cdf`` callable (vectorised or scalar)."""

    def __init__(self, cdf: Callable, mean: float):
        self._cdf = cdf
        self.mean = float(mean)

    def cdf(self, x):
        x = np.asarray(x, dtype=float)
        try:
            out = np.asarray(self._cdf(x), dtype=float)
            if out.shape != x.shape:
                raise ValueError
        except (TypeError, ValueError):
            out = np.vectorize(lambda v: float(self._cdf(v)), otypes=[float])(x)
        return out if out.ndim else float(out)

    def ppf(self, p):
        return _quantile_by_search(self, float(p))


def _quantile_by_search(dist, p: float) -> float:
    width = 1.0
    lo, hi = dist.mean - width, dist.mean + width
    for _ in range(60):
        if dist.cdf(lo) < p:
            break
        lo -= width
        width *= 2
    width = 1.0
    for _ in range(60):
        if dist.cdf(hi) > p:
            break
        hi += width
        width *= 2
    return float(optimize.brentq(lambda v: dist.cdf(v) - p, lo, hi, xtol=1e-12))


def quantile(dist, p: float) -> float:
    ppf = getattr(dist, "ppf", None)
    return float(ppf(p)) if ppf is not None else _quantile_by_search(dist, p)


# --------------------------------------------------------------------------- the split of repeated looks

IN_PLACE, MOVE_AWAY, NEXT_SETTING = "in_place", "move_away", "next_setting"
# A repeated look at the same setting is worth its cycle time only if the mean of two looks
# has a clearly smaller error sd than one look: at least this relative reduction.
MIN_GAIN = 0.05


@dataclass(frozen=True)
class ErrorSplit:
    """One entity's error at one setting, split by what repeated looks share (mm):

        e = mean + F + M + I

    F (``fixed_sd_mm``): common to every look at this setting of this part, also after
    moving away and back (the per-pose systematic robot error, calibration, the edge's
    own systematic localisation error);
    M (``move_sd_mm``): common to looks taken without moving, drawn anew when the arm
    moves away and comes back (robot repeatability);
    I (``independent_sd_mm``): drawn anew by every capture (sensor noise).
    Each is Gaussian with mean 0; ``shared_sd_mm`` = sqrt(F^2 + M^2) is what looks at the
    same setting share when the arm does not move."""
    mean_mm: float
    fixed_sd_mm: float
    move_sd_mm: float
    independent_sd_mm: float
    source: str = "planned"       # where the split comes from (planned | certified | all-shared fallback)
    n: int | None = None          # certified: the gauge study's repeats the parts were estimated from

    def __post_init__(self):
        for k in ("fixed_sd_mm", "move_sd_mm", "independent_sd_mm"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"ErrorSplit: {k} must be finite and >= 0, got {v!r}")

    @classmethod
    def all_shared(cls, mean_mm: float, sd_mm: float) -> "ErrorSplit":
        """No split known: the whole error is shared by repeated looks (conservative: a
        repeated look then adds nothing, and the rule does not count on averaging)."""
        return cls(float(mean_mm), float(sd_mm), 0.0, 0.0, "all-shared fallback")

    @property
    def shared_sd_mm(self) -> float:
        return math.hypot(self.fixed_sd_mm, self.move_sd_mm)

    @property
    def sd_mm(self) -> float:
        return math.sqrt(self.fixed_sd_mm ** 2 + self.move_sd_mm ** 2 + self.independent_sd_mm ** 2)

    def components(self, mode: str) -> tuple[float, float]:
        """(sd shared by the looks, sd drawn anew per look) for re-looks in ``mode``."""
        if mode == MOVE_AWAY:
            return self.fixed_sd_mm, math.hypot(self.move_sd_mm, self.independent_sd_mm)
        return self.shared_sd_mm, self.independent_sd_mm

    def looks_sd(self, k: int, mode: str = IN_PLACE) -> float:
        """sd of the error of the mean of ``k`` looks at this setting (``mode``: the arm stays,
        in_place, or moves away and back before every repeated look, move_away)."""
        shared, per_look = self.components(mode)
        return math.sqrt(shared ** 2 + per_look ** 2 / max(int(k), 1))

    def remeasure_mode(self) -> str:
        """How to look again at this setting: ``move_away`` only where moving away and back
        decorrelates the error enough to matter (the mean of two looks has at least MIN_GAIN
        less sd than staying), else ``in_place`` if staying and capturing again helps by
        MIN_GAIN, else ``next_setting`` (a repeated look here would share nearly all of its
        error with the first)."""
        one = self.sd_mm
        if one == 0:
            return NEXT_SETTING
        stay, move = self.looks_sd(2, IN_PLACE), self.looks_sd(2, MOVE_AWAY)
        if move <= (1 - MIN_GAIN) * stay and move <= (1 - MIN_GAIN) * one:
            return MOVE_AWAY
        if stay <= (1 - MIN_GAIN) * one:
            return IN_PLACE
        return NEXT_SETTING

    def distribution_of_mean(self, k: int, mode: str, single=None):
        """Error distribution of the mean of ``k`` looks. For k = 1 the setting's own
        distribution ``single`` (quantile table or Gaussian) when given; for k > 1 that
        distribution scaled about its mean by looks_sd(k) / sd (a Gaussian when it has no
        quantiles)."""
        if k <= 1 and single is not None:
            return single
        sd = self.looks_sd(k, mode)
        if isinstance(single, QuantileTable) and self.sd_mm > 0:
            f = sd / self.sd_mm
            p, x = single._p[1:-1], single._x[1:-1]
            if p.size >= 2:
                return QuantileTable(p, single.mean + f * (x - single.mean), mean=single.mean)
        return Gaussian(self.mean_mm, sd)


def split_from_fields(mean_mm: float, sd_mm: float, shared_sd_mm: float | None = None,
                      independent_sd_mm: float | None = None, budget: dict | None = None,
                      source: str = "planned") -> ErrorSplit:
    """The split of a plan's error model, in the planner's terms (docs/planning.md, "The
    capability record"): ``shared_sd_mm`` is common to every look at the setting, also after
    moving away and back (robot_systematic, quantization, lens, calibration);
    ``independent_sd_mm`` is new at every look that moves away and back
    (robot_repeatability, localisation). Of the independent part, the budget's
    robot-repeatability term (names containing 'repeatab', capped at independent_sd_mm) is
    shared by looks taken without moving (M); the rest is new at every capture (I). A
    missing one of the two is what sd_mm leaves. Without either the whole error is shared
    (:meth:`ErrorSplit.all_shared`)."""
    if shared_sd_mm is None and independent_sd_mm is None:
        return ErrorSplit.all_shared(mean_mm, sd_mm)
    if shared_sd_mm is not None:
        shared = float(shared_sd_mm)
        indep = float(independent_sd_mm) if independent_sd_mm is not None else math.sqrt(
            max(sd_mm ** 2 - shared ** 2, 0.0))
    else:
        assert independent_sd_mm is not None
        indep = float(independent_sd_mm)
        shared = math.sqrt(max(sd_mm ** 2 - indep ** 2, 0.0))
    move = 0.0
    for name, v in (budget or {}).items():
        if "repeatab" in str(name).lower():
            move = math.hypot(move, float(v))
    move = min(move, indep)
    per_capture = math.sqrt(max(indep ** 2 - move ** 2, 0.0))
    return ErrorSplit(float(mean_mm), shared, move, per_capture, source)
