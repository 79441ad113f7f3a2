"""Cameras through OpenCV: a live/stream camera (``opencv``) and a replay camera (``replay``).

``OpenCVCamera`` wraps ``cv2.VideoCapture`` on a V4L2 device index or path, a
video file, or an image-sequence pattern (``frames/img_%04d.png``). Exposure and
gain are set and read back; where the backend ignores them (files always do,
many webcams partly do) a ``RuntimeWarning`` says so and the frame metadata
records what was actually applied. ``capture()`` runs the read in a worker thread
and raises ``DeviceTimeout`` when it does not return in time.

``ReplayCamera`` plays recorded images back: a folder of images (sorted by name;
an optional ``<image>.json`` sidecar with ``exposure_us``, ``gain_db``,
``timestamp`` is carried into the frame) or a video file.

Every frame goes through ``check_frame``: empty, all black or all saturated
(beyond a fraction) is a ``DeviceFault``.
"""
from __future__ import annotations

import concurrent.futures
import json
import os
import threading
import time
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import DeviceConnectionError, DeviceFault, DeviceTimeout
from .protocols import Frame

if TYPE_CHECKING:
    import cv2

IMAGE_EXTENSIONS = (".png", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".jpg", ".jpeg")


@dataclass(frozen=True)
class FrameChecks:
    """Levels in 8-bit DN (scaled to the image's full scale for 16-bit images)."""
    black_level: int = 4
    saturation_level: int = 250
    max_black_fraction: float = 0.98
    max_saturated_fraction: float = 0.98

    @classmethod
    def from_camera_config(cls, cfg) -> "FrameChecks":
        return cls(cfg.black_level, cfg.saturation_level, cfg.max_black_fraction,
                   cfg.max_saturated_fraction)


def check_frame(image, checks: FrameChecks = FrameChecks(), *, device: str = "camera") -> None:
    """Raise ``DeviceFault`` for an empty, all-black or saturated frame.

    image: (H, W) or (H, W, C) array, uint8, uint16 or float in [0, 1].
    """
    if image is None or not isinstance(image, np.ndarray) or image.size == 0:
        raise DeviceFault("empty frame", device=device, code="empty")
    if image.dtype == np.uint8:
        scale = 1.0
    elif image.dtype == np.uint16:
        scale = 65535.0 / 255.0
    elif np.issubdtype(image.dtype, np.floating):
        scale = 1.0 / 255.0
    else:
        raise DeviceFault(f"unsupported pixel type {image.dtype}", device=device, code="format")
    black = float(np.mean(image <= checks.black_level * scale))
    if black > checks.max_black_fraction:
        raise DeviceFault(f"frame is black: {black:.1%} of pixels <= {checks.black_level} DN "
                          f"(limit {checks.max_black_fraction:.1%})", device=device, code="black")
    sat = float(np.mean(image >= checks.saturation_level * scale))
    if sat > checks.max_saturated_fraction:
        raise DeviceFault(f"frame is saturated: {sat:.1%} of pixels >= {checks.saturation_level} DN "
                          f"(limit {checks.max_saturated_fraction:.1%})", device=device, code="saturated")


def _to_gray(image: np.ndarray) -> np.ndarray:
    import cv2

    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    if image.ndim == 3 and image.shape[2] == 1:
        return image[:, :, 0]
    return image


class OpenCVCamera:
    """Camera backend ``opencv``. Implements ``drivers.protocols.Camera``.

    ``exposure_unit_us``: what one unit of ``CAP_PROP_EXPOSURE`` is in microseconds
    for this device (many UVC cameras under V4L2: 100 us).
    """

    def __init__(self, source: int | str, *, exposure_us: float | None = None,
                 gain_db: float | None = None, exposure_unit_us: float = 1.0,
                 capture_timeout_s: float = 2.0, grayscale: bool = True,
                 checks: FrameChecks = FrameChecks(), name: str = "camera"):
        self.name = name
        self.source = source
        self.exposure_us = exposure_us
        self.gain_db = gain_db
        self.exposure_unit_us = exposure_unit_us
        self.capture_timeout_s = capture_timeout_s
        self.grayscale = grayscale
        self.checks = checks
        self.applied: dict[str, float | None] = {"exposure_us": None, "gain_db": None}
        self._cap: cv2.VideoCapture | None = None
        self._pool: concurrent.futures.ThreadPoolExecutor | None = None
        self._frame_id = 0
        self._lock = threading.Lock()

    @property
    def connected(self) -> bool:
        return self._cap is not None

    def connect(self) -> None:
        import cv2

        with self._lock:
            if self._cap is not None:
                return
            cap = cv2.VideoCapture(self.source)
            if not cap.isOpened():
                cap.release()
                raise DeviceConnectionError(f"cannot open video source {self.source!r}", device=self.name)
            self._cap = cap
            self._pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="opencv-camera")
        if self.exposure_us is not None or self.gain_db is not None:
            self.configure(self.exposure_us if self.exposure_us is not None else 10000.0,
                           self.gain_db if self.gain_db is not None else 0.0)

    def close(self) -> None:
        with self._lock:
            cap, self._cap = self._cap, None
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if cap is not None:
            cap.release()

    def configure(self, exposure_us: float, gain_db: float) -> None:
        """Set exposure and gain, read both back; warn where the backend ignores them."""
        import cv2

        if exposure_us <= 0:
            from .errors import SetpointOutOfRange
            raise SetpointOutOfRange(f"exposure {exposure_us} us is below the limit > 0", device=self.name)
        cap, _ = self._require()
        self.exposure_us, self.gain_db = float(exposure_us), float(gain_db)
        want_e = exposure_us / self.exposure_unit_us
        cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)       # V4L2: 1 = manual; ignored elsewhere
        ok_e = cap.set(cv2.CAP_PROP_EXPOSURE, want_e)
        got_e = cap.get(cv2.CAP_PROP_EXPOSURE)
        ok_g = cap.set(cv2.CAP_PROP_GAIN, gain_db)
        got_g = cap.get(cv2.CAP_PROP_GAIN)
        e_applied = ok_e and got_e > 0 and abs(got_e - want_e) <= 0.01 * abs(want_e) + 1e-9
        g_applied = ok_g and abs(got_g - gain_db) <= 0.01 * abs(gain_db) + 1e-6
        self.applied = {"exposure_us": got_e * self.exposure_unit_us if e_applied else None,
                        "gain_db": got_g if g_applied else None}
        ignored = [f"exposure {exposure_us:g} us (read back {got_e:g})"] if not e_applied else []
        if not g_applied:
            ignored.append(f"gain {gain_db:g} dB (read back {got_g:g})")
        if ignored:
            warnings.warn(f"{self.name}: the video backend ignored " + " and ".join(ignored),
                          RuntimeWarning, stacklevel=2)

    def capture(self, timeout: float | None = None) -> Frame:
        cap, pool = self._require()
        timeout = self.capture_timeout_s if timeout is None else timeout
        fut = pool.submit(cap.read)
        try:
            ok, image = fut.result(timeout)
        except concurrent.futures.TimeoutError:
            raise DeviceTimeout(f"no frame within {timeout:g} s", device=self.name) from None
        except Exception as exc:  # cv2.error
            raise DeviceFault(f"capture failed: {exc}", device=self.name, code="capture") from None
        if not ok or image is None:
            raise DeviceFault(f"no frame from {self.source!r} (end of stream or device error)",
                              device=self.name, code="empty")
        if self.grayscale:
            image = _to_gray(image)
        check_frame(image, self.checks, device=self.name)
        self._frame_id += 1
        return Frame(image=image, timestamp=time.time(), exposure_us=float(self.exposure_us or 0.0),
                     gain_db=float(self.gain_db or 0.0), frame_id=self._frame_id,
                     meta={"source": self.source, "exposure_applied_us": self.applied["exposure_us"],
                           "gain_applied_db": self.applied["gain_db"]})

    def _require(self) -> tuple[cv2.VideoCapture, concurrent.futures.ThreadPoolExecutor]:
        """The open capture and its reader thread; DeviceConnectionError when not connected."""
        cap, pool = self._cap, self._pool
        if cap is None or pool is None:
            raise DeviceConnectionError("not connected (call connect())", device=self.name)
        return cap, pool


class ReplayCamera:
    """Camera backend ``replay``: recorded images from a folder, or a video file."""

    def __init__(self, source: str, *, loop: bool = False, grayscale: bool = True,
                 checks: FrameChecks = FrameChecks(), name: str = "camera"):
        self.name = name
        self.source = os.fspath(source)
        self.loop = loop
        self.grayscale = grayscale
        self.checks = checks
        self.exposure_us = 0.0
        self.gain_db = 0.0
        self._files: list[str] | None = None
        self._video: OpenCVCamera | None = None
        self._index = 0
        self._frame_id = 0

    @property
    def connected(self) -> bool:
        return self._files is not None or self._video is not None

    def connect(self) -> None:
        if self.connected:
            return
        if os.path.isdir(self.source):
            files = sorted(os.path.join(self.source, f) for f in os.listdir(self.source)
                           if f.lower().endswith(IMAGE_EXTENSIONS))
            if not files:
                raise DeviceConnectionError(f"no images ({', '.join(IMAGE_EXTENSIONS)}) in {self.source}",
                                            device=self.name)
            self._files = files
        elif os.path.isfile(self.source):
            v = OpenCVCamera(self.source, grayscale=self.grayscale, checks=self.checks, name=self.name)
            v.connect()
            self._video = v
        else:
            raise DeviceConnectionError(f"replay source not found: {self.source}", device=self.name)
        self._index = 0

    def close(self) -> None:
        if self._video is not None:
            self._video.close()
        self._video = None
        self._files = None

    def configure(self, exposure_us: float, gain_db: float) -> None:
        """Recorded images cannot be re-exposed: the values are noted, and a warning says so."""
        self.exposure_us, self.gain_db = float(exposure_us), float(gain_db)
        warnings.warn(f"{self.name}: replay ignores exposure/gain (frames carry their recorded values)",
                      RuntimeWarning, stacklevel=2)

    def __len__(self) -> int:
        return len(self._files) if self._files is not None else 0

    def capture(self, timeout: float | None = None) -> Frame:
        import cv2

        if self._video is not None:
            try:
                f = self._video.capture(timeout)
            except DeviceFault as exc:
                if exc.code == "empty" and self.loop and self._video._frame_id > 0:
                    self._video._require()[0].set(cv2.CAP_PROP_POS_FRAMES, 0)
                    f = self._video.capture(timeout)
                else:
                    raise
            self._frame_id += 1
            return Frame(f.image, f.timestamp, self.exposure_us, self.gain_db, self._frame_id,
                         {"source": self.source, "index": self._frame_id - 1})
        if self._files is None:
            raise DeviceConnectionError("not connected (call connect())", device=self.name)
        if self._index >= len(self._files):
            if not self.loop:
                raise DeviceFault(f"replay exhausted after {len(self._files)} images", device=self.name,
                                  code="end")
            self._index = 0
        path = self._files[self._index]
        self._index += 1
        image = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if image is None:
            raise DeviceFault(f"cannot read image {path}", device=self.name, code="empty")
        if self.grayscale:
            image = _to_gray(image)
        check_frame(image, self.checks, device=self.name)
        meta = {"source": path, "index": self._index - 1}
        exposure, gain, stamp = self.exposure_us, self.gain_db, os.path.getmtime(path)
        side = os.path.splitext(path)[0] + ".json"
        if os.path.isfile(side):
            try:
                with open(side, encoding="utf-8") as fh:
                    rec = json.load(fh)
            except (OSError, ValueError) as exc:
                raise DeviceFault(f"bad sidecar {side}: {exc}", device=self.name, code="sidecar") from None
            exposure = float(rec.get("exposure_us", exposure))
            gain = float(rec.get("gain_db", gain))
            stamp = float(rec.get("timestamp", stamp))
            meta["recorded"] = rec
        self._frame_id += 1
        return Frame(image, stamp, exposure, gain, self._frame_id, meta)
