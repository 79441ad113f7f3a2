"""HIL over GigE Vision against the in-process camera: the stepped block, N parts, same seed.

    nice -n 10 .venv/bin/python benchmarks/hil_gige_truth.py [--parts N] [--robot-error]

Starts the emulators of config/cells/hil.yaml (sim/cell_runner.py:EmulatedCell: UR, EF-232,
Modbus PLC, the GigE Vision camera that renders the scene the run hands it), runs
``viper run config/recipes/stepped_block.yaml --plan config/plans/stepped_block.yaml`` on it
(robot, lens, PLC and camera over their protocols), then the PLC emulator again from its first
part and the same run with the in-process rendering camera (camera.backend sim), and prints each
run's verdicts against the truth (right, false accepts, false rejects), how many of the N parts
got the same verdict, the largest difference of a measured length, and the seconds a part.
The arm moves without time scaling's real-time wait (--time-scale 0); ``--robot-error`` keeps
hil.yaml's positioning error (then the two runs' poses differ: the UR emulator's draws go on).
"""
from __future__ import annotations

import argparse
import os
import random
import re
import socket
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivers.cell_config import parse_cell_config   # noqa: E402
from sim.cell_runner import EmulatedCell             # noqa: E402

TRUTH = re.compile(r"against the simulated truth: (\d+)/(\d+) verdicts right, (\d+) false accept\(s\), "
                   r"(\d+) false reject\(s\)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cells(folder: Path, n: int, robot_error: bool) -> tuple[Path, Path]:
    raw = yaml.safe_load((ROOT / "config" / "cells" / "hil.yaml").read_text())
    raw["robot"]["host"] = f"127.79.{random.randint(1, 250)}.{random.randint(2, 250)}"
    if not robot_error:
        raw["robot_error"] = {"translation_sd_mm": 0.0, "rotation_sd_rad": 0.0, "seed": 0}
    raw["lens"]["port"] = f"socket://127.0.0.1:{free_port()}"
    raw["plc"]["port"] = free_port()
    raw["plc"]["sim"]["feeder"].update(parts=n, interval_s=0.0)
    raw["camera"]["genicam"]["device"] = f"VB{os.getpid()}"
    raw["camera"]["sim"]["scene_port"] = free_port()
    sim_cam = yaml.safe_load((ROOT / "config" / "cells" / "sim.yaml").read_text())["camera"]
    local = dict(raw, camera=dict(sim_cam, exposure_us=raw["camera"]["exposure_us"]))
    (folder / "gige.yaml").write_text(yaml.safe_dump(raw))
    (folder / "local.yaml").write_text(yaml.safe_dump(local))
    return folder / "gige.yaml", folder / "local.yaml"


def run(cell: Path, db: Path, n: int) -> dict:
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "controller.cli.main", "run", "config/recipes/stepped_block.yaml",
                          "--cell", str(cell), "--plan", "config/plans/stepped_block.yaml", "--parts", str(n),
                          "--db", str(db), "--seed", "0", "--images", "none"],
                         cwd=ROOT, capture_output=True, text=True, timeout=3600)
    m = TRUTH.search(out.stdout)
    if not m:
        raise SystemExit(f"run on {cell.name} failed:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    con = sqlite3.connect(db)
    verdicts = dict(con.execute("SELECT part_id, verdict FROM parts ORDER BY id").fetchall())
    lengths = con.execute("SELECT p.part_id, m.entity, m.setting_index, m.attempt, m.length_mm FROM measurements m "
                          "JOIN parts p ON p.id = m.part_row ORDER BY p.id, m.id").fetchall()
    con.close()
    right, total, fa, fr = (int(v) for v in m.groups())
    return dict(right=right, total=total, fa=fa, fr=fr, verdicts=verdicts, lengths=lengths,
                s_per_part=(time.monotonic() - t0) / max(total, 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", type=int, default=5)
    ap.add_argument("--robot-error", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        gige, local = cells(folder, args.parts, args.robot_error)
        with EmulatedCell(parse_cell_config(yaml.safe_load(gige.read_text()), str(gige)),
                          ur_args=("--time-scale", "0", "--unlock-delay", "0")) as cell:
            a = run(gige, folder / "gige.db", args.parts)
            emu = cell.camera_emulator
            frames = emu.frames_sent if emu is not None else 0
            cell.refeed()
            b = run(local, folder / "local.db", args.parts)
    same = sum(a["verdicts"].get(p) == v for p, v in b["verdicts"].items())
    both = {(p, e, s, k): x for p, e, s, k, x in a["lengths"]}
    diffs = [abs(both[(p, e, s, k)] - x) for p, e, s, k, x in b["lengths"]
             if x is not None and both.get((p, e, s, k)) is not None]
    print(f"stepped block, {args.parts} parts, seed 0, robot error {'on' if args.robot_error else 'off'}; "
          f"load {os.getloadavg()[0]:.1f}")
    for name, r in (("HIL, camera over GigE Vision", a), ("HIL, in-process camera", b)):
        print(f"  {name:30s} {r['right']}/{r['total']} right, {r['fa']} false accept(s), {r['fr']} false reject(s), "
              f"{r['s_per_part']:.0f} s a part")
    print(f"  same verdict: {same}/{len(b['verdicts'])} parts; {frames} frames over GigE; largest |length "
          f"difference| {max(diffs) if diffs else float('nan'):.3g} mm over {len(diffs)} measured lengths")


if __name__ == "__main__":
    main()
