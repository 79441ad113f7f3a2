"""Run one of the planner's optimizers by name (``viper plan --optimizer``)."""
from __future__ import annotations

from typing import Any

import numpy as np

from planner.optimize.de import optimize_de
from planner.optimize.problem import Problem
from planner.optimize.result import OPTIMIZERS, OptimizeResult


def run_optimizer(problem: Problem, name: str, rng: np.random.Generator, *, x0: np.ndarray | None = None,
                  ga_options: dict[str, Any] | None = None,
                  de_options: dict[str, Any] | None = None) -> OptimizeResult:
    """Run one of the optimizers on a problem -> OptimizeResult.

    nlp starts from ``x0`` or, without one, from the best aimed start (seed 000 gives the
    NLP a start; the aimed starts are the shipped optimizer's first stage). ga runs seed 001's
    parameters (Pc 0.9, Pm 0.1, N 100) capped at 105 generations unless ``ga_options`` say
    otherwise. de is scipy's differential_evolution on the same objective with the
    constraints as penalties. mvp is seed 002's viewpoint synthesis (candidate volume,
    farthest point from its boundary, minimal circumscribing cone, optics).
    """
    from planner.optimize.default import optimize_default
    if name == "default":
        return optimize_default(problem, rng)
    if name == "ga":
        from planner.optimize.ga import optimize_ga
        opts = {"max_generations": 105, **(ga_options or {})}   # seed 001 Table III's 105 generations
        return optimize_ga(problem, rng, **opts)
    if name == "nlp":
        from planner.optimize.nlp import minimize_nlp
        if x0 is None:
            x0 = best_aimed_start(problem)
        return minimize_nlp(problem, x0)
    if name == "de":
        return optimize_de(problem, rng, **(de_options or {}))
    if name == "mvp":
        from planner.optimize.mvp import optimize_mvp     # seed 002 secs. 4-5 (planner/mvp.py)
        return optimize_mvp(problem, rng)
    raise ValueError(f"optimizer must be one of {', '.join(OPTIMIZERS)}, got {name!r}")


def best_aimed_start(problem: Problem) -> np.ndarray:
    """The best of the shipped optimizer's aimed starts (seed pose), by the problem's objective."""
    from planner.geometry import seed_pose_from_cam_T_world
    from planner.optimize.default import start_set
    i = problem.info
    T, _, _, _ = start_set(i)
    X = np.clip(seed_pose_from_cam_T_world(T, i["camera"].d), problem.lower, problem.upper)
    f, g = problem.evaluate(X)
    pen = np.where(np.all(g <= 0, axis=1), f, 1e6 + np.maximum(g, 0).sum(axis=1))
    best: np.ndarray = X[int(np.argmin(pen))]
    return best
