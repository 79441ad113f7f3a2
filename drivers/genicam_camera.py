"""GenICam cameras over GigE Vision (or USB3 Vision) through Aravis (backend ``genicam``).

Aravis 0.8 (Debian's ``gir1.2-aravis-0.8``) is the open-source GenICam stack: GigE Vision
discovery, GVCP control, GVSP streaming with packet resend, and the camera's GenApi XML.
Python reaches it through GObject introspection (PyGObject, ``gi``).

- ``connect()`` finds the camera by serial number, device id (``Vendor-Model-Serial``),
  physical id (MAC), IP address, or user id (``DeviceUserID``); a camera that is not found
  is a ``DeviceConnectionError`` naming the id, the interfaces searched and the cameras
  seen. It then sets the sensor window (``Width``/``Height``/``OffsetX``/``OffsetY``),
  ``PixelFormat``, ``AcquisitionMode`` Continuous, ``TriggerMode`` On with
  ``TriggerSource`` Software, exposure and gain, and starts streaming.
- Features go through typed accessors (``set_float``, ``set_integer``, ``set_enum``,
  ``execute``): a value outside the camera's own range (its GenApi bounds, increment, or
  enumeration entries) is a ``SetpointOutOfRange`` naming the feature and the allowed
  range, raised before anything is written; every write is read back.
- ``capture(timeout)`` drops frames left in the stream, sends ``TriggerSoftware`` and
  waits for the buffer: none in time is ``DeviceTimeout``; a buffer whose status is not
  SUCCESS (missing packets after the resends, size mismatch, ...) is a ``DeviceFault``
  (code ``incomplete``, ``size`` ...); a frame of another size or pixel format than set is a
  ``DeviceFault`` (code ``size``). The frame carries the camera's frame id and timestamps
  (device clock and host receive time); a gap in frame ids is counted in ``meta``.
- A lost control channel (a cable pull, the camera gone) is seen as a command unanswered after
  Aravis's GVCP retries: that capture and every later one is a ``DeviceConnectionError`` (at
  once), until ``connect()`` opens the camera again (the PackML Reset/Clear connects devices).
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import DeviceConnectionError, DeviceFault, DeviceTimeout, SetpointOutOfRange
from .opencv_camera import FrameChecks, check_frame
from .protocols import Frame

PIXEL_FORMATS = {"Mono8": np.uint8, "Mono12": np.uint16, "Mono16": np.uint16}
# the GigE stream's packet counters (Aravis's GvStream infos): missing = still missing after the resends
STREAM_COUNTERS = ("n_received_packets", "n_missing_packets", "n_resend_requests", "n_resent_packets",
                   "n_duplicated_packets")
"""Pixel formats the backend takes: unpacked, one sample per pixel (Mono12 in 16-bit words)."""


def _aravis():
    """The Aravis 0.8 namespace and GLib; DeviceConnectionError when the stack is missing."""
    try:
        import gi
        gi.require_version("Aravis", "0.8")
        from gi.repository import Aravis, GLib
    except (ImportError, ValueError) as exc:
        raise DeviceConnectionError(f"the GenICam stack is not installed ({exc}): install Debian's "
                                    "gir1.2-aravis-0.8 and PyGObject (make setup does both)",
                                    device="camera") from None
    return Aravis, GLib


def _user_id(Aravis, device_id: str) -> str | None:
    """A camera's ``DeviceUserID`` (None when it has none or cannot be opened)."""
    _, GLib = _aravis()
    try:
        dev = Aravis.Camera.new(device_id).get_device()
        return str(dev.get_string_feature_value("DeviceUserID")) if dev.get_feature("DeviceUserID") else None
    except GLib.Error:
        return None


@dataclass(frozen=True)
class GenicamSettings:
    """What connect() sets, from the cell's ``camera`` section."""
    width: int
    height: int
    offset_x: int = 0
    offset_y: int = 0
    pixel_format: str = "Mono8"
    packet_size: int | None = None        # GigE: bytes per GVSP packet; None: negotiated
    packet_resend: bool = True            # GigE: ask for lost packets again
    stream_buffers: int = 4


class GenicamCamera:
    """Camera backend ``genicam``. Implements ``drivers.protocols.Camera``."""

    def __init__(self, device: str, settings: GenicamSettings, *, exposure_us: float = 10000.0,
                 gain_db: float = 0.0, capture_timeout_s: float = 2.0,
                 checks: FrameChecks = FrameChecks(), name: str = "camera"):
        if settings.pixel_format not in PIXEL_FORMATS:
            raise ValueError(f"pixel format {settings.pixel_format!r}: one of {', '.join(PIXEL_FORMATS)}")
        self.name = name
        self.device = str(device)
        self.settings = settings
        self.exposure_us, self.gain_db = float(exposure_us), float(gain_db)
        self.capture_timeout_s = float(capture_timeout_s)
        self.checks = checks
        self.info: dict[str, str] = {}
        self.frames_missed = 0
        self._cam: Any = None
        self._stream: Any = None
        self._lost = threading.Event()
        self._last_frame_id: int | None = None
        self._format_value = 0
        self._unanswered = 0
        self._lock = threading.RLock()

    # ------------------------------------------------------------------ connection
    @property
    def connected(self) -> bool:
        return self._cam is not None and not self._lost.is_set()

    def connect(self) -> None:
        """Open the camera, set it up and start streaming; idempotent; reopens a lost camera."""
        with self._lock:
            if self.connected:
                return
            self._teardown()
            Aravis, _ = _aravis()
            device_id = self._find(Aravis)
            try:
                self._cam = self._call(Aravis.Camera.new, device_id)
            except DeviceConnectionError as exc:
                raise DeviceConnectionError(f"cannot open {self.device!r} ({device_id}): {exc}",
                                            device=self.name) from None
            self._lost.clear()
            # Not Aravis's control-lost signal: its handler would run Python on Aravis's heartbeat
            # thread, which a finalize on this thread (holding the GIL) may be joining.
            try:
                self._setup(Aravis)
            except BaseException:
                self._teardown()
                raise

    def _find(self, Aravis) -> str:
        """The Aravis device id of the camera named ``self.device``."""
        Aravis.update_device_list()
        seen = []
        for i in range(Aravis.get_n_devices()):
            ids = {Aravis.get_device_id(i), Aravis.get_device_serial_nbr(i), Aravis.get_device_address(i),
                   Aravis.get_device_physical_id(i)}
            seen.append(f"{Aravis.get_device_id(i)} at {Aravis.get_device_address(i)}")
            if self.device in ids:
                return str(Aravis.get_device_id(i))
        for i in range(Aravis.get_n_devices()):             # a user id: ask each camera its name
            if _user_id(Aravis, Aravis.get_device_id(i)) == self.device:
                return str(Aravis.get_device_id(i))
        interfaces = [Aravis.get_interface_id(i) for i in range(Aravis.get_n_interfaces())]
        raise DeviceConnectionError(
            f"camera {self.device!r} not found (searched by serial, device id, address, MAC and user id on "
            f"interfaces {', '.join(interfaces) or 'none'}; cameras seen: {', '.join(seen) or 'none'})",
            device=self.name)

    def _setup(self, Aravis) -> None:
        s = self.settings
        self.info = {"vendor": self._cam.get_vendor_name(), "model": self._cam.get_model_name(),
                     "serial": self._cam.get_device_serial_number(), "device_id": self._cam.get_device_id()}
        for feature in ("OffsetX", "OffsetY"):     # a new window must fit: offsets to 0 first
            self.set_integer(feature, 0)
        self.set_integer("Width", s.width)
        self.set_integer("Height", s.height)
        self.set_integer("OffsetX", s.offset_x)
        self.set_integer("OffsetY", s.offset_y)
        self.set_enum("PixelFormat", s.pixel_format)
        self._format_value = int(self._call(self._cam.get_pixel_format))
        self.set_enum("AcquisitionMode", "Continuous")
        self.set_enum("TriggerMode", "On")
        self.set_enum("TriggerSource", "Software")
        self.configure(self.exposure_us, self.gain_db)
        if self._cam.is_gv_device():
            if s.packet_size is not None:
                self._call(self._cam.gv_set_packet_size, s.packet_size)
            else:
                self._call(self._cam.gv_auto_packet_size)
        self._stream = self._call(self._cam.create_stream, None, None)
        if isinstance(self._stream, Aravis.GvStream):
            self._stream.set_property("packet-resend", Aravis.GvStreamPacketResend.ALWAYS if s.packet_resend
                                      else Aravis.GvStreamPacketResend.NEVER)
        payload = self._call(self._cam.get_payload)
        for _ in range(s.stream_buffers):
            self._stream.push_buffer(Aravis.Buffer.new_allocate(payload))
        self._call(self._cam.start_acquisition)

    def close(self) -> None:
        with self._lock:
            self._teardown()

    def _teardown(self) -> None:
        """Stop streaming and free the stream and the device now (their threads, sockets and the
        camera's control privilege), not when the last Python reference happens to go."""
        cam, self._cam = self._cam, None
        stream, self._stream = self._stream, None
        self._last_frame_id = None
        self._unanswered = 0
        if cam is not None and not self._lost.is_set():
            try:
                cam.stop_acquisition()
            except Exception:       # a camera gone: nothing to stop
                pass
        for obj in (stream, cam):
            if obj is not None:
                obj.run_dispose()

    def _call(self, fn, *args):
        """Call Aravis; its GLib.Error becomes a DeviceConnectionError naming the call. A command
        left unanswered after Aravis's GVCP retries (a timeout) marks an open camera lost, whatever
        the command (a trigger, a feature write): the camera may have come back as another
        instance that never started streaming for this connection, so only connect() may use it."""
        _, GLib = _aravis()
        try:
            return fn(*args)
        except GLib.Error as exc:
            what, msg = getattr(fn, "__name__", "call"), exc.message
        del fn, args               # the error's traceback must not keep the camera (its sockets) alive
        if self._cam is not None and "timeout" in msg.lower():
            self._lost.set()
        raise DeviceConnectionError(f"{what}: {msg}", device=self.name)

    def _require(self):
        if self._cam is None:
            raise DeviceConnectionError("not connected (call connect())", device=self.name)
        if self._lost.is_set():
            raise DeviceConnectionError(f"control of {self.device!r} lost (camera gone or cable pulled; "
                                        "connect() opens it again)", device=self.name)
        return self._cam

    # ------------------------------------------------------------------ features
    def _node(self, feature: str):
        node = self._require().get_device().get_feature(feature)
        if node is None:
            raise SetpointOutOfRange(f"{feature}: the camera has no such feature", device=self.name)
        return node

    def get_float(self, feature: str) -> float:
        self._node(feature)
        return float(self._call(self._cam.get_float, feature))

    def get_integer(self, feature: str) -> int:
        self._node(feature)
        return int(self._call(self._cam.get_integer, feature))

    def get_enum(self, feature: str) -> str:
        self._node(feature)
        return str(self._call(self._cam.get_string, feature))

    def float_range(self, feature: str) -> tuple[float, float]:
        self._node(feature)
        lo, hi = self._call(self._cam.get_float_bounds, feature)
        return float(lo), float(hi)

    def integer_range(self, feature: str) -> tuple[int, int, int]:
        """(min, max, increment) of an integer feature, as the camera states them now."""
        self._node(feature)
        lo, hi = self._call(self._cam.get_integer_bounds, feature)
        inc = self._call(self._cam.get_integer_increment, feature)
        return int(lo), int(hi), max(1, int(inc))

    def enum_entries(self, feature: str) -> list[str]:
        self._node(feature)
        return [str(e) for e in self._call(self._cam.dup_available_enumerations_as_strings, feature)]

    def set_float(self, feature: str, value: float) -> float:
        lo, hi = self.float_range(feature)
        if not lo <= value <= hi:
            raise SetpointOutOfRange(f"{feature} {value:g} is outside the camera's range [{lo:g}, {hi:g}]",
                                     device=self.name)
        self._call(self._cam.set_float, feature, float(value))
        return self.get_float(feature)

    def set_integer(self, feature: str, value: int) -> int:
        lo, hi, inc = self.integer_range(feature)
        if not lo <= value <= hi or (value - lo) % inc:
            raise SetpointOutOfRange(f"{feature} {value} is outside the camera's range [{lo}, {hi}] "
                                     f"in steps of {inc}", device=self.name)
        self._call(self._cam.set_integer, feature, int(value))
        got = self.get_integer(feature)
        if got != value:
            raise DeviceFault(f"{feature} read back {got}, set {value}", device=self.name, code="readback")
        return got

    def set_enum(self, feature: str, value: str) -> str:
        entries = self.enum_entries(feature)
        if value not in entries:
            raise SetpointOutOfRange(f"{feature} {value!r} is not one of the camera's entries "
                                     f"({', '.join(entries)})", device=self.name)
        self._call(self._cam.set_string, feature, value)
        got = self.get_enum(feature)
        if got != value:
            raise DeviceFault(f"{feature} read back {got!r}, set {value!r}", device=self.name, code="readback")
        return got

    def execute(self, feature: str) -> None:
        self._node(feature)
        self._call(self._cam.execute_command, feature)

    def configure(self, exposure_us: float, gain_db: float) -> None:
        """``ExposureTime`` (us) and ``Gain`` (dB), each checked against the camera's range first,
        both before either is written; the values read back are kept."""
        with self._lock:
            for feature, value in (("ExposureTime", exposure_us), ("Gain", gain_db)):
                lo, hi = self.float_range(feature)
                if not lo <= value <= hi:
                    raise SetpointOutOfRange(f"{feature} {value:g} is outside the camera's range "
                                             f"[{lo:g}, {hi:g}]", device=self.name)
            self.exposure_us = self.set_float("ExposureTime", exposure_us)
            self.gain_db = self.set_float("Gain", gain_db)

    # ------------------------------------------------------------------ acquisition
    def capture(self, timeout: float | None = None) -> Frame:
        """Software-trigger one frame and wait at most ``timeout`` s (default capture_timeout_s) for it.
        A frame of an earlier trigger that arrives late (after its capture timed out) is told
        apart by its frame id and given back, never returned for this trigger."""
        timeout = self.capture_timeout_s if timeout is None else float(timeout)
        with self._lock:       # no local holds the camera or stream: a raised error's traceback
            self._require()    # must not keep their sockets open after close()
            while (old := self._stream.try_pop_buffer()) is not None:   # frames already queued: late ones
                self._stale(old)
                self._stream.push_buffer(old)
            t0, before = time.monotonic(), self._counters()
            cleared = _aravis()[0].BufferStatus.CLEARED
            try:
                self.execute("TriggerSoftware")
            except DeviceConnectionError:          # no answer within Aravis's GVCP retries: gone
                self._lost.set()
                raise
            self._unanswered += 1
            while True:
                left = t0 + timeout - time.monotonic()
                buf = self._stream.timeout_pop_buffer(int(left * 1e6)) if left > 0 else None
                if buf is None:
                    self._require()                  # control lost meanwhile: say so, not "timeout"
                    got = {k: v - before.get(k, 0) for k, v in self._counters().items()}
                    seen = (f" ({got['n_received_packets']} stream packets received since it)"
                            if "n_received_packets" in got else "")
                    raise DeviceTimeout(f"no frame within {timeout:g} s of the software trigger{seen}",
                                        device=self.name)
                try:
                    if buf.get_status() == cleared:     # handed back unfilled: no frame, no frame id
                        continue
                    if not self._stale(buf):
                        return self._frame(buf, t0, before)
                finally:
                    self._stream.push_buffer(buf)

    def _stale(self, buf) -> bool:
        """Book a buffer's frame id; True when it answers an earlier trigger than the last one.
        Each software trigger makes one frame and one frame id, delivered or not."""
        fid = int(buf.get_frame_id())
        if fid == 0:                               # no id (0 is invalid in GigE Vision): a frame whose
            self._last_frame_id = None             # packets mostly went missing; take the next as it comes
            self._unanswered = 0
            return False
        last, self._last_frame_id = self._last_frame_id, fid
        if last is None:
            self._unanswered = 0
            return False
        d = fid - (last + self._unanswered)
        if fid < 65536 and last < 65536:           # GigE Vision 1.x block ids: 16 bit, 0 skipped
            d = (d + 32767) % 65535 - 32767
        if d < 0:
            self._unanswered = -d
            return True
        self.frames_missed += d                    # ids the camera used that never reached us
        self._unanswered = 0
        return False

    def stream_statistics(self) -> dict[str, int]:
        """The GigE stream's packet counters since connect (STREAM_COUNTERS: received, missing after
        the resends, resend requests sent, packets resent, duplicated); {} for another stream."""
        with self._lock:
            return self._counters()

    def _counters(self) -> dict[str, int]:
        Aravis, _ = _aravis()
        if not isinstance(self._stream, Aravis.GvStream):
            return {}
        return {n: int(self._stream.get_info_uint64_by_name(n)) for n in STREAM_COUNTERS}

    def _frame(self, buf, t0: float, before: dict[str, int]) -> Frame:
        Aravis, _ = _aravis()
        status = buf.get_status()
        packets = {k: v - before.get(k, 0) for k, v in self._counters().items()}   # this capture's
        if status != Aravis.BufferStatus.SUCCESS:
            what = {Aravis.BufferStatus.MISSING_PACKETS: "incomplete", Aravis.BufferStatus.SIZE_MISMATCH: "size",
                    Aravis.BufferStatus.TIMEOUT: "incomplete", Aravis.BufferStatus.WRONG_PACKET_ID: "incomplete"}
            code = what.get(status, "status")
            lost = (f"; {packets['n_missing_packets']} packets missing after {packets['n_resend_requests']} "
                    f"resend requests ({packets['n_resent_packets']} resent)" if packets else "")
            raise DeviceFault(f"frame {buf.get_frame_id()} not complete: buffer status "
                              f"{status.value_nick.upper()}{lost}", device=self.name, code=code)
        s = self.settings
        w, h = buf.get_image_width(), buf.get_image_height()
        fmt = int(buf.get_image_pixel_format())
        dtype = PIXEL_FORMATS[s.pixel_format]
        data = buf.get_image_data()
        if (w, h) != (s.width, s.height) or fmt != self._format_value or len(data) != w * h * np.dtype(dtype).itemsize:
            raise DeviceFault(f"frame {buf.get_frame_id()} is {w} x {h} px, format {fmt:#010x} ({len(data)} bytes); "
                              f"set {s.width} x {s.height} px {s.pixel_format} ({self._format_value:#010x})",
                              device=self.name, code="size")
        image = np.frombuffer(data, dtype=dtype).reshape(h, w).copy()
        check_frame(image << 4 if s.pixel_format == "Mono12" else image, self.checks, device=self.name)
        fid = int(buf.get_frame_id())
        host_ns = buf.get_system_timestamp()
        return Frame(image=image, timestamp=host_ns / 1e9 if host_ns else time.time(),
                     exposure_us=self.exposure_us, gain_db=self.gain_db, frame_id=fid,
                     meta={"source": self.info.get("device_id", self.device), "device_timestamp_ns":
                           int(buf.get_timestamp()), "trigger_to_frame_s": time.monotonic() - t0,
                           "frames_missed": self.frames_missed, "pixel_format": s.pixel_format,
                           "packets": packets})
