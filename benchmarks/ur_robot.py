"""Benchmark of the UR link: URRtdeRobot (ur_rtde 1.6.5) against the emulator subprocess.

    .venv/bin/python benchmarks/ur_robot.py [--moves N] [--host 127.0.0.X]

Prints: emulator start-up, connect and close times (process isolation and inline),
round-trip latency of an instant move (command -> done -> fresh pose read back),
and the data rate the emulator sustains on a 500 Hz RTDE output recipe.
"""
from __future__ import annotations

import argparse
import socket
import struct
import time

import numpy as np

from drivers.ur_rtde_robot import URRtdeRobot
from sim import ur_rtde_wire as wire
from sim.ur_emulator_process import EmulatorProcess


def _read_packet(s: socket.socket) -> tuple[int, bytes]:
    head = b""
    while len(head) < 3:
        head += s.recv(3 - len(head))
    size, ptype = struct.unpack(">HB", head)
    body = b""
    while len(body) < size - 3:
        body += s.recv(size - 3 - len(body))
    return ptype, body


def stream_rate(host: str, seconds: float = 2.0) -> tuple[float, float]:
    """Packets per second and the largest gap (ms) of a 500 Hz 'timestamp,actual_TCP_pose' stream."""
    with socket.create_connection((host, 30004), timeout=3.0) as s:
        s.sendall(wire.pack(ord("O"), struct.pack(">d", 500.0) + b"timestamp,actual_TCP_pose"))
        _read_packet(s)
        s.sendall(wire.pack(ord("S")))
        _read_packet(s)
        arrivals = []
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            ptype, _ = _read_packet(s)
            if ptype == ord("U"):
                arrivals.append(time.monotonic())
    a = np.array(arrivals)
    return (len(a) - 1) / (a[-1] - a[0]), float(np.diff(a).max() * 1000.0)


def run(host: str, isolation: str, moves: int) -> None:
    robot = URRtdeRobot(host, isolation=isolation)
    t0 = time.perf_counter()
    robot.connect()
    t_connect = time.perf_counter() - t0
    home = robot.pose()
    lat = []
    for i in range(moves):
        target = home.copy()
        target[0, 3] += 10.0 * (i % 2)
        t0 = time.perf_counter()
        robot.move_to(target, 250.0, 1200.0)
        lat.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    robot.pose()
    t_pose = time.perf_counter() - t0
    t0 = time.perf_counter()
    robot.close()
    t_close = time.perf_counter() - t0
    lat_ms = np.array(lat) * 1000.0
    print(f"  isolation={isolation:7s} connect {t_connect * 1000:7.1f} ms | instant move round trip "
          f"median {np.median(lat_ms):5.1f} ms, p95 {np.percentile(lat_ms, 95):5.1f} ms, "
          f"max {lat_ms.max():5.1f} ms (n={moves}) | pose() {t_pose * 1000:5.2f} ms | "
          f"close {t_close * 1000:6.1f} ms")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--moves", type=int, default=50)
    p.add_argument("--host", default="127.0.0.77")
    args = p.parse_args()
    t0 = time.perf_counter()
    with EmulatorProcess(args.host, "--time-scale", "0") as emu:
        print(f"UR emulator on {emu.host}: ready after {(time.perf_counter() - t0) * 1000:.0f} ms")
        rate, gap = stream_rate(emu.host)
        print(f"  RTDE output stream requested at 500 Hz: {rate:.1f} packets/s, largest gap {gap:.1f} ms")
        for isolation in ("process", "inline"):
            run(emu.host, isolation, args.moves)


if __name__ == "__main__":
    main()
