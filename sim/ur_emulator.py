"""Wire-level emulator of a Universal Robots e-Series controller, run as a process.

    python -m sim.ur_emulator --host 127.0.0.2 [--translation-sd MM] [--rotation-sd RAD]
        [--seed N] [--fault protective_stop|drop|silent] [--time-scale S]
        [--unlock-delay S] [--control-port P] [--power-off] [--local-mode]

It serves, on its own loopback address (ports fixed as on a real controller):

- 30004 RTDE (protocol 2): 'V', 'v' (controller version 5.x), output/input recipe
  setup, 'S'/'P', output data packages at the client's frequency (500 Hz for
  ur_rtde), input packages decoded by the recipe ids handed out;
- 29999 dashboard server (line protocol): power on/off, brake release, robotmode,
  safetymode/safetystatus, unlock protective stop (refused for --unlock-delay s
  after the stop), is in remote control, play/stop/pause, running, programState,
  PolyscopeVersion, get serial number, get robot model, close safety popup, quit;
- 30003 script port: accepts URScript. URScript is NOT interpreted: a complete
  program marks the controller PLAYING and this process then acts as ur_rtde's
  control script would (``ScriptEmulator``): it reads input_int_register_0 as the
  command (MOVEJ 1, MOVEJ_IK 2, MOVEL 3, MOVEL_FK 4, PROTECTIVE_STOP 31, STOPL 33,
  STOPJ 34, IS_STEADY 47, STOP_SCRIPT 255), answers on output_int_register_0
  (1 ready, 2 done) and reports async move progress on output_int_register_2
  in the script's bit layout;
- a control port (default 29990, same address) for tests: one command per line,
  ``fault protective_stop`` | ``fault drop [DOWNTIME_S]`` | ``fault silent`` |
  ``fault mute_setup`` | ``fault none`` | ``error T_SD_MM R_SD_RAD`` | ``restore`` | ``status`` | ``ping``.

Motion is a trapezoidal-profile interpolation (``--time-scale 0``: instant) to
the commanded pose *perturbed by the positioning error model* of
``sim.pose_error`` (seed 000 eqs. 2-3, in the TCP frame). Joint angles come from
the kinematic model in ``sim.ur_kinematics``.

Faults: ``protective_stop`` stops the next move half-way and sets the protective
stop bit (bit 2) of safety_status_bits, safety mode 3, and stops the program;
``drop`` closes every client connection half-way through the next move and stops
listening for DOWNTIME_S seconds (default: until ``restore``); ``silent`` makes
every port accept connections and never answer, and stops the data streams;
``mute_setup`` answers RTDE 'V' and 'v' (so a handshake probe passes) and then
goes silent at the output recipe setup (a peer that hangs ur_rtde's constructor).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from sim import ur_kinematics as kin
from sim import ur_rtde_wire as wire
from sim.pose_error import PoseErrorModel, apply_differential, rotvec_from_matrix, matrix_from_rotvec

RTDE_PORT, SCRIPT_PORT, DASHBOARD_PORT, CONTROL_PORT = 30004, 30003, 29999, 29990
CONTROLLER_VERSION = (5, 15, 2, 1)
POLYSCOPE_VERSION = "URSoftware 5.15.2.1 (Jun 18 2024)"
SERIAL_NUMBER = "20235500001"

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


VERBOSE = False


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
                 home_T: np.ndarray | None = None, tcp_T_frame_mm: np.ndarray | None = None):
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
        self.motion: Motion | None = None
        self.async_wr_count = 0
        self.async_op_id = 0
        self.faults = Faults()
        self.on_drop = None          # callable(downtime) set by the server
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

    def snapshot(self) -> dict:
        with self.lock:
            moving = self.motion is not None
            return {
                "timestamp": self.now(),
                "actual_TCP_pose": kin.pose_vector(self.T).tolist(),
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
        self.runtime_state = RUNTIME_PLAYING
        self.executing_cmd = False
        self._write_async(-1)
        self.out_int[0] = READY

    def _stop_program(self, why: str) -> None:
        if self.runtime_state != RUNTIME_STOPPED:
            log(f"program stopped: {why}")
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
            self._process(cmd)

    def _pose_args(self) -> tuple[np.ndarray, float, float, bool]:
        p = np.array(self.in_double[0:6])
        return p, self.in_double[6], self.in_double[7], self.in_int[1] == 1

    def _process(self, cmd: int) -> None:
        if cmd in (CMD_MOVEJ, CMD_MOVEJ_IK, CMD_MOVEL, CMD_MOVEL_FK):
            p, v, a, is_async = self._pose_args()
            if cmd in (CMD_MOVEL, CMD_MOVEJ_IK):
                goal_T = kin.matrix_from_pose_vector(p)
            else:
                goal_T = kin.forward(p, self.model)
            kind = "movel" if cmd in (CMD_MOVEL, CMD_MOVEL_FK) else "movej"
            self._start_move(kind, goal_T, v, a, is_async)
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

    def _start_move(self, kind: str, goal_T: np.ndarray, v: float, a: float, is_async: bool) -> None:
        reached_T = goal_T
        if not self.error.is_zero:
            d = self.error.sample(self.rng)
            reached_mm = apply_differential(_mm(goal_T), d, self.tcp_T_frame_mm)
            reached_T = _m(reached_mm)
        goal_q = kin.inverse(reached_T, self.q, self.model)
        if goal_q is None:
            self._stop_program("inverse kinematics failed: pose unreachable")
            return
        if kind == "movel":
            length = float(np.linalg.norm(reached_T[:3, 3] - self.T[:3, 3]))
            if length < 1e-6:
                length = float(np.linalg.norm(rotvec_from_matrix(reached_T[:3, :3] @ self.T[:3, :3].T)))
        else:
            length = float(np.max(np.abs(goal_q - self.q)))
        duration = self.time_scale * trapezoid_duration(length, v, a)
        fault_at = 0.5 if (self.faults.pstop_next_move or self.faults.drop_next_move) else None
        self.target_T = goal_T
        self.motion = Motion(kind, self.T.copy(), reached_T, self.q.copy(), goal_q,
                             self.now(), duration, is_async, fault_at)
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
            s = m.fault_at if m.duration > 0 else 0.0
            self._interpolate(m, s)
            m.fault_at = None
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


def output_value(name: str, snap: dict):
    """The value of one RTDE output variable in a controller snapshot."""
    if name in snap:
        return snap[name]
    for prefix, key in (("output_int_register_", "out_int"), ("output_double_register_", "out_double"),
                        ("input_int_register_", "in_int"), ("input_double_register_", "in_double")):
        if name.startswith(prefix):
            return snap[key][int(name[len(prefix):])]
    t = wire.OUTPUT_TYPES[name]
    if t.startswith("VECTOR"):
        return [0.0 if t.endswith("D") else 0] * int(wire.TYPE_FORMATS[t][0])
    if t == "DOUBLE":
        return 0.0
    if t == "BOOL":
        return False
    return 0


class Server:
    """Listeners and sessions of one emulated controller on one address."""

    def __init__(self, host: str, controller: Controller, control_port: int, silent: bool):
        self.host = host
        self.ctl = controller
        self.control_port = control_port
        self.ctl.faults.silent = silent
        self.ctl.on_drop = self._drop
        self.stop_event = threading.Event()
        self.generation = 0          # bumped on a drop: sessions of older generations close
        self.listening = threading.Event()
        self.listening.set()
        self.recipe_lock = threading.Lock()
        self._restore_timer: threading.Timer | None = None
        self.listeners: list[socket.socket] = []

    # --- lifecycle ------------------------------------------------------------
    def start(self) -> None:
        for port, handler in ((RTDE_PORT, self._rtde_session), (DASHBOARD_PORT, self._dashboard_session),
                              (SCRIPT_PORT, self._script_session)):
            threading.Thread(target=self._listen, args=(port, handler, True), daemon=True,
                             name=f"listen-{port}").start()
        threading.Thread(target=self._listen, args=(self.control_port, self._control_session, False),
                         daemon=True, name="listen-control").start()
        threading.Thread(target=self._tick_loop, daemon=True, name="controller").start()

    def _tick_loop(self) -> None:
        period = 0.002
        nxt = time.monotonic()
        while not self.stop_event.is_set():
            try:
                self.ctl.tick()
            except Exception as exc:      # report, stop the program, keep the controller alive
                log(f"controller tick failed: {exc!r}")
                with self.ctl.lock:
                    self.ctl._stop_program(f"internal error {exc!r}")
            nxt += period
            delay = nxt - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                nxt = time.monotonic()

    def _bind(self, port: int) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, port))
        s.listen(8)
        s.settimeout(0.05)
        return s

    def _listen(self, port: int, handler, droppable: bool) -> None:
        sock = self._bind(port)
        if droppable:
            self.listeners.append(sock)
        try:
            while not self.stop_event.is_set():
                if droppable and not self.listening.is_set():
                    sock.close()           # (already closed by _drop; closing twice is harmless)
                    while not self.listening.is_set() and not self.stop_event.is_set():
                        self.listening.wait(0.05)
                    if self.stop_event.is_set():
                        return
                    sock = self._bind(port)
                    self.listeners.append(sock)
                    continue
                try:
                    conn, _ = sock.accept()
                except (socket.timeout, BlockingIOError):
                    continue
                except OSError:
                    continue
                if droppable and not self.listening.is_set():
                    conn.close()           # accepted in the instant of a drop: refuse it
                    continue
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                threading.Thread(target=self._guard, args=(handler, conn, droppable), daemon=True,
                                 name=f"session-{port}").start()
        finally:
            sock.close()

    def _guard(self, handler, conn: socket.socket, droppable: bool) -> None:
        gen = self.generation
        try:
            if droppable and self.ctl.faults.silent:
                self._silent(conn, gen)
            else:
                handler(conn, gen if droppable else None)
        except (ConnectionError, BrokenPipeError):
            pass
        except Exception as exc:          # one bad client must not take the emulator down
            log(f"session closed: {exc!r}")
        finally:
            try:
                conn.close()
            except OSError:
                pass

    def _alive(self, gen: int | None) -> bool:
        return not self.stop_event.is_set() and (gen is None or gen == self.generation)

    def _silent(self, conn: socket.socket, gen: int) -> None:
        conn.settimeout(0.05)
        while self._alive(gen):
            try:
                if conn.recv(65536) == b"":
                    return
            except socket.timeout:
                continue

    def _drop(self, downtime: float | None) -> None:
        log(f"fault: dropping all connections (downtime {downtime})")
        self.generation += 1
        self.listening.clear()
        for sock in self.listeners:        # stop accepting at once, not at the next poll
            try:
                sock.close()
            except OSError:
                pass
        self.listeners.clear()
        if downtime is not None:
            self._restore_timer = threading.Timer(downtime, self.restore)
            self._restore_timer.daemon = True
            self._restore_timer.start()

    def restore(self) -> None:
        self.listening.set()

    # --- RTDE -------------------------------------------------------------------
    def _rtde_session(self, conn: socket.socket, gen: int) -> None:
        reader = wire.PacketReader()
        outputs: wire.Recipe | None = None
        inputs: dict[int, wire.Recipe] = {}
        next_id = 1
        period = 0.002
        started = False
        next_send = time.monotonic()
        while self._alive(gen):
            if self.ctl.faults.silent:
                self._silent(conn, gen)
                return
            timeout = max(0.0, next_send - time.monotonic()) if started else 0.05
            r, _, _ = select.select([conn], [], [], timeout)
            if r:
                data = conn.recv(65536)
                if not data:
                    return
                for ptype, payload in reader.feed(data):
                    if ptype == wire.REQUEST_PROTOCOL_VERSION:
                        ver = wire.parse_protocol_request(payload)
                        conn.sendall(wire.reply_protocol(ver in (1, 2)))
                    elif ptype == wire.GET_URCONTROL_VERSION:
                        conn.sendall(wire.reply_version(*CONTROLLER_VERSION))
                    elif ptype == wire.SETUP_OUTPUTS and self.ctl.faults.mute_setup:
                        self._silent(conn, gen)
                        return
                    elif ptype == wire.SETUP_OUTPUTS:
                        freq, names = wire.parse_output_setup(payload)
                        types = [wire.OUTPUT_TYPES.get(n, "NOT_FOUND") for n in names]
                        ok = "NOT_FOUND" not in types and 0 < freq <= 500
                        rid = 1 if ok else 0
                        if ok:
                            outputs = wire.Recipe(rid, names, tuple(types))
                            period = 1.0 / freq
                        conn.sendall(wire.reply_setup(wire.SETUP_OUTPUTS, rid, types))
                    elif ptype == wire.SETUP_INPUTS:
                        names = wire.parse_input_setup(payload)
                        types = [wire.INPUT_TYPES.get(n, "NOT_FOUND") for n in names]
                        if "NOT_FOUND" in types or not names:
                            conn.sendall(wire.reply_setup(wire.SETUP_INPUTS, 0, types))
                        else:
                            inputs[next_id] = wire.Recipe(next_id, names, tuple(types))
                            conn.sendall(wire.reply_setup(wire.SETUP_INPUTS, next_id, types))
                            next_id += 1
                    elif ptype == wire.START:
                        started = outputs is not None
                        if VERBOSE:
                            log(f"RTDE client started: outputs {list(outputs.names) if outputs else []} at "
                                f"{1.0 / period:g} Hz, {len(inputs)} input recipes")
                        conn.sendall(wire.reply_ok(wire.START, started))
                        next_send = time.monotonic()
                    elif ptype == wire.PAUSE:
                        started = False
                        conn.sendall(wire.reply_ok(wire.PAUSE, True))
                    elif ptype == wire.DATA_PACKAGE:
                        _, values = wire.decode_data(payload, inputs)
                        self.ctl.set_inputs(values)
                    elif ptype == wire.TEXT_MESSAGE:
                        pass
                    else:
                        raise wire.WireError(f"unknown packet type {ptype}")
            if started and outputs is not None and time.monotonic() >= next_send:
                snap = self.ctl.snapshot()
                conn.sendall(wire.encode_data(outputs, [output_value(n, snap) for n in outputs.names]))
                next_send += period
                if time.monotonic() - next_send > 0.1:      # fell far behind: resynchronise
                    next_send = time.monotonic() + period

    # --- dashboard ----------------------------------------------------------------
    def _lines(self, conn: socket.socket, gen: int | None):
        conn.settimeout(0.05)
        buf = b""
        while self._alive(gen):
            try:
                data = conn.recv(4096)
            except socket.timeout:
                continue
            if not data:
                return
            buf += data
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                yield line.decode(errors="replace").strip()

    def _dashboard_session(self, conn: socket.socket, gen: int) -> None:
        conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
        for line in self._lines(conn, gen):
            reply = self.dashboard(line)
            conn.sendall((reply + "\n").encode())
            if line == "quit":
                return

    def dashboard(self, line: str) -> str:
        c = self.ctl
        with c.lock:
            if line == "PolyscopeVersion":
                return POLYSCOPE_VERSION
            if line == "version":
                return "Version information: " + POLYSCOPE_VERSION.split()[1]
            if line == "get serial number":
                return SERIAL_NUMBER
            if line == "get robot model":
                return c.model.rstrip("e")
            if line == "is in remote control":
                return "true" if c.remote else "false"
            if line == "robotmode":
                return "Robotmode: " + ROBOT_MODE.get(c.robot_mode, str(c.robot_mode))
            if line in ("safetymode", "safetystatus"):
                name = "PROTECTIVE_STOP" if c.protective_stopped else "NORMAL"
                return ("Safetymode: " if line == "safetymode" else "Safetystatus: ") + name
            if line == "power on":
                if c.robot_mode == MODE_POWER_OFF:
                    c.robot_mode = MODE_IDLE
                return "Powering on"
            if line == "power off":
                c.robot_mode = MODE_POWER_OFF
                c._stop_program("power off")
                return "Powering off"
            if line == "brake release":
                if c.robot_mode in (MODE_IDLE, 4):
                    c.robot_mode = MODE_RUNNING
                return "Brake releasing"
            if line == "unlock protective stop":
                return c.unlock_protective_stop()
            if line == "close safety popup":
                return "closing safety popup"
            if line == "close popup":
                return "closing popup"
            if line.startswith("popup "):
                return "showing popup"
            if line.startswith("addToLog "):
                return "Added log message"
            if line == "running":
                return "Program running: " + ("true" if c.runtime_state == RUNTIME_PLAYING else "false")
            if line == "programState":
                return {RUNTIME_PLAYING: "PLAYING", RUNTIME_PAUSED: "PAUSED"}.get(
                    c.runtime_state, "STOPPED") + " <unnamed>"
            if line == "get loaded program":
                return "No program loaded"
            if line == "isProgramSaved":
                return "true <unnamed>"
            if line == "stop":
                c._stop_program("dashboard stop")
                return "Stopped"
            if line == "pause":
                if c.runtime_state != RUNTIME_PLAYING:
                    return "Failed to execute: pause"
                c.runtime_state = RUNTIME_PAUSED
                return "Pausing program"
            if line == "play":
                if not c.script_loaded or c.robot_mode != MODE_RUNNING or c.protective_stopped:
                    return "Failed to execute: play"
                c._start_program()
                return "Starting program"
            if line == "quit":
                return "Disconnected"
            return f"could not understand: '{line}'"

    # --- script port --------------------------------------------------------------
    def _script_session(self, conn: socket.socket, gen: int) -> None:
        conn.settimeout(0.05)
        buf = ""
        while self._alive(gen):
            try:
                data = conn.recv(65536)
            except socket.timeout:
                continue
            if not data:
                return
            buf += data.decode(errors="replace")
            program = _complete_program(buf)
            if program is not None:
                text, buf = program
                log(f"script received ({len(text)} chars)")
                self.ctl.load_script(text)

    # --- control ----------------------------------------------------------------------
    def _control_session(self, conn: socket.socket, gen: None) -> None:
        for line in self._lines(conn, None):
            conn.sendall((self.control(line) + "\n").encode())

    def control(self, line: str) -> str:
        parts = line.split()
        c = self.ctl
        if not parts:
            return "error: empty command"
        with c.lock:
            if parts[0] == "ping":
                return "pong"
            if parts[0] == "status":
                snap = c.snapshot()
                return json.dumps({"robot_mode": snap["robot_mode"], "runtime_state": snap["runtime_state"],
                                   "safety_status_bits": snap["safety_status_bits"],
                                   "pose": snap["actual_TCP_pose"], "moving": snap["moving"],
                                   "listening": self.listening.is_set(), "silent": c.faults.silent})
            if parts[0] == "restore":
                self.restore()
                return "ok"
            if parts[0] == "error" and len(parts) == 3:
                try:
                    c.error = PoseErrorModel.from_sd(float(parts[1]), float(parts[2]))
                except ValueError as exc:
                    return f"error: {exc}"
                return "ok"
            if parts[0] == "fault" and len(parts) >= 2:
                kind = parts[1]
                if kind == "protective_stop":
                    c.faults.pstop_next_move = True
                elif kind == "drop":
                    c.faults.drop_next_move = True
                    c.faults.drop_downtime = float(parts[2]) if len(parts) > 2 else None
                elif kind == "silent":
                    c.faults.silent = True
                elif kind == "mute_setup":
                    c.faults.mute_setup = True
                elif kind == "none":
                    c.faults = Faults()
                else:
                    return f"error: unknown fault {kind!r}"
                return "ok"
        return f"error: unknown command {line!r}"


def _complete_program(buf: str) -> tuple[str, str] | None:
    """A complete top-level URScript program (``def name():`` ... ``end``) at the start of buf."""
    lines = buf.split("\n")
    in_def = False
    for i, line in enumerate(lines[:-1]):
        if not in_def and (line.startswith("def ") or line.startswith("sec ")):
            in_def = True
        elif in_def and line.rstrip() == "end":
            return "\n".join(lines[:i + 1]), "\n".join(lines[i + 1:])
    return None


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m sim.ur_emulator", description=__doc__.split("\n")[0])
    p.add_argument("--host", default="127.0.0.2", help="loopback address to bind (each instance its own)")
    p.add_argument("--translation-sd", type=float, default=0.0, help="positioning error SD per axis, mm")
    p.add_argument("--rotation-sd", type=float, default=0.0, help="positioning error SD per axis, rad")
    p.add_argument("--seed", type=int, default=0, help="seed of the positioning error generator")
    p.add_argument("--fault", choices=["none", "protective_stop", "drop", "silent", "mute_setup"],
                   default="none")
    p.add_argument("--drop-downtime", type=float, default=None, help="seconds before listening again after a drop")
    p.add_argument("--time-scale", type=float, default=1.0, help="motion time multiplier (0 = instant)")
    p.add_argument("--unlock-delay", type=float, default=5.0, help="seconds a protective stop cannot be unlocked")
    p.add_argument("--control-port", type=int, default=CONTROL_PORT)
    p.add_argument("--model", default="UR5e", choices=sorted(kin.UR_MODELS))
    p.add_argument("--power-off", action="store_true", help="start powered off (needs power on + brake release)")
    p.add_argument("--local-mode", action="store_true", help="answer 'is in remote control' with false")
    p.add_argument("--home", default=None,
                   help="initial TCP pose, written --home=x,y,z,rx,ry,rz (mm, rotation vector rad); default UR home")
    p.add_argument("--error-frame", default=None,
                   help="frame of the positioning error in the tool, written --error-frame=x,y,z,rx,ry,rz "
                        "(mm, rad; e.g. the hand-eye tcp_T_cam, as the seeds apply it); default the TCP")
    p.add_argument("--verbose", action="store_true", help="log each RTDE client's recipes")
    return p.parse_args(argv)


def _six(flag: str, text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{flag}: not six numbers: {text!r}") from None
    if len(vals) != 6:
        raise ValueError(f"{flag}: expected 6 values x,y,z,rx,ry,rz, got {len(vals)}")
    return vals


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        error = PoseErrorModel.from_sd(args.translation_sd, args.rotation_sd)
        if args.time_scale < 0 or args.unlock_delay < 0:
            raise ValueError("--time-scale and --unlock-delay must be >= 0")
        home_T = None
        if args.home is not None:
            vals = _six("--home", args.home)
            home_T = kin.matrix_from_pose_vector([v / 1000.0 for v in vals[:3]] + vals[3:])
        frame = None
        if args.error_frame is not None:
            frame = kin.matrix_from_pose_vector(_six("--error-frame", args.error_frame))
        ctl = Controller(error, np.random.default_rng(args.seed), args.time_scale, args.unlock_delay,
                         powered=not args.power_off, remote=not args.local_mode, model=args.model,
                         home_T=home_T, tcp_T_frame_mm=frame)
    except ValueError as exc:
        print(f"ur_emulator: {exc}", file=sys.stderr)
        return 2
    global VERBOSE
    VERBOSE = args.verbose
    server = Server(args.host, ctl, args.control_port, silent=args.fault == "silent")
    if args.fault == "protective_stop":
        ctl.faults.pstop_next_move = True
    elif args.fault == "mute_setup":
        ctl.faults.mute_setup = True
    elif args.fault == "drop":
        ctl.faults.drop_next_move = True
        ctl.faults.drop_downtime = args.drop_downtime
    # Bind everything before announcing readiness.
    try:
        for port in (RTDE_PORT, DASHBOARD_PORT, SCRIPT_PORT, args.control_port):
            probe = socket.socket()
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind((args.host, port))
            probe.close()
    except OSError as exc:
        print(f"ur_emulator: cannot bind {args.host}: {exc}", file=sys.stderr)
        return 3
    server.start()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    time.sleep(0.1)
    print(f"READY host={args.host} rtde={RTDE_PORT} dashboard={DASHBOARD_PORT} script={SCRIPT_PORT} "
          f"control={args.control_port}", flush=True)
    while not stop.wait(0.2):
        pass
    server.stop_event.set()
    return 0


class EmulatorProcess:
    """Start ``python -m sim.ur_emulator`` as a subprocess and talk to its control port."""

    def __init__(self, host: str, *extra_args: str, control_port: int = CONTROL_PORT,
                 python: str = sys.executable, ready_timeout: float = 10.0):
        self.host = host
        self.control_port = control_port
        self.args = [python, "-m", "sim.ur_emulator", "--host", host,
                     "--control-port", str(control_port), *extra_args]
        self.ready_timeout = ready_timeout
        self.proc: subprocess.Popen | None = None

    def start(self) -> "EmulatorProcess":
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=None,
                                     cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        deadline = time.monotonic() + self.ready_timeout
        line = b""
        while time.monotonic() < deadline:
            r, _, _ = select.select([self.proc.stdout], [], [], 0.1)
            if r:
                line = self.proc.stdout.readline()
                if line.startswith(b"READY"):
                    return self
                if not line:
                    break
        self.stop()
        raise RuntimeError(f"UR emulator on {self.host} did not become ready: {line!r}")

    def control(self, command: str, timeout: float = 5.0) -> str:
        with socket.create_connection((self.host, self.control_port), timeout=timeout) as s:
            s.sendall((command + "\n").encode())
            buf = b""
            while not buf.endswith(b"\n"):
                chunk = s.recv(4096)
                if not chunk:
                    break
                buf += chunk
        reply = buf.decode().strip()
        if reply.startswith("error"):
            raise RuntimeError(f"emulator control {command!r}: {reply}")
        return reply

    def stop(self, timeout: float = 5.0) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self.proc = None

    def __enter__(self) -> "EmulatorProcess":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


if __name__ == "__main__":
    sys.exit(main())
