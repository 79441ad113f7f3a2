"""In-process simulated robot: the ``drivers.protocols.Robot`` capability, no wire.

``SimRobot`` *behaves* like an arm (it is a sim, not a mock): every move reaches
the commanded pose perturbed by the positioning error model of
``sim.pose_error`` (seeds 000/001), motion is instant by default or takes the
time of a trapezoidal profile scaled by ``time_scale`` (then it really sleeps:
a sim may sleep only when configured to emulate timing), the workspace is a
reach shell about the shoulder, and faults can be injected for the sequencer's
fault tests:

- ``inject_fault("drop")``: the connection is lost part-way through the next
  move (``DeviceConnectionError``; ``connect()`` again to reconnect, unless
  ``refuse_connect`` is set);
- ``inject_fault("protective_stop")``: the next move stops part-way in a
  protective stop (``DeviceFault`` code ``PROTECTIVE_STOP``); ``recover()``
  clears it, refused for ``unlock_delay`` seconds like the real dashboard;
- ``inject_fault("emergency_stop")``: like a protective stop, but ``recover()``
  refuses (an operator must release the e-stop: ``release_emergency_stop()``);
- ``inject_fault("stall")``: the next move never finishes (``DeviceTimeout``
  after the move's timeout; with ``time_scale == 0`` the timeout is not slept).

On a cell with a ``collision:`` section the arm checks its own moves, as the UR emulator does
(``use_motion_check``, installed by sim/sim_robot_check.py with the planner's check loaded by
its entry point): it tracks its joints (``joints()``, rad), every move is walked along the
flange's line from them, and a move that comes into contact stops there in a protective stop
(``DeviceFault`` code ``PROTECTIVE_STOP``, naming the pair); a line the check cannot follow
(no inverse kinematics on it, a joint jump) is refused before any motion
(``SetpointOutOfRange``). Without it the arm has no joints and checks nothing.

Units: mm, mm/s, mm/s^2, radians, seconds. Construction does no I/O.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, SetpointOutOfRange
from drivers.protocols import RobotState
from sim.pose_error import PoseErrorModel, apply_differential, matrix_from_rotvec, rotvec_from_matrix

FAULTS = ("drop", "protective_stop", "emergency_stop", "stall")

# UR5e home flange pose (sim.ur_kinematics.forward(HOME_Q)) in mm.
DEFAULT_HOME = np.array([[0.0, 1.0, 0.0, -491.9],
                         [1.0, 0.0, 0.0, -133.3],
                         [0.0, 0.0, -1.0, 487.9],
                         [0.0, 0.0, 0.0, 1.0]])


def trapezoid_duration(length: float, v: float, a: float) -> float:
    """Rest-to-rest time over ``length`` with speed ``v`` and acceleration ``a``."""
    if length <= 0:
        return 0.0
    if length >= v * v / a:
        return length / v + v / a
    return 2.0 * float(np.sqrt(length / a))


class SimRobot:
    """Simulated arm. ``error`` (or ``seed``/``rng``) sets the positioning error.

    ``report``: what ``pose()`` and ``move_to`` return. ``"commanded"`` (default) is what a
    real arm's encoders report: the commanded pose, since the positioning error (the seeds'
    displacement error: calibration, compliance, repeatability) is invisible to the robot
    itself. ``"actual"`` reports the displaced pose. The displaced pose is always available
    as ``true_pose()`` (ground truth, e.g. for the rendering camera).
    """

    def __init__(self, name: str = "robot", *, home: np.ndarray | None = None,
                 error: PoseErrorModel | None = None, rng: np.random.Generator | None = None,
                 seed: int | None = None, time_scale: float = 0.0,
                 reach_mm: float = 850.0, min_reach_mm: float = 150.0,
                 shoulder_mm=(0.0, 0.0, 162.5), tcp_T_frame: np.ndarray | None = None,
                 move_timeout: float = 60.0, unlock_delay: float = 0.0,
                 max_speed_mm_s: float = 3000.0, max_acceleration_mm_s2: float = 150000.0,
                 report: str = "commanded"):
        if report not in ("commanded", "actual"):
            raise ValueError(f"report must be 'commanded' or 'actual', got {report!r}")
        if time_scale < 0:
            raise ValueError(f"time_scale must be >= 0, got {time_scale}")
        if not (0 <= min_reach_mm < reach_mm):
            raise ValueError(f"need 0 <= min_reach_mm < reach_mm, got {min_reach_mm}, {reach_mm}")
        if move_timeout <= 0 or unlock_delay < 0:
            raise ValueError("move_timeout must be > 0 and unlock_delay >= 0")
        self.name = name
        self.error = error if error is not None else PoseErrorModel()
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        self.time_scale = float(time_scale)
        self.reach_mm = float(reach_mm)
        self.min_reach_mm = float(min_reach_mm)
        self.shoulder_mm = np.asarray(shoulder_mm, float)
        self.tcp_T_frame = tcp_T_frame
        self.move_timeout = float(move_timeout)
        self.unlock_delay = float(unlock_delay)
        self.max_speed = float(max_speed_mm_s)
        self.max_acceleration = float(max_acceleration_mm_s2)
        self.refuse_connect = False
        self.moves = 0
        self.last_differential = np.zeros(6)    # ground truth of the last move's error
        self.report = report
        self._pose = np.array(DEFAULT_HOME if home is None else home, dtype=float)   # actual
        self._reported = self._pose.copy()
        self._commanded = self._pose.copy()         # where the controller put the flange (no error)
        self.motion_check: Any = None               # use_motion_check (None: moves unchecked)
        self.q: np.ndarray | None = None             # joints (rad), tracked with a motion check
        self.joints: Callable[[], np.ndarray] | None = None   # the start-joint check reads it
        self._connected = False
        self._pstop_at: float | None = None
        self._estop = False
        self._fault: str | None = None
        self._fault_fraction = 0.5

    # --- connection -----------------------------------------------------------------
    def connect(self) -> None:
        if self._connected:
            return
        if self.refuse_connect:
            raise DeviceConnectionError("simulated controller unreachable", device=self.name)
        self._connected = True

    def close(self) -> None:
        self._connected = False

    def _require(self) -> None:
        if not self._connected:
            raise DeviceConnectionError("not connected", device=self.name)

    # --- faults ---------------------------------------------------------------------
    def inject_fault(self, kind: str, at_fraction: float = 0.5) -> None:
        """Arm a fault for the next move, firing at ``at_fraction`` of the path."""
        if kind not in FAULTS:
            raise ValueError(f"unknown fault {kind!r} (known: {', '.join(FAULTS)})")
        if not (0.0 <= at_fraction <= 1.0):
            raise ValueError(f"at_fraction {at_fraction} outside [0, 1]")
        self._fault, self._fault_fraction = kind, float(at_fraction)

    def clear_faults(self) -> None:
        self._fault = None

    def release_emergency_stop(self) -> None:
        """The operator twists the e-stop button out (then ``recover()``)."""
        self._estop = False

    # --- state --------------------------------------------------------------------------
    def state(self) -> RobotState:
        if not self._connected:
            return RobotState(connected=False, mode="DISCONNECTED", protective_stop=False,
                              emergency_stop=False, program_running=False)
        stopped = self._pstop_at is not None
        return RobotState(connected=True, mode="RUNNING", protective_stop=stopped and not self._estop,
                          emergency_stop=self._estop, program_running=not stopped)

    def pose(self) -> np.ndarray:
        self._require()
        return self._reported.copy()

    def commanded_pose(self) -> np.ndarray:
        """The pose the controller put the flange at (no positioning error; the home pose at first)."""
        return self._commanded.copy()

    def true_pose(self) -> np.ndarray:
        """The pose the arm actually holds (commanded pose + positioning error): ground truth."""
        return self._pose.copy()

    def _set_pose(self, actual: np.ndarray, commanded: np.ndarray) -> None:
        self._pose = actual
        self._commanded = commanded
        self._reported = commanded if self.report == "commanded" else actual

    def use_motion_check(self, check: Any, q: npt.ArrayLike) -> None:
        """Check every move with ``check`` (``movel(q, Ta_mm, Tb_mm)`` -> a walk with ``clear``,
        ``where`` (path fraction), ``q``, ``reason``, ``contact``: planner/collision/contact.py's
        EmulatorCheck), the arm starting in joints ``q`` (rad) at its present pose."""
        self.motion_check, self.q = check, np.asarray(q, float).copy()
        self.joints = self._joints

    def _joints(self) -> np.ndarray:
        self._require()
        assert self.q is not None                    # set with the motion check
        return self.q.copy()

    def _walk(self, target: np.ndarray):
        """The check's walk of the linear move from the commanded pose to ``target`` (None:
        unchecked); a line it cannot follow is refused here, before any motion."""
        if self.motion_check is None:
            return None
        walk = self.motion_check.movel(self.q, self._commanded, target)
        if not walk.clear and not walk.contact:
            raise SetpointOutOfRange(f"the move cannot be followed: {walk.reason} (not moved)", device=self.name)
        return walk

    def _stopped_at(self, start: np.ndarray, stop: np.ndarray) -> None:
        """A checked arm stopped part-way (a fault, a timeout): its joints at the commanded ``stop``."""
        if self.motion_check is not None:
            self.q = np.asarray(self.motion_check.movel(self.q, start, stop).q, float)

    def stop(self) -> None:
        self._require()

    def recover(self) -> None:
        self._require()
        if self._pstop_at is None:
            return
        if self._estop:
            raise DeviceFault("emergency stop pressed: release it before recovering", device=self.name,
                              code="EMERGENCY_STOP")
        if time.monotonic() - self._pstop_at < self.unlock_delay:
            raise DeviceFault(f"cannot unlock protective stop until {self.unlock_delay:g} s after it",
                              device=self.name, code="UNLOCK_REFUSED")
        self._pstop_at = None

    # --- motion -------------------------------------------------------------------------
    def check_setpoint(self, base_T_tcp, speed: float, acceleration: float) -> np.ndarray:
        t = np.asarray(base_T_tcp, dtype=float)
        if t.shape != (4, 4) or not np.all(np.isfinite(t)):
            raise SetpointOutOfRange(f"base_T_tcp must be a finite 4x4 matrix, got shape {t.shape}",
                                     device=self.name)
        r = t[:3, :3]
        ortho = float(np.abs(r.T @ r - np.eye(3)).max())
        if ortho > 1e-6 or abs(np.linalg.det(r) - 1.0) > 1e-6 or np.abs(t[3] - [0, 0, 0, 1]).max() > 1e-12:
            raise SetpointOutOfRange(f"base_T_tcp is not a rigid transform (orthonormality error "
                                     f"{ortho:.2e}, limit 1e-6)", device=self.name)
        if not (0 < speed <= self.max_speed):
            raise SetpointOutOfRange(f"speed {speed} mm/s outside (0, {self.max_speed:g}] mm/s",
                                     device=self.name)
        if not (0 < acceleration <= self.max_acceleration):
            raise SetpointOutOfRange(f"acceleration {acceleration} mm/s^2 outside "
                                     f"(0, {self.max_acceleration:g}] mm/s^2", device=self.name)
        dist = float(np.linalg.norm(t[:3, 3] - self.shoulder_mm))
        if dist > self.reach_mm:
            raise SetpointOutOfRange(f"pose at {dist:.1f} mm from the shoulder exceeds the reach "
                                     f"{self.reach_mm:g} mm", device=self.name)
        if dist < self.min_reach_mm:
            raise SetpointOutOfRange(f"pose at {dist:.1f} mm from the shoulder is inside the minimum "
                                     f"reach {self.min_reach_mm:g} mm", device=self.name)
        return t

    def _wait(self, seconds: float) -> None:
        if self.time_scale > 0 and seconds > 0:
            time.sleep(seconds)

    def move_to(self, base_T_tcp: np.ndarray, speed: float, acceleration: float,
                timeout: float | None = None) -> np.ndarray:
        """Linear move; returns the reached pose as the arm reports it (see ``report``)."""
        target = self.check_setpoint(base_T_tcp, speed, acceleration)
        timeout = self.move_timeout if timeout is None else float(timeout)
        if timeout <= 0:
            raise ValueError(f"timeout must be > 0, got {timeout}")
        self._require()
        st = self.state()
        if st.emergency_stop:
            raise DeviceFault("emergency stop active", device=self.name, code="EMERGENCY_STOP")
        if st.protective_stop:
            raise DeviceFault("protective stop active; recover() first", device=self.name,
                              code="PROTECTIVE_STOP")
        walk = self._walk(target)
        d = self.error.sample(self.rng) + self.error.systematic(target)
        reached = target if self.error.is_zero else apply_differential(target, d, self.tcp_T_frame)
        start = self._pose
        length = float(np.linalg.norm(reached[:3, 3] - start[:3, 3]))
        duration = self.time_scale * trapezoid_duration(length, speed, acceleration)
        start_cmd = self._commanded
        fault, self._fault = self._fault, None
        s = self._fault_fraction
        if walk is not None and walk.contact and (fault is None or walk.where < s):
            fault, s = "contact", float(walk.where)      # the arm's collision stop comes first
        if fault is None:
            if duration > timeout:
                self._wait(timeout)
                f = timeout / duration
                self._set_pose(_interpolate(start, reached, f), _interpolate(start_cmd, target, f))
                self._stopped_at(start_cmd, self._commanded)
                raise DeviceTimeout(f"move not finished within {timeout} s (needs {duration:.3f} s)",
                                    device=self.name)
            self._wait(duration)
            self._set_pose(reached, target)
            self.q = None if walk is None else np.asarray(walk.q, float)
            self.last_differential = d
            self.moves += 1
            return self._reported.copy()
        if fault == "stall":
            self._wait(timeout)
            raise DeviceTimeout(f"move not finished within {timeout} s", device=self.name)
        self._wait(s * duration)
        self._set_pose(_interpolate(start, reached, s), _interpolate(start_cmd, target, s))
        if fault == "contact":
            assert walk is not None
            self.q = np.asarray(walk.q, float)
            self._pstop_at = time.monotonic()
            raise DeviceFault(f"protective stop: collision: {walk.reason} at {s:.0%} of the move; inspect the "
                              "cell, then recover()", device=self.name, code="PROTECTIVE_STOP")
        self._stopped_at(start_cmd, self._commanded)
        if fault == "drop":
            self._connected = False
            raise DeviceConnectionError("connection lost during the move", device=self.name)
        self._pstop_at = time.monotonic()
        if fault == "emergency_stop":
            self._estop = True
            raise DeviceFault("emergency stop during the move", device=self.name, code="EMERGENCY_STOP")
        raise DeviceFault("protective stop during the move; inspect the cell, then recover()",
                          device=self.name, code="PROTECTIVE_STOP")

    def __enter__(self) -> "SimRobot":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _interpolate(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Pose a fraction s of the way from a to b (linear position, geodesic rotation)."""
    out = np.eye(4)
    rel = rotvec_from_matrix(b[:3, :3] @ a[:3, :3].T)
    out[:3, :3] = matrix_from_rotvec(s * rel) @ a[:3, :3]
    out[:3, 3] = a[:3, 3] + s * (b[:3, 3] - a[:3, 3])
    return out
