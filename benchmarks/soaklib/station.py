"""The station process of the kill/restart soak (benchmarks/soaklib/kill.py starts it, SIGKILLs
it at chosen moments and starts it again on the same results store and the same PLC).

    python benchmarks/soaklib/station.py --cell CELL --db DB --plan PLAN [--fakes] [--seed N]
           [--device-fault-rate R] [--move-s S] [--policy reinspect] [--idle-runs 2]

As ``viper run`` does: the results store owned through its lease (a stale lease of a killed
station is taken over, controller/lease.py), the heartbeat (``Heartbeat.for_cell``), the
production sequencer (``run_parts``: in-progress rows of a dead process rejected
ABORTED_RESTART, the newest unacknowledged verdict told from the store, report_pending).
Faults are recovered as an operator would (an Aborted cell Cleared, a Held one Unheld by
the next run); the process ends by itself after ``--idle-runs`` runs in a row starved.

The PLC is always the cell's real driver (Modbus TCP to the parent's server). With
``--fakes`` robot, lens and camera are the fakes of tests/unit/test_cycle_fakes.py (device
faults injected through their hooks, ``--device-fault-rate`` per part); without, every
device is the cell file's real driver (over the emulators). The measurement is a stand-in:
the part's true lengths (drawn per part id and seed) plus the setting's planned error.

Every event is one JSON line on stdout (start, move, fault, part, run, exit).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "unit"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from controller.measure.records import EntityMeasurement          # noqa: E402
from controller.plan_model import Plan                             # noqa: E402
from controller.sequencer.cycle import CycleConfig, run_parts      # noqa: E402
from controller.sequencer.engine import RunEngine                  # noqa: E402
from controller.sequencer.heartbeat import Heartbeat               # noqa: E402
from controller.sequencer.messages import StepFault                # noqa: E402
from controller.sequencer.packml import Command, State             # noqa: E402
from controller.store import ResultsStore                          # noqa: E402
from drivers.cell_config import load_cell_config                   # noqa: E402
from drivers.factory import Cell, build_cell, build_plc            # noqa: E402
from soaklib.checks import CALLS_PER_PART, DEVICE_FAULTS, true_lengths   # noqa: E402

DEVICE_KINDS = {k: (d, f) for k, (d, f, _) in DEVICE_FAULTS.items()}


def emit(**kw) -> None:
    print(json.dumps(kw), flush=True)


class PlcWatch:
    """The real PLC driver; remembers the part id of the last consistent read and the
    inspection id last posted (for the events and the stand-in measurement)."""

    def __init__(self, plc):
        self._p = plc
        self.part_id = 0
        self.inspection_id = 0

    def __getattr__(self, name):
        return getattr(self._p, name)

    def read_many(self, signals):
        snap = self._p.read_many(signals)
        if "part_id" in snap:
            self.part_id = int(snap["part_id"])
        return snap

    def write(self, signal, value):
        self._p.write(signal, value)
        if signal == "inspection_id" and value:
            self.inspection_id = int(value)


class RobotWatch:
    """The robot (fake or real driver); a ``move`` event before every move."""

    def __init__(self, robot, plc: PlcWatch):
        self._r, self._plc = robot, plc

    def __getattr__(self, name):
        return getattr(self._r, name)

    def move_to(self, target, speed, acceleration, timeout=None):
        emit(ev="move", part=self._plc.part_id, iid=self._plc.inspection_id)
        return self._r.move_to(target, speed, acceleration, timeout)


def build(args, cfg):
    plc = PlcWatch(build_plc(cfg))
    if args.fakes:
        from test_cycle_fakes import FakeCamera, FakeLens, FakeRobot
        robot, lens, camera = FakeRobot(), FakeLens(), FakeCamera(np.random.default_rng(args.seed))
        robot.move_s = args.move_s
        for dev in (robot, lens, camera):
            dev.on_fault = lambda d, f: emit(ev="fault", kind=next(k for k, v in DEVICE_KINDS.items()
                                                                   if v == (d, f)),
                                             part=plc.part_id, iid=plc.inspection_id)
        cell = Cell(cfg, robot=robot, lens=lens, camera=camera, plc=plc)
        fakes = {"robot": robot, "lens": lens, "camera": camera}
    else:
        real = build_cell(cfg)
        cell = Cell(cfg, robot=real.robot, lens=real.lens, camera=real.camera, plc=plc)
        fakes = {}
    cell.robot = RobotWatch(cell.robot, plc)
    return cell, plc, fakes


def operate(eng: RunEngine, run, idle_runs: int) -> None:
    """Runs (``run()`` -> RunSummary) until ``idle_runs`` in a row starved with no part; after
    each, as an operator: an Aborted cell is Cleared (again if a device still refuses), a
    Held one is Unheld by the next run."""
    idle = 0
    while idle < idle_runs:
        try:
            s = run()
        except StepFault as e:              # Reset/Unhold failed (a device still down): Aborted
            emit(ev="run", ended_by="start_fault", state=eng.state.value, reason=str(e), recovered=[])
            idle = 0
        else:
            emit(ev="run", ended_by=s.ended_by, state=s.state.value, reason=s.reason,
                 recovered=[r["id"] for r in s.recovered], faulted=[o.row for o in s.outcomes if o.fault is not None])
            idle = idle + 1 if s.ended_by == "starved" and not s.outcomes else 0
        for _ in range(5):
            if eng.state is not State.ABORTED:
                break
            try:
                eng.command(Command.CLEAR)
            except StepFault:
                time.sleep(0.05)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/soaklib/station.py", description=__doc__.split("\n")[0])
    ap.add_argument("--cell", required=True)
    ap.add_argument("--db", required=True)
    ap.add_argument("--plan", required=True)
    ap.add_argument("--fakes", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device-fault-rate", type=float, default=0.0)
    ap.add_argument("--move-s", type=float, default=0.0)
    ap.add_argument("--policy", default="reinspect")
    ap.add_argument("--part-timeout-s", type=float, default=1.0)
    ap.add_argument("--ack-timeout-s", type=float, default=0.3)
    ap.add_argument("--idle-runs", type=int, default=2)
    args = ap.parse_args(argv)
    cfg = load_cell_config(args.cell)
    plan = Plan.load(args.plan)
    cell, plc, fakes = build(args, cfg)
    rng = np.random.default_rng([args.seed, os.getpid()])

    def measure(frame, setting):
        t = true_lengths(plan.entities, args.seed, plc.part_id)
        return {n: EntityMeasurement(True, 0.0, t[n] + float(se.error.distribution.sample(rng, None)), {})
                for n, se in setting.entities.items()}

    def arm_next(_=None):
        """A device fault for the next part, at a random one of its moves / lens moves / captures."""
        for dev in fakes.values():
            dev.disarm()
        if fakes and rng.random() < args.device_fault_rate:
            kind = list(DEVICE_KINDS)[int(rng.integers(len(DEVICE_KINDS)))]
            device, fault = DEVICE_KINDS[kind]
            after = int(rng.integers(CALLS_PER_PART[device]))
            if device == "robot":
                fakes[device].inject(fault, after=after, refuse_connects=int(rng.integers(2)) if fault == "drop" else 0)
            else:
                fakes[device].inject(fault, after=after)

    def on_part(o):
        emit(ev="part", part=o.part_id, row=o.row, verdict=o.verdict, code=int(o.code), acked=o.plc_acked)
        arm_next()

    run_id = time.strftime("%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:6]
    store = ResultsStore(args.db, image_policy="none")
    lease = store.acquire_lease(run_id)
    emit(ev="start", pid=os.getpid(), run_id=run_id,
         taken_over=None if lease.taken_over is None else lease.taken_over[1])
    ccfg = CycleConfig.from_cell_config(cfg, part_timeout_s=args.part_timeout_s, ack_timeout_s=args.ack_timeout_s,
                                        repeated_part_id=args.policy)
    eng = RunEngine(cell, measure=measure)
    heartbeat = Heartbeat.for_cell(cell)
    try:
        if heartbeat is not None:
            heartbeat.start()
        arm_next()
        operate(eng, lambda: run_parts(cell, plan, None, store, measure, 10 ** 6, on_part, config=ccfg,
                                       engine=eng), args.idle_runs)
    finally:
        if heartbeat is not None:
            heartbeat.stop()
        cell.close()
        store.close()                           # releases the lease
    emit(ev="exit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
