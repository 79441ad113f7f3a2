"""The genicam camera backend (Aravis) against the GigE Vision camera emulator on loopback.

The client is the real one: Aravis's GigE Vision discovery, GVCP control and GVSP stream,
with the camera's GenApi XML; the emulator is Aravis's fake GigE Vision camera
(sim/gige_camera.py) whose frames are a known test pattern, so every pixel value a test
sees is computed here independently (the checker's 60/180 DN scaled by exposure and gain).
"""
from __future__ import annotations

import itertools
import os
import sys
import time

import numpy as np
import pytest

pytest.importorskip("gi")

from controller.sequencer.cycle import CycleConfig, run_parts   # noqa: E402
from controller.sequencer.engine import RunEngine                # noqa: E402
from controller.sequencer.messages import StepFault               # noqa: E402
from controller.sequencer.packml import Command, State           # noqa: E402
from controller.plan_model import Plan                            # noqa: E402
from controller.sequencer.result_codes import ResultCode as RC   # noqa: E402
from controller.store import ResultsStore                         # noqa: E402
from drivers.errors import (DeviceConnectionError, DeviceFault, DeviceTimeout,  # noqa: E402
                            SetpointOutOfRange)
from drivers.genicam_camera import GenicamCamera, GenicamSettings   # noqa: E402
from sim.gige_camera import WRONG_SIZE_LINES, GigECameraEmulator    # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(__file__)), "unit"))
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict   # noqa: E402

_serials = itertools.count(1)
W, H = 320, 240
# A frame of the test pattern comes in about 50 ms (p99 70 ms at load 5). The capture timeout of a
# capture that should succeed is a bound, not a speed check: a long-lived xdist worker's full
# garbage collection can hold the GIL the emulator's fill hook needs for a second. The faults'
# captures use FAULT_TIMEOUT_S, shorter than the slow fault's 1.5 s (longer would starve the fake
# camera's control channel, which answers GVCP from the thread the slow frame holds).
CAPTURE_TIMEOUT_S, FAULT_TIMEOUT_S = 10.0, 1.0


def checker(w, h, exposure_us=10000.0, gain_db=0.0, full=255):
    """The emulator's test pattern, computed here: 32 px squares of 60/180 DN at 10 ms, 0 dB."""
    yy, xx = np.mgrid[0:h, 0:w]
    board = np.where(((yy // 32 + xx // 32) % 2).astype(bool), 180.0, 60.0)
    k = exposure_us / 10000.0 * 10.0 ** (gain_db / 20.0)
    return np.rint(np.clip(board * k / 255.0, 0, 1) * full)


@pytest.fixture(scope="module", autouse=True)
def aravis_interfaces():
    """Aravis's interfaces are process-wide: the GigE one keeps a discovery socket from the
    first discovery until arv_shutdown. Opened before the tests' leak checks, freed after."""
    import gi
    gi.require_version("Aravis", "0.8")
    from gi.repository import Aravis
    Aravis.update_device_list()
    yield
    Aravis.shutdown()


@pytest.fixture
def emu():
    e = GigECameraEmulator(f"VTEST-{os.getpid()}-{next(_serials)}", user_id="gauge-cam", slow_s=1.5).start()
    yield e
    e.stop()


@pytest.fixture
def camera(emu):
    made = []

    def make(device=None, **kw):
        settings = GenicamSettings(kw.pop("width", W), kw.pop("height", H), **kw)
        cam = GenicamCamera(device or emu.serial, settings, exposure_us=10000.0, gain_db=0.0,
                            capture_timeout_s=CAPTURE_TIMEOUT_S)
        made.append(cam)
        cam.connect()
        return cam
    yield make
    for c in made:
        c.close()


@pytest.mark.parametrize("how", ["serial", "user_id", "address"])
def test_discovery_by_serial_user_id_and_address(emu, camera, how):
    device = {"serial": emu.serial, "user_id": "gauge-cam", "address": "127.0.0.1"}[how]
    cam = camera(device)
    assert cam.connected and cam.info["serial"] == emu.serial and cam.info["vendor"] == "Aravis"


def test_a_camera_not_found_names_the_id_and_the_interfaces(emu):
    cam = GenicamCamera("NO-SUCH-CAMERA", GenicamSettings(W, H))
    with pytest.raises(DeviceConnectionError) as ei:
        cam.connect()
    msg = str(ei.value)
    assert "'NO-SUCH-CAMERA' not found" in msg and "GigEVision" in msg and emu.serial in msg
    assert not cam.connected


def test_feature_round_trips(camera):
    cam = camera(offset_x=16, offset_y=8)
    assert (cam.get_integer("Width"), cam.get_integer("Height")) == (W, H)
    assert (cam.get_integer("OffsetX"), cam.get_integer("OffsetY")) == (16, 8)
    assert cam.get_enum("TriggerMode") == "On" and cam.get_enum("TriggerSource") == "Software"
    assert cam.get_enum("AcquisitionMode") == "Continuous"
    cam.configure(2500.0, 6.0)
    assert (cam.get_float("ExposureTime"), cam.get_float("Gain")) == (2500.0, 6.0)
    assert (cam.exposure_us, cam.gain_db) == (2500.0, 6.0)
    assert {"Mono8", "Mono12", "Mono16"} <= set(cam.enum_entries("PixelFormat"))
    f = cam.capture()
    np.testing.assert_array_equal(f.image, checker(W, H, 2500.0, 6.0))   # the camera applied both
    assert (f.exposure_us, f.gain_db) == (2500.0, 6.0)


@pytest.mark.parametrize("fmt,dtype,full", [("Mono8", np.uint8, 255), ("Mono12", np.uint16, 4095),
                                            ("Mono16", np.uint16, 65535)])
def test_pixel_formats(camera, fmt, dtype, full):
    cam = camera(pixel_format=fmt)
    assert cam.get_enum("PixelFormat") == fmt
    f = cam.capture()
    assert f.image.dtype == dtype and f.image.shape == (H, W)
    np.testing.assert_array_equal(f.image, checker(W, H, full=full))


@pytest.mark.parametrize("call,feature,allowed", [
    (lambda c: c.configure(5.0, 0.0), "ExposureTime 5", "[20, 1e+06]"),
    (lambda c: c.configure(1000.0, 30.0), "Gain 30", "[0, 24]"),
    (lambda c: c.set_enum("PixelFormat", "Mono10"), "PixelFormat 'Mono10'", "Mono8, RGB8, Mono16, Mono12"),
    (lambda c: c.set_integer("Width", 4000), "Width 4000", "[1, 2448]"),
])
def test_a_refused_value_names_the_feature_and_range_and_writes_nothing(camera, call, feature, allowed):
    cam = camera()
    cam.configure(3000.0, 2.0)
    with pytest.raises(SetpointOutOfRange) as ei:
        call(cam)
    assert feature in str(ei.value) and allowed in str(ei.value)
    assert (cam.get_float("ExposureTime"), cam.get_float("Gain")) == (3000.0, 2.0)   # neither written
    assert cam.get_enum("PixelFormat") == "Mono8" and cam.get_integer("Width") == W


def test_software_trigger_acquisition(emu, camera):
    cam = camera()
    sent = emu.frames_sent
    frames = [cam.capture() for _ in range(5)]
    ids = [f.frame_id for f in frames]
    assert ids == list(range(ids[0], ids[0] + 5))            # one frame per trigger, in order
    assert emu.frames_sent - sent == 5                        # and none without a trigger
    stamps = [f.timestamp for f in frames]
    assert stamps == sorted(stamps) and abs(stamps[-1] - time.time()) < 5
    devs = [f.meta["device_timestamp_ns"] for f in frames]
    assert devs == sorted(devs) and len(set(devs)) == 5
    assert all(0 < f.meta["trigger_to_frame_s"] < CAPTURE_TIMEOUT_S for f in frames) and cam.frames_missed == 0


@pytest.mark.parametrize("fault,exc,code", [
    ("no_frame", DeviceTimeout, None),
    ("incomplete", DeviceFault, "incomplete"),
    ("wrong_size", DeviceFault, "size"),
    ("slow", DeviceTimeout, None),
])
def test_fault_modes(emu, camera, fault, exc, code):
    cam = camera()
    before = cam.capture().frame_id
    emu.inject(fault)
    t0 = time.monotonic()
    with pytest.raises(exc) as ei:
        cam.capture(FAULT_TIMEOUT_S)
    assert time.monotonic() - t0 < FAULT_TIMEOUT_S + 2.0      # bounded by the capture timeout, no hang
    assert getattr(ei.value, "code", None) == code
    if fault == "wrong_size":
        assert f"{W} x {H - WRONG_SIZE_LINES} px" in str(ei.value)
    emu.inject(None)
    after = cam.capture()
    assert after.image.shape == (H, W) and after.frame_id == before + 2   # the late/failed frame is not taken
    np.testing.assert_array_equal(after.image, checker(W, H))


@pytest.mark.parametrize("resend", [True, False])
def test_packet_resend_policy_and_the_stream_counters(emu, camera, resend):
    """The driver sets the stream's packet-resend policy and counts from the stream's statistics.
    30 % of the packets lost: with resend, Aravis asks for them again (resend requests > 0); the
    fake camera never answers a resend request (its GVCP handler knows discovery and memory and
    register reads and writes only: an unknown command), so nothing is resent and the frame stays
    incomplete, with the counts in the fault; without resend, no request is sent."""
    cam = camera(packet_resend=resend)
    assert cam.capture().meta["packets"]["n_missing_packets"] == 0
    emu.inject("incomplete")
    try:
        with pytest.raises(DeviceFault) as ei:
            cam.capture()
    finally:
        emu.inject(None)
    n = cam.stream_statistics()
    assert ei.value.code == "incomplete" and n["n_missing_packets"] > 0 and n["n_resent_packets"] == 0
    assert (n["n_resend_requests"] > 0) == resend
    assert f"{n['n_missing_packets']} packets missing after {n['n_resend_requests']} resend requests (0 resent)" \
        in str(ei.value)


def test_disconnect_then_reconnect(emu, camera):
    cam = camera()
    cam.capture()
    emu.inject("disconnect")
    with pytest.raises(DeviceConnectionError):
        cam.capture()
    t0 = time.monotonic()
    with pytest.raises(DeviceConnectionError, match="lost"):
        cam.capture()                                          # known lost: fails at once
    assert time.monotonic() - t0 < 1.0                         # not after the 10 s capture timeout
    emu.reconnect()
    cam.connect()
    f = cam.capture()
    assert cam.connected and f.image.shape == (H, W)


# ---------------------------------------------------------------------- the part cycle
@pytest.mark.parametrize("fault,code", [
    ("no_frame", RC.FAULT_CAMERA_TIMEOUT),
    ("incomplete", RC.FAULT_CAMERA),
    ("wrong_size", RC.FAULT_CAMERA),
    ("slow", RC.FAULT_CAMERA_TIMEOUT),
    ("disconnect", RC.FAULT_CAMERA),
])
def test_each_fault_is_the_cycles_camera_fault(emu, camera, rng, tmp_path, fault, code):
    """Part 2's first capture meets the fault: the part is rejected with the camera's fault
    code, recorded once, the PLC told; once the camera is back the next part passes."""
    cell = FakeCell(make_parts(3, lambda k: {"width": 25.0, "height": 12.0}), rng)
    cell.camera = cam = camera()
    plan = Plan.from_dict(make_plan_dict())
    meas = FakeMeasure(cell, rng)
    capture, armed = cam.capture, [True]

    def first_capture_of_part_2(*a, **kw):
        # the fault is injected as part 2's first capture starts: after part 1 (whatever its
        # re-measures) and not before part 2 is triggered, so the driver cannot notice a
        # disconnect between the parts (injected after part 1's last look, it once did)
        if armed[0] and cell.plc.read("part_id") == 2:
            armed[0] = False
            emu.inject(fault)
            return capture(FAULT_TIMEOUT_S)
        return capture(*a, **kw)
    cam.capture = first_capture_of_part_2
    cfg = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2, capture_timeout_s=CAPTURE_TIMEOUT_S)
    with ResultsStore(tmp_path / "r.db") as store:
        eng = RunEngine(cell, measure=meas)
        s = run_parts(cell, plan, "sha256:recipe-a", store, meas, 3, config=cfg, engine=eng)
        assert s.ended_by == "fault" and s.state is State.HELD and code.name in s.reason, s.reason
        rows = store.parts()
        assert [r["part_id"] for r in rows] == ["1", "2"]
        assert rows[0]["verdict"] == "pass"
        assert rows[1]["verdict"] == "reject" and rows[1]["result_code"] == int(code)
        assert cell.plc.told[-1] == dict(part_id=2, pass_=0, fail=1, result_code=int(code))
        cam.capture = capture
        emu.reconnect() if fault == "disconnect" else emu.inject(None)
        eng.command(Command.STOP)
        eng.command(Command.RESET)                             # Reset connects the devices again
        s2 = run_parts(cell, plan, "sha256:recipe-a", store, meas, 1, config=cfg, engine=eng)
        assert s2.ended_by == "done", s2.reason
        assert [r["part_id"] for r in store.parts()] == ["1", "2", "3"]    # recorded once
        assert store.parts()[2]["verdict"] == "pass"


# ---------------------------------------------------------------------- the renderer's images
def _sim_cell_at_first_setting():
    """The in-process sim cell as `viper run` wires it for the stepped block (parts of known
    truth, the renderer at the arm's true pose), the arm and lens at the plan's first setting."""
    from controller.recipe import load_recipe
    from controller.run_setup import wire_sim_cell
    from drivers.cell_config import load_cell_config
    from drivers.factory import build_cell

    recipe = load_recipe("config/recipes/stepped_block.yaml")
    cfg = load_cell_config("config/cells/sim.yaml")
    setting = Plan.load("config/plans/stepped_block.yaml").settings[0]
    cell = build_cell(cfg)
    wire_sim_cell(cell, cfg, recipe, cfg.lens.calibration, 0, 2, None)
    for dev in cell.devices().values():
        dev.connect()
    cell.lens.initialize()
    cell.robot.move_to(np.asarray(setting.base_T_tcp), 100.0, 100.0)
    cell.lens.set_focus(setting.focus_counts)
    cell.lens.set_aperture(step=setting.aperture_step)
    return cell


def test_the_emulator_serves_the_renderers_image_at_the_true_pose():
    """Two identical sim cells (same seeds): one's renderer feeds the GigE emulator, the other's
    SimCamera renders in process. The 5 MP frame the driver receives over GigE Vision is the
    in-process rendering, pixel for pixel."""
    wired, local = _sim_cell_at_first_setting(), _sim_cell_at_first_setting()
    try:
        emu = GigECameraEmulator(f"VRENDER-{os.getpid()}", render=wired.camera.render).start()
        try:
            cam = GenicamCamera(emu.serial, GenicamSettings(2448, 2048), exposure_us=local.camera.exposure_us,
                                gain_db=local.camera.gain_db, capture_timeout_s=120.0)   # a 5 MP render: seconds, more at load
            cam.connect()
            try:
                over_wire = cam.capture()
            finally:
                cam.close()
        finally:
            emu.stop()
        in_process = local.camera.capture()
        assert over_wire.image.shape == in_process.image.shape == (2048, 2448)
        assert in_process.image.std() > 20                       # the part is in view, not a flat frame
        np.testing.assert_array_equal(over_wire.image, in_process.image)
        assert emu.last_meta["part_id"] == 1001 and emu.last_meta["true_cam_T_part"] == \
               in_process.meta["true_cam_T_part"]
    finally:
        wired.close()
        local.close()


def test_an_exposure_the_camera_refuses_stops_the_run_before_any_part(emu, rng, tmp_path):
    """The cell's exposure below the camera's minimum: the Reset's connect fails naming the
    feature and the range; no part is taken, nothing recorded, the PLC told nothing."""
    cell = FakeCell(make_parts(2, lambda k: {"width": 25.0, "height": 12.0}), rng)
    cell.camera = GenicamCamera(emu.serial, GenicamSettings(W, H), exposure_us=5.0, capture_timeout_s=1.0)
    meas = FakeMeasure(cell, rng)
    with ResultsStore(tmp_path / "r.db") as store:
        with pytest.raises(StepFault) as ei:              # what `viper run` reports as "cannot start"
            run_parts(cell, Plan.from_dict(make_plan_dict()), "sha256:recipe-a", store, meas, 2,
                      config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2), engine=RunEngine(cell, measure=meas))
        assert ei.value.code is RC.FAULT_CAMERA
        assert "camera connect failed: camera: ExposureTime 5 is outside the camera's range [20, 1e+06]" in str(ei.value)
        assert store.count_parts() == 0 and cell.plc.told == [] and meas.calls == 0
        assert "move" not in cell.robot.calls                   # nothing moved
    cell.camera.close()
