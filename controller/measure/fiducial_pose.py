"""The camera pose of one image from the fixture's fiducials (issue 17 item 5, image-referenced
measurement): the ArUco markers of the cell's ``fiducials`` section (drivers/fiducial_schema.py)
are found in the image, their corners' known part-frame positions and image positions give
cam_T_part by PnP (cv2.solvePnP, refined by cv2.solvePnPRefineLM), and its covariance from the
Jacobian of the reprojection: cov = s^2 (J^T J)^-1 over (rvec, tvec), J = d(corner pixels) /
d(rvec, tvec) from cv2.projectPoints, s the corner sd (given, or the residual's
sqrt(sum r^2 / (2N - 6))). A length is then back-projected with that pose instead of the planned
one (controller/measure/edges.py back_project_to_line), so the arm's positioning error, which moves
the camera, the markers and the part's image alike, drops out; what is left is the PnP's own
error, whose effect on a length :func:`length_sd_from_pose` gives (first order, full covariance).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import cv2
import numpy as np

from common.transforms import matrix_from_pose6
from controller.measure.edges import back_project_to_line
from planner.fiducial_view import MAX_TILT_DEG


@dataclass(frozen=True)
class Marker:
    id: int
    size_mm: float
    part_T_marker: np.ndarray          # (4, 4): origin at the centre, z out of the printed face

    def corners_part(self) -> np.ndarray:
        """(4, 3) the corners in the part frame in cv2.aruco's order (top-left, top-right,
        bottom-right, bottom-left of the printed image)."""
        s = self.size_mm / 2.0
        local = np.array([[-s, s, 0.0, 1.0], [s, s, 0.0, 1.0], [s, -s, 0.0, 1.0], [-s, -s, 0.0, 1.0]])
        out: np.ndarray = (self.part_T_marker @ local.T).T[:, :3]
        return out


@dataclass(frozen=True)
class Fiducials:
    dictionary: str
    markers: tuple[Marker, ...]
    min_corners: int = 8               # fewer found in an image: too few (``on_too_few``)
    on_too_few: str = "fail"           # fail: the setting's entities fail; reported_pose: back-project
                                       # with the arm's pose, flagged in each entity's quality
    corner_sd_px: float = 0.15         # the planner's corner noise (the measurement uses the residual's)

    @classmethod
    def from_section(cls, section: dict) -> "Fiducials":
        """From the cell config's validated ``fiducials`` section (``CellConfig.raw``)."""
        return cls(str(section.get("dictionary", "DICT_4X4_50")),
                   tuple(Marker(int(m["id"]), float(m["size_mm"]), matrix_from_pose6(m["pose"]))
                         for m in section["markers"]),
                   int(section.get("min_corners", 8)), str(section.get("on_too_few", "fail")),
                   float(section.get("corner_sd_px", 0.15)))

    def layout(self):
        """The markers as the planner takes them (planner/fiducial_view.py FiducialLayout)."""
        from planner.fiducial_view import FiducialLayout

        return FiducialLayout(np.array([m.corners_part() for m in self.markers]),
                              cells=int(self.aruco_dictionary().markerSize) + 2, min_corners=self.min_corners,
                              corner_sd_px=self.corner_sd_px, digest=self.digest())

    def digest(self) -> str:
        """'sha256:' + 32 hex of the layout a plan's settings and budget hold for: the dictionary,
        each marker's id, size and pose (rounded to 1e-9), min_corners, on_too_few, corner_sd_px.
        The plan records it (``model.fiducials_digest``); `viper run` and `viper study` refuse a
        plan on a cell whose markers differ (controller/run_setup.py check_plan_fiducials)."""
        import hashlib
        import json

        doc = {"dictionary": self.dictionary, "min_corners": self.min_corners, "on_too_few": self.on_too_few,
               "corner_sd_px": self.corner_sd_px,
               "markers": [[m.id, m.size_mm, np.round(np.asarray(m.part_T_marker, float), 9).tolist()]
                           for m in self.markers]}
        return "sha256:" + hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]

    def aruco_dictionary(self) -> Any:
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))


@dataclass(frozen=True)
class FiducialPose:
    cam_T_part: np.ndarray             # (4, 4)
    cov: np.ndarray                    # (6, 6) of (rvec, tvec) (rad, mm), OpenCV's parameters of cam_T_part
    corners: int                       # corners used
    markers: tuple[int, ...]           # their ids
    rms_px: float                      # reprojection RMS
    sigma_px: float                    # the corner sd the covariance was scaled with


def detect_markers(image: np.ndarray, fiducials: Fiducials) -> dict[int, np.ndarray]:
    """id -> (4, 2) sub-pixel corners of the configured markers found in an 8-bit image."""
    image = np.asarray(image)
    if image.ndim == 3:
        image = image.mean(axis=2)
    if image.dtype != np.uint8:                  # 12-bit or float: scaled to 8 bits for cv2.aruco
        image = cv2.normalize(image.astype(np.float32), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(fiducials.aruco_dictionary(), params)
    corners, ids, _ = det.detectMarkers(image)
    known = {m.id for m in fiducials.markers}
    if ids is None:
        return {}
    cells = int(fiducials.aruco_dictionary().markerSize) + 2
    return {int(i): refine_corners(image, np.asarray(c, float).reshape(4, 2), cells)
            for c, i in zip(corners, ids.ravel()) if int(i) in known}


EDGE_WINDOW_PX = 4.0    # the gradient centroid's least half window about the step (px)
WINDOW_SD = 3.5         # its half window in the step's blur sd (estimated from the profile)
CENTROID_PASSES = 4     # the window re-centred on the centroid this often


def _crossings(t, profs, level, near) -> np.ndarray:
    """(n,) each profile's crossing (n, len(t)) of ``level`` (n,) upward, linear between samples,
    nearest ``near`` (n,); nan where none."""
    a, b = profs[:, :-1], profs[:, 1:]
    up = (a < level[:, None]) & (b >= level[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        x = t[:-1] + (level[:, None] - a) / (b - a) * (t[1:] - t[:-1])
    x = np.where(up, x, np.nan)
    d = np.where(up, np.abs(x - near[:, None]), np.inf)
    k = np.argmin(d, axis=1)
    out: np.ndarray = x[np.arange(len(x)), k]
    return out


def step_positions(t, profs) -> np.ndarray:
    """(n,) the position along ``t`` of the dark-to-bright step in each profile (n, len(t)), nan
    when there is none: the centroid of the profile's signed gradient within a window about the
    step, re-centred on the centroid CENTROID_PASSES times; half window WINDOW_SD blur sd's (the sd
    from the 25-75 % crossings, 1.349 sd apart for a Gaussian-blurred step), at least
    EDGE_WINDOW_PX, inside the profile. A symmetric gradient's centroid in a window centred on it is
    its centre, the step, whatever the blur; a fixed 4 px window centred on the 50 % crossing's
    sample cut a blur of sd 3 px unevenly and put rendered corners 0.07-0.12 px off (0.2-0.8 px at
    sd 6 px)."""
    t = np.asarray(t, float)
    profs = np.atleast_2d(np.asarray(profs, float))
    lo, hi = profs[:, :3].mean(axis=1), profs[:, -3:].mean(axis=1)
    c = _crossings(t, profs, 0.5 * (lo + hi), np.zeros(len(profs)))
    ok = (hi - lo >= 20.0) & np.isfinite(c)                      # a black-to-white step here
    c = np.where(ok, c, 0.0)
    q1 = _crossings(t, profs, lo + 0.25 * (hi - lo), c)
    q3 = _crossings(t, profs, lo + 0.75 * (hi - lo), c)
    sd = np.where(np.isfinite(q1) & np.isfinite(q3) & (q3 > q1), (q3 - q1) / 1.349, 0.0)
    tm, g = 0.5 * (t[1:] + t[:-1]), np.diff(profs, axis=1)        # signed: the noise adds no bias
    for _ in range(CENTROID_PASSES):
        half = np.minimum(np.maximum(WINDOW_SD * sd, EDGE_WINDOW_PX), np.minimum(t[-1], -t[0]) - np.abs(c))
        w = np.where(np.abs(tm[None] - c[:, None]) <= half[:, None], g, 0.0)
        total = w.sum(axis=1)
        ok &= (half > 0) & (total > 0)
        c = np.where(ok, (w @ tm) / np.where(total > 0, total, 1.0), 0.0)
    out: np.ndarray = np.where(ok, c, np.nan)
    return out


def step_position(t, prof) -> float | None:
    """:func:`step_positions` of one profile; None when it has no step."""
    c = float(step_positions(t, prof)[0])
    return None if np.isnan(c) else c


SAMPLE_SPACING_PX = 2.0  # the side's profiles this far apart (at least 21 of them)


def _edge_line(image, p, q, centre, cell_px: float, n_samples: int | None = None):
    """(point, unit direction) of the black square's side from p to q: at ``n_samples`` along its
    middle 60 % (default one every SAMPLE_SPACING_PX, at least 21: a blurred step's wider window
    takes more noise, more profiles average it), the step's position across it
    (:func:`step_positions`; the profile within 0.8 of a cell: the black border inside, the white
    quiet zone outside; exact for a step area-sampled by the pixels and blurred by any symmetric
    kernel, where the 50 % crossing of the interpolated profile is off by up to 0.1 px with the
    edge's phase), then a total-least-squares line. None when too few are found."""
    from scipy.ndimage import map_coordinates

    u = (q - p) / np.linalg.norm(q - p)
    n = np.array([-u[1], u[0]])
    if n @ ((p + q) / 2 - centre) < 0:
        n = -n                                                   # outward, toward the quiet zone
    w = 0.8 * cell_px
    t = np.arange(-w, w + 1e-9, 0.25)
    if n_samples is None:
        n_samples = max(21, int(0.6 * float(np.linalg.norm(q - p)) / SAMPLE_SPACING_PX))
    c0 = p[None] + np.linspace(0.2, 0.8, n_samples)[:, None] * (q - p)[None]      # (n, 2)
    xy = c0[:, None] + t[None, :, None] * n                                       # (n, len(t), 2)
    profs = map_coordinates(image, [xy[..., 1].ravel(), xy[..., 0].ravel()], order=1,
                            mode="nearest").reshape(len(c0), len(t))
    sp = step_positions(t, profs)
    found = np.isfinite(sp)
    if found.sum() < 5:
        return None
    P = c0[found] + sp[found, None] * n[None]
    m = P.mean(axis=0)
    d = np.linalg.svd(P - m)[2][0]
    return m, d


def refine_corners(image, corners: np.ndarray, cells: int) -> np.ndarray:
    """(4, 2) the marker's corners as the intersections of its four sides' fitted edge lines
    (:func:`_edge_line`): a blurred corner's intensity saddle sits inside the true corner (the
    cv2.aruco sub-pixel refinement measured 0.1-0.2 px inward on rendered markers, a scale bias of
    the PnP), a straight edge's gradient centroid does not move under a symmetric blur. The detector's
    corners where a side cannot be fitted."""
    img = np.asarray(image, np.float32)
    c = np.asarray(corners, float)
    centre = c.mean(axis=0)
    cell_px = float(np.min(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1))) / cells
    if cell_px < 3.0:
        return c
    lines = [_edge_line(img, c[k], c[(k + 1) % 4], centre, cell_px) for k in range(4)]
    out = c.copy()
    for k in range(4):                        # corner k joins side k-1 (from k-1 to k) and side k
        a, b = lines[k - 1], lines[k]
        if a is None or b is None:
            continue
        M = np.c_[a[1], -b[1]]
        if abs(np.linalg.det(M)) < 1e-6:
            continue
        s_ = np.linalg.solve(M, b[0] - a[0])
        out[k] = a[0] + s_[0] * a[1]
    return out


def _rigid(rvec, tvec) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, float).reshape(3, 1))[0]
    T[:3, 3] = np.asarray(tvec, float).ravel()
    return T


def solve_pose(obj: np.ndarray, img: np.ndarray, K: np.ndarray, dist: np.ndarray | None = None, *,
               guess: np.ndarray | None = None, sigma_px: float | None = None) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(cam_T_part, cov (6, 6) of (rvec, tvec), rms px, sigma px) from N >= 4 corner
    correspondences (module doc). ``guess``: the expected pose (the planned one), the start of
    the iteration (a planar set seen nearly square on has two close minima)."""
    obj = np.asarray(obj, np.float64).reshape(-1, 3)
    img = np.asarray(img, np.float64).reshape(-1, 2)
    if len(obj) < 4:
        raise ValueError(f"{len(obj)} fiducial corners: PnP needs at least 4")
    dist = np.zeros(5) if dist is None else np.asarray(dist, float)
    if guess is None:
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_SQPNP)
    else:
        G = np.asarray(guess, float)
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, cv2.Rodrigues(G[:3, :3])[0], G[:3, 3].reshape(3, 1).copy(),
                                      useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise ValueError("PnP failed on the fiducial corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    proj, jac = cv2.projectPoints(obj, rvec, tvec, K, dist)
    r = (proj.reshape(-1, 2) - img).ravel()
    rms = float(np.sqrt(np.mean(np.sum(r.reshape(-1, 2) ** 2, axis=1))))
    dof = max(2 * len(obj) - 6, 1)
    s = float(np.sqrt(r @ r / dof)) if sigma_px is None else float(sigma_px)
    J = jac[:, :6]
    cov = s * s * np.linalg.inv(J.T @ J)
    return _rigid(rvec, tvec), cov, rms, s


def fiducial_pose(image: np.ndarray, fiducials: Fiducials, K: np.ndarray, dist: np.ndarray | None = None, *,
                  guess: np.ndarray | None = None, min_corners: int = 8,
                  sigma_px: float | None = None, outlier_px: float = 0.5) -> FiducialPose:
    """The camera pose of one image from the configured markers it shows; ValueError naming how
    many corners were found when fewer than ``min_corners``. A marker whose corners reproject
    worse than ``outlier_px`` (RMS) and 4 x the median marker's is dropped and the pose solved
    again, as long as ``min_corners`` remain (a marker partly hidden or printed over: its corners
    are wrong together). First, when ``min_corners`` remain without them, the markers seen more than
    MAX_TILT_DEG off square on at the solved pose are dropped: the planner counts only the others
    (planner/fiducial_view.py), and cv2.aruco finds some beyond it whose corners are off by 1-2 px
    (the fiducial cell's plates at 79 deg: a PnP residual of 1.3 px against 0.05-0.1 px)."""
    found = detect_markers(image, fiducials)
    by_id = {m.id: m for m in fiducials.markers}
    ids = tuple(sorted(found))
    tilt_checked = False
    while True:
        if 4 * len(ids) < min_corners:
            raise ValueError(f"{4 * len(ids)} fiducial corners found (markers {list(ids)}), need >= {min_corners}")
        obj = np.concatenate([by_id[i].corners_part() for i in ids])
        img = np.concatenate([found[i] for i in ids])
        T, cov, rms, s = solve_pose(obj, img, K, dist, guess=guess, sigma_px=sigma_px)
        if not tilt_checked:
            tilt_checked = True
            keep = tuple(i for i in ids if _tilt_deg(T, by_id[i]) <= MAX_TILT_DEG)
            if len(keep) < len(ids) and 4 * len(keep) >= min_corners:
                ids = keep
                continue
        rvec = cv2.Rodrigues(T[:3, :3])[0]
        r = (cv2.projectPoints(obj, rvec, T[:3, 3], K, dist)[0].reshape(-1, 2) - img).reshape(len(ids), 4, 2)
        per = np.sqrt(np.mean(np.sum(r * r, axis=-1), axis=-1))
        worst = int(np.argmax(per))
        if per[worst] <= max(outlier_px, 4.0 * float(np.median(per))) or 4 * (len(ids) - 1) < min_corners:
            return FiducialPose(T, cov, len(obj), ids, rms, s)
        ids = ids[:worst] + ids[worst + 1:]


def _tilt_deg(cam_T_part: np.ndarray, marker: Marker) -> float:
    """The angle (deg) between a marker's printed face normal and its line of sight at the pose."""
    c = cam_T_part[:3, :3] @ marker.corners_part().mean(axis=0) + cam_T_part[:3, 3]
    n = cam_T_part[:3, :3] @ marker.part_T_marker[:3, 2]
    cos = float(-(n @ c) / np.linalg.norm(c))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def back_projected_length(uv_a, uv_b, K: np.ndarray, cam_T_part: np.ndarray, A, B) -> float:
    """The length between the back-projections of (undistorted) pixels uv_a, uv_b onto the CAD
    line AB at ``cam_T_part`` (the measurement's rule, controller/measure/edges.py)."""
    Xa, _ = back_project_to_line(uv_a, K, cam_T_part, A, B)
    Xb, _ = back_project_to_line(uv_b, K, cam_T_part, A, B)
    if Xa is None or Xb is None:
        return float("nan")
    return float(np.linalg.norm(np.asarray(Xb) - np.asarray(Xa)))


def length_sd_from_pose(pose: FiducialPose, uv_a, uv_b, K: np.ndarray, A, B, step: Sequence[float] = (1e-6, 1e-3)) -> float:
    """sd (mm) of the back-projected length from the pose's covariance: g cov g^T, g the central
    differences of the length over (rvec, tvec) (steps: rad, mm)."""
    T = pose.cam_T_part
    rvec = cv2.Rodrigues(T[:3, :3])[0].ravel()
    p0 = np.r_[rvec, T[:3, 3]]
    g = np.zeros(6)
    for i in range(6):
        h = step[0] if i < 3 else step[1]
        up, dn = p0.copy(), p0.copy()
        up[i] += h
        dn[i] -= h
        g[i] = (back_projected_length(uv_a, uv_b, K, _rigid(up[:3], up[3:]), A, B)
                - back_projected_length(uv_a, uv_b, K, _rigid(dn[:3], dn[3:]), A, B)) / (2 * h)
    return float(np.sqrt(max(g @ pose.cov @ g, 0.0)))
