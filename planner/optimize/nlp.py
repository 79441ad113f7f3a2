"""VIPER's nonlinear program, seed 000 sec. 4 eq. (31), solved with scipy.

Seed 000 minimises the total MSE E[eps^2](tx, ty, tz, phi, theta, psi) subject to
the resolution (g1), focus (g2a, g2b), field-of-view (g3) and visibility (g4)
constraints with the GRG2 package. Here SLSQP (default) or trust-constr takes
GRG2's place, from a given start. The problem's objective is whatever the
:class:`planner.optimize.problem.Problem` returns (total MSE for the seed-000
reproduction; the same solver serves any smooth objective).

Numerics: the solver works on the unit cube (decision vector scaled by the
bounds) with the objective divided by its magnitude at the start; gradients of
objective and constraints come from one vectorised batch of forward differences
(7 rows per gradient). The result object never raises on non-convergence.

Infeasible starts (both of seed 000's printed starts are: Table 1's violates the field of
view, Table 2's the resolution and the field of view): SLSQP from such a start follows the
machine's numerics, converging on one machine and stopping infeasible on another (4.73e-5 after
300 iterations from Table 2's start was seen). So from an infeasible start a feasibility phase
runs when the solver's own run ends infeasible or unconverged (the nearest feasible point in
the unit cube, by SLSQP on the distance: a projection), the solver restarts from the point it finds (then the
other method, if that run does not converge either); the best feasible end point is returned
(``feasibility_phase=False``: the plain run, which benchmarks/optimizers.py prints as a figure).
"""
from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
import numpy.typing as npt

from planner.optimize.threads import single_threaded
from scipy.optimize import Bounds, NonlinearConstraint, minimize

from planner.optimize.result import OptimizeResult
from planner.optimize.problem import Problem

METHODS = ("SLSQP", "trust-constr")


class _Cache:
    """Evaluates value and forward-difference Jacobian of (objective, margins) in one batch."""

    def __init__(self, problem: Problem, f_scale: float, step: float):
        self.p = problem
        self.f_scale = f_scale
        self.h = step
        self.key: bytes | None = None
        self.key_jac: bytes | None = None
        self.val: tuple[Any, Any] | None = None       # (scaled f, g) at u = key
        self.jac: tuple[Any, Any] | None = None       # (df, dg) at u = key_jac

    def _values(self, u: np.ndarray) -> tuple[Any, Any]:
        k = u.tobytes()
        if k != self.key:
            f, g = self.p.evaluate(self.p.unscale(u)[None, :])
            self.key, self.val = k, (f[0] / self.f_scale, g[0])
        assert self.val is not None
        return self.val

    def _jacobians(self, u: np.ndarray) -> tuple[Any, Any]:
        k = u.tobytes()
        if k != self.key_jac:
            U = np.repeat(u[None, :], 7, axis=0)
            h = np.where(u + self.h <= 1.0, self.h, -self.h)   # stay inside the box
            U[1:] += np.diag(h)
            f, g = self.p.evaluate(self.p.unscale(U))
            f = f / self.f_scale
            self.key, self.val = k, (f[0], g[0])
            self.key_jac = k
            self.jac = ((f[1:] - f[0]) / h, ((g[1:] - g[0]) / h[:, None]).T)
        assert self.jac is not None
        return self.jac

    def f(self, u: np.ndarray) -> Any:
        return self._values(u)[0]

    def g(self, u: np.ndarray) -> Any:
        return self._values(u)[1]

    def df(self, u: np.ndarray) -> Any:
        return self._jacobians(u)[0]

    def dg(self, u: np.ndarray) -> Any:
        return self._jacobians(u)[1]


@single_threaded
def minimize_nlp(problem: Problem, x0: npt.ArrayLike, *, method: str = "SLSQP", maxiter: int = 300,
                 ftol: float = 1e-10, step: float = 1e-7, feasibility_tol: float = 1e-9,
                 feasibility_phase: bool = True) -> OptimizeResult:
    """Solve seed 000 eq. (31) (or any smooth problem) from ``x0`` (6,); from an infeasible
    start that the solver's run does not solve, also from the end of a feasibility phase
    (module docstring), the better kept.

    Returns an :class:`OptimizeResult`; ``success`` means the solver converged and the
    point is feasible (every margin <= ``feasibility_tol``). Never raises on
    non-convergence; bad arguments raise ValueError.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    t0 = time.perf_counter()
    ev0 = problem.evaluations
    x0 = np.asarray(x0, float).reshape(6)
    r = _solve(problem, x0, method, maxiter, ftol, step, feasibility_tol)
    if feasibility_phase and problem.n_constraints and not r.success \
            and np.any(problem.evaluate(x0[None, :])[1][0] > feasibility_tol):
        xf = _feasible_point(problem, x0, step, feasibility_tol)
        methods = (method,) + tuple(k for k in METHODS if k != method)
        for m in methods if xf is not None else ():
            assert xf is not None
            r2 = _solve(problem, xf, m, maxiter, ftol, step, feasibility_tol)
            if r2.feasible and (not r.feasible or r2.objective < r.objective):
                r = r2
                r.message += f" (by {m} after a feasibility phase from the infeasible start)"
            if r.success:
                break
    r.evaluations = problem.evaluations - ev0
    r.time_s = time.perf_counter() - t0
    return r


def _feasible_point(problem: Problem, x0: npt.ArrayLike, step: float, tol: float) -> np.ndarray | None:
    """The feasible point nearest x0 in the unit cube (SLSQP on |u - u0|^2 subject to the
    constraints, a hair inside them): a projection, well conditioned where the objective is not.
    -> x (6,): its end point, feasible or, after its iteration limit, the nearest it got."""
    u0 = np.clip(problem.scale(np.asarray(x0, float)), 0.0, 1.0)
    cache = _Cache(problem, 1.0, step)
    cons = [{"type": "ineq", "fun": lambda u: -cache.g(u) - 10.0 * tol, "jac": lambda u: -cache.dg(u)}]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            res = minimize(lambda u: float(np.sum((u - u0) ** 2)), u0, jac=lambda u: 2.0 * (u - u0), method="SLSQP",
                           bounds=Bounds(np.zeros(6), np.ones(6)), constraints=cons,
                           options={"maxiter": 200, "ftol": 1e-14})
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):
            return None
    return problem.unscale(np.clip(res.x, 0.0, 1.0))


def _solve(problem: Problem, x0: np.ndarray, method: str, maxiter: int, ftol: float, step: float,
           feasibility_tol: float) -> OptimizeResult:
    """One run of the solver from x0 (see :func:`minimize_nlp`)."""
    t0 = time.perf_counter()
    ev0 = problem.evaluations
    u0 = np.clip(problem.scale(x0), 0.0, 1.0)
    f0, _ = problem.evaluate(problem.unscale(u0)[None, :])
    f_scale = float(abs(f0[0])) if np.isfinite(f0[0]) and abs(f0[0]) > 1e-300 else 1.0
    cache = _Cache(problem, f_scale, step)
    bounds = Bounds(np.zeros(6), np.ones(6))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if method == "SLSQP":
                cons = [{"type": "ineq", "fun": lambda u: -cache.g(u), "jac": lambda u: -cache.dg(u)}]
                res = minimize(cache.f, u0, jac=cache.df, method="SLSQP", bounds=bounds,
                               constraints=cons if problem.n_constraints else (),
                               options={"maxiter": maxiter, "ftol": ftol})
            else:
                cons = [NonlinearConstraint(cache.g, -np.inf, 0.0, jac=cache.dg)] if problem.n_constraints else []
                res = minimize(cache.f, u0, jac=cache.df, method="trust-constr", bounds=bounds,
                               constraints=cons, options={"maxiter": maxiter, "gtol": 1e-10, "xtol": 1e-12})
            u, msg, ok, nit = np.clip(res.x, 0, 1), str(res.message), bool(res.success), int(res.get("nit", 0))
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:  # solver breakdown
            u, msg, ok, nit = u0, f"solver stopped: {exc}", False, 0
    x = problem.unscale(u)
    fx, gx = problem.evaluate(x[None, :])
    f, g = float(fx[0]), gx[0]
    feasible = bool(np.all(g <= feasibility_tol)) and np.isfinite(f)
    # SLSQP can end on a worse, infeasible iterate: keep the start if it was better and feasible
    f_start, g_start = problem.evaluate(x0[None, :])
    if (not feasible or f > f_start[0]) and np.all(g_start[0] <= feasibility_tol) and (
            not feasible or f_start[0] < f):
        x, f, g, feasible = x0, float(f_start[0]), g_start[0], True
        msg += " (kept the start: the solver's end point was not better)"
    return OptimizeResult(x=x, objective=f, margins=g, success=ok and feasible, feasible=feasible,
                          message=msg, evaluations=problem.evaluations - ev0, iterations=nit,
                          time_s=time.perf_counter() - t0, method=f"nlp-{method.lower()}")
