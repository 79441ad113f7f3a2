"""`viper run` of the stepped block on config/cells/hil.yaml: robot, lens, PLC and camera all over
their real protocols (ur_rtde, EF-232 over TCP, Modbus, GigE Vision through Aravis) against the
emulators of `viper sim up` (sim/cell_runner.py:EmulatedCell), the GigE emulator rendering the
part from the scene the run hands it (sim/gige_scene.py). The same run with the in-process
rendering camera (camera.backend sim) on the same emulators and seed is the reference: the
frames over GigE Vision are its frames, so every measured length and verdict is the same, and
both are judged against the same truth."""
from __future__ import annotations

import os
import random
import re
import socket
import sqlite3
import subprocess
import sys

import pytest
import yaml

pytest.importorskip("gi")

from drivers.cell_config import parse_cell_config   # noqa: E402
from sim.cell_runner import EmulatedCell             # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HIL = os.path.join(ROOT, "config", "cells", "hil.yaml")
SIM = os.path.join(ROOT, "config", "cells", "sim.yaml")
VIPER = [sys.executable, "-m", "controller.cli.main"]
TRUTH = re.compile(r"against the simulated truth: (\d+)/(\d+) verdicts right, (\d+) false accept\(s\), "
                   r"(\d+) false reject\(s\)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def hil_cells(tmp_path, n_parts: int):
    """hil.yaml on free addresses (the arm without positioning error, so both runs see the same
    poses), and the same cell with the in-process rendering camera."""
    with open(HIL) as fh:
        raw = yaml.safe_load(fh)
    raw["robot"]["host"] = f"127.78.{random.randint(1, 250)}.{random.randint(2, 250)}"
    raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
    raw["lens"]["port"] = f"socket://127.0.0.1:{free_port()}"
    raw["plc"]["port"] = free_port()
    # the PLC's heartbeat watchdog a bound for a hang (hil.yaml: 2 s): in the reference run the
    # station renders 5 MP frames in its own process, and under load (a fresh-clone suite at load 7)
    # its heartbeat froze past 2 s, so the PLC withdrew the part it had measured pass (REJECT_WITHDRAWN)
    raw["plc"]["sim"]["feeder"].update(parts=n_parts, interval_s=0.0, heartbeat_timeout_s=60.0)
    raw["camera"]["genicam"]["device"] = f"VT{os.getpid()}-{random.randint(0, 999)}"   # 16 bytes at most
    raw["camera"]["sim"]["scene_port"] = free_port()
    with open(SIM) as fh:
        local = dict(raw, camera=dict(yaml.safe_load(fh)["camera"], exposure_us=raw["camera"]["exposure_us"]))
    gige, inproc = tmp_path / "hil.yaml", tmp_path / "hil_local.yaml"
    gige.write_text(yaml.safe_dump(raw))
    inproc.write_text(yaml.safe_dump(local))
    return gige, inproc


def viper_run(cell, db, n_parts: int, timeout: float):
    out = subprocess.run(VIPER + ["run", "config/recipes/stepped_block.yaml", "--cell", str(cell), "--plan",
                                  "config/plans/stepped_block.yaml", "--parts", str(n_parts), "--db", str(db),
                                  "--seed", "0", "--images", "none"],
                         cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    m = TRUTH.search(out.stdout)
    assert m, out.stdout[-3000:] + out.stderr[-3000:]
    con = sqlite3.connect(db)
    try:
        parts = con.execute("SELECT part_id, verdict, result_name FROM parts ORDER BY id").fetchall()
        lengths = con.execute("SELECT p.part_id, m.entity, m.setting_index, m.attempt, m.length_mm "
                              "FROM measurements m JOIN parts p ON p.id = m.part_row "
                              "ORDER BY p.id, m.id").fetchall()
    finally:
        con.close()
    return tuple(int(v) for v in m.groups()), parts, lengths, out.stdout


@pytest.mark.timeout(420)      # a bound, not a measurement: two runs rendering 5 MP frames on a shared machine
def test_hil_run_over_gige_is_the_in_process_run(tmp_path):
    n = 1
    gige, inproc = hil_cells(tmp_path, n)
    with EmulatedCell(parse_cell_config(yaml.safe_load(gige.read_text()), str(gige)),
                      ur_args=("--time-scale", "0", "--unlock-delay", "0")) as cell:
        wire = viper_run(gige, tmp_path / "gige.db", n, timeout=600)
        emu = cell.camera_emulator
        assert emu is not None and cell.scene_server is not None and cell.scene_server.scenes == 1
        frames_over_gige = emu.frames_sent
        assert not emu.render_errors
        cell.refeed()
        local = viper_run(inproc, tmp_path / "local.db", n, timeout=600)
        assert emu.frames_sent == frames_over_gige             # the reference's frames are rendered in-process
    (right, total, fa, fr), parts, lengths, text = wire
    assert total == n and [p[0] for p in parts] == ["1001"], text
    assert all(p[2] is None or not p[2].startswith("FAULT") for p in parts), text   # measured, not a camera fault
    assert frames_over_gige == len({(s, a) for _, _, s, a, _ in lengths}) >= 3     # one frame per look
    assert wire[0] == local[0]                                  # right / false accepts / false rejects
    assert parts == local[1]
    assert [row[:4] for row in lengths] == [row[:4] for row in local[2]]
    for (_, name, _, _, a), (_, _, _, _, b) in zip(lengths, local[2]):
        assert (a is None) == (b is None) and (a is None or abs(a - b) < 1e-9), (name, a, b)
