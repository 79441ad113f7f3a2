"""RTDE and dashboard wire level of the UR emulator, spoken with plain sockets (no ur_rtde)."""
from __future__ import annotations

import socket
import struct
import time

import pytest

from sim import ur_rtde_wire as wire
from sim.ur_emulator import _complete_program
from ur_fixtures import ur_emulator  # noqa: F401  (fixture)


def test_packet_round_trip_and_incremental_reader():
    rec = wire.Recipe(3, ("input_int_register_0", "input_double_register_0", "external_force_torque"),
                      ("INT32", "DOUBLE", "VECTOR6D"))
    pkt = wire.encode_data(rec, [7, 1.5, [1, 2, 3, 4, 5, 6]])
    assert struct.unpack(">HB", pkt[:3]) == (len(pkt), ord("U"))
    assert len(pkt) == 3 + 1 + 4 + 8 + 48
    reader = wire.PacketReader()
    assert reader.feed(pkt[:5]) == []
    (ptype, payload), = reader.feed(pkt[5:])
    got_rec, values = wire.decode_data(payload, {3: rec})
    assert got_rec is rec
    assert values == {"input_int_register_0": 7, "input_double_register_0": 1.5,
                      "external_force_torque": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]}
    with pytest.raises(wire.WireError, match="unknown input recipe id 4"):
        wire.decode_data(b"\x04" + payload[1:], {3: rec})
    with pytest.raises(wire.WireError, match="expects"):
        wire.decode_data(payload[:-1], {3: rec})


def test_output_setup_parse():
    payload = struct.pack(">d", 500.0) + b"timestamp,actual_q,"
    assert wire.parse_output_setup(payload) == (500.0, ("timestamp", "actual_q"))


def test_complete_program_detection():
    assert _complete_program("def rtde_control():\n  movel(p)\n") is None
    text, rest = _complete_program("def rtde_control():\n  if x:\n  end\nend\nsec s():\n")
    assert text.endswith("\nend") and rest == "sec s():\n"


def _exchange(sock, ptype: int, payload: bytes = b"") -> tuple[int, bytes]:
    sock.sendall(wire.pack(ptype, payload))
    return _read_packet(sock)


def _read_packet(sock) -> tuple[int, bytes]:
    head = b""
    while len(head) < 3:
        head += sock.recv(3 - len(head))
    size, ptype = struct.unpack(">HB", head)
    body = b""
    while len(body) < size - 3:
        body += sock.recv(size - 3 - len(body))
    return ptype, body


def test_rtde_session_at_the_byte_level(ur_emulator):
    emu = ur_emulator("--time-scale", "0")
    with socket.create_connection((emu.host, 30004), timeout=3.0) as s:
        assert _exchange(s, ord("V"), struct.pack(">H", 2)) == (ord("V"), b"\x01")
        ptype, body = _exchange(s, ord("v"))
        assert ptype == ord("v") and struct.unpack(">IIII", body)[0] == 5
        # an unknown variable is NOT_FOUND, and the recipe id 0 (invalid)
        ptype, body = _exchange(s, ord("O"), struct.pack(">d", 100.0) + b"timestamp,no_such_thing")
        assert body[0] == 0 and body[1:] == b"DOUBLE,NOT_FOUND"
        ptype, body = _exchange(s, ord("O"), struct.pack(">d", 100.0)
                                + b"timestamp,robot_mode,safety_status_bits,input_int_register_5")
        assert body[0] == 1 and body[1:] == b"DOUBLE,INT32,UINT32,INT32"
        # input recipes get ids 1, 2, ... in order
        assert _exchange(s, ord("I"), b"input_int_register_5")[1] == b"\x01INT32"
        assert _exchange(s, ord("I"), b"input_int_register_6,input_double_register_0")[1] == b"\x02INT32,DOUBLE"
        assert _exchange(s, ord("S")) == (ord("S"), b"\x01")
        s.sendall(wire.pack(ord("U"), b"\x01" + struct.pack(">i", 42)))
        out = wire.Recipe(1, ("timestamp", "robot_mode", "safety_status_bits", "input_int_register_5"),
                          ("DOUBLE", "INT32", "UINT32", "INT32"))
        stamps = []
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            ptype, body = _read_packet(s)
            assert ptype == ord("U") and body[0] == 1
            ts, mode, bits, reg = out.struct.unpack(body[1:])
            stamps.append(ts)
            if reg == 42 and len(stamps) > 50:
                break
        assert (mode, bits, reg) == (7, 1, 42)
        rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
        assert 60.0 < rate < 140.0
        assert _exchange_until(s, ord("P")) == b"\x01"


def _exchange_until(sock, ptype: int) -> bytes:
    sock.sendall(wire.pack(ptype))
    while True:
        t, body = _read_packet(sock)
        if t == ptype:
            return body


def test_rtde_input_package_for_an_unknown_recipe_drops_the_client(ur_emulator):
    emu = ur_emulator()
    with socket.create_connection((emu.host, 30004), timeout=3.0) as s:
        s.sendall(wire.pack(ord("U"), b"\x09" + b"\x00" * 4))
        assert s.recv(10) == b""           # closed by the emulator


def _line(f) -> str:
    return f.readline().decode().rstrip("\n")


def test_dashboard_lines_and_unlock_delay(ur_emulator):
    emu = ur_emulator("--unlock-delay", "0.3", "--power-off")
    with socket.create_connection((emu.host, 29999), timeout=3.0) as s, s.makefile("rb") as f:
        assert _line(f) == "Connected: Universal Robots Dashboard Server"

        def ask(cmd: str) -> str:
            s.sendall(cmd.encode() + b"\n")
            return _line(f)

        assert ask("robotmode") == "Robotmode: POWER_OFF"
        assert ask("power on") == "Powering on"
        assert ask("robotmode") == "Robotmode: IDLE"
        assert ask("brake release") == "Brake releasing"
        assert ask("robotmode") == "Robotmode: RUNNING"
        assert ask("is in remote control") == "true"
        assert ask("get serial number").isdigit()
        assert "5.15" in ask("PolyscopeVersion")
        assert ask("safetystatus") == "Safetystatus: NORMAL"
        assert ask("running") == "Program running: false"
        assert ask("play") == "Failed to execute: play"          # no program loaded
        assert ask("frobnicate") == "could not understand: 'frobnicate'"
        # load a program, then command PROTECTIVE_STOP (31) through input_int_register_0
        with socket.create_connection((emu.host, 30003), timeout=3.0) as sp:
            sp.sendall(b"def rtde_control():\n  sync()\nend\n")
            deadline = time.monotonic() + 3.0
            while ask("running") != "Program running: true":
                assert time.monotonic() < deadline
                time.sleep(0.01)
        with socket.create_connection((emu.host, 30004), timeout=3.0) as r:
            assert _exchange(r, ord("I"), b"input_int_register_0")[1] == b"\x01INT32"
            r.sendall(wire.pack(ord("U"), b"\x01" + struct.pack(">i", 31)))
            deadline = time.monotonic() + 3.0
            while ask("safetystatus") != "Safetystatus: PROTECTIVE_STOP":
                assert time.monotonic() < deadline
                time.sleep(0.01)
            r.sendall(wire.pack(ord("U"), b"\x01" + struct.pack(">i", 0)))
        assert ask("running") == "Program running: false"
        assert ask("unlock protective stop").startswith("Cannot unlock protective stop until 0.3s")
        time.sleep(0.35)
        assert ask("unlock protective stop") == "Protective stop releasing"
        assert ask("safetystatus") == "Safetystatus: NORMAL"
        assert ask("quit") == "Disconnected"


def test_driver_boundary_conversions_match_scipy():
    """mm + 4x4 <-> UR's metres + rotation vector, including the rotations near pi."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from drivers.ur_rtde_robot import matrix_from_pose_vector, pose_vector_from_matrix

    rng = np.random.default_rng(0)
    for angle in (0.0, 1e-7, 0.5, 3.0, np.pi - 1e-9, np.pi):
        axis = rng.standard_normal(3)
        w = axis / np.linalg.norm(axis) * angle
        p = [0.1, -0.2, 0.3, *w]
        t = matrix_from_pose_vector(p)
        np.testing.assert_allclose(t[:3, 3], [100.0, -200.0, 300.0], atol=1e-12)
        np.testing.assert_allclose(t[:3, :3], Rotation.from_rotvec(w).as_matrix(), atol=1e-14)
        back = pose_vector_from_matrix(t)
        np.testing.assert_allclose(back[:3], p[:3], atol=1e-15)
        np.testing.assert_allclose(Rotation.from_rotvec(back[3:]).as_matrix(), t[:3, :3], atol=1e-12)
