"""What a measurement expects (EdgeTarget), how it measures (MeasureOptions), and the error
for an image that cannot be measured at all (MeasureInputError)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.corner_view import CORNER_LEVERAGE_PX, EXTENT_RIGHT_DEG, MIN_CORNER_SIN


class MeasureInputError(ValueError):
    """The image or the targets cannot be measured at all (wrong shape, dtype, empty)."""


@dataclass(frozen=True)
class EdgeTarget:
    """What the plan expects to see. Pixel coordinates (x = column, y = row), OpenCV centres.

    adjacent1_px / adjacent2_px: a predicted point on the adjacent edge that leaves endpoint
    1 / 2 (e.g. that edge's other end); the endpoint is then found as a corner.
    cad_a / cad_b: the entity's endpoints in the part frame (mm), for the length in mm.
    corners1_px / corners2_px: further candidate adjacent edges at endpoint 1 / 2 (their far
    points), e.g. the CAD's visible feature edges (controller/measure/corners.py). Every
    candidate found in the image gives a corner; the best-conditioned one is the endpoint,
    and two or more must agree. With candidates given but none found, the endpoint falls
    back to the extent model, trusted only at a near-right corner in the image
    (``off_square_deg`` when the CAD gives it, else the candidates' predicted directions).
    """
    name: str
    p1_px: tuple
    p2_px: tuple
    cad_a: tuple | None = None
    cad_b: tuple | None = None
    adjacent1_px: tuple | None = None
    adjacent2_px: tuple | None = None
    corners1_px: tuple = ()
    corners2_px: tuple = ()
    off_square_deg: tuple = (None, None)   # per endpoint, from the CAD: the visible adjacent
    #   edges' largest deviation from a right angle in the image (None: not known)

    def candidates(self, k: int) -> list:
        """Far points of every candidate adjacent edge at endpoint k (1 or 2)."""
        first = self.adjacent1_px if k == 1 else self.adjacent2_px
        more = self.corners1_px if k == 1 else self.corners2_px
        return ([first] if first is not None else []) + [c for c in more if c is not None]


@dataclass(frozen=True)
class MeasureOptions:
    search_px: float = 4.0            # how far the prediction may be off (px)
    max_offset_px: float = 4.0        # an entity found farther (mean of its endpoints) from its prediction
    max_offset_length_mm: float = 0.05  # ... whose length in mm that offset moves by more than this fails:
    #                                   the part is not where the planned pose puts it (measure/offset.py)
    max_blur_px: float = 3.0          # largest blur sd expected (px)
    border_px: float = 2.0            # endpoints closer than this (plus 2 blur sd) to the border fail
    min_snr: float = 5.0              # contrast / residual sd
    min_contrast_dn: float = 4.0
    min_valid_fraction: float = 0.4   # of caliper stations with a significant edge
    end_valid_fraction: float = 0.5   # of stations in the last 10 % at each end (else occluded)
    max_pixels_per_edge: int | None = 6000   # per edge in the fine fit (tails thinned first); chosen by
    #   measurement (2026-12-25, load 12): benchmarks/measure_accuracy.py caps gives RMS length error /
    #   bound equal to all pixels in every group (0.5-10 % noise, 1 and 2 px blur; pooled 1.18, 3000:
    #   1.21); with the compiled fit (controller/measure/edge_kernel.py) it no longer saves time
    #   (benchmarks/measure_speed.py: 31.5 ms against 31.7 ms with all band pixels)
    saturated_fraction: float = 0.05  # of band pixels at the top code (or at 0) -> failed
    bits: int | None = None           # sensor bit depth for the saturation check (None: from dtype)
    wide_caliper_px: int = 15         # caliper width (px along the edge) for low-contrast retries
    caliper_smooth_px: float = 1.0    # profile smoothing (Gaussian sd, px) of the noisy-edge retries; 0: none
    min_corner_sin: float = MIN_CORNER_SIN      # adjacent edges closer than ~8 deg to the entity give no corner
    corner_agree_px: float = 0.3      # two corners of one endpoint must agree within this (+ 3 sd)
    extent_right_deg: float = EXTENT_RIGHT_DEG    # extent fall-back trusted only within this of a right corner
    max_extent_bias_px: float = 0.25  # ... and where its bias bound (extent_bias_px) is below this
    max_endpoint_sd_px: float = 0.3   # a corner less certain than this (fit covariance) fails
    max_corner_rms_ratio: float = 3.0  # an adjacent edge whose fit residual exceeds this x the median of
    #                                   the image's lines (not one step: another edge in its band) gives a
    #                                   corner with its covariance x (residual ratio)^2 (issue 13)
    min_corner_leverage_px: float = CORNER_LEVERAGE_PX   # predicted length x sin(angle) of an adjacent edge for a corner
    graded_levels: bool = True        # levels and contrast vary linearly along the edge (head-light
    #                                   shading gradients); False: one constant step per edge


def targets_from_cad(entities, cam_T_part, K, *, corners: bool = True, adjacent_edges=()):
    """EdgeTargets for CAD entities [(name, A (3,), B (3,))] at the planned pose.

    With ``corners``, an entity endpoint shared with another entity, or with one of the
    extra CAD edges ``adjacent_edges`` [(A, B), ...] (used only to find corners), gets that
    edge's far end as its adjacent edge (a polygon's sides find their corners from each
    other)."""
    K = np.asarray(K, float)
    T = np.asarray(cam_T_part, float)

    def px(X):
        Xc = T[:3, :3] @ np.asarray(X, float) + T[:3, 3]
        if Xc[2] <= 0:
            return (math.nan, math.nan)
        u = K @ (Xc / Xc[2])
        return (float(u[0]), float(u[1]))

    ents = [(n, np.asarray(a, float), np.asarray(b, float)) for n, a, b in entities]
    out = []
    for name, A, B in ents:
        adj = [None, None]
        if corners:
            for k, E in enumerate((A, B)):
                extra = [("", np.asarray(a, float), np.asarray(b, float)) for a, b in adjacent_edges]
                for other, A2, B2 in ents + extra:
                    if other == name:
                        continue
                    if np.linalg.norm(A2 - E) < 1e-6:
                        adj[k] = px(B2)
                    elif np.linalg.norm(B2 - E) < 1e-6:
                        adj[k] = px(A2)
                    if adj[k] is not None:
                        break
        out.append(EdgeTarget(name, px(A), px(B), tuple(A), tuple(B), adj[0], adj[1]))
    return out


def check_image(image, expected_shape=None) -> np.ndarray:
    """The frame as a 2-D array, or MeasureInputError naming what is wrong with it."""
    if not isinstance(image, np.ndarray):
        raise MeasureInputError(f"image: expected a numpy array, got {type(image).__name__}")
    if image.size == 0:
        raise MeasureInputError("image: empty frame (size 0)")
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = image[..., :3].mean(axis=2)
    if image.ndim != 2:
        raise MeasureInputError(f"image: expected (H, W) grey or (H, W, 3) colour, got shape {image.shape}")
    if not (np.issubdtype(image.dtype, np.integer) or np.issubdtype(image.dtype, np.floating)):
        raise MeasureInputError(f"image: unsupported dtype {image.dtype} (uint8, uint16 or float)")
    if expected_shape is not None and tuple(image.shape) != tuple(expected_shape):
        raise MeasureInputError(f"image: size {image.shape[1]} x {image.shape[0]} does not match the "
                                f"camera's {expected_shape[1]} x {expected_shape[0]}")
    if np.issubdtype(image.dtype, np.floating) and not np.all(np.isfinite(image)):
        raise MeasureInputError("image: contains NaN or infinite values")
    return image


def top_code(image, bits):
    """The saturation code of the frame: from the bit depth, else its dtype."""
    if bits is not None:
        return float((1 << bits) - 1)
    if image.dtype == np.uint8:
        return 255.0
    if image.dtype == np.uint16:
        return float(image.max()) if image.max() > 4095 else 4095.0
    return float("inf")
