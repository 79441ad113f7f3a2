"""Time to check one plan's motion (every setting's IK branches with all links, every move
along its real path, via-points where needed: planner/collision/) against its planning time.

    .venv/bin/python benchmarks/motion_check.py [--recipe config/recipes/stepped_block.yaml]
                                                [--cell config/cells/sim_motion.yaml] [--repeat 3]

Plans the recipe once (planner.coverage.plan_recipe, which includes the motion check), then
re-runs the motion check alone on the planned settings ``--repeat`` times (the best is
reported; the collision model is built once, as the planner does, and its build is timed
apart). Prints the planning time, the check's time and their ratio (target: under 10 %), each
as wall-clock and as this process's CPU time (on a shared machine the CPU ratio is the steadier
one), the samples per move and the load average, which these numbers depend on.

It also prints the arm-aware view choice's own share inside the timed planning run
(planner/collision/choice.py): the CPU spent in the candidate settings' arm check
(ArmScreen.refused_of) and in every motion check the choice ran (apply_motion, each order
and cover tried), with how many candidates were checked and refused.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipe", default=str(ROOT / "config/recipes/stepped_block.yaml"))
    ap.add_argument("--cell", default=str(ROOT / "config/cells/sim_motion.yaml"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--part-form", action="store_true", help="the form-aware cover (viper plan --part-form)")
    args = ap.parse_args()

    from controller.cli.plan import planning_cell
    from controller.recipe import load_recipe
    from planner.collision.plan_motion import model_for_cell, motion_record
    from planner.coverage import plan_recipe
    from planner.mesh import mesh_from_recipe

    recipe = load_recipe(args.recipe)
    cell, tables, calibration = planning_cell(args.cell)
    if cell.collision is None:
        print(f"{args.cell}: no collision: section; nothing to check", file=sys.stderr)
        return 2
    kw = dict(cell=cell, lens_tables=tables, camera_calibration=calibration, part_form=args.part_form)
    plan_recipe(recipe, **kw)   # warm (numba)
    spent = _timed_choice()
    t0, c0 = time.perf_counter(), time.process_time()
    plan = plan_recipe(recipe, **kw)
    planning, planning_cpu = time.perf_counter() - t0, time.process_time() - c0
    t0 = time.perf_counter()
    model = model_for_cell(cell, mesh_from_recipe(recipe).mesh)
    build = time.perf_counter() - t0
    assert model is not None
    poses = [s.base_T_tcp for s in plan.settings]
    best, best_cpu, rec = float("inf"), float("inf"), {}
    for _ in range(max(1, args.repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        rec, _ = motion_record(model, poses, cell.home_base_T_tcp, recipe.planner.seed)
        best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
    load = os.getloadavg()
    print(f"recipe {Path(args.recipe).name}, cell {Path(args.cell).name}{' --part-form' if args.part_form else ''}: "
          f"{len(poses)} settings")
    print(f"planning (plan_recipe, motion check included): {planning:.2f} s wall, {planning_cpu:.2f} s CPU")
    vc = (plan.motion or {}).get("view_choice") or {}
    arm = spent["screen"] + spent["motion"]
    print(f"arm-aware choice inside planning: {arm:.2f} s CPU = {100 * arm / planning_cpu:.1f} % of planning's CPU "
          f"(candidate settings' arm check {spent['screen']:.3f} s, {spent['motion_calls']} motion check(s) "
          f"{spent['motion']:.2f} s); candidates checked: {vc.get('candidates_checked', len(poses))}, refused: "
          f"{vc.get('settings_refused', 0)}, covers refused for "
          f"their moves: {len(vc.get('covers_refused', []))}")
    print(f"collision model build: {build * 1e3:.0f} ms")
    print(f"motion check alone (best of {args.repeat}): {best:.2f} s wall = {100 * best / planning:.1f} % of planning; "
          f"{best_cpu:.2f} s CPU = {100 * best_cpu / planning_cpu:.1f} % of planning's CPU (target < 10 %)")
    for mv in rec["moves"]:
        print(f"  move into setting {mv['to']} from {mv['from']}: {mv['strategy']}, {len(mv['via'])} via-points, "
              f"min clearance {mv['min_clearance_mm']:.1f} mm ({' / '.join(mv['nearest'])}), {mv['samples']} samples")
    from planner.collision.remeasure import remeasure_moves
    c0 = time.process_time()
    rm = remeasure_moves(model, poses, [s.joints_rad for s in plan.settings], [
        [v for v in next((mv["via"] for mv in rec["moves"] if mv["to"] == s.index), [])] for s in plan.settings])
    bad = [f"{m.src}->{m.to}" + (" (away and back)" if m.src == m.to else "") + f": {m.reason}" for m in rm if not m.ok]
    print(f"re-measure moves (planner/collision/remeasure.py, not part of planning): {len(rm)} checked in "
          f"{time.process_time() - c0:.2f} s CPU, {len(bad)} refused" + ("".join(f"\n  {b}" for b in bad)))
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    return 0


def _timed_choice() -> dict:
    """Wrap the choice's arm check and motion check with CPU timers (for the next planning run)."""
    import planner.collision.plan_motion as pm
    from planner.collision.choice import ArmScreen

    spent = {"screen": 0.0, "motion": 0.0, "motion_calls": 0}
    screen, motion = ArmScreen.refused_of, pm.apply_motion

    def timed_screen(self, rows):
        c0 = time.process_time()
        try:
            return screen(self, rows)
        finally:
            spent["screen"] += time.process_time() - c0

    def timed_motion(*a, **k):
        c0 = time.process_time()
        spent["motion_calls"] += 1
        try:
            return motion(*a, **k)
        finally:
            spent["motion"] += time.process_time() - c0

    ArmScreen.refused_of = timed_screen        # type: ignore[method-assign]
    pm.apply_motion = timed_motion
    return spent


if __name__ == "__main__":
    raise SystemExit(main())
