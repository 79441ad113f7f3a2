"""Image-referenced settings (issue 17 item 5): which of the fixture's ArUco markers a candidate
camera pose sees well enough to solve its pose by PnP, and what that pose's uncertainty does to
a length (docs/commissioning.md section 8).

The measurement (controller/measure/engine.py, fiducial_pose.py) finds the markers in each image,
solves cam_T_part from their corners and back-projects the entities with it, so the arm's
positioning error drops out; what is left is the PnP's own error. The planner therefore

- requires of a setting on a cell with ``fiducials`` at least ``min_corners`` marker corners that
  are usable (:func:`usable_markers`): every corner in front of the camera and on the sensor (one
  marker cell clear of its border), the printed face toward the camera and within
  ``max_tilt_deg`` of square on, each marker cell at least ``min_cell_px`` pixels across, no
  point of its quiet zone's outline hidden by the part (ray cast, planner.mesh) or by another
  marker's plate, and in focus: the setting's focus is set for
  its entities (the optimal focus of their depth range, seed 002 eq. (11), 1/D = mean of the
  nearest and farthest 1/z), and every corner's thin-lens blur circle there, c = a d |1/D - 1/z|,
  is at most ``max_blur_cells`` of a marker cell (cv2.aruco reads each cell's majority, and the
  corner refinement's error is carried by the PnP's residual);
- replaces, in the error budget and P, the robot displacement terms by the PnP pose's
  uncertainty propagated to the length (:func:`pnp_length_sd`): the pose covariance
  sigma^2 (J^T J)^-1 of the usable corners at the planned pose (J the projection's Jacobian in
  a small camera-frame motion, sigma ``corner_sd_px``), the same first-order covariance the
  measurement computes from the image (controller/measure/fiducial_pose.py, checked there by
  Monte Carlo), then g C g^T with g the back-projected length's gradient.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.calibration_term import _back_projected_length, _rigid6

BORDER_CELLS = 1.0      # corners at least one marker cell inside the sensor
MAX_TILT_DEG = 65.0     # a marker usable within this of square on (the measurement drops the rest)


@dataclass(frozen=True)
class FiducialLayout:
    """The cell's markers as the planner sees them: ``corners`` (m, 4, 3) in the part frame (the
    printed square's corners, cv2.aruco's order), ``cells`` the squares across a marker (its
    bits + the black border, e.g. 6 for DICT_4X4), the requirement and the corner noise."""

    corners: np.ndarray
    cells: int = 6
    min_corners: int = 8
    corner_sd_px: float = 0.15
    min_cell_px: float = 4.0
    max_tilt_deg: float = MAX_TILT_DEG
    max_blur_cells: float = 0.5
    clear_px: float = 20.0          # an entity's image this far from every marker's (quiet zone included)
    digest: str = ""                # the cell's fiducials section (controller's Fiducials.digest): the plan records it

    @property
    def normals(self) -> np.ndarray:
        """(m, 3) the printed faces' outward normals (part frame)."""
        c = np.asarray(self.corners, float)
        n = np.cross(c[:, 1] - c[:, 0], c[:, 3] - c[:, 0])       # x right, y up: z = x cross y
        out: np.ndarray = -n / np.linalg.norm(n, axis=1, keepdims=True)
        return out


def _cam(T, C) -> np.ndarray:
    """(N, m, 4, 3) the corners C (m, 4, 3) in the frames of the N poses T."""
    out: np.ndarray = np.einsum("nij,mkj->nmki", T[:, :3, :3], C) + T[:, None, None, :3, 3]
    return out


def usable_markers(T, layout: FiducialLayout, camera, *, part=None, entity_depths=None) -> np.ndarray:
    """(N, m) bool: marker m usable from pose T[n] (module doc). ``part``: a planner.mesh.PartMesh
    (occlusion; None: not checked); ``entity_depths`` (N, 2) the nearest and farthest depth (mm)
    of the entities the setting measures (focus; None or nan: not checked)."""
    T = np.asarray(T, float).reshape(-1, 4, 4)
    C = np.asarray(layout.corners, float)
    K = camera.intrinsics()
    Xc = _cam(T, C)                                               # (N, m, 4, 3)
    z = Xc[..., 2]
    front = np.all(z > 1e-3, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([K[0, 0] * Xc[..., 0] / z + K[0, 2], K[1, 1] * Xc[..., 1] / z + K[1, 2]], -1)
    side = np.linalg.norm(uv - np.roll(uv, 1, axis=2), axis=-1)   # (N, m, 4) edge lengths px
    cell_px = np.min(side, axis=-1) / layout.cells
    b = BORDER_CELLS * cell_px[..., None]
    inside = np.all((uv[..., 0] >= b) & (uv[..., 0] <= camera.width_px - 1 - b)
                    & (uv[..., 1] >= b) & (uv[..., 1] <= camera.height_px - 1 - b), axis=-1)
    centre = C.mean(axis=1)                                       # (m, 3)
    eye = np.einsum("nji,nj->ni", T[:, :3, :3], -T[:, :3, 3])     # camera centres, part frame
    view = eye[:, None, :] - centre[None]
    cosang = np.einsum("nmi,mi->nm", view, layout.normals) / np.linalg.norm(view, axis=-1)
    facing = cosang >= math.cos(math.radians(layout.max_tilt_deg))
    ok = front & inside & facing & np.nan_to_num(cell_px >= layout.min_cell_px)
    if entity_depths is not None:
        ok &= _in_focus(z, cell_px, np.asarray(entity_depths, float), camera, layout.max_blur_cells)
    G = _outline_points(layout)                                   # (m, 8, 3) quiet zone's corners, mid-sides
    if ok.any():                                                  # a nearer marker plate in the way
        flat = G.reshape(-1, 3)
        hid = hidden_by_markers(T, layout, flat, flat, samples=1).reshape(T.shape[0], -1, G.shape[1])
        ok &= ~np.any(hid, axis=-1)
    if part is not None and ok.any():
        n_i, m_i = np.nonzero(ok)
        hid = part.occluded(np.repeat(eye[n_i], G.shape[1], axis=0), G[m_i].reshape(-1, 3)).reshape(-1, G.shape[1])
        ok[n_i, m_i] = ~np.any(hid, axis=1)
    return ok


def _in_focus(z, cell_px, depths, camera, max_blur_cells) -> np.ndarray:
    """(N, m): every corner's blur circle at the entities' optimal focus within the limit."""
    f, a = camera.focal_length_mm, camera.aperture_mm
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_D = 0.5 * (1.0 / depths[:, 0] + 1.0 / depths[:, 1])               # seed 002 eq. (11)
        d = 1.0 / (1.0 / f - inv_D)
        c_px = a * d[:, None, None] * np.abs(inv_D[:, None, None] - 1.0 / z) / min(camera.pixel_pitch_mm)
        ok = np.all(c_px <= max_blur_cells * cell_px[..., None], axis=-1)
    return np.where(np.isfinite(inv_D)[:, None], ok, True)


def corner_margin(usable: np.ndarray, layout: FiducialLayout) -> np.ndarray:
    """(N,) the constraint's scaled margin (<= 0 holds): (min_corners - corners) / min_corners."""
    return (layout.min_corners - 4.0 * usable.sum(axis=-1)) / float(layout.min_corners)


def _project(T, X, K) -> np.ndarray:
    Xc = X @ T[:3, :3].T + T[:3, 3]
    return np.c_[K[0, 0] * Xc[:, 0] / Xc[:, 2] + K[0, 2], K[1, 1] * Xc[:, 1] / Xc[:, 2] + K[1, 2]]


def pnp_covariance(cam_T_part, corners, K, sigma_px: float, h: float = 1e-6) -> np.ndarray:
    """(6, 6) covariance of the PnP pose from ``corners`` (n, 3), part frame, each image
    coordinate with sd ``sigma_px``: sigma^2 (J^T J)^-1 over the small motion d (x, y, z mm,
    rotation vector rad) of cam_T_part' = E(d) cam_T_part (camera frame)."""
    T = np.asarray(cam_T_part, float)
    X = np.asarray(corners, float).reshape(-1, 3)
    J = np.zeros((2 * len(X), 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        J[:, i] = (_project(_rigid6(e) @ T, X, K) - _project(_rigid6(-e) @ T, X, K)).ravel() / (2 * h)
    out: np.ndarray = sigma_px ** 2 * np.linalg.inv(J.T @ J)
    return out


def pnp_length_sd(cam_T_part, A, B, K, cov) -> float:
    """sd (object mm) of entity AB's back-projected length from the PnP pose covariance ``cov``
    (:func:`pnp_covariance`): the pixels where the true pose puts the endpoints, back-projected
    with E(d) cam_T_part; g by central differences (steps 1e-3 mm, 1e-6 rad)."""
    T = np.asarray(cam_T_part, float)
    A, B = np.asarray(A, float), np.asarray(B, float)
    if min((T[:3, :3] @ P + T[:3, 3])[2] for P in (A, B)) <= 0:
        return math.nan
    theta = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], 0.0, 0.0, 0.0, 0.0, 0.0])
    uv = _project(T, np.array([A, B]), K)
    g = np.zeros(6)
    for i in range(6):
        e = np.zeros(6)
        e[i] = 1e-3 if i < 3 else 1e-6
        g[i] = (_back_projected_length(theta, _rigid6(e) @ T, uv[0], uv[1], A, B)
                - _back_projected_length(theta, _rigid6(-e) @ T, uv[0], uv[1], A, B)) / (2 * e[i])
    return float(math.sqrt(max(g @ np.asarray(cov, float) @ g, 0.0)))


def setting_pnp_sd(cam_T_part, A, B, layout: FiducialLayout, camera, *, part=None, image_distance_mm=None,
                   entity_depths=None) -> tuple[int, np.ndarray]:
    """(usable corners, (k,) PnP length sd per entity AB (k, 3)) at one setting; sd inf when fewer
    than 4 corners are usable (no pose)."""
    T = np.asarray(cam_T_part, float)
    ok = usable_markers(T[None], layout, camera, part=part,
                        entity_depths=None if entity_depths is None else np.asarray(entity_depths)[None])[0]
    n = 4 * int(ok.sum())
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    if n < 4:
        return n, np.full(len(A), math.inf)
    K = camera.intrinsics(image_distance_mm)
    cov = pnp_covariance(T, np.asarray(layout.corners, float)[ok], K, layout.corner_sd_px)
    return n, np.array([pnp_length_sd(T, a, b, K, cov) for a, b in zip(A, B)])


def hidden_by_markers(T, layout: FiducialLayout, A, B, samples: int = 5) -> np.ndarray:
    """(N, k) bool: some of ``samples`` points along entity AB is hidden from pose T[n] by a
    marker (its printed square and quiet zone: an upright marker plate stands between the camera
    and the part in some views; opaque from both sides)."""
    T = np.asarray(T, float).reshape(-1, 4, 4)
    C = np.asarray(layout.corners, float)
    grow = (layout.cells + 2.0) / layout.cells                     # the quiet zone, one cell a side
    centre = C.mean(axis=1)                                         # (m, 3)
    ex, ey = (C[:, 1] - C[:, 0]) / 2.0, (C[:, 0] - C[:, 3]) / 2.0   # half sides (x right, y up)
    hx, hy = np.linalg.norm(ex, axis=1) * grow, np.linalg.norm(ey, axis=1) * grow
    ux, uy = ex / np.linalg.norm(ex, axis=1)[:, None], ey / np.linalg.norm(ey, axis=1)[:, None]
    n = layout.normals
    s = np.linspace(0.0, 1.0, samples)
    P = np.asarray(A, float)[:, None] + s[None, :, None] * (np.asarray(B, float) - np.asarray(A, float))[:, None]
    eye = np.einsum("nji,nj->ni", T[:, :3, :3], -T[:, :3, 3])      # (N, 3)
    out = np.zeros((T.shape[0], P.shape[0]), bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for m in range(C.shape[0]):
            out |= _cuts(P, eye, centre[m], n[m], ux[m], uy[m], hx[m], hy[m])
    return out


def _cuts(P, eye, centre, n, ux, uy, hx, hy) -> np.ndarray:
    """(N, k): a segment eye[n] -> P[k, s] crosses the rectangle (centre, normal n, half sides hx
    along ux and hy along uy) strictly between its ends, for some s."""
    d = P[None] - eye[:, None, None]
    t = ((centre - eye) @ n)[:, None, None] / (d @ n)
    X = eye[:, None, None] + t[..., None] * d - centre
    cut = (t > 1e-6) & (t < 1.0 - 1e-6) & (np.abs(X @ ux) <= hx) & (np.abs(X @ uy) <= hy)
    out: np.ndarray = np.any(cut, axis=-1)
    return out


def _outline_points(layout: FiducialLayout) -> np.ndarray:
    """(m, 8, 3) the quiet zone's corners and mid-sides: all must be seen (the corner refinement
    reads the black square's sides against the quiet zone)."""
    Q = _quads(layout)
    out: np.ndarray = np.concatenate([Q, 0.5 * (Q + np.roll(Q, -1, axis=1))], axis=1)
    return out


def _quads(layout: FiducialLayout) -> np.ndarray:
    """(m, 4, 3) the markers' outlines with their quiet zone (one cell a side), part frame."""
    C = np.asarray(layout.corners, float)
    centre = C.mean(axis=1, keepdims=True)
    out: np.ndarray = centre + (C - centre) * (layout.cells + 2.0) / layout.cells
    return out


def near_markers(T, layout: FiducialLayout, A, B, camera, clear_px: float, samples: int = 9) -> np.ndarray:
    """(N, k) bool: some of ``samples`` points along entity AB images within ``clear_px`` of a
    marker's outline (quiet zone included): the edge measurement's calipers and corner fits need
    the part's own background next to its edges, not a marker's print."""
    T = np.asarray(T, float).reshape(-1, 4, 4)
    K = camera.intrinsics()
    Q = _cam(T, _quads(layout))                                     # (N, m, 4, 3)
    s = np.linspace(0.0, 1.0, samples)
    A, B = np.asarray(A, float), np.asarray(B, float)
    P = A[:, None] + s[None, :, None] * (B - A)[:, None]            # (k, s, 3)
    Pc = np.einsum("nij,ksj->nksi", T[:, :3, :3], P) + T[:, None, None, :3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.stack([K[0, 0] * Q[..., 0] / Q[..., 2] + K[0, 2], K[1, 1] * Q[..., 1] / Q[..., 2] + K[1, 2]], -1)
        p = np.stack([K[0, 0] * Pc[..., 0] / Pc[..., 2] + K[0, 2], K[1, 1] * Pc[..., 1] / Pc[..., 2] + K[1, 2]], -1)
    front = np.all(Q[..., 2] > 1e-3, axis=-1)                       # (N, m)
    out = np.zeros(Pc.shape[:2], bool)
    for m in range(q.shape[1]):
        a, b = q[:, m], np.roll(q[:, m], -1, axis=1)                 # (N, 4, 2) the outline's sides
        e = b - a
        nrm = np.stack([e[..., 1], -e[..., 0]], -1) / np.linalg.norm(e, axis=-1, keepdims=True)
        orient = np.sign(np.einsum("nei,nei->n", nrm, q[:, m].mean(axis=1)[:, None] - a))   # inward sign
        # signed distance outside each side (> 0 outside); the polygon's (convex) outside distance: their max
        d = np.einsum("nksi,nei->nkse", p, nrm) - np.einsum("nei,nei->ne", a, nrm)[:, None, None]
        out_d = np.max(-orient[:, None, None, None] * d, axis=-1)
        out |= np.any(np.nan_to_num(out_d, nan=np.inf) < clear_px, axis=-1) & front[:, m][:, None]
    return out
