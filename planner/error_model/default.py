"""The shipped error model (``default``): all orders in the rotations, exact sensor
boundaries, exact quantization kernel (:func:`default_model`).

Method (why: docs/references.md lists what the paper model misses at seed 001's
rotation variance — second-order length terms, skew, lost endpoints; Monte Carlo is
exact but needs ~10^5 samples for 0.005; a sampling rule on fixed nodes cannot resolve
the sensor boundary, a discontinuity. So the boundary is solved in closed form and the
smooth remainder integrated by Gauss rules):

- The rotations (Rz(dphi) Ry(dtheta) Rx(dpsi), as the Monte Carlo) are integrated
  exactly by nested quadrature: dphi (about the optical axis) by Gauss-Hermite; for
  each dphi node the dpsi range in which all endpoints can stay on the sensor, and for
  each dpsi node the exact dtheta interval in which they do, are solved in closed form
  (each sensor side gives A cos + B sin <= K in the innermost angle,
  ``angle_interval`` in planner/error_model/sensor_sides.py); both are integrated by Gauss-Legendre,
  dtheta on the probability scale (u = Phi(angle/sigma)) with its |eps| = dL crossings
  located, dpsi on a tempered one (v = Phi(angle/(kappa sigma))) split where the inner
  integrand's structure changes (``n_xs`` scan nodes, ``n_bisect`` halvings, at least
  ``n_xp`` nodes a piece; see ``_outer``: one plain rule overstated P by 0.01 at an
  optimised pose). Each dtheta piece's ``n_y``-node rule has its error estimated (against
  a rule of half the nodes on each half) and is halved where that exceeds its share of
  ``tol_y`` (tol_y / the outer node count, over the outer node's weight)
  (planner/error_model/inner_rule.py ``_gl_piece``; the one-grid table's kinks a pixel apart
  took the fixed rule 0.009 off the Monte Carlo). The displaced length is computed exactly at every node
  (all orders; rotation about the optical axis leaves it unchanged).
- The translations enter the length linearly (their effect is ~f sigma_t / Z, a few
  microns): a Gaussian of variance g^T Sigma_t g with g the exact gradient at the
  nominal pose; their effect on the sensor boundary (a few microns against a
  rotational image shift of ~f sigma_rot) is neglected.
- Quantization (pixel model): both endpoints on one pixel grid (``grid="shared"``, the
  default): the length error takes the four values of :func:`shared_grid_atoms` (from the
  nominal projection), so P is the weighted sum of four runs with the nominal length
  shifted by each value and the translation Gaussian as the kernel. This holds while the
  pose jitter moves the length by well under a pixel; from 0.25 to 1 px of jitter sd it is
  blended into the independent-phase law, which the shared lattice tends to once the
  jitter samples every phase. ``grid="independent"``:
  eq. (19)'s sum of four uniforms (the seeds' independent phases). Sub-pixel noise: a
  Gaussian. Kernels by the exact closed-form CDF (``kernel_cdf``, the scalar twin of
  :func:`planner.error_model.quantization.cdf_gauss_plus_uniforms`).
- P = sum over nodes of weight x P(|eps_node + kernel| <= dL); nodes off the sensor
  carry no weight, so lost endpoints count as failures; p_lost = 1 - sum of weights.
- mean and MSE of the length error (as the paper defines them, lost endpoints
  ignored) by a separate n_moments^2 Gauss-Hermite rule over (dpsi, dtheta).
"""
from __future__ import annotations

import numpy as np

from planner.error_model.default_kernel import ON_SENSOR_ONLY, Rules, Sensor, batch_probability
from planner.error_model.default_moments import (Moments, Nominal, gauss_hermite, gauss_legendre,
                                                 gauss_legendre_table, nominal_pose, rotation_moments)
from planner.error_model.entity_errors import EntityErrors, set_total
from planner.error_model.frames import Projection, nominal_image, subpixel_sigma
from planner.error_model.quantization import (quantization_variance_pixel, quantization_variance_subpixel,
                                              quantization_widths)
from planner.error_model.shared_grid import LATTICE_MAX_LOST, TABLE_POINTS, shared_grid_lattice, shared_grid_table


def default_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, *, n_z=3, n_x=10, n_y=6,
                  n_moments=5, window=6.0, n_scan=9, n_xs=5, n_xp=5, kappa=2.0, n_bisect=5, grid="shared",
                  sigma_px=None, tol_y=2e-4):
    """The shipped error model: all orders in the rotations, exact sensor boundaries,
    exact quantization kernel. The method, and what each option sets: the module docstring.

    grid: "shared" (both endpoints on one pixel grid) or "independent" (eq. 19); sigma_px:
    the sub-pixel sd per (N, k) (subpixel / edge noise models); tol_y: the error the dtheta rules
    may add to P, per inner piece of an outer node (inf: the fixed n_y-node rule). -> EntityErrors."""
    _check_options(n_z=n_z, n_x=n_x, n_y=n_y, n_moments=n_moments, n_scan=n_scan, n_xs=n_xs, n_xp=n_xp,
                   n_bisect=n_bisect, kappa=kappa, window=window, tol_y=tol_y)
    im = nominal_image(cam_T_world, A, B, camera, accuracy)
    d = camera.d
    sr = np.sqrt(np.asarray(pose_error.rotation_var_rad2, float))
    tv = np.asarray(pose_error.translation_var_mm2, float)
    nom = nominal_pose(im, d, tv)
    if grid not in ("shared", "independent"):
        raise ValueError(f"grid must be 'shared' or 'independent', got {grid!r}")
    sigK, widths, var_q = _kernel(im.gamma, camera, noise, nom.var_t, sigma_px)
    # ---- moments of the displacement error (lost endpoints ignored, as the paper defines the MSE)
    mo = rotation_moments(nom, im.L, sr, n_moments, d)
    # ---- quantization on one pixel grid (pixel model, grid "shared"): see shared_grid_lattice
    lattice = None
    if noise.model == "pixel" and grid == "shared":
        lattice = shared_grid_lattice(im, nom, mo, tv, sr[2], camera)
    # ---- nested quadrature for P (compiled loop, planner/error_model/default_kernel.py)
    tz, wz = gauss_hermite(n_z)
    gly, glwy = gauss_legendre(n_y)
    if pose_error.rotation_var_rad2[2] <= 0:
        tz, wz = np.zeros(1), np.ones(1)
    sx, sy, sz = [max(s, 1e-12) for s in sr]
    rules = Rules(sx, sy, sz, tz, wz, int(n_x), gly, glwy, float(window), int(n_scan), int(n_xp),
                  *gauss_legendre_table(max(32, n_x + 1)), int(n_xs), float(kappa), int(n_bisect), float(tol_y))
    hx, hy = camera.half_extent_mm
    sensor = Sensor(float(d), float(hx), float(hy))
    ok = im.measurable.ravel()
    if lattice is None:
        P, Pin = _nested_quadrature(im, nom, sigK, widths, sensor, rules)
    else:
        # the lattice takes lost endpoints as independent of its lattice lengths: where they are
        # lost often (the seeds' 0.003 rad^2) that is off by up to 0.017, so those pairs, like
        # the ones out of the lattice's range, take the one-grid table in the nested quadrature;
        # the lattice's own pairs need only their P(on the sensor) from it
        sel = ok & ~lattice[0].ravel()
        codes = np.where(sel, 1, np.where(ok, ON_SENSOR_ONLY, 0)).astype(np.int8)
        P, Pin = _nested_quadrature(im, nom, sigK, widths, sensor, rules,
                                    _one_grid_tables(im, nom, mo, tv, sr[2], camera, sel), codes)
        lossy = ok & lattice[0].ravel() & (1.0 - Pin.ravel() > LATTICE_MAX_LOST)
        if lossy.any():
            P2, _ = _nested_quadrature(im, nom, sigK, widths, sensor, rules,
                                       _one_grid_tables(im, nom, mo, tv, sr[2], camera, lossy), lossy)
            P = np.where(lossy.reshape(P.shape), P2, P)
            lattice = (lattice[0] & ~lossy.reshape(P.shape),) + tuple(lattice[1:])
    return _combine(im, nom, mo, P, Pin, var_q, lattice, tv)


def _check_options(*, kappa, window, tol_y, **counts) -> None:
    """The default model's options: node counts integers at least 1 (n_scan 2, n_bisect 0),
    kappa >= 1 and window > 0, both finite, tol_y > 0 (inf: no error estimate); ValueError
    naming the option otherwise."""
    least = {"n_scan": 2, "n_bisect": 0}
    for name, v in counts.items():
        lo = least.get(name, 1)
        if int(v) != v or v < lo:
            raise ValueError(f"default model: {name} must be an integer >= {lo}, got {v!r}")
    if not (kappa >= 1.0 and np.isfinite(kappa)) or not (window > 0 and np.isfinite(window)):
        raise ValueError(f"default model: kappa must be >= 1 and window > 0, got {kappa!r}, {window!r}")
    if not tol_y > 0:
        raise ValueError(f"default model: tol_y must be > 0 (inf: no error estimate), got {tol_y!r}")


def _kernel(gamma, camera, noise, extra_var, sigma_px=None):
    """Quantization + Gaussian kernel of the length error: (sigma, widths) for
    cdf_gauss_plus_uniforms, and its variance."""
    rx_, ry_ = camera.pixel_pitch_mm
    if noise.model == "pixel":
        widths = quantization_widths(gamma, rx_, ry_)
        var_q = quantization_variance_pixel(gamma, rx_, ry_)
        sig2 = extra_var
    else:
        widths = np.zeros(np.shape(gamma) + (4,))
        var_q = np.broadcast_to(quantization_variance_subpixel(gamma, rx_, ry_, subpixel_sigma(noise, sigma_px)),
                                np.shape(gamma))
        sig2 = extra_var + var_q
    return np.sqrt(sig2), widths, var_q


def _one_grid_tables(im: Projection, nom: Nominal, mo: Moments, tv, sd_phi, camera, sel):
    """The one-grid kernel tables (planner.error_model.shared_grid.shared_grid_table) of the
    flat pairs ``sel`` (bool, M) -> (tables (T, n), row (M,) per flat pair (-1: none), reach (T,))."""
    idx = np.flatnonzero(sel)
    row = np.full(im.L.size, -1, dtype=np.int64)
    if idx.size == 0:
        return np.zeros((1, TABLE_POINTS)), row, np.zeros(1)
    tabs, reach = shared_grid_table(im, nom, mo, tv, sd_phi, camera, idx)
    row[idx] = np.arange(idx.size)
    return np.ascontiguousarray(tabs), row, reach


def _nested_quadrature(im: Projection, nom: Nominal, sigK, widths, sensor: Sensor, rules: Rules, tables=None,
                       ok=None):
    """P(|eps| <= dL and on the sensor) and P(on the sensor), (N, k) each, by the compiled
    nested quadrature (planner.error_model.default_kernel.batch_probability) for every
    measurable pair; with ``tables`` (:func:`_one_grid_tables`) the pairs that have one take
    the one-grid kernel (its reach passed as w1, sigK and w2 zero). ok: the flat pairs to
    compute (default: the measurable ones; bool, or batch_probability's codes: ON_SENSOR_ONLY
    for Pin alone); the others get 0."""
    L = im.L
    flat = L.size
    P = np.zeros(L.shape)
    sig = np.ascontiguousarray(np.broadcast_to(sigK, L.shape), dtype=float).ravel().copy()
    w1 = np.ascontiguousarray(widths[..., 0], dtype=float).ravel().copy()
    w2 = np.ascontiguousarray(widths[..., 2], dtype=float).ravel().copy()
    if tables is None:
        tabs, row = np.zeros((1, 1)), np.full(flat, -1, dtype=np.int64)
    else:
        tabs, row, reach = tables
        has = row >= 0
        sig[has], w1[has], w2[has] = 0.0, reach[row[has]], 0.0
    Pf, Pinf = batch_probability(
        np.ascontiguousarray(nom.Ca.reshape(flat, 3)), np.ascontiguousarray(nom.Cb.reshape(flat, 3)),
        L.ravel().astype(float), im.dL.ravel().astype(float),
        np.asarray(im.measurable.ravel() if ok is None else ok, dtype=np.int8), sig, w1, w2,
        sensor, rules,
        tabs, row)
    P += Pf.reshape(L.shape)
    return P, Pinf.reshape(L.shape)


def _combine(im: Projection, nom: Nominal, mo: Moments, P, Pin, var_q, lattice, tv) -> EntityErrors:
    """The default model's result: on the shared-grid lattice (where it is used) its P, mean
    and MSE, else the nested quadrature's P with the moments' mean and MSE; the total MSE of
    the set (eq. 17 style)."""
    L, m = im.L, im.measurable
    em, wmm = mo.em, mo.wmm
    mean = mo.mean
    mse = np.sum(wmm * em * em, axis=(-1, -2)) + nom.var_t + var_q
    if lattice is not None:
        use, P_lat, mean_lat, mse_lat = lattice
        # on the lattice the robot's error only moves the odds between neighbouring lattice
        # lengths; lost endpoints (the nested quadrature's sensor sides) are taken as independent
        P = np.where(use, P_lat * np.clip(Pin, 0.0, 1.0), P)
        mean = np.where(use, mean_lat, mean)
        mse = np.where(use, mse_lat, mse)
        var_q = np.where(use, np.maximum(mse_lat - mean_lat ** 2 - (mo.var + nom.var_t), 0.0), var_q)
    # total for the set (eq. 17 style, summing the errors of all entities): needs the
    # cross-moments; the entities share the rotation nodes, so sum the node errors first.
    esum = np.sum(np.where(m[..., None, None], em, 0.0), axis=1)   # (N, n, n)
    # translations: summed linear gradient; quantization independent per entity
    gsum = np.sum(np.where(m[..., None], nom.g_t, 0.0), axis=1)
    total = (np.sum(wmm * esum * esum, axis=(-1, -2)) + np.sum(gsum * gsum * tv, -1)
             + np.sum(np.where(m, var_q, 0.0), -1))
    p_lost = np.where(m, np.clip(1.0 - Pin, 0.0, 1.0), 1.0)
    total = set_total(total, m, p_lost)                   # see EntityErrors.total_mse_mm2
    return EntityErrors("default", L, im.Lpx, im.dL, np.where(m, mean, np.nan), np.where(m, mse, np.nan),
                        np.where(m, np.clip(P, 0.0, 1.0), 0.0), p_lost,
                        total, m, extra={"sd_translation_mm": np.sqrt(nom.var_t)})
