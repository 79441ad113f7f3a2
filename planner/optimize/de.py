"""scipy's differential evolution on a planning problem (a reference optimizer for the benchmarks)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from planner.optimize.threads import single_threaded

if TYPE_CHECKING:
    from planner.optimize.problem import Problem
    from planner.optimize.result import OptimizeResult


@single_threaded
def optimize_de(problem: Problem, rng: np.random.Generator | int | None, *, popsize: int = 15,
                maxiter: int = 300, tol: float = 1e-6) -> OptimizeResult:
    """scipy.optimize.differential_evolution on the problem (vectorised; infeasible points
    ranked after feasible ones by their total violation). -> OptimizeResult."""
    import time as _time

    from scipy.optimize import differential_evolution

    from planner.optimize.result import OptimizeResult
    t0 = _time.perf_counter()
    ev0 = problem.evaluations

    def fun(Xt: np.ndarray) -> np.ndarray:
        f, g = problem.evaluate(np.asarray(Xt).T)
        viol = np.maximum(g, 0).sum(axis=1)
        pen: np.ndarray = np.where(viol <= 0, f, 1e6 + viol)
        return pen

    r = differential_evolution(fun, list(zip(problem.lower, problem.upper)), vectorized=True, updating="deferred",
                               popsize=popsize, maxiter=maxiter, tol=tol, seed=rng, polish=False)
    f, g = problem.evaluate(r.x[None])
    feas = bool(np.all(g[0] <= 0))
    return OptimizeResult(x=r.x, objective=float(f[0]), margins=g[0], success=bool(r.success) and feas,
                          feasible=feas, message=str(r.message), evaluations=problem.evaluations - ev0,
                          iterations=int(r.nit), time_s=_time.perf_counter() - t0, method="de")
