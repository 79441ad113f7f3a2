"""Length errors of `viper run` on the simulated cell whose true hand-eye and fixture differ from
the config (issue 17's proof): the config exact (the truth written in), the config nominal (3 mm and
1.7 degrees off), and the nominal config after `viper calibrate hand-eye --write-cell`.

Each plans with its own config (a plan records the cell's tcp_T_cam) and runs the same parts
(same seed) and compares every measured length with the simulated truth (sim.sim_cell.PartSupply).
Printed per cell: measurements made / failed, RMS and largest length error, and the RMS ratio to the
exact cell's. Usage: python benchmarks/hand_eye_run_errors.py [parts=5] [hand-eye views=15] [tilt_deg=CLI default]
"""
from __future__ import annotations

import re
import sqlite3
import sys
import tempfile
from pathlib import Path

import numpy as np

from controller.cli.main import main
from controller.recipe import load_recipe
from controller.run_setup import part_spread
from planner.mesh import mesh_from_recipe
from sim.sim_cell import PartSupply

TRUE_TCP_T_CAM = [1.5, -2.0, 63.0, 0.02, -0.015, 0.03]
TRUE_BASE_T_PART = [-132.5, -488.2, 1.0, 0.01, 0.012, -0.02]
RECIPE = "config/recipes/stepped_block.yaml"


def cell(folder: Path, name: str, exact: bool) -> str:
    text = Path("config/cells/sim.yaml").read_text()
    text = text.replace("    seed: 7\n", f"    seed: 7\n    true_tcp_T_cam: {TRUE_TCP_T_CAM}\n"
                                          f"    true_base_T_part: {TRUE_BASE_T_PART}\n", 1)
    if exact:
        text = re.sub(r"^tcp_T_cam: \[[^\]]*\]", f"tcp_T_cam: {TRUE_TCP_T_CAM}", text, flags=re.M)
        text = re.sub(r"^base_T_part: \[[^\]]*\]", f"base_T_part: {TRUE_BASE_T_PART}", text, flags=re.M)
    path = folder / f"{name}.yaml"
    path.write_text(text)
    return str(path)


def errors(cell_file: str, folder: Path, parts: int) -> tuple[np.ndarray, int]:
    db = folder / (Path(cell_file).stem + ".db")
    main(["run", RECIPE, "--cell", cell_file, "--parts", str(parts), "--db", str(db),
          "--images", "none"])
    r = load_recipe(RECIPE)
    pm = mesh_from_recipe(r)
    supply = PartSupply(np.asarray(pm.mesh.vertices), np.asarray(pm.mesh.faces),
                        {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in r.entities},
                        seed=r.planner.seed, **part_spread(r, None))
    con = sqlite3.connect(db)
    rows = con.execute("SELECT p.part_id, m.entity, m.length_mm, m.ok FROM measurements m "
                       "JOIN parts p ON p.id = m.part_row").fetchall()
    err = [L - supply.true_lengths(int(pid))[e] for pid, e, L, ok in rows if ok and L is not None]
    return np.array(err), sum(1 for *_, ok in rows if not ok)


def main_(parts: int, views: int, tilt: str | None = None) -> None:
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        exact, nominal = cell(folder, "exact", True), cell(folder, "nominal", False)
        calibrated = cell(folder, "calibrated", False)
        code = main(["calibrate", "hand-eye", "--cell", calibrated, "--target", "config/targets/charuco_9x7_10mm.yaml",
                     "-o", str(folder / "he.yaml"), "--write-cell", "--views", str(views)]
                    + (["--tilt-deg", tilt] if tilt else []))
        assert code == 0
        results = {name: errors(f, folder, parts) for name, f in
                   (("exact", exact), ("nominal", nominal), ("calibrated", calibrated))}
    ref = np.sqrt(np.mean(results["exact"][0] ** 2))
    for name, (e, failed) in results.items():
        rms = np.sqrt(np.mean(e ** 2)) if len(e) else float("nan")
        big = np.abs(e).max() if len(e) else float("nan")
        print(f"{name:10s} {len(e):3d} measured, {failed:2d} failed; length error RMS {rms:.4f} mm, "
              f"largest {big:.4f} mm, RMS / exact {rms / ref:.2f}")


if __name__ == "__main__":
    main_(int(sys.argv[1]) if len(sys.argv) > 1 else 5, int(sys.argv[2]) if len(sys.argv) > 2 else 15,
          sys.argv[3] if len(sys.argv) > 3 else None)
