"""The plan file's field types for its schema (planner/plan_schema.py, on common.schema), in
the plan reader's words (``0.4 below the limit > 0.5``, ``expected a 4x4 matrix``), and
:class:`PlanErrors`, every problem of one plan file. Each problem is a
:class:`common.errors.ConfigError` naming the file, the dotted field
(``settings[1].entities.slot.sd_mm``) and the reason.
"""
from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator
from pydantic_core import PydanticCustomError

from common.errors import ConfigError
from common.limits import MAX_DELAY_S      # the engine's longest wait (controller/sequencer/messages.py)


class PlanErrors(ConfigError):
    """Several problems of one plan file, found in one pass: behaves as the first
    (file, field, reason); ``errors`` lists them all."""

    def __init__(self, errors: list[ConfigError]):
        first = errors[0]
        super().__init__(first.file, first.field, first.reason)
        self.errors = list(errors)


def _fail(reason: str) -> PydanticCustomError:
    return PydanticCustomError("viper_plan", "{reason}", {"reason": reason})


def number(v: Any, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           hi_open: bool = False) -> float:
    """A finite number within the limits (the plan reader's words), as float."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _fail(f"expected a number, got {type(v).__name__} {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise _fail(f"must be finite, got {v!r}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise _fail(f"{v!r} below the limit {'>' if lo_open else '>='} {lo}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise _fail(f"{v!r} above the limit {'<' if hi_open else '<='} {hi}")
    return x


def Num(**limits: Any) -> Any:
    """A plan number field: ``Num(lo=0, lo_open=True)`` is > 0."""
    return Annotated[float, BeforeValidator(lambda v: number(v, **limits))]


def _integer(v: Any, lo: int | None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(f"expected an integer, got {type(v).__name__} {v!r}")
    if lo is not None and v < lo:
        raise _fail(f"{v!r} below the limit >= {lo}")
    return int(v)


def Int(lo: int | None = None) -> Any:
    return Annotated[int, BeforeValidator(lambda v: _integer(v, lo))]


def _string(v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise _fail(f"expected a non-empty string, got {type(v).__name__} {v!r}")
    return v


Str = Annotated[str, BeforeValidator(_string)]


def transform(v: Any) -> np.ndarray:
    """A 4x4 rigid transform (mm): numbers, last row 0 0 0 1, a proper rotation."""
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise _fail("expected a 4x4 matrix of numbers (mm)") from None
    if a.shape != (4, 4):
        raise _fail(f"expected a 4x4 matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise _fail("matrix has non-finite entries")
    if not np.allclose(a[3], [0, 0, 0, 1], atol=1e-9):
        raise _fail(f"last row must be [0, 0, 0, 1], got {a[3].tolist()}")
    r = a[:3, :3]
    orth = float(np.max(np.abs(r.T @ r - np.eye(3))))
    if orth > 1e-6 or np.linalg.det(r) < 0:
        raise _fail(f"rotation part is not a proper rotation (|R^T R - I| = {orth:.2e})")
    return a


Transform = Annotated[Any, BeforeValidator(transform)]


def _window(v: Any) -> tuple[float, float]:
    """A setting's time window [t0, t1] (s after the part trigger): two numbers,
    0 <= t0 <= MAX_DELAY_S (the engine's longest delay), t0 < t1."""
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise _fail(f"expected [t0, t1] in seconds after the part trigger, got {v!r}")
    return v[0], v[1]


Window = Annotated[tuple[Num(lo=0, hi=MAX_DELAY_S), Num()], BeforeValidator(_window)]  # type: ignore[misc]


def _quantiles(q: Any) -> Any:
    if not isinstance(q, list) or len(q) < 2 or not all(isinstance(x, list) and len(x) == 2 for x in q):
        raise _fail("expected a list of at least two [p, x_mm] pairs")
    return q


Quantiles = Annotated[tuple[tuple[Num(lo=0, hi=1), Num()], ...], BeforeValidator(_quantiles)]  # type: ignore[misc]


def non_empty(kind: type, reason: str) -> Any:
    """A before-validator: the value is a non-empty ``kind`` (dict, list), else ``reason``."""
    def check(v: Any) -> Any:
        if not isinstance(v, kind) or not v:
            raise _fail(reason)
        return v
    return BeforeValidator(check)


def of_kind(kind: type, reason: str) -> Any:
    """A before-validator: the value is a ``kind`` (dict, list), else ``reason``."""
    def check(v: Any) -> Any:
        if not isinstance(v, kind):
            raise _fail(reason)
        return v
    return BeforeValidator(check)


def one_of(*choices: str) -> Any:
    """One of ``choices``: ``expected virtual or type1, got 'x'``."""
    def check(v: Any) -> Any:
        if v not in choices:
            raise _fail(f"expected {' or '.join(choices)}, got {v!r}")
        return v
    return Annotated[str, BeforeValidator(check)]


def not_none(v: Any) -> Any:
    """A before-validator for an optional section: absent is none, ``key:`` with no value a problem."""
    if v is None:
        raise _fail("missing (the key has no value)")
    return v
