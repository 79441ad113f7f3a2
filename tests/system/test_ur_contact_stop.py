"""Issue 20 item 4 end to end: the UR emulator that `viper sim up` starts (sim/cell_runner.py
EmulatedCell) for a cell with a collision: section checks every commanded move against the
cell's collision model (planner/collision/contact.py, loaded by entry point) and raises a
protective stop on contact. `viper run` drives it over ur_rtde, the lens over EF-232 and the
PLC over Modbus; the camera is the in-process renderer at the emulator's true pose.

One emulator, two runs: the committed collision-free plan (config/plans/sim_motion/), passed
by `viper run`'s gate, runs a part through the real drivers without a stop (the part cycle in
process, a stand-in measurement: no rendering); then a hand-made plan (that plan with its motion record removed and setting
1's flange pose forged: straight down into the block's top), run on the same cell's
file without its collision: section (so `viper run` does not ask for a checked plan), drives
the camera into the part: the emulator stops it at the contact in a protective stop, the part
is rejected FAULT_PROTECTIVE_STOP, recorded once, the PLC told, the machine Aborted."""
from __future__ import annotations

import json
import os
import socket
import sqlite3
import subprocess
import sys

import pytest
import yaml

from controller.measure.records import EntityMeasurement
from controller.plan_model import Plan
from controller.recipe import load_recipe
from controller.run_setup import check_plan_motion
from controller.sequencer.cycle import CycleConfig, run_parts
from drivers.cell_config import load_cell_config
from drivers.factory import build_cell
from sim.cell_runner import EmulatedCell
from sim.ur_emulator_process import control_request
from forged_plans import TOP, forged_plan
from ur_fixtures import free_loopback_address

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CELLS = os.path.join(ROOT, "config", "cells")
PLAN = os.path.join(ROOT, "config", "plans", "sim_motion", "stepped_block.yaml")
MESH = os.path.join(ROOT, "config", "parts", "stepped_block.stl")
RECIPE = os.path.join(ROOT, "config", "recipes", "stepped_block.yaml")
VIPER = [sys.executable, "-m", "controller.cli.main"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def emulated_cells(tmp_path):
    """hil.yaml's devices on free addresses with sim_motion.yaml's geometry, collision section
    and in-process camera; and the same cell without the collision section."""
    with open(os.path.join(CELLS, "hil.yaml")) as fh:
        raw = yaml.safe_load(fh)
    with open(os.path.join(CELLS, "sim_motion.yaml")) as fh:
        motion = yaml.safe_load(fh)
    for key in ("home_pose", "tcp_T_cam", "base_T_part", "camera_body", "collision", "camera"):
        raw[key] = motion[key]
    raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
    raw["robot"]["host"] = free_loopback_address()
    raw["robot"]["move_timeout_s"] = 120.0      # a bound: the emulator checks each move against the collision
                                                # model, which took over 30 s in a loaded suite (2026-12-25)
    raw["lens"]["port"] = f"socket://127.0.0.1:{free_port()}"
    raw["plc"]["port"] = free_port()
    raw["plc"]["sim"]["feeder"].update(parts=1, interval_s=0.0)
    checked, unchecked = tmp_path / "cell.yaml", tmp_path / "cell_no_collision.yaml"
    checked.write_text(yaml.safe_dump(raw))
    unchecked.write_text(yaml.safe_dump({k: v for k, v in raw.items() if k != "collision"}))
    return checked, unchecked




def run_checked_plan(cfg):
    """The committed plan through viper run's gate and the part cycle over the real drivers,
    each entity measured at its nominal."""
    plan = Plan.load(PLAN)
    check_plan_motion(plan, load_recipe(RECIPE), cfg, PLAN)             # checked against this cell: passes
    cell = build_cell(cfg)
    try:
        return run_parts(cell, plan, None, None, lambda frame, setting: {
            n: EntityMeasurement(True, 0.0, plan.entities[n].nominal_mm) for n in setting.entities}, 1,
            config=CycleConfig.from_cell_config(cfg, part_timeout_s=20, ack_timeout_s=5))
    finally:
        cell.close()


def viper_run(cell, plan, db, timeout=240):
    return subprocess.run(VIPER + ["run", RECIPE, "--cell", str(cell), "--plan",
                                   str(plan), "--parts", "1", "--db", str(db), "--seed", "0", "--images", "none"],
                          cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def dashboard(host: str, *commands: str) -> list[str]:
    with socket.create_connection((host, 29999), timeout=5) as s, s.makefile("rw") as f:
        f.readline()                                    # the welcome line
        out = []
        for c in commands:
            f.write(c + "\n")
            f.flush()
            out.append(f.readline().strip())
        return out


def parts(db):
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT part_id, verdict, result_name FROM parts ORDER BY id").fetchall()
    finally:
        con.close()


@pytest.mark.timeout(300)      # a bound, not a measurement: a viper run rendering a 5 MP frame on a shared machine
def test_the_emulator_stops_an_unchecked_colliding_plan_and_runs_the_checked_one(tmp_path):
    cell_file, no_collision = emulated_cells(tmp_path)
    with open(PLAN) as fh:
        home = yaml.safe_load(fh)["model"]["motion"]["home_joints_rad"]
    cfg = load_cell_config(str(cell_file))
    host = cfg.robot.host
    assert host is not None
    emu = EmulatedCell(cfg, part_mesh=MESH, ur_args=("--time-scale", "0", "--unlock-delay", "0",
                                                      "--home-joints=" + ",".join(map(str, home))))
    with emu:
        (line,) = [ln for ln in emu.ur_output if "motion check:" in ln]
        with open(PLAN) as fh:
            assert yaml.safe_load(fh)["model"]["motion"]["model_digest"] in line   # the plan's model

        ok = run_checked_plan(cfg)
        assert ok.ended_by == "done" and [o.verdict for o in ok.outcomes] == ["pass"], ok.reason
        assert not [ln for ln in emu.ur_output if "protective stop" in ln]
        status = json.loads(control_request(host, 29990, "status"))
        assert status["safety_status_bits"] == 1 and len(status["check_ms"]) >= 3

        emu.refeed()                                    # the PLC again from part 1001 (its watchdog saw run 1 end)
        bad = viper_run(no_collision, forged_plan(tmp_path, cfg.base_T_part, keep_motion=False), tmp_path / "bad.db")
        assert bad.returncode == 1, bad.stdout[-3000:] + bad.stderr[-3000:]
        assert parts(tmp_path / "bad.db") == [("1001", "reject", "FAULT_PROTECTIVE_STOP")]   # recorded once
        assert "FAULT_PROTECTIVE_STOP" in bad.stdout and "latched" in bad.stderr, bad.stdout + bad.stderr
        hits = [ln for ln in emu.ur_output if "motion check: movel contact" in ln]
        assert len(hits) == 1 and "camera / part" in hits[0], emu.ur_output[-10:]
        status = json.loads(control_request(host, 29990, "status"))
        assert status["safety_status_bits"] == (1 << 2) | (1 << 10) and not status["moving"]
        # stopped where the camera's front (tool z 60 mm, pointing down) meets the top face
        top_z = cfg.base_T_part[2] + TOP[2]
        assert abs(1000 * status["true_pose"][2] - (top_z + 60.0)) < 3.0, status["true_pose"]
        seen = {r.part_id: r for r in emu.plc_server.feeder.results}
        assert seen[1001].verdict == "fail"
        assert dashboard(host, "safetystatus", "unlock protective stop", "safetystatus") == [
            "Safetystatus: PROTECTIVE_STOP", "Protective stop releasing", "Safetystatus: NORMAL"]
