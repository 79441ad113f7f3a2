"""In-process FAKE devices for the controller's unit tests and benchmark.

They stand in for the devices only in unit tests: instant, deterministic,
recording every call (``calls``), with hooks to inject faults. They are not
the simulated cell (sim/), which behaves like the hardware.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from controller.measure.records import EntityMeasurement
from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout
from drivers.protocols import Frame, LensPosition, RobotState

ROBOT_FAULTS = ("drop", "protective_stop")
LENS_FAULTS = ("error", "timeout")
CAMERA_FAULTS = ("timeout",)


class FakeRobot:
    name = "robot"

    def __init__(self):
        self.calls: list = []
        self._pose = np.eye(4)
        self.connected = True
        self.protective_stop = False
        self.emergency_stop = False
        self.move_hook = None        # fn(n_move, target) -> None | raise; may change state
        self.reach_offset_mm = 0.0
        self.n_moves = 0
        self.move_s = 0.0            # a move takes this long (a soak's kill lands mid-move)
        self.on_fault = None         # fn(device, fault) when an injected fault fires
        self.armed: list | None = None           # [fault, moves to let pass first] (inject)
        self.refuse_connects = 0     # connect() calls still refused (after a drop: controller rebooting)

    def inject(self, fault: str, after: int = 0, refuse_connects: int = 0):
        """Arm a one-shot fault for the (after + 1)-th move from now, raised as the driver
        does (drivers/errors.py): ``drop`` -- the connection is lost mid-move (the arm stops
        half-way; DeviceConnectionError; the next ``refuse_connects`` connects are refused);
        ``protective_stop`` -- a protective stop mid-move (DeviceFault; state says so
        until ``recover``)."""
        if fault not in ROBOT_FAULTS:
            raise ValueError(f"unknown robot fault {fault!r} (faults: {', '.join(ROBOT_FAULTS)})")
        self.armed = [fault, int(after), int(refuse_connects)]

    def disarm(self):
        self.armed = None

    def _injected(self, target):
        if self.armed is None:
            return
        if self.armed[1] > 0:
            self.armed[1] -= 1
            return
        fault, _, refuse = self.armed
        self.armed = None
        half = self._pose.copy()
        half[:3, 3] = 0.5 * (half[:3, 3] + np.asarray(target, dtype=float)[:3, 3])
        self._pose = half                        # stopped on the way
        if self.on_fault:
            self.on_fault("robot", fault)
        if fault == "drop":
            self.connected, self.refuse_connects = False, refuse
            raise DeviceConnectionError("connection lost during move (RTDE stream dropped)", device="robot")
        self.protective_stop = True
        raise DeviceFault("move stopped: protective stop", device="robot", code="protective_stop")

    def connect(self):
        self.calls.append("connect")
        if self.refuse_connects > 0:
            self.refuse_connects -= 1
            raise DeviceConnectionError("connection refused (controller restarting)", device="robot")
        self.connected = True

    def close(self):
        self.calls.append("close")

    def state(self):
        self.calls.append("state")
        return RobotState(self.connected, "RUNNING" if self.connected else "DISCONNECTED",
                          self.protective_stop, self.emergency_stop)

    def pose(self):
        self.calls.append("pose")
        if not self.connected:
            raise DeviceConnectionError("connection lost", device="robot")
        return self._pose.copy()

    def move_to(self, base_T_tcp, speed, acceleration, timeout=None):
        self.calls.append("move")
        self.n_moves += 1
        if self.move_hook is not None:
            self.move_hook(self.n_moves, base_T_tcp)
        if self.move_s:
            time.sleep(self.move_s)
        self._injected(base_T_tcp)
        if not self.connected:
            raise DeviceConnectionError("connection lost during move", device="robot")
        if self.protective_stop:
            raise DeviceFault("move stopped: protective stop", device="robot")
        reached = np.array(base_T_tcp, dtype=float)
        reached[0, 3] += self.reach_offset_mm
        self._pose = reached
        return reached.copy()

    def stop(self):
        self.calls.append("stop")

    def recover(self):
        self.calls.append("recover")
        self.protective_stop = False


class FakeLens:
    name = "lens"

    def __init__(self):
        self.calls: list = []
        self.focus = 0
        self.step = 0
        self.hook = None             # fn(call_name) -> None | raise
        self.on_fault = None         # fn(device, fault) when an injected fault fires
        self.armed: list | None = None           # [fault, lens moves to let pass first] (inject)

    def inject(self, fault: str, after: int = 0):
        """Arm a one-shot fault for the (after + 1)-th focus/aperture move from now, raised
        as the EF-232 driver does: ``error`` -- the lens answers with an error reply
        (DeviceFault); ``timeout`` -- it does not answer (DeviceTimeout)."""
        if fault not in LENS_FAULTS:
            raise ValueError(f"unknown lens fault {fault!r} (faults: {', '.join(LENS_FAULTS)})")
        self.armed = [fault, int(after)]

    def disarm(self):
        self.armed = None

    def _injected(self, call):
        if self.armed is None:
            return
        if self.armed[1] > 0:
            self.armed[1] -= 1
            return
        fault = self.armed[0]
        self.armed = None
        if self.on_fault:
            self.on_fault("lens", fault)
        if fault == "timeout":
            raise DeviceTimeout(f"no reply to {call} within 1 s", device="lens")
        raise DeviceFault(f"{call} refused: error reply", device="lens", code="ERR")

    def connect(self):
        self.calls.append("connect")

    def close(self):
        pass

    def initialize(self):
        self.calls.append("initialize")

    @staticmethod
    def f_of_step(step: int) -> float:
        return round(2.8 * 2 ** (step / 8), 1)

    def set_focus(self, counts):
        self.calls.append("set_focus")
        if self.hook:
            self.hook("set_focus")
        self._injected("set_focus")
        self.focus = int(counts)
        return self.focus

    def set_aperture(self, f_number=None, step=None):
        self.calls.append("set_aperture")
        if self.hook:
            self.hook("set_aperture")
        self._injected("set_aperture")
        if step is not None:
            self.step = int(step)
        else:
            self.step = int(round(8 * math.log2(f_number / 2.8)))
        return LensPosition(self.focus, self.step, self.f_of_step(self.step))

    def position(self):
        return LensPosition(self.focus, self.step, self.f_of_step(self.step))


class FakeCamera:
    name = "camera"

    def __init__(self, rng=None, shape=(48, 64)):
        self.calls: list = []
        rng = rng or np.random.default_rng(0)
        self.image = rng.integers(20, 200, size=shape, dtype=np.uint8)
        self.hook = None             # fn(n_capture) -> None | Frame | raise
        self.n = 0
        self.on_fault = None         # fn(device, fault) when an injected fault fires
        self.armed: list | None = None           # [fault, captures to let pass first] (inject)

    def inject(self, fault: str, after: int = 0):
        """Arm a one-shot fault for the (after + 1)-th capture from now: ``timeout`` -- no
        frame within the capture timeout (DeviceTimeout, as the camera drivers raise)."""
        if fault not in CAMERA_FAULTS:
            raise ValueError(f"unknown camera fault {fault!r} (faults: {', '.join(CAMERA_FAULTS)})")
        self.armed = [fault, int(after)]

    def disarm(self):
        self.armed = None

    def connect(self):
        self.calls.append("connect")

    def close(self):
        pass

    def configure(self, exposure_us, gain_db):
        pass

    def capture(self, timeout=None):
        self.calls.append("capture")
        self.n += 1
        if self.armed is not None:
            if self.armed[1] > 0:
                self.armed[1] -= 1
            else:
                self.armed = None
                if self.on_fault:
                    self.on_fault("camera", "timeout")
                raise DeviceTimeout(f"no frame within {timeout if timeout is not None else 2.0:g} s", device="camera")
        if self.hook:
            out = self.hook(self.n)
            if out is not None:
                return out
        return Frame(self.image, time.time(), 1000.0, 0.0, self.n)


@dataclass
class FakePart:
    part_id: int
    truth_mm: dict


class FakePlc:
    """Signals by name plus a part feeder: presents parts one at a time, records
    what it was told when result_valid rises, acknowledges (unless told not to),
    and after result_valid falls drops start/ack, and presents the next part once the
    station has read start low (a real PLC holds it low for at least a scan)."""
    name = "plc"

    def __init__(self, parts: list[FakePart]):
        self.calls: list = []
        self.parts = list(parts)
        self.sig = {n: 0 for n in ("part_present", "start", "part_id", "busy", "result_valid",
                                   "pass", "fail", "result_code", "ack", "part_id_out", "inspection_id")}
        self.told: list[dict] = []           # one entry per result_valid rising edge
        self.told_ids: list[tuple] = []      # (part_id_out, inspection_id) of each entry of told
        self.current: FakePart | None = None
        self.connected = True
        self.auto_ack = True
        self.drop_link_on_result = False     # link dies right after result_valid rises
        self.withdraw_before_result = False  # the part is taken away as a verdict is posted
        self.withdraw_on_result = False      # ... or as result_valid rises, never acknowledged
        self.on_present = None               # fn(part) when a part is presented
        self.start_hold_reads = 0            # a slow PLC: after the ack cycle, part_present and start
        #                                      stay up for this many reads of start (ack already 0)
        self._hold = 0
        self._rearm = False
        self.presented = 0                   # presentations so far (a part id may come again)
        self._present_next()

    def _present_next(self):
        if self.parts:
            self.presented += 1
            self.current = self.parts.pop(0)
            self.sig.update(part_present=1, start=1, part_id=self.current.part_id, ack=0)
            if self.on_present:
                self.on_present(self.current)
        else:
            self.current = None
            self.sig.update(part_present=0, start=0, ack=0)

    def connect(self):
        self.calls.append("connect")
        self.connected = True

    def close(self):
        pass

    def read(self, signal):
        self.calls.append(("read", signal))
        return self._read([signal])[signal]

    def read_many(self, signals):
        """One consistent read: all values first, then the PLC scan a read of start causes."""
        self.calls.append(("read_many", tuple(signals)))
        return self._read(list(signals))

    def _read(self, names):
        if not self.connected:
            raise DeviceConnectionError("modbus link down", device="plc")
        values = {n: self.sig[n] for n in names}
        if "start" not in names:
            return values
        if self._hold:
            self._hold -= 1
            if not self._hold:
                self.sig.update(start=0, part_present=0)
                self._rearm = True
            return values
        if self._rearm:
            # like a PLC scan: start stays low for at least the one read that saw it low,
            # then the next part is presented
            self._rearm = False
            self._present_next()
        return values

    PLC_OWNED = ("part_present", "start", "ack", "part_id")

    def write(self, signal, value):
        self.calls.append(("write", signal, value))
        if signal in self.PLC_OWNED:          # as the cells' register maps: the station cannot write
            raise ValueError(f"PLC signal {signal!r} is PLC-owned: the station cannot write it")
        if not self.connected:
            raise DeviceConnectionError("modbus link down", device="plc")
        old = self.sig[signal]
        self.sig[signal] = int(value)
        if signal in ("pass", "fail") and value and self.withdraw_before_result and not self.sig["result_valid"]:
            self.current = None
            self.sig.update(part_present=0, start=0, part_id=0)
        if signal == "result_valid" and value and not old:
            self.told.append(dict(part_id=self.sig["part_id"], pass_=self.sig["pass"],
                                  fail=self.sig["fail"], result_code=self.sig["result_code"]))
            self.told_ids.append((self.sig["part_id_out"], self.sig["inspection_id"]))
            if self.drop_link_on_result:
                self.connected = False
                return
            if self.withdraw_on_result:
                self.current = None
                self.sig.update(part_present=0, start=0, part_id=0)
                return
            if self.auto_ack:
                self.sig["ack"] = 1
        if signal == "result_valid" and not value and old and self.sig["ack"]:
            if self.start_hold_reads:
                self.sig["ack"] = 0
                self._hold = self.start_hold_reads
                return
            self.sig.update(ack=0, start=0, part_present=0)
            self._rearm = True               # the next part comes after start was seen low


class FakeCell:
    def __init__(self, parts, rng=None):
        self.robot = FakeRobot()
        self.lens = FakeLens()
        self.camera = FakeCamera(rng)
        self.plc = FakePlc(parts)


class FakeMeasure:
    """measure(frame, setting): truth of the part in the station + an error as the plan
    describes it: with a split (shared_sd_mm / independent_sd_mm), a shared part drawn
    once per (presentation of a part, setting, entity) plus a part drawn per call; without
    one the whole error is shared (drawn once per presentation, setting and entity from the
    setting's distribution), as the decision then assumes."""

    def __init__(self, cell: FakeCell, rng: np.random.Generator, px_per_mm: float = 50.0):
        self.cell = cell
        self.rng = rng
        self.px_per_mm = px_per_mm
        self.hook = None             # fn(entity, setting) -> None | EntityMeasurement | raise
        self.calls = 0
        self.shared: dict = {}       # (part id, setting index, entity) -> shared error

    def __call__(self, frame, setting):
        self.calls += 1
        part = self.cell.plc.current
        out = {}
        for name, se in setting.entities.items():
            if self.hook:
                forced = self.hook(name, setting)
                if forced is not None:
                    out[name] = forced
                    continue
            split = se.decision_split
            key = (self.cell.plc.presented, setting.index, name)     # this presentation of the part
            if split.source == "all-shared fallback":
                if key not in self.shared:
                    dist = se.error.distribution
                    self.shared[key] = float(dist.sample(self.rng, None)) if hasattr(dist, "sample") else 0.0
                e = self.shared[key]
            else:
                if key not in self.shared:
                    self.shared[key] = float(self.rng.normal(0.0, split.shared_sd_mm))
                e = split.mean_mm + self.shared[key] + float(self.rng.normal(0.0, split.independent_sd_mm))
            mm = part.truth_mm[name] + e
            out[name] = EntityMeasurement(True, mm * self.px_per_mm, mm, {"contrast": 0.8})
        return out


def make_plan_dict(entities=None, n_settings=2, recipe_digest="sha256:recipe-a"):
    entities = entities or {"width": dict(nominal_mm=25.0, tolerance_mm=0.01, threshold=0.95,
                                          mean_mm=0.0005, sd_mm=0.002),
                            "height": dict(nominal_mm=12.0, tolerance_mm=0.02, threshold=0.9,
                                           mean_mm=0.0, sd_mm=0.003)}
    names = list(entities)
    settings = []
    for i in range(n_settings):
        pose = np.eye(4)
        pose[:3, 3] = [100.0 + 10 * i, -50.0, 400.0]
        ents = {n: dict(mean_mm=entities[n]["mean_mm"], sd_mm=entities[n]["sd_mm"], p_planned=0.97)
                for k, n in enumerate(names) if k % n_settings == i}
        settings.append(dict(index=i, base_T_tcp=pose.tolist(), focus_counts=1000 + 37 * i,
                             aperture_step=8 + i, entities=ents))
    return dict(recipe_digest=recipe_digest, model={"name": "fake"},
                entities={n: dict(nominal_mm=v["nominal_mm"], tolerance_mm=v["tolerance_mm"],
                                  threshold=v["threshold"]) for n, v in entities.items()},
                settings=settings)


def make_parts(n, truths_fn, start_id=1):
    return [FakePart(start_id + k, truths_fn(k)) for k in range(n)]


def test_fakes_behave_as_documented(rng):
    parts = make_parts(2, lambda k: {"width": 25.0})
    plc = FakePlc(parts)
    assert plc.read("part_present") == 1 and plc.read("part_id") == 1
    plc.write("pass", 1)
    plc.write("result_valid", 1)
    assert plc.read("ack") == 1 and plc.told[-1]["pass_"] == 1
    plc.write("result_valid", 0)
    assert plc.read("ack") == 0 and plc.read("part_id") == 1    # old part until start is seen low
    assert plc.read("start") == 0
    assert plc.read("part_id") == 2 and plc.read("start") == 1
    r = FakeRobot()
    target = np.eye(4)
    target[2, 3] = 5
    np.testing.assert_array_equal(r.move_to(target, 1, 1), target)
    assert r.calls == ["move"]


def test_injected_faults_fire_once_with_the_drivers_errors():
    import pytest
    fired = []
    r = FakeRobot()
    r.on_fault = lambda dev, f: fired.append((dev, f))
    target = np.eye(4)
    target[0, 3] = 10.0
    r.inject("drop", after=1, refuse_connects=1)
    r.move_to(target, 1, 1)                                   # the first move passes
    with pytest.raises(DeviceConnectionError):
        r.move_to(2 * target, 1, 1)
    assert not r.state().connected
    with pytest.raises(DeviceConnectionError):
        r.connect()                                           # refused once, then back
    r.connect()
    np.testing.assert_allclose(r.pose()[0, 3], 15.0)          # stopped half-way
    r.inject("protective_stop")
    with pytest.raises(DeviceFault):
        r.move_to(target, 1, 1)
    assert r.state().protective_stop
    r.recover()
    r.move_to(target, 1, 1)                                   # one-shot
    lens = FakeLens()
    lens.on_fault = lambda dev, f: fired.append((dev, f))
    lens.inject("timeout", after=1)
    lens.set_focus(10)
    with pytest.raises(DeviceTimeout):
        lens.set_aperture(step=8)
    lens.inject("error")
    with pytest.raises(DeviceFault) as e:
        lens.set_focus(5)
    assert not isinstance(e.value, DeviceTimeout) and e.value.device == "lens"
    cam = FakeCamera()
    cam.on_fault = lambda dev, f: fired.append((dev, f))
    cam.inject("timeout")
    with pytest.raises(DeviceTimeout):
        cam.capture(0.5)
    cam.capture(0.5)
    assert fired == [("robot", "drop"), ("robot", "protective_stop"), ("lens", "timeout"), ("lens", "error"),
                     ("camera", "timeout")]
    with pytest.raises(ValueError):
        r.inject("explode")
