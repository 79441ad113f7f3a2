"""Soak of the verdict handshake with fault injection (issue 14, item 7).

    python benchmarks/soak.py [--parts 1000] [--fault-rate 0.2] [--kill-parts 200] [--kill-rate 0.1]
                              [--emulators [--emulator-parts 60]] [--seed 0] [--policy reinspect]
                              [--cells N [--cell-parts 300] [--db-url postgresql://...]]
                              [--dir DIR] [--max-minutes 30]

Three phases, each on its own results store (on disk: WAL, synchronous=FULL), each with the
production sequencer (controller.sequencer.cycle.run_parts on the engine) and the PLC
program of sim/sim_plc.py (PartFeeder):

1. **in process** (``--parts``): the PLC is the in-process SimPlc; robot, lens and camera
   the instant FAKES of tests/unit/test_cycle_fakes.py; the measurement the part's true
   length (drawn per part id, some out of tolerance) plus noise: this soaks the handshake
   and the fault paths, not the optics. A fault is drawn per presentation with
   probability --fault-rate, evenly among the PLC faults -- withdraw (the PLC takes the
   part away after the station took it), disconnect before / after the acknowledge, ack
   loss (latched, the acknowledge never seen), slow ack (half of them slower than the
   station's acknowledge timeout), no ack, duplicate trigger, a PLC restart that reuses
   its ids -- and the device faults, injected through the fakes' own hooks at a random
   one of the part's moves / lens moves / captures and raised as the drivers raise them
   (drivers/errors.py), so the engine's real fault path runs: robot drop (connection
   lost mid-move; the reconnect refused 0-2 times), protective stop mid-move, lens error
   reply, lens timeout, camera timeout. A fault that holds the cell is followed by
   Unhold, an Abort by Clear (again while the robot refuses), as an operator would.
2. **kill/restart** (``--kill-parts``, soaklib/kill.py): the station runs in a child
   process (soaklib/station.py: lease, heartbeat, run_parts, as ``viper run``) on the
   fakes and the real Modbus PLC driver; the PLC is a Modbus TCP server on loopback in
   this process. Per presentation, with probability --kill-rate, the child is SIGKILLed
   mid-move, after the result is durable but before the PLC is told, mid-acknowledge or
   at a random moment, and restarted at once on the same store and PLC (stale lease taken
   over, ABORTED_RESTART, report_pending); PLC and device faults in between.
3. **emulators** (``--emulators``, soaklib/emulators.py): as 2, on the real drivers of
   config/cells/hil.yaml against the UR emulator, the EF-232 emulator's pty and the Modbus
   server (as ``viper sim up`` + the hil cell); PLC faults and kills only.
4. **cells** (``--cells N``, soaklib/cells.py): N stations as in 1 at once, each a cell of
   one PostgreSQL database (``--db-url``, default a throwaway server started as the tests
   start it) holding its cell's lease; each cell checked as in 1, then the database
   against the union of the cells (unique ids, every row one cell's, the report's counts
   the cells' together).

Checked at the end of each phase, from the PLC's side (soaklib/checks.py,
sim.sim_plc.verdict_violations): every verdict the PLC latched belongs to exactly one row
with the same part id and inspection id, and is what that row says it told the PLC; every
row recorded acknowledged was latched. Fail safe for every device fault that fired: its
row finalised and rejected with the fault's code (REJECT_WITHDRAWN if the PLC took the
part away first, ABORTED_RESTART if killed first), no pass latched for it, the cell Held
or Aborted as the code says. Also: records lost (an inspection the station took -- busy
with an inspection id -- without a finished row of that part), rows left in progress,
duplicates (a second final verdict for a part id whose row does not say why), passes the
PLC never latched (a row saying pass for a part the PLC's fail-safe default rejected), and
for the kills: one stale-lease take-over per kill, no lease left. Prints the counts; exit 1 on
any violation.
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
sys.path.insert(0, str(ROOT / "benchmarks"))

from controller.measure.records import EntityMeasurement          # noqa: E402
from controller.plan_model import Plan                             # noqa: E402
from controller.sequencer.cycle import CycleConfig, run_parts      # noqa: E402
from controller.sequencer.engine import RunEngine                  # noqa: E402
from controller.sequencer.messages import StepFault                 # noqa: E402
from controller.sequencer.packml import Command, State             # noqa: E402
from controller.store import ResultsStore                          # noqa: E402
from drivers.cell_config import load_cell_config                   # noqa: E402
from sim.sim_plc import PartFeeder, SimPlc                          # noqa: E402
from soaklib.checks import (CALLS_PER_PART, DEVICE_FAULTS, PLC_FAULTS, check_record,  # noqa: E402
                            device_fault_violations, true_lengths)
from test_cycle_fakes import FakeCell, make_plan_dict              # noqa: E402

FAULT_KINDS = PLC_FAULTS + tuple(DEVICE_FAULTS)
ACK_TIMEOUT_S = 0.08          # the station's acknowledge timeout in the soak
MAX_CLEARS = 5                # an operator's Clear attempts after an Abort (a robot refusing to reconnect)


class TruthMeasure:
    """The true length of the part in the station (drawn per part id, about 10 % out of
    tolerance) plus the setting's planned error."""

    def __init__(self, plan: Plan, feeder: PartFeeder, seed: int):
        self.plan, self.feeder, self.seed = plan, feeder, seed

    def truth(self, part_id: int) -> dict:
        return true_lengths(self.plan.entities, self.seed, part_id)

    def __call__(self, frame, setting):
        pid = self.feeder.current_part_id or 0
        t = self.truth(pid)
        rng = np.random.default_rng()
        return {n: EntityMeasurement(True, 0.0, t[n] + float(se.error.distribution.sample(rng, None)), {})
                for n, se in setting.entities.items()}


def _arm_device_fault(cell: FakeCell, kind: str, rng: np.random.Generator) -> None:
    """Arm ``kind`` on its fake for a random moment of the part: which of the part's moves,
    lens moves or captures (a robot drop is refused reconnection 0-2 times)."""
    device, fault, _ = DEVICE_FAULTS[kind]
    after = int(rng.integers(CALLS_PER_PART[device]))
    dev = getattr(cell, device)
    if device == "robot":
        dev.inject(fault, after=after, refuse_connects=int(rng.integers(3)) if fault == "drop" else 0)
    else:
        dev.inject(fault, after=after)


def _recover(eng: RunEngine, s) -> int:
    """As an operator: an Aborted cell is Cleared (again if the robot refuses to reconnect);
    a Held one is Unheld by the next run. -> the Clear attempts made."""
    n = 0
    while eng.state is State.ABORTED and n < MAX_CLEARS:
        n += 1
        try:
            eng.command(Command.CLEAR)
        except StepFault:
            pass
    return n


def soak(n_parts: int, *, fault_rate: float, seed: int, policy: str, folder: Path, max_s: float,
         store_target: str | None = None, cell_name: str | None = None) -> dict:
    """The in-process soak: PLC and device faults, one process (see the module doc).
    ``store_target``/``cell_name``: the results store (default a SQLite file in ``folder``) and the
    cell this station is in it (then it holds the cell's lease, as ``viper run``)."""
    rng = np.random.default_rng(seed)
    injected: collections.Counter = collections.Counter()
    slow = []
    plc: list[PartFeeder] = []
    fired: list[dict] = []
    cell = FakeCell([], rng)

    def fault_for(n: int, part_id: int):
        """Called by the PLC program when it presents a part (presentation n)."""
        for dev in (cell.robot, cell.lens, cell.camera):
            dev.disarm()                         # a device fault armed for a part never reached
        if rng.random() >= fault_rate:
            return None
        f = FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))]
        if f in DEVICE_FAULTS:
            _arm_device_fault(cell, f, rng)
            return None
        injected[f] += 1
        if f == "slow_ack":                      # half of them slower than the station waits
            beyond = bool(rng.random() < 0.5)
            slow.append(beyond)
            plc[0].slow_ack_s = 2.5 * ACK_TIMEOUT_S if beyond else 0.3 * ACK_TIMEOUT_S
        return f

    def on_fault(device: str, fault: str):
        kind = next(k for k, (d, f, _) in DEVICE_FAULTS.items() if (d, f) == (device, fault))
        injected[kind] += 1
        cur = feeder.current_presentation
        _, pid, taken = cur if cur is not None else (None, None, [])
        fired.append(dict(kind=kind, part_id=pid, iid=taken[-1] if taken else None))

    feeder = PartFeeder(list(range(1001, 1001 + n_parts)), result_timeout_s=2.0, ack_timeout_s=0.12,
                        interval_s=0.003, faults=fault_for, withdraw_after_s=0.0, slow_ack_s=0.03,
                        reuse_ids=2, restart_s=0.02)
    plc.append(feeder)
    for dev in (cell.robot, cell.lens, cell.camera):
        dev.on_fault = on_fault
    cell.plc = SimPlc(load_cell_config(str(ROOT / "config" / "cells" / "sim.yaml")).plc.signals, feeder=feeder)
    plan = Plan.from_dict(make_plan_dict())
    measure = TruthMeasure(plan, feeder, seed)
    cfg = CycleConfig(part_timeout_s=0.5, ack_timeout_s=ACK_TIMEOUT_S, repeated_part_id=policy)
    eng = RunEngine(cell, measure=measure)
    store = ResultsStore(store_target or folder / "soak.db", image_policy="none", cell=cell_name)
    if cell_name is not None:
        store.acquire_lease(f"soak-{cell_name}")
    runs: collections.Counter = collections.Counter()
    fault_states: dict[int, str] = {}            # inspection id -> the state its fault left the cell in
    clears = 0
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < max_s:
            s = run_parts(cell, plan, None, store, measure, 10 ** 6, config=cfg, engine=eng)
            runs[s.ended_by] += 1
            for o in s.outcomes:
                if o.fault is not None:
                    fault_states[o.row] = s.state.value
            clears += _recover(eng, s)
            if s.ended_by == "starved" and feeder.done:
                break
        rows = store.parts(cell=cell_name) if cell_name is not None else store.parts()
    finally:
        store.close()
    elapsed = time.monotonic() - t0
    results = list(feeder.results)
    out = check_record(results, rows)
    out.update(parts=n_parts, elapsed_s=elapsed, faults=dict(injected), faults_total=sum(injected.values()),
               slow_beyond_timeout=sum(slow), plc_restarts=feeder.restarts, runs=dict(runs), clears=clears,
               fail_safe=device_fault_violations(fired, results, rows, fault_states),
               unfinished=not feeder.done)
    return out


def report(name: str, f: dict) -> bool:
    """Print one phase's counts; -> True if it found anything wrong."""
    print(f"== {name}: {f['parts']} parts in {f['elapsed_s']:.0f} s"
          f"{'  -- NOT FINISHED (time limit)' if f['unfinished'] else ''}")
    print(f"PLC: {f['presentations']} presentations, {f['latched']} verdicts latched ({f['acknowledged']} "
          f"acknowledged), outcomes {dict(f['plc_outcomes'])}, {f['refused']} verdicts refused, "
          f"{f['plc_restarts']} PLC restarts")
    print(f"faults injected: {f['faults_total']} {dict(sorted(f['faults'].items()))}")
    if "kills" in f:
        print(f"kills: {sum(f['kills'].values())} at {dict(sorted(f['kill_moments'].items()))} (drawn but the "
              f"moment never came: {dict(f['kills_not_reached'])}); {f['starts']} station starts, "
              f"{f['lease_takeovers']} stale leases taken over ({f['lease_log_takeovers']} in lease_log), "
              f"{f['lease_left']} lease rows left, {f['recovered']} rows recovered ABORTED_RESTART, "
              f"{f['station_faults']} PLC watchdog station faults, {len(f['unexpected_exits'])} unexpected exits")
    if f.get("db_outages"):
        print(f"results server outages (the station not killed): {sum(f['db_outages'].values())} at "
              f"{dict(sorted(f['db_outages'].items()))}")
    print(f"station: {f['rows']} rows, codes {dict(sorted(f['row_codes'].items()))}, "
          f"{f['repeated_ids']} rows of repeated part ids"
          + (f", runs ended {dict(f['runs'])}, {f['clears']} Clears" if "runs" in f else ""))
    print(f"invariant violations: {len(f['violations'])}; fail-safe violations: {len(f['fail_safe'])}; "
          f"records lost: {len(f['records_lost'])}; rows in progress: {f['in_progress']}; "
          f"duplicates without a why: {f['duplicates']}; passes the PLC never latched: {len(f['pass_not_latched'])} "
          f"(and {len(f.get('pass_unconfirmed_declared', []))} declared unconfirmed by their rows)")
    for what in ("violations", "fail_safe", "records_lost", "pass_not_latched", "unexpected_exits",
                 "emulator_failures"):
        for v in f.get(what, [])[:20]:
            print(f"  {what}: {v}")
    return bool(f["violations"] or f["fail_safe"] or f["records_lost"] or f["in_progress"] or f["duplicates"]
                or f["pass_not_latched"]
                or f["unfinished"] or f.get("unexpected_exits") or f.get("emulator_failures")
                or f.get("lease_left") or f.get("lease_takeovers", 0) < sum(f.get("kills", {}).values()))


def _kill_phase(a, folder: Path, max_s: float) -> tuple[str, dict]:
    """The kill/restart phase, on SQLite or on PostgreSQL (with results-server outages)."""
    from soaklib.kill import kill_soak

    kw = dict(folder=folder / "kill", seed=a.seed, fault_rate=a.fault_rate, kill_rate=a.kill_rate,
              device_fault_rate=a.fault_rate, policy=a.policy, max_s=max_s)
    name = "kill/restart (station process SIGKILLed; fake devices, Modbus TCP PLC)"
    if a.kill_db == "sqlite":
        return name, kill_soak(a.kill_parts, **kw)
    from soaklib.cells import pg_database

    with pg_database(a.db_url) as (url, outage):
        what = "server restarts" if a.db_url is None else "sessions ended"
        return (f"{name}, results on PostgreSQL ({what} at rate {a.db_outage_rate:g})",
                kill_soak(a.kill_parts, db_url=url, db_outage=outage if a.db_outage_rate else None,
                          db_outage_rate=a.db_outage_rate, **kw))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/soak.py", description=__doc__.split("\n")[0])
    ap.add_argument("--parts", type=int, default=1000, help="parts of the in-process soak (0: skip it)")
    ap.add_argument("--fault-rate", type=float, default=0.2)
    ap.add_argument("--kill-parts", type=int, default=200, help="parts of the kill/restart soak (0: skip it)")
    ap.add_argument("--kill-rate", type=float, default=0.1)
    ap.add_argument("--emulators", action="store_true", help="also soak over the emulators")
    ap.add_argument("--emulator-parts", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", choices=("reinspect", "report_stored"), default="reinspect")
    ap.add_argument("--cells", type=int, default=0,
                    help="also run this many in-process stations at once as cells of one PostgreSQL database")
    ap.add_argument("--cell-parts", type=int, default=300, help="parts per cell of --cells")
    ap.add_argument("--db-url", default=None,
                    help="the PostgreSQL database of --cells (default: a throwaway server, tests/pg_cluster.py)")
    ap.add_argument("--kill-db", choices=("sqlite", "postgresql"), default="sqlite",
                    help="results store of the kill/restart soak: a SQLite file, or a PostgreSQL database "
                         "(--db-url, else a throwaway server)")
    ap.add_argument("--db-outage-rate", type=float, default=0.0,
                    help="with --kill-db postgresql: per presentation, the results server restarted (a "
                         "throwaway server) or the station's sessions ended (--db-url) at a random moment")
    ap.add_argument("--dir", default=None, help="folder of the results stores (default: a temporary folder)")
    ap.add_argument("--max-minutes", type=float, default=30.0, help="per phase")
    a = ap.parse_args(argv)
    if min(a.parts, a.kill_parts, a.emulator_parts) < 0 or not 0 <= a.fault_rate <= 1 \
            or not 0 <= a.kill_rate <= 1 or a.fault_rate + a.kill_rate > 1:
        print("soak: part counts must be >= 0, --fault-rate and --kill-rate in [0, 1] (sum <= 1)", file=sys.stderr)
        return 2
    max_s = 60 * a.max_minutes
    print(f"soak: seed {a.seed}, fault rate {a.fault_rate:g}, kill rate {a.kill_rate:g}, policy {a.policy}")
    phases = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(a.dir) if a.dir else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        if a.parts:
            phases.append(("in-process (SimPlc, fake devices)", soak(
                a.parts, fault_rate=a.fault_rate, seed=a.seed, policy=a.policy, folder=folder, max_s=max_s)))
        if a.kill_parts:
            phases.append(_kill_phase(a, folder, max_s))
        if a.cells:
            from soaklib.cells import cells_soak
            phases.extend(cells_soak(a.cells, a.cell_parts, url=a.db_url, fault_rate=a.fault_rate, seed=a.seed,
                                     policy=a.policy, folder=folder / "cells", max_s=max_s))
        if a.emulators and a.emulator_parts:
            from soaklib.emulators import emulator_soak
            phases.append(("emulators (ur_rtde + UR emulator, EF-232 over a pty, Modbus TCP; killed)", emulator_soak(
                a.emulator_parts, folder=folder / "emulators", seed=a.seed, fault_rate=a.fault_rate,
                kill_rate=a.kill_rate, max_s=max_s)))
    bad = [report(name, f) for name, f in phases]
    faults: collections.Counter = collections.Counter()
    for _, f in phases:
        faults.update(f["faults"])
    tot = {k: sum(len(f[k]) if isinstance(f[k], list) else f[k] for _, f in phases)
           for k in ("parts", "violations", "fail_safe", "records_lost", "duplicates", "in_progress",
                     "pass_not_latched")}
    print(f"== total: {tot['parts']} parts, {sum(faults.values())} faults {dict(sorted(faults.items()))}; "
          f"invariant violations {tot['violations']}, fail-safe violations {tot['fail_safe']}, records lost "
          f"{tot['records_lost']}, duplicates {tot['duplicates']}, rows in progress {tot['in_progress']}, "
          f"passes the PLC never latched {tot['pass_not_latched']}"
          f"{'  -- FAILED' if any(bad) else ''}")
    return 1 if any(bad) else 0


if __name__ == "__main__":
    sys.exit(main())
