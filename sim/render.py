"""The rendering camera's image formation: mesh + pose + lens + sensor -> image + ground truth.

``render(scene, camera, cam_T_part, lens=..., sensor=..., exposure_us=..., gain_db=..., rng=...)``

- Geometry: the part mesh (part frame, mm) seen from ``cam_T_part`` (the pose the robot
  actually reached) through the OpenCV pinhole K of the camera at the image distance the
  lens's focus distance gives (thin lens 1/f = 1/D + 1/d: refocusing changes the scale).
  Back faces culled; occlusion by a z-buffer (perspective-correct 1/z).
- Shading: Lambertian, radiance = albedo (ambient + diffuse max(0, n.l)), the light a
  direction in the part frame (flat per face) or a head-light at the camera (l at each
  surface point toward the camera centre: minus the pixel's viewing ray, so the shade
  varies across a face); a distinct background radiance.
- Pixel integration: every pixel is the area average of the scene over the pixel. Pixels
  whose 3 x 3 neighbourhood holds one face only take the shade at their centre (exact for a
  flat shade; second order in the pixel size for the head-light's slow variation); all others (edges,
  corners, small faces) are averaged over ``supersample`` x ``supersample`` stratified
  jittered samples (unbiased; coverage sd <= 1/(2 S^1.5) of the step, 0.8 % at S = 16).
- Defocus: thin-lens circle of confusion per pixel from its depth z,
  c = A |d - d_z| / d_z with d_z = f z / (z - f) and A = f / N the aperture; applied as a
  depth-dependent Gaussian of sd c / 4 (the disc's second moment) per axis in pixels,
  by blending images blurred at a few levels (nearest two per pixel).
- Brightness and sensor: electrons = radiance x ``sensor.e_per_us_f1`` x exposure / N^2,
  shot noise (Gaussian with variance = mean, valid above ~20 e-) and read noise, gain in
  dB, clipping at the full well and the top code, 8- or 12-bit output.
- Ground truth: true image coordinates of every entity endpoint (px, true pose), true
  image length (px) and CAD length (mm), depth, defocus sd, in-image and occlusion flags.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from sim.render_defocus import defocus_sparse, defocus_sparse_fine


@dataclass(frozen=True)
class Light:
    """direction_part: unit vector from the part toward the light (part frame); None = a
    head-light at the camera (every surface point lit from the camera centre)."""
    direction_part: tuple | None = None
    ambient: float = 0.15
    diffuse: float = 0.85


@dataclass(frozen=True)
class SensorModel:
    bits: int = 8
    full_well_e: float = 12000.0
    read_noise_e: float = 8.0
    e_per_us_f1: float = 250.0        # electrons per microsecond at f/1 for radiance 1
    shot_noise: bool = True
    noise_scale: float = 1.0          # x the sd of shot + read noise (a noisier sensor, same signal)

    def __post_init__(self):
        if self.bits not in (8, 10, 12, 14, 16):
            raise ValueError(f"sensor.bits: must be 8, 10, 12, 14 or 16, got {self.bits}")
        if not (self.full_well_e > 0 and self.read_noise_e >= 0 and self.e_per_us_f1 > 0):
            raise ValueError("sensor: full_well_e and e_per_us_f1 must be > 0, read_noise_e >= 0")
        if not (np.isfinite(self.noise_scale) and self.noise_scale > 0):
            raise ValueError(f"sensor.noise_scale: must be a finite number > 0, got {self.noise_scale!r}")

    @property
    def top(self) -> int:
        return (1 << self.bits) - 1

    @property
    def e_per_dn(self) -> float:
        """Electrons per DN at 0 dB gain (full well = top code)."""
        return self.full_well_e / self.top


@dataclass
class Scene:
    """A part to render: vertices (n, 3) mm, faces (m, 3) outward-wound, albedo per face
    or one value, the background radiance, the light, and the named line entities
    {name: (A (3,), B (3,))} whose truth is reported."""
    vertices: np.ndarray
    faces: np.ndarray
    albedo: float | np.ndarray = 0.8
    background: float = 0.08
    light: Light = field(default_factory=Light)
    entities: dict = field(default_factory=dict)

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, float)
        self.faces = np.asarray(self.faces, np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or len(self.vertices) < 3:
            raise ValueError(f"scene.vertices: must be (n >= 3, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise ValueError(f"scene.faces: must be (m >= 1, 3), got {self.faces.shape}")
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            raise ValueError("scene.faces: vertex index out of range")
        v = self.vertices[self.faces]
        nrm = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        ln = np.linalg.norm(nrm, axis=1)
        self._keep = ln > 1e-12
        self.normals = nrm / np.where(ln > 0, ln, 1.0)[:, None]
        # planar facets: same normal and plane offset -> one id (no edges inside a face)
        off = np.einsum("ij,ij->i", self.normals, v[:, 0])
        key = np.round(np.c_[self.normals * 1e4, off * 1e2]).astype(np.int64)
        _, self.facet = np.unique(key, axis=0, return_inverse=True)
        self.facet = self.facet.ravel()

    @classmethod
    def from_trimesh(cls, mesh, **kw):
        return cls(np.asarray(mesh.vertices), np.asarray(mesh.faces), **kw)


def circle_of_confusion_mm(z_mm, focal_length_mm, image_distance_mm, f_number):
    """Thin-lens blur circle diameter on the sensor for points at depth z (mm).

    c = A |d - d_z| / d_z, A = f / N, d_z = f z / (z - f) (thin lens 1/f = 1/z + 1/d_z).
    The same relation as seed 002 eq. (11) solved for the blur of a point off the focus
    distance."""
    z = np.asarray(z_mm, float)
    f = float(focal_length_mm)
    A = f / float(f_number)
    with np.errstate(divide="ignore", invalid="ignore"):
        dz = f * z / (z - f)
        c = A * np.abs(image_distance_mm - dz) / dz
    return np.where(z > f, c, np.inf)


# --------------------------------------------------------------------------- rasterising

def _tri_setup(uv, w):
    """Edge-function coefficients for screen triangles uv (m, 3, 2), 1/z at vertices w (m, 3)."""
    x0, y0 = uv[:, 0, 0], uv[:, 0, 1]
    x1, y1 = uv[:, 1, 0], uv[:, 1, 1]
    x2, y2 = uv[:, 2, 0], uv[:, 2, 1]
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    return area


def _raster_points(x, y, uv, area, w, tri_ids, facet_of_tri, label, invz):
    """z-test the points (x, y) against triangle set; updates label, invz in place (1-D)."""
    for t in tri_ids:
        (x0, y0), (x1, y1), (x2, y2) = uv[t]
        inv = 1.0 / area[t]
        l1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) * inv
        l2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) * inv
        l0 = 1.0 - l1 - l2
        inside = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        if not inside.any():
            continue
        iz = l0 * w[t, 0] + l1 * w[t, 1] + l2 * w[t, 2]
        win = inside & (iz > invz)
        invz[win] = iz[win]
        label[win] = facet_of_tri[t] + 1


def _zbuffer_grid(uv, area, w, tris, facet_of_tri, H, W):
    label = np.zeros((H, W), np.int32)
    invz = np.zeros((H, W), np.float64)
    for t in tris:
        xs, ys = uv[t, :, 0], uv[t, :, 1]
        c0, c1 = max(int(np.ceil(xs.min())), 0), min(int(np.floor(xs.max())), W - 1)
        r0, r1 = max(int(np.ceil(ys.min())), 0), min(int(np.floor(ys.max())), H - 1)
        if c1 < c0 or r1 < r0:
            continue
        (x0, y0), (x1, y1), (x2, y2) = uv[t]
        inv = 1.0 / area[t]
        gx = np.arange(c0, c1 + 1, dtype=np.float64)[None, :]
        gy = np.arange(r0, r1 + 1, dtype=np.float64)[:, None]
        l1 = ((gx - x0) * (y2 - y0) - (x2 - x0) * (gy - y0)) * inv
        l2 = ((x1 - x0) * (gy - y0) - (gx - x0) * (y1 - y0)) * inv
        l0 = 1.0 - l1 - l2
        iz = l0 * w[t, 0] + l1 * w[t, 1] + l2 * w[t, 2]
        sub_z = invz[r0:r1 + 1, c0:c1 + 1]
        win = (l0 >= 0) & (l1 >= 0) & (l2 >= 0) & (iz > sub_z)
        sub_z[win] = iz[win]
        label[r0:r1 + 1, c0:c1 + 1][win] = facet_of_tri[t] + 1
    return label, invz


def _edge_mask(label, uv, tris):
    H, W = label.shape
    m = np.zeros_like(label, bool)
    L = label
    m[:, 1:] |= L[:, 1:] != L[:, :-1]
    m[:, :-1] |= L[:, 1:] != L[:, :-1]
    m[1:, :] |= L[1:, :] != L[:-1, :]
    m[:-1, :] |= L[1:, :] != L[:-1, :]
    m[1:, 1:] |= L[1:, 1:] != L[:-1, :-1]
    m[:-1, :-1] |= L[1:, 1:] != L[:-1, :-1]
    m[1:, :-1] |= L[1:, :-1] != L[:-1, 1:]
    m[:-1, 1:] |= L[1:, :-1] != L[:-1, 1:]
    # vertices (small faces, slivers, corners): their pixel and neighbours
    p = np.rint(uv[tris].reshape(-1, 2)).astype(np.int64)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            q = p + [dx, dy]
            ok = (q[:, 0] >= 0) & (q[:, 0] < W) & (q[:, 1] >= 0) & (q[:, 1] < H)
            m[q[ok, 1], q[ok, 0]] = True
    return m


def _shader(scene, nc, tris, K, R):
    """The radiance at image points: ``shade(label, x, y)`` (arrays of one shape; label 0 the
    background, else facet id + 1; x, y in px) -> float32 radiance of that shape.

    Lambertian, radiance = albedo (ambient + diffuse max(0, n . l)). A directional light
    (``Light.direction_part``) gives one value per facet. The head-light sits at the camera
    centre, so the light direction at a surface point is minus its viewing ray, whatever
    its depth: l = -K^-1 (x, y, 1) / |K^-1 (x, y, 1)|, and the shade varies across a face
    as a real head-light's does (a facet evaluated at one point, e.g. a triangle's centroid,
    is off at the edges by up to several DN on a large face, and depends on the
    triangulation)."""
    nf = int(scene.facet.max()) + 1
    alb_t = np.broadcast_to(np.asarray(scene.albedo, float), (len(scene.faces),))
    n_f = np.zeros((nf + 1, 3), np.float32)          # camera-frame normal per facet (row 0: none)
    a_f = np.zeros(nf + 1, np.float32)
    n_f[scene.facet[tris] + 1] = nc[tris]
    a_f[scene.facet[tris] + 1] = alb_t[tris]
    amb, dif, bg = (np.float32(v) for v in (scene.light.ambient, scene.light.diffuse, scene.background))
    if scene.light.direction_part is not None:
        l = R @ np.asarray(scene.light.direction_part, float)
        l = (l / np.linalg.norm(l)).astype(np.float32)
        table = a_f * (amb + dif * np.maximum(n_f @ l, np.float32(0)))
        table[0] = bg
        return lambda label, x, y: table[label]
    fx, fy, cx, cy = (np.float32(v) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))

    def shade(label, x, y):
        label = np.asarray(label)
        rx = (np.asarray(x, np.float32) - cx) / fx
        ry = (np.asarray(y, np.float32) - cy) / fy
        nrm = n_f[label]
        cos = -(nrm[..., 0] * rx + nrm[..., 1] * ry + nrm[..., 2]) / np.sqrt(rx * rx + ry * ry + 1)
        val = a_f[label] * (amb + dif * np.maximum(cos, np.float32(0)))
        return np.where(label > 0, val, bg).astype(np.float32)
    return shade


def _supersample(ey, ex, S, uv, area, w, tris, facet_of_tri, shade, rng, sub=1):
    """Mean shade over S x S stratified jittered samples of pixels (ey, ex): (n,), or with
    ``sub`` > 1 (S divisible by sub) the means over sub x sub sub-cells: (n, sub, sub).
    shade: ``shade(label, x, y)`` (see _shader)."""
    n = ey.size
    out = np.empty((n, sub, sub)) if sub > 1 else np.empty(n)
    order = np.lexsort((ex // 32, ey // 32))
    ey, ex = ey[order], ex[order]
    chunk = max(1, 262144 // (S * S))
    g = (np.arange(S) + 0.0) / S - 0.5
    gx, gy = np.meshgrid(g, g)
    gx, gy = gx.ravel(), gy.ravel()
    bb = np.stack([uv[tris, :, 0].min(1), uv[tris, :, 0].max(1),
                   uv[tris, :, 1].min(1), uv[tris, :, 1].max(1)], 1)
    res = np.empty_like(out)
    for s in range(0, n, chunk):
        py, px = ey[s:s + chunk].astype(float), ex[s:s + chunk].astype(float)
        lo_x, hi_x, lo_y, hi_y = px.min() - 1, px.max() + 1, py.min() - 1, py.max() + 1
        cand = tris[(bb[:, 1] >= lo_x) & (bb[:, 0] <= hi_x) & (bb[:, 3] >= lo_y) & (bb[:, 2] <= hi_y)]
        X = px[:, None] + gx[None, :] + rng.random((py.size, S * S)) / S
        Y = py[:, None] + gy[None, :] + rng.random((py.size, S * S)) / S
        lab = np.zeros(X.shape, np.int32)
        iz = np.zeros(X.shape)
        for k, t in zip(np.searchsorted(tris, cand), cand):
            rows = np.nonzero((px >= bb[k, 0] - 1) & (px <= bb[k, 1] + 1)
                              & (py >= bb[k, 2] - 1) & (py <= bb[k, 3] + 1))[0]
            if rows.size == 0:
                continue
            sl, sz = lab[rows].ravel(), iz[rows].ravel()
            _raster_points(X[rows].ravel(), Y[rows].ravel(), uv, area, w, [t], facet_of_tri, sl, sz)
            lab[rows], iz[rows] = sl.reshape(-1, S * S), sz.reshape(-1, S * S)
        if sub > 1:
            q = S // sub
            res[s:s + chunk] = shade(lab, X, Y).reshape(-1, sub, q, sub, q).mean(axis=(2, 4))
        else:
            res[s:s + chunk] = shade(lab, X, Y).mean(1)
    out[order] = res
    return out


@dataclass
class RenderResult:
    image: np.ndarray            # (H, W) uint8 / uint16
    truth: dict
    radiance: np.ndarray | None = None   # noise-free, before the sensor (relative radiance)


def render(scene: Scene, camera, cam_T_part, *, focus_distance_mm=None, f_number=None,
           exposure_us=10000.0, gain_db=0.0, sensor: SensorModel | None = None,
           rng: np.random.Generator | None = None, supersample: int | None = None, defocus: bool = True,
           noise: bool = True, keep_radiance: bool = False, fine_defocus: bool | None = None,
           fiducials=None) -> RenderResult:
    """Render the scene. camera: planner.camera.CameraModel; cam_T_part (4, 4) mm.

    focus_distance_mm: the lens's focus distance D (default: the camera's image distance);
    f_number: default the camera's. rng: numpy Generator (required when noise is on).
    fine_defocus: blur of 0.4-1 px on the 2x sub-cell grid (default: images up to 2 MP;
    at 5 MP it costs ~3.5 s instead of ~1 s, and whole-pixel blurring shifts edges by up to
    ~0.02 px in that range). fiducials: the fixture's ArUco markers (Fiducials of
    controller/measure/fiducial_pose.py, duck-typed), drawn where the part does not hide them
    (sim/fiducial_render.py draw_in_scene, blurred by the lens at their depth)."""
    sensor = sensor or SensorModel()
    T = np.asarray(cam_T_part, float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"cam_T_part: must be a finite 4x4 transform, got shape {T.shape}")
    if rng is None:
        if noise or supersample is None or supersample > 1:
            raise ValueError("render: rng (numpy Generator) is required")
    f = camera.focal_length_mm
    N = float(camera.f_number if f_number is None else f_number)
    if N <= 0:
        raise ValueError(f"f_number: must be > 0, got {N}")
    d = _image_distance(camera, focus_distance_mm)
    K = camera.intrinsics(d)
    W, H = camera.width_px, camera.height_px
    R = T[:3, :3]
    uv, w, area, tris, nc = _project(scene, K, T)
    shade = _shader(scene, nc, tris, K, R)
    label, invz = _zbuffer_grid(uv, area, w, tris, scene.facet, H, W)
    img = shade(label, *np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32)))
    if supersample is None:
        supersample = 16 if W * H <= 1_500_000 else 8
    S = int(supersample)
    em = _edge_mask(label, uv, tris) if tris.size else np.zeros((H, W), bool)
    fg = invz > 0
    izf, k_sigma, smax = _defocus_depths(invz, em, fg, f / N, d, f, camera) if defocus and fg.any() \
        else (None, None, 0.0)
    # a blur of 0.4-1 px is applied on a grid twice as fine (sub-cells of the edge pixels
    # from the same samples): a Gaussian that narrow, sampled at whole pixels, aliases and
    # shifts edges by a few hundredths of a pixel depending on their sub-pixel phase (below
    # 0.4 px the pixel footprint dominates and the whole-pixel kernel is close enough)
    if fine_defocus is None:
        fine_defocus = W * H <= 2_000_000
    fine = 2 if (fine_defocus and 0.4 <= smax < 1.0 and S > 1) else 1
    if fine > 1 and S % 2:
        S += 1
    sub_vals = None
    if S > 1 and tris.size:
        ey, ex = np.nonzero(em)
        vals = _supersample(ey, ex, S, uv, area, w, tris, scene.facet, shade, rng, sub=fine)
        if fine > 1:
            sub_vals = vals
            img[ey, ex] = vals.mean(axis=(1, 2))
        else:
            img[ey, ex] = vals
    blur_info = {}
    if izf is not None and k_sigma is not None:
        if fine > 1 and sub_vals is not None:
            img = defocus_sparse_fine(img, em, ey, ex, sub_vals, izf, k_sigma, camera.pixel_pitch_mm, invz)
        else:
            img = defocus_sparse(img, em, izf, k_sigma, camera.pixel_pitch_mm, invz)
        sg = k_sigma(invz[fg]) / camera.pixel_pitch_mm[0]
        blur_info = {"blur_sd_px_min": float(sg.min()), "blur_sd_px_max": float(sg.max())}
    gain = 10.0 ** (gain_db / 20.0)
    if fiducials is not None:
        img = _draw_fiducials(img, invz, fiducials, T, K, camera, d, N, sensor, exposure_us, gain, defocus)
    radiance = img.copy() if keep_radiance else None
    out = _sensor_readout(img, sensor, exposure_us, gain, N, noise, rng)
    truth = entity_truth(scene, camera, T, K, d, N, uv, w, tris)
    truth.update({"K": K.tolist(), "image_distance_mm": float(d), "f_number": N,
                  "focus_distance_mm": None if focus_distance_mm is None else float(focus_distance_mm),
                  "cam_T_part": T.tolist(), "exposure_us": float(exposure_us), "gain_db": float(gain_db),
                  "dn_per_radiance": float(sensor.e_per_us_f1 * exposure_us / (N * N) * gain / sensor.e_per_dn),
                  "bits": sensor.bits, **blur_info})
    return RenderResult(out, truth, radiance)


def _draw_fiducials(img, invz, fiducials, T, K, camera, d, N, sensor, exposure_us, gain, defocus):
    """The markers drawn into the radiance (sim/fiducial_render.py draw_in_scene): their grey
    levels at this exposure, blurred by the circle of confusion at their depth (c / 4 as the part's)."""
    from sim.fiducial_render import draw_in_scene

    f = camera.focal_length_mm
    dpr = sensor.e_per_us_f1 * exposure_us / (N * N) * gain / sensor.e_per_dn
    blur = (lambda z: 0.25 * (f / N) * abs(d / f - 1.0 - d / z) / camera.pixel_pitch_mm[0]) if defocus else None
    return draw_in_scene(img, invz, fiducials, T, K, dn_per_radiance=dpr, blur_sd_px=blur)


def _defocus_depths(invz, em, fg, A, d, f, camera):
    """Defocus: blur sd (sensor mm) = c / 4, c = A |d/f - 1 - d / z|, linear in 1/z. ->
    (inverse depth per pixel for the blur, with the background next to a silhouette at the
    depth of the nearest surface (the part's edge spreads over it with its own blur circle)
    and, far from the part, the median; k_sigma(1/z); the largest blur at an edge pixel, px)."""
    sub_fg = fg[::7, ::7]
    med = np.median(invz[::7, ::7][sub_fg]) if sub_fg.any() else invz[fg].mean()

    def k_sigma(iz):
        return 0.25 * A * np.abs(d / f - 1.0 - d * iz)
    smax = float(k_sigma(invz[em & fg]).max()) / min(camera.pixel_pitch_mm) if (em & fg).any() else 0.0
    r_px = int(np.ceil(4 * smax)) + 1
    near = ndimage.maximum_filter(invz, size=2 * r_px + 1) if smax >= 0.05 else invz
    return np.where(fg, invz, np.where(near > 0, near, med)), k_sigma, smax


def _image_distance(camera, focus_distance_mm) -> float:
    """Thin lens 1/f = 1/D + 1/d: the image distance d (mm) focused at D (None: the camera's
    own image distance; infinity: d = f)."""
    f = camera.focal_length_mm
    if focus_distance_mm is None:
        return camera.d
    if focus_distance_mm <= f:
        raise ValueError(f"focus_distance_mm: must exceed the focal length {f} mm, got {focus_distance_mm}")
    return (f * focus_distance_mm / (focus_distance_mm - f) if math.isfinite(focus_distance_mm)
            else f)                                  # focused at infinity: d = f


def _project(scene: Scene, K, T):
    """The mesh in the image: vertex pixels uv (m, 3, 2) and 1/z w (m, 3) per triangle, the
    triangles' signed areas, the indices of the front-facing ones in front of the camera, and
    the normals in the camera frame."""
    R, t = T[:3, :3], T[:3, 3]
    Xc = scene.vertices @ R.T + t
    tri = Xc[scene.faces]                        # (m, 3, 3)
    nc = scene.normals @ R.T
    cen = tri.mean(1)
    front = (np.einsum("ij,ij->i", nc, cen) < 0) & scene._keep & np.all(tri[:, :, 2] > 1e-3, axis=1)
    z = tri[:, :, 2]
    uv = np.empty(tri.shape[:2] + (2,))
    with np.errstate(divide="ignore", invalid="ignore"):
        uv[..., 0] = K[0, 0] * tri[..., 0] / z + K[0, 2]
        uv[..., 1] = K[1, 1] * tri[..., 1] / z + K[1, 2]
        w = 1.0 / z
    area = _tri_setup(uv, w)
    tris = np.nonzero(front & (np.abs(area) > 1e-12))[0]
    return uv, w, area, tris, nc


def _sensor_readout(img, sensor: SensorModel, exposure_us, gain, N, noise: bool, rng):
    """Radiance -> electrons (exposure, f-number), shot and read noise, full well, gain,
    quantisation to the sensor's bits (float32: 5 MP in tens of ms)."""
    e = img.astype(np.float32) * np.float32(sensor.e_per_us_f1 * exposure_us / (N * N))
    if noise:
        assert rng is not None                      # checked on entry: noise needs an rng
        var = (e if sensor.shot_noise else np.float32(0.0)) + np.float32(sensor.read_noise_e ** 2)
        if sensor.noise_scale != 1.0:
            var = var * np.float32(sensor.noise_scale ** 2)
        e += np.sqrt(var) * rng.standard_normal(e.shape, dtype=np.float32)
    np.clip(e, 0.0, sensor.full_well_e, out=e)
    e *= np.float32(gain / sensor.e_per_dn)
    np.rint(e, out=e)
    np.clip(e, 0, sensor.top, out=e)
    return e.astype(np.uint8 if sensor.bits <= 8 else np.uint16)


def entity_truth(scene, camera, T, K, d, N, uv, w, tris):
    """True image of every entity at the true pose: endpoints (px), lengths, depth, blur,
    in-image and occlusion flags."""
    W, H = camera.width_px, camera.height_px
    area = _tri_setup(uv, w)
    ents = {}
    for name, (A, B) in scene.entities.items():
        rec: dict[str, Any] = {"length_mm": float(np.linalg.norm(np.asarray(B, float) - np.asarray(A, float)))}
        pts = []
        for key, X in (("p1", A), ("p2", B)):
            Xc = T[:3, :3] @ np.asarray(X, float) + T[:3, 3]
            zc = float(Xc[2])
            u = K @ (Xc / zc) if zc > 0 else np.array([np.nan, np.nan, 1.0])
            p = u[:2]
            inimg = bool(zc > 0 and 0 <= p[0] <= W - 1 and 0 <= p[1] <= H - 1)
            # occluded: a front face covers the point noticeably nearer than the point itself
            lab = np.zeros(1, np.int32)
            iz = np.zeros(1)
            _raster_points(np.array([p[0]]), np.array([p[1]]), uv, area, w, tris, scene.facet, lab, iz)
            occl = bool(zc > 0 and iz[0] > 0 and 1.0 / iz[0] < zc * (1 - 1e-4) - 1e-3)
            c = float(circle_of_confusion_mm(zc, camera.focal_length_mm, d, N)) if zc > 0 else np.inf
            rec[key + "_px"] = [float(p[0]), float(p[1])]
            rec[key + "_depth_mm"] = zc
            rec[key + "_in_image"] = inimg
            rec[key + "_occluded"] = occl
            rec[key + "_blur_sd_px"] = c / (4 * camera.pixel_pitch_mm[0])
            pts.append(p)
        rec["length_px"] = float(np.hypot(*(pts[1] - pts[0])))
        ents[name] = rec
    return {"entities": ents}
