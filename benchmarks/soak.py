"""Soak of the verdict handshake with faults at the PLC boundary (issue 14, part 7; the
in-process part).

    python benchmarks/soak.py [--parts 1000] [--fault-rate 0.2] [--seed 0] [--policy reinspect]
                              [--dir DIR] [--max-minutes 30]

The station is the production sequencer (controller.sequencer.cycle.run_parts on the
engine, with the results store on disk: WAL, synchronous=FULL); the PLC is the in-process
SimPlc running the PLC program of sim/sim_plc.py (PartFeeder). Robot, lens and camera are
the instant FAKES of tests/unit/test_cycle_fakes.py, the measurement the part's true
length (drawn per part id, some out of tolerance) plus noise: this soaks the handshake,
not the optics. A fault is drawn for a presentation with probability --fault-rate, evenly
among: withdraw (the PLC takes the part away after the station took it), disconnect
before / after the acknowledge, ack loss (latched, the acknowledge never seen), slow ack
(sometimes slower than the station's acknowledge timeout), no ack, duplicate trigger and
a PLC restart that reuses its ids (repeated part ids). A fault that holds the cell is
followed by Unhold, an Abort by Clear, as an operator would.

Checked at the end, from the PLC's side (sim.sim_plc.verdict_violations): every verdict
the PLC latched belongs to exactly one row with the same part id and inspection id, and
is what that row says it told the PLC; every row recorded acknowledged was latched.
Also: records lost (an inspection the station took -- busy with an inspection id --
without a finished row of that part), rows left in progress, and duplicates (a second
final verdict for a part id whose row does not say why). Prints the counts; exit 1 on any
violation.
"""
from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "unit"))

from controller.measure.records import EntityMeasurement          # noqa: E402
from controller.plan_model import Plan                             # noqa: E402
from controller.sequencer.cycle import CycleConfig, run_parts      # noqa: E402
from controller.sequencer.engine import RunEngine                  # noqa: E402
from controller.sequencer.packml import Command, State             # noqa: E402
from controller.store import ResultsStore                          # noqa: E402
from drivers.cell_config import load_cell_config                   # noqa: E402
from sim.sim_plc import PartFeeder, SimPlc, verdict_violations     # noqa: E402
from test_cycle_fakes import FakeCell, make_plan_dict              # noqa: E402

FAULT_KINDS = ("withdraw", "disconnect_before_ack", "disconnect_after_ack", "ack_loss", "slow_ack", "no_ack",
               "duplicate_trigger", "restart_reuse_ids")
ACK_TIMEOUT_S = 0.08          # the station's acknowledge timeout in the soak


class TruthMeasure:
    """The true length of the part in the station (drawn per part id, about 10 % out of
    tolerance) plus the setting's planned error."""

    def __init__(self, plan: Plan, feeder: PartFeeder, seed: int):
        self.plan, self.feeder, self.seed = plan, feeder, seed

    def truth(self, part_id: int) -> dict:
        rng = np.random.default_rng([self.seed, part_id])
        return {n: e.nominal_mm + rng.normal(0.0, 0.6 * e.tolerance_mm) for n, e in self.plan.entities.items()}

    def __call__(self, frame, setting):
        pid = self.feeder.current_part_id or 0
        t = self.truth(pid)
        rng = np.random.default_rng()
        return {n: EntityMeasurement(True, 0.0, t[n] + float(se.error.distribution.sample(rng, None)), {})
                for n, se in setting.entities.items()}


def soak(n_parts: int, *, fault_rate: float, seed: int, policy: str, folder: Path, max_s: float) -> dict:
    rng = np.random.default_rng(seed)
    injected: collections.Counter = collections.Counter()
    slow = []
    plc: list[PartFeeder] = []

    def fault_for(n: int, part_id: int):
        """Called by the PLC program when it presents a part (presentation n)."""
        if rng.random() >= fault_rate:
            return None
        f = FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))]
        injected[f] += 1
        if f == "slow_ack":                      # half of them slower than the station waits
            beyond = bool(rng.random() < 0.5)
            slow.append(beyond)
            plc[0].slow_ack_s = 2.5 * ACK_TIMEOUT_S if beyond else 0.3 * ACK_TIMEOUT_S
        return f

    feeder = PartFeeder(list(range(1001, 1001 + n_parts)), result_timeout_s=2.0, ack_timeout_s=0.12,
                        interval_s=0.003, faults=fault_for, withdraw_after_s=0.0, slow_ack_s=0.03,
                        reuse_ids=2, restart_s=0.02)
    plc.append(feeder)
    cell = FakeCell([], rng)
    cell.plc = SimPlc(load_cell_config(str(ROOT / "config" / "cells" / "sim.yaml")).plc.signals, feeder=feeder)
    plan = Plan.from_dict(make_plan_dict())
    measure = TruthMeasure(plan, feeder, seed)
    cfg = CycleConfig(part_timeout_s=0.5, ack_timeout_s=ACK_TIMEOUT_S, repeated_part_id=policy)
    eng = RunEngine(cell, measure=measure)
    store = ResultsStore(folder / "soak.db", image_policy="none")
    runs = collections.Counter()
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < max_s:
            s = run_parts(cell, plan, None, store, measure, 10 ** 6, config=cfg, engine=eng)
            runs[s.ended_by] += 1
            if s.state is State.ABORTED:
                eng.command(Command.CLEAR)
            if s.ended_by == "starved" and feeder.done:
                break
        rows = store.parts()
    finally:
        store.close()
    elapsed = time.monotonic() - t0
    results = list(feeder.results)
    by_id = {int(r["id"]): r for r in rows}
    lost = [(r.part_id, iid) for r in results for iid in r.taken
            if iid not in by_id or by_id[iid]["part_id"] != str(r.part_id) or by_id[iid]["state"] != "done"]
    in_progress = [r for r in rows if r["state"] != "done"]
    per_id: dict[str, list[dict]] = collections.defaultdict(list)
    for r in rows:
        per_id[r["part_id"]].append(r)
    duplicates = [r for rs in per_id.values() for r in rs[1:] if "repeated part id" not in (r["reason"] or "")]
    violations = verdict_violations(results, rows)
    return dict(
        parts=n_parts, presentations=len(results), rows=len(rows), elapsed_s=elapsed,
        latched=sum(1 for r in results if r.latched), acknowledged=sum(1 for r in results if r.acknowledged),
        plc_outcomes=collections.Counter(r.verdict for r in results),
        row_codes=collections.Counter(r["result_name"] for r in rows),
        faults=dict(injected), faults_total=sum(injected.values()), slow_beyond_timeout=sum(slow),
        plc_restarts=feeder.restarts, repeated_ids=sum(len(rs) - 1 for rs in per_id.values()),
        runs=dict(runs), violations=violations, records_lost=lost, in_progress=len(in_progress),
        duplicates=len(duplicates), refused=sum(len(r.refused) for r in results),
        unfinished=not feeder.done)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/soak.py", description=__doc__.split("\n")[0])
    ap.add_argument("--parts", type=int, default=1000)
    ap.add_argument("--fault-rate", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", choices=("reinspect", "report_stored"), default="reinspect")
    ap.add_argument("--dir", default=None, help="folder of the results store (default: a temporary folder)")
    ap.add_argument("--max-minutes", type=float, default=30.0)
    a = ap.parse_args(argv)
    if a.parts < 1 or not 0 <= a.fault_rate <= 1:
        print("soak: --parts must be >= 1 and --fault-rate in [0, 1]", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(a.dir) if a.dir else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        f = soak(a.parts, fault_rate=a.fault_rate, seed=a.seed, policy=a.policy, folder=folder,
                 max_s=60 * a.max_minutes)
    print(f"soak: {f['parts']} parts (seed {a.seed}, fault rate {a.fault_rate:g}, policy {a.policy}) in "
          f"{f['elapsed_s']:.0f} s{'  -- NOT FINISHED (time limit)' if f['unfinished'] else ''}")
    print(f"PLC: {f['presentations']} presentations, {f['latched']} verdicts latched ({f['acknowledged']} "
          f"acknowledged), outcomes {dict(f['plc_outcomes'])}, {f['refused']} verdicts refused, "
          f"{f['plc_restarts']} PLC restarts")
    print(f"faults injected: {f['faults_total']} {dict(sorted(f['faults'].items()))} "
          f"(slow acks beyond the station's timeout: {f['slow_beyond_timeout']})")
    print(f"station: {f['rows']} rows, codes {dict(sorted(f['row_codes'].items()))}, "
          f"{f['repeated_ids']} rows of repeated part ids, runs ended {dict(f['runs'])}")
    print(f"invariant violations: {len(f['violations'])}; records lost: {len(f['records_lost'])}; "
          f"rows in progress: {f['in_progress']}; duplicates without a why: {f['duplicates']}")
    for v in f["violations"][:20]:
        print("  violation:", v)
    for v in f["records_lost"][:20]:
        print("  lost:", v)
    bad = f["violations"] or f["records_lost"] or f["in_progress"] or f["duplicates"] or f["unfinished"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
