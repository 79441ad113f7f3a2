"""State of an emulated UR e-Series controller and the stand-in for ur_rtde's control script.

``Controller`` holds what a controller reports over RTDE (pose, joints, robot mode,
safety bits, runtime state, the 48 int/double output and input registers) and
``Controller.tick`` (called at 500 Hz by ``sim.ur_emulator``) does what ur_rtde's
uploaded URScript does: reads the command from input_int_register_0, executes it,
and hand-shakes on output_int_register_0 (1 ready, 2 done) and, for asynchronous
moves, output_int_register_2 (bit 15 running, bits 16-23 a write counter, bits
24-30 the operation id), following the script shipped in ur_rtde 1.6.5.

Motion: a smooth rest-to-rest profile with the duration of a trapezoidal one,
times ``time_scale`` (0 = instant), to the commanded pose perturbed by the
positioning error model of ``sim.pose_error`` (seed 000 eqs. 2-3). A joint target
(moveJ) ends exactly at the commanded joints; one outside +-2 pi is refused (the
program stops). A pose target gets its joints by closed-form inverse kinematics
(``sim.ur_kinematics``, the solution within the joint limits nearest the current
joints), computed outside the controller lock; no solution stops the program.
During a linear move the reported joints are interpolated between the end
configurations (the TCP pose is the exact Cartesian path). No sockets here.

Motion check (``Controller.motion_check``, optional; sim/ur_emulator_check.py loads the cell's
by entry point): every commanded move is walked, before it starts, along the path this
controller drives (moveJ the joint line, moveL the flange's straight line); a move that comes
into contact runs to the contact and stops there in a protective stop (safety status bits 2
and 10, safety mode 3, the program stopped: the move returns failure, the dashboard answers
PROTECTIVE_STOP until ``unlock protective stop``), as a robot whose collision detection trips;
a move the check cannot follow (no inverse kinematics on the line, a joint jump at a
singularity) stops the program at its start, as an IK failure does.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from sim import ur_kinematics as kin
from sim.pose_error import PoseErrorModel, apply_differential, matrix_from_rotvec, rotvec_from_matrix


# robot_mode (RTDE guide)
ROBOT_MODE = {-1: "NO_CONTROLLER", 0: "DISCONNECTED", 1: "CONFIRM_SAFETY", 2: "BOOTING",
              3: "POWER_OFF", 4: "POWER_ON", 5: "IDLE", 6: "BACKDRIVE", 7: "RUNNING"}
MODE_POWER_OFF, MODE_IDLE, MODE_RUNNING = 3, 5, 7
# safety_status_bits
SAFETY_NORMAL_BIT, SAFETY_PSTOP_BIT, SAFETY_STOPPED_DUE_TO_SAFETY_BIT = 0, 2, 10
SAFETY_EMERGENCY_BITS = (5, 6, 7)
# runtime_state
RUNTIME_STOPPED, RUNTIME_PLAYING, RUNTIME_PAUSED = 1, 2, 4
# ur_rtde control script command codes (ur_rtde 1.6.5 rtde_control script)
CMD_MOVEJ, CMD_MOVEJ_IK, CMD_MOVEL, CMD_MOVEL_FK = 1, 2, 3, 4
CMD_PROTECTIVE_STOP, CMD_STOPL, CMD_STOPJ, CMD_IS_STEADY, CMD_STOP_SCRIPT = 31, 33, 34, 47, 255
READY, DONE = 1, 2


def log(msg: str) -> None:
    print(f"[ur-emulator] {msg}", file=sys.stderr, flush=True)


def trapezoid_duration(length: float, v: float, a: float) -> float:
    """Time of a rest-to-rest trapezoidal (or triangular) profile over ``length``."""
    if length <= 0:
        return 0.0
    v, a = max(v, 1e-9), max(a, 1e-9)
    if length >= v * v / a:
        return length / v + v / a
    return 2.0 * math.sqrt(length / a)


def trapezoid_fraction(t: float, total: float) -> float:
    """Path fraction s(t) in [0, 1] of a symmetric profile (smooth, monotone)."""
    if total <= 0 or t >= total:
        return 1.0
    x = max(t, 0.0) / total
    return x * x * (3.0 - 2.0 * x)


@dataclass
class Motion:
    kind: str                    # "movel" | "movej"
    start_T: np.ndarray          # base_T_tool0 (m) at start
    goal_T: np.ndarray           # reached pose (commanded + positioning error)
    start_q: np.ndarray
    goal_q: np.ndarray
    t0: float
    duration: float
    is_async: bool
    fault_at: float | None = None   # path fraction where a pending fault fires
    path_E: np.ndarray | None = None   # movej: true pose = forward(q) @ path_E along the path
    contact: str | None = None      # the contact at fault_at (Controller.motion_check): a protective stop
    stop_q: np.ndarray | None = None   # the joints at that contact (the check's)


@dataclass
class MoveJob:
    """A move command taken from the registers, solved outside the controller lock."""
    kind: str                    # "movel" | "movej"
    goal_T: np.ndarray           # commanded pose (m)
    reached_T: np.ndarray        # commanded pose + positioning error
    seed_q: np.ndarray
    goal_q: np.ndarray | None    # a joint target (moveJ): exact, no IK
    v: float
    a: float
    is_async: bool
    program: int                 # program run it belongs to (a stop in between discards it)
    start_q: np.ndarray | None = None   # the joints the move starts from
    start_T: np.ndarray | None = None   # the flange pose it starts from (m)


class MotionCheck(Protocol):
    """What the controller asks of a motion check (planner/collision/contact.py EmulatorCheck,
    loaded by entry point): the walk of a move, ``clear`` (then ``q`` the joints it ends in),
    else ``where`` (path fraction), ``q`` (joints there, rad), ``reason`` and ``contact`` (a
    protective stop, else a program stop)."""

    def movej(self, qa: np.ndarray, qb: np.ndarray) -> Any: ...

    def movel(self, qa: np.ndarray, Ta_mm: np.ndarray, Tb_mm: np.ndarray) -> Any: ...


@dataclass
class Faults:
    pstop_next_move: bool = False
    drop_next_move: bool = False
    drop_downtime: float | None = None
    silent: bool = False
    mute_setup: bool = False        # answer 'V'/'v' (a probe passes), then never answer again


class Controller:
    """The emulated controller state and the stand-in for ur_rtde's control script."""

    def __init__(self, error: PoseErrorModel, rng: np.random.Generator, time_scale: float,
                 unlock_delay: float, powered: bool, remote: bool, model: str = "UR5e",
                 home_T: np.ndarray | None = None, tcp_T_frame_mm: np.ndarray | None = None,
                 report: str = "commanded"):
        if report not in ("commanded", "actual"):
            raise ValueError(f"--report: must be 'commanded' or 'actual', got {report!r}")
        # report "commanded": actual_TCP_pose is what a real controller's encoders and
        # kinematic model give, i.e. without the positioning error (which the robot cannot
        # see); the displaced pose is ground truth, on the control port as "true_pose".
        self.report = report
        self.E = np.eye(4)              # true = reported @ E (error of the current move, tool frame)
        self.lock = threading.RLock()
        self.model = model
        self.error = error
        self.tcp_T_frame_mm = tcp_T_frame_mm      # frame of the positioning error (None: the TCP)
        self.rng = rng
        self.time_scale = time_scale
        self.unlock_delay = unlock_delay
        self.remote = remote
        self.t_start = time.monotonic()
        self.q = kin.HOME_Q.copy()
        if home_T is not None:
            q = kin.inverse(home_T, self.q, model)
            if q is None:
                raise ValueError("--home: pose has no inverse-kinematics solution for " + model)
            self.q = q
        self.T = kin.forward(self.q, model)
        self.target_T = self.T.copy()
        self.robot_mode = MODE_RUNNING if powered else MODE_POWER_OFF
        self.safety_bits = 1 << SAFETY_NORMAL_BIT
        self.safety_mode = 1
        self.pstop_time: float | None = None
        self.runtime_state = RUNTIME_STOPPED
        self.script_loaded = False
        self.out_int = [0] * 48
        self.out_double = [0.0] * 48
        self.in_int = [0] * 48
        self.in_double = [0.0] * 48
        self.executing_cmd = False
        self.program_run = 0            # bumped at every program start and stop
        self.motion: Motion | None = None
        self.async_wr_count = 0
        self.async_op_id = 0
        self.faults = Faults()
        self.on_drop: Callable[[float | None], None] | None = None   # set by the server
        # Optional check of every commanded move against the cell's collision model (the module
        # docstring; None: moves are not checked)
        self.motion_check: MotionCheck | None = None
        self.check_times: list[float] = []    # seconds each motion check took (the control port's status)
        self._write_async(-1)

    # --- time ---------------------------------------------------------------
    def now(self) -> float:
        return time.monotonic() - self.t_start

    # --- registers ------------------------------------------------------------
    def set_inputs(self, values: dict) -> None:
        with self.lock:
            for name, v in values.items():
                if name.startswith("input_int_register_"):
                    self.in_int[int(name.rsplit("_", 1)[1])] = int(v)
                elif name.startswith("input_double_register_"):
                    self.in_double[int(name.rsplit("_", 1)[1])] = float(v)

    def _write_async(self, value: int) -> None:
        """The control script's async progress register (output_int_register_2)."""
        self.async_wr_count = (self.async_wr_count + 1) % 256
        if value == 0:
            self.async_op_id = (self.async_op_id + 1) % 128
        reg = self.async_wr_count * 65536 + self.async_op_id * 16777216
        if value >= 0:
            reg += min(value, 32767) + 32768
        self.out_int[2] = reg

    # --- state queries ------------------------------------------------------
    @property
    def protective_stopped(self) -> bool:
        return bool(self.safety_bits & (1 << SAFETY_PSTOP_BIT))

    def robot_status_bits(self) -> int:
        bits = 0
        if self.robot_mode >= 4:
            bits |= 1            # power on
        if self.runtime_state == RUNTIME_PLAYING:
            bits |= 2            # program running
        return bits

    def reported_T(self) -> np.ndarray:
        """The pose the controller reports (see ``report``)."""
        if self.report == "actual":
            return self.T
        return self.T @ np.linalg.inv(self.E)

    def snapshot(self) -> dict:
        with self.lock:
            moving = self.motion is not None
            return {
                "timestamp": self.now(),
                "actual_TCP_pose": kin.pose_vector(self.reported_T()).tolist(),
                "true_TCP_pose": kin.pose_vector(self.T).tolist(),
                "target_TCP_pose": kin.pose_vector(self.target_T).tolist(),
                "actual_q": self.q.tolist(),
                "target_q": self.q.tolist(),
                "robot_mode": self.robot_mode,
                "joint_mode": [253 if self.robot_mode == MODE_RUNNING else 236] * 6,
                "safety_mode": self.safety_mode,
                "safety_status": self.safety_mode,
                "safety_status_bits": self.safety_bits,
                "robot_status_bits": self.robot_status_bits(),
                "runtime_state": self.runtime_state,
                "speed_scaling": 1.0,
                "target_speed_fraction": 1.0,
                "actual_main_voltage": 48.0,
                "actual_robot_voltage": 48.0,
                "out_int": list(self.out_int),
                "out_double": list(self.out_double),
                "in_int": list(self.in_int),
                "in_double": list(self.in_double),
                "moving": moving,
            }

    # --- script port ------------------------------------------------------------
    def load_script(self, text: str) -> None:
        with self.lock:
            self.script_loaded = True
            self.motion = None
            if self.robot_mode == MODE_RUNNING and not self.protective_stopped:
                self._start_program()
            else:
                log(f"program not started: robot mode {ROBOT_MODE.get(self.robot_mode)}, "
                    f"protective stop {self.protective_stopped}")

    def _start_program(self) -> None:
        self.program_run += 1
        self.runtime_state = RUNTIME_PLAYING
        self.executing_cmd = False
        self._write_async(-1)
        self.out_int[0] = READY

    def _stop_program(self, why: str) -> None:
        if self.runtime_state != RUNTIME_STOPPED:
            log(f"program stopped: {why}")
        self.program_run += 1
        self.runtime_state = RUNTIME_STOPPED
        if self.motion is not None and self.motion.is_async:
            self._write_async(-1)
        self.motion = None
        self.out_int[0] = 0

    # --- protective stop -------------------------------------------------------
    def protective_stop(self, why: str) -> None:
        with self.lock:
            self.safety_bits = (1 << SAFETY_PSTOP_BIT) | (1 << SAFETY_STOPPED_DUE_TO_SAFETY_BIT)
            self.safety_mode = 3
            self.pstop_time = self.now()
            self._stop_program(f"protective stop ({why})")

    def unlock_protective_stop(self) -> str:
        with self.lock:
            if not self.protective_stopped:
                return "Protective stop releasing"
            if self.now() - (self.pstop_time or 0.0) < self.unlock_delay:
                return (f"Cannot unlock protective stop until {self.unlock_delay:g}s after occurrence. "
                        "Always inspect cause of protective stop before unlocking")
            self.safety_bits = 1 << SAFETY_NORMAL_BIT
            self.safety_mode = 1
            self.pstop_time = None
            return "Protective stop releasing"

    # --- the control-script stand-in ---------------------------------------------
    def tick(self) -> None:
        """One control cycle. A move's inverse kinematics runs after the lock is released
        (``_solve``), so the RTDE streams, the dashboard and the control port never wait
        for it; it is closed-form, so its time is bounded (about 2 ms here, at most eight branches)."""
        with self.lock:
            self._advance_motion()
            if self.runtime_state != RUNTIME_PLAYING:
                return
            cmd = self.in_int[0]
            if cmd == 0:
                self.executing_cmd = False
                if self.motion is None or self.motion.is_async:
                    self.out_int[0] = READY
                return
            if self.executing_cmd:
                return
            self.executing_cmd = True
            job = self._process(cmd)
        if job is not None:
            self._solve(job)

    def _solve(self, job: MoveJob) -> None:
        goal_q = job.goal_q
        if goal_q is None:
            goal_q = kin.inverse(job.reached_T, job.seed_q, self.model)      # outside the lock
        stop = None
        if goal_q is not None and self.motion_check is not None:
            walk = self._check(job, goal_q)                                    # outside the lock too
            if walk.clear and job.kind == "movel":
                goal_q = np.asarray(walk.q, float)      # the line's joints, in the branch the arm is in
            stop = None if walk.clear else walk
        with self.lock:
            if job.program != self.program_run or self.runtime_state != RUNTIME_PLAYING:
                return                    # the program stopped while the move was being solved
            if goal_q is None:
                self._stop_program("inverse kinematics failed: no solution within the joint limits "
                                   f"for pose {np.round(kin.pose_vector(job.goal_T), 6).tolist()}")
                return
            if stop is not None and not stop.contact:
                self._stop_program(f"motion check: {job.kind} cannot be followed: {stop.reason}")
                return
            self._start_move(job, goal_q, stop)

    def _check(self, job: MoveJob, goal_q: np.ndarray) -> Any:
        """The motion check's walk of a solved move (a stop logged with its time)."""
        assert self.motion_check is not None and job.start_q is not None and job.start_T is not None
        t0 = time.perf_counter()
        if job.kind == "movej":
            stop = self.motion_check.movej(job.start_q, goal_q)
        else:
            stop = self.motion_check.movel(job.start_q, _mm(job.start_T), _mm(job.reached_T))
        self.check_times.append(time.perf_counter() - t0)
        if not stop.clear:
            log(f"motion check: {job.kind} {'contact' if stop.contact else 'refused'} at "
                f"{100 * stop.where:.0f} % of the path ({stop.reason}; checked in "
                f"{1000 * self.check_times[-1]:.0f} ms)")
        return stop

    def _pose_args(self) -> tuple[np.ndarray, float, float, bool]:
        p = np.array(self.in_double[0:6])
        return p, self.in_double[6], self.in_double[7], self.in_int[1] == 1

    def _process(self, cmd: int) -> MoveJob | None:
        if cmd in (CMD_MOVEJ, CMD_MOVEJ_IK, CMD_MOVEL, CMD_MOVEL_FK):
            p, v, a, is_async = self._pose_args()
            kind = "movel" if cmd in (CMD_MOVEL, CMD_MOVEL_FK) else "movej"
            seed, goal_q = self.q.copy(), None
            if cmd in (CMD_MOVEL, CMD_MOVEJ_IK):
                goal_T = kin.matrix_from_pose_vector(p)
            else:
                # a joint target: the controller refuses one outside the joint limits (a runtime
                # error that stops the program), and a joint move ends exactly at it
                if not (np.all(np.isfinite(p)) and np.all(np.abs(p) <= kin.JOINT_LIMIT_RAD)):
                    self._stop_program(f"{'movej' if cmd == CMD_MOVEJ else 'movel'}: target joint "
                                       f"position {np.round(p, 6).tolist()} outside the joint limits "
                                       f"(+-{kin.JOINT_LIMIT_RAD:.6f} rad)")
                    return None
                goal_T = kin.forward(p, self.model)
                seed = p.copy()
                if cmd == CMD_MOVEJ:
                    goal_q = p.copy()
            reached_T = goal_T
            if not self.error.is_zero:
                d = self.error.sample(self.rng)
                reached_T = _m(apply_differential(_mm(goal_T), d, self.tcp_T_frame_mm))
            return MoveJob(kind, goal_T, reached_T, seed, goal_q, v, a, is_async, self.program_run,
                           self.q.copy(), self.T.copy())
        elif cmd in (CMD_STOPL, CMD_STOPJ):
            if self.motion is not None:
                if self.motion.is_async:
                    self._write_async(-1)
                self.motion = None
                self.target_T = self.T.copy()
            self.out_int[0] = DONE
        elif cmd == CMD_PROTECTIVE_STOP:
            self.protective_stop("triggerProtectiveStop")
        elif cmd == CMD_IS_STEADY:
            self.out_int[1] = 1 if self.motion is None else 0
            self.out_int[0] = DONE
        elif cmd == CMD_STOP_SCRIPT:
            self._stop_program("stop script command")
        else:
            # A command this stand-in does not emulate: fail loudly like a script error.
            self._stop_program(f"command {cmd} is not emulated")
        return None

    def _start_move(self, job: MoveJob, goal_q: np.ndarray, stop: Any = None) -> None:
        kind, goal_T, reached_T, v, a, is_async = (job.kind, job.goal_T, job.reached_T, job.v, job.a,
                                                   job.is_async)
        # a joint target keeps its joints exact; the positioning error then rides on the path
        path_E = np.linalg.inv(goal_T) @ reached_T if job.goal_q is not None else None
        if kind == "movel":
            length = float(np.linalg.norm(reached_T[:3, 3] - self.T[:3, 3]))
            if length < 1e-6:
                length = float(np.linalg.norm(rotvec_from_matrix(reached_T[:3, :3] @ self.T[:3, :3].T)))
        else:
            length = float(np.max(np.abs(goal_q - self.q)))
        duration = self.time_scale * trapezoid_duration(length, v, a)
        fault_at = 0.5 if (self.faults.pstop_next_move or self.faults.drop_next_move) else None
        if stop is not None:
            fault_at = float(stop.where)
        self.target_T = goal_T
        if self.report == "commanded":
            # keep the reported pose continuous at the start of the move: the path runs from
            # the true start to the true goal, reported through the new move's error
            self.E = np.linalg.inv(goal_T) @ reached_T
        self.motion = Motion(kind, self.T.copy(), reached_T, self.q.copy(), np.array(goal_q, float),
                             self.now(), duration, is_async, fault_at, path_E,
                             None if stop is None else stop.reason, None if stop is None else np.asarray(stop.q, float))
        if is_async:
            self._write_async(0)
            self.out_int[0] = DONE
        self._advance_motion()

    def _advance_motion(self) -> None:
        m = self.motion
        if m is None:
            return
        t = self.now() - m.t0
        s = trapezoid_fraction(t, m.duration)
        if m.fault_at is not None and s >= m.fault_at:
            s = m.fault_at if (m.duration > 0 or m.contact is not None) else 0.0   # a contact: where it is
            self._interpolate(m, s)
            m.fault_at = None
            if m.contact is not None:
                if m.stop_q is not None:
                    self.q = m.stop_q.copy()        # the check's joints at the contact (a moveL's by IK)
                self.protective_stop(f"collision: {m.contact}")
                return
            if self.faults.pstop_next_move:
                self.faults.pstop_next_move = False
                self.protective_stop("injected fault")
                return
            if self.faults.drop_next_move:
                self.faults.drop_next_move = False
                if self.on_drop is not None:
                    self.on_drop(self.faults.drop_downtime)
        self._interpolate(m, s)
        if s >= 1.0:
            self.T, self.q = m.goal_T.copy(), m.goal_q.copy()
            self.motion = None
            if m.is_async:
                self._write_async(-1)
            elif self.runtime_state == RUNTIME_PLAYING:
                self.out_int[0] = DONE
        elif m.is_async and m.duration > 0:
            self._write_async(int(1000 * s))

    def _interpolate(self, m: Motion, s: float) -> None:
        self.q = m.start_q + s * (m.goal_q - m.start_q)
        if m.kind == "movej":
            self.T = kin.forward(self.q, self.model)
            if m.path_E is not None:
                self.T = self.T @ m.path_E
            return
        rel = rotvec_from_matrix(m.goal_T[:3, :3] @ m.start_T[:3, :3].T)
        t = np.eye(4)
        t[:3, :3] = matrix_from_rotvec(s * rel) @ m.start_T[:3, :3]
        t[:3, 3] = m.start_T[:3, 3] + s * (m.goal_T[:3, 3] - m.start_T[:3, 3])
        self.T = t


def _mm(t_m: np.ndarray) -> np.ndarray:
    t = t_m.copy()
    t[:3, 3] *= 1000.0
    return t


def _m(t_mm: np.ndarray) -> np.ndarray:
    t = t_mm.copy()
    t[:3, 3] /= 1000.0
    return t
