"""``viper run``: plan (or load a plan), run the cell, decide every part, record, tell the PLC.

While it runs, the station toggles the PLC's ``heartbeat`` signal (when the cell's
map has one) every ``plc.heartbeat_period_s`` (controller/sequencer/heartbeat.py); it stops
when the run ends.

Default cell: the in-process simulated cell (config/cells/sim.yaml). There the simulated
PLC presents parts whose true sizes are drawn around nominal (sim/sim_cell.py), the
rendering camera renders each part from the pose the arm actually reached, and the
summary compares every verdict with the truth.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from controller.cli.defaults import DEFAULT_CELL, cell_path
from controller.cli.text import seed_value
from controller.run_setup import build_run_cell, check_run_sensor, gate_plan, latch_text, new_run_id, wire_sim_cell
from planner.optimize.result import OPTIMIZERS


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run the inspection cell (default: the simulated cell)")
    p.add_argument("recipe")
    p.add_argument("--cell", default=None, help=f"cell config (default {DEFAULT_CELL})")
    p.add_argument("--plan", help="a plan file from `viper plan` (default: plan now)")
    p.add_argument("--parts", type=int, default=5, help="number of parts (default 5)")
    p.add_argument("--db", default="results/viper.db",
                   help="results store: a SQLite file, sqlite:///PATH, or postgresql://USER@HOST[:PORT]/DB "
                        "(several cells share one; rows carry the cell's name) (default results/viper.db)")
    p.add_argument("--images", choices=("all", "failures", "none"), default="failures",
                   help="which images to keep (default: failures)")
    p.add_argument("--accept-certificate", action="store_true",
                   help="decide with a plan's gauge-study certificate made on another cell, or by a virtual "
                        "study, on a real cell (refused otherwise; warned)")
    p.add_argument("--image-dir", default=None,
                   help="image folder (default: next to the SQLite file; results/images for a server database)")
    p.add_argument("--optimizer", choices=OPTIMIZERS, default=None,
                   help="planner optimizer when planning now (default: the recipe's planner.optimizer)")
    p.add_argument("--seed", type=seed_value, default=None, help="seed for planning and the simulated parts")
    p.add_argument("--clear", action="store_true",
                   help="clear a latched fault first (PackML Clear: reconnect the devices, clear the "
                        "robot's protective stop where it allows), then run")
    p.add_argument("--scale-sd", type=float, default=None,
                   help="sim only: the simulated parts differ from CAD by one common scale of this relative "
                        "spread only (the seeds' model). Default: independent per-entity deviations from the "
                        "recipe's process spread (requirements.process_sd_mm / process_relative_sd), else 0.0015")
    p.add_argument("--looks", action="store_true",
                   help="also print a line per look (one entity measured from one setting) as it is decided")
    p.add_argument("--opcua", metavar="URL", default=None,
                   help="serve the run over OPC UA, e.g. opc.tcp://127.0.0.1:4840: state, results, alarms; "
                        "Stop/Abort/Hold (docs/opcua.md)")
    p.add_argument("--opcua-users", metavar="FILE", default=None,
                   help="users file (`viper hmi --add-user`) for a non-loopback --opcua endpoint")
    p.add_argument("--opcua-pki", metavar="DIR", default=None,
                   help="OPC UA certificate folder (own/, trusted/, rejected/): encrypted channels; default "
                        "for a non-loopback endpoint: opcua_pki/ beside --opcua-users (docs/opcua.md)")
    p.set_defaults(func=run)


def _cell_path(args) -> str:
    return cell_path(args.cell)


def _plan_now(args, recipe):
    """Plan now (no --plan): the plan the sequencer runs (controller.plan_model.Plan) and its
    file. The planner's Plan passes to the run in memory, through the one loader's checks
    and digest (Plan.from_planned); the file next to the database is written for the record
    and not read back."""
    from controller.cli.plan import planning_cell, warn_mesh
    from controller.plan_model import Plan
    from planner.coverage import plan_recipe

    kin, tables, calibration = planning_cell(_cell_path(args))
    warn_mesh(recipe, getattr(args, "recipe", None) or recipe.source)
    from controller.cli.progress import PlanningBar

    print(f"planning {recipe.name} ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    optimizer = getattr(args, "optimizer", None) or recipe.planner.optimizer
    bar = PlanningBar(desc=f"planning {recipe.name}")
    try:
        planned = plan_recipe(recipe, cell=kin, optimizer=optimizer, seed=args.seed, lens_tables=tables,
                              progress=bar, camera_calibration=calibration)
    finally:
        bar.close()
    if not planned.complete:
        missing = ", ".join(u.name for u in planned.unmeasured) or "?"
        raise ValueError(f"the plan is incomplete: no setting measures {missing} at the threshold; "
                         f"run `viper plan` for the report. Nothing was moved.")
    out = plan_file_name(_local_dir(args.db), recipe.name, planned.to_dict()["plan_digest"])
    out.parent.mkdir(parents=True, exist_ok=True)
    kept = out.is_file()            # the same name is the same content: nothing is overwritten
    if not kept:
        planned.dump(out)
    print(f"planned {len(planned.settings)} settings in {time.perf_counter() - t0:.1f} s -> {out}"
          + (" (the same plan as the file already there)" if kept else ""), file=sys.stderr, flush=True)
    return Plan.from_planned(planned, source=str(out)), str(out)


def plan_file_name(folder: Path, recipe_name: str, plan_digest: str) -> Path:
    """The plan file planned now, beside the store: named by its recipe and content
    (``plan-<recipe>-<first 12 hex of the plan's digest>.yaml``), so a run never rewrites
    another run's plan file; the same plan gets the same name."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in recipe_name) or "recipe"
    hex_digest = plan_digest.rpartition(":")[2]          # 'sha256:<hex>' -> '<hex>'
    return folder / f"plan-{safe}-{hex_digest[:12]}.yaml"


def _say(*parts, file=None) -> None:
    """print, but a closed terminal (SIGHUP) or pipe never turns into an error."""
    try:
        print(*parts, file=file or sys.stdout, flush=True)
    except OSError:
        pass


def _local_dir(db: str) -> Path:
    """Where files beside the store go (the plan planned now, images): the SQLite file's
    folder; results/ for a server database."""
    from controller.store.backends import SqliteBackend, backend_for

    backend = backend_for(db, timeout_s=1.0, cell=None)
    return backend.path.parent if isinstance(backend, SqliteBackend) else Path("results")


def _check_image_dir(folder: Path, what: str) -> None:
    """Bad input before motion: the image folder must be a folder this run can make and write
    (a part's images are saved with its decision; a failed save would fault the part after it was
    inspected). StoreOpenError (exit 2) naming the folder and the reason otherwise."""
    from controller.cli.folders import unwritable_folder
    from controller.store import StoreOpenError

    why = unwritable_folder(folder)
    if why is not None:
        raise StoreOpenError(f"{what} {folder}: cannot keep images there ({why}); "
                             f"give a writable --image-dir, or --images none")


def _open_store(args, run_id: str, cell: str):
    """The results store, owned by this run (its lease; on a server database, the lease of
    ``cell``), or RunRefused naming the owner; StoreOpenError (exit 2) if it cannot be opened."""
    from controller.lease import LeaseHeld
    from controller.store import ResultsStore

    image_dir = args.image_dir or str(_local_dir(args.db) / "images")   # made when an image is kept
    if args.images != "none":
        _check_image_dir(Path(image_dir), "--image-dir" if args.image_dir else
                         f"the image folder next to the results database ({args.db})")
    store = ResultsStore(args.db, image_dir=image_dir, image_policy=args.images, cell=cell)
    try:
        lease = store.acquire_lease(run_id, on_lost=lambda why: _say(
            f"viper: {store.name}: this run lost its results-store lease ({why}); nothing more is "
            f"written, the part in progress is rejected", file=sys.stderr))
    except LeaseHeld as e:
        store.close()
        raise RunRefused(f"{e}. Nothing was moved.") from None
    except BaseException:
        store.close()
        raise
    if lease.taken_over is not None:
        from controller.lease import describe_owner
        owner, why = lease.taken_over
        _say(f"viper: {store.name}: took over the results store from {describe_owner(owner)}: {why} "
             f"(recorded in its lease_log)", file=sys.stderr)
    return store


class LiveLines:
    """The live display: a subscriber of the cycle's document stream
    (controller/sequencer/documents.py). A line per part from its ``stop`` document (with
    the simulated truth on the simulated cell), and with ``looks`` a line per look from
    each ``event`` as it arrives."""

    def __init__(self, n_parts: int, supply=None, *, looks: bool = False, say=None, clock=None):
        from controller.cli.progress import Eta

        self.n_parts, self.supply, self.looks = n_parts, supply, looks
        self.say = say or _say
        self.parts = 0
        self.eta = Eta(n_parts, clock) if clock is not None else Eta(n_parts)

    def __call__(self, doc: dict) -> None:
        if doc["type"] == "start":
            self.eta.start()            # the pace counts from the first part's start
        elif doc["type"] == "event" and self.looks:
            self.say(self.look_line(doc["data"]))
        elif doc["type"] == "stop":
            from controller.sequencer.outcome import PartOutcome

            self.parts += 1
            self.say(f"[{self.parts:>3}/{self.n_parts}] {PartOutcome.from_stop(doc).line()}{self._truth(doc)}"
                     f"  ({self.eta.step()}){self.reason_text(doc)}")

    @staticmethod
    def reason_text(doc: dict) -> str:
        """Why a part was rejected, on its live line: the part's reason (every entity that was
        not accepted and why: the measurement's failure reason, the schedule missed, the length
        out of tolerance), which the store records too; nothing for a pass."""
        reason = (doc.get("reason") or "").strip()
        if doc.get("verdict") == "pass" or not reason:
            return ""
        return f"  reason: {reason}"

    @staticmethod
    def look_line(m: dict) -> str:
        where = f"setting {m['setting_index']} look {m['attempt'] + 1}"
        if not m["ok"]:
            return f"        {m['entity']:<12} {where}: {m['decision']} ({m['reason'] or 'no reason given'})"
        return (f"        {m['entity']:<12} {where}: {m['length_mm']:.4f} mm  P={m['p_conform']:.3f}  "
                f"{m['decision']}" + (" (final)" if m["final"] else ""))

    def _truth(self, doc: dict) -> str:
        if self.supply is None:
            return ""
        try:
            good = all(self.supply.conforms(int(doc["part_id"])).values())
        except (KeyError, ValueError) as e:
            return f"   truth: unknown ({e})"
        return f"   truth: {'in' if good else 'OUT of'} tolerance"


class RunRefused(RuntimeError):
    """viper run did not start (store owned by another run, latched fault): exit 1, nothing moved."""


class RunBadInput(RunRefused):
    """viper run did not start because an option is bad (an --opcua URL or endpoint it refuses):
    exit 2, as every bad input, nothing moved."""


def run(args) -> int:
    """``viper run``; signals as controller.sequencer.engine.OperatorSignals (SIGINT, SIGTERM, SIGHUP:
    Stop, then Abort). Exit 0 when every part was done, 1 otherwise (stopped, starved,
    fault, refused), 130 when a second signal aborted inside a device step."""
    from controller.sequencer.engine import OperatorSignals
    from controller.store import StoreOpenError

    if args.parts < 1:
        raise ValueError(f"--parts: must be >= 1, got {args.parts}")
    with OperatorSignals() as signals:
        try:
            return _run(args, signals)
        except RunRefused as e:
            _say(f"viper: {e}", file=sys.stderr)
            return 2 if isinstance(e, RunBadInput) else 1
        except StoreOpenError as e:     # bad URL, no server, refused credentials, newer schema
            _say(f"viper: {e}. Nothing was moved.", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            got = ", ".join(signals.received) or "interrupt"
            if signals.engine is None and not signals.detached:
                _say(f"viper: {got} before the run started: nothing was moved", file=sys.stderr)
            else:
                _say(f"viper: aborted ({got}): a part in progress is left in progress; the next "
                     f"`viper run` rejects it ABORTED_RESTART and tells the PLC", file=sys.stderr)
            return 130


def _run(args, signals) -> int:
    """Everything `viper run` checks before anything moves, then the run (:func:`_run_cell`)."""
    from controller.calibrate.age import calibration_warning
    from controller.plan_model import Plan
    from controller.recipe import load_recipe
    from drivers.cell_config import load_cell_config

    recipe = load_recipe(args.recipe)
    cell_cfg = load_cell_config(_cell_path(args))
    check_run_sensor(recipe, cell_cfg)  # before planning: the cell's sensor can run the recipe's plan
    if (old_calibration := calibration_warning(cell_cfg)) is not None:
        _say(old_calibration, file=sys.stderr)     # one line: the camera calibration's age (docs/commissioning.md)
    plan, plan_src = None, ""
    if args.plan:                       # checked before the store is touched
        plan, plan_src = gate_plan(Plan.load(args.plan), args.plan, recipe, cell_cfg,
                                       accept_certificate=args.accept_certificate)
    run_id = new_run_id()
    store = _open_store(args, run_id, cell_cfg.name)   # one owner: refused here, before anything moves
    try:
        latched = store.latched_fault()
        if latched is not None and not args.clear:
            raise RunRefused(f"the station is latched in Aborted: {latch_text(latched)}. Nothing was moved. "
                             f"Fix the cause, then start with `viper run ... --clear`")
        if plan is None:                # planned now: the same gate, on the plan in memory
            planned, planned_src = _plan_now(args, recipe)
            plan, plan_src = gate_plan(planned, planned_src, recipe, cell_cfg,
                                           accept_certificate=args.accept_certificate)
        if not plan.certified:
            _say(f"viper: warning: {plan_src} is not certified by a gauge study (`viper study`): the decision "
                 "uses the planned error distribution", file=sys.stderr)
        return _run_cell(args, signals, recipe, cell_cfg, plan, plan_src, store, run_id)
    finally:
        store.close()                     # releases the lease


def _run_cell(args, signals, recipe, cell_cfg, plan, plan_src: str, store, run_id: str) -> int:
    """Build the cell, run ``args.parts`` parts with ``plan``, report; exit code 0 or 1."""
    from controller.sequencer.cycle import run_parts
    from controller.sequencer.documents import Dispatcher
    from controller.sequencer.engine import RunEngine
    from controller.sequencer.heartbeat import Heartbeat
    from controller.sequencer.messages import StepFault
    from controller.sequencer.packml import PackMLMachine, State

    seed = recipe.planner.seed if args.seed is None else args.seed

    built = build_run_cell(cell_cfg, recipe, seed=seed, parts=args.parts, scale_sd=args.scale_sd, plan=plan)
    cell, measure, supply, config = built.cell, built.measure, built.supply, built.config
    try:
        # --clear: start from Aborted, as the latched machine was, so that Clear runs
        engine = RunEngine(cell, measure=measure,
                           machine=PackMLMachine(State.ABORTED) if args.clear else None)
        docs = Dispatcher()                # the store becomes its recorder in run_parts
        docs.subscribe(LiveLines(args.parts, supply, looks=args.looks))
        heartbeat = Heartbeat.for_cell(cell, on_error=lambda text: _say(f"viper: {text}", file=sys.stderr))
        beat = f"; PLC heartbeat every {heartbeat.period_s:g} s" if heartbeat is not None else ""
        opcua = _opcua(args, engine, docs, cell_cfg, recipe, plan, plan_src)    # refused: before motion
        _say(f"running {args.parts} part(s) on {cell_cfg.name} with {plan_src} "
             f"({len(plan.settings)} settings), run {run_id}; results -> {store.name}{beat}")
        signals.attach(engine)
        try:
            if heartbeat is not None:
                heartbeat.start()         # writes once the engine has connected the PLC (Reset)
            if args.clear:
                engine.command("Clear", "operator Clear (viper run --clear)")
                cleared = store.clear_fault(run_id=run_id)
                _say("cleared: " + ("; ".join(latch_text(f) for f in cleared) if cleared
                                    else "no fault was latched") + "; the cell's devices are connected")
            summary = run_parts(cell, plan, recipe, store, measure, args.parts, config=config, engine=engine,
                                run_id=run_id, docs=docs)
        except StepFault as f:            # the devices could not be brought up: nothing moved
            _latch(store, run_id, f, engine)
            dev, what = f.device or "cell", str(f)
            if not what.startswith(dev):
                what = f"{dev}: {what}"
            raise RunRefused(f"cannot start: {what} [{f.code.name}]. Nothing was moved. "
                             f"The fault is latched: fix the cause, then start with `viper run ... --clear`"
                             ) from None
        finally:
            signals.detach()              # cleaning up: later signals are noted, not raised
            if heartbeat is not None:
                heartbeat.stop()          # before the PLC link closes: leaves the bit at 0
            if opcua is not None:
                opcua.stop()
    finally:
        cell.close()
    return _report(summary, store, run_id, engine, heartbeat, supply)


def _opcua(args, engine, docs, cell_cfg, recipe, plan, plan_src: str):
    """``--opcua``: the run served to the line (controller/opcua/run_view.py), started; None without it."""
    if not args.opcua:
        return None
    from controller.opcua.run_view import serve_run
    from controller.opcua.security import OpcuaRefused
    from drivers.errors import ConfigError

    try:
        server = serve_run(args.opcua, args.opcua_users, engine, docs, cell_cfg, recipe, plan, plan_src, args.parts,
                           args.opcua_pki)
    except (OpcuaRefused, ConfigError) as e:     # the URL, or an endpoint refused for its security: bad input
        raise RunBadInput(f"{e if isinstance(e, ConfigError) else f'--opcua: {e}'}. Nothing was moved.") from None
    except OSError as e:                         # the port taken, the address not this host's
        raise RunRefused(f"--opcua: {e}. Nothing was moved.") from None
    _say(f"OPC UA on {server.url} (namespace urn:viper:station; read-only but Stop/Abort/Hold; "
         f"{server.security_text()})")
    return server


def _report(summary, store, run_id: str, engine, heartbeat, supply) -> int:
    """The run's summary (a fault that left the cell Aborted latched, heartbeat failures, the
    simulated truth); exit code 0 when every part was done, else 1."""
    from controller.sequencer.packml import State

    _say(summary.text())
    if getattr(store, "reconnects", 0):
        _say(f"results store: the connection was lost and made again {store.reconnects} time(s), each "
             f"between transactions (a write it cut short faults its part FAULT_STORE)")
    if summary.ended_by == "fault" and summary.state is State.ABORTED:
        if _latch(store, run_id, summary.error, engine, reason=summary.reason):
            _say("viper: the fault is latched: fix the cause, then start with `viper run ... --clear`",
                 file=sys.stderr)
        else:
            _say("viper: the fault is not latched (the store did not take it): fix the cause before the "
                 "next run; the part in progress was rejected", file=sys.stderr)
    if heartbeat is not None and heartbeat.failures:
        _say(f"PLC heartbeat: {heartbeat.failures} write(s) failed, {heartbeat.writes} succeeded",
             file=sys.stderr)
    if supply is not None:
        _truth_report(summary, supply)
    return 0 if summary.ended_by == "done" else 1


def _latch(store, run_id: str, fault, engine, reason: str | None = None) -> bool:
    """Latch a fault that left the machine Aborted (best effort: the store may be the fault);
    True when the store holds it."""
    from controller.sequencer.packml import State
    from controller.store import StoreError

    if engine.state is not State.ABORTED:
        return False
    code = getattr(fault, "code", None)
    try:
        store.latch_fault(run_id=run_id, reason=reason or getattr(fault, "reason", None) or str(fault),
                          code=code, device=getattr(fault, "device", "") or "")
    except StoreError as e:
        _say(f"viper: could not latch the fault in the store: {e}", file=sys.stderr)
        return False
    return True


def _wire_sim_cell(cell, cell_cfg, recipe, calibration, seed, args):
    """controller.run_setup.wire_sim_cell with ``args.parts`` and ``args.scale_sd`` (viper study)."""
    return wire_sim_cell(cell, cell_cfg, recipe, calibration, seed, args.parts, args.scale_sd,
                         start_joints=getattr(args, "start_joints", None))


def _truth_report(summary, supply):
    agree = 0
    false_accept = false_reject = 0
    n = 0
    for o in summary.outcomes:
        truth = all(supply.conforms(int(o.part_id)).values())
        passed = o.verdict == "pass"
        n += 1
        agree += truth == passed
        false_accept += passed and not truth
        false_reject += truth and not passed
    if n:
        _say(f"against the simulated truth: {agree}/{n} verdicts right, {false_accept} false accept(s), "
              f"{false_reject} false reject(s)")
