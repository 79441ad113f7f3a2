"""Measuring with the camera's calibration (controller/measure/calibrated.py): frames of the
pocket block rendered through a lens whose principal point is off the centre and which distorts
(sim/lens_distortion.py, the cell's camera.sim.distortion / principal_offset_px) measure with a
bias on the nominal pinhole, and with the calibration as well as an ideal lens does."""
from __future__ import annotations

import dataclasses
import datetime as dt
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from controller.measure.calibrated import CalibratedCamera
from controller.measure.engine import make_measure
from drivers.cell_records import CameraCalibration
from planner.camera import CameraModel
from planner.geometry import cam_T_world_look_at, invert, matrix_from_rotvec, transform
from sim.lens_distortion import LensError
from sim.render import Light, Scene
from sim.render_camera import RenderCamera

RIM = [(100, 75, 200), (300, 75, 200), (300, 225, 200), (100, 225, 200)]
ENTS = {"rim_front": (RIM[0], RIM[1]), "rim_right": (RIM[1], RIM[2]),
        "rim_back": (RIM[2], RIM[3]), "rim_left": (RIM[3], RIM[0])}
MESH = Path(__file__).resolve().parents[2] / "config/parts/pocket_block.stl"
CAM = CameraModel((0.01, 0.01), 640, 480, 16.0, f_number=8.0)
DIST = (-0.05, 0.0, 0.0, 0.0, 0.0)
OFFSET = (2.0, -1.5)
D = 1100.0


def true_calibration(focus_mm=math.inf) -> CameraCalibration:
    K = CAM.intrinsics(CAM.focal_length_mm * focus_mm / (focus_mm - CAM.focal_length_mm)
                       if math.isfinite(focus_mm) else None)
    return CameraCalibration(K[0, 0], K[1, 1], K[0, 2] + OFFSET[0], K[1, 2] + OFFSET[1], DIST, 640, 480, focus_mm,
                             dt.datetime(2026, 12, 1, tzinfo=dt.timezone.utc))


def test_the_calibrated_camera_matrix_follows_the_focus():
    for focus in (math.inf, 400.0):
        cal = CalibratedCamera(true_calibration(focus), CAM.focal_length_mm)
        for d in (16.0, 16.5, 17.2):
            K = cal.intrinsics(d)
            assert np.allclose(K[:2, :2], CAM.intrinsics(d)[:2, :2])       # fx, fy scale with d / d_cal
            assert np.allclose(K[:2, 2], CAM.intrinsics(d)[:2, 2] + OFFSET)
    # undistorting a frame of another size leaves it to the measurement to refuse
    img = np.zeros((100, 100), np.uint8)
    assert CalibratedCamera(true_calibration(), 16.0).undistort(img, CAM.intrinsics()) is img


def test_the_sim_lens_error_from_the_cell():
    assert LensError.from_sim_config({"noise_dn": 1.0}) is None
    le = LensError.from_sim_config({"distortion": list(DIST), "principal_offset_px": list(OFFSET)})
    assert np.allclose(le.camera(CAM).intrinsics(16.0)[:2, 2], CAM.intrinsics(16.0)[:2, 2] + OFFSET)
    # the renderer's distortion and the measurement's undistortion are inverse maps
    K = le.camera(CAM).intrinsics(16.0)
    yy, xx = np.mgrid[0:480, 0:640]
    ramp = (xx * 0.3 + yy * 0.2).astype(np.float32)
    back = CalibratedCamera(true_calibration(), 16.0).undistort(le.apply(ramp, K), K)
    assert np.abs(back - ramp)[40:-40, 40:-40].max() < 0.05


@pytest.fixture(scope="module")
def errors():
    """Length errors (mm) of the four rim edges over four views: ideal lens, the lens on the
    nominal pinhole, the lens with its calibration."""
    scene = Scene.from_trimesh(trimesh.load(MESH), albedo=0.75, background=0.1,
                               light=Light(direction_part=(0.35, 0.6, 0.75)), entities=ENTS)
    base_T_part = transform(np.eye(3), [600.0, -100.0, 0.0])
    tcp_T_cam = transform(matrix_from_rotvec([0, 0, 0.1]), [0.0, 30.0, 80.0])
    target = np.array([200.0, 150.0, 150.0])
    out: dict[str, list[float]] = {"ideal": [], "nominal": [], "calibrated": []}
    for seed in range(4):
        r = np.random.default_rng(seed)
        T = cam_T_world_look_at(target + [r.uniform(-60, 60), r.uniform(-60, 60), 1100.0],
                                target + [r.uniform(-20, 20), r.uniform(-20, 20), 0.0], up=(0.0, 1.0, 0.0))
        setting = SimpleNamespace(base_T_tcp=base_T_part @ invert(T) @ invert(tcp_T_cam), focus_counts=500,
                                  entities={n: None for n in ENTS})
        for case in out:
            lens = None if case == "ideal" else LensError(DIST, OFFSET)
            rc = RenderCamera(scene, lens.camera(CAM) if lens else CAM, lambda: T, lambda: (D, 8.0),
                              np.random.default_rng([seed, 1]), exposure_us=3000.0)
            rc.connect()
            frame = rc.capture(timeout=30.0)
            rc.close()
            if lens:
                frame = dataclasses.replace(frame, image=lens.apply(frame.image, np.asarray(frame.meta["truth"]["K"])))
            measure = make_measure(ENTS, CAM, tcp_T_cam, base_T_part, focus_distance_mm=lambda s: D,
                                   calibration=true_calibration() if case == "calibrated" else None)
            truth = frame.meta["truth"]["entities"]
            for name, m in measure(frame, setting).items():
                out[case].append(m.length_mm - truth[name]["length_mm"] if m.ok else math.nan)
    return {k: np.array(v) for k, v in out.items()}


def rms(e):
    return float(np.sqrt(np.mean(e ** 2)))


def test_a_distorting_lens_biases_the_nominal_measurement_and_the_calibration_removes_it(errors):
    ideal, nominal, cal = errors["ideal"], errors["nominal"], errors["calibrated"]
    assert np.isfinite(ideal).all() and np.isfinite(cal).all() and np.isfinite(nominal).all()
    # k1 = -0.05 shrinks the image towards its edges: every rim edge measures short, by ~0.06 mm
    assert nominal.mean() < -0.03 and rms(nominal) > 8 * rms(ideal)
    # with the calibration: no bias, and within 2x of the ideal lens's error (two resamplings:
    # the simulated lens's and the undistortion's; 20 edges gave 0.0069 mm against 0.0044 mm)
    assert abs(cal.mean()) < 0.005 and rms(cal) < 2.0 * rms(ideal) and np.abs(cal).max() < 0.03
