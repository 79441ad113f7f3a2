"""The vectorised pose-optimization problem all optimizers work on.

A :class:`Problem` is a box-bounded decision space of 6-vectors with a vectorised
objective (minimised) and vectorised constraint margins (``<= 0`` feasible):

    evaluate(X (N, 6)) -> (objective (N,), margins (N, m))

The decision vector is the seeds' pose (tx, ty, tz, phi, theta, psi): camera
position in the part frame (mm) and the angles of
``R = (Rz(phi) Ry(theta) Rx(psi))^T`` (seed 000 sec. 2.1 and 6). Every optimizer
(NLP, GA, differential evolution, the shipped default) sees the same problem,
so they are compared on the same objective. The shipped optimizer aims its
starts with look-at poses and converts them to this vector
(:func:`planner.geometry.seed_pose_from_cam_T_world`).

The part that builds a Problem from a Recipe (error model + constraints) is
:func:`problem_from_recipe` below.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

ANGLE_BOUNDS = (np.array([-np.pi, -np.pi / 2, -np.pi]), np.array([np.pi, np.pi / 2, np.pi]))


@dataclass
class Problem:
    """A vectorised, box-bounded, inequality-constrained minimisation over 6-vectors.

    lower, upper: (6,) bounds of the decision vector.
    evaluate_fn: X (N, 6) -> (objective (N,), margins (N, m)); margins <= 0 feasible.
    constraint_names: (m,) names of the margin columns.
    fitness_fn: X (N, 6) -> (N,) >= 0, the GA fitness (seed 001 eq. 22: the sum of the
        entities' probabilities); None if the problem has no probabilities.
    probabilities_fn: X (N, 6) -> (N, k) per-entity P(|eps| <= dL), if available.
    cam_T_world_fn: X (N, 6) -> (N, 4, 4) OpenCV camera pose of a decision vector.
    objective_name: what ``evaluate`` returns first (e.g. ``total_mse``, ``-min_probability``).
    """

    lower: np.ndarray
    upper: np.ndarray
    evaluate_fn: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    constraint_names: tuple[str, ...] = ()
    fitness_fn: Callable[[np.ndarray], np.ndarray] | None = None
    probabilities_fn: Callable[[np.ndarray], np.ndarray] | None = None
    cam_T_world_fn: Callable[[np.ndarray], np.ndarray] | None = None
    objective_name: str = "objective"
    entity_names: tuple[str, ...] = ()
    info: dict = field(default_factory=dict)
    evaluations: int = 0

    def __post_init__(self):
        self.lower = np.asarray(self.lower, float).reshape(6)
        self.upper = np.asarray(self.upper, float).reshape(6)
        if not np.all(self.upper > self.lower):
            raise ValueError(f"problem bounds: upper {self.upper} must exceed lower {self.lower}")

    # ----------------------------------------------------------------- calls
    def evaluate(self, X) -> tuple[np.ndarray, np.ndarray]:
        """X (N, 6) or (6,) -> (objective (N,), margins (N, m)). Counts evaluations."""
        X = np.atleast_2d(np.asarray(X, float))
        self.evaluations += X.shape[0]
        f, g = self.evaluate_fn(X)
        f = np.asarray(f, float).reshape(X.shape[0])
        g = np.asarray(g, float).reshape(X.shape[0], -1)
        return f, g

    def objective(self, X) -> np.ndarray:
        return self.evaluate(X)[0]

    def constraints(self, X) -> np.ndarray:
        return self.evaluate(X)[1]

    def fitness(self, X) -> np.ndarray:
        """GA fitness (N,), seed 001 eq. (22)."""
        if self.fitness_fn is None:
            raise ValueError("this problem defines no fitness (no per-entity probabilities)")
        X = np.atleast_2d(np.asarray(X, float))
        self.evaluations += X.shape[0]
        return np.asarray(self.fitness_fn(X), float).reshape(X.shape[0])

    def evaluate_with_fitness(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(objective, margins, fitness) of X; one evaluation per row if the problem
        provides ``info['evaluate_all']`` (shared work), else two."""
        X = np.atleast_2d(np.asarray(X, float))
        both = self.info.get("evaluate_all")
        if both is not None:
            self.evaluations += X.shape[0]
            f, g, fit = both(X)
            return (np.asarray(f, float).reshape(-1), np.asarray(g, float).reshape(X.shape[0], -1),
                    np.asarray(fit, float).reshape(-1))
        f, g = self.evaluate(X)
        return f, g, self.fitness(X)

    @property
    def n_constraints(self) -> int:
        return len(self.constraint_names)

    def clip(self, X) -> np.ndarray:
        return np.clip(np.asarray(X, float), self.lower, self.upper)

    def scale(self, X) -> np.ndarray:
        """Decision vectors -> unit cube."""
        return (np.asarray(X, float) - self.lower) / (self.upper - self.lower)

    def unscale(self, U) -> np.ndarray:
        return self.lower + np.asarray(U, float) * (self.upper - self.lower)
