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

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from planner.camera import CameraModel
    from planner.error_model.models import EntityErrors
    from planner.model import MeasurementNoise, PoseError
    from planner.visibility import VisibilityModel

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
    info: dict[str, Any] = field(default_factory=dict)
    evaluations: int = 0

    def __post_init__(self) -> None:
        self.lower = np.asarray(self.lower, float).reshape(6)
        self.upper = np.asarray(self.upper, float).reshape(6)
        if not np.all(self.upper > self.lower):
            raise ValueError(f"problem bounds: upper {self.upper} must exceed lower {self.lower}")

    # ----------------------------------------------------------------- calls
    def evaluate(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """X (N, 6) or (6,) -> (objective (N,), margins (N, m)). Counts evaluations."""
        X = np.atleast_2d(np.asarray(X, float))
        self.evaluations += X.shape[0]
        f, g = self.evaluate_fn(X)
        f = np.asarray(f, float).reshape(X.shape[0])
        g = np.asarray(g, float).reshape(X.shape[0], -1)
        return f, g

    def objective(self, X: npt.ArrayLike) -> np.ndarray:
        return self.evaluate(X)[0]

    def constraints(self, X: npt.ArrayLike) -> np.ndarray:
        return self.evaluate(X)[1]

    def fitness(self, X: npt.ArrayLike) -> np.ndarray:
        """GA fitness (N,), seed 001 eq. (22)."""
        if self.fitness_fn is None:
            raise ValueError("this problem defines no fitness (no per-entity probabilities)")
        X = np.atleast_2d(np.asarray(X, float))
        self.evaluations += X.shape[0]
        return np.asarray(self.fitness_fn(X), float).reshape(X.shape[0])

    def evaluate_with_fitness(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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

    def clip(self, X: npt.ArrayLike) -> np.ndarray:
        out: np.ndarray = np.clip(np.asarray(X, float), self.lower, self.upper)
        return out

    def scale(self, X: npt.ArrayLike) -> np.ndarray:
        """Decision vectors -> unit cube."""
        out: np.ndarray = (np.asarray(X, float) - self.lower) / (self.upper - self.lower)
        return out

    def unscale(self, U: npt.ArrayLike) -> np.ndarray:
        out: np.ndarray = self.lower + np.asarray(U, float) * (self.upper - self.lower)
        return out


# ====================================================================== adapter

OBJECTIVES = ("min_probability", "total_mse", "sum_probability")
CONSTRAINT_SETS = {
    # seed 000 eq. (31) without the aspect-graph planes (g4): resolution, focus, field-of-view cone
    "seed000": ("resolution", "focus", "fov_cone"),
    # what the shipped planner enforces: the exact sensor rectangle instead of the cone
    "default": ("resolution", "focus", "sensor"),
}
# Margin scales (sign kept) so that one unit means about the same to an optimizer.
_SCALE = {"resolution": "w", "focus": 100.0, "fov_cone": 10.0, "sensor": 50.0, "visibility": 0.1}


def make_problem(A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel, pose_error: PoseError,
                 noise: MeasurementNoise, accuracy: float, *, objective: str = "min_probability",
                 model: str = "default", constraints: Iterable[str] = CONSTRAINT_SETS["default"],
                 min_feature_mm: float = 1.0, min_image_length: float | None = None,
                 visibility_model: VisibilityModel | None = None,
                 bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None, model_kw: dict[str, Any] | None = None,
                 resolution_placement: str = "worst", entity_names: Sequence[str] = (),
                 rng_seed: int = 0) -> Problem:
    """A :class:`Problem` for entities A->B (k, 3) seen by ``camera``.

    Decision vector: seed pose (tx, ty, tz, phi, theta, psi) in the part frame, mapped to the
    OpenCV pose by :func:`planner.geometry.cam_T_world_from_seed_pose` with the camera's
    image distance (the seed frame's pinhole offset, as planner.error_model.models uses it).
    objective: ``total_mse`` (seed 000 eq. 23 for the set, minimised), ``sum_probability``
    (seed 001 eq. 22, maximised), ``min_probability`` (the smallest P over the entities,
    maximised; the shipped default); probabilities by ``model`` of planner.error_model.models.
    constraints: names from resolution (k), focus (near, far), fov_cone (seed 000 eq. 29,
    one for the set), sensor (k, exact rectangle), visibility (k, smooth margin of
    planner.visibility, needs ``visibility_model``). Margins are divided by fixed scales
    (``_SCALE``; sign kept).
    bounds: (lower (6,), upper (6,)); default: the angle ranges and a box around the
    entities' centroid as large as the resolution constraint allows (d l / w plus the
    entities' extent).
    """
    from planner import constraints as cons
    from planner.error_model import models as error_models
    from planner.geometry import cam_T_world_from_seed_pose

    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    A = np.asarray(A, float).reshape(-1, 3)
    B = np.asarray(B, float).reshape(-1, 3)
    k = A.shape[0]
    constraints = _checked_constraints(constraints, visibility_model)
    w = cons.min_image_length_mm(camera, min_image_length)
    d = camera.d
    kw = _model_kw(model, model_kw, rng_seed)
    if bounds is None:
        lower, upper = _default_bounds(A, B, d * float(min_feature_mm) / w)
    else:
        lower, upper = (np.asarray(b, float) for b in bounds)

    def poses(X: np.ndarray) -> np.ndarray:
        T: np.ndarray = cam_T_world_from_seed_pose(X, d)
        return T

    margins = _margins_fn(A, B, camera, constraints, w, min_feature_mm=min_feature_mm,
                          min_image_length=min_image_length, resolution_placement=resolution_placement,
                          visibility_model=visibility_model)

    def errors(T: np.ndarray) -> EntityErrors:
        return error_models.evaluate(T, A, B, camera, pose_error, noise, accuracy, model=model, **kw)

    objective_of = _objective_fn(objective)

    def evaluate_all(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = poses(X)
        E = errors(T)
        return objective_of(E), margins(T), np.nan_to_num(E.probability).sum(axis=1)

    def evaluate_fn(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        T = poses(X)
        return objective_of(errors(T)), margins(T)

    return Problem(lower=lower, upper=upper, evaluate_fn=evaluate_fn,
                   constraint_names=_constraint_names(constraints, k),
                   fitness_fn=lambda X: np.nan_to_num(errors(poses(X)).probability).sum(axis=1),
                   probabilities_fn=lambda X: errors(poses(X)).probability, cam_T_world_fn=poses,
                   objective_name=objective if objective == "total_mse" else f"-{objective}",
                   entity_names=tuple(entity_names) or tuple(f"e{j}" for j in range(k)),
                   info={"evaluate_all": evaluate_all, "fitness_max": float(k), "A": A, "B": B,
                         "margins": lambda X: margins(poses(np.atleast_2d(np.asarray(X, float)))),
                         "camera": camera, "pose_error": pose_error, "noise": noise, "accuracy": accuracy,
                         "model": model, "objective": objective, "constraints": constraints,
                         "min_feature_mm": min_feature_mm, "min_image_length": min_image_length,
                         "visibility_model": visibility_model, "model_kw": kw})


def _checked_constraints(constraints: Iterable[str], visibility_model: VisibilityModel | None) -> tuple[str, ...]:
    """The constraint names, each known; visibility only with a visibility model."""
    constraints = tuple(constraints)
    for c in constraints:
        if c not in _SCALE:
            raise ValueError(f"unknown constraint {c!r} (known: {', '.join(_SCALE)})")
    if "visibility" in constraints and visibility_model is None:
        raise ValueError("the visibility constraint needs a visibility_model")
    return constraints


def _model_kw(model: str, model_kw: dict[str, Any] | None, rng_seed: int) -> dict[str, Any]:
    """The error model's keyword arguments: ``model_kw``, and for the Monte Carlo model common
    random numbers (the same seed at every call) that keep the objective deterministic and
    5000 samples per pose that keep an optimizer's thousands of poses affordable."""
    kw = dict(model_kw or {})
    if model == "montecarlo":
        kw.setdefault("rng", rng_seed)
        kw.setdefault("samples", 5000)
    return kw


def _default_bounds(A: np.ndarray, B: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The angle ranges, and a box around the entities' centroid: ``reach`` (the resolution
    limit's distance, d l / w) plus the entities' extent."""
    centre = 0.5 * (A + B).mean(axis=0)
    extent = float(np.max(np.linalg.norm(np.concatenate([A, B]) - centre, axis=1)))
    r = reach + extent
    lower = np.r_[centre - r, ANGLE_BOUNDS[0]]
    upper = np.r_[centre + r, ANGLE_BOUNDS[1]]
    return lower, upper


def _constraint_names(constraints: tuple[str, ...], k: int) -> tuple[str, ...]:
    """The margin columns' names: one per entity for resolution, sensor and visibility."""
    names: list[str] = []
    for c in constraints:
        if c in ("resolution", "sensor", "visibility"):
            names += [f"{c}[{j}]" for j in range(k)]
        elif c == "focus":
            names += ["focus_near", "focus_far"]
        else:
            names.append(c)
    return tuple(names)


def _margins_fn(A: np.ndarray, B: np.ndarray, camera: CameraModel, constraints: tuple[str, ...], w: float, *,
                min_feature_mm: float, min_image_length: float | None, resolution_placement: str,
                visibility_model: VisibilityModel | None) -> Callable[[np.ndarray], np.ndarray]:
    """cam_T_world (N, 4, 4) -> the scaled constraint margins (N, m), columns as named by
    :func:`_constraint_names`."""
    from planner import constraints as cons

    def margins(T: np.ndarray) -> np.ndarray:
        cols: list[np.ndarray] = []
        dd = cons.image_distance_for(T, A, B, camera)
        for c in constraints:
            if c == "resolution":
                cols.append(cons.resolution_margin(T, A, B, camera, min_feature_mm, min_image_length, dd,
                                                   placement=resolution_placement) / w)
            elif c == "focus":
                fn, ff = cons.focus_margins(T, A, B, camera)
                cols += [fn[:, None] / _SCALE["focus"], ff[:, None] / _SCALE["focus"]]
            elif c == "fov_cone":
                cols.append(cons.fov_cone_set_margin(T, A, B, camera, dd)[:, None] / _SCALE["fov_cone"])
            elif c == "sensor":
                cols.append(cons.sensor_margin(T, A, B, camera, dd) / _SCALE["sensor"])
            elif c == "visibility":
                assert visibility_model is not None       # checked by make_problem
                cols.append(visibility_model.smooth_margin(T) / _SCALE["visibility"])
        return np.concatenate(cols, axis=1) if cols else np.zeros((T.shape[0], 0))

    return margins


def _objective_fn(objective: str) -> Callable[[EntityErrors], np.ndarray]:
    """The entities' errors -> the objective to minimise: the total MSE (non-finite as 1e6),
    or minus the smallest or the summed probability."""
    def objective_of(E: EntityErrors) -> np.ndarray:
        if objective == "total_mse":
            f = E.total_mse_mm2
            mse: np.ndarray = np.where(np.isfinite(f), f, 1e6)
            return mse
        P = np.nan_to_num(E.probability)
        neg: np.ndarray = -P.min(axis=1) if objective == "min_probability" else -P.sum(axis=1)
        return neg

    return objective_of


def problem_from_recipe(recipe: Any, *, entities: Iterable[int | str] | None = None, objective: str | None = None,
                        model: str | None = None, constraints: Iterable[str] = CONSTRAINT_SETS["default"],
                        visibility_model: VisibilityModel | None = None,
                        bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
                        model_kw: dict[str, Any] | None = None) -> Problem:
    """A :class:`Problem` for (a subset of) a recipe's entities.

    entities: indices or names (default: all). objective/model default to the recipe's
    ``planner.objective`` / ``planner.model``. With a ``visibility_model`` (built for the
    same entities) the smooth visibility margin is added to the constraints.
    """
    names_all = [e.name for e in recipe.entities]
    if entities is None:
        idx = list(range(len(names_all)))
    else:
        idx = [names_all.index(e) if isinstance(e, str) else int(e) for e in entities]
    A, B = recipe.endpoints
    cons_ = tuple(constraints) + (("visibility",) if visibility_model is not None
                                  and "visibility" not in constraints else ())
    return make_problem(A[idx], B[idx], recipe.camera, recipe.pose_error, recipe.planner.measurement_noise,
                        recipe.accuracy_for(idx), objective=objective or recipe.planner.objective,
                        model=model or recipe.planner.model, constraints=cons_,
                        min_feature_mm=recipe.requirements.min_feature_mm,
                        min_image_length=recipe.requirements.min_image_length_mm,
                        visibility_model=visibility_model, bounds=bounds, model_kw=model_kw,
                        entity_names=[names_all[i] for i in idx], rng_seed=recipe.planner.seed)
