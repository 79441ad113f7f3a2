"""Issue 17: the marker corners of the image-referenced measurement under the lens's defocus
(controller/measure/fiducial_pose.py step_position, refine_corners). The step's position in a
profile against the closed form of a Gaussian-blurred step, and the corners of a marker drawn at
a known pose (sim/fiducial_render.py), blurred as the renderer blurs it at its depth, against
cv2.projectPoints of its corners at that pose. A fixed 4 px window about the 50 % crossing put
them 0.07-0.12 px off at a blur sd of 3 px, 0.1-0.17 px at 4 px (the fiducial cell's e6 and e7
views: markers 17, 28, 29 at sd 2.9-4.8 px)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.special import ndtr

from controller.measure.fiducial_pose import Fiducials, detect_markers, step_position
from planner.geometry import cam_T_world_look_at
from sim.fiducial_render import draw_markers


@pytest.mark.parametrize("sd", [0.5, 1.0, 3.0, 5.0, 8.0])
def test_the_step_position_is_the_blurred_steps_centre(sd):
    """Profiles on the measurement's grid (0.25 px, +-0.8 of a 40 px cell) of a step at e blurred
    by a Gaussian of sd ``sd``: lo + (hi - lo) Phi((t - e) / sd), closed form. Recovered within
    0.002 px at every phase of the step against the grid."""
    t = np.arange(-32.0, 32.0 + 1e-9, 0.25)
    for e in np.linspace(-0.6, 0.6, 13):
        prof = 30.0 + 200.0 * ndtr((t - e) / sd)
        assert step_position(t, prof) == pytest.approx(e, abs=0.002)
    assert step_position(t, np.full_like(t, 120.0)) is None          # no step


@pytest.mark.parametrize("tilt_deg,dist_mm", [(0, 250), (37, 250), (60, 300)])
def test_blurred_marker_corners_are_the_projected_ones(tilt_deg, dist_mm):
    """A 25 mm marker seen from ``dist_mm`` at ``tilt_deg`` off square on (sides 230-460 px),
    blurred by sd 3 and 4.5 px (under the planner's limit, a blur circle of half a cell: sd 1/8
    cell, 7-9 px here), no noise: corner RMS against the projection < 0.03 px, radial mean
    < 0.01 px (measured 0.003-0.016 / 0.001-0.004; the fixed window: 0.065-0.17)."""
    fid = Fiducials.from_section({"dictionary": "DICT_4X4_50",
                                  "markers": [{"id": 3, "size_mm": 25, "pose": [0, 0, 0, 0, 0, 0]}]})
    K = np.array([[16 / 0.00345, 0.0, 640.5], [0.0, 16 / 0.00345, 512.5], [0.0, 0.0, 1.0]])
    t = np.radians(tilt_deg)
    aim = np.array([1.3, 0.7, 0.0])                                   # off the pixel grid's symmetry
    T = cam_T_world_look_at(aim + dist_mm * np.array([0.0, -np.sin(t), np.cos(t)]), aim, up=(0.0, 1.0, 0.0))
    truth = cv2.projectPoints(fid.markers[0].corners_part(), cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K,
                              None)[0].reshape(-1, 2)
    drawn = draw_markers(np.full((1024, 1280), 15.0), fid, T, K).astype(np.float32)
    r = (truth - truth.mean(axis=0)) / np.linalg.norm(truth - truth.mean(axis=0), axis=1)[:, None]
    for sd in (3.0, 4.5):
        img = np.clip(np.rint(cv2.GaussianBlur(drawn, (0, 0), sd)), 0, 255).astype(np.uint8)
        e = detect_markers(img, fid)[3] - truth
        assert np.sqrt(np.mean(np.sum(e * e, axis=1))) < 0.03, (sd, e)
        assert abs(np.mean(np.sum(e * r, axis=1))) < 0.01, (sd, e)
