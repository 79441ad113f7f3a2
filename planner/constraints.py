"""Sensor constraints as vectorised signed margins (``<= 0`` satisfied, as in seed 000 eq. 31).

Every function takes ``cam_T_world`` (N, 4, 4) (or one (4, 4) pose, treated as N = 1),
entity endpoints ``A``, ``B`` (k, 3) in the world (part) frame, mm, and the
:class:`~planner.camera.CameraModel`; it returns (N, k) per-entity or (N,) per-set
margins. The camera frame is OpenCV's with its origin at the front nodal point r_v
and the optical axis v = +z (planner/geometry.py), so ``(r - r_v) . v`` is a
camera-frame depth z.

Image distance: unless told otherwise (``image_distance=``), the constraints use the
actual d the lens will be set to at that pose, d_optimal of seed 002 eq. (11)
(seed 002 sec. 5 step 10: "verify ... using the actual value of d"), falling back to
the camera's d where d_optimal does not exist. Pass ``image_distance="camera"`` for
the camera's fixed d, or a number / (N,) array.

Margins stay finite everywhere (optimizers take finite differences of them): where
a formula has no meaning (a point at or behind the focal plane, z <= f) the margin is a
finite positive penalty, documented per function.

Units: resolution in sensor mm, focus and field-of-view cone in mm, sensor
rectangle in pixels, visibility in radians (see :data:`UNITS`).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from planner.camera import CameraModel

if TYPE_CHECKING:
    from planner.mesh import PartMesh
    from planner.visibility import VisibilityModel
from planner.optics import (camera_points, depth_of_field, depth_range, f_number_needed, fov_angle, lens_stop,
                            optimal_image_distance, solve_optics)

UNITS = {
    "resolution": "mm on the sensor (w minus the image length of the minimum feature l)",
    "focus_near": "mm along the axis (near depth-of-field limit beyond the nearest point)",
    "focus_far": "mm along the axis (farthest point beyond the far depth-of-field limit)",
    "fov_cone": "mm (seed 000 eq. 29: |r_m - r_v| cos(alpha/2) - (r_m - r_v).v)",
    "sensor": "pixels (how far the worst endpoint lies outside the sensor rectangle shrunk by the margin)",
    "visibility": "rad (angular depth of the worst sight line inside the occluders; negative: clearance)",
}


# --------------------------------------------------------------- helpers


def _poses(cam_T_world: npt.ArrayLike) -> np.ndarray:
    return np.asarray(cam_T_world, float).reshape(-1, 4, 4)


def image_distance_for(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel,
                       image_distance: npt.ArrayLike | None = None) -> np.ndarray:
    """The image distance (N,) the constraints use (see the module docstring)."""
    n = _poses(cam_T_world).shape[0]
    if image_distance is None:
        Dn, Df = depth_range(cam_T_world, A, B)
        d = optimal_image_distance(Dn, Df, camera.focal_length_mm)
        best: np.ndarray = np.where(np.isfinite(d), d, camera.d)
        return best
    if isinstance(image_distance, str):
        if image_distance != "camera":
            raise ValueError(f"image_distance: expected None, 'camera' or a number, got {image_distance!r}")
        return np.full(n, camera.d)
    d = np.broadcast_to(np.asarray(image_distance, float), (n,)).copy()
    if np.any(~np.isfinite(d)) or np.any(d <= 0):
        raise ValueError(f"image_distance: must be finite and > 0 mm, got {image_distance!r}")
    return d


def min_image_length_mm(camera: CameraModel, min_image_length: float | None = None) -> float:
    """w of seed 000 eq. (26): the given value, or the pixel diagonal (seed 000 sec. 6)."""
    if min_image_length is not None:
        return float(min_image_length)
    rx, ry = camera.pixel_pitch_mm
    return float(np.hypot(rx, ry))


# ------------------------------------------------------------ resolution


def resolution_margin(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel,
                      min_feature_mm: float, min_image_length: float | None = None,
                      image_distance: npt.ArrayLike | None = None, placement: str = "worst") -> np.ndarray:
    """Resolution, seed 000 eq. (26) / seed 002 eq. (1), per entity. -> (N, k) sensor mm.

    Seed 002 eq. (1) gives the image length of a segment of length l along the entity
    (unit vector u, endpoints at depths z_a, z_b along v)::

        w_l = d l |[(r_a - r_v) x u] x v| / (((r_a - r_v).v) ((r_b - r_v).v))

    which is exact for a pinhole (the projected endpoints differ by
    d l v x ((r_a - r_v) x u) / (z_a z_b)); the margin is ``w - w_l``
    (seed 000 eq. (26) multiplied by d l > 0, so the sign is the same and the unit is mm).

    placement: ``"seed"`` uses the entity's own endpoints in the denominator, as
    printed (the mean magnification over the entity). ``"worst"`` (default) places the
    length-l feature at the far end of the entity, where the magnification is smallest:
    the numerator is the same for every sub-segment of the line and the product of
    depths grows toward the far end, so this is the exact minimum over all positions
    and guarantees every length-l piece resolves. The two agree when the entity is
    perpendicular to the axis.

    Endpoints at depth <= f (no real image): margin = w (as if the image length were 0).
    """
    XA, XB = camera_points(cam_T_world, A, B)
    d = image_distance_for(cam_T_world, A, B, camera, image_distance)[:, None]
    w = min_image_length_mm(camera, min_image_length)
    l = float(min_feature_mm)
    L = np.linalg.norm(XB - XA, axis=-1)
    e = (XB - XA) / L[..., None]
    cr = np.cross(e, XA)                      # e x (r_a - r_v), camera frame
    num = np.hypot(cr[..., 0], cr[..., 1])    # |v x (e x a)| = |(a x e) x v|
    za, zb = XA[..., 2], XB[..., 2]
    if placement == "seed":
        den = za * zb
    elif placement == "worst":
        zfar = np.maximum(za, zb)
        den = zfar * (zfar - l * np.abs(e[..., 2]))
    else:
        raise ValueError(f"placement: expected 'seed' or 'worst', got {placement!r}")
    f = camera.focal_length_mm
    ok = (np.minimum(za, zb) > f) & (den > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        wl = d * l * num / np.where(ok, den, 1.0)
    margin: np.ndarray = np.where(ok, w - wl, w)
    return margin


# ----------------------------------------------------------------- focus


def focus_margins(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel,
                  image_distance: npt.ArrayLike | None = None, f_number: npt.ArrayLike | None = None,
                  form: str = "finite") -> tuple[np.ndarray, np.ndarray]:
    """Focus / depth of field, seed 000 eqs. (27)-(28), for the set. -> (near (N,), far (N,)) mm.

    Seed 000 eq. (27)::

        g2a = D2 - (r_c - r_v).v <= 0        g2b = (r_f - r_v).v - D1 <= 0

    with D1, D2 of eq. (28) (:func:`planner.optics.depth_of_field`) at aperture
    a = f / f_number and image distance d (default d_optimal of seed 002 eq. (11), not seed
    000 eq. (25): see docs/references.md). With d_optimal both margins are <= 0 exactly when
    a <= a_max of seed 002 eq. (12).

    f_number default: the stop the lens is set to for this depth range
    (:func:`planner.optics.lens_stop`): the camera's f-number, stopped down to the smallest of
    the lens's stops (``camera.f_stops``) that holds the range at d when the camera's is too
    wide (:func:`planner.optics.f_number_needed`). Without ``f_stops`` that is the camera's
    f-number (the seeds' fixed aperture). Pass ``camera.f_number`` to take the margins at the
    recipe's stop whatever the lens has.

    form ``"seed"``: eq. (27) verbatim (g2b = -inf beyond the hyperfocal distance).
    form ``"finite"`` (default): the same inequalities written through 1/D, which stay
    finite when D1 is infinite::

        near = Dn (D2 - Dn) / D2 = Dn - Dn^2 / D2,   far = Dmax^2 / D1 - Dmax

    They have the same sign as eq. (27) everywhere and equal it to first order at the
    boundary (g (1 + O(g/D))). Where d_optimal does not exist (nearest depth <= f, so no
    real image) both margins are ``f + max(f - Dn, 0)`` (finite, positive).
    """
    f = camera.focal_length_mm
    c = camera.c
    Dn, Dmax = depth_range(cam_T_world, A, B)
    if image_distance is None:
        d = optimal_image_distance(Dn, Dmax, f)
    else:
        d = image_distance_for(cam_T_world, A, B, camera, image_distance)
    ok = np.isfinite(d) & (Dn > f) & (d >= f)
    dd = np.where(ok, d, 2 * f)
    N: float | np.ndarray
    if f_number is not None:
        N = np.asarray(f_number, float)
    elif camera.f_stops is None:
        N = camera.f_number
    else:
        N = lens_stop(f_number_needed(Dn, Dmax, f, dd, c), camera)
    a = f / N
    penalty = f + np.maximum(f - Dn, 0.0)
    if form == "seed":
        D1, D2 = depth_of_field(a, f, dd, c)
        near, far = D2 - Dn, Dmax - D1
    elif form == "finite":
        inv_D1 = (a * (dd - f) - c * f) / (a * f * dd)
        inv_D2 = (a * (dd - f) + c * f) / (a * f * dd)
        near = Dn - Dn * Dn * inv_D2
        far = Dmax * Dmax * inv_D1 - Dmax
    else:
        raise ValueError(f"form: expected 'finite' or 'seed', got {form!r}")
    return np.where(ok, near, penalty), np.where(ok, far, penalty)


# ---------------------------------------------------------- field of view


def fov_cone_margin(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel,
                    image_distance: npt.ArrayLike | None = None) -> np.ndarray:
    """Field of view as a cone, seed 000 eqs. (29)-(30), per entity. -> (N, k) mm.

    ``g3 = |r_m - r_v| cos(alpha/2) - (r_m - r_v).v``, alpha = 2 atan(I_min / 2d), with
    r_m the endpoint at the largest angle to v (the max over the two endpoints; the set's
    g3 of eq. (29) is the max over all entities, see :func:`fov_cone_set_margin`).
    The cone is the circle inscribed in the sensor's shorter side, so it is
    conservative; :func:`sensor_margin` is the exact rectangle. Finite everywhere.
    """
    XA, XB = camera_points(cam_T_world, A, B)
    d = image_distance_for(cam_T_world, A, B, camera, image_distance)
    ca = np.cos(fov_angle(d, min(camera.sensor_mm)) / 2.0)[:, None]
    gA = np.linalg.norm(XA, axis=-1) * ca - XA[..., 2]
    gB = np.linalg.norm(XB, axis=-1) * ca - XB[..., 2]
    g: np.ndarray = np.maximum(gA, gB)
    return g


def fov_cone_set_margin(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel,
                        image_distance: npt.ArrayLike | None = None) -> np.ndarray:
    """seed 000 eq. (29) for the whole set: the max over entities. -> (N,) mm."""
    g: np.ndarray = fov_cone_margin(cam_T_world, A, B, camera, image_distance).max(axis=1)
    return g


def sensor_margin(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel,
                  image_distance: npt.ArrayLike | None = None, margin_px: float = 0.0) -> np.ndarray:
    """Both endpoints inside the real (rectangular) sensor, per entity. -> (N, k) pixels.

    Pixel centres are at integer coordinates 0..W-1 (OpenCV), so the sensor spans
    [-0.5, W - 0.5] x [-0.5, H - 0.5]; an endpoint must lie at least ``margin_px``
    inside that rectangle. The margin is ``max(|x|/r_x - (W/2 - m), |y|/r_y - (H/2 - m))``
    over both endpoints (x, y: sensor mm from the principal point at image distance d):
    +1 means one pixel outside. Endpoints at depth <= f: ``max(W, H) (1 + (f - z)/f)``
    (finite, positive, growing behind the camera).
    """
    XA, XB = camera_points(cam_T_world, A, B)
    d = image_distance_for(cam_T_world, A, B, camera, image_distance)[:, None]
    rx, ry = camera.pixel_pitch_mm
    hw = camera.width_px / 2.0 - margin_px
    hh = camera.height_px / 2.0 - margin_px
    f = camera.focal_length_mm
    big = float(max(camera.width_px, camera.height_px))
    out: np.ndarray | None = None
    for X in (XA, XB):
        z = X[..., 2]
        ok = z > f
        s = d / np.where(ok, z, 1.0)
        g = np.maximum(np.abs(X[..., 0]) * s / rx - hw, np.abs(X[..., 1]) * s / ry - hh)
        g = np.where(ok, g, big * (1.0 + (f - z) / f))
        out = g if out is None else np.maximum(out, g)
    assert out is not None                       # both endpoints ran
    return out


# ------------------------------------------------------------ visibility


def visibility_margin(cam_T_world: npt.ArrayLike, visibility_model: VisibilityModel, n_samples: int = 9) -> np.ndarray:
    """Smooth visibility margin (rad, <= 0 visible) per entity. -> (N, k).

    The signed angular depth of the worst sight line from the front nodal point to the
    entity inside the occluding silhouette of the part mesh (negative: the clearance),
    combined with the front half-space of the faces bounding the edge (seed 002 sec. 5
    step 5). See :class:`planner.visibility.VisibilityModel`; the seeds' visibility
    planes from the entity-based aspect graph (seed 000 g4, seed 001) are replaced by
    this test against the mesh.
    """
    return visibility_model.smooth_margin(cam_T_world, n_samples=n_samples)


def visibility_exact(cam_T_world: npt.ArrayLike, visibility_model: VisibilityModel, n_samples: int = 9) -> np.ndarray:
    """Exact boolean visibility (ray casting) per entity. -> (N, k) bool."""
    return visibility_model.visible(cam_T_world, n_samples=n_samples)


# ------------------------------------------------------------ everything


def all_margins(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel,
                min_feature_mm: float = 1.0, min_image_length: float | None = None,
                image_distance: npt.ArrayLike | None = None, margin_px: float = 0.0,
                visibility_model: VisibilityModel | None = None, visibility: str = "exact",
                n_samples: int = 9) -> dict[str, Any]:
    """Every constraint at once. -> dict name -> array, plus ``satisfied`` (N,) bool.

    Keys: ``resolution`` (N, k), ``focus_near`` (N,), ``focus_far`` (N,), ``fov_cone``
    (N, k), ``sensor`` (N, k); with a ``visibility_model``
    (:class:`planner.visibility.VisibilityModel`): ``visible`` (N, k) bool (exact ray
    casting) when visibility is ``"exact"`` or ``"both"``, and ``visibility`` (N, k) rad
    (smooth margin) when it is ``"smooth"`` or ``"both"``. ``satisfied`` requires every
    margin <= 0 and, when computed, every entity visible by the exact test (else by the
    smooth margin).
    """
    T = _poses(cam_T_world)
    d = image_distance_for(T, A, B, camera, image_distance)
    out: dict[str, Any] = {
        "resolution": resolution_margin(T, A, B, camera, min_feature_mm, min_image_length, d),
        "focus_near": None,
        "focus_far": None,
        "fov_cone": fov_cone_margin(T, A, B, camera, d),
        "sensor": sensor_margin(T, A, B, camera, d, margin_px),
    }
    out["focus_near"], out["focus_far"] = focus_margins(T, A, B, camera, None if image_distance is None else d)
    ok = (np.all(out["resolution"] <= 0, axis=1) & (out["focus_near"] <= 0) & (out["focus_far"] <= 0)
          & np.all(out["fov_cone"] <= 0, axis=1) & np.all(out["sensor"] <= 0, axis=1))
    if visibility_model is not None:
        if visibility not in ("exact", "smooth", "both"):
            raise ValueError(f"visibility: expected 'exact', 'smooth' or 'both', got {visibility!r}")
        if visibility in ("exact", "both"):
            out["visible"] = visibility_model.visible(T, n_samples=n_samples)
            ok &= np.all(out["visible"], axis=1)
        if visibility in ("smooth", "both"):
            out["visibility"] = visibility_model.smooth_margin(T, n_samples=n_samples)
            if visibility == "smooth":
                ok &= np.all(out["visibility"] <= 0, axis=1)
    out["satisfied"] = ok
    return out


def _num(x: Any) -> float | None:
    v = float(x)
    return v if np.isfinite(v) else None


def lens_tables_of(obj: Any) -> dict[str, Any] | None:
    """``{"focus": rows, "aperture": rows}`` from a plain dict, an object with ``as_tables()``
    (common.lens_table.LensTable), or one holding it as ``.calibration`` (LensConfig) or
    ``.lens.calibration`` (CellConfig). None -> None; anything else -> ValueError."""
    if obj is None:
        return None
    if isinstance(obj, dict) and "focus" in obj and "aperture" in obj:
        return obj
    if isinstance(obj, dict) and "calibration" in obj:
        return lens_tables_of(obj["calibration"])
    if hasattr(obj, "as_tables"):
        return lens_tables_of(obj.as_tables())
    for attr in ("calibration", "lens"):
        if getattr(obj, attr, None) is not None:
            return lens_tables_of(getattr(obj, attr))
    raise ValueError(f"lens_table: expected focus/aperture tables, got {type(obj).__name__}")


def stop_record(opt: Any, camera: CameraModel) -> dict[str, Any]:
    """Where and why the lens is stopped down, for pose 0 of ``opt``
    (:func:`planner.optics.solve_optics` with ``camera``), JSON-ready: ``f_number`` (the stop
    the focus margins are taken at, planner.optics.lens_stop), ``recipe_f_number``,
    ``f_number_needed`` (f / a_max, seed 002 eq. 12), ``a_max_mm``, ``lens_stops`` ([widest,
    narrowest] of the lens, None without a lens table), ``stopped_down``, ``in_focus`` and
    ``reason`` (a sentence)."""
    n, need, N0 = float(opt.f_number[0]), float(opt.f_number_min[0]), float(camera.f_number)
    rng = None if camera.f_stops is None else [float(camera.f_stops[0]), float(camera.f_stops[-1])]
    down = bool(np.isfinite(n) and n > N0 * (1 + 1e-12))
    ok = bool(opt.in_focus[0])
    if not bool(opt.valid[0]):
        why = "no real image of the nearest entity point (closer than the focal length): no stop focuses it"
    elif not ok and rng is None:
        why = (f"the depth range needs f/{need:.3g}, beyond the recipe's f/{N0:g}: out of focus at the recipe's "
               "stop (the lens is stopped down only with the recipe's planner.stop_down: true and the cell's "
               "lens table, --cell)")
    elif not ok and rng is not None:
        why = (f"the depth range needs f/{need:.3g}, beyond the lens's narrowest stop f/{rng[1]:.3g}: "
               "out of focus at every stop the lens has")
    elif down:
        why = (f"stopped down from the recipe's f/{N0:g} to f/{n:.3g}, the lens's first stop at or beyond the "
               f"f/{need:.3g} the depth range needs (a_max {float(opt.a_max_mm[0]):.3g} mm, seed 002 eq. 12)")
    else:
        why = f"the recipe's f/{N0:g} holds the depth range (it needs " + (f"f/{need:.3g})" if need > 0 else "any stop)")
    return {"f_number": _num(n), "recipe_f_number": N0, "f_number_needed": _num(need),
            "a_max_mm": _num(opt.a_max_mm[0]), "lens_stops": rng, "stopped_down": down, "in_focus": ok,
            "reason": why}


def evaluate_constraints(cam_T_world: npt.ArrayLike, recipe: Any, mesh: PartMesh | None = None, lens_table: Any = None,
                         margin_px: float = 0.0, n_samples: int = 9) -> dict[str, Any]:
    """Constraint margins and lens settings of one pose of a recipe, JSON-ready.

    cam_T_world (4, 4); recipe: :class:`planner.model.Recipe`; mesh: a
    :class:`planner.mesh.PartMesh` (default: loaded from the recipe's part, if it has
    one; no visibility otherwise); lens_table: ``{"focus": [[counts, mm], ...],
    "aperture": [[step, f_number], ...]}``, or a common.lens_table.LensTable, LensConfig or
    the whole CellConfig (see :func:`lens_tables_of`) -- without it the lens commands are None.
    The margins use the pose's d_optimal, or the camera's fixed image distance when the
    recipe sets ``camera.image_distance_mm`` (a fixed-focus lens). Focus is taken at the stop
    the lens is set to (planner.optics.lens_stop: with a lens table and the recipe's
    ``planner.stop_down`` the recipe's f-number stopped down to the lens's first stop that
    holds the depth range, as the planner does; else the recipe's f-number), the f-number ``optics`` and ``lens`` print;
    ``optics["stop"]`` says where and why (:func:`stop_record`).

    Returns ``{"constraints": {name: margin (float, or {entity: float}), ...,
    "satisfied": bool}, "constraint_units": {...}, "constraint_satisfied": {name: bool},
    "lens": {focus_distance_mm, image_distance_mm, f_number, focus_counts,
    aperture_setting, ...}, "optics": {...}}``. Infinite values are reported as None. When
    the lens cannot reach the setting (focus outside its table, cannot stop down enough)
    ``lens["error"]`` says why and the commands are None; a malformed table raises
    :class:`planner.lens_calibration.LensTableError` naming the row.
    """
    from planner import lens_calibration, visibility as vis
    from planner import mesh as meshmod

    from planner.camera import with_lens_stops

    T = np.asarray(cam_T_world, float).reshape(4, 4)
    A, B = recipe.endpoints
    names = [e.name for e in recipe.entities]
    tables = lens_tables_of(lens_table)
    stop_down = bool(getattr(getattr(recipe, "planner", None), "stop_down", False))
    # the lens's stops where the recipe lets the planner stop down (planner.stop_down); else the recipe's f-number
    cam = with_lens_stops(recipe.camera, tables) if tables is not None and stop_down else recipe.camera
    if mesh is None:
        mesh = meshmod.mesh_from_recipe(recipe)
    vm = vis.VisibilityModel(mesh, A, B, names) if mesh is not None else None
    fixed = cam.image_distance_mm is not None       # a recipe that fixes d: fixed-focus lens
    m = all_margins(T, A, B, cam, recipe.requirements.min_feature_mm,
                    recipe.requirements.min_image_length_mm, image_distance="camera" if fixed else None,
                    margin_px=margin_px, visibility_model=vm, visibility="both", n_samples=n_samples)
    cons: dict[str, Any] = {}
    sat: dict[str, bool] = {}
    for key, val in m.items():
        if key == "satisfied":
            continue
        arr = np.asarray(val)[0]
        if key == "visible":          # unoccluded AND in front of the camera (both endpoints z > 0)
            XA, XB = camera_points(T, A, B)
            arr = arr & (XA[0, :, 2] > 0) & (XB[0, :, 2] > 0)
            cons[key] = {n: bool(v) for n, v in zip(names, arr)}
            sat[key] = bool(np.all(arr))
        elif arr.ndim == 0:
            cons[key] = _num(arr)
            sat[key] = bool(arr <= 0)
        else:
            cons[key] = {n: _num(v) for n, v in zip(names, arr)}
            sat[key] = bool(np.all(arr <= 0))
    cons["satisfied"] = bool(m["satisfied"][0])
    units = {k: UNITS[k] for k in cons if k in UNITS}
    if "visible" in cons:
        units["visible"] = "bool (in front of the camera and unoccluded: exact ray casting from the front nodal point)"
    opt = solve_optics(T, A, B, cam)
    optics: dict[str, Any] = {k: _num(getattr(opt, k)[0]) for k in ("depth_near_mm", "depth_far_mm", "d_optimal_mm", "a_max_mm",
                                                   "f_number_min", "f_number", "focus_distance_mm",
                                                   "dof_near_mm", "dof_far_mm", "fov_angle_rad")}
    optics["stop"] = stop_record(opt, cam)
    lens: dict[str, Any] = {"focus_distance_mm": optics["focus_distance_mm"],
                            "image_distance_mm": optics["d_optimal_mm"], "f_number": optics["f_number"],
                            "focus_counts": None, "aperture_setting": None}
    if tables is not None and bool(opt.valid[0]) and not (bool(opt.in_focus[0]) or stop_down):
        # the recipe's stop cannot hold the depth range and the planner may not stop down: no lens
        # setting is commanded (lens_command would stop down; the plan never takes such a view)
        lens["error"] = optics["stop"]["reason"]
    elif tables is not None and bool(opt.valid[0]):
        try:
            cmd = lens_calibration.lens_command(tables["focus"], tables["aperture"], float(opt.d_optimal_mm[0]),
                                                float(opt.a_max_mm[0]), cam.focal_length_mm, cam.c,
                                                f_number=cam.f_number)
        except lens_calibration.LensRangeError as exc:     # the lens cannot do it: say so, no commands
            lens["error"] = str(exc)
        else:
            lens = {k: (_num(v) if isinstance(v, float) else v) for k, v in cmd.as_dict().items()}
    return {"constraints": cons, "constraint_units": units, "constraint_satisfied": sat,
            "lens": lens, "optics": optics}
