"""The ``montecarlo`` error model, the ground truth: displaced poses drawn (exact rotations,
or the differential motion of seed 000 eqs. 2-3), exact projection, endpoints rounded to the
pixel grid with a random sub-pixel phase (or Gaussian sub-pixel noise), lengths measured;
an endpoint off the sensor or behind the camera is a failed measurement."""
from __future__ import annotations

import numpy as np

from planner.error_model.entity_errors import EntityErrors, set_total
from planner.error_model.frames import displacement_rotation, image_xy, nominal_image, subpixel_sigma


def montecarlo_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, *, rng=None,
                     samples=200_000, motion="exact", chunk=250_000, grid="shared", sigma_px=None):
    """Ground truth by simulation (see module docstring). Per pose, ``samples`` displaced
    poses shared by all entities of that pose (they share the robot's error).

    extra: ``probability_ci`` (N, k, 2) 95 % Wilson interval, ``probability_se``,
    ``probability_no_lost`` (P ignoring the sensor bounds, as the paper does),
    ``samples`` (the lengths errors are not kept; use :func:`montecarlo_samples`).
    """
    rng = np.random.default_rng(rng)
    T, Ca, Cb, xa, xb, L, Lpx, gamma, dL, front, measurable = nominal_image(cam_T_world, A, B, camera, accuracy)
    N, k = L.shape
    hits = np.zeros((N, k))
    hits_nl = np.zeros((N, k))
    lost = np.zeros((N, k))
    s1 = np.zeros((N, k))
    s2 = np.zeros((N, k))
    cnt = np.zeros((N, k))
    tot = np.zeros(N)          # sum over samples of (the set's summed error)^2: eq. (17)'s total
    for n in range(N):
        done = 0
        while done < samples:
            m = min(chunk, samples - done)
            sg = None if sigma_px is None else np.broadcast_to(np.asarray(sigma_px, float), (N, k))[n]
            eps, ok, okfront = montecarlo_samples(Ca[n], Cb[n], L[n], camera, pose_error, noise, rng, m, motion,
                                                  grid=grid, sigma_px=sg)
            within = np.abs(eps) <= dL[n]
            hits[n] += np.sum(within & ok, axis=0)
            hits_nl[n] += np.sum(within & okfront, axis=0)
            lost[n] += np.sum(~ok, axis=0)
            e = np.where(okfront, eps, 0.0)
            s1[n] += e.sum(0)
            s2[n] += (e * e).sum(0)
            cnt[n] += okfront.sum(0)
            tot[n] += np.sum(np.sum(e, axis=1) ** 2)
            done += m
    P = hits / samples
    z = 1.959963984540054
    den = 1 + z * z / samples
    centre = (P + z * z / (2 * samples)) / den
    half = z * np.sqrt(P * (1 - P) / samples + z * z / (4 * samples * samples)) / den
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(measurable & (cnt > 0), s1 / cnt, np.nan)
        mse = np.where(measurable & (cnt > 0), s2 / cnt, np.nan)
    P = np.where(measurable, P, 0.0)
    p_lost = np.where(measurable, lost / samples, 1.0)
    total = set_total(tot / samples, measurable, p_lost)   # see EntityErrors.total_mse_mm2
    return EntityErrors("montecarlo", L, Lpx, dL, mean, mse, P, p_lost,
                        total, measurable,
                        extra={"probability_ci": np.stack([centre - half, centre + half], -1),
                               "probability_se": np.sqrt(P * (1 - P) / samples),
                               "probability_no_lost": np.where(measurable, hits_nl / samples, 0.0),
                               "samples": samples, "motion": motion, "grid": grid})


def montecarlo_samples(Ca, Cb, L, camera, pose_error, noise, rng, samples, motion="exact", *,
                       grid="shared", sigma_px=None):
    """Draw ``samples`` displaced measurements of k entities seen from one pose.

    Ca, Cb (k, 3) seed frame; L (k,) nominal image length. Returns (eps (S, k) length
    error in mm, ok (S, k) both endpoints on the sensor and in front, okfront (S, k) in
    front only). Quantization (pixel model): every endpoint coordinate rounded to the pixel
    grid; ``grid="shared"`` (default, a real sensor): one uniform random grid phase per
    sample and axis for every endpoint of the image; ``"independent"``: an independent phase
    per endpoint, the assumption of seed 000 eqs. 18-20. Or Gaussian noise (subpixel / edge
    models: ``sigma_px`` per entity (k,) or the model's own).
    """
    if grid not in ("shared", "independent"):
        raise ValueError(f"grid must be 'shared' or 'independent', got {grid!r}")
    d = camera.d
    sd = np.sqrt(np.concatenate([pose_error.rotation_var_rad2, pose_error.translation_var_mm2]))
    xi = rng.standard_normal((samples, 6)) * sd
    R = displacement_rotation(xi, motion)                  # (S, 3, 3)
    t = xi[:, None, 3:6]
    pa = np.einsum("sij,kj->ski", R, Ca) + t               # (S, k, 3)
    pb = np.einsum("sij,kj->ski", R, Cb) + t
    xa, xb = image_xy(pa, d), image_xy(pb, d)
    hx, hy = camera.half_extent_mm
    okfront = (pa[..., 2] > d) & (pb[..., 2] > d)
    inside = lambda p: (np.abs(p[..., 0]) <= hx) & (np.abs(p[..., 1]) <= hy)
    ok = okfront & inside(xa) & inside(xb)
    pitch = np.asarray(camera.pixel_pitch_mm)
    if noise.model == "pixel":
        shared = rng.random((samples, 1, 2)) if grid == "shared" else None

        def measure(p):
            q = p / pitch
            phase = shared if shared is not None else rng.random(q.shape)
            return (np.round(q + phase) - phase) * pitch
    else:
        sg = np.broadcast_to(np.asarray(subpixel_sigma(noise, sigma_px), float), (Ca.shape[0],))[None, :, None]

        def measure(p):
            return p + rng.standard_normal(p.shape) * sg * pitch
    ma, mb = measure(np.nan_to_num(xa)), measure(np.nan_to_num(xb))
    dd = ma - mb
    eps = np.hypot(dd[..., 0], dd[..., 1]) - L
    return eps, ok, okfront
