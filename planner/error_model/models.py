"""Error models: the probability that a line's measured image length is within tolerance.

Three models, one interface (:func:`evaluate`):

``paper``       seed 000 eqs. (1)-(23) and (32)-(40) as the paper intends, with the slips
                listed in ../shared/seed-notes.md corrected (and flagged where they are).
                First order, Gaussian displacement; ignores lost endpoints.
``montecarlo``  ground truth: displaced poses drawn (exact rotations, or the differential
                motion of eqs. 2-3), exact projection, endpoints rounded to the pixel grid
                with a random sub-pixel phase (or Gaussian sub-pixel noise), lengths
                measured; an endpoint off the sensor or behind the camera is a failed
                measurement.
``default``     all orders in the rotations, exact sensor boundaries, exact quantization
                kernel, by nested quadrature (see :func:`default_model`).

Frames: poses come in as OpenCV ``cam_T_world``. The error model works in the seed camera
frame ``C = X_cam + (0, 0, d)`` (origin at the image-plane centre, pinhole at C3 = d),
because the seeds apply the positioning error there (seed 000 eq. 3: the rotation pivots
about the camera position t, the image-plane centre). Image coordinates are OpenCV's
non-inverted ``x = d C1/(C3 - d)``, ``y = d C2/(C3 - d)`` (seed 000's u, v with the sign
flipped; lengths and length errors are identical).

Pose-error vector order everywhere: ``xi = (dpsi, dtheta, dphi, dx, dy, dz)`` (rotations
about the camera x, y, z axes, then translations), as in seed 000 eq. (7).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


from planner.camera import CameraModel
from planner.geometry import apply, rx as _rx, ry as _ry, rz as _rz
from planner.model import MeasurementNoise, PoseError
from planner.error_model.default_kernel import batch_probability
from planner.error_model.quantization import (cf_quantization, quantization_variance_pixel,
                                  quantization_variance_subpixel, quantization_widths)

MODELS = ("default", "paper", "montecarlo")
_MIN_LENGTH_PX = 1.0   # an image shorter than a pixel cannot be measured: P = 0


@dataclass
class EntityErrors:
    """Per pose (N) and entity (k). Lengths in mm on the sensor."""

    model: str
    image_length_mm: np.ndarray     # (N, k) nominal image length L
    image_length_px: np.ndarray     # (N, k)
    dL_mm: np.ndarray               # (N, k) tolerance on the image length, (1 - accuracy) L (eq. 40)
    mean_mm: np.ndarray             # (N, k) mean length error (NaN where not measurable)
    mse_mm2: np.ndarray             # (N, k) mean squared length error (NaN where not measurable)
    probability: np.ndarray         # (N, k) P(|eps| <= dL), failed measurements count against it
    p_lost: np.ndarray              # (N, k) P(an endpoint leaves the sensor or goes behind the camera)
    total_mse_mm2: np.ndarray       # (N,)  eq. (17) + (22) + (23) for the set
    measurable: np.ndarray          # (N, k) bool: in front of the camera and at least a pixel long
    extra: dict = field(default_factory=dict)


# ----------------------------------------------------------------- helpers


def seed_frame(cam_T_world, X, d):
    """Seed-frame coordinates C = X_cam + (0, 0, d). cam_T_world (N,4,4), X (k,3) -> (N,k,3)."""
    Xc = apply(np.asarray(cam_T_world, float)[:, None], np.asarray(X, float)[None])
    return Xc + np.array([0.0, 0.0, d])


def image_xy(C, d):
    """Image mm (OpenCV orientation) of seed-frame points; NaN behind the pinhole. (...,3) -> (...,2)."""
    den = C[..., 2] - d
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > 0, d / den, np.nan)
    return C[..., :2] * s[..., None]


def displacement_rotation(xi, motion="exact"):
    """The rotation part of a positioning error in the camera frame. xi (..., 6) -> (..., 3, 3).

    ``differential``: I + [omega]x with omega = (dpsi, dtheta, dphi): seed 000 eq. (2), the
    form the paper propagates (not orthonormal). ``exact``: Rz(dphi) Ry(dtheta) Rx(dpsi),
    the seeds' rotation order, equal to the differential form to first order.
    """
    xi = np.asarray(xi, float)
    if motion == "differential":
        w = xi[..., :3]
        o = np.zeros(w.shape[:-1])
        I = np.eye(3)
        skew = np.stack([np.stack([o, -w[..., 2], w[..., 1]], -1),
                         np.stack([w[..., 2], o, -w[..., 0]], -1),
                         np.stack([-w[..., 1], w[..., 0], o], -1)], -2)
        return I + skew
    if motion == "exact":
        return _rz(xi[..., 2]) @ _ry(xi[..., 1]) @ _rx(xi[..., 0])
    raise ValueError(f"motion must be 'exact' or 'differential', got {motion!r}")


def displaced(C, xi, motion="exact"):
    """seed 000 eq. (3): C' = (I + Delta) C, i.e. dR C + dt, in the camera frame.
    C (..., 3), xi (..., 6) broadcastable -> (..., 3)."""
    R = displacement_rotation(xi, motion)
    return np.einsum("...ij,...j->...i", R, C) + np.asarray(xi, float)[..., 3:6]


def _prepare(cam_T_world, A, B, camera, accuracy):
    T = np.asarray(cam_T_world, float)
    if T.shape == (4, 4):
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"cam_T_world must be (4,4) or (N,4,4), got {T.shape}")
    A = np.asarray(A, float).reshape(-1, 3)
    B = np.asarray(B, float).reshape(-1, 3)
    if A.shape != B.shape:
        raise ValueError(f"A and B must have the same shape, got {A.shape} and {B.shape}")
    acc = np.asarray(accuracy, float)
    if not np.all((0.0 < acc) & (acc < 1.0)):
        raise ValueError(f"accuracy must be in (0, 1), got {accuracy}")
    d = camera.d
    Ca, Cb = seed_frame(T, A, d), seed_frame(T, B, d)
    xa, xb = image_xy(Ca, d), image_xy(Cb, d)
    diff = xa - xb
    L = np.hypot(diff[..., 0], diff[..., 1])
    pitch = np.asarray(camera.pixel_pitch_mm)
    Lpx = np.hypot(diff[..., 0] / pitch[0], diff[..., 1] / pitch[1])
    front = (Ca[..., 2] > d) & (Cb[..., 2] > d)
    measurable = front & (np.nan_to_num(Lpx) >= _MIN_LENGTH_PX)
    L = np.where(front, L, 0.0)
    Lpx = np.where(front, Lpx, 0.0)
    gamma = np.arctan2(np.nan_to_num(diff[..., 1]), np.nan_to_num(diff[..., 0]))
    dL = np.broadcast_to((1.0 - acc) * L, L.shape).copy()   # seed 000 eq. (40); acc scalar or per entity
    return T, Ca, Cb, xa, xb, L, Lpx, gamma, dL, front, measurable


def _sigma(noise, sigma_px):
    """The sub-pixel sd per endpoint coordinate: the caller's per (N, k) values (the ``edge``
    model's Cramer-Rao sd, planner.error_model.measurement_noise) or the model's own."""
    return noise.sigma_px if sigma_px is None else np.asarray(sigma_px, float)


def image_lengths_px(cam_T_world, A, B, camera) -> np.ndarray:
    """Nominal image length (px) of k entities from N poses (0 behind the camera). -> (N, k)."""
    return _prepare(cam_T_world, A, B, camera, 0.5)[6]


LATTICE_MAX_JITTER_PX = 2.0   # beyond this sd of the length the lattice is sampled at every phase: eq. 19
LATTICE_MAX_OFFSETS = 32      # lattice points per axis side the law is summed over (else eq. 19)


def shared_grid_lattice(xym, diff, L, dL, wmm, Ca_, Cb_, xa0, xb0, jac_t, tv, sd_phi, camera):
    """P, mean and MSE of the length measured on ONE pixel grid (both endpoints rounded on the
    same sensor, a uniformly random grid phase per axis), under the pose error.

    Measured axis lengths are whole pixels: with the image vector's axis length q (px) the
    measurement is n with probability tent(q - n) = max(0, 1 - |q - n|) (seed-notes: a still
    segment gives two values, variance alpha (1 - alpha) r^2). The pose error moves q: the
    rotations about x and y by the moments' Gauss-Hermite nodes (``xym``, exact projection),
    the translations (exact gradient) and the rotation about the optical axis (which turns the
    vector) as a Gaussian of sd s per axis, so each axis' lattice law is the tent convolved with
    N(0, s^2): J(y + 1) - 2 J(y) + J(y - 1), J(y) = E[(y + G)_+]. P sums the joint lattice
    probabilities of the lattice lengths hypot(n_x r_x, n_y r_y) within L +- dL.

    Used where the sd of the length and the spread of the Gauss-Hermite nodes (rotations about
    x and y) are at most LATTICE_MAX_JITTER_PX and the per-axis law fits
    in LATTICE_MAX_OFFSETS lattice points (``use``); beyond it every phase is sampled and the
    independent-phase law of eq. 19 is the limit.
    -> (use (N, k) bool, P, mean, mse) with mean and MSE of the length error (mm)."""
    from planner.error_model.quantization import _iterated_normal_cdf

    pitch = np.asarray(camera.pixel_pitch_mm, float)
    dv = xym[..., 0, :] - xym[..., 1, :]                              # (N, k, n, n, 2) node image vectors
    q = np.abs(np.nan_to_num(dv)) / pitch                             # px per axis
    Jv = jac_t(Ca_, xa0) - jac_t(Cb_, xb0)                            # (N, k, 2, 3)
    var_ax = np.einsum("...ij,j,...ij->...i", Jv, tv, Jv) / pitch ** 2
    d0 = np.nan_to_num(diff)
    var_ax = var_ax + (sd_phi ** 2) * (d0[..., ::-1] / pitch) ** 2     # the image turned by dphi
    s_ax = np.sqrt(var_ax)                                            # (N, k, 2)
    spread = np.max(np.abs(q - np.abs(d0[..., None, None, :]) / pitch), axis=(-2, -3))   # node spread (px)
    need = np.ceil(spread + 8.5 * s_ax + 2.0)                         # lattice offsets to cover, per axis
    L_img = np.maximum(L, 1e-300)
    radial = np.sqrt(np.sum(wmm * (np.hypot(np.nan_to_num(dv[..., 0]), np.nan_to_num(dv[..., 1]))
                                   - L[..., None, None]) ** 2, axis=(-1, -2))
                     + np.sum((d0 / L_img[..., None]) ** 2 * var_ax * pitch ** 2, -1)) / min(pitch)
    use = ((radial <= LATTICE_MAX_JITTER_PX) & np.all(spread <= LATTICE_MAX_JITTER_PX, axis=-1)
           & np.all(need <= LATTICE_MAX_OFFSETS, axis=-1))
    P = np.zeros(L.shape)
    mean = np.zeros(L.shape)
    mse = np.zeros(L.shape)
    if not np.any(use):
        return use, P, mean, mse
    # pairs in buckets of the lattice reach they need (the cost goes with its square)
    flat_use = use.ravel()
    reach = np.max(need, axis=-1).ravel()
    qf = q.reshape((-1,) + q.shape[2:])                               # (F, n, n, 2)
    sf = s_ax.reshape(-1, 2)
    cf = np.floor(np.abs(d0) / pitch).reshape(-1, 2)
    Lf, dLf = L.ravel(), dL.ravel()
    Pf, mf, m2f = np.zeros(L.size), np.zeros(L.size), np.zeros(L.size)
    lo = 0
    for W in (4, 8, 16, LATTICE_MAX_OFFSETS):
        sel = np.flatnonzero(flat_use & (reach > lo) & (reach <= W))
        lo = W
        if sel.size == 0:
            continue
        off = np.arange(-W, W + 1)                                    # lattice offsets around the nominal
        n_ax = cf[sel][..., None] + off                               # (S, 2, M)
        # J at q - n for n = c - W - 1 .. c + W + 1 once: J(y + 1), J(y), J(y - 1) are its shifts
        ext = cf[sel][..., None] + np.arange(-W - 1, W + 2)           # (S, 2, M + 2)
        y = qf[sel][..., None] - ext[:, None, None, :, :]             # (S, n, n, 2, M + 2)
        Jy = _iterated_normal_cdf(y, np.broadcast_to(sf[sel][:, None, None, :, None], y.shape), 1)
        tent = Jy[..., :-2] - 2.0 * Jy[..., 1:-1] + Jy[..., 2:]       # y + 1, y, y - 1 for n = c + off
        # the two axes move together at a node: sum the joint law node by node
        joint = np.einsum("ab,sabi,sabj->sij", wmm, tent[..., 0, :], tent[..., 1, :], optimize=True)
        Lat = np.hypot(n_ax[:, 0, :, None] * pitch[0], n_ax[:, 1, None, :] * pitch[1])   # (S, M, M)
        err = Lat - Lf[sel, None, None]
        inside = np.abs(err) <= dLf[sel, None, None]
        Pf[sel] = np.sum(joint * inside, axis=(-1, -2))
        mf[sel] = np.sum(joint * err, axis=(-1, -2))
        m2f[sel] = np.sum(joint * err * err, axis=(-1, -2))
    P, mean, mse = Pf.reshape(L.shape), mf.reshape(L.shape), m2f.reshape(L.shape)
    return use, np.clip(P, 0.0, 1.0), mean, mse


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
        var_q = np.broadcast_to(quantization_variance_subpixel(gamma, rx_, ry_, _sigma(noise, sigma_px)),
                                np.shape(gamma))
        sig2 = extra_var + var_q
    return np.sqrt(sig2), widths, var_q


def shared_grid_atoms(diff_mm, camera):
    """The length error of whole-pixel localisation on ONE pixel grid (both endpoints rounded
    on the same sensor), for a fixed segment: its four values and their probabilities.

    diff_mm (..., 2): image vector a - b (mm). Per axis the projected length is n + alpha px;
    with a uniformly random grid phase shared by both endpoints the measured length is n px
    with probability 1 - alpha and n + 1 px with probability alpha (seed-notes: two-valued,
    variance alpha (1 - alpha) r^2, against the independent-phase r^2 / 6 of seed 000 eq. 20).
    The two axes have independent phases. -> (atoms (..., 4) mm: measured length - true
    length, exact (hypot of the measured axis lengths); weights (..., 4))."""
    pitch = np.asarray(camera.pixel_pitch_mm, float)
    q = np.abs(np.asarray(diff_mm, float)) / pitch                 # (..., 2) px per axis
    n = np.floor(q)
    alpha = q - n
    L = np.hypot(diff_mm[..., 0], diff_mm[..., 1])
    atoms, weights = [], []
    for ex in (0, 1):
        for ey in (0, 1):
            wx = alpha[..., 0] if ex else 1.0 - alpha[..., 0]
            wy = alpha[..., 1] if ey else 1.0 - alpha[..., 1]
            atoms.append(np.hypot((n[..., 0] + ex) * pitch[0], (n[..., 1] + ey) * pitch[1]) - L)
            weights.append(wx * wy)
    return np.stack(atoms, -1), np.stack(weights, -1)


# ------------------------------------------------------------- paper model


def paper_lambdas(C, f):
    """seed 000 eq. (8): coefficients of zeta, xi, chi (eq. 9) on (dpsi, dtheta, dphi, dx, dy, dz, 1).

    Corrected: lambda20 = -(f - C3) (the paper prints f - C3; only the negative makes
    zeta/chi equal u' - u of eq. 6 exactly, ../shared/seed-notes.md).
    C (..., 3) seed frame; f the projection distance. Returns (..., 3, 7) for (zeta, xi, chi).
    Signs follow the paper's inverted image u = f C1/(f - C3).
    """
    C1, C2, C3 = C[..., 0], C[..., 1], C[..., 2]
    g = f - C3
    z = np.zeros_like(C1)
    zeta = np.stack([f * C1 * C2, f * (g * C3 - C1 ** 2), f * C2 * (C3 - f), f * g, z, f * C1, z], -1)
    xi = np.stack([f * (C2 ** 2 - g * C3), -f * C1 * C2, f * C1 * g, z, f * g, f * C2, z], -1)
    chi = np.stack([-C2 * g, C1 * g, z, z, z, -g, g ** 2], -1)   # lambda20 corrected to -(f - C3)
    return np.stack([zeta, xi, chi], -2)


def paper_point_moments(C, f, cov6):
    """seed 000 eqs. (7)-(10) for one endpoint: the linear map and mean of (eps_du, eps_dv).

    The ratio x/y (eq. 9) about (0, eta_y) to second order (eq. 10): mean
    -Cov(x, y)/eta_y^2, and the Jacobian J_div = (1/eta_y, -eta_x/eta_y^2 = 0).
    Note: eq. (10)'s variance sigma_x^2/eta_y^2 is first order; the paper's sentence that
    the chain "is equivalent to a second order Taylor series" is not right
    (../shared/seed-notes.md).
    Returns (a (..., 2, 6): d(eps_du, eps_dv)/d xi, mean (..., 2)), in the paper's u, v.
    """
    lam = paper_lambdas(C, f)
    J6 = lam[..., :6]                   # (..., 3, 6): d(zeta, xi, chi)/d xi  (J_6)
    eta_y = lam[..., 2, 6]              # lambda21 = (f - C3)^2, the mean of chi
    cov = np.einsum("...ia,ab,...jb->...ij", J6, cov6, J6)       # C_div = J6 C6 J6^T
    mean = -cov[..., :2, 2] / eta_y[..., None] ** 2               # eq. (10)
    a = J6[..., :2, :] / eta_y[..., None, None]                  # J_div J6
    return a, mean


def paper_entity_moments(Ca, Cb, f, cov6):
    """seed 000 eqs. (11)-(15) per entity: eps_d ~= eps_dx cos(gamma) + eps_dy sin(gamma).

    Corrected eq. (11): eps_dx = eps_du1 - eps_du2 (the paper prints eps_dv1 - eps_dv2 on
    both lines). gamma from eq. (13) on the nominal image. Returns (a (..., 6) the linear
    coefficients of eps_d on xi, M_d (...), gamma (...)), keeping the dependence on the
    shared pose error so eq. (17) can sum over entities with their covariances.
    """
    aa, ma = paper_point_moments(Ca, f, cov6)
    ab, mb = paper_point_moments(Cb, f, cov6)
    ua = f * Ca[..., :2] / (f - Ca[..., 2:3])
    ub = f * Cb[..., :2] / (f - Cb[..., 2:3])
    gamma = np.arctan2(ua[..., 1] - ub[..., 1], ua[..., 0] - ub[..., 0])   # eq. (13)
    cg, sg = np.cos(gamma), np.sin(gamma)
    a = cg[..., None] * (aa[..., 0, :] - ab[..., 0, :]) + sg[..., None] * (aa[..., 1, :] - ab[..., 1, :])
    M = cg * (ma[..., 0] - mb[..., 0]) + sg * (ma[..., 1] - mb[..., 1])    # eqs. (12), (15)
    return a, M, gamma


def paper_total_mse(a, M, var_q, cov6):
    """seed 000 eqs. (16)-(17), (21)-(23): MSE of the summed error of the k entities.

    a (N, k, 6), M (N, k), var_q (N, k). sigma^2 = sum_ij C_d_ij + sum_j var_q_j,
    eta = sum_j M_j; E[eps^2] = sigma^2 + eta^2.
    """
    s = a.sum(axis=-2)                                       # sum of linear maps
    var_d = np.einsum("...a,ab,...b->...", s, cov6, s)       # sum over all i, j of C_d
    return var_d + np.sum(var_q, -1) + np.sum(M, -1) ** 2


def cf_displacement(omega, eta, var):
    """seed 000 eq. (36): Gaussian characteristic function exp(j w eta - w^2 sigma^2 / 2)."""
    return np.exp(1j * omega * eta - 0.5 * omega * omega * var)


def probability_within_cf(dL, eta, var_d, gamma, rx, ry, var_g=0.0, pixel=True, tol=1e-9):
    """seed 000 eq. (34): P(|eps| <= dL) = (1/pi) int Phi(w) sin(w dL)/w dw, with
    Phi = eq. (36) x eq. (38) (eq. 39), integrated numerically.

    Folded to (2/pi) int_0^inf Re Phi(w) sin(w dL)/w dw and summed by the trapezoid rule,
    which is spectrally accurate here: the step h makes the aliasing period 2 pi / h
    twice the error's support plus dL (so aliased mass is below ~1e-20), and the upper
    limit is where the integrand's envelope (Gaussian, or the 1/w^2 decay of each
    triangular factor) leaves less than ``tol`` of tail; sin(w dL)/w -> dL and the
    triangular CF are evaluated in sinc form so w -> 0 and tiny widths are exact.
    ``var_g`` is extra Gaussian variance (the sub-pixel noise model, pixel=False).
    All arguments broadcast; returns P with their shape.
    """
    dL, eta, var_d, gamma, var_g = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                                          (dL, eta, var_d, gamma, var_g)))
    shape = dL.shape
    dL, eta, var, gamma = dL.ravel(), eta.ravel(), (var_d + var_g).ravel(), gamma.ravel()
    sig = np.sqrt(np.maximum(var, 0.0))
    w1 = rx * np.abs(np.cos(gamma)) if pixel else np.zeros_like(gamma)
    w2 = ry * np.abs(np.sin(gamma)) if pixel else np.zeros_like(gamma)
    support = np.abs(eta) + 12.0 * sig + w1 + w2
    h = np.pi / (dL + support + 1e-300)
    om_g = np.where(sig > 0, np.sqrt(2.0 * np.log(1.0 / tol)) / np.maximum(sig, 1e-300), np.inf)
    big = np.maximum(w1, w2)
    small = np.minimum(w1, w2)
    with np.errstate(divide="ignore"):
        om_q2 = np.where(small > 1e-3 * big, (4.0 / (tol * small ** 2 * big ** 2)) ** 0.25, np.inf)
        om_q1 = np.where(big > 0, np.sqrt(2.0 / (tol * 1e2)) / big, np.inf)
    om_max = np.minimum(om_g, np.minimum(om_q2, om_q1))
    n = np.where(np.isfinite(om_max), np.ceil(om_max / h), 1).astype(np.int64)
    n = np.clip(n, 16, 400_000)
    out = np.empty_like(dL)
    order = np.argsort(n)
    budget = 4_000_000
    i = 0
    while i < len(order):
        nmax = n[order[i]]
        j = i
        while j < len(order) and (j - i + 1) * max(nmax, n[order[j]]) <= budget:
            nmax = max(nmax, n[order[j]])
            j += 1
        j = max(j, i + 1)
        idx = order[i:j]
        k = np.arange(nmax + 1)[None, :]
        hw = h[idx, None]
        om = k * hw
        valid = k <= n[idx, None]
        phi = (np.cos(om * eta[idx, None]) * np.exp(-0.5 * om * om * var[idx, None])
               * cf_quantization(om, gamma[idx, None], rx, ry) if pixel else
               np.cos(om * eta[idx, None]) * np.exp(-0.5 * om * om * var[idx, None]))
        g = phi * dL[idx, None] * np.sinc(om * dL[idx, None] / np.pi)   # sin(w dL)/w, exact at 0
        g = np.where(valid, g, 0.0)
        g[:, 0] *= 0.5
        out[idx] = (2.0 / np.pi) * hw[:, 0] * g.sum(axis=1)
        i = j
    return np.clip(out, 0.0, 1.0).reshape(shape)


def paper_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, sigma_px=None):
    """seed 000's model: eqs. (1)-(23) for the moments, eq. (34) with (36)-(39) for P.

    The pixel model here is the paper's: an independent random sub-pixel phase per endpoint
    (eqs. 18-20, 37-38), as printed; the default and Monte Carlo models put both endpoints on
    one pixel grid (:func:`shared_grid_atoms`)."""
    T, Ca, Cb, xa, xb, L, Lpx, gamma, dL, front, measurable = _prepare(cam_T_world, A, B, camera, accuracy)
    cov6 = pose_error.covariance6
    f = camera.d
    a, M, gamma_p = paper_entity_moments(Ca, Cb, f, cov6)
    var_d = np.einsum("...a,ab,...b->...", a, cov6, a)
    rx_, ry_ = camera.pixel_pitch_mm
    if noise.model == "pixel":
        var_q = quantization_variance_pixel(gamma_p, rx_, ry_)           # eq. (20)
        var_g = 0.0
    else:
        var_q = quantization_variance_subpixel(gamma_p, rx_, ry_, _sigma(noise, sigma_px))
        var_g = var_q
    P = probability_within_cf(dL, M, var_d, gamma_p, rx_, ry_, var_g=var_g, pixel=noise.model == "pixel")
    mse = var_d + M ** 2 + var_q                                         # eq. (23) per entity
    m = measurable
    total = paper_total_mse(np.where(m[..., None], a, 0.0), np.where(m, M, 0.0), np.where(m, var_q, 0.0), cov6)
    return EntityErrors("paper", L, Lpx, dL, np.where(m, M, np.nan), np.where(m, mse, np.nan),
                        np.where(m, P, 0.0), np.full(L.shape, np.nan), total, m,
                        extra={"sd_displacement_mm": np.sqrt(var_d), "var_quantization_mm2": var_q})


# ---------------------------------------------------------- Monte Carlo model


def montecarlo_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, *, rng=None,
                     samples=200_000, motion="exact", chunk=250_000, grid="shared", sigma_px=None):
    """Ground truth by simulation (see module docstring). Per pose, ``samples`` displaced
    poses shared by all entities of that pose (they share the robot's error).

    extra: ``probability_ci`` (N, k, 2) 95 % Wilson interval, ``probability_se``,
    ``probability_no_lost`` (P ignoring the sensor bounds, as the paper does),
    ``samples`` (the lengths errors are not kept; use :func:`montecarlo_samples`).
    """
    rng = np.random.default_rng(rng)
    T, Ca, Cb, xa, xb, L, Lpx, gamma, dL, front, measurable = _prepare(cam_T_world, A, B, camera, accuracy)
    N, k = L.shape
    hits = np.zeros((N, k))
    hits_nl = np.zeros((N, k))
    lost = np.zeros((N, k))
    s1 = np.zeros((N, k))
    s2 = np.zeros((N, k))
    cnt = np.zeros((N, k))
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
    total = np.full(N, np.nan)
    return EntityErrors("montecarlo", L, Lpx, dL, mean, mse, P, np.where(measurable, lost / samples, 1.0),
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
        sg = np.broadcast_to(np.asarray(_sigma(noise, sigma_px), float), (Ca.shape[0],))[None, :, None]

        def measure(p):
            return p + rng.standard_normal(p.shape) * sg * pitch
    ma, mb = measure(np.nan_to_num(xa)), measure(np.nan_to_num(xb))
    dd = ma - mb
    eps = np.hypot(dd[..., 0], dd[..., 1]) - L
    return eps, ok, okfront


# ------------------------------------------------------------- default model

_GH_CACHE: dict = {}


def _gauss_hermite(n):
    if ("h", n) not in _GH_CACHE:
        x, w = np.polynomial.hermite_e.hermegauss(n)
        _GH_CACHE[("h", n)] = (x, w / w.sum())
    return _GH_CACHE[("h", n)]


def _gauss_legendre(n):
    if ("l", n) not in _GH_CACHE:
        _GH_CACHE[("l", n)] = np.polynomial.legendre.leggauss(n)
    return _GH_CACHE[("l", n)]


def _gauss_legendre_table(n_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre rules of 1..n_max-1 nodes as two (n_max, n_max) arrays: row n holds
    the n-node rule's nodes / weights in its first n entries."""
    if ("t", n_max) not in _GH_CACHE:
        X = np.zeros((n_max, n_max))
        Wt = np.zeros((n_max, n_max))
        for n in range(1, n_max):
            X[n, :n], Wt[n, :n] = np.polynomial.legendre.leggauss(n)
        _GH_CACHE[("t", n_max)] = (X, Wt)
    return _GH_CACHE[("t", n_max)]


def default_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, *, n_z=3, n_x=10, n_y=6,
                  n_moments=5, window=6.0, n_scan=9, n_xs=5, n_xp=5, kappa=2.0, n_bisect=5, grid="shared",
                  sigma_px=None):
    """The shipped error model: all orders in the rotations, exact sensor boundaries,
    exact quantization kernel.

    Method (why: ../shared/seed-notes.md lists what the paper model misses at seed 001's
    rotation variance — second-order length terms, skew, lost endpoints; Monte Carlo is
    exact but needs ~10^5 samples for 0.005; a sampling rule on fixed nodes cannot resolve
    the sensor boundary, a discontinuity. So the boundary is solved in closed form and the
    smooth remainder integrated by Gauss rules):

    - The rotations (Rz(dphi) Ry(dtheta) Rx(dpsi), as the Monte Carlo) are integrated
      exactly by nested quadrature: dphi (about the optical axis) by Gauss-Hermite; for
      each dphi node the dpsi range in which all endpoints can stay on the sensor, and for
      each dpsi node the exact dtheta interval in which they do, are solved in closed form
      (each sensor side gives A cos + B sin <= K in the innermost angle,
      ``_interval`` in planner/error_model/default_kernel.py); both are integrated by Gauss-Legendre,
      dtheta on the probability scale (u = Phi(angle/sigma)) with its |eps| = dL crossings
      located, dpsi on a tempered one (v = Phi(angle/(kappa sigma))) split where the inner
      integrand's structure changes (``n_xs`` scan nodes, ``n_bisect`` halvings, at least
      ``n_xp`` nodes a piece; see ``_outer``: one plain rule overstated P by 0.01 at an
      optimised pose). The displaced length is computed exactly at every node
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
    for name, v, lo in (("n_z", n_z, 1), ("n_x", n_x, 1), ("n_y", n_y, 1), ("n_moments", n_moments, 1),
                        ("n_scan", n_scan, 2), ("n_xs", n_xs, 1), ("n_xp", n_xp, 1), ("n_bisect", n_bisect, 0)):
        if int(v) != v or v < lo:
            raise ValueError(f"default model: {name} must be an integer >= {lo}, got {v!r}")
    if not (kappa >= 1.0 and np.isfinite(kappa)) or not (window > 0 and np.isfinite(window)):
        raise ValueError(f"default model: kappa must be >= 1 and window > 0, got {kappa!r}, {window!r}")
    T, Ca, Cb, xa, xb, L, Lpx, gamma, dL, front, measurable = _prepare(cam_T_world, A, B, camera, accuracy)
    d = camera.d
    hx, hy = camera.half_extent_mm
    sr = np.sqrt(np.asarray(pose_error.rotation_var_rad2, float))
    sx, sy, sz = [max(s, 1e-12) for s in sr]
    tv = np.asarray(pose_error.translation_var_mm2, float)
    Ca_ = np.where(front[..., None], Ca, np.array([0.0, 0.0, d + 1.0]))
    Cb_ = np.where(front[..., None], Cb, np.array([0.0, 0.0, d + 1.0]))

    # translation gradient of the length at the nominal pose (exact derivative of the projection)
    def jac_t(C, xy):
        den = C[..., 2] - d
        J = np.zeros(C.shape[:-1] + (2, 3))
        J[..., 0, 0] = d / den
        J[..., 1, 1] = d / den
        J[..., 0, 2] = -xy[..., 0] / den
        J[..., 1, 2] = -xy[..., 1] / den
        return J
    xa0, xb0 = image_xy(Ca_, d), image_xy(Cb_, d)
    diff0 = xa0 - xb0
    L0 = np.hypot(diff0[..., 0], diff0[..., 1])
    u = diff0 / np.maximum(L0, 1e-300)[..., None]
    g_t = np.einsum("...i,...ij->...j", u, jac_t(Ca_, xa0) - jac_t(Cb_, xb0))
    var_t = np.sum(g_t * g_t * tv, -1)
    if grid not in ("shared", "independent"):
        raise ValueError(f"grid must be 'shared' or 'independent', got {grid!r}")
    sigK, widths, var_q = _kernel(gamma, camera, noise, var_t, sigma_px)

    # ---- moments of the displacement error (lost endpoints ignored, as the paper defines the MSE)
    pts = np.stack([Ca_, Cb_], axis=-2)                       # (N, k, 2, 3)
    tm, wm = _gauss_hermite(n_moments)
    axm = sr[0] * tm
    aym = sr[1] * tm
    Rm = _ry(aym)[None, :] @ _rx(axm)[:, None]                # (n, n, 3, 3)
    Pm = np.einsum("abij,...pj->...abpi", Rm, pts)            # (N, k, n, n, 2, 3)
    xym = image_xy(Pm, d)
    Lm = np.hypot(xym[..., 0, 0] - xym[..., 1, 0], xym[..., 0, 1] - xym[..., 1, 1])
    em = np.nan_to_num(Lm - L[..., None, None])
    wmm = wm[:, None] * wm[None, :]
    mean_d = np.sum(wmm * em, axis=(-1, -2))
    var_d = np.maximum(np.sum(wmm * em * em, axis=(-1, -2)) - mean_d ** 2, 0.0)

    # ---- quantization on one pixel grid (pixel model, grid "shared"): see shared_grid_lattice
    lattice = None
    if noise.model == "pixel" and grid == "shared":
        lattice = shared_grid_lattice(xym, xa - xb, L, dL, wmm, Ca_, Cb_, xa0, xb0, jac_t, tv, sr[2], camera)
    runs = [(np.zeros(L.shape), np.ones(L.shape), sigK, widths)]
    # ---- nested quadrature for P (compiled loop, planner/error_model/default_kernel.py)
    tz, wz = _gauss_hermite(n_z)
    gly, glwy = _gauss_legendre(n_y)
    if pose_error.rotation_var_rad2[2] <= 0:
        tz, wz = np.zeros(1), np.ones(1)
    flat = L.size
    P = np.zeros(L.shape)
    for shift, weight, sig_run, w_run in runs:
        Pf, Pinf = batch_probability(
            np.ascontiguousarray(Ca_.reshape(flat, 3)), np.ascontiguousarray(Cb_.reshape(flat, 3)),
            (L - shift).ravel().astype(float), dL.ravel().astype(float), measurable.ravel(), float(d),
            float(hx), float(hy), sx, sy, sz, tz, wz, int(n_x), gly, glwy, float(window),
            np.ascontiguousarray(np.broadcast_to(sig_run, L.shape)).ravel(),
            np.ascontiguousarray(w_run[..., 0]).ravel(), np.ascontiguousarray(w_run[..., 2]).ravel(), int(n_scan),
            int(n_xp), *_gauss_legendre_table(max(32, n_x + 1)), int(n_xs), float(kappa), int(n_bisect))
        P += weight * Pf.reshape(L.shape)
    Pin = Pinf.reshape(L.shape)
    mean = mean_d
    mse = np.sum(wmm * em * em, axis=(-1, -2)) + var_t + var_q
    if lattice is not None:
        use, P_lat, mean_lat, mse_lat = lattice
        # on the lattice the robot's error only moves the odds between neighbouring lattice
        # lengths; lost endpoints (the nested quadrature's sensor sides) are taken as independent
        P = np.where(use, P_lat * np.clip(Pin, 0.0, 1.0), P)
        mean = np.where(use, mean_lat, mean)
        mse = np.where(use, mse_lat, mse)
        var_q = np.where(use, np.maximum(mse_lat - mean_lat ** 2 - (var_d + var_t), 0.0), var_q)
    m = measurable
    # total for the set (eq. 17 style, summing the errors of all entities): needs the
    # cross-moments; the entities share the rotation nodes, so sum the node errors first.
    esum = np.sum(np.where(m[..., None, None], em, 0.0), axis=1)   # (N, n, n)
    # translations: summed linear gradient; quantization independent per entity
    gsum = np.sum(np.where(m[..., None], g_t, 0.0), axis=1)
    total = (np.sum(wmm * esum * esum, axis=(-1, -2)) + np.sum(gsum * gsum * tv, -1)
             + np.sum(np.where(m, var_q, 0.0), -1))
    return EntityErrors("default", L, Lpx, dL, np.where(m, mean, np.nan), np.where(m, mse, np.nan),
                        np.where(m, np.clip(P, 0.0, 1.0), 0.0), np.where(m, np.clip(1.0 - Pin, 0.0, 1.0), 1.0),
                        total, m, extra={"sd_translation_mm": np.sqrt(var_t)})


# --------------------------------------------------------------- interface


def evaluate(cam_T_world, A, B, camera: CameraModel, pose_error: PoseError, noise: MeasurementNoise,
             accuracy: float, model: str = "default", rng=None, sigma_px=None, **kw) -> EntityErrors:
    """Evaluate an error model for N poses x k entities. See the module docstring.

    cam_T_world (N, 4, 4) or (4, 4) OpenCV; A, B (k, 3) entity endpoints in the same world
    frame (mm). accuracy: a number, or per entity (k,) / per pose and entity (N, k) (the
    tolerance basis: ``Recipe.accuracy_for``); dL = (1 - accuracy) x image length.
    sigma_px: sub-pixel sd per endpoint coordinate, broadcastable to (N, k), for the
    subpixel / edge noise models (the edge model's per-setting bound); default the model's.
    Returns :class:`EntityErrors`.
    """
    if sigma_px is not None and noise.model == "pixel":
        raise ValueError("sigma_px: only for the subpixel and edge measurement-noise models")
    if model == "default":
        return default_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, sigma_px=sigma_px, **kw)
    if model == "paper":
        return paper_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, sigma_px=sigma_px)
    if model == "montecarlo":
        return montecarlo_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, rng=rng,
                                sigma_px=sigma_px, **kw)
    raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
