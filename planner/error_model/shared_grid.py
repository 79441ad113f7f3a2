"""Quantization on one pixel grid: both endpoints of an image rounded on the same sensor (a
uniformly random grid phase per axis, shared), as a real sensor does, instead of the
independent phases of seed 000 eqs. 18-20 (docs/references.md)."""
from __future__ import annotations

import numpy as np

from planner.error_model.default_moments import Moments, Nominal
from planner.error_model.frames import Projection

LATTICE_MAX_JITTER_PX = 2.0   # beyond this sd of the length the lattice is sampled at every phase: eq. 19
LATTICE_MAX_OFFSETS = 32      # lattice points per axis side the law is summed over (else eq. 19)
PHI_NODES_FROM_PX = 0.05      # turns moving an axis by less (sd, px) stay a Gaussian per axis
LATTICE_GAUSS_REACH = 5.0     # translation sds a node's lattice points reach beyond its tent
PHI_BUCKETS = (8, 12, 16, 24, 32, 48, 64, 96)   # node counts of the dphi rule in use
PHI_RULE_REACH = 2.7          # the largest |node| of phi_rule up to 96 nodes, in sds (2.62)
TURN_LINEAR_PX = 0.5          # a turn moving an axis by less (sd, px) joins the translations' Gaussian
LATTICE_MAX_LOST = 0.005      # beyond this P(an endpoint lost) the one-grid table replaces the lattice
_CHUNK_ELEMENTS = 2_000_000   # elements of the largest temporary per chunk of pairs (the turned nodes)

def shared_grid_lattice(im: Projection, nom: Nominal, mo: Moments, tv, sd_phi, camera):
    """P, mean and MSE of the length measured on ONE pixel grid (both endpoints rounded on the
    same sensor, a uniformly random grid phase per axis), under the pose error.

    Measured axis lengths are whole pixels: with the image vector's axis length q (px) the
    measurement is n with probability tent(q - n) = max(0, 1 - |q - n|) (seed-notes: a still
    segment gives two values, variance alpha (1 - alpha) r^2). The pose error moves q: the
    rotations about x and y by the moments' Gauss-Hermite nodes (``mo.xym``, exact projection),
    the rotation about the optical axis by the nodes of :func:`phi_rule` (it turns the
    image vector rigidly: both axes move together, the length not at all), and the translations
    (exact gradient) as a Gaussian of sd s per axis, so each axis' lattice law at a node is the
    tent convolved with N(0, s^2): J(y + 1) - 2 J(y) + J(y - 1), J(y) = E[(y + G)_+]. P sums the
    joint lattice probabilities of the lattice lengths hypot(n_x r_x, n_y r_y) within L +- dL.
    Where the turn moves an axis by under TURN_LINEAR_PX, its first order and the translations
    are one Gaussian image motion: its part correlated between the axes by nodes, the rest per
    axis (:func:`_node_rules`, :func:`split_correlated`).
    (Until 2026-12-24 the turn was a Gaussian per axis too, independent between the axes: that
    gave a diagonal image a length jitter it does not have, and P 0.58 where the shared-grid
    Monte Carlo gives 0.994 at seed 000's camera and 0.0003 rad^2.)

    Used where the sd of the length and the spread of the (psi, theta) nodes are at most
    LATTICE_MAX_JITTER_PX (their 5 x 5 rule does not resolve the lattice beyond it) and the
    per-axis law, the turn's motion included, fits in LATTICE_MAX_OFFSETS lattice points
    (``use``); beyond it the length itself samples every phase and the independent-phase law of
    eq. 19 is the limit. (A turn alone does not: it moves the axis lengths, not the length, and
    the shared lattice decides P however far it turns the image.)
    -> (use (N, k) bool, P, mean, mse) with mean and MSE of the length error (mm)."""

    xym, wmm = mo.xym, mo.wmm
    diff, L, dL = im.xa - im.xb, im.L, im.dL
    pitch = np.asarray(camera.pixel_pitch_mm, float)
    d0 = np.nan_to_num(diff)
    dv = np.nan_to_num(xym[..., 0, :] - xym[..., 1, :])              # (N, k, n, n, 2) node image vectors
    Jv = nom.jac_t                                                    # (N, k, 2, 3)
    var_ax = np.einsum("...ij,j,...ij->...i", Jv, tv, Jv) / pitch ** 2
    s_ax = np.sqrt(var_ax)                                            # (N, k, 2)
    # the turn leaves the length alone (radial) but moves each axis by up to |d| x its largest node
    turn_px = PHI_RULE_REACH * sd_phi * np.hypot(d0[..., 0], d0[..., 1])[..., None] / pitch
    spread = np.max(np.abs(np.abs(dv) - np.abs(d0[..., None, None, :])) / pitch, axis=(-2, -3))   # psi, theta
    need = np.ceil(spread + turn_px + 8.5 * s_ax + 2.0)               # lattice offsets to cover, per axis
    L_img = np.maximum(L, 1e-300)
    radial = np.sqrt(np.sum(wmm * (np.hypot(dv[..., 0], dv[..., 1]) - L[..., None, None]) ** 2, axis=(-1, -2))
                     + np.sum((d0 / L_img[..., None]) ** 2 * var_ax * pitch ** 2, -1)) / min(pitch)
    use = ((radial <= LATTICE_MAX_JITTER_PX) & np.all(spread <= LATTICE_MAX_JITTER_PX, axis=-1)
           & np.all(need <= LATTICE_MAX_OFFSETS, axis=-1))
    Pf, mf, m2f = np.zeros(L.size), np.zeros(L.size), np.zeros(L.size)
    flat_use = use.ravel()
    if not flat_use.any():
        return use, Pf.reshape(L.shape), mf.reshape(L.shape), m2f.reshape(L.shape)
    rule, sf, s1, e1 = _node_rules(d0, Jv, tv, var_ax, sd_phi, pitch)
    dvf = dv.reshape((-1,) + dv.shape[2:])                            # (F, n, n, 2)
    # the lattice points a node reaches: its tent (2 per axis) widened by the translations' sd
    K = np.ceil(LATTICE_GAUSS_REACH * np.max(sf, axis=-1)).astype(int)
    for code in np.unique(rule[flat_use]):
        t_r, w_r = phi_rule(abs(int(code))) if abs(code) > 1 else (np.zeros(1), np.ones(1))
        wn = _phi_weights(wmm, w_r)                                    # (n, n*nb)
        for k in np.unique(K[flat_use & (rule == code)]):
            sel_k = np.flatnonzero(flat_use & (rule == code) & (K == k))
            step = max(1, _CHUNK_ELEMENTS // (4 * wn.size))     # the turned node vectors, bounded
            for sel in (sel_k[i:i + step] for i in range(0, sel_k.size, step)):
                if code < -1:                                             # (S, n, n*nb, 2) px per axis
                    q = np.abs(_shifted(dvf[sel] / pitch, s1[sel], e1[sel], t_r))  # no turn
                else:
                    q = np.abs(_turned(dvf[sel], sd_phi * t_r)) / pitch
                _lattice_law(sel, int(k), q, sf, L.ravel(), dL.ravel(), wn, pitch, Pf, mf, m2f)
    P, mean, mse = Pf.reshape(L.shape), mf.reshape(L.shape), m2f.reshape(L.shape)
    return use, np.clip(P, 0.0, 1.0), mean, mse


def _node_rules(d0, Jv, tv, var_ax, sd_phi, pitch):
    """The node rule of each flat pair's lattice law (:func:`shared_grid_lattice`) and the
    per-axis Gaussian sd (px) left at each node -> (rule (F,): n > 1 the turn by
    :func:`phi_rule`'s n nodes, -n the joint image motion's correlated part by n nodes along e1
    (sd s1 px), 1 none; sf (F, 2); s1 (F,); e1 (F, 2)). Until 2026-12-25 the translations were
    a Gaussian per axis, independent between the axes: a change of depth scales both axes
    together, and P came out 0.006 over the shared-grid Monte Carlo at 5 MP and 1e-8 rad^2."""
    # the dphi rule per pair: its node count set by the pair's axis motion (buckets of PHI_BUCKETS);
    # a turn of hundredths of a pixel stays its first order, a Gaussian per axis (exact enough)
    motion = (sd_phi * np.max(np.abs(d0) / pitch, axis=-1)).ravel()
    n_phi = _bucket(np.where(motion > PHI_NODES_FROM_PX, phi_nodes_needed(motion), 1))
    s_first = np.sqrt(var_ax + (sd_phi * d0[..., ::-1] / pitch) ** 2).reshape(-1, 2)
    sf = np.where((n_phi == 1)[:, None], s_first, np.sqrt(var_ax).reshape(-1, 2))
    # a turn of under TURN_LINEAR_PX: its first order and the translations as one Gaussian image
    # motion, whose correlation between the axes (a change of depth scales both together) is
    # its rank-one part by nodes, the rest a Gaussian per axis (:func:`split_correlated`)
    tvec = (sd_phi * np.stack([-d0[..., 1], d0[..., 0]], -1) / pitch).reshape(-1, 2)
    Jp = (Jv / pitch[:, None]).reshape(-1, 2, 3)
    cov = np.einsum("fij,j,fkj->fik", Jp, tv, Jp) + tvec[:, :, None] * tvec[:, None, :]
    r, s_ind = split_correlated(cov)
    s1 = np.hypot(r[:, 0], r[:, 1])
    e1 = r / np.maximum(s1, 1e-300)[:, None]
    n_tr = np.where((motion <= TURN_LINEAR_PX) & (s1 > PHI_NODES_FROM_PX), _bucket(phi_nodes_needed(s1)), 1)
    sf = np.where((n_tr > 1)[:, None], s_ind, sf)
    rule = np.where(n_tr > 1, -n_tr, n_phi)          # > 1: the turn's nodes; < -1: the joint motion's
    return rule, sf, s1, e1


def _lattice_law(sel, K, q, sf, Lf, dLf, wmm, pitch, Pf, mf, m2f):
    """The lattice law of the flat pairs ``sel`` (their node axis lengths q (S, n, m, 2), px;
    node weights wmm (n, m)): at each node, per axis, the lattice points floor(q) - K ..
    floor(q) + K + 1 with the tent convolved with the translations' Gaussian (sd sf, px), the two
    axes independent given the node (their grid phases are). Fills Pf, mf, m2f (P, mean and
    mean square of the length error, mm) at sel. Compiled (shared_grid_kernel.lattice_law_core:
    no (S, n, m, O, O) temporaries); tests/unit/test_shared_grid_kernel.py holds the numpy form."""
    from planner.error_model.shared_grid_kernel import lattice_law_core
    P, m1, m2 = lattice_law_core(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(sf[sel], dtype=float),
                                 np.ascontiguousarray(Lf[sel], dtype=float), np.ascontiguousarray(dLf[sel], dtype=float),
                                 np.ascontiguousarray(wmm, dtype=float), float(pitch[0]), float(pitch[1]), int(K))
    Pf[sel], mf[sel], m2f[sel] = P, m1, m2


def phi_rule(n_phi: int):
    """The rule over the rotation about the optical axis, in sds: n_phi cells of equal
    probability, each node the conditional mean of N(0, 1) in its cell (the mean and the tail
    mass kept; no node spacing wider than a cell). A turn moves the axis lengths across pixel
    boundaries, where the integrand has kinks a pixel apart: the rule's node spacing, not its
    order, decides the error. -> (nodes, weights)."""
    from scipy.special import ndtri
    from scipy.stats import norm
    edges = ndtri(np.linspace(0.0, 1.0, n_phi + 1))
    pdf = norm.pdf(edges)
    return (pdf[:-1] - pdf[1:]) * n_phi, np.full(n_phi, 1.0 / n_phi)


def phi_nodes_needed(motion_px):
    """Nodes of :func:`phi_rule` for a turn that moves an axis length by ``motion_px`` px (sd):
    a node spacing of about 0.08 px in the core, 8 at least, 96 at most (P settles to 0.001 on
    the benchmark's cases by 32 nodes a pixel of motion; 10 a pixel left errors of 0.01).
    Elementwise on an array (int64 array); a scalar gives an int."""
    m = np.nan_to_num(np.asarray(motion_px, float), nan=0.0, posinf=1e9)
    n = np.clip(np.ceil(32.0 * m) + 8, 8, 96).astype(np.int64)
    return int(n) if n.ndim == 0 else n


def _turned(dv, nodes):
    """The node image vectors dv (..., n, n, 2) turned by the rotation about the optical axis
    at ``nodes`` (rad; a rotation about the optical axis turns the image rigidly) ->
    (..., n, n * n_phi, 2), node (i, j, l) at column j * n_phi + l."""
    c, s_ = np.cos(nodes), np.sin(nodes)
    x, y = dv[..., 0, None], dv[..., 1, None]
    out = np.stack([c * x - s_ * y, s_ * x + c * y], -1)              # (..., n, n, n_phi, 2)
    return out.reshape(dv.shape[:-2] + (dv.shape[-2] * nodes.size, 2))


def _shifted(dvp, s, e, nodes):
    """The node image vectors dvp (S, n, n, 2), px, moved along the unit vectors e (S, 2) by
    s (S,) px times ``nodes`` (sds): the translations' principal image motion ->
    (S, n, n * n_t, 2) in :func:`_turned`'s layout."""
    out = dvp[..., None, :] + (s[:, None] * nodes[None, :])[:, None, None, :, None] * e[:, None, None, None, :]
    return out.reshape(dvp.shape[:-2] + (dvp.shape[-2] * nodes.size, 2))


def split_correlated(cov):
    """A 2 x 2 covariance [[a, b], [b, c]] (F, 2, 2) as r r^T + diag(s^2) exactly: r_x^2 =
    |b| sqrt(a / c), r_y^2 = |b| sqrt(c / a) (sign of b), s^2 the rest (>= 0 by Cauchy-Schwarz):
    the per-axis lattice law takes diag(s^2) as it is (independent axes) and the correlated part
    r by nodes along it. -> (r (F, 2), s (F, 2))."""
    a, b, c = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    ok = (a > 0) & (c > 0)
    ratio = np.sqrt(np.where(ok, a, 1.0) / np.where(ok, c, 1.0))
    rx2 = np.where(ok, np.abs(b) * ratio, 0.0)
    ry2 = np.where(ok, np.abs(b) / ratio, 0.0)
    r = np.stack([np.sqrt(rx2), np.sign(b) * np.sqrt(ry2)], -1)
    s = np.sqrt(np.maximum(np.stack([a - rx2, c - ry2], -1), 0.0))
    return r, s


def _bucket(n):
    """Node counts above 1 rounded up to the next of PHI_BUCKETS (1 stays 1)."""
    return np.where(n > 1, np.asarray(PHI_BUCKETS)[np.minimum(np.searchsorted(PHI_BUCKETS, n),
                                                              len(PHI_BUCKETS) - 1)], 1)


def _phi_weights(wmm, w):
    """The (psi, theta) node weights times the dphi rule's w, in :func:`_turned`'s layout."""
    return (wmm[..., None] * w).reshape(wmm.shape[:-1] + (wmm.shape[-1] * w.size,))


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


TABLE_POINTS = 129            # nodes of a one-grid table over eps in [-(dL + reach), dL + reach]


def shared_grid_table(im: Projection, nom: Nominal, mo: Moments, tv, sd_phi, camera, sel):
    """Where the lattice is out of its range or loses endpoints often: the law of the length
    measured on ONE pixel grid given the displaced length, for the nested quadrature's kernel
    (planner.error_model.default_kernel._h), at the flat pairs ``sel``.

    At a displaced length L + eps and image direction beta the measured length is one of the
    four lattice lengths hypot(n_x r_x, n_y r_y) of :func:`shared_grid_atoms` (tent weights).
    The direction is spread by the turn about the optical axis (sd ``sd_phi``) and by the
    rotations about x and y (their Gauss-Hermite nodes' spread): a Gaussian independent of the
    length, integrated by :func:`phi_rule`. The translations move the length by a Gaussian of
    sd sqrt(var_t) (their sideways share only turns the image by microradians): the table is
    convolved with it along eps. The independent-phase kernel (eq. 19) is this law averaged
    over both grid phases, which a turn of a few pixels does not do (it moves the phases
    along a line): P 0.72 against the shared-grid Monte Carlo's 0.77 at 0.003 rad^2 with a
    tolerance of a pixel. -> (tables (S, TABLE_POINTS): P(|measured - L| <= dL) at eps =
    linspace(-R, R), R = dL + reach; reach (S,) mm, the bound of |measured - displaced| the
    kernel's window uses)."""
    pitch = np.asarray(camera.pixel_pitch_mm, float)
    L, dL = im.L.ravel()[sel], im.dL.ravel()[sel]
    d0 = np.nan_to_num(im.xa - im.xb).reshape(-1, 2)[sel]
    dv = np.nan_to_num(mo.xym[..., 0, :] - mo.xym[..., 1, :])
    dv = dv.reshape((-1,) + dv.shape[-3:])[sel]                        # (S, n, n, 2)
    beta0 = np.arctan2(d0[:, 1], d0[:, 0])
    dbeta = np.angle(np.exp(1j * (np.arctan2(dv[..., 1], dv[..., 0]) - beta0[:, None, None])))
    mb = np.sum(mo.wmm * dbeta, axis=(-1, -2))
    sb = np.sqrt(sd_phi ** 2 + np.sum(mo.wmm * (dbeta - mb[:, None, None]) ** 2, axis=(-1, -2)))
    sig_len = np.sqrt(nom.var_t.ravel()[sel])
    reach = np.hypot(*pitch) + 12.0 * sig_len
    R = dL + reach
    t = np.linspace(-1.0, 1.0, TABLE_POINTS)
    out = np.zeros((sel.size, TABLE_POINTS))
    n_b = phi_nodes_needed(sb * L / min(pitch))
    n_b = np.asarray(PHI_BUCKETS)[np.minimum(np.searchsorted(PHI_BUCKETS, n_b), len(PHI_BUCKETS) - 1)]
    from planner.error_model.shared_grid_kernel import table_core   # numba: only where a table is built
    for nb in np.unique(n_b):
        tb, wb = phi_rule(int(nb))
        r = np.flatnonzero(n_b == nb)
        out[r] = table_core(L[r], dL[r], R[r], beta0[r] + mb[r], sb[r], t, tb, wb, float(pitch[0]), float(pitch[1]))
    return np.clip(_translation_blur(out, R, sig_len), 0.0, 1.0), reach


def _translation_blur(tab, R, sd):
    """The tables (S, T) on eps = linspace(-R, R) convolved with N(0, sd^2) along eps (discrete,
    normalised Gaussian weights out to 6 sd; the tables vanish beyond their range)."""
    S, T = tab.shape
    h = 2.0 * R / (T - 1)
    out = tab.copy()
    half = np.minimum(np.ceil(6.0 * sd / h), T - 1).astype(int)
    for k in np.unique(half[sd > 0.5 * h]):
        rows = np.flatnonzero((sd > 0.5 * h) & (half == k))
        z = np.arange(-k, k + 1)[None, :] * (h[rows] / sd[rows])[:, None]
        w = np.exp(-0.5 * z * z)
        w /= np.sum(w, axis=-1, keepdims=True)
        padded = np.pad(tab[rows], ((0, 0), (k, k)))
        win = np.lib.stride_tricks.sliding_window_view(padded, 2 * k + 1, axis=1)   # (s, T, 2k + 1)
        out[rows] = np.einsum("stk,sk->st", win, w)
    return out
