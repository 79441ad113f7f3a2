"""What the renderer's defocus change (issue 13, sim/render_defocus.py) does to the lengths
measured on the committed plans' settings.

    python benchmarks/defocus_compare.py [--renders 3] [--before COMMIT] [PLAN:CELL ...]

Renders every setting of each plan at its planned pose and at ``renders - 1`` poses displaced
by the cell's robot error (seeded, as benchmarks/localisation_floor.py does), once with the
current defocus and once with the defocus of ``--before`` (default 47948bd, the last commit
before the change; its sim/render_defocus.py read from git), with the same noise draws, and
measures both with the engine's measure (the nominal pinhole: the frames are rendered without
the cell's simulated lens error). Prints per plan and entity the largest change of the
measured length (px and mm) and of its error against the renderer's truth (px), and the
failures either way.
"""
from __future__ import annotations

import argparse
import importlib.util
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PLANS = ["config/plans/stepped_block.yaml:config/cells/sim.yaml",
         "config/plans/sim_motion/stepped_block.yaml:config/cells/sim_motion.yaml",
         "config/plans/sim_motion/pocket_block.yaml:config/cells/sim_motion.yaml",
         "config/plans/sim_fiducial/stepped_block.yaml:config/cells/sim_fiducial.yaml",
         "config/plans/sim_fiducial/pocket_block.sim_fiducial_pocket.yaml:config/cells/sim_fiducial.yaml"]


def _before_module(commit: str):
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:sim/render_defocus.py"], check=True,
                         capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "render_defocus_before.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("render_defocus_before", path)
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


def compare(plan_path: str, cell_path: str, renders: int, before) -> dict:
    import sim.render as R
    from controller.measure.engine import make_measure
    from controller.plan_model import Plan
    from controller.recipe import load_recipe
    from controller.run_setup import cell_fiducials
    from drivers.cell_config import load_cell_config
    from drivers.protocols import Frame
    from planner.geometry import invert, matrix_from_pose6
    from planner.mesh import mesh_from_recipe
    from sim.render import Scene

    plan = Plan.load(ROOT / plan_path)
    cell = load_cell_config(ROOT / cell_path)
    recipe = load_recipe(ROOT / "config" / "recipes" / f"{Path(plan_path).name.split('.')[0]}.yaml")
    pm = mesh_from_recipe(recipe)
    cam, lens = recipe.camera, cell.lens.calibration
    X = matrix_from_pose6(np.asarray(cell.tcp_T_cam, float))
    Y = matrix_from_pose6(np.asarray(cell.base_T_part, float))
    fid = cell_fiducials(cell)
    measure = make_measure({e.name: (e.a, e.b) for e in recipe.entities}, cam, X, Y,
                           focus_distance_mm=lambda s: lens.distance_from_counts(s.focus_counts), part=pm,
                           fiducials=fid)        # the frames are rendered without the lens error
    scene = Scene(pm.mesh.vertices, pm.mesh.faces, entities={e.name: (e.a, e.b) for e in recipe.entities})
    err = cell.robot_error or {}
    st = math.hypot(err.get("translation_sd_mm", 0.0), err.get("systematic_translation_sd_mm", 0.0))
    sr = math.hypot(err.get("rotation_sd_rad", 0.0), err.get("systematic_rotation_sd_rad", 0.0))
    now = (R.defocus_sparse, R.defocus_sparse_fine)
    out: dict = {}
    for s in plan.settings:
        T = invert(np.asarray(s.base_T_tcp, float) @ X) @ Y
        D = float(lens.distance_from_counts(s.focus_counts))
        N = float(lens.f_number_from_step(s.aperture_step))
        exposure_us = float(cell.camera.exposure_us) * (float(s.exposure[0]) if s.exposure is not None else 1.0)
        for k in range(renders):
            g = np.random.default_rng([7, s.index, k])
            dT = np.eye(4) if k == 0 else matrix_from_pose6(np.r_[g.normal(0, st, 3), g.normal(0, sr, 3)])
            got = {}
            for tag, fns in (("before", (lambda *a: before.defocus_sparse(*a[:5]),       # no occlusion input
                                         lambda *a: before.defocus_sparse_fine(*a[:8]))), ("after", now)):
                R.defocus_sparse, R.defocus_sparse_fine = fns
                try:
                    res = R.render(scene, cam, dT @ T, focus_distance_mm=D, f_number=N, exposure_us=exposure_us,
                                   rng=np.random.default_rng([11, s.index, k]), fiducials=fid)
                finally:
                    R.defocus_sparse, R.defocus_sparse_fine = now
                frame = Frame(image=res.image, timestamp=0.0, exposure_us=exposure_us, gain_db=0.0, frame_id=k)
                got[tag] = (measure(frame, s), res.truth["entities"])
            for n in s.entities:
                rec = out.setdefault(n, dict(setting=s.index, n=0, d_px=[], d_mm=[], err_before=[], err_after=[],
                                             fails=[]))
                (mb, tb), (ma, ta) = (got["before"][0][n], got["before"][1][n]), (got["after"][0][n], got["after"][1][n])
                rec["n"] += 1
                if not (mb.ok and ma.ok):
                    rec["fails"].append(("before" if not mb.ok else "after", (mb.reason or ma.reason or "")[:70]))
                    continue
                rec["d_px"].append(ma.length_px - mb.length_px)
                rec["d_mm"].append(ma.length_mm - mb.length_mm)
                rec["err_before"].append(mb.length_px - tb["length_px"])
                rec["err_after"].append(ma.length_px - ta["length_px"])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("plans", nargs="*", default=PLANS, help="PLAN:CELL pairs (default: the committed plans)")
    ap.add_argument("--renders", type=int, default=3)
    ap.add_argument("--before", default="47948bd")
    args = ap.parse_args(argv)
    before = _before_module(args.before)
    for pc in args.plans:
        plan, cell = pc.split(":")
        res = compare(plan, cell, args.renders, before)
        print(plan)
        for n, r in res.items():
            if r["d_px"]:
                d_px, d_mm = np.abs(r["d_px"]), np.abs(r["d_mm"])
                eb, ea = np.abs(r["err_before"]), np.abs(r["err_after"])
                print(f"  {n:14s} @{r['setting']} n {r['n']}: |change| max {d_px.max():.4f} px {d_mm.max():.4f} mm; "
                      f"|error| max before {eb.max():.4f} after {ea.max():.4f} px; failed {r['fails']}")
            else:
                print(f"  {n:14s} @{r['setting']} n {r['n']}: failed {r['fails']}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
