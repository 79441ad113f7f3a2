"""Emulator faults that made hardware-in-the-loop runs fail for the wrong reasons (issue 14),
over the wire with the real client (ur_rtde 1.6.5) against the UR emulator subprocess.

- A move whose inverse kinematics has no solution is refused at once (the program
  stops, as on a controller) and the RTDE streams keep flowing: before, the IK ran
  while holding the controller lock and froze every stream for seconds.
- moveJ ends exactly at the commanded joints (no wrapping, no 2 pi jumps); a target
  outside +-2 pi is refused.
- An RTDE client that stops reading is dropped after a bounded time, not waited on forever.
"""
from __future__ import annotations

import json
import socket
import struct
import threading
import time

import numpy as np
import pytest

from drivers.errors import DeviceFault
from drivers.ur_rtde_robot import URRtdeRobot
from sim import ur_kinematics as kin
from sim import ur_rtde_wire as wire
from ur_fixtures import ur_emulator  # noqa: F401  (fixture)


class StreamWatch:
    """Polls a ur_rtde receive interface in a thread; ``max_gap`` is the largest jump of the
    controller's timestamp between two successive readings (2 ms at 500 Hz; the IK under
    the lock made it 1-8 s)."""

    def __init__(self, receive):
        self.r = receive
        self.stamps: list[float] = []
        self.disconnected = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="stream-watch", daemon=True)

    def _run(self):
        while not self._stop.is_set():
            if not self.r.isConnected():
                self.disconnected = True
            self.stamps.append(self.r.getTimestamp())
            time.sleep(0.001)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(5.0)

    @property
    def max_gap(self) -> float:
        t = np.unique(self.stamps)
        return float(np.diff(t).max()) if len(t) > 1 else float("inf")


def test_a_move_without_ik_solution_is_refused_and_the_streams_keep_flowing(ur_emulator):
    import rtde_receive

    emu = ur_emulator("--time-scale", "0")
    robot = URRtdeRobot(emu.host, connect_timeout=3.0, move_timeout=15.0)
    r = rtde_receive.RTDEReceiveInterface(emu.host, -1.0, ["timestamp", "actual_q"])
    try:
        robot.connect()
        home = robot.pose()
        inside_base = home.copy()
        inside_base[:3, 3] = [0.0, 0.0, 50.0]       # in the base column: no IK solution
        with StreamWatch(r) as watch:
            time.sleep(0.1)
            with pytest.raises(DeviceFault) as exc:
                robot.move_to(inside_base, speed=250.0, acceleration=1200.0)
            time.sleep(0.1)
        assert exc.value.code == "SCRIPT_STOPPED"          # refused, not a lost connection
        assert not watch.disconnected and r.isConnected()
        assert watch.max_gap < 1.0, f"the RTDE stream stalled for {watch.max_gap:.3f} s"
        robot.recover()
        target = home.copy()
        target[:3, 3] += [20.0, 0.0, 0.0]
        np.testing.assert_allclose(robot.move_to(target, 250.0, 1200.0), target, atol=1e-9)
    finally:
        r.disconnect()
        robot.close()


def test_movej_ends_at_the_commanded_joints_and_refuses_targets_beyond_two_pi(ur_emulator):
    import rtde_control
    import rtde_receive

    emu = ur_emulator("--time-scale", "0")
    c = rtde_control.RTDEControlInterface(emu.host)
    r = rtde_receive.RTDEReceiveInterface(emu.host, -1.0, ["timestamp", "actual_q", "actual_TCP_pose",
                                                             "runtime_state"])
    try:
        q0 = np.array(r.getActualQ())
        for q in ([5.0, -1.3, 1.4, -1.6, -1.5, 0.2],            # base beyond pi: not wrapped
                  [5.0, -1.3, 1.4, -1.6, 4.5, -5.9],            # wrists near 2 pi: no 2 pi jump
                  [-6.2, -2.0, 2.2, -4.5, 1.5, 6.2]):
            assert c.moveJ(q, 1.0, 2.0) is True
            time.sleep(0.02)
            np.testing.assert_allclose(r.getActualQ(), q, atol=1e-12)
            np.testing.assert_allclose(r.getActualTCPPose()[:3], kin.forward(q)[:3, 3], atol=1e-9)
        before = np.array(r.getActualQ())
        try:
            ok = c.moveJ([7.0, -1.3, 1.4, -1.6, -1.5, 0.2], 1.0, 2.0)
        except RuntimeError:
            ok = False
        assert ok is False                                     # refused ...
        time.sleep(0.05)
        np.testing.assert_allclose(r.getActualQ(), before, atol=1e-12)   # ... and the arm stayed
        assert r.getRuntimeState() == 1                        # the program stopped (STOPPED)
        assert c.reuploadScript() is True                      # returns before the script runs
        deadline = time.monotonic() + 20.0                  # a loaded machine: the fresh-clone run once missed 5 s
        while r.getRuntimeState() != 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert r.getRuntimeState() == 2, "the re-uploaded program did not start within 20 s"
        assert c.moveJ(q0.tolist(), 1.0, 2.0) is True
    finally:
        c.disconnect()
        r.disconnect()


def _packet(sock, ptype: int, payload: bytes = b"") -> tuple[int, bytes]:
    sock.sendall(wire.pack(ptype, payload))
    head = b""
    while len(head) < 3:
        head += sock.recv(3 - len(head))
    size, got = struct.unpack(">HB", head)
    body = b""
    while len(body) < size - 3:
        body += sock.recv(size - 3 - len(body))
    return got, body


def test_an_rtde_client_that_stops_reading_is_dropped_and_the_others_keep_streaming(ur_emulator):
    """Before, the session's send had no timeout: a client that stopped reading held its
    session thread (and the data it was sending) for good."""
    import rtde_receive

    emu = ur_emulator("--time-scale", "0")
    r = rtde_receive.RTDEReceiveInterface(emu.host, -1.0, ["timestamp"])
    stalled = socket.socket()
    try:
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1024)
        stalled.settimeout(3.0)
        stalled.connect((emu.host, 30004))
        assert _packet(stalled, ord("V"), struct.pack(">H", 2)) == (ord("V"), b"\x01")
        names = ",".join(["actual_q", "actual_TCP_pose", "target_q", "target_TCP_pose"] * 4)
        assert _packet(stalled, ord("O"), struct.pack(">d", 500.0) + names.encode())[1][0] == 1
        assert _packet(stalled, ord("S")) == (ord("S"), b"\x01")
        assert json.loads(emu.control("status"))["rtde_clients"] == 2
        deadline = time.monotonic() + 60.0           # buffers fill in seconds, then 2 s more
        while json.loads(emu.control("status"))["rtde_clients"] > 1 and time.monotonic() < deadline:
            time.sleep(0.2)                          # ... and the stalled client never reads
        assert json.loads(emu.control("status"))["rtde_clients"] == 1, "the stalled session was not dropped"
        t0 = r.getTimestamp()
        time.sleep(0.1)
        assert r.isConnected() and r.getTimestamp() > t0
    finally:
        stalled.close()
        r.disconnect()
