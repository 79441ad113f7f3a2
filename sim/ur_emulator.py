"""Wire-level emulator of a Universal Robots e-Series controller, run as a process.

    python -m sim.ur_emulator --host 127.0.0.2 [--translation-sd MM] [--rotation-sd RAD]
        [--seed N] [--fault protective_stop|drop|silent|mute_setup] [--drop-downtime S]
        [--time-scale S] [--unlock-delay S] [--home=x,y,z,rx,ry,rz] [--error-frame=...]
        [--model UR5e] [--control-port P] [--power-off] [--local-mode] [--verbose]
        [--cell FILE [--part-mesh FILE]] [--home-joints=J1,...,J6]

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
  control script would (``sim.ur_controller.Controller``): it reads input_int_register_0 as the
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

With ``--cell`` (a cell config with a ``collision:`` section) every commanded move is
checked against the cell's collision model before it runs, and a move into contact stops
there in a protective stop (sim/ur_emulator_check.py, docs/motion.md).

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
import select
import signal
import socket
import sys
import threading
import time

import numpy as np

from sim import ur_kinematics as kin
from sim import ur_rtde_wire as wire
from sim.pose_error import PoseErrorModel
from sim.ur_dashboard import dashboard_reply
from sim.ur_controller import (Controller, Faults, log)
from sim.ur_emulator_check import add_arguments as add_check_arguments, apply as apply_check, six as _six

RTDE_PORT, SCRIPT_PORT, DASHBOARD_PORT, CONTROL_PORT = 30004, 30003, 29999, 29990
CONTROLLER_VERSION = (5, 15, 2, 1)

VERBOSE = False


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
        self.rtde_clients = 0        # live RTDE sessions (status on the control port)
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

    # A client that stops reading (its receive buffer full) blocks a send: after this long
    # the session is closed, as a controller drops an RTDE client that cannot keep up.
    SEND_TIMEOUT_S = 2.0

    def _guard(self, handler, conn: socket.socket, droppable: bool) -> None:
        gen = self.generation
        conn.settimeout(self.SEND_TIMEOUT_S)      # every blocking call of a session is bounded
        try:
            if droppable and self.ctl.faults.silent:
                self._silent(conn, gen)
            else:
                handler(conn, gen if droppable else None)
        except (ConnectionError, BrokenPipeError):
            pass
        except TimeoutError:
            log(f"session closed: the client did not read for {self.SEND_TIMEOUT_S:g} s")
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
        with self.recipe_lock:
            self.rtde_clients += 1
        try:
            self._rtde_serve(conn, gen)
        finally:
            with self.recipe_lock:
                self.rtde_clients -= 1

    def _rtde_serve(self, conn: socket.socket, gen: int) -> None:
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
        return dashboard_reply(self.ctl, line)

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
                                   "pose": snap["actual_TCP_pose"], "true_pose": snap["true_TCP_pose"],
                                   "moving": snap["moving"], "q": snap["actual_q"],
                                   "check_ms": [round(1000 * t, 2) for t in c.check_times[-100:]],
                                   "listening": self.listening.is_set(), "silent": c.faults.silent,
                                   "rtde_clients": self.rtde_clients})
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
    p.add_argument("--report", choices=["commanded", "actual"], default="commanded",
                   help="actual_TCP_pose without (commanded, as a real controller) or with the "
                        "positioning error; the displaced pose is always 'true_pose' on the control port")
    p.add_argument("--verbose", action="store_true", help="log each RTDE client's recipes")
    add_check_arguments(p)        # --cell, --part-mesh, --home-joints (sim/ur_emulator_check.py)
    return p.parse_args(argv)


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
                         home_T=home_T, tcp_T_frame_mm=frame, report=args.report)
        check_line = apply_check(args, ctl)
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
    log(check_line)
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


if __name__ == "__main__":
    sys.exit(main())
