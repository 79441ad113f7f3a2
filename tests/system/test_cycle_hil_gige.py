"""The part cycle with all four devices over their real protocols: ur_rtde against the UR
emulator, pyserial against the EF-232 emulator (TCP), pymodbus against the Modbus PLC, and
the genicam camera (Aravis, GigE Vision) against the GigE Vision camera emulator on
loopback, the cell built by the factory from config/cells/hil_gige.yaml. The measurement is
test_cycle_hil's stand-in (nominal + planned error): this is about sequencing, the camera's
faults and the PLC record over real sockets."""
from __future__ import annotations

import itertools
import os

import pytest
import yaml

pytest.importorskip("gi")

from controller.sequencer.cycle import CycleConfig, run_parts    # noqa: E402
from controller.sequencer.engine import RunEngine                 # noqa: E402
from controller.sequencer.packml import Command, State            # noqa: E402
from controller.sequencer.result_codes import ResultCode as RC    # noqa: E402
from controller.store import ResultsStore                          # noqa: E402
from drivers.cell_config import parse_cell_config                  # noqa: E402
from drivers.factory import build_cell                             # noqa: E402
from sim.ef232_emulator import EF232Emulator                       # noqa: E402
from sim.gige_camera import GigECameraEmulator                     # noqa: E402
from sim.modbus_plc_server import ModbusPlcServer                  # noqa: E402
from sim.sim_lens import EF232Controller                           # noqa: E402
from sim.sim_plc import PartFeeder                                 # noqa: E402
from test_cycle_hil import StandInMeasure, free_port, plc_saw_equals_store, prepare, wait_results  # noqa: E402
from ur_fixtures import ur_emulator  # noqa: E402,F401  (fixture)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GIGE = os.path.join(ROOT, "config", "cells", "hil_gige.yaml")
_serials = itertools.count(1)


@pytest.fixture(scope="module", autouse=True)
def aravis_interfaces():
    """Aravis's GigE interface keeps a discovery socket for the process (until arv_shutdown)."""
    import gi
    gi.require_version("Aravis", "0.8")
    from gi.repository import Aravis
    Aravis.update_device_list()
    yield
    Aravis.shutdown()


class HilGigeCell:
    """The four emulators and the cell of hil_gige.yaml pointed at them."""

    def __init__(self, ur, n_parts: int):
        with open(GIGE) as fh:
            raw = yaml.safe_load(fh)
        self.ur = ur("--time-scale", "0", "--unlock-delay", "0")
        raw["robot"]["host"] = self.ur.host
        raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
        lens_port, plc_port = free_port(), free_port()
        raw["lens"]["port"] = f"socket://127.0.0.1:{lens_port}"
        raw["plc"]["port"] = plc_port
        serial = f"VHIL-{os.getpid()}-{next(_serials)}"
        raw["camera"]["genicam"]["device"] = serial
        self.cfg = parse_cell_config(raw, GIGE)
        self.cam_emu = GigECameraEmulator(serial, sensor_width=512, sensor_height=480).start()
        self.lens_emu = EF232Emulator(EF232Controller.from_lens_config(self.cfg.lens), tcp_host="127.0.0.1",
                                      tcp_port=lens_port, pty=False).start()
        self.feeder = PartFeeder(list(range(1001, 1001 + n_parts)), result_timeout_s=180, ack_timeout_s=5,
                                 interval_s=0.0)
        self.plc_srv = ModbusPlcServer(self.cfg.plc.signals, host="127.0.0.1", port=plc_port,
                                       device_id=self.cfg.plc.device_id, feeder=self.feeder)
        self.plc_srv.start()
        self.cell = build_cell(self.cfg)

    def close(self):
        try:
            self.cell.close()
        finally:
            self.plc_srv.stop()
            self.lens_emu.stop()
            self.cam_emu.stop()


@pytest.fixture
def hil(ur_emulator):
    made = []

    def make(n_parts):
        h = HilGigeCell(ur_emulator, n_parts)
        made.append(h)
        return h
    yield make
    for h in made:
        h.close()


def test_all_four_devices_over_their_protocols(hil, tmp_path, rng):
    h = hil(3)
    plan = prepare(h)
    with ResultsStore(tmp_path / "r.db") as store:
        s = run_parts(h.cell, plan, "sha256:hil", store, StandInMeasure(rng), 3,
                      config=CycleConfig.from_cell_config(h.cfg, part_timeout_s=5, ack_timeout_s=5))
        assert s.ended_by == "done" and s.state is State.COMPLETE, s.reason
        assert [o.verdict for o in s.outcomes] == ["pass"] * 3
        assert [(r.part_id, r.verdict) for r in wait_results(h.feeder, 3)] == \
               [(1001, "pass"), (1002, "pass"), (1003, "pass")]
        plc_saw_equals_store(h.feeder, store)
    assert h.cam_emu.frames_sent == 6                          # 3 parts x 2 settings, one frame each
    # the exposure per setting (camera.exposure_f_number 8): 2000 us x (N / 8)^2 at f/4 and f/5.6, as the
    # camera's ExposureTime register saw it for each frame
    f = [h.cfg.lens.calibration.f_number_from_step(s) for s in (16, 24)]
    assert f == [4.0, 5.6] and list(h.cam_emu.exposures_us) == [500.0, 980.0] * 3


@pytest.mark.parametrize("fault,code", [("no_frame", RC.FAULT_CAMERA_TIMEOUT), ("disconnect", RC.FAULT_CAMERA)])
def test_camera_fault_over_the_wire(hil, tmp_path, rng, fault, code):
    h = hil(3)
    plan = prepare(h)
    meas = StandInMeasure(rng)
    capture, armed = h.cell.camera.capture, [True]

    def first_capture_of_part_2(*a, **kw):
        # the fault is injected as part 2's first capture starts, not after part 1's last
        # measurement: a re-measure of part 1 would meet it there (the run failed that way once,
        # at load 3, with part 1 the only row), and the test is about part 2's fault
        if armed[0] and h.cell.plc.read("part_id") == 1002:
            armed[0] = False
            h.cam_emu.inject(fault)
        return capture(*a, **kw)
    h.cell.camera.capture = first_capture_of_part_2
    ccfg = CycleConfig.from_cell_config(h.cfg, part_timeout_s=5, ack_timeout_s=5)
    with ResultsStore(tmp_path / "r.db") as store:
        eng = RunEngine(h.cell, measure=meas)
        s = run_parts(h.cell, plan, None, store, meas, 3, config=ccfg, engine=eng)
        assert s.state is State.HELD and code.name in s.reason, (s.state, s.reason)
        rows = store.parts()
        assert [r["part_id"] for r in rows] == ["1001", "1002"]
        assert rows[1]["verdict"] == "reject" and rows[1]["result_code"] == int(code)
        h.cell.camera.capture = capture
        h.cam_emu.reconnect() if fault == "disconnect" else h.cam_emu.inject(None)
        eng.command(Command.STOP)
        eng.command(Command.RESET)
        s2 = run_parts(h.cell, plan, None, store, meas, 1, config=ccfg, engine=eng)
        assert s2.ended_by == "done", (s2.reason, list(h.cam_emu.exposures_us), h.cam_emu.frames_sent, h.cam_emu.running)
        assert [r["part_id"] for r in store.parts()] == ["1001", "1002", "1003"]    # recorded once
        wait_results(h.feeder, 3)
        plc_saw_equals_store(h.feeder, store)
        seen = {r.part_id: r for r in h.feeder.results}
        assert seen[1002].verdict == "fail" and seen[1002].result_code == int(code)
        assert seen[1003].verdict == "pass"
