"""Optics of one sensor setting: depth range of the entities, optimal image distance,
largest aperture, f-number, focus distance and depth of field.

Camera frame: OpenCV (planner/geometry.py); the origin is the front nodal point
r_v and the optical axis v is +z, so the depth of a point along the axis,
(r - r_v) . v, is its camera-frame z. Thin lens throughout (1/f = 1/D + 1/d).
Millimetres.

Equations (seed 002 = Abrams, Allen, Tarabanis 1999; seed 000 = Crosby et al. 1997):

- depth of field limits D1 (far), D2 (near): seed 002 eqs. (3)-(4) = seed 000 eq. (28);
- optimal image distance d_optimal: seed 002 eq. (11). Seed 000 eq. (25) prints the
  same formula with "+ D_f" in place of "+ f D_f" in the denominator, which is
  dimensionally inconsistent; :func:`image_distance_seed000_eq25` keeps the printed
  form only so the tests can show that it does not put the depth of field on the
  entities;
- largest aperture a_max: seed 002 eq. (12);
- the f-number a depth range needs at any image distance: eqs. (3)-(4) solved for a
  (:func:`f_number_needed`; f / a_max at d_optimal);
- field-of-view angle: seed 002 eq. (5) = seed 000 eq. (30).

The stop (:func:`lens_stop`): the planner may stop the lens down from the recipe's
``camera.f_number`` to hold focus, to the smallest of the lens's stops (``camera.f_stops``,
the cell's aperture table) at or beyond f / a_max; a camera without stops stays at its
f-number. Focus (planner/constraints.py focus_margins), the plan's setting and
``viper evaluate`` all take the depth of field at that one stop.

Diffraction (:func:`diffraction_sd_px`): not in the seeds; the Gaussian approximation of the
Airy pattern, sd 0.42 lambda N (Zhang, Zerubia, Olivo-Marin 2007, Appl. Opt. 46(10)).

Shapes: N poses, k entities; functions broadcast over leading dimensions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.camera import CameraModel


def camera_points(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Entity endpoints in the camera frame.

    cam_T_world (N, 4, 4) or (4, 4); A, B (k, 3) world mm ->
    (XA, XB) each (N, k, 3) (N = 1 for a single pose).
    """
    T = np.asarray(cam_T_world, float).reshape(-1, 4, 4)
    a = np.asarray(A, float).reshape(-1, 3)
    b = np.asarray(B, float).reshape(-1, 3)
    R = T[:, None, :3, :3]
    t = T[:, None, :3, 3]
    XA: np.ndarray = np.einsum("nkij,kj->nki", np.broadcast_to(R, (T.shape[0], a.shape[0], 3, 3)), a) + t
    XB: np.ndarray = np.einsum("nkij,kj->nki", np.broadcast_to(R, (T.shape[0], b.shape[0], 3, 3)), b) + t
    return XA, XB


def depth_range(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Depths along the optical axis of the nearest and farthest entity points.

    (r_c - r_v) . v and (r_f - r_v) . v of seed 002 eq. (11) / seed 000 eq. (27).
    A segment's depth is linear along it, so the extremes are at endpoints.
    cam_T_world (N, 4, 4), A, B (k, 3) -> (D_near (N,), D_far (N,)).
    """
    XA, XB = camera_points(cam_T_world, A, B)
    z = np.concatenate([XA[..., 2], XB[..., 2]], axis=1)
    return z.min(axis=1), z.max(axis=1)


def depth_of_field(aperture_mm: npt.ArrayLike, f: npt.ArrayLike, d: npt.ArrayLike,
                   c: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Far and near limits (D1, D2) of the depth of field.

    seed 002 eqs. (3)-(4) = seed 000 eq. (28)::

        D1 = a f d / (a (d - f) - c f)     (far)
        D2 = a f d / (a (d - f) + c f)     (near)

    a: aperture diameter, f: focal length, d: image distance, c: blur circle (mm).
    When a (d - f) <= c f the far limit is at infinity: D1 = +inf.
    Broadcasts; returns (D1, D2).
    """
    a = np.asarray(aperture_mm, float)
    fa = np.asarray(f, float)
    da = np.asarray(d, float)
    ca = np.asarray(c, float)
    den_far = a * (da - fa) - ca * fa
    with np.errstate(divide="ignore", invalid="ignore"):
        D1: np.ndarray = np.where(den_far > 0, a * fa * da / np.where(den_far > 0, den_far, 1.0), np.inf)
        D2: np.ndarray = a * fa * da / (a * (da - fa) + ca * fa)
    return D1, D2


def optimal_image_distance(D_near: npt.ArrayLike, D_far: npt.ArrayLike, f: npt.ArrayLike) -> np.ndarray:
    """d_optimal of seed 002 eq. (11)::

        d = 2 Dmax f (Dmax - Df) / (2 Dmax (Dmax - f - Df) + f Df),
        Dmax = (r_f - r_v) . v,  Df = (r_f - r_c) . v.

    Equivalently 1/d = 1/f - (1/D_near + 1/D_far)/2: the lens is focused at the
    harmonic mean of the nearest and farthest depths, and with a = a_max the depth of
    field ends exactly on them. NaN where no real image exists (the denominator is
    <= 0, i.e. the harmonic mean is not beyond f). Broadcasts.
    """
    Dn = np.asarray(D_near, float)
    Dmax = np.asarray(D_far, float)
    fa = np.asarray(f, float)
    Df = Dmax - Dn
    den = 2.0 * Dmax * (Dmax - fa - Df) + fa * Df
    ok = (den > 0) & (Dn > fa)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = 2.0 * Dmax * fa * (Dmax - Df) / np.where(ok, den, 1.0)
    out: np.ndarray = np.where(ok, d, np.nan)
    return out


def image_distance_seed000_eq25(D_near: npt.ArrayLike, D_far: npt.ArrayLike, f: float) -> np.ndarray:
    """Seed 000 eq. (25) AS PRINTED: ``2 Dmax f (Dmax - Df) / (2 Dmax (Dmax - f - Df) + Df)``.

    Wrong: the last term must be ``f Df`` (seed 002 eq. (11), see
    :func:`optimal_image_distance`); as printed it mixes mm and mm^2. Kept for the
    regression test only; do not use it to plan.
    """
    Dn = np.asarray(D_near, float)
    Dmax = np.asarray(D_far, float)
    Df = Dmax - Dn
    d: np.ndarray = 2.0 * Dmax * f * (Dmax - Df) / (2.0 * Dmax * (Dmax - f - Df) + Df)
    return d


def max_aperture(D_near: npt.ArrayLike, D_far: npt.ArrayLike, f: npt.ArrayLike, c: npt.ArrayLike) -> np.ndarray:
    """a_max of seed 002 eq. (12)::

        a_max = (2 c Dmax (Dmax - f - Df) + f c Df) / (f Df)

    the widest aperture diameter (mm) for which some image distance (d_optimal)
    keeps every depth in [D_near, D_far] within blur circle c. +inf when Df = 0
    (all points at one depth), NaN where d_optimal does not exist. Broadcasts.
    """
    Dn = np.asarray(D_near, float)
    Dmax = np.asarray(D_far, float)
    fa = np.asarray(f, float)
    ca = np.asarray(c, float)
    Df = Dmax - Dn
    num = 2.0 * ca * Dmax * (Dmax - fa - Df) + fa * ca * Df
    ok = (num > 0) & (Dn > fa)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(Df > 0, num / (fa * np.where(Df > 0, Df, 1.0)), np.inf)
    out: np.ndarray = np.where(ok, a, np.nan)
    return out


def f_number_needed(D_near: npt.ArrayLike, D_far: npt.ArrayLike, f: npt.ArrayLike, d: npt.ArrayLike,
                    c: npt.ArrayLike) -> np.ndarray:
    """The widest stop (smallest f-number) at which every depth in [D_near, D_far] is within
    blur circle c with the lens at image distance d: seed 002 eqs. (3)-(4) solved for a.

    With k = 1/f - 1/d (the inverse focus distance), eq. (4) gives 1/D2 = k + c/(a d) and
    eq. (3) 1/D1 = k - c/(a d); D2 <= D_near and D1 >= D_far need c/(a d) >= 1/D_near - k and
    >= k - 1/D_far, i.e. with a = f / N::

        N >= (f d / c) max(1/D_near - k, k - 1/D_far)

    (0 when the focus lies inside the range with room: any stop). At d = d_optimal (eq. 11)
    both terms are (1/D_near - 1/D_far)/2 and N = f / a_max of eq. (12). NaN where there is
    no real image (D_near <= f or d <= f). Broadcasts.
    """
    Dn = np.asarray(D_near, float)
    Dfar = np.asarray(D_far, float)
    fa = np.asarray(f, float)
    da = np.asarray(d, float)
    ca = np.asarray(c, float)
    ok = np.isfinite(da) & (da > fa) & (Dn > fa)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = 1.0 / fa - 1.0 / np.where(ok, da, 2 * fa)
        need = fa * da / ca * np.maximum(np.maximum(1.0 / Dn - k, k - 1.0 / Dfar), 0.0)
    out: np.ndarray = np.where(ok, need, np.nan)
    return out


def lens_stop(n_needed: npt.ArrayLike, camera: CameraModel) -> np.ndarray:
    """The f-number the lens is set to for a depth range that needs ``n_needed``
    (:func:`f_number_needed`, f / a_max at d_optimal).

    The recipe's ``camera.f_number`` is the widest stop used; the planner stops down from it
    only to hold focus: the smallest of ``camera.f_stops`` (the lens's stops, increasing) that
    is >= max(camera.f_number, n_needed), the same rounding as
    planner.lens_calibration.lens_command. Where no stop is that narrow, the lens's narrowest
    (focus then fails there, and the margins say by how much). Without ``f_stops``
    (no lens table) the lens stays at camera.f_number. NaN n_needed (no real image): the
    camera's f-number (or the first stop at or beyond it). Broadcasts.
    """
    n = np.asarray(n_needed, float)
    N0 = float(camera.f_number)
    if camera.f_stops is None:
        return np.full(n.shape, N0)
    stops = np.asarray(camera.f_stops, float)
    target = np.maximum(np.where(np.isfinite(n), n, N0), N0)
    idx = np.searchsorted(stops, target * (1 - 1e-12), side="left")
    out: np.ndarray = stops[np.minimum(idx, stops.size - 1)]
    return out


WAVELENGTH_MM = 550e-6
"""Wavelength for the diffraction blur (mm): 550 nm, the middle of the visible band (the
sensor's peak under white light)."""


def diffraction_sd_px(f_number: npt.ArrayLike, pitch_mm: npt.ArrayLike,
                      wavelength_mm: float = WAVELENGTH_MM) -> np.ndarray:
    """Gaussian sd (px) of the diffraction blur at f-number N: 0.42 lambda N / pitch, the
    least-squares Gaussian fit of the in-focus Airy pattern of a circular aperture
    (Zhang, Zerubia, Olivo-Marin 2007, Appl. Opt. 46(10): sigma = 0.21 lambda / NA, NA = 1/(2N)).
    Not in the seeds: the thin-lens blur circle (seed 002 eqs. 3-4) is geometric and shrinks to
    0 as the lens is stopped down; the diffraction spot grows with N, so stopping down has a
    cost the budget must see. Broadcasts."""
    out: np.ndarray = 0.42 * float(wavelength_mm) * np.asarray(f_number, float) / np.asarray(pitch_mm, float)
    return out


def lens_blur_sd_px(defocus_sd_px: npt.ArrayLike, f_number: npt.ArrayLike, pitch_mm: npt.ArrayLike,
                    wavelength_mm: float = WAVELENGTH_MM) -> np.ndarray:
    """The Gaussian blur sd (px) of an edge: the defocus blur (the circle of confusion / 4,
    planner.error_model.measurement_noise.blur_px_at) and the diffraction blur
    (:func:`diffraction_sd_px`) in quadrature (two Gaussians convolved). Broadcasts."""
    out: np.ndarray = np.hypot(np.asarray(defocus_sd_px, float), diffraction_sd_px(f_number, pitch_mm, wavelength_mm))
    return out


def fov_angle(image_distance: npt.ArrayLike, min_sensor_side_mm: npt.ArrayLike) -> np.ndarray:
    """Full field-of-view angle alpha = 2 atan(I_min / (2 d)): seed 000 eq. (30) = seed 002 eq. (5)."""
    half: np.ndarray = np.asarray(min_sensor_side_mm, float) / (2.0 * np.asarray(image_distance, float))
    alpha: np.ndarray = 2.0 * np.arctan(half)
    return alpha


def focus_distance(f: npt.ArrayLike, d: npt.ArrayLike) -> np.ndarray:
    """Object distance in focus for image distance d (thin lens, D = f d / (d - f)); NaN if d <= f."""
    fa = np.asarray(f, float)
    da = np.asarray(d, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        D: np.ndarray = np.where(da > fa, fa * da / (da - fa), np.nan)
    return D


@dataclass(frozen=True)
class Optics:
    """Lens settings of N poses (arrays of shape (N,)).

    depth_near_mm, depth_far_mm: nearest/farthest entity depth along the axis.
    d_optimal_mm: seed 002 eq. (11) (NaN: cannot be focused, e.g. a point closer than f).
    a_max_mm: seed 002 eq. (12); f_number_min = f / a_max (the widest allowed stop).
    f_number: the stop used (:func:`lens_stop`): the camera's f-number, or, where that is
        wider than f_number_min, the lens's smallest stop >= f_number_min (the planner stops
        down to hold the depth range in focus), or the lens's narrowest if none is.
    in_focus: the stop holds the depth range (f_number >= f_number_min); False: out of focus
        even at the lens's narrowest stop (or, without lens stops, at the camera's f-number).
    focus_distance_mm: thin-lens object distance at d_optimal.
    dof_far_mm, dof_near_mm: depth of field D1, D2 at (d_optimal, f_number).
    fov_angle_rad: seed 000 eq. (30) with the actual d (seed 002 sec. 5 step 10).
    valid: d_optimal exists.
    """

    depth_near_mm: np.ndarray
    depth_far_mm: np.ndarray
    d_optimal_mm: np.ndarray
    a_max_mm: np.ndarray
    f_number_min: np.ndarray
    f_number: np.ndarray
    focus_distance_mm: np.ndarray
    dof_near_mm: np.ndarray
    dof_far_mm: np.ndarray
    fov_angle_rad: np.ndarray
    valid: np.ndarray
    in_focus: np.ndarray


def solve_optics(cam_T_world: npt.ArrayLike, A: npt.ArrayLike, B: npt.ArrayLike, camera: CameraModel) -> Optics:
    """Optics of N poses seeing entities A->B (seed 002 sec. 4.5 and sec. 5 steps 9-10).

    cam_T_world (N, 4, 4) or (4, 4); A, B (k, 3); returns :class:`Optics` of (N,) arrays.
    """
    f = camera.focal_length_mm
    c = camera.c
    Dn, Dfar = depth_range(cam_T_world, A, B)
    d = optimal_image_distance(Dn, Dfar, f)
    amax = max_aperture(Dn, Dfar, f, c)
    valid = np.isfinite(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        nmin = np.where(valid, f / amax, np.nan)
    nuse = np.where(valid, lens_stop(nmin, camera), np.nan)
    D1, D2 = depth_of_field(f / nuse, f, d, c)
    return Optics(depth_near_mm=Dn, depth_far_mm=Dfar, d_optimal_mm=d, a_max_mm=amax,
                  f_number_min=nmin, f_number=nuse, focus_distance_mm=focus_distance(f, d),
                  dof_near_mm=D2, dof_far_mm=D1,
                  fov_angle_rad=fov_angle(np.where(valid, d, camera.d), min(camera.sensor_mm)),
                  valid=valid, in_focus=valid & (nmin <= nuse * (1 + 1e-12)))
