"""RenderCamera: a drivers.protocols.Camera whose frames are rendered from the simulated cell.

Each ``capture()`` asks ``pose_source()`` where the camera actually is (the pose the
simulated robot reached, with its positioning error) and ``lens_source()`` for the lens
state ``(focus_distance_mm, f_number)``, renders the part (sim/render.py) with the
configured exposure and gain, and returns a ``Frame`` whose ``meta['truth']`` holds the
ground truth (entity endpoints and lengths in the true image, the true pose, K, lens).

``pose_source`` returns ``cam_T_part`` (default) or, with ``pose_kind='base_T_cam'``,
``base_T_cam`` (then ``base_T_part``, the fixture, is required). The camera object is
duck-typed like planner.camera.CameraModel (focal_length_mm, f_number, d, intrinsics(d),
pixel_pitch_mm, width_px, height_px); sim does not import the planner.

For sim/sim_camera.SimCamera, pass ``render=rc.render_frame``:
``render_frame(exposure_us=, gain_db=, frame_id=) -> (image, meta)``.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from common.transforms import invert
from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, SetpointOutOfRange
from drivers.protocols import Frame
from sim.render import Scene, SensorModel, render


class RenderCamera:
    def __init__(self, scene: Scene, camera, pose_source: Callable[[], np.ndarray],
                 lens_source: Callable[[], tuple], rng: np.random.Generator, *,
                 pose_kind: str = "cam_T_part", base_T_part=None, sensor: SensorModel | None = None,
                 exposure_us: float = 10000.0, gain_db: float = 0.0, max_gain_db: float = 24.0,
                 supersample: int | None = None, name: str = "camera"):
        if pose_kind not in ("cam_T_part", "base_T_cam"):
            raise ValueError(f"pose_kind: must be 'cam_T_part' or 'base_T_cam', got {pose_kind!r}")
        if pose_kind == "base_T_cam" and base_T_part is None:
            raise ValueError("base_T_part: required when pose_kind='base_T_cam'")
        if not isinstance(rng, np.random.Generator):
            raise ValueError("rng: a numpy.random.Generator is required")
        self.name = name
        self.scene, self.camera = scene, camera
        self.pose_source, self.lens_source = pose_source, lens_source
        self.pose_kind = pose_kind
        self.base_T_part = None if base_T_part is None else np.asarray(base_T_part, float)
        self.sensor = sensor or SensorModel()
        self.max_gain_db = float(max_gain_db)
        self.supersample = supersample
        self._rng = rng
        self._connected = False
        self._frame_id = 0
        self.exposure_us, self.gain_db = float(exposure_us), float(gain_db)

    # ---------------------------------------------------------------- Device
    def connect(self) -> None:
        self._connected = True

    def close(self) -> None:
        self._connected = False

    @property
    def connected(self) -> bool:
        return self._connected

    # ---------------------------------------------------------------- Camera
    def configure(self, exposure_us: float, gain_db: float) -> None:
        if not (np.isfinite(exposure_us) and exposure_us > 0):
            raise SetpointOutOfRange(f"exposure {exposure_us} us is below the limit > 0", device=self.name)
        if not (0.0 <= gain_db <= self.max_gain_db):
            raise SetpointOutOfRange(f"gain {gain_db} dB outside [0, {self.max_gain_db}]", device=self.name)
        self.exposure_us, self.gain_db = float(exposure_us), float(gain_db)

    def cam_T_part(self) -> np.ndarray:
        try:
            T = np.asarray(self.pose_source(), float)
        except Exception as exc:  # a sim source failing is a device fault, not a crash
            raise DeviceFault(f"pose source failed: {exc}", device=self.name) from exc
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise DeviceFault(f"pose source returned an invalid transform (shape {T.shape})", device=self.name)
        return invert(T) @ self.base_T_part if self.pose_kind == "base_T_cam" else T

    def lens_state(self) -> tuple[float, float]:
        try:
            D, N = self.lens_source()
        except Exception as exc:
            raise DeviceFault(f"lens source failed: {exc}", device=self.name) from exc
        return float(D), float(N)

    def render_frame(self, exposure_us: float | None = None, gain_db: float | None = None,
                     frame_id: int = 0):
        """(image, meta) for sim_camera.SimCamera's ``render`` hook."""
        T = self.cam_T_part()
        D, N = self.lens_state()
        try:
            res = render(self.scene, self.camera, T, focus_distance_mm=D, f_number=N,
                         exposure_us=self.exposure_us if exposure_us is None else exposure_us,
                         gain_db=self.gain_db if gain_db is None else gain_db,
                         sensor=self.sensor, rng=self._rng, supersample=self.supersample)
        except ValueError as exc:
            raise DeviceFault(f"cannot render: {exc}", device=self.name) from exc
        return res.image, {"source": "render", "truth": res.truth, "frame_id": frame_id}

    def capture(self, timeout: float | None = None) -> Frame:
        """Render a frame. Raises DeviceTimeout if rendering took longer than ``timeout``."""
        if not self._connected:
            raise DeviceConnectionError("not connected (call connect())", device=self.name)
        t0 = time.monotonic()
        self._frame_id += 1
        image, meta = self.render_frame(self.exposure_us, self.gain_db, self._frame_id)
        if timeout is not None and time.monotonic() - t0 > timeout:
            raise DeviceTimeout(f"rendering took longer than the {timeout} s timeout", device=self.name)
        return Frame(image=image, timestamp=time.time(), exposure_us=self.exposure_us,
                     gain_db=self.gain_db, frame_id=self._frame_id, meta=meta)
