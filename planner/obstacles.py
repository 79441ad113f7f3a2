"""Obstacles that move through the cell along known trajectories (seed 002 sec. 3).

Format (the cell config's ``obstacles:`` list; docs/aspect_and_mvp.md)::

    obstacles:
      - name: gantry_bar                 # required, unique
        box: [80, 1400, 60]              # size (mm) of a box centred on its origin, or
        # mesh: ../parts/bar.stl         #   a mesh file (relative to the config file)
        trajectory:                      # >= 1 timed poses of the obstacle in the part frame
          - {t: 0.0, pose: [-160, 150, 290, 0, 0, 0]}     # s; mm and rotation vector (rad)
          - {t: 10.0, pose: [560, 150, 290, 0, 0, 0]}

Between two timed poses the obstacle moves linearly in translation and with constant
angular velocity in rotation (slerp); before the first / after the last pose it holds.

Swept volume (seed 002 sec. 3.1 samples the motion and builds faces between steps; here:
sampling and a conservative hull). The interval is cut at every trajectory knot and
further so that the rotation of one step is at most ``max_step_rad``; for each step the
convex hull of the obstacle's vertices at both ends is taken and grown by
``g = r_max ((1 - cos(h)) + 2 (h - sin(h)))``, h = theta/2 (r_max: the largest vertex
distance from the step's rotation axis, theta its rotation angle). A vertex moves as a
linear translation plus a uniform circular arc; at step fraction s it is within the
sagitta r (1 - cos h) across and r 2 (h - sin h) along of the point at fraction s of
its chord, so within g of the segment joining its end positions: the obstacle at every
time of the step lies inside the grown hull and the union of the pieces CONTAINS the
swept volume. How conservative: exact for a convex obstacle in pure translation;
otherwise it adds the convex hull of a non-convex obstacle's shape, plus at most g
(about r_max theta^2 / 8: 0.95 mm for r_max = 1 m and 5 deg steps). The
hulls are grown by moving their face planes out by the sagitta, which is a superset of
the Minkowski sum with a ball.

Temporal interval search: seed 002 sec. 3.2 (:func:`temporal_interval_search`).
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation, Slerp

from pydantic import Field, model_validator

from common.errors import ConfigError
from common.schema import (ConfigModel, Maybe, Number, Problems, Text, Vector, field_name, typos_first,
                           validate)


# ------------------------------------------------------------------ format


@dataclass(frozen=True)
class Obstacle:
    """A rigid obstacle: vertices (n, 3) in its own frame, trajectory of timed poses.

    times (m,) strictly increasing s; positions (m, 3) mm; rotations (m, 3) rotation
    vectors (part_T_obstacle)."""

    name: str
    vertices: np.ndarray
    times: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray

    def pose_at(self, t: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(R (n, 3, 3), p (n, 3)) of part_T_obstacle at times t (n,) (held outside the knots)."""
        tt = np.clip(np.atleast_1d(np.asarray(t, float)), self.times[0], self.times[-1])
        R: np.ndarray
        if len(self.times) == 1:
            R = np.repeat(Rotation.from_rotvec(self.rotations[0]).as_matrix()[None], len(tt), 0)
            return R, np.repeat(self.positions[:1], len(tt), 0)
        slerp = Slerp(self.times, Rotation.from_rotvec(self.rotations))
        R = slerp(tt).as_matrix()
        p = np.stack([np.interp(tt, self.times, self.positions[:, j]) for j in range(3)], -1)
        return R, p

    def vertices_at(self, t: npt.ArrayLike) -> np.ndarray:
        """Vertices in the part frame at times t (n,). -> (n, V, 3)."""
        R, p = self.pose_at(t)
        V: np.ndarray = np.einsum("nij,vj->nvi", R, self.vertices) + p[:, None, :]
        return V

    def contains(self, points: npt.ArrayLike, t: float) -> np.ndarray:
        """Points (M, 3) inside the obstacle's convex hull at time t (scalar). -> (M,) bool."""
        V = self.vertices_at([t])[0]
        h = ConvexHull(V)
        P = np.asarray(points, float).reshape(-1, 3)
        inside: np.ndarray = np.all(P @ h.equations[:, :3].T + h.equations[:, 3] <= 1e-9, axis=1)
        return inside


def _box_vertices(size: npt.ArrayLike) -> np.ndarray:
    s = np.asarray(size, float) / 2.0
    return np.array([[x, y, z] for x in (-s[0], s[0]) for y in (-s[1], s[1]) for z in (-s[2], s[2])])


class Keyframe(ConfigModel):
    t: Number                                   # s, strictly increasing along the trajectory
    pose: Vector(6)                             # type: ignore[valid-type]  # x, y, z mm; rotation vector rad


class ObstacleSpec(ConfigModel):
    """One item of the ``obstacles:`` list (the format above)."""
    name: Text
    box: Maybe[Vector(3, gt=0)] = None   # type: ignore[valid-type]  # size (mm), centred on the origin
    mesh: Maybe[Text] = None                    # a mesh file, relative to the config file
    trajectory: list[Keyframe] = Field(min_length=1)

    @model_validator(mode="after")
    def _shape_and_times(self) -> ObstacleSpec:
        p = Problems()
        if (self.box is None) == (self.mesh is None):
            p.add("", "give exactly one of 'box' (size in mm) or 'mesh' (file)")
        for j, (a, b) in enumerate(zip(self.trajectory, self.trajectory[1:])):
            if b.t <= a.t:
                p.add(f"trajectory[{j + 1}].t", f"times must increase strictly: {b.t:g} s follows {a.t:g} s")
        p.raise_if_any()
        return self


class _ObstacleList(ConfigModel):
    obstacles: list[ObstacleSpec]


def check_obstacles(raw: Any, file: str = "<cell config>", base_dir: str | None = None,
                    field_prefix: str = "obstacles") -> tuple[list[Obstacle], list[ConfigError]]:
    """Validate the ``obstacles:`` list and load its meshes: (obstacles, every problem)."""
    if raw is None:
        return [], []
    doc = {"obstacles": list(raw) if isinstance(raw, tuple) else raw}
    model, errors = validate(_ObstacleList, doc, file)
    if model is None:
        return [], [_prefixed(e, field_prefix) for e in typos_first(errors)]
    if base_dir is None:
        base_dir = os.path.dirname(os.path.abspath(file)) if not file.startswith("<") else os.getcwd()
    out: list[Obstacle] = []
    seen: set[str] = set()
    for i, spec in enumerate(model.obstacles):
        fld = field_name(doc, ("obstacles", i))
        if spec.name in seen:
            errors.append(ConfigError(file, f"{fld}.name", f"duplicate obstacle name {spec.name!r}"))
        seen.add(spec.name)
        try:
            verts = _box_vertices(spec.box) if spec.box is not None else _mesh_vertices(spec.mesh, base_dir)
        except ValueError as exc:
            errors.append(ConfigError(file, f"{fld}.mesh", str(exc)))
            continue
        P = np.array([k.pose for k in spec.trajectory], dtype=float)
        out.append(Obstacle(name=spec.name, vertices=verts, times=np.array([k.t for k in spec.trajectory], float),
                            positions=P[:, :3], rotations=P[:, 3:]))
    errors = [_prefixed(e, field_prefix) for e in errors]
    return (out if not errors else []), errors


def _prefixed(e: ConfigError, prefix: str) -> ConfigError:
    return e if prefix == "obstacles" else ConfigError(e.file, prefix + e.field[len("obstacles"):], e.reason)


def _mesh_vertices(path: str | None, base_dir: str) -> np.ndarray:
    assert path is not None                     # ObstacleSpec: a box or a mesh
    full = path if os.path.isabs(path) else os.path.join(base_dir, path)
    try:
        import trimesh
        m = trimesh.load_mesh(full)   # what trimesh.load(force="mesh") wraps
        verts = np.asarray(m.vertices, float)
    except Exception as exc:  # noqa: BLE001 - any load failure is a config error
        raise ValueError(f"cannot load {full}: {exc}") from None
    if len(verts) < 4:
        raise ValueError(f"{full} has fewer than 4 vertices")
    return verts


def parse_obstacles(raw: Any, file: str = "<cell config>", base_dir: str | None = None,
                    field_prefix: str = "obstacles") -> list[Obstacle]:
    """Validate the ``obstacles:`` list; raises the first problem as ConfigError(file, field,
    reason) (:func:`check_obstacles` lists them all)."""
    out, errors = check_obstacles(raw, file, base_dir, field_prefix)
    if errors:
        raise errors[0]
    return out


def obstacles_from_cell(cell: Any) -> list[Obstacle]:
    """The obstacles of a drivers.cell_config.CellConfig (validated here)."""
    return parse_obstacles(list(cell.obstacles), file=cell.file)


def check_min_interval(value: Any, file: str = "<arguments>", fld: str = "min_interval_s") -> float:
    """The minimum interval of the temporal search: a finite number > 0 s."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not np.isfinite(value):
        raise ConfigError(file, fld, f"expected a finite number of seconds, got {value!r}")
    if value <= 0:
        raise ConfigError(file, fld, f"must be > 0 s (a zero minimum would halve forever), got {value}")
    return float(value)


# ------------------------------------------------------------ swept volume


@dataclass
class ConvexPiece:
    """A convex polytope {x : n_i . x + b_i <= 0}: planes (P, 4) rows (n, b) with |n| = 1."""

    planes: np.ndarray
    points: np.ndarray

    def signed(self, X: npt.ArrayLike) -> np.ndarray:
        """max_i (n_i . x + b_i) for X (M, 3): <= 0 inside; outside it is <= the true distance."""
        P = np.asarray(X, float).reshape(-1, 3)
        d: np.ndarray = (P @ self.planes[:, :3].T + self.planes[:, 3]).max(axis=1)
        return d


@dataclass
class SweptVolume:
    """Union of convex pieces containing obstacle ``name`` over [t0, t1]."""

    name: str
    t0: float
    t1: float
    pieces: list[ConvexPiece] = field(default_factory=list)
    sample_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    growth_mm: float = 0.0

    def contains(self, X: npt.ArrayLike) -> np.ndarray:
        P = np.asarray(X, float).reshape(-1, 3)
        out = np.zeros(len(P), bool)
        for p in self.pieces:
            out |= p.signed(P) <= 1e-6
        return out

    def occludes(self, origins: npt.ArrayLike, targets: npt.ArrayLike) -> np.ndarray:
        """Does the segment origin -> target (M, 3) each meet the volume? -> (M,) bool."""
        O = np.asarray(origins, float).reshape(-1, 3)
        D = np.asarray(targets, float).reshape(-1, 3) - O
        out = np.zeros(len(O), bool)
        for p in self.pieces:
            out |= segment_meets_polytope(O, D, p.planes)
        return out

    def clearance(self, origins: npt.ArrayLike, targets: npt.ArrayLike, n: int = 17) -> np.ndarray:
        """Lower-bound estimate of how far the segments pass from the volume (mm, < 0 inside)."""
        O = np.asarray(origins, float).reshape(-1, 3)
        T = np.asarray(targets, float).reshape(-1, 3)
        s = np.linspace(0.0, 1.0, n)
        X = O[:, None, :] + s[None, :, None] * (T - O)[:, None, :]
        best = np.full(len(O), np.inf)
        for p in self.pieces:
            best = np.minimum(best, p.signed(X.reshape(-1, 3)).reshape(len(O), n).min(axis=1))
        return best


def segment_meets_polytope(O: np.ndarray, D: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Cyrus-Beck clipping: does O + s D, s in [0, 1], meet {n.x + b <= 0}? (M,) bool."""
    n, b = planes[:, :3], planes[:, 3]
    num = -(O @ n.T + b)            # need s (n.D) <= num
    den = D @ n.T
    with np.errstate(divide="ignore", invalid="ignore"):
        r = num / den
    lo = np.where(den < 0, r, -np.inf).max(axis=1)
    hi = np.where(den > 0, r, np.inf).min(axis=1)
    parallel_out = np.any((den == 0) & (num < 0), axis=1)
    meets: np.ndarray = (np.maximum(lo, 0.0) <= np.minimum(hi, 1.0)) & ~parallel_out
    return meets


def _hull_planes(points: np.ndarray, grow: float) -> np.ndarray:
    """Face planes of the convex hull, moved out by ``grow`` (and by a micrometre when Qhull
    had to joggle degenerate input, so the hull still contains every point)."""
    from scipy.spatial import QhullError
    try:
        h = ConvexHull(points)
        extra = 0.0
    except QhullError:
        h = ConvexHull(points, qhull_options="QJ")
        extra = 1e-3 + 1e-9 * float(np.abs(points).max())
    eq = h.equations.copy()
    eq[:, 3] -= grow + extra
    planes: np.ndarray = eq
    return planes


def swept_volume(obstacle: Obstacle, t0: float, t1: float, max_step_rad: float = np.radians(5.0)) -> SweptVolume:
    """Conservative swept volume S(O, Q_T) over [t0, t1] (see the module docstring)."""
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise ValueError(f"interval: need t1 > t0, got [{t0}, {t1}]")
    knots = obstacle.times[(obstacle.times > t0) & (obstacle.times < t1)]
    ts = np.unique(np.r_[t0, knots, t1])
    fine = [ts[0]]
    for a, b in zip(ts[:-1], ts[1:]):
        Ra, _ = obstacle.pose_at([a])
        Rb, _ = obstacle.pose_at([b])
        ang = Rotation.from_matrix(Rb[0] @ Ra[0].T).magnitude()
        m = max(1, int(np.ceil(ang / max_step_rad)))
        fine += list(np.linspace(a, b, m + 1)[1:])
    ts = np.array(fine)
    V = obstacle.vertices_at(ts)                      # (n, v, 3)
    R, p = obstacle.pose_at(ts)
    pieces, gmax = [], 0.0
    if len(ts) == 1 or np.allclose(V[0], V[-1]) and np.allclose(V.std(axis=0), 0):
        pieces.append(ConvexPiece(_hull_planes(V[0], 0.0), V[0]))
    else:
        for j in range(len(ts) - 1):
            rel = Rotation.from_matrix(R[j + 1] @ R[j].T)
            theta = rel.magnitude()
            grow = 0.0
            if theta > 1e-12:
                axis = rel.as_rotvec() / theta
                # distances of the (world-rotated) vertices from the rotation axis through the
                # moving origin: the translation part is linear, only the rotation bends the path
                rv = V[j] - p[j]
                perp = rv - np.outer(rv @ axis, axis)
                h = theta / 2
                grow = float(np.linalg.norm(perp, axis=1).max() * ((1 - np.cos(h)) + 2 * (h - np.sin(h))))
            gmax = max(gmax, grow)
            pts = np.concatenate([V[j], V[j + 1]])
            pieces.append(ConvexPiece(_hull_planes(pts, grow), pts))
    return SweptVolume(name=obstacle.name, t0=float(t0), t1=float(t1), pieces=pieces, sample_times=ts,
                       growth_mm=gmax)


def swept_volumes(obstacles: Iterable[Obstacle], t0: float, t1: float, **kw: Any) -> list[SweptVolume]:
    return [swept_volume(o, t0, t1, **kw) for o in obstacles]


# -------------------------------------------------------- temporal search


@dataclass
class ScheduleEntry:
    t0: float
    t1: float
    setting: Any


@dataclass
class Schedule:
    """Settings with their time intervals; ``complete`` False when a sub-interval shorter
    than the minimum could not be planned (``failed_at``: its start, ``message`` why)."""

    entries: list[ScheduleEntry]
    complete: bool
    message: str = ""
    failed_at: float | None = None
    attempts: list[tuple[float, float, bool]] = field(default_factory=list)    # every interval tried

    def as_dict(self, setting_to_dict: Callable[[Any], Any] | None = None) -> dict[str, Any]:
        conv = setting_to_dict or (lambda s: s)
        return {"complete": self.complete, "message": self.message, "failed_at": self.failed_at,
                "settings": [{"t0_s": e.t0, "t1_s": e.t1, "setting": conv(e.setting)} for e in self.entries]}


def temporal_interval_search(plan_fn: Callable[[list[SweptVolume], float, float], Any], obstacles: Sequence[Obstacle],
                             t0: float, t1: float, min_interval_s: float,
                             max_step_rad: float = np.radians(5.0)) -> Schedule:
    """Temporal interval search, seed 002 sec. 3.2 steps 1-5.

    plan_fn(occluders: list[SweptVolume], t0, t1) -> a setting or None (none valid for the
    whole interval). For [t0, t1]: compute the swept volumes of every obstacle, try to plan;
    if that fails halve the interval (keeping its start) until it is shorter than
    ``min_interval_s`` (then report a failure); after a success continue with the rest of
    the ORIGINAL interval. Seed 002 writes the halved interval as [t0, t_n / 2], which is
    only right for t0 = 0: it is [t0, (t0 + t_n) / 2].
    """
    check_min_interval(min_interval_s)
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise ValueError(f"time window: need end > start, got [{t0}, {t1}]")
    entries, attempts = [], []
    start = float(t0)
    while start < t1 - 1e-12:
        end = float(t1)
        while True:
            occ = swept_volumes(obstacles, start, end, max_step_rad=max_step_rad)
            setting = plan_fn(occ, start, end)
            attempts.append((start, end, setting is not None))
            if setting is not None:
                entries.append(ScheduleEntry(start, end, setting))
                break
            half = start + (end - start) / 2.0
            if half - start < min_interval_s:
                return Schedule(entries, False, f"no setting is valid over [{start:g}, {end:g}] s and halving "
                                                f"would go below the minimum interval {min_interval_s:g} s",
                                failed_at=start, attempts=attempts)
            end = half
        start = end
    return Schedule(entries, True, f"{len(entries)} setting(s) cover [{t0:g}, {t1:g}] s", attempts=attempts)
