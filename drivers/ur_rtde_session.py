"""One ur_rtde session (pinned: ur-rtde 1.6.5) in the calling process.

``URRtdeSession`` owns the three ur_rtde clients: ``RTDEControlInterface``
(moves, stops, the uploaded control script), ``RTDEReceiveInterface`` (pose,
joints, modes, safety bits at the controller rate) and ``DashboardClient``
(power, brakes, protective-stop unlock). ``drivers.ur_rtde_robot.URRtdeRobot``
(the Robot backend) runs it in a child process (``drivers.ur_rtde_host``) so that
every call has a deadline; see docs/ur_robot.md.

- ``probe_controller`` speaks to each port with plain sockets and a deadline
  before any ur_rtde constructor runs (those hold the GIL and can block forever
  against a peer that accepts and never answers).
- ``move_to`` issues an asynchronous moveL and polls with its own timeout (a
  blocking moveL waits up to 300 s on a lost connection and returns False).
- Protective stop from ``safety_status_bits`` bit 2; ``recover()`` unlocks
  through the dashboard and re-uploads the control script.
- Units: mm / 4x4 ``base_T_tcp`` outside, UR's metres + rotation vectors inside
  (``pose_vector_from_matrix``, ``matrix_from_pose_vector``).
"""
from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from common.transforms import matrix_from_pose6, pose6_from_matrix
from drivers.errors import (DeviceConnectionError, DeviceError, DeviceFault, DeviceTimeout,
                            ProtocolError, SetpointOutOfRange)
from drivers.protocols import RobotState
from drivers.ur_rtde_probe import probe_controller


# ur_rtde's own limits for moveL (rtde_control_interface.h): m/s, m/s^2.
TOOL_SPEED_MAX_MM_S = 3000.0
TOOL_ACCELERATION_MAX_MM_S2 = 150000.0

ROBOT_MODES = {-1: "NO_CONTROLLER", 0: "DISCONNECTED", 1: "CONFIRM_SAFETY", 2: "BOOTING",
               3: "POWER_OFF", 4: "POWER_ON", 5: "IDLE", 6: "BACKDRIVE", 7: "RUNNING",
               8: "UPDATING_FIRMWARE"}
SAFETY_PROTECTIVE_STOP_BIT = 2
SAFETY_EMERGENCY_BITS = (5, 6, 7)    # system, robot, any emergency stop
RUNTIME_PLAYING = 2

RECEIVE_VARIABLES = ["timestamp", "actual_TCP_pose", "actual_q", "robot_mode", "safety_mode",
                     "safety_status_bits", "robot_status_bits", "runtime_state"]


# --- unit conversion at the boundary -------------------------------------------------

def pose_vector_from_matrix(base_T_tcp: np.ndarray) -> list[float]:
    """4x4 (mm) -> UR pose [x, y, z, rx, ry, rz] (metres, rotation vector)."""
    p = pose6_from_matrix(base_T_tcp)
    p[:3] /= 1000.0
    return p.tolist()


def matrix_from_pose_vector(pose) -> np.ndarray:
    """UR pose [x, y, z, rx, ry, rz] (metres, rotation vector) -> 4x4 (mm)."""
    p = np.asarray(pose, float)
    if p.shape != (6,) or not np.all(np.isfinite(p)):
        raise ProtocolError(f"controller sent an invalid pose {p.tolist()}", device="robot")
    return matrix_from_pose6(np.r_[p[:3] * 1000.0, p[3:]])


def check_transform(name: str, t, device: str = "robot") -> np.ndarray:
    """A finite 4x4 rigid transform, else SetpointOutOfRange naming what is wrong."""
    arr = np.asarray(t, dtype=float)
    if arr.shape != (4, 4):
        raise SetpointOutOfRange(f"{name} must be a 4x4 matrix, got shape {arr.shape}", device=device)
    if not np.all(np.isfinite(arr)):
        raise SetpointOutOfRange(f"{name} has non-finite entries", device=device)
    r = arr[:3, :3]
    ortho = float(np.abs(r.T @ r - np.eye(3)).max())
    if ortho > 1e-6 or abs(np.linalg.det(r) - 1.0) > 1e-6 or np.abs(arr[3] - [0, 0, 0, 1]).max() > 1e-12:
        raise SetpointOutOfRange(f"{name} is not a rigid transform (orthonormality error {ortho:.2e}, "
                                 f"limit 1e-6)", device=device)
    return arr


def check_move(base_T_tcp, speed: float, acceleration: float, reach_mm: float | None,
               device: str = "robot") -> np.ndarray:
    """Validate a moveL set-point (mm, mm/s, mm/s^2): SetpointOutOfRange names value and limit."""
    t = check_transform("base_T_tcp", base_T_tcp, device)
    if not (0 < speed <= TOOL_SPEED_MAX_MM_S):
        raise SetpointOutOfRange(f"speed {speed} mm/s outside (0, {TOOL_SPEED_MAX_MM_S:g}] mm/s",
                                 device=device)
    if not (0 < acceleration <= TOOL_ACCELERATION_MAX_MM_S2):
        raise SetpointOutOfRange(f"acceleration {acceleration} mm/s^2 outside "
                                 f"(0, {TOOL_ACCELERATION_MAX_MM_S2:g}] mm/s^2", device=device)
    if reach_mm is not None:
        dist = float(np.linalg.norm(t[:3, 3]))
        if dist > reach_mm:
            raise SetpointOutOfRange(f"pose at {dist:.1f} mm from the base exceeds the reach "
                                     f"{reach_mm:g} mm", device=device)
    return t


class URRtdeSession:
    """The ur_rtde session itself, in the calling process (``URRtdeRobot`` runs it in a child).

    Construction does no I/O; ``connect()`` is explicit.

    host: controller address; connect_timeout / move_timeout: seconds (the
    default deadline of ``move_to``); reach_mm: optional reach sphere about the
    base origin (pose outside -> SetpointOutOfRange); auto_power_on: power on and
    release the brakes at connect if the arm is powered off; frequency_hz: the
    receive stream's rate (default: the controller's, 500 Hz on e-Series);
    stale_after: seconds without a new data package that count as a lost link.
    """

    def __init__(self, host: str, *, name: str = "robot", connect_timeout: float = 5.0,
                 move_timeout: float = 60.0, reach_mm: float | None = None,
                 auto_power_on: bool = False, stale_after: float = 0.5,
                 stop_deceleration_mm_s2: float = 2000.0, frequency_hz: float | None = None):
        if not host:
            raise ValueError("host must be a non-empty address")
        for fld, val in (("connect_timeout", connect_timeout), ("move_timeout", move_timeout),
                         ("stale_after", stale_after), ("stop_deceleration_mm_s2", stop_deceleration_mm_s2)):
            if not val > 0:
                raise ValueError(f"{fld} must be > 0, got {val}")
        if reach_mm is not None and not reach_mm > 0:
            raise ValueError(f"reach_mm must be > 0, got {reach_mm}")
        if frequency_hz is not None and not (0 < frequency_hz <= 500):
            raise ValueError(f"frequency_hz {frequency_hz} outside (0, 500]")
        self.frequency_hz = frequency_hz
        self.name = name
        self.host = host
        self.connect_timeout = float(connect_timeout)
        self.move_timeout = float(move_timeout)
        self.reach_mm = reach_mm
        self.auto_power_on = auto_power_on
        self.stale_after = float(stale_after)
        self.stop_deceleration_mm_s2 = float(stop_deceleration_mm_s2)
        self.controller_info: dict = {}
        # ur_rtde's interfaces are compiled extensions without type information
        self._control: Any = None       # rtde_control.RTDEControlInterface
        self._receive: Any = None       # rtde_receive.RTDEReceiveInterface
        self._dashboard: Any = None     # dashboard_client.DashboardClient

    # --- errors -------------------------------------------------------------------
    def _err(self, cls, msg: str, code=None) -> DeviceError:
        return cls(msg, device=self.name, code=code)

    # --- connection -------------------------------------------------------------------
    @property
    def is_connected(self) -> bool:
        try:
            return (self._control is not None and self._receive is not None
                    and bool(self._control.isConnected()) and bool(self._receive.isConnected()))
        except RuntimeError:
            return False

    def connect(self) -> None:
        """Connect (idempotent); reconnects when a previous connection was lost."""
        if self.is_connected:
            return
        self._teardown()
        import dashboard_client
        import rtde_control
        import rtde_receive

        check_remote = self.host not in ("localhost", "127.0.0.1")
        try:
            info = probe_controller(self.host, self.connect_timeout, check_remote)
        except DeviceError as exc:
            exc.device = self.name
            raise
        self.controller_info = info
        try:
            self._dashboard = dashboard_client.DashboardClient(self.host)
            self._dashboard.connect(int(self.connect_timeout * 1000))
            self._power_up()
            self._control = rtde_control.RTDEControlInterface(self.host)
            self._receive = rtde_receive.RTDEReceiveInterface(
                self.host, float(self.frequency_hz or -1.0), RECEIVE_VARIABLES)
        except DeviceError:
            self._teardown()
            raise
        except (RuntimeError, ValueError) as exc:
            self._teardown()
            raise self._err(DeviceConnectionError, f"ur_rtde could not connect to {self.host}: {exc}") from None
        if not self.is_connected:
            self._teardown()
            raise self._err(DeviceConnectionError, f"ur_rtde reports no connection to {self.host}")
        try:
            self._wait_fresh(time.monotonic() + self.connect_timeout)
        except DeviceError:
            self._teardown()
            raise

    def _power_up(self) -> None:
        mode = self._dashboard_query("robotmode")
        if "RUNNING" in mode:
            return
        if not self.auto_power_on:
            raise self._err(DeviceFault, f"arm not running ({mode}); power it on and release the brakes",
                            code="NOT_RUNNING")
        self._dashboard.powerOn()
        self._dashboard.brakeRelease()
        deadline = time.monotonic() + self.connect_timeout
        while "RUNNING" not in self._dashboard_query("robotmode"):
            if time.monotonic() > deadline:
                raise self._err(DeviceTimeout, f"arm did not reach RUNNING within {self.connect_timeout} s")
            time.sleep(0.05)

    def _dashboard_query(self, what: str) -> str:
        try:
            return {"robotmode": self._dashboard.robotmode,
                    "safetystatus": self._dashboard.safetystatus}[what]()
        except RuntimeError as exc:
            raise self._err(DeviceConnectionError, f"dashboard {what} failed: {exc}") from None

    # ur_rtde's destructors call disconnect() again, which sleeps 0.5 s *holding the GIL*.
    # The host child process keeps disconnected interfaces here and leaves with os._exit,
    # so they are never destroyed (their sockets and threads are gone after disconnect()).
    keep_disposed = False
    _disposed: list = []

    def _teardown(self) -> None:
        ifaces = [i for i in (self._control, self._receive) if i is not None]
        self._control = self._receive = None
        if self.keep_disposed:
            self._disposed.extend(ifaces)

        def disconnect(iface) -> None:
            try:
                iface.disconnect()          # releases the GIL; sleeps ~0.5 s inside ur_rtde
            except RuntimeError:
                pass

        # both in parallel: each ur_rtde disconnect() sleeps 0.5 s
        workers = [threading.Thread(target=disconnect, args=(i,), name="ur-disconnect") for i in ifaces]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        if self._dashboard is not None:
            try:
                if self._dashboard.isConnected():
                    self._dashboard.disconnect()
            except RuntimeError:
                pass
            self._dashboard = None

    def close(self) -> None:
        self._teardown()

    def _require(self) -> None:
        if self._control is None or self._receive is None:
            raise self._err(DeviceConnectionError, "not connected (call connect())")
        if not self.is_connected:
            raise self._err(DeviceConnectionError, f"connection to {self.host} lost")

    def _wait_fresh(self, deadline: float, samples: int = 1) -> float:
        """Wait until the receive stream delivers ``samples`` new packets; returns the timestamp."""
        t0 = self._receive.getTimestamp()
        seen, last = 0, t0
        last_change = time.monotonic()
        while True:
            ts = self._receive.getTimestamp()
            if ts != last:
                seen += 1
                last, last_change = ts, time.monotonic()
                if seen >= samples:
                    return ts
            now = time.monotonic()
            if not self._receive.isConnected():
                raise self._err(DeviceConnectionError, f"receive stream from {self.host} lost")
            if now - last_change > self.stale_after:
                raise self._err(DeviceConnectionError,
                                f"no data from {self.host} for {self.stale_after} s")
            if now > deadline:
                raise self._err(DeviceTimeout, f"no fresh data from {self.host}")
            time.sleep(0.0005)

    # --- state ----------------------------------------------------------------------------
    def _safety_bits(self) -> int:
        return int(self._receive.getSafetyStatusBits())

    def state(self) -> RobotState:
        if not self.is_connected:
            return RobotState(connected=False, mode="DISCONNECTED", protective_stop=False,
                              emergency_stop=False, program_running=False)
        bits = self._safety_bits()
        mode = int(self._receive.getRobotMode())
        return RobotState(
            connected=True,
            mode=ROBOT_MODES.get(mode, f"MODE_{mode}"),
            protective_stop=bool(bits & (1 << SAFETY_PROTECTIVE_STOP_BIT)),
            emergency_stop=any(bits & (1 << b) for b in SAFETY_EMERGENCY_BITS),
            program_running=int(self._receive.getRuntimeState()) == RUNTIME_PLAYING,
        )

    def pose(self) -> np.ndarray:
        self._require()
        self._wait_fresh(time.monotonic() + self.stale_after * 2)
        return matrix_from_pose_vector(self._receive.getActualTCPPose())

    def joints(self) -> np.ndarray:
        """Actual joint angles (6,) in radians."""
        self._require()
        return np.asarray(self._receive.getActualQ(), float)

    # --- motion ------------------------------------------------------------------------------
    def check_setpoint(self, base_T_tcp, speed: float, acceleration: float) -> np.ndarray:
        return check_move(base_T_tcp, speed, acceleration, self.reach_mm, self.name)

    def _fault_if_stopped(self, doing: str) -> None:
        bits = self._safety_bits()
        if bits & (1 << SAFETY_PROTECTIVE_STOP_BIT):
            raise self._err(DeviceFault, f"protective stop {doing}; inspect the cell, then recover()",
                            code="PROTECTIVE_STOP")
        if any(bits & (1 << b) for b in SAFETY_EMERGENCY_BITS):
            raise self._err(DeviceFault, f"emergency stop {doing}", code="EMERGENCY_STOP")

    def move_to(self, base_T_tcp: np.ndarray, speed: float, acceleration: float,
                timeout: float | None = None) -> np.ndarray:
        """Linear move (mm/s, mm/s^2); blocks until done or ``timeout`` s; returns the reached pose."""
        t = self.check_setpoint(base_T_tcp, speed, acceleration)
        timeout = self.move_timeout if timeout is None else float(timeout)
        if timeout <= 0:
            raise ValueError(f"timeout must be > 0, got {timeout}")
        if not self.is_connected:
            self.connect()
        deadline = time.monotonic() + timeout
        self._fault_if_stopped("active")
        if int(self._receive.getRuntimeState()) != RUNTIME_PLAYING:
            raise self._err(DeviceFault, "control script not running on the controller; call recover()",
                            code="SCRIPT_STOPPED")
        before = self._control.getAsyncOperationProgressEx().operationId()
        try:
            ok = self._control.moveL(pose_vector_from_matrix(t), speed / 1000.0, acceleration / 1000.0, True)
        except (RuntimeError, ValueError) as exc:
            raise self._err(DeviceFault, f"moveL rejected: {exc}") from None
        if not ok:
            self._raise_why("moveL")
        started = False
        start_deadline = time.monotonic() + min(1.0, timeout)
        while True:
            if not self.is_connected:
                raise self._err(DeviceConnectionError, f"connection to {self.host} lost during the move")
            self._fault_if_stopped("during the move")
            status = self._control.getAsyncOperationProgressEx()
            if status.operationId() != before:
                started = True
            if started and not status.isAsyncOperationRunning():
                break
            if int(self._receive.getRuntimeState()) != RUNTIME_PLAYING:
                raise self._err(DeviceFault, "control script stopped during the move", code="SCRIPT_STOPPED")
            now = time.monotonic()
            if now > deadline:
                self._halt()
                raise self._err(DeviceTimeout, f"move not finished within {timeout} s")
            if not started and now > start_deadline:
                self._halt()
                raise self._err(ProtocolError, "controller acknowledged moveL but its async operation "
                                "never started (control script out of step?)")
            self._check_stream()
            time.sleep(0.002)
        self._wait_fresh(deadline + self.stale_after, samples=2)
        self._fault_if_stopped("at the end of the move")
        return matrix_from_pose_vector(self._receive.getActualTCPPose())

    def _check_stream(self) -> None:
        ts = self._receive.getTimestamp()
        now = time.monotonic()
        if ts != getattr(self, "_last_ts", None):
            self._last_ts, self._last_ts_at = ts, now
        elif now - self._last_ts_at > self.stale_after:
            raise self._err(DeviceConnectionError, f"no data from {self.host} for {self.stale_after} s")

    def _raise_why(self, command: str) -> None:
        if self.is_connected:
            # the receive stream lags the control stream: look at a state newer than the refusal
            self._wait_fresh(time.monotonic() + 2 * self.stale_after, samples=3)
        if not self.is_connected:
            raise self._err(DeviceConnectionError, f"{command}: connection to {self.host} lost")
        self._fault_if_stopped(f"({command} returned False)")
        if int(self._receive.getRuntimeState()) != RUNTIME_PLAYING:
            raise self._err(DeviceFault, f"{command}: control script stopped (unreachable pose?); "
                            "call recover()", code="SCRIPT_STOPPED")
        raise self._err(DeviceFault, f"{command} returned False")

    def _halt(self) -> None:
        try:
            self._control.stopL(self.stop_deceleration_mm_s2 / 1000.0, False)
        except RuntimeError:
            pass

    def stop(self) -> None:
        """Decelerate the arm to rest (stopL)."""
        self._require()
        try:
            self._control.stopL(self.stop_deceleration_mm_s2 / 1000.0, False)
        except RuntimeError as exc:
            raise self._err(DeviceConnectionError, f"stopL failed: {exc}") from None

    def recover(self) -> None:
        """Unlock a protective stop through the dashboard (operator request) and restart the script."""
        if self._dashboard is None or self._receive is None or self._control is None:
            raise self._err(DeviceConnectionError, "not connected (call connect())")
        try:
            if self._state_bit(SAFETY_PROTECTIVE_STOP_BIT):
                self._dashboard.closeSafetyPopup()
                self._dashboard.unlockProtectiveStop()
        except RuntimeError as exc:      # std::logic_error / runtime_error from ur_rtde
            msg = str(exc)
            code = "UNLOCK_REFUSED" if "Cannot unlock" in msg or "failure" in msg else None
            raise self._err(DeviceFault, f"unlock refused by the controller: {msg}", code=code) from None
        deadline = time.monotonic() + self.connect_timeout
        while self._state_bit(SAFETY_PROTECTIVE_STOP_BIT):
            if time.monotonic() > deadline:
                raise self._err(DeviceTimeout, "protective stop still set after unlock")
            time.sleep(0.005)
        # the receive stream lags the controller: judge the script on a state newer than this
        # call (a stale PLAYING skipped the re-upload and the next move was refused). Its own
        # bound: the wait for the stop to clear may have used the unlock's (a loaded controller
        # clears it late, and then three packets never fit in what was left: "no fresh data")
        self._wait_fresh(time.monotonic() + 2 * self.stale_after, samples=3)
        if not self._script_running():
            try:
                ok = self._control.reuploadScript()
            except RuntimeError as exc:
                raise self._err(DeviceConnectionError, f"re-uploading the control script failed: {exc}") from None
            if not ok:
                raise self._err(DeviceFault, "controller refused the control script")
            deadline = time.monotonic() + self.connect_timeout     # the script's start: its own bound
            while not self._script_running():
                if time.monotonic() > deadline:
                    raise self._err(DeviceTimeout, "control script did not start after recover()")
                time.sleep(0.005)

    def _script_running(self) -> bool:
        """The control script runs, as the receive stream AND the control interface (which
        refuses every command while its own view says otherwise) both see it."""
        return (int(self._receive.getRuntimeState()) == RUNTIME_PLAYING
                and bool(self._control.isProgramRunning()))

    def _state_bit(self, bit: int) -> bool:
        self._require()
        return bool(self._safety_bits() & (1 << bit))

    def __enter__(self) -> "URRtdeSession":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()
