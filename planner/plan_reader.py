"""Field access for the one plan loader (planner/plan_model.py): every problem is a
:class:`common.errors.ConfigError` naming the file, the dotted field
(``settings[1].entities.slot.sd_mm``) and the reason.
"""
from __future__ import annotations

import math
from typing import NoReturn

import numpy as np

from common.errors import ConfigError, unknown_key_reason
from common.limits import MAX_DELAY_S      # the engine's longest wait (controller/sequencer/messages.py)


class PlanErrors(ConfigError):
    """Several problems of one plan file, found in one pass: behaves as the first
    (file, field, reason); ``errors`` lists them all."""

    def __init__(self, errors: list[ConfigError]):
        first = errors[0]
        super().__init__(first.file, first.field, first.reason)
        self.errors = list(errors)


def join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else str(key)


class FieldReader:
    """Typed reads of one plan document's fields; each failure names ``source`` and the field."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, fld: str, reason: str) -> NoReturn:
        raise ConfigError(self.source, fld, reason)

    def mapping(self, v, fld, required: set[str], optional: set[str]) -> dict:
        if not isinstance(v, dict):
            self.fail(fld or "(top level)", f"expected a mapping, got {type(v).__name__}")
        unknown = sorted(set(map(str, v)) - required - optional)
        if unknown:
            self.fail(join(fld, unknown[0]), unknown_key_reason(unknown[0], required | optional))
        for k in sorted(required):
            if k not in v:
                self.fail(join(fld, k), "missing")
        return v

    def number(self, v, fld, *, lo=None, hi=None, lo_open=False, hi_open=False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(fld, f"expected a number, got {type(v).__name__} {v!r}")
        x = float(v)
        if not math.isfinite(x):
            self.fail(fld, f"must be finite, got {v!r}")
        if lo is not None and (x < lo or (lo_open and x == lo)):
            self.fail(fld, f"{v!r} below the limit {'>' if lo_open else '>='} {lo}")
        if hi is not None and (x > hi or (hi_open and x == hi)):
            self.fail(fld, f"{v!r} above the limit {'<' if hi_open else '<='} {hi}")
        return x

    def integer(self, v, fld, lo=None) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(fld, f"expected an integer, got {type(v).__name__} {v!r}")
        if lo is not None and v < lo:
            self.fail(fld, f"{v!r} below the limit >= {lo}")
        return int(v)

    def string(self, v, fld) -> str:
        if not isinstance(v, str) or not v.strip():
            self.fail(fld, f"expected a non-empty string, got {type(v).__name__} {v!r}")
        return v

    def transform(self, v, fld) -> np.ndarray:
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            self.fail(fld, "expected a 4x4 matrix of numbers (mm)")
        if a.shape != (4, 4):
            self.fail(fld, f"expected a 4x4 matrix, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            self.fail(fld, "matrix has non-finite entries")
        if not np.allclose(a[3], [0, 0, 0, 1], atol=1e-9):
            self.fail(fld, f"last row must be [0, 0, 0, 1], got {a[3].tolist()}")
        r = a[:3, :3]
        orth = float(np.max(np.abs(r.T @ r - np.eye(3))))
        if orth > 1e-6 or np.linalg.det(r) < 0:
            self.fail(fld, f"rotation part is not a proper rotation (|R^T R - I| = {orth:.2e})")
        return a

    def window(self, v, fld: str) -> tuple[float, float]:
        """A setting's time window [t0, t1] (s after the part trigger): two numbers,
        0 <= t0 <= MAX_DELAY_S (the engine's longest delay), t0 < t1."""
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            self.fail(fld, f"expected [t0, t1] in seconds after the part trigger, got {v!r}")
        t0 = self.number(v[0], fld + "[0]", lo=0, hi=MAX_DELAY_S)
        t1 = self.number(v[1], fld + "[1]")
        if not t1 > t0:
            self.fail(fld, f"the window must end after it starts: [{t0:g}, {t1:g}] s")
        return t0, t1

    def quantiles(self, q, fld: str) -> tuple:
        if not isinstance(q, list) or len(q) < 2 or not all(isinstance(x, list) and len(x) == 2 for x in q):
            self.fail(fld, "expected a list of at least two [p, x_mm] pairs")
        return tuple((self.number(p, f"{fld}[{k}][0]", lo=0, hi=1), self.number(x, f"{fld}[{k}][1]"))
                     for k, (p, x) in enumerate(q))
