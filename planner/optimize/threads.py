"""One BLAS/OpenMP thread inside the planner's optimizers.

Threaded BLAS sums in a thread-count-dependent order, so an optimizer that takes many
small linear-algebra steps (SLSQP's QP, CMA-ES's eigendecomposition) walks a different
path with 1 thread than with 2, and can end at a different setting (H12+W10: total MSE
2.707e-4 with one thread, 2.650e-4 with the default). The planner's arrays are small, so
one thread also costs nothing measurable. ``single_threaded`` pins it for the call.
"""
from __future__ import annotations

import functools
from typing import Callable, ParamSpec, TypeVar

from threadpoolctl import threadpool_limits

P = ParamSpec("P")
R = TypeVar("R")


def single_threaded(fn: Callable[P, R]) -> Callable[P, R]:
    """Decorator: run ``fn`` with every BLAS and OpenMP pool limited to one thread."""
    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with threadpool_limits(limits=1):
            return fn(*args, **kwargs)
    return wrapper
