"""Cameras: frame checks, sim test pattern, OpenCV on files/image sequences, replay folders."""
from __future__ import annotations

import json
import threading

import cv2
import numpy as np
import pytest

from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, SetpointOutOfRange
from drivers.opencv_camera import FrameChecks, OpenCVCamera, ReplayCamera, check_frame
from sim.sim_camera import SimCamera, checker_pattern


def gradient(h=48, w=64, lo=20, hi=200):
    return np.tile(np.linspace(lo, hi, w), (h, 1)).astype(np.uint8)


# ---------------------------------------------------------------- frame checks
def test_check_frame_accepts_normal_image():
    check_frame(gradient())
    check_frame((gradient().astype(np.uint16) * 257))
    check_frame(gradient() / 255.0)


@pytest.mark.parametrize("image,code", [
    (np.zeros((10, 10), np.uint8), "black"),
    (np.full((10, 10), 255, np.uint8), "saturated"),
    (np.full((10, 10), 65535, np.uint16), "saturated"),
    (np.zeros((0, 10), np.uint8), "empty"),
    (None, "empty"),
])
def test_check_frame_faults(image, code):
    with pytest.raises(DeviceFault) as ei:
        check_frame(image)
    assert ei.value.code == code


def test_check_frame_threshold_is_a_fraction():
    img = np.zeros((100, 100), np.uint8)
    img[:3] = 128                       # 97 % black: below the 98 % limit
    check_frame(img)
    with pytest.raises(DeviceFault, match="97.0%"):
        check_frame(img, FrameChecks(max_black_fraction=0.9))


# ---------------------------------------------------------------- sim camera
def test_sim_pattern_scales_with_exposure_and_gain():
    cam = SimCamera(64, 48, exposure_us=1000, nominal_exposure_us=1000)
    cam.connect()
    f1 = cam.capture()
    np.testing.assert_array_equal(f1.image, checker_pattern(48, 64).astype(np.uint8))
    cam.configure(1500, 20 * np.log10(1.2))
    f2 = cam.capture()
    assert sorted(np.unique(f2.image)) == [108, 255]           # 60*1.8, 180*1.8 clipped
    assert (f2.frame_id, f2.exposure_us) == (2, 1500)
    cam.configure(10000, 0)
    with pytest.raises(DeviceFault) as ei:                     # everything clipped
        cam.capture()
    assert ei.value.code == "saturated"


def test_sim_render_hook_and_faults():
    calls = []

    def render(exposure_us, gain_db, frame_id):
        calls.append((exposure_us, gain_db, frame_id))
        return gradient(), {"truth": 1}

    cam = SimCamera(64, 48, render=render)
    with pytest.raises(DeviceConnectionError):
        cam.capture()
    cam.connect()
    f = cam.capture()
    assert f.meta == {"truth": 1, "source": "render"} and calls == [(10000.0, 0.0, 1)]
    cam.inject("black")
    with pytest.raises(DeviceFault, match="black"):
        cam.capture()
    cam.inject("no_frame")
    with pytest.raises(DeviceFault):
        cam.capture()
    with pytest.raises(SetpointOutOfRange):
        cam.configure(-1, 0)


def test_sim_noise_is_seeded():
    a = SimCamera(32, 32, noise_dn=2.0, seed=3); a.connect()
    b = SimCamera(32, 32, noise_dn=2.0, seed=3); b.connect()
    np.testing.assert_array_equal(a.capture().image, b.capture().image)


# ---------------------------------------------------------------- opencv camera
@pytest.fixture
def sequence(tmp_path):
    for i in range(3):
        img = gradient()
        img[0, 0] = i
        cv2.imwrite(str(tmp_path / f"img_{i:03d}.png"), img)
    return tmp_path


def test_opencv_image_sequence_and_ignored_settings(sequence):
    cam = OpenCVCamera(str(sequence / "img_%03d.png"), capture_timeout_s=2.0)
    assert not cam.connected                      # no I/O in the constructor
    cam.connect()
    try:
        with pytest.warns(RuntimeWarning, match="ignored exposure"):
            cam.configure(5000, 3.0)
        assert cam.applied["exposure_us"] is None
        frames = [cam.capture() for _ in range(3)]
        assert [f.image[0, 0] for f in frames] == [0, 1, 2]
        assert frames[0].image.ndim == 2 and frames[-1].frame_id == 3
        assert frames[0].meta["exposure_applied_us"] is None
        with pytest.raises(DeviceFault) as ei:
            cam.capture()
        assert ei.value.code == "empty"
    finally:
        cam.close()


def test_opencv_video_file(tmp_path):
    path = str(tmp_path / "clip.avi")
    w = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    assert w.isOpened()
    for _ in range(4):
        w.write(cv2.cvtColor(gradient(), cv2.COLOR_GRAY2BGR))
    w.release()
    cam = OpenCVCamera(path)
    cam.connect()
    try:
        f = cam.capture()
        assert f.image.shape == (48, 64)
        assert abs(float(f.image.mean()) - float(gradient().mean())) < 3
    finally:
        cam.close()


def test_opencv_missing_source():
    cam = OpenCVCamera("/nonexistent/video_%03d.png")
    with pytest.raises(DeviceConnectionError, match="cannot open"):
        cam.connect()
    with pytest.raises(DeviceConnectionError, match="not connected"):
        cam.capture()


def test_opencv_capture_timeout(sequence):
    cam = OpenCVCamera(str(sequence / "img_%03d.png"), capture_timeout_s=0.1)
    cam.connect()
    release = threading.Event()

    class Stuck:
        def read(self):
            release.wait(5)
            return False, None

        def release(self):
            pass

    real = cam._cap
    cam._cap = Stuck()
    try:
        with pytest.raises(DeviceTimeout, match="0.1 s"):
            cam.capture()
    finally:
        release.set()
        cam.close()
        real.release()


# ---------------------------------------------------------------- replay
def test_replay_folder_with_sidecars(sequence):
    (sequence / "img_001.json").write_text(json.dumps({"exposure_us": 1234, "gain_db": 1.5, "timestamp": 42.0}))
    (sequence / "notes.txt").write_text("not an image")
    cam = ReplayCamera(str(sequence))
    cam.connect()
    assert len(cam) == 3
    f0, f1, f2 = (cam.capture() for _ in range(3))
    assert (f1.exposure_us, f1.gain_db, f1.timestamp) == (1234.0, 1.5, 42.0)
    assert f0.meta["source"].endswith("img_000.png") and f2.frame_id == 3
    with pytest.raises(DeviceFault) as ei:
        cam.capture()
    assert ei.value.code == "end"
    cam.close()


def test_replay_loop_and_configure_warns(sequence):
    cam = ReplayCamera(str(sequence), loop=True)
    cam.connect()
    with pytest.warns(RuntimeWarning, match="replay ignores"):
        cam.configure(100, 0)
    ids = [int(cam.capture().image[0, 0]) for _ in range(5)]
    assert ids == [0, 1, 2, 0, 1]
    cam.close()


def test_replay_bad_sources(tmp_path):
    with pytest.raises(DeviceConnectionError, match="no images"):
        ReplayCamera(str(tmp_path)).connect()
    with pytest.raises(DeviceConnectionError, match="not found"):
        ReplayCamera(str(tmp_path / "missing")).connect()


def test_replay_checks_frames(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((20, 20), np.uint8))
    cam = ReplayCamera(str(tmp_path))
    cam.connect()
    with pytest.raises(DeviceFault, match="black"):
        cam.capture()
