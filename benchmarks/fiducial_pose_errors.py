"""Issue 17 item 5's proof figure: the length error sd with the image-referenced pose (the camera
pose of each image by PnP from the fixture's ArUco fiducials, controller/measure/fiducial_pose.py)
against plain back-projection with the planned pose, when the arm's per-pose systematic error is
10 x a UR5e's repeatability, and against the case with no arm error at all.

Set-up: the stepped block's entities (config/recipes/stepped_block.yaml), six 25 mm markers
(DICT_4X4_50) on the fixture plane around it, the example recipes' camera (2448 x 2048 px,
3.45 um, 16 mm lens) at 850 mm from the block's centre in 6 views tilted 0-25 deg, the camera
60 mm out on the flange. The arm's error at each view is a rigid motion of the flange: per pose
systematic, sd 0.3 mm per axis (10 x UR5e's +-0.03 mm) and 5.8e-4 rad (the simulated cell's
rotation/translation ratio, config/cells/sim.yaml robot_error), plus the random 0.01 mm / 3.3e-5
rad, drawn anew for each trial. The camera then sits at X^-1 E^-1 X T (T the planned cam_T_part).
The markers are drawn into the image from that true pose (sim/fiducial_render.py; blur 0.6 px,
noise 1 DN, 8 bit), found and solved (cv2.aruco, cv2.solvePnP from the planned pose). The entities'
endpoint pixels are their true projections plus the edge fit's localisation noise, 0.1 px per
coordinate (synthetic: not rendered part edges, occlusion ignored; entities within 30 deg of the
viewing ray skipped), back-projected onto the CAD line (controller/measure/edges.py) with:
the true pose (no arm error), the planned pose (plain), the PnP pose (image-referenced).
Printed: the length error sd of each, the ratios, and the mean predicted sd of the PnP pose's
share (length_sd_from_pose). Usage: python benchmarks/fiducial_pose_errors.py [trials=5]
"""
from __future__ import annotations

import sys
import time

import cv2
import numpy as np

from common.transforms import invert, matrix_from_pose6
from controller.measure.fiducial_pose import Fiducials, back_projected_length, fiducial_pose, length_sd_from_pose
from controller.recipe import load_recipe
from planner.geometry import cam_T_world_look_at
from sim.fiducial_render import draw_markers

SIZE = (2448, 2048)
K = np.array([[16 / 0.00345, 0.0, 1223.5], [0.0, 16 / 0.00345, 1023.5], [0.0, 0.0, 1.0]])
X = matrix_from_pose6([0.0, 0.0, 60.0, 0.0, 0.0, 0.0])          # tcp_T_cam
SYS_T, SYS_R = 0.3, 0.3 / 0.049 * 9.4e-5                         # 10 x UR5e repeatability
RND_T, RND_R = 0.01, 3.3e-5
LOC_PX = 0.1
FIDUCIALS = {"dictionary": "DICT_4X4_50", "markers": [
    {"id": i, "size_mm": 25.0, "pose": [x, y, 0.0, 0.0, 0.0, 0.0]}
    for i, (x, y) in enumerate([(-40, -40), (150, -40), (340, -40), (340, 240), (150, 240), (-40, 240)])]}


def views() -> list[np.ndarray]:
    centre = np.array([150.0, 100.0, 75.0])
    out = []
    for tilt, az in [(0, 0), (15, 0), (15, 120), (15, 240), (25, 60), (25, 200)]:
        t, a = np.radians(tilt), np.radians(az)
        eye = centre + 850.0 * np.array([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)])
        out.append(cam_T_world_look_at(eye, centre, up=(0.0, 1.0, 0.0)))
    return out


def arm_error(rng) -> np.ndarray:
    e = np.r_[rng.normal(0, SYS_T, 3) + rng.normal(0, RND_T, 3), rng.normal(0, SYS_R, 3) + rng.normal(0, RND_R, 3)]
    return matrix_from_pose6(e)


def project(T, P) -> np.ndarray:
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    return cv2.projectPoints(np.asarray(P, float)[None], rvec, T[:3, 3], K, None)[0].ravel()


def main(trials: int) -> None:
    recipe = load_recipe("config/recipes/stepped_block.yaml")
    fid = Fiducials.from_section(FIDUCIALS)
    ents = [(e.name, np.asarray(e.a, float), np.asarray(e.b, float)) for e in recipe.entities]
    rng = np.random.default_rng(0)
    err: dict[str, list[float]] = {"no arm error": [], "plain": [], "image-referenced": []}
    pred, corners, t0 = [], [], time.perf_counter()
    for _ in range(trials):
        for T in views():
            T_true = invert(X) @ invert(arm_error(rng)) @ X @ T
            img = draw_markers(np.full(SIZE[::-1], 110.0), fid, T_true, K)
            img = cv2.GaussianBlur(img, (0, 0), 0.6) + rng.normal(0, 1.0, img.shape)
            pose = fiducial_pose(np.clip(np.rint(img), 0, 255).astype(np.uint8), fid, K, guess=T)
            corners.append(pose.corners)
            C = invert(T)[:3, 3]
            for _name, A, B in ents:
                u = (B - A) / np.linalg.norm(B - A)
                ray = (A + B) / 2 - C
                if abs(u @ ray) / np.linalg.norm(ray) > np.cos(np.radians(30)):
                    continue                                # nearly along the view: not measured here
                uva = project(T_true, A) + rng.normal(0, LOC_PX, 2)
                uvb = project(T_true, B) + rng.normal(0, LOC_PX, 2)
                L = float(np.linalg.norm(B - A))
                err["no arm error"].append(back_projected_length(uva, uvb, K, T_true, A, B) - L)
                err["plain"].append(back_projected_length(uva, uvb, K, T, A, B) - L)
                err["image-referenced"].append(back_projected_length(uva, uvb, K, pose.cam_T_part, A, B) - L)
                pred.append(length_sd_from_pose(pose, uva, uvb, K, A, B))
    n = len(err["plain"])
    print(f"{trials} trials x 6 views, {n} lengths; fiducial corners per image {min(corners)}-{max(corners)}; "
          f"{time.perf_counter() - t0:.0f} s")
    print(f"arm error per pose: systematic sd {SYS_T} mm, {SYS_R:.2e} rad; random {RND_T} mm, {RND_R:.1e} rad; "
          f"endpoint localisation {LOC_PX} px")
    ref = float(np.sqrt(np.mean(np.square(err["no arm error"]))))
    for k, v in err.items():
        rms = float(np.sqrt(np.mean(np.square(v))))
        print(f"  {k:17s} length error RMS {rms:.4f} mm (sd {np.std(v, ddof=1):.4f}, mean {np.mean(v):+.4f}), "
              f"{rms / ref:.2f} x no arm error")
    print(f"  predicted sd of the PnP pose's share (mean over lengths) {np.mean(pred):.4f} mm")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
