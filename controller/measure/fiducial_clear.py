"""The corner fits kept clear of the fixture's markers (issue 17 item 5, image-referenced
measurement).

An entity endpoint is the intersection of the entity's line with an adjacent edge fitted over
its visible prefix from the corner (controller/measure/corners.py). That prefix is cut where the
part's own surroundings change, but the markers are not part of the mesh: where a marker's plate
stands in front of the adjacent edge, or its print lies next to it, the fit also takes the step
between the marker's white quiet zone and the part, the line tilts and the corner moves along the
entity. On the fiducial cell, the stepped block's e7 view had marker 28 over the last third of
the adjacent edge at one end: the length came out 2.1 um long in every frame and for every arm
seed (the same image with no markers drawn: the length without that shift). The planner keeps the
entities themselves ``clear_px`` from every marker's outline (planner/fiducial_view.py
near_markers); here each adjacent edge's prefix is cut at its first point that comes as near
(:func:`clear_candidates`), with the markers' outlines, quiet zone included, projected at the
image's pose (:func:`marker_outlines`).
"""
from __future__ import annotations

import numpy as np

from planner.corner_view import MIN_LEN_PX
from planner.fiducial_view import FiducialLayout

CLEAR_PX = FiducialLayout.clear_px      # as the planner keeps the entities from the markers
STEP_PX = 2.0                           # the prefix is walked in steps this long


def marker_outlines(fiducials, cam_T_part, K) -> list[np.ndarray]:
    """The (4, 2) image outlines (px, quiet zone included) of the markers wholly in front of the
    camera at ``cam_T_part``."""
    T = np.asarray(cam_T_part, float)
    cells = int(fiducials.aruco_dictionary().markerSize) + 2
    out = []
    for m in fiducials.markers:
        C = m.corners_part()
        Q = C.mean(axis=0) + (C - C.mean(axis=0)) * (cells + 2.0) / cells
        X = Q @ T[:3, :3].T + T[:3, 3]
        if np.any(X[:, 2] <= 1e-3):
            continue
        out.append(np.c_[K[0, 0] * X[:, 0] / X[:, 2] + K[0, 2], K[1, 1] * X[:, 1] / X[:, 2] + K[1, 2]])
    return out


def outside_distance(P: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """(n,) how far the points P (n, 2) lie outside the convex quadrilateral ``quad`` (4, 2): the
    largest signed distance beyond its sides (<= 0 inside; at most the true distance, so near a
    vertex it errs toward too near)."""
    a, b = quad, np.roll(quad, -1, axis=0)
    e = b - a
    nrm = np.c_[e[:, 1], -e[:, 0]] / np.linalg.norm(e, axis=1)[:, None]
    inward = np.sign(np.sum(nrm * (quad.mean(axis=0) - a), axis=1))
    d = -(np.asarray(P, float) @ nrm.T - np.sum(a * nrm, axis=1)) * inward
    out: np.ndarray = d.max(axis=1)
    return out


def clear_prefix(p0, p1, outlines, clear_px: float = CLEAR_PX):
    """The far end of the part of the segment p0 -> p1 (px) before its first point within
    ``clear_px`` of an outline: p1 itself when it stays clear, None when p0 is already that near."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    n = max(int(np.ceil(np.linalg.norm(p1 - p0) / STEP_PX)), 1)
    P = p0 + np.linspace(0.0, 1.0, n + 1)[:, None] * (p1 - p0)
    near = np.zeros(len(P), bool)
    for q in outlines:
        near |= outside_distance(P, q) < clear_px
    if not near.any():
        return (float(p1[0]), float(p1[1]))
    k = int(np.argmax(near))
    return None if k == 0 else (float(P[k - 1, 0]), float(P[k - 1, 1]))


def clear_candidates(p_end, cands, outlines, clear_px: float = CLEAR_PX, min_len_px: float = MIN_LEN_PX) -> tuple:
    """The adjacent-edge candidates ``cands`` (far ends of prefixes from the endpoint ``p_end``,
    px) cut clear of the markers (module doc); one left shorter than ``min_len_px`` is dropped."""
    out = []
    for c in cands:
        far = clear_prefix(p_end, c, outlines, clear_px)
        if far is not None and np.hypot(far[0] - p_end[0], far[1] - p_end[1]) >= min_len_px:
            out.append(far)
    return tuple(out)
