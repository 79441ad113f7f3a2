"""Issue 17 item 5, the measurement's side: make_measure(..., fiducials=) on a frame rendered with
the fixture's markers from a pose 0.3 mm / 0.6 mrad off the planned one (sim/render.py draws them
where the part does not hide them): the image-referenced lengths are the true ones within their
recorded PnP sd (plain back-projection is off by the arm's error), the record says where its pose
came from; too few markers in the image fails the setting's entities (``on_too_few: fail``, the
default) or back-projects with the arm's pose and says so (``reported_pose``); the edge-line corner
refinement has no inward bias; the schema refuses a bad ``on_too_few`` / ``min_corners``."""
from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from controller.measure.engine import make_measure
from controller.measure.fiducial_pose import Fiducials, detect_markers
from controller.recipe import load_recipe
from drivers.cell_config import check_cell_config_dict
from drivers.protocols import Frame
from planner.geometry import cam_T_world_look_at, invert, matrix_from_rotvec, transform
from planner.mesh import mesh_from_recipe
from sim.render import Scene, render

RECIPE = load_recipe("config/recipes/stepped_block.yaml")
SECTION = {"dictionary": "DICT_4X4_50", "markers": [
    {"id": i, "size_mm": 25, "pose": [x, y, 0, 0, 0, 0]}
    for i, (x, y) in enumerate([(-55, -55), (150, -55), (355, -55), (355, 255), (150, 255), (-55, 255)])]}
FID = Fiducials.from_section(SECTION)
ENTS = {e.name: (e.a, e.b) for e in RECIPE.entities}
D = 820.0
NAMES = ("e1", "e4", "e5")


@pytest.fixture(scope="module")
def frame_and_setting():
    pm = mesh_from_recipe(RECIPE)
    base_T_part = transform(np.eye(3), [-130.0, -490.0, 0.0])
    tcp_T_cam = transform(np.eye(3), [0.0, 0.0, 60.0])
    planned = cam_T_world_look_at(np.array([150.0, 100.0, 900.0]), np.array([150.0, 100.0, 75.0]), up=(0.0, 1.0, 0.0))
    base_T_tcp = base_T_part @ invert(planned) @ invert(tcp_T_cam)
    actual = transform(matrix_from_rotvec([6e-4, -5e-4, 3e-4]), [0.3, -0.3, 0.2]) @ planned
    scene = Scene(np.asarray(pm.mesh.vertices), np.asarray(pm.mesh.faces))
    res = render(scene, RECIPE.camera, actual, focus_distance_mm=D, f_number=8.0, exposure_us=2000,
                 rng=np.random.default_rng(5), fiducials=FID)
    frame = Frame(image=res.image, timestamp=0.0, exposure_us=2000.0, gain_db=0.0, frame_id=1)
    setting = SimpleNamespace(base_T_tcp=base_T_tcp, focus_counts=0, entities={n: None for n in NAMES})
    return frame, setting, tcp_T_cam, base_T_part, res, actual, pm


def _measure(frame_and_setting, fiducials):
    frame, setting, X, Y, _, _, pm = frame_and_setting
    return make_measure(ENTS, RECIPE.camera, X, Y, focus_distance_mm=lambda s: D, part=pm, fiducials=fiducials)(
        frame, setting)


def test_the_image_referenced_lengths_drop_the_arms_error(frame_and_setting):
    """Against the lengths back-projected with the true pose (the edges' own error left): the PnP
    pose's within 4 x its recorded sd + 1 um, the arm's pose off by tens of um."""
    frame, setting, X, Y, _, actual, pm = frame_and_setting
    true_setting = SimpleNamespace(base_T_tcp=Y @ invert(actual) @ invert(X), focus_counts=0, entities=setting.entities)
    exact = make_measure(ENTS, RECIPE.camera, X, Y, focus_distance_mm=lambda s: D, part=pm)(frame, true_setting)
    fid = _measure(frame_and_setting, FID)
    plain = _measure(frame_and_setting, None)
    worst_plain = 0.0
    for n in NAMES:
        m, p, e = fid[n], plain[n], exact[n]
        assert m.ok and p.ok and e.ok, (n, m.reason, p.reason, e.reason)
        q = m.quality
        assert q["pose_source"] == "fiducials" and q["fiducial_corners"] == 24 and q["fiducial_rms_px"] < 0.1
        assert 0 < q["pose_length_sd_mm"] < 0.01
        assert abs(m.length_mm - e.length_mm) < 4 * q["pose_length_sd_mm"] + 0.001
        worst_plain = max(worst_plain, abs(p.length_mm - e.length_mm))
        assert "pose_source" not in p.quality
    assert worst_plain > 0.03                                  # the arm's 0.3 mm / 0.6 mrad, back-projected


def test_too_few_markers_fail_the_setting_or_fall_back_flagged(frame_and_setting):
    need = dataclasses.replace(FID, min_corners=28)            # 24 corners in the image
    out = _measure(frame_and_setting, need)
    assert all(not m.ok and "24 fiducial corners found" in m.reason and "on_too_few: fail" in m.reason
               for m in out.values())
    back = _measure(frame_and_setting, dataclasses.replace(need, on_too_few="reported_pose"))
    assert all(m.ok and m.quality["pose_source"] == "reported_pose" and "need >= 28" in m.quality["pose_flag"]
               for m in back.values())


def test_the_edge_line_corners_have_no_inward_bias(frame_and_setting):
    """cv2.aruco's sub-pixel corners of a blurred marker sit inside the true corner; the edge lines'
    intersections (refine_corners) do not: radial error < 0.02 px on average, RMS < 0.05 px."""
    import cv2

    _, _, _, _, res, actual, _ = frame_and_setting
    K = np.asarray(res.truth["K"])
    rvec = cv2.Rodrigues(actual[:3, :3])[0]
    errs = []
    for m_id, c in detect_markers(res.image, FID).items():
        m = FID.markers[m_id]
        pr = cv2.projectPoints(m.corners_part(), rvec, actual[:3, 3], K, None)[0].reshape(-1, 2)
        r = (pr - pr.mean(0)) / np.linalg.norm(pr - pr.mean(0), axis=1)[:, None]
        errs.append(np.c_[np.sum((c - pr) * r, axis=1), np.linalg.norm(c - pr, axis=1)])
    e = np.concatenate(errs)
    assert len(e) == 24 and abs(e[:, 0].mean()) < 0.02 and np.sqrt(np.mean(e[:, 1] ** 2)) < 0.05


def test_the_schema_refuses_a_bad_fallback_or_too_few_corners():
    cell = yaml.safe_load(open("config/cells/sim_fiducial.yaml"))
    cell["fiducials"]["on_too_few"] = "guess"
    cell["fiducials"]["min_corners"] = 3
    _, errors = check_cell_config_dict(cell, "cell.yaml")
    assert {"fiducials.on_too_few", "fiducials.min_corners"} <= {e.field for e in errors}, [str(e) for e in errors]


def test_markers_seen_beyond_the_planners_tilt_limit_are_dropped(monkeypatch):
    """Two markers square on and two at 80 deg whose corners are 2 px off (cv2.aruco finds such
    markers, off by 1-2 px): the pose comes from the square-on pair alone, its residual the corners'
    own, as long as min_corners remain; with a min_corners they alone cannot meet, all four stay."""
    from controller.measure import fiducial_pose as fp
    from planner.fiducial_view import MAX_TILT_DEG
    import cv2
    flat = [{"id": i, "size_mm": 25, "pose": [x, 0, 0, 0, 0, 0]} for i, x in ((0, -40), (1, 40))]
    steep = [{"id": i, "size_mm": 25, "pose": [x, 60, 10, -1.3962634, 0, 0]} for i, x in ((2, -40), (3, 40))]
    fid = Fiducials.from_section({"dictionary": "DICT_4X4_50", "markers": flat + steep})
    T = cam_T_world_look_at(np.array([0.0, -30.0, 500.0]), np.array([0.0, 0.0, 0.0]))
    K = RECIPE.camera.intrinsics()
    rng = np.random.default_rng(2)
    found = {}
    for m in fid.markers:
        uv = cv2.projectPoints(m.corners_part(), cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, None)[0].reshape(4, 2)
        found[m.id] = uv + rng.normal(0, 0.05, (4, 2)) + (2.0 * rng.choice([-1, 1], (4, 2)) if m.id >= 2 else 0.0)
    assert [fp._tilt_deg(T, m) > MAX_TILT_DEG for m in fid.markers] == [False, False, True, True]
    monkeypatch.setattr(fp, "detect_markers", lambda image, f: found)
    got = fp.fiducial_pose(np.zeros((8, 8), np.uint8), fid, K, guess=T, min_corners=8)
    assert got.markers == (0, 1) and got.rms_px < 0.15
    kept = fp.fiducial_pose(np.zeros((8, 8), np.uint8), fid, K, guess=T, min_corners=12)
    assert len(kept.markers) >= 3 and kept.rms_px > 0.5
