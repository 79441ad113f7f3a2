"""The soak over the emulators (``benchmarks/soak.py --emulators``): the station
(soaklib/station.py) on the REAL drivers of config/cells/hil.yaml -- ur_rtde against the
project's UR emulator (a subprocess, real-time motion, started at the cell's home pose as
``viper sim up`` starts it: sim.cell_runner.EmulatedCell), the EF-232 driver over the lens
emulator's pty, the PLC driver over Modbus TCP on loopback to this process's server (the
PLC program and its fault modes) -- killed and restarted at chosen moments
(soaklib/kill.py), with PLC-boundary faults in between. No device faults are injected here
(the emulators' own fault modes are tests/system's business); the camera is the cell's sim
camera (no camera wire protocol), the measurement the parts' true lengths plus noise.
"""
from __future__ import annotations

import socket
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from drivers.cell_config import parse_cell_config                   # noqa: E402
from sim.cell_runner import EmulatedCell                            # noqa: E402
from sim.ur_kinematics import matrix_from_pose_vector               # noqa: E402
from soaklib.kill import PLC_FAULTS, kill_soak                      # noqa: E402

ENTITIES = {"width": dict(nominal_mm=25.0, tolerance_mm=0.01, threshold=0.95),
            "height": dict(nominal_mm=12.0, tolerance_mm=0.02, threshold=0.9)}


def free_loopback_address() -> str:
    """A 127.x.y.z address on which the UR emulator's fixed ports are free."""
    for n in range(2, 250):
        host = f"127.0.77.{n}"
        try:
            for port in (30004, 30003, 29999, 29990):
                with socket.socket() as s:
                    s.bind((host, port))
        except OSError:
            continue
        return host
    raise RuntimeError("no free loopback address for the UR emulator")


def write_plan(path: Path, home_pose) -> None:
    """Two settings 40-60 mm from the cell's home pose (moves of ~0.4 s at 250 mm/s)."""
    home = matrix_from_pose_vector(home_pose)          # mm
    settings = []
    for k, name in enumerate(ENTITIES):
        pose = home.copy()
        pose[:3, 3] += [40.0 * k, -30.0, -40.0]
        settings.append(dict(index=k, base_T_tcp=pose.tolist(), focus_counts=600 + 100 * k,
                             aperture_step=16 + 8 * k,
                             entities={name: dict(mean_mm=0.0, sd_mm=0.001, p_planned=0.99)}))
    path.write_text(yaml.safe_dump(dict(recipe_digest="sha256:soak-emulators", entities=ENTITIES,
                                        settings=settings)))


def emulator_soak(n_parts: int, *, folder: Path, seed: int = 0, fault_rate: float = 0.15,
                  kill_rate: float = 0.1, max_s: float = 900.0) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    hil = ROOT / "config" / "cells" / "hil.yaml"
    raw = yaml.safe_load(hil.read_text())
    raw["robot"]["host"] = free_loopback_address()
    raw["camera"] = yaml.safe_load((ROOT / "config" / "cells" / "sim.yaml").read_text())["camera"]   # not GigE here
    raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
    raw["lens"]["port"] = "/dev/null"              # replaced by the emulator's pty below
    up = dict(raw, plc=dict(raw["plc"], backend="sim"))   # the PLC server is kill_soak's own
    cell = EmulatedCell(parse_cell_config(up, str(hil)))
    cell.start()
    try:
        assert cell.lens_emulator is not None and cell.lens_emulator.pty_path
        raw["lens"]["port"] = cell.lens_emulator.pty_path
        cell_file = folder / "soak-hil.yaml"
        cell_file.write_text(yaml.safe_dump(raw))
        plan_file = folder / "soak-hil-plan.yaml"
        write_plan(plan_file, raw["home_pose"])
        # the PLC faults that only cost a part (a restart_reuse_ids costs no more here)
        out = kill_soak(n_parts, folder=folder, seed=seed, fault_rate=fault_rate, kill_rate=kill_rate,
                        device_fault_rate=0.0, max_s=max_s, cell_file=cell_file, fakes=False,
                        plan_file=plan_file, ack_timeout_s=1.0, plc_faults=PLC_FAULTS, part_timeout_s=3.0)
        out["emulator_failures"] = [str(f) for f in cell.failures()]
        return out
    finally:
        cell.stop()
