"""`viper sim up` / `viper sim check` end to end, as subprocesses (the UR client holds the GIL)."""
from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import time

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CMD = [sys.executable, "-m", "sim.cli"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cell_file(tmp_path):
    with open(os.path.join(ROOT, "config", "cells", "hil.yaml")) as fh:
        raw = yaml.safe_load(fh)
    raw["robot"]["host"] = f"127.77.{random.randint(1, 250)}.{random.randint(2, 250)}"
    with open(os.path.join(ROOT, "config", "cells", "sim.yaml")) as fh:   # the GigE camera: test_sim_cli_gige.py
        raw["camera"] = yaml.safe_load(fh)["camera"]
    raw["lens"]["port"] = f"socket://127.0.0.1:{free_port()}"
    raw["plc"]["port"] = free_port()
    p = tmp_path / "hil.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def run(args, timeout=60):
    return subprocess.run(CMD + args, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def start_up(cell_file, *extra):
    proc = subprocess.Popen(CMD + ["up", "--cell", str(cell_file), *extra], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out = []
    deadline = time.monotonic() + 40
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        out.append(line)
        if line.startswith("Ctrl-C stops"):
            return proc, "".join(out)
    proc.kill()
    proc.wait(10)
    raise AssertionError("sim up did not come up: " + "".join(out) + proc.stderr.read())


def stop(proc):
    proc.send_signal(signal.SIGINT)
    try:
        rest, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise
    return proc.returncode, rest, err


def test_up_check_and_ctrl_c(cell_file):
    proc, banner = start_up(cell_file)
    try:
        assert "robot   ur_rtde" in banner and "UP" in banner
        assert "robot motion check: none (" in banner and "has no collision: section" in banner   # issue 20
        for device in ("lens", "plc"):
            assert any(l.startswith(device) and " UP " in l for l in banner.splitlines())
        res = run(["check", "--cell", str(cell_file), "--initialize-lens"])
        assert res.returncode == 0, res.stdout + res.stderr
        rows = {l.split()[0]: l for l in res.stdout.splitlines()[3:]}
        assert set(rows) == {"robot", "lens", "camera", "plc"}
        assert all(" OK " in l for l in rows.values()), res.stdout
        assert "mode RUNNING" in rows["robot"] and "focus range 1520" in rows["lens"]
        assert "part_present=1" in rows["plc"] and "part_id=1001" in rows["plc"]
    finally:
        code, rest, err = stop(proc)
    assert code == 0, err
    assert "stopped." in rest and "Traceback" not in err


def test_check_with_nothing_running_fails_cleanly(cell_file):
    t0 = time.monotonic()
    res = run(["check", "--cell", str(cell_file)])
    assert res.returncode == 1
    assert "Traceback" not in res.stderr and res.stderr.startswith("viper: ")
    for device in ("robot", "lens", "plc"):
        assert any(l.startswith(device) and "FAIL" in l and "DeviceConnectionError" in l
                   for l in res.stdout.splitlines()), res.stdout
    assert time.monotonic() - t0 < 30


def test_bad_cell_is_a_clean_error(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nrobot: {backend: kuka}\n")
    for sub in ("up", "check"):
        res = run([sub, "--cell", str(p)])
        assert res.returncode == 2
        assert res.stderr.startswith("viper: ") and "Traceback" not in res.stderr
        assert "bad.yaml" in res.stderr


def test_port_in_use_is_a_clean_error(cell_file):
    with open(cell_file) as fh:
        raw = yaml.safe_load(fh)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        raw["plc"]["port"] = s.getsockname()[1]
        cell_file.write_text(yaml.safe_dump(raw))
        res = run(["up", "--cell", str(cell_file), "--no-robot", "--duration", "1"])
    assert res.returncode == 1, res.stdout + res.stderr
    assert res.stderr.startswith("viper: cannot start") and "Traceback" not in res.stderr


def _children(pid: int) -> list[int]:
    out = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/children") as fh:
            out += [int(c) for c in fh.read().split()]
    return out


def test_up_starts_the_arm_at_the_cells_home_pose(cell_file):
    """Before, the arm started at UR's default home, and a run's first move from there could
    abort: the emulator must start where the cell's plans start."""
    import rtde_receive

    from sim.ur_kinematics import matrix_from_pose_vector

    with open(cell_file) as fh:
        raw = yaml.safe_load(fh)
    proc, banner = start_up(cell_file)
    try:
        r = rtde_receive.RTDEReceiveInterface(raw["robot"]["host"], -1.0, ["timestamp", "actual_TCP_pose"])
        try:
            got = matrix_from_pose_vector(r.getActualTCPPose())
        finally:
            r.disconnect()
        home = raw["home_pose"]
        want = matrix_from_pose_vector([v / 1000.0 for v in home[:3]] + list(home[3:]))
        assert abs(got - want).max() < 1e-9, (got, want)
    finally:
        code, rest, err = stop(proc)
    assert code == 0, err


def test_up_reports_a_dead_ur_emulator_naming_the_device_with_its_log(cell_file):
    """Before, `sim up` went on saying nothing while its UR child was dead."""
    with open(cell_file) as fh:
        host = yaml.safe_load(fh)["robot"]["host"]
    proc, banner = start_up(cell_file)
    try:
        ur = [c for c in _children(proc.pid)
              if "sim.ur_emulator" in open(f"/proc/{c}/cmdline").read().replace("\0", " ")]
        assert len(ur) == 1, _children(proc.pid)
        os.kill(ur[0], signal.SIGKILL)
        rest, err = proc.communicate(timeout=30)
    except BaseException:
        proc.kill()
        proc.communicate()
        raise
    assert proc.returncode == 1, rest + err
    assert f"viper: emulator down: robot: UR emulator on {host} killed by signal 9" in err
    assert "of its log:" in err and f"| READY host={host}" in err      # the child's log tail
    assert "Traceback" not in err


def test_up_reports_a_ur_emulator_that_cannot_start_with_its_log(cell_file):
    with open(cell_file) as fh:
        raw = yaml.safe_load(fh)
    raw["robot"]["host"] = "192.0.2.1"               # TEST-NET-1: not an address of this machine
    cell_file.write_text(yaml.safe_dump(raw))
    res = run(["up", "--cell", str(cell_file), "--duration", "1"])
    assert res.returncode == 1, res.stdout + res.stderr
    assert "robot: UR emulator on 192.0.2.1 exited with code 3 before it was ready" in res.stderr
    assert "| ur_emulator: cannot bind 192.0.2.1" in res.stderr
    assert "Traceback" not in res.stderr


def test_a_dead_lens_emulator_is_reported_by_watch(cell_file):
    """In-process: the EF-232 serving thread dies; watch() returns at once, naming the lens."""
    import threading

    from drivers.cell_config import load_cell_config
    from sim.cell_runner import EmulatedCell

    cell = load_cell_config(str(cell_file))
    with EmulatedCell(cell, robot=False) as emu:
        assert emu.failures() == []
        stop_event = threading.Event()
        assert emu.watch(stop_event, duration=0.3) == []          # healthy: waits the duration

        def broken():
            raise RuntimeError("flush failed")

        emu.lens_emulator._flush_due = broken
        emu.lens_emulator.drop_client()                           # wakes its loop
        t0 = time.monotonic()
        failed = emu.watch(stop_event, duration=20.0)
        assert time.monotonic() - t0 < 15.0
        assert [f.device for f in failed] == ["lens"]
        assert "RuntimeError('flush failed')" in str(failed[0])
