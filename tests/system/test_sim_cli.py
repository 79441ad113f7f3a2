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
