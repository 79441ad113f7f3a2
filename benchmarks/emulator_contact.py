"""The UR emulator's motion check: its time per commanded move (planner/collision/contact.py, as
the emulator loads it by entry point: sim/ur_emulator_check.py).

    .venv/bin/python benchmarks/emulator_contact.py [--cell config/cells/sim_motion.yaml]
        [--plan config/plans/sim_motion/stepped_block.yaml] [--mesh config/parts/stepped_block.stl]
        [--repeat 5]

Builds the check from the cell file as the emulator does (timed: the start-up cost), then walks
the plan's moves as the sequencer sends them (moveL: home -> setting 0 -> 1 -> ..., and the last
setting -> setting 0, the next part's first move) ``--repeat`` times, and a joint move (moveJ)
from home to each setting's joints; prints the median and the largest wall-clock and CPU time
per move, with the load average these depend on. In the emulator the check runs once per
commanded move, before the move starts (the arm waits for it).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cell", default=str(ROOT / "config/cells/sim_motion.yaml"))
    ap.add_argument("--plan", default=str(ROOT / "config/plans/sim_motion/stepped_block.yaml"))
    ap.add_argument("--mesh", default=str(ROOT / "config/parts/stepped_block.stl"))
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    import numpy as np
    import yaml

    from sim.ur_emulator_check import motion_check

    t0, c0 = time.perf_counter(), time.process_time()
    check, line = motion_check(a.cell, a.mesh, "UR5e")
    build = (time.perf_counter() - t0, time.process_time() - c0)
    plan = yaml.safe_load(Path(a.plan).read_text())
    home_q = np.asarray(plan["model"]["motion"]["home_joints_rad"], float)
    poses = [np.asarray(s["base_T_tcp"], float) for s in plan["settings"]]
    joints = [np.asarray(s["joints_rad"], float) for s in plan["model"]["settings"]]
    moves = [(home_q, check.forward_mm(home_q), poses[0])]
    moves += [(joints[i], poses[i], poses[i + 1]) for i in range(len(poses) - 1)]
    moves += [(joints[-1], poses[-1], poses[0])]
    times: dict[str, list[tuple[float, float]]] = {"movel": [], "movej": []}
    for _ in range(a.repeat):
        for qa, Ta, Tb in moves:
            t, c = time.perf_counter(), time.process_time()
            assert check.movel(qa, Ta, Tb).clear
            times["movel"].append((time.perf_counter() - t, time.process_time() - c))
        for q in joints:
            t, c = time.perf_counter(), time.process_time()
            assert check.movej(home_q, q).clear
            times["movej"].append((time.perf_counter() - t, time.process_time() - c))
    print(line)
    print(f"check built in {build[0]:.2f} s wall, {build[1]:.2f} s CPU (once, before the emulator is ready)")
    for kind, tt in times.items():
        wall, cpu = [1000 * w for w, _ in tt], [1000 * c for _, c in tt]
        print(f"{kind}: {len(tt)} moves, per move median {statistics.median(wall):.1f} ms wall / "
              f"{statistics.median(cpu):.1f} ms CPU, largest {max(wall):.1f} ms wall / {max(cpu):.1f} ms CPU")
    print("load average: " + " ".join(f"{v:.2f}" for v in os.getloadavg()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
