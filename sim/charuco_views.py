"""Simulated images of a ChArUco target for camera calibration, with a known camera.

Each view places the board (common.charuco.Target) at a random pose in front of a pinhole
camera with intrinsics ``K`` and OpenCV distortion ``dist`` (k1, k2, p1, p2[, k3]) and
renders it exactly: for every output pixel the distorted normalised coordinate is undistorted
(cv2.undistortPoints), the sight ray is intersected with the board plane and the board image
is sampled there, at ``supersample`` x ``supersample`` sub-pixels averaged (the sensor's
pixel area). Then Gaussian blur (the lens) and Gaussian noise in DN (the sensor), 8-bit.

Poses: the board centre projects to a random image position (so the views cover the whole
image), at a random distance for which the board spans ``fill`` of the image width, tilted
up to ``max_tilt_deg`` about a random in-plane axis and rolled at random.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from common.charuco import Target


@dataclass(frozen=True)
class View:
    name: str
    image: np.ndarray           # (h, w) uint8
    cam_T_board: np.ndarray     # (4, 4) the true pose


def board_pose(target: Target, K: np.ndarray, size: tuple[int, int], rng: np.random.Generator,
               fill: tuple[float, float] = (0.35, 0.7), max_tilt_deg: float = 40.0,
               centre_box: tuple[float, float, float, float] | None = None) -> np.ndarray:
    """A random cam_T_board with the board in front of the camera (see module doc);
    ``centre_box`` (u0, u1, v0, v1, fractions of the image) confines where its centre lands."""
    w, h = size
    bw, bh = target.size_mm
    frac = rng.uniform(*fill)
    z = K[0, 0] * bw / (frac * w)                               # distance for that fill
    tilt = np.radians(rng.uniform(10.0, max_tilt_deg))
    axis = rng.uniform(0, 2 * np.pi)
    R = (Rotation.from_rotvec(tilt * np.array([np.cos(axis), np.sin(axis), 0.0]))
         * Rotation.from_euler("z", rng.uniform(-np.pi, np.pi))).as_matrix()
    margin = 0.25 * frac
    u0, u1, v0, v1 = centre_box or (margin, 1 - margin, margin, 1 - margin)
    u = rng.uniform(w * u0, w * u1)
    v = rng.uniform(h * v0, h * v1)
    ray = np.linalg.solve(K, [u, v, 1.0])
    centre = np.array([bw / 2, bh / 2, 0.0])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = z * ray - R @ centre
    return T


def undistorted_rays(K: np.ndarray, dist: np.ndarray, size: tuple[int, int], supersample: int) -> np.ndarray:
    """(h s * w s, 3) sight rays (x, y, 1) of every sub-pixel centre: pose independent, so
    computed once per camera and reused for every view."""
    w, h = size
    s = supersample
    uu, vv = np.meshgrid((np.arange(w * s) + 0.5) / s - 0.5, (np.arange(h * s) + 0.5) / s - 0.5)
    pts = np.stack([uu.ravel(), vv.ravel()], -1).astype(np.float64)[:, None, :]
    und = cv2.undistortPoints(pts, K, dist, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12))
    x = und.reshape(-1, 2)
    rays: np.ndarray = np.c_[x, np.ones(len(x))]
    return rays


def render_view(target: Target, cam_T_board: np.ndarray, K: np.ndarray, dist: np.ndarray, size: tuple[int, int],
                rng: np.random.Generator, *, noise_dn: float = 1.0, blur_px: float = 0.6, supersample: int = 3,
                px_per_mm: float = 20.0, background: float = 110.0, rays: np.ndarray | None = None,
                board: np.ndarray | None = None) -> np.ndarray:
    """One 8-bit image of the board at ``cam_T_board`` (see module doc); ``rays``: from
    :func:`undistorted_rays` for this camera and ``supersample``, ``board``: the target's
    image at ``px_per_mm`` as float32 (each computed here if not given; a series of views
    computes them once)."""
    w, h = size
    s = supersample
    if rays is None:
        rays = undistorted_rays(K, dist, size, s)
    if board is None:
        board = target.image(px_per_mm).astype(np.float32)
    R, t = cam_T_board[:3, :3], cam_T_board[:3, 3]
    # ray r = (x, y, 1) meets the board plane z_board = 0 at lambda r, lambda = n.t / n.r with
    # n = R e3; in board coordinates X = R^T (lambda r - t), component-wise for speed
    x, y = rays[:, 0], rays[:, 1]
    n = R[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (n @ t) / (n[0] * x + n[1] * y + n[2])
    front = np.isfinite(lam) & (lam > 0)
    Rt = R.T @ t
    maps = []
    for j in (0, 1):
        Xj = lam * (R[0, j] * x + R[1, j] * y + R[2, j]) - Rt[j]
        maps.append(np.where(front, Xj * px_per_mm - 0.5, -1e6).astype(np.float32).reshape(h * s, w * s))
    mx, my = maps
    img = cv2.remap(board, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=background)
    img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)      # pixel area
    img = 30.0 + img * (200.0 / 255.0)                              # black 30 DN, white 230 DN
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)
    img = img + rng.normal(0.0, noise_dn, img.shape)
    out: np.ndarray = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return out


def render_views(target: Target, K: np.ndarray, dist: np.ndarray, size: tuple[int, int], n_views: int,
                 seed: int = 0, **kw) -> list[View]:
    """``n_views`` views at random poses (see :func:`board_pose`, :func:`render_view`)."""
    rng = np.random.default_rng(seed)
    pose_kw = {k: kw.pop(k) for k in ("fill", "max_tilt_deg", "centre_box") if k in kw}
    kw["rays"] = undistorted_rays(K, dist, size, kw.get("supersample", 3))
    kw["board"] = target.image(kw.get("px_per_mm", 20.0)).astype(np.float32)
    views = []
    for i in range(n_views):
        T = board_pose(target, K, size, rng, **pose_kw)
        views.append(View(f"view_{i:03d}", render_view(target, T, K, dist, size, rng, **kw), T))
    return views


def camera_matrix(focal_length_mm: float, pixel_pitch_mm: tuple[float, float], size: tuple[int, int],
                  principal_offset_px: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """K of a pinhole camera: f / pitch in px, principal point at the image centre (+ offset)."""
    w, h = size
    return np.array([[focal_length_mm / pixel_pitch_mm[0], 0.0, (w - 1) / 2 + principal_offset_px[0]],
                     [0.0, focal_length_mm / pixel_pitch_mm[1], (h - 1) / 2 + principal_offset_px[1]],
                     [0.0, 0.0, 1.0]])


def wire_calibration(cell, cell_cfg, *, target: Target, fixture_T_target: np.ndarray, seed: int | None = None) -> dict:
    """``viper calibrate hand-eye`` / ``robot`` on a cell whose camera is ``sim`` (entry point
    ``viper.sim_cell``): the camera is replaced by one rendering ``target``, placed on the fixture at
    ``fixture_T_target``, from the arm's true pose, with the cell's true hand-eye and fixture
    (sim.sim_cell.true_frames) and the true lens (camera.sim principal_offset_px, distortion); image
    noise camera.sim.noise_dn drawn from camera.sim.seed (or ``seed``).
    Returns the truth: tcp_T_cam, base_T_part, base_T_target (4 x 4, mm), distortion; each frame's
    meta has the true cam_T_target and K."""
    from common.transforms import invert, matrix_from_pose6
    from sim.sim_camera import SimCamera
    from sim.sim_cell import _true_pose_source, true_frames

    cam, sim = cell_cfg.camera, cell_cfg.camera.sim
    size = (cam.intrinsics.width_px, cam.intrinsics.height_px)
    f, pitch = float(cam.intrinsics.focal_length_mm), tuple(cam.intrinsics.pixel_pitch_mm)
    offset = tuple(sim.get("principal_offset_px") or (0.0, 0.0))
    dist = np.asarray(sim.get("distortion") or np.zeros(5), float)
    X, Y = true_frames(sim, matrix_from_pose6(cell_cfg.tcp_T_cam), matrix_from_pose6(cell_cfg.base_T_part))
    base_T_target = Y @ np.asarray(fixture_T_target, float)
    board = target.image(20.0).astype(np.float32)
    rng = np.random.default_rng([int(sim.get("seed") or 0) if seed is None else int(seed), 11])
    true_pose = _true_pose_source(cell, cell_cfg)
    noise = float(sim.get("noise_dn") or 1.0)
    table = cell_cfg.lens.calibration
    rays: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def camera_at_focus() -> tuple[np.ndarray, np.ndarray]:
        """K (thin lens: image distance f D / (D - f) at the lens's actual focus D) and its rays."""
        counts = int(cell.lens.position().focus_counts)
        if counts not in rays:
            D = float(table.distance_from_counts(counts))
            K = camera_matrix(f * D / (D - f) if np.isfinite(D) else f, pitch, size, offset)
            rays.clear()
            rays[counts] = (K, undistorted_rays(K, dist, size, 3))
        return rays[counts]

    def hook(exposure_us: float, gain_db: float, frame_id: int):
        K, r = camera_at_focus()
        cam_T_board = invert(true_pose() @ X) @ base_T_target
        img = render_view(target, cam_T_board, K, dist, size, rng, noise_dn=noise, rays=r, board=board)
        return img, {"true_cam_T_target": cam_T_board.tolist(), "true_K": K.tolist()}

    old = cell.camera
    cell.camera = SimCamera(size[0], size[1], render=hook, exposure_us=old.exposure_us, gain_db=old.gain_db,
                            name=old.name, checks=old.checks)
    return {"tcp_T_cam": X, "base_T_part": Y, "base_T_target": base_T_target, "distortion": dist}
