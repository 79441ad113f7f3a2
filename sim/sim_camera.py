"""In-process camera (backend ``sim``).

The rendering camera plugs in through ``render``: a callable
``render(exposure_us=..., gain_db=..., frame_id=...) -> image`` or
``-> (image, meta)`` (image (H, W) uint8/uint16 or float in [0, 1]; meta is merged
into ``Frame.meta``, e.g. the ground-truth pose). The renderer holds its own
references to the robot and lens it renders from. Without ``render`` the camera
returns a synthetic test pattern: a checkerboard (32 px squares, 60/180 DN at the
nominal exposure) whose brightness scales with exposure and gain
(``10**(gain_db/20)``), plus optional Gaussian noise, so over-exposure saturates
and the frame checks of the real cameras apply unchanged.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from drivers.errors import DeviceConnectionError, DeviceFault, SetpointOutOfRange
from drivers.opencv_camera import FrameChecks, check_frame
from drivers.protocols import Frame


def checker_pattern(height: int, width: int, *, square_px: int = 32, low: float = 60.0,
                    high: float = 180.0) -> np.ndarray:
    """(height, width) float64 checkerboard of ``low``/``high`` DN."""
    yy, xx = np.mgrid[0:height, 0:width]
    board = ((yy // square_px + xx // square_px) % 2).astype(bool)
    return np.where(board, high, low).astype(float)


class SimCamera:
    def __init__(self, width: int = 512, height: int = 480, *, render: Callable | None = None,
                 exposure_us: float = 10000.0, gain_db: float = 0.0,
                 nominal_exposure_us: float = 10000.0, noise_dn: float = 0.0, seed: int | None = 0,
                 checks: FrameChecks = FrameChecks(), name: str = "camera"):
        self.name = name
        self.width, self.height = int(width), int(height)
        self.render = render
        self.exposure_us, self.gain_db = float(exposure_us), float(gain_db)
        self.nominal_exposure_us = float(nominal_exposure_us)
        self.noise_dn = float(noise_dn)
        self.checks = checks
        self._rng = np.random.default_rng(seed)
        self._pattern: np.ndarray | None = None
        self._frame_id = 0
        self._connected = False
        self._fault: str | None = None

    @classmethod
    def from_camera_config(cls, cam_cfg, render: Callable | None = None, name: str = "camera") -> "SimCamera":
        sim = cam_cfg.sim
        return cls(cam_cfg.intrinsics.width_px, cam_cfg.intrinsics.height_px, render=render,
                   exposure_us=cam_cfg.exposure_us, gain_db=cam_cfg.gain_db,
                   nominal_exposure_us=float(sim.get("nominal_exposure_us", cam_cfg.exposure_us)),
                   noise_dn=float(sim.get("noise_dn", 0.0)), seed=int(sim.get("seed", 0)),
                   checks=FrameChecks.from_camera_config(cam_cfg), name=name)

    @property
    def connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        self._connected = True

    def close(self) -> None:
        self._connected = False

    def inject(self, fault: str | None) -> None:
        """``"black"`` (lens cap on), ``"no_frame"`` (next captures return nothing), or None."""
        if fault not in (None, "black", "no_frame"):
            raise ValueError(f"unknown fault {fault!r}")
        self._fault = fault

    def configure(self, exposure_us: float, gain_db: float) -> None:
        if not exposure_us > 0:
            raise SetpointOutOfRange(f"exposure {exposure_us} us is below the limit > 0", device=self.name)
        if not 0 <= gain_db <= 48:
            raise SetpointOutOfRange(f"gain {gain_db} dB outside [0, 48]", device=self.name)
        self.exposure_us, self.gain_db = float(exposure_us), float(gain_db)

    def capture(self, timeout: float | None = None) -> Frame:
        if not self._connected:
            raise DeviceConnectionError("not connected (call connect())", device=self.name)
        if self._fault == "no_frame":
            raise DeviceFault("no frame (end of stream or device error)", device=self.name, code="empty")
        self._frame_id += 1
        meta: dict = {}
        if self.render is not None:
            out = self.render(exposure_us=self.exposure_us, gain_db=self.gain_db, frame_id=self._frame_id)
            image, meta = (out if isinstance(out, tuple) else (out, {}))
            meta = dict(meta)
            meta.setdefault("source", "render")
        else:
            if self._pattern is None:
                self._pattern = checker_pattern(self.height, self.width)
            k = self.exposure_us / self.nominal_exposure_us * 10.0 ** (self.gain_db / 20.0)
            img = self._pattern * k
            if self.noise_dn > 0:
                img = img + self._rng.normal(0.0, self.noise_dn, img.shape)
            image = np.clip(np.rint(img), 0, 255).astype(np.uint8)
            meta = {"source": "test_pattern", "pattern": "checker"}
        if self._fault == "black":
            image = np.zeros_like(image)
        check_frame(image, self.checks, device=self.name)
        return Frame(image=image, timestamp=time.time(), exposure_us=self.exposure_us,
                     gain_db=self.gain_db, frame_id=self._frame_id, meta=meta)
