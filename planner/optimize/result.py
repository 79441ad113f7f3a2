"""The result object every pose optimizer returns (never an exception on non-convergence).

In the spirit of ``scipy.optimize.OptimizeResult``: the optimizers report what
they found and whether it is acceptable; callers decide what to do with a
failure.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class OptimizeResult:
    """Outcome of one optimization run.

    x: (6,) best decision vector found (the problem's parametrisation).
    objective: problem objective at ``x`` (the value minimised).
    margins: (m,) constraint margins at ``x`` (<= 0 feasible).
    success: ``x`` is feasible and the method stopped by its own convergence test.
    feasible: every margin <= the feasibility tolerance.
    message: why the method stopped.
    evaluations: decision vectors evaluated (rows passed to the problem).
    iterations: iterations / generations of the method.
    time_s: wall-clock seconds, set-up included.
    method: name of the method.
    history: method-specific per-iteration records (e.g. GA total fitness).
    extra: anything else worth keeping (per-entity probabilities at ``x``, ...).
    """

    x: np.ndarray
    objective: float
    margins: np.ndarray
    success: bool
    feasible: bool
    message: str
    evaluations: int
    iterations: int
    time_s: float
    method: str
    history: list[Any] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def max_violation(self) -> float:
        """Largest constraint margin (<= 0 when feasible); -inf without constraints."""
        m = np.asarray(self.margins, float)
        return float(m.max()) if m.size else float("-inf")

    def summary(self) -> str:
        return (f"{self.method}: objective {self.objective:.6g}, "
                f"{'feasible' if self.feasible else f'INFEASIBLE (max margin {self.max_violation:.3g})'}, "
                f"{self.evaluations} evaluations, {self.iterations} iterations, "
                f"{self.time_s:.3f} s: {self.message}")


# The optimizers `viper plan --optimizer` offers (planner.optimize.run.run_optimizer runs them).
OPTIMIZERS = ("default", "nlp", "ga", "de", "mvp")
