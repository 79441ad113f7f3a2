"""MVP-style viewpoint synthesis (seed 002 secs. 4-5): a candidate volume V_c of camera
positions, a search for points far from its boundary, orientation by the minimal
circumscribing cone, optics, and a final check of every constraint with the real d.

The candidate volume V_c (its implicit functions and the seed's equations) is planner/mvp_volume.py;
this module searches it, orients and verifies the viewpoints.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from planner.constraints import all_margins
from planner.geometry import cam_T_world_look_at, rz
from planner.optics import solve_optics
from planner.mvp_volume import (CandidateVolume, minimal_cone, resolution_angle, subtended_angle,  # noqa: F401
                                torus_radii, torus_radii_seed)   # (planner.mvp is where callers find seed 002's functions)

# ---------------------------------------------------------------- search


def fibonacci_sphere(n: int, rotation=None) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5 ** 0.5) * i
    U = np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)
    return U if rotation is None else U @ np.asarray(rotation).T


def probe_points(cv: CandidateVolume, n_dir: int = 200, n_rad: int = 8, rng=None) -> np.ndarray:
    """Probe positions: directions x radii from inside the field-of-view sphere out to V_FR's reach."""
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(rng)
    U = fibonacci_sphere(n_dir, Rotation.random(random_state=rng).as_matrix())
    r_hi = max(cv.reach, 1.01 * cv.sphere_radius)
    r_lo = min(0.5 * cv.sphere_radius, 1.5 * cv.R_f + cv.near_radius)
    radii = np.geomspace(r_lo, r_hi, n_rad)
    P = (cv.centre + radii[:, None, None] * U[None]).reshape(-1, 3)
    if cv.workspace is not None:          # and a grid over the allowed camera positions
        lo, hi = cv.workspace
        g = [np.linspace(lo[j], hi[j], 9) for j in range(3)]
        P = np.concatenate([P, np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)])
    return P


def farthest_points(cv: CandidateVolume, n_starts: int = 6, rng=None, iterations: int = 40,
                    probes=None) -> tuple[np.ndarray, np.ndarray, int]:
    """Seed 002 sec. 4.4 / step 7: several starts, each climbed to a local maximum of the
    distance from V_c's boundary (batched compass search on the distance estimate).
    -> (points (s, 3), distances (s,), evaluations)."""
    P0 = probe_points(cv, rng=rng) if probes is None else probes
    D0 = cv.distance(P0)
    evals = len(P0)
    order = np.argsort(-D0, kind="stable")
    chosen: list[int] = []
    for i in order:
        u = P0[i] - cv.centre
        u /= np.linalg.norm(u)
        if all(u @ ((P0[j] - cv.centre) / np.linalg.norm(P0[j] - cv.centre)) < np.cos(np.radians(20))
               for j in chosen):
            chosen.append(int(i))
        if len(chosen) >= n_starts:
            break
    X = P0[chosen].copy()
    D = D0[chosen].copy()
    step = np.full(len(X), 0.1 * cv.sphere_radius)
    dirs = np.concatenate([np.eye(3), -np.eye(3)])
    for _ in range(iterations):
        C = X[:, None, :] + step[:, None, None] * dirs[None]
        DC = cv.distance(C.reshape(-1, 3)).reshape(len(X), 6)
        evals += len(X) * 6
        j = DC.argmax(axis=1)
        better = DC[np.arange(len(X)), j] > D + 1e-9
        X[better] = C[np.arange(len(X)), j][better]
        D[better] = DC[np.arange(len(X)), j][better]
        step[~better] *= 0.5
        if np.all(step < 1e-3 * cv.sphere_radius):
            break
    return X, D, evals


# ------------------------------------------------------- orientation etc.


@dataclass
class Viewpoint:
    """One MVP solution. cam_T_world (4, 4); distance: the position's estimated clearance from
    V_c's boundary (mm); cone_half_angle (rad); margins: planner.constraints.all_margins at
    the real d (step 10); satisfied: all of them hold (and no obstacle occludes)."""

    position: np.ndarray
    cam_T_world: np.ndarray
    distance: float
    cone_half_angle: float
    optics: dict
    margins: dict
    satisfied: bool
    notes: list = field(default_factory=list)


def _roll_pose(p, v, roll):
    up0 = np.array([0.0, 0.0, 1.0]) if abs(v[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    T = cam_T_world_look_at(p, p + v, up0)
    Rz = rz(roll)
    out = T.copy()
    out[:3, :3] = Rz @ T[:3, :3]
    out[:3, 3] = Rz @ T[:3, 3]
    return out


def orient(cv: CandidateVolume, p) -> tuple[np.ndarray, float, list]:
    """Step 8: the axis of the minimal circumscribing cone, the roll that fits the sensor
    rectangle best; if resolution or the field of view fail there, a small orientation
    search (Nelder-Mead on the worst scaled margin). -> (cam_T_world, cone half-angle, notes)."""
    from planner.constraints import fov_cone_margin, resolution_margin, sensor_margin
    A, B, cam = cv.A, cv.B, cv.camera
    v, half = minimal_cone(p, np.concatenate([A, B]))
    rolls = np.linspace(0, np.pi, 19)
    Ts = np.stack([_roll_pose(p, v, r) for r in rolls])
    sm = sensor_margin(Ts, A, B, cam, image_distance="camera").max(axis=1)
    T = Ts[int(np.argmin(sm))]
    notes = []

    def worst(T_):
        r = resolution_margin(T_, A, B, cam, cv.l, cv.w, image_distance="camera") / cv.w
        f = fov_cone_margin(T_, A, B, cam, image_distance="camera") / 10.0
        return float(max(r.max(), f.max()))

    if worst(T) > 0:
        notes.append("cone axis fails resolution/field of view: orientation search")

        e1, e2 = _perp(v)
        roll0 = rolls[int(np.argmin(sm))]

        def pose_of(q):
            vv = v + q[0] * e1 + q[1] * e2
            return _roll_pose(p, vv / np.linalg.norm(vv), roll0 + q[2])

        res = minimize(lambda q: worst(pose_of(q)), np.zeros(3), method="Nelder-Mead",
                       options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 600, "initial_simplex":
                                np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.2]])})
        T = pose_of(res.x)
    return T, half, notes


def _perp(v):
    a = np.array([1.0, 0, 0]) if abs(v[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(v, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(v, e1)


def verify(cv: CandidateVolume, T, fixed_image_distance: bool = False) -> tuple[dict, dict, bool]:
    """Steps 9-10: optics (seed 002 eqs. 11-12 via planner.optics.solve_optics) and every
    constraint with the actual d (d_optimal), exact visibility and the obstacles."""
    opt = solve_optics(T, cv.A, cv.B, cv.camera)
    optics = {k: float(getattr(opt, k)[0]) for k in ("d_optimal_mm", "a_max_mm", "f_number_min", "f_number",
                                                       "focus_distance_mm", "depth_near_mm", "depth_far_mm")}
    m = all_margins(T, cv.A, cv.B, cv.camera, cv.l, cv.w, image_distance="camera" if fixed_image_distance else None,
                    visibility_model=cv.vm, visibility="exact", n_samples=cv.n_samples)
    ok = bool(m["satisfied"][0])
    if cv.occluders:
        ok &= _obstacles_clear(cv, np.linalg.inv(T)[:3, 3])
    margins = {k: np.asarray(v)[0] for k, v in m.items()}
    return optics, margins, ok


def _obstacles_clear(cv, pos) -> bool:
    S = cv.samples.reshape(-1, 3)
    for occ in cv.occluders:
        if occ.occludes(np.repeat(pos[None], len(S), 0), S).any():
            return False
    return True


def synthesize(cv: CandidateVolume, n_starts: int = 6, rng=None, fixed_image_distance: bool = False,
               backup_steps: int = 8) -> tuple[list, dict]:
    """The 10 steps of seed 002 sec. 5 on a candidate volume. -> (viewpoints sorted with the
    satisfied ones first and then by distance, info {evaluations, probes}).
    fixed_image_distance: verify with the camera's d (a fixed-focus lens) instead of d_optimal."""
    probes = probe_points(cv, rng=rng)
    X, D, evals = farthest_points(cv, n_starts=n_starts, rng=rng, probes=probes)
    out = []
    for p, dist in zip(X, D):
        try:
            T, half, notes = orient(cv, p)
        except ValueError as exc:            # e.g. the position sits among the features
            out.append(Viewpoint(np.asarray(p), np.eye(4), float(dist), float("nan"), {}, {}, False,
                                 [f"no orientation: {exc}"]))
            continue
        optics, margins, ok = verify(cv, T, fixed_image_distance)
        if not ok and dist > 0:
            # seed 002 sec. 4.5, third option: back the camera up along v and re-check
            v = T[2, :3]
            for s in range(1, backup_steps + 1):
                p2 = p - v * (0.05 * s * np.linalg.norm(p - cv.centre))
                try:
                    T2, half2, n2 = orient(cv, p2)
                except ValueError:
                    continue
                o2, m2, ok2 = verify(cv, T2, fixed_image_distance)
                if ok2:
                    p, T, half, optics, margins, ok = p2, T2, half2, o2, m2, True
                    notes += n2 + [f"backed up {s * 5} % along the axis for the real d"]
                    break
        out.append(Viewpoint(np.asarray(p), T, float(dist), half, optics, margins, ok, notes))
    out.sort(key=lambda s: (not s.satisfied, -s.distance))
    return out, {"evaluations": evals, "probes": probes}


# ----------------------------------------------------------- diagnostics


def lens_diagnostics(cv: CandidateVolume, probes=None, rng=None) -> list[str]:
    """Seed 002 sec. 4.3: what an empty or tiny candidate volume says about the lens, in words
    an engineer can act on. Evaluated on 15 000 probe positions (1500 directions x 10 radii,
    plus ``probes``) and footnote 8's exact test; a region thinner than the probe spacing
    (about 5 degrees) can be missed, so the messages say "probed"."""
    P = probe_points(cv, n_dir=1500, n_rad=10, rng=rng)
    if probes is not None:
        P = np.concatenate([P, probes])
    f = cv.camera.focal_length_mm
    msgs = []
    fr_each = []
    for s in cv.segments:
        lam = subtended_angle(P, s.S0, s.S1)
        fr_each.append((lam >= cv.lam) & (lam <= cv.alpha))
    fr = np.all(fr_each, axis=0) & (cv.fr_terms(P)[:, -1] > 0)
    out_sphere = cv.sphere_term(P) > 0
    front = np.all(cv.front_terms(P) > 0, axis=1)
    vis = front & cv.visible(P) & (cv.workspace_term(P) > 0)
    too_short = cv.reach <= cv.sphere_radius
    if too_short or (fr.any() and not (fr & out_sphere).any()):
        msgs.append(f"focal length too short ({f:g} mm): to resolve {cv.l:g} mm features the camera must be "
                    f"within {cv.reach:.0f} mm of them, but to hold them all in the field of view it must be at "
                    f"least {cv.sphere_radius:.0f} mm away (seed 002 footnote 8). Use a longer lens (this helps while "
                    f"the focal length is short against the sensor), a sensor with more pixels, or split the "
                    f"entities into smaller groups.")
    elif not fr.any():
        msgs.append(f"the per-entity resolution/field-of-view regions do not overlap: a denser sensor (smaller "
                    f"pixels) or a longer lens than {f:g} mm is needed, or split the entities into groups.")
    if vis.any() and not (vis & out_sphere).any():
        msgs.append(f"focal length too long ({f:g} mm): the field of view forces the camera beyond "
                    f"{cv.sphere_radius:.0f} mm, where the features are occluded or outside the workspace. Use a "
                    f"shorter lens.")
    elif not vis.any():
        msgs.append("no probed position sees all entities at once (or they are blocked by obstacles over the "
                    "whole interval): split the entity set (see `viper aspect` for groups that share a view) "
                    "or plan a shorter time interval.")
    if not msgs and not (fr & out_sphere & vis).any():
        msgs.append("resolution, field of view and visibility can each be met but not at one position: the "
                    "feature set is too large for one viewpoint (or the time interval too long); partition it.")
    return msgs
