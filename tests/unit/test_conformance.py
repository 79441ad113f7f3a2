"""Conformance: every backend of each capability behaves the same at the protocol boundary.

Constructible without I/O; ``connect()`` separate (calls before it raise
DeviceConnectionError); the same failure raises the same error type in the real
driver (against its wire emulator) and in the in-process sim.
"""
from __future__ import annotations

import logging
import time

import cv2
import numpy as np
import pytest

from drivers.cell_config import load_cell_config
from drivers.ef232_lens import EF232Lens
from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, ProtocolError, SetpointOutOfRange
from drivers.modbus_plc import ModbusPlc
from drivers.opencv_camera import OpenCVCamera, ReplayCamera
from drivers.protocols import Camera, Frame, Lens, Plc, Robot
from sim.ef232_emulator import EF232Emulator
from sim.modbus_plc_server import ModbusPlcServer
from sim.sim_camera import SimCamera
from sim.sim_lens import EF232Controller, SimLens
from sim.sim_plc import SimPlc

CELL = load_cell_config("config/cells/hil.yaml")
CAL = CELL.lens.calibration


# ------------------------------------------------------------------ lens
class LensRig:
    """A lens backend plus a handle on the state machine behind it (for faults)."""

    def __init__(self, kind: str):
        self.kind = kind
        self.emu = None
        if kind == "ef232":
            self.controller = EF232Controller.from_lens_config(CELL.lens, move_s_per_1000_counts=0.0, learn_s=0.0)
            self.emu = EF232Emulator(self.controller, pty=False).start()
            self.lens = EF232Lens(self.emu.socket_url, calibration=CAL, timeout_s=0.2, move_timeout_s=0.5,
                                  learn_timeout_s=0.5)
        else:
            self.lens = SimLens.from_lens_config(CELL.lens)
            self.controller = self.lens.controller

    def close(self):
        self.lens.close()
        if self.emu is not None:
            self.emu.stop()


@pytest.fixture(params=["ef232", "sim"])
def lens_rig(request):
    rig = LensRig(request.param)
    yield rig
    rig.close()


def test_lens_no_io_before_connect(lens_rig):
    assert isinstance(lens_rig.lens, Lens)
    assert list(lens_rig.controller.log) == []
    with pytest.raises(DeviceConnectionError):
        lens_rig.lens.position()
    lens_rig.lens.connect()
    lens_rig.lens.connect()                    # idempotent
    assert list(lens_rig.controller.log).count("rm1,0") == 1


def test_lens_same_errors(lens_rig):
    lens, ctl = lens_rig.lens, lens_rig.controller
    lens.connect()
    lens.initialize()
    assert lens.focus_range == 1520
    assert lens.set_focus(760) == 760
    with pytest.raises(SetpointOutOfRange, match=r"1521 .*\[0, 1520\]"):
        lens.set_focus(1521)
    with pytest.raises(SetpointOutOfRange, match="f-number 45"):
        lens.set_aperture(f_number=45.0)
    ctl.inject_no_reply("pf")
    with pytest.raises(DeviceTimeout):
        lens.position()
    ctl.inject_garbled("pf")
    with pytest.raises(ProtocolError):
        lens.position()
    ctl.inject_error(2, "fa")
    with pytest.raises(DeviceFault) as ei:
        lens.set_focus(100)
    assert ei.value.code == 2
    ctl.remove_lens()
    with pytest.raises(DeviceFault) as ei:
        lens.set_focus(100)
    assert ei.value.code == 3


# ------------------------------------------------------------------ plc
class PlcRig:
    def __init__(self, kind: str):
        self.server = None
        if kind == "modbus":
            logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
            self.server = ModbusPlcServer(CELL.plc.signals, port=0).start()
            self.plc = ModbusPlc("127.0.0.1", self.server.port, signals=CELL.plc.signals, timeout_s=0.3)
        else:
            self.plc = SimPlc(CELL.plc.signals)

    def plc_set(self, name, value):
        if self.server is not None:
            self.server.set(name, value)
        else:
            self.plc.table.set(name, value)

    def disconnect(self):
        if self.server is not None:
            self.server.drop_connections()
            time.sleep(0.05)
        else:
            self.plc.inject("disconnect")

    def no_answer(self, on=True):
        if self.server is not None:
            self.server.hang(on)
        elif on:
            self.plc.inject("no_answer")

    def close(self):
        self.plc.close()
        if self.server is not None:
            self.server.stop()


@pytest.fixture(params=["modbus", "sim"])
def plc_rig(request):
    rig = PlcRig(request.param)
    yield rig
    rig.close()


def test_plc_same_behaviour(plc_rig):
    plc = plc_rig.plc
    assert isinstance(plc, Plc)
    with pytest.raises(DeviceConnectionError):
        plc.read("start")
    plc.connect()
    plc.connect()
    plc_rig.plc_set("part_id", 4_000_000_000)
    plc_rig.plc_set("start", True)
    assert plc.read("part_id") == 4_000_000_000 and plc.read("start") is True
    assert plc.read("busy") is False and plc.read("result_code") == 0
    plc.write("result_code", 12)
    assert plc.read("result_code") == 12
    with pytest.raises(SetpointOutOfRange):
        plc.write("result_code", -1)
    with pytest.raises(ValueError, match="cannot write"):
        plc.write("part_present", True)
    with pytest.raises(KeyError):
        plc.read("nope")
    plc_rig.no_answer()
    with pytest.raises(DeviceTimeout):
        plc.read("start")
    plc_rig.no_answer(False)
    assert plc.read("start") is True
    plc_rig.disconnect()
    with pytest.raises(DeviceConnectionError):
        plc.read("start")


# ------------------------------------------------------------------ camera
def _images(folder, value=None, n=2):
    folder.mkdir(exist_ok=True)
    for i in range(n):
        img = np.tile(np.linspace(20, 200, 64), (48, 1)).astype(np.uint8) if value is None else \
            np.full((48, 64), value, np.uint8)
        cv2.imwrite(str(folder / f"f_{i:03d}.png"), img)
    return folder


def _camera(kind, folder, black=False):
    if kind == "opencv":
        return OpenCVCamera(str(folder / "f_%03d.png"), capture_timeout_s=1.0)
    if kind == "replay":
        return ReplayCamera(str(folder))
    cam = SimCamera(64, 48)
    if black:
        cam.inject("black")
    return cam


@pytest.mark.parametrize("kind", ["opencv", "replay", "sim"])
def test_camera_same_behaviour(kind, tmp_path):
    good = _camera(kind, _images(tmp_path / "good"))
    assert isinstance(good, Camera)
    with pytest.raises(DeviceConnectionError):
        good.capture()
    good.connect()
    try:
        f = good.capture()
        assert isinstance(f, Frame) and f.image.shape == (48, 64) and f.frame_id == 1
    finally:
        good.close()
    black = _camera(kind, _images(tmp_path / "black", value=0), black=True)
    black.connect()
    try:
        with pytest.raises(DeviceFault) as ei:
            black.capture()
        assert ei.value.code == "black"
    finally:
        black.close()


# ------------------------------------------------------------------ robot
@pytest.mark.parametrize("kind", ["ur_rtde", "sim"])
def test_robot_constructible_without_io_and_connect_refused(kind):
    if kind == "ur_rtde":
        from drivers.ur_rtde_robot import URRtdeRobot
        robot = URRtdeRobot("127.0.0.254", connect_timeout=1.0)      # nothing listens there
    else:
        from sim.sim_robot import SimRobot
        robot = SimRobot()
        robot.refuse_connect = True
    assert isinstance(robot, Robot)
    assert robot.state().connected is False
    with pytest.raises(DeviceConnectionError):
        robot.pose()
    t0 = time.monotonic()
    with pytest.raises(DeviceConnectionError):
        robot.connect()
    assert time.monotonic() - t0 < 3.0
    robot.close()
