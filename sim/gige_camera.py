"""A GigE Vision camera on loopback: Aravis's own fake camera (``ArvGvFakeCamera``) serving
GVCP/GVSP on an interface, whose frames come from a ``render`` callable.

The camera is Aravis's: discovery, the control channel (GVCP, heartbeat, privilege),
GenApi XML, software trigger and the stream (GVSP) are the real protocol, so the driver
(drivers/genicam_camera.py) talks to it exactly as to a camera on a network. Its GenApi XML
is Aravis's fake-camera XML with the standard (SFNC) features a machine-vision camera has
and the fake lacks: ``ExposureTime`` (us, on the fake's exposure register), ``Gain`` (dB, a
register of its own), ``PixelFormat`` ``Mono12``, ``DeviceUserID`` (the GigE bootstrap's
user-defined name).

Frames: the fake camera calls a fill-pattern hook for every frame
(``arv_fake_camera_set_fill_pattern``). Its GObject-introspection annotation is
``(scope call)``, so PyGObject frees the Python closure when the setter returns and the
camera's thread then calls freed memory (a segfault: the binding cannot carry the
callback). The hook is installed through ``ctypes`` on the same libaravis instead, with a
C callback this object keeps alive. It calls ``render(exposure_us=, gain_db=,
frame_id=)`` (the signature of sim/sim_camera.py's render hook: an (H, W) image, uint8 or
uint16 or float in [0, 1] of the full scale, or ``(image, meta)``) and copies the image
into the frame buffer. Without ``render`` the frame is SimCamera's checker pattern scaled by
exposure and gain.

Faults (``inject``), each what a real camera or network does:
- ``no_frame``: every stream packet is dropped (the fake's ``gvsp-lost-ratio`` 1): the
  trigger is acknowledged and no frame arrives;
- ``incomplete``: 30 % of the stream packets are dropped; the fake camera does not answer
  packet-resend requests, so the frame stays incomplete (buffer status MISSING_PACKETS);
- ``wrong_size``: the camera sends frames 16 lines shorter than the Height it was set to;
- ``slow``: each frame is sent ``slow_s`` seconds after its trigger;
- ``disconnect``: the camera goes away (its GVCP/GVSP sockets close, as on a cable pull);
  ``reconnect()`` brings it back with the same serial number at the same address.
"""
from __future__ import annotations

import collections
import ctypes
import logging
import os
import tempfile
import threading
import time
from typing import Any, Callable

import numpy as np

log = logging.getLogger(__name__)

FAULTS = ("no_frame", "incomplete", "wrong_size", "slow", "disconnect")
INCOMPLETE_LOST_RATIO = 0.3
WRONG_SIZE_LINES = 16
HEIGHT_REGISTER = 0x104            # ARV_FAKE_CAMERA_REGISTER_HEIGHT
SENSOR_WIDTH_REGISTER = 0x11c      # ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH
SENSOR_HEIGHT_REGISTER = 0x118
GAIN_REGISTER = 0x150              # a free register of the fake's memory: Gain in milli-dB
USER_ID_ADDRESS = 0xE8             # GigE Vision bootstrap: user-defined name, 16 bytes
HEARTBEAT_TIMEOUT_REGISTER = 0x938  # GigE Vision bootstrap: GevHeartbeatTimeout (ms)
RENDER_HEARTBEAT_TIMEOUT_MS = 300000
MONO12 = 0x01100005

_FILL = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint32,
                         ctypes.c_uint32)

_SFNC_NODES = f"""
	<Float Name="ExposureTime" NameSpace="Standard">
		<Description>Exposure duration, in microseconds.</Description>
		<pValue>ExposureTimeConverter</pValue>
		<Min>20.0</Min>
		<Max>1000000.0</Max>
		<Unit>us</Unit>
	</Float>
	<Converter Name="ExposureTimeConverter" NameSpace="Custom">
		<FormulaTo>FROM</FormulaTo>
		<FormulaFrom>TO</FormulaFrom>
		<pValue>ExposureTimeAbsRegister</pValue>
	</Converter>
	<Float Name="Gain" NameSpace="Standard">
		<Description>Analog gain, in dB.</Description>
		<pValue>GainConverter</pValue>
		<Min>0.0</Min>
		<Max>24.0</Max>
		<Unit>dB</Unit>
	</Float>
	<Converter Name="GainConverter" NameSpace="Custom">
		<FormulaTo>FROM*1000</FormulaTo>
		<FormulaFrom>TO/1000</FormulaFrom>
		<pValue>GainRegister</pValue>
	</Converter>
	<IntReg Name="GainRegister" NameSpace="Custom">
		<Address>{GAIN_REGISTER:#x}</Address>
		<Length>4</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
		<Sign>Unsigned</Sign>
		<Endianess>BigEndian</Endianess>
	</IntReg>
	<StringReg Name="DeviceUserID" NameSpace="Standard">
		<Address>{USER_ID_ADDRESS:#x}</Address>
		<Length>16</Length>
		<AccessMode>RW</AccessMode>
		<pPort>Device</pPort>
	</StringReg>
"""
_MONO12_ENTRY = f"""<EnumEntry Name="Mono12" NameSpace="Standard">
			<Value>{MONO12}</Value>
		</EnumEntry>
		<pValue>PixelFormatRegister</pValue>"""


def _aravis():
    import gi
    gi.require_version("Aravis", "0.8")
    from gi.repository import Aravis
    return Aravis


def _lib():
    lib = ctypes.CDLL("libaravis-0.8.so.0")
    lib.arv_fake_camera_set_fill_pattern.argtypes = [ctypes.c_void_p, _FILL, ctypes.c_void_p]
    lib.arv_fake_camera_set_fill_pattern.restype = None
    lib.arv_buffer_get_data.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_size_t)]
    lib.arv_buffer_get_data.restype = ctypes.c_void_p
    for f in ("arv_buffer_get_image_width", "arv_buffer_get_image_height"):
        getattr(lib, f).argtypes = [ctypes.c_void_p]
        getattr(lib, f).restype = ctypes.c_int
    lib.arv_fake_camera_write_memory.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint32, ctypes.c_char_p]
    lib.arv_fake_camera_write_memory.restype = ctypes.c_int
    lib.arv_buffer_get_frame_id.argtypes = [ctypes.c_void_p]
    lib.arv_buffer_get_frame_id.restype = ctypes.c_uint64
    return lib


def _gobject():
    lib = ctypes.CDLL("libgobject-2.0.so.0")
    lib.g_object_ref.argtypes = lib.g_object_unref.argtypes = [ctypes.c_void_p]
    lib.g_object_ref.restype = ctypes.c_void_p
    lib.g_object_unref.restype = None
    return lib


def _gpointer(obj) -> int:
    """The C address of a PyGObject object (its ``__gpointer__`` capsule)."""
    get = ctypes.pythonapi.PyCapsule_GetPointer
    get.restype = ctypes.c_void_p
    get.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return int(get(obj.__gpointer__, None))


def genicam_xml(Aravis) -> str:
    """Aravis's fake-camera GenApi XML with ExposureTime, Gain, Mono12 and DeviceUserID added."""
    raw = Aravis.FakeCamera.new("xml").get_genicam_xml()
    text = raw[0] if isinstance(raw, tuple) else raw
    text = text.decode() if isinstance(text, bytes) else str(text)
    text = text.replace("<pValue>PixelFormatRegister</pValue>", _MONO12_ENTRY, 1)
    return text.replace("</RegisterDescription>", _SFNC_NODES + "</RegisterDescription>", 1)


def test_pattern(width: int, height: int, exposure_us: float, gain_db: float,
                 nominal_exposure_us: float = 10000.0) -> np.ndarray:
    """SimCamera's checker (32 px squares, 60/180 DN at the nominal exposure), float in [0, 1]."""
    yy, xx = np.mgrid[0:height, 0:width]
    board = np.where(((yy // 32 + xx // 32) % 2).astype(bool), 180.0, 60.0)
    k = exposure_us / nominal_exposure_us * 10.0 ** (gain_db / 20.0)
    return np.clip(board * k / 255.0, 0.0, 1.0)


class GigECameraEmulator:
    """One GigE Vision camera (``serial``) on ``interface`` (default loopback)."""

    def __init__(self, serial: str = "VIPER-GIGE-1", *, interface: str = "lo", sensor_width: int = 2448,
                 sensor_height: int = 2048, render: Callable | None = None, user_id: str = "",
                 slow_s: float = 1.0):
        self.serial, self.interface = serial, interface
        self.sensor = (int(sensor_width), int(sensor_height))
        self.render = render
        self.user_id = user_id
        self.slow_s = float(slow_s)
        self.fault: str | None = None
        self.frames_sent = 0
        self.render_errors: list[str] = []
        self.render_s: collections.deque[float] = collections.deque(maxlen=100)   # the last renders' seconds
        self.exposures_us: collections.deque[float] = collections.deque(maxlen=1000)   # each frame's ExposureTime
        self.last_meta: dict = {}
        self._gv: Any = None
        self._fake: Any = None
        self._fill = _FILL(self._on_fill)      # the C callback, alive as long as this object
        self._lib = _lib()
        self._gobject = _gobject()
        self._stopping = threading.Event()
        self._xml_path: str | None = None
        self._lock = threading.Lock()
        self._height_set: int | None = None
        self._pattern: np.ndarray | None = None
        self._pattern_key: tuple | None = None

    @property
    def address(self) -> str:
        return "127.0.0.1" if self.interface == "lo" else self.interface

    @property
    def running(self) -> bool:
        return self._gv is not None and bool(self._gv.is_running())

    def start(self) -> "GigECameraEmulator":
        Aravis = _aravis()
        if self._xml_path is None:
            fd, self._xml_path = tempfile.mkstemp(prefix="viper-gige-", suffix=".xml")
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(genicam_xml(Aravis))
        gv = Aravis.GvFakeCamera.new_full(self.interface, self.serial, self._xml_path)
        if gv is None or not gv.is_running():
            raise RuntimeError(f"GigE Vision fake camera {self.serial} cannot start on {self.interface}")
        fake = gv.get_fake_camera()
        fake.write_register(SENSOR_WIDTH_REGISTER, self.sensor[0])
        fake.write_register(SENSOR_HEIGHT_REGISTER, self.sensor[1])
        name = self.user_id.encode()[:15].ljust(16, b"\0")
        self._lib.arv_fake_camera_write_memory(_gpointer(fake), USER_ID_ADDRESS, len(name), name)
        self._lib.arv_fake_camera_set_fill_pattern(_gpointer(fake), self._fill, None)
        self._gv, self._fake = gv, fake
        self._apply_fault()
        self._heartbeat_timeout()
        return self

    def set_render(self, render: Callable | None) -> None:
        """The frames from now on: ``render``'s (None: the test pattern)."""
        self.render = render
        self._heartbeat_timeout()

    def _heartbeat_timeout(self) -> None:
        """The fake camera answers GVCP and sends GVSP from one thread, so a frame being rendered
        (seconds for 5 MP) holds its control channel, and the first command after it would find
        the controller's heartbeat timed out and drop its privilege (acquisition stops). A real
        camera sends frames beside its control channel; with a renderer the emulator's heartbeat
        timeout (GevHeartbeatTimeout) is RENDER_HEARTBEAT_TIMEOUT_MS instead of the standard 3 s."""
        if self._fake is not None:
            self._fake.write_register(HEARTBEAT_TIMEOUT_REGISTER,
                                      3000 if self.render is None else RENDER_HEARTBEAT_TIMEOUT_MS)

    def stop(self) -> None:
        """The camera goes away (its thread stops, its sockets close). The last reference is
        dropped through ctypes, which releases the GIL: the camera's thread, joined there, may
        be in the fill hook waiting for it."""
        gv, self._gv, self._fake = self._gv, None, None
        self._stopping.set()
        if gv is not None:
            ptr = _gpointer(gv)
            self._gobject.g_object_ref(ptr)
            del gv                                  # the Python wrapper's reference
            self._gobject.g_object_unref(ptr)       # the last: finalize stops and joins the thread
        self._stopping.clear()
        if self.fault != "disconnect" and self._xml_path is not None:
            os.unlink(self._xml_path)
            self._xml_path = None

    def reconnect(self) -> None:
        """The camera comes back (the cable plugged in again): same serial, same address."""
        self.fault = None
        if self._gv is None:
            self.start()

    def inject(self, fault: str | None) -> None:
        if fault is not None and fault not in FAULTS:
            raise ValueError(f"unknown camera fault {fault!r} (one of {', '.join(FAULTS)})")
        with self._lock:
            if self._height_set is not None and self._fake is not None:   # the Height the client set
                self._fake.write_register(HEIGHT_REGISTER, self._height_set)
            self._height_set = None
            self.fault = fault
            if fault == "disconnect":
                self.stop()
                return
            if self._gv is None:
                self.start()
            self._apply_fault()

    def _apply_fault(self) -> None:
        if self.fault == "wrong_size":       # frames shorter than the Height the client set
            self._height_set = int(self._fake.read_register(HEIGHT_REGISTER)[1])
            self._fake.write_register(HEIGHT_REGISTER, max(1, self._height_set - WRONG_SIZE_LINES))
        ratio = {"no_frame": 1.0, "incomplete": INCOMPLETE_LOST_RATIO}.get(self.fault or "", 0.0)
        self._gv.set_property("gvsp-lost-ratio", ratio)

    # ------------------------------------------------------------------ frames
    def _on_fill(self, buf, _data, exposure_us, _gain_raw, pixel_format) -> None:
        """The fake camera's fill hook (its stream thread, the buffer about to be sent)."""
        try:
            self._fill_buffer(buf, float(exposure_us), int(pixel_format))
        except Exception as exc:           # the camera must go on: record, send what is there
            self.render_errors.append(f"{type(exc).__name__}: {exc}")
            log.exception("GigE emulator: render failed")

    def _fill_buffer(self, buf, exposure_us: float, pixel_format: int) -> None:
        if self.fault == "slow":
            self._stopping.wait(self.slow_s)   # the emulated camera is slow; the driver never sleeps
        fake = self._fake
        if fake is None:
            return
        gain_db = fake.read_register(GAIN_REGISTER)[1] / 1000.0
        self.exposures_us.append(exposure_us)
        lib = self._lib
        w, h = lib.arv_buffer_get_image_width(buf), lib.arv_buffer_get_image_height(buf)
        frame_id = int(lib.arv_buffer_get_frame_id(buf))
        if self.render is not None:
            t0 = time.monotonic()
            out = self.render(exposure_us=exposure_us, gain_db=gain_db, frame_id=frame_id)
            self.render_s.append(time.monotonic() - t0)
            image, meta = out if isinstance(out, tuple) else (out, {})
            self.last_meta = dict(meta)
        else:
            key = (w, h, exposure_us, gain_db, pixel_format)
            if self._pattern_key != key:             # one pattern per setting, not per frame
                self._pattern = test_pattern(w, h, exposure_us, gain_db)
                self._pattern_key = key
            image = self._pattern
        bits16 = pixel_format != 0x01080001       # Mono8; Mono12/Mono16 in 16-bit words
        pixels = _to_pixels(np.asarray(image), 4095 if pixel_format == MONO12 else (65535 if bits16 else 255),
                            np.uint16 if bits16 else np.uint8)
        pixels = np.ascontiguousarray(pixels[:h, :w])
        size = ctypes.c_size_t()
        ptr = lib.arv_buffer_get_data(buf, ctypes.byref(size))
        n = min(pixels.nbytes, w * h * pixels.itemsize)
        ctypes.memmove(ptr, pixels.ctypes.data, n)
        self.frames_sent += 1


def _to_pixels(image: np.ndarray, full: int, dtype) -> np.ndarray:
    """An image of the render hook (uint8, uint16, or float in [0, 1]) at this pixel format."""
    if image.ndim == 3:
        image = image.mean(axis=2)
    if np.issubdtype(image.dtype, np.floating):
        scaled = image * full
    elif image.dtype == np.uint8:
        scaled = image.astype(float) * (full / 255.0)
    else:
        scaled = image.astype(float) * (full / 65535.0)
    return np.clip(np.rint(scaled), 0, full).astype(dtype)
