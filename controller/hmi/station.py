"""The operator's station behind ``viper hmi``: one cell, one RunEngine, one results store,
driven by commands from the page.

It builds what ``viper run`` builds, with the same functions (controller/run_setup.py:
gate_plan, build_run_cell; controller/sequencer/cycle.py:run_parts on a RunEngine), and
attaches the page to the same document stream (:class:`controller.hmi.live.LiveState`
is a subscriber of the run's Dispatcher; the store is its recorder).

Threads. A worker thread owns the store (opened there, with the run's lease for the life
of the station) and performs every job in order: a selection (build the cell for the
recipe), a PackML command (Reset, Clear, Stop, Abort outside a run: engine.command) and
a production order (Start, Unhold, Unsuspend: the command, then run_parts). While parts
run, Stop / Abort / Hold / Suspend are requests to the engine (RunEngine.request:
thread-safe; Stop and Abort at the next plan message, Hold and Suspend between parts).
Nothing a browser does (or fails to do: a closed tab) reaches the worker but these jobs.

Admission (:meth:`Station.command`): a command the PackML table does not accept in the
current state is refused (:class:`Refused`, HTTP 409) naming the state, as is anything
while another command is being carried out (but Stop and Abort).
"""
from __future__ import annotations

import queue
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from controller.hmi.images import LastImages, SettingGeometry
from controller.hmi.live import LiveState
from controller.sequencer.packml import Command, IllegalCommand, PackMLMachine, State, allowed_commands

RUN_COMMANDS = (Command.START, Command.UNHOLD, Command.UNSUSPEND)
REQUESTS = (Command.STOP, Command.ABORT, Command.HOLD, Command.SUSPEND)
SELECT_STATES = (State.STOPPED, State.COMPLETE, State.ABORTED)
MAX_ORDER = 10_000
FEED_PARTS = 100_000          # the simulated PLC's supply: production orders draw from it


def _local_dir(db: str) -> Path:
    """Where files beside the store go: the SQLite file's folder; results/ for a server database
    (as ``viper run``)."""
    from controller.store.backends import SqliteBackend, backend_for

    backend = backend_for(db, timeout_s=1.0, cell=None)
    return backend.path.parent if isinstance(backend, SqliteBackend) else Path("results")


class Refused(Exception):
    """A request the station refuses: ``status`` (HTTP), ``message``, and for a selection
    that failed validation the ``file``, ``field`` and ``reason``."""

    def __init__(self, status: int, message: str, **detail):
        super().__init__(message)
        self.status, self.message, self.detail = status, message, detail


@dataclass
class Selection:
    recipe_file: str
    plan_file: str
    recipe: Any
    plan: Any
    warnings: tuple[str, ...] = ()    # the plan gates' (controller/run_setup.py plan_gates): shown on the page

    def describe(self) -> dict:
        cap = (self.plan.model or {}).get("capability") or {}
        predicted = {k: cap.get(k) for k in ("false_reject_rate", "false_accept_rate", "p_conforming")}
        return {"recipe": Path(self.recipe_file).name, "plan": Path(self.plan_file).name,
                "recipe_name": self.recipe.name, "settings": len(self.plan.settings),
                "certified": bool(self.plan.certified), "entities": [e.name for e in self.recipe.entities],
                "predicted": predicted if any(v is not None for v in predicted.values()) else None,
                "warnings": list(self.warnings)}


class Station:
    def __init__(self, cell_file: str, db: str, *, image_policy: str = "failures",
                 feed_parts: int = FEED_PARTS, say: Callable[[str], None] = print, image_dir: str | None = None):
        from controller.run_setup import new_run_id
        from drivers.cell_config import load_cell_config

        self.cell_file = cell_file
        self.cell_cfg = load_cell_config(cell_file)          # bad cell: ConfigError before the server starts
        self.db, self.image_policy, self.feed_parts, self.say = db, image_policy, feed_parts, say
        self.run_id = new_run_id()
        self.live = LiveState()
        self.images = LastImages()
        self.image_dir = Path(image_dir) if image_dir is not None else _local_dir(db) / "images"
        self.geometry: Any = None         # the selection's SettingGeometry (the page's drawings)
        self.machine = PackMLMachine()
        self.docs: Any = None
        self.store: Any = None
        self.selection: Selection | None = None
        self.engine: Any = None
        self._built: Any = None
        self._heartbeat: Any = None
        self.running = False              # a production order is in run_parts
        self.order = {"parts": 0, "done": 0}
        self.requested: list[str] = []    # Stop/Abort/Hold/Suspend asked of the running engine
        self._pending: list[list[str]] = []   # commands admitted and not yet carried out, in order
        self._run_base: int | None = None  # the live part count when run_parts began
        self._lock = threading.Lock()
        self._closing = False
        self._jobs: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ life
    def start(self, timeout_s: float = 30.0) -> None:
        """Open the store (its lease: another run on it is refused here, naming the owner)."""
        ready: Future = Future()
        self._thread = threading.Thread(target=self._work, args=(ready,), name="viper-hmi-station", daemon=True)
        self._thread.start()
        ready.result(timeout=timeout_s)

    def close(self, timeout_s: float = 60.0) -> None:
        """Stop a run in progress (the part in progress rejected STOPPED_OPERATOR, as Ctrl-C in
        ``viper run``), close the devices and the store."""
        if self._thread is None:
            return
        self._closing = True              # jobs still queued are dropped
        if self.running and self.engine is not None:
            self.engine.request(Command.STOP)
        self._jobs.put(None)
        self._thread.join(timeout_s)
        self._thread = None

    def _work(self, ready: Future) -> None:
        try:
            self._open()
        except BaseException as e:
            ready.set_exception(e)
            return
        ready.set_result(None)
        try:
            while True:
                job = self._jobs.get()
                if job is None:
                    return
                fn, fut, token = job
                try:
                    if self._closing:
                        fut.cancel()
                        continue
                    fut.set_result(fn())
                except Exception as e:         # a bug: shown to the operator, the station lives on
                    self.live.alarm("station", "FAULT_INTERNAL", f"{type(e).__name__}: {e}")
                    fut.set_exception(e)
                finally:
                    self._done(token)
        finally:
            self._close_cell()
            self.store.close()

    def _open(self) -> None:
        from controller.lease import LeaseHeld
        from controller.run_setup import latch_text
        from controller.sequencer.documents import Dispatcher
        from controller.store import ResultsStore

        store = ResultsStore(self.db, image_dir=str(self.image_dir), image_policy=self.image_policy,
                             cell=self.cell_cfg.name)
        try:
            store.acquire_lease(self.run_id, on_lost=lambda why: self.live.alarm(
                "store", "FAULT_STORE", f"{self.db}: the station lost its results-store lease ({why})"))
        except LeaseHeld as e:
            store.close()
            raise Refused(409, f"{e}. Nothing was started.") from None
        self.store = store
        latched = store.latched_fault()
        self.machine = PackMLMachine(State.ABORTED if latched else State.STOPPED)
        self.machine.subscribe(self.live.on_transition)
        if latched:
            self.live.alarm(latched.get("device") or "cell", latched.get("code_name") or "LATCHED",
                            f"latched: {latch_text(latched)}; fix the cause, then Clear")
        self.docs = Dispatcher()
        self.docs.subscribe(self.images)      # before the page's view: its bump finds the new frame
        self.docs.subscribe(self.live)

    def _submit(self, fn: Callable[[], Any], token: list[str] | None = None) -> Future:
        fut: Future = Future()
        self._jobs.put((fn, fut, token))
        return fut

    def _admit(self, name: str) -> list[str]:
        """Note an admitted command (under the lock) -> its token, until :meth:`_done`."""
        token = [name]
        self._pending.append(token)
        return token

    def _done(self, token: list[str] | None) -> None:
        with self._lock:
            if any(t is token for t in self._pending):
                self._pending = [t for t in self._pending if t is not token]
        self.live.changed()

    @property
    def _busy(self) -> str | None:
        """The command being carried out (the oldest admitted and not done), if any."""
        return self._pending[0][0] if self._pending else None

    # ------------------------------------------------------------------ selection
    def select(self, recipe_file: str, plan_file: str, user: str) -> Future:
        """Validate the recipe and the plan as ``viper run --plan`` does (nothing built when it
        fails: Refused 422 with file, field and reason), then build the cell for them."""
        from controller.plan_model import Plan
        from controller.recipe import load_recipe
        from controller.run_setup import check_run_sensor, plan_gates
        from drivers.errors import ConfigError

        with self._lock:
            self._admit_selection()
            try:
                recipe = load_recipe(recipe_file)
                check_run_sensor(recipe, self.cell_cfg)     # as viper run: a recipe this sensor can run
                plan, warnings = plan_gates(Plan.load(plan_file), plan_file, recipe, self.cell_cfg)
            except ConfigError as e:
                raise Refused(422, str(e), file=e.file, field=e.field, reason=e.reason) from None
            except (ValueError, OSError) as e:
                raise Refused(422, str(e), file=plan_file, field="", reason=str(e)) from None
            sel = Selection(recipe_file, plan_file, recipe, plan, tuple(warnings))
            for w in warnings:           # the server's log too, as viper run prints them
                self.say(f"viper hmi: {w}")
            token = self._admit("selection")
        return self._submit(lambda: self._apply(sel), token)

    def _admit_selection(self) -> None:
        st = self.machine.state
        if self.running or self._busy:
            raise Refused(409, f"selection refused: {self._busy or 'a run'} in progress (state {st})")
        if st not in SELECT_STATES:
            raise Refused(409, f"selection refused in state {st}: select in "
                               f"{', '.join(str(s) for s in SELECT_STATES)} (Stop first)")

    def _apply(self, sel: Selection) -> None:
        from controller.run_setup import build_run_cell
        from controller.sequencer.engine import RunEngine
        from controller.sequencer.heartbeat import Heartbeat

        self._close_cell()
        built = build_run_cell(self.cell_cfg, sel.recipe, seed=sel.recipe.planner.seed, parts=self.feed_parts,
                               plan=sel.plan)
        self._built = built
        self.engine = RunEngine(built.cell, measure=built.measure, machine=self.machine)
        self._heartbeat = Heartbeat.for_cell(built.cell, on_error=lambda text: self.live.alarm("plc", "FAULT_PLC",
                                                                                                text))
        if self._heartbeat is not None:
            self._heartbeat.start()                # writes once Reset has connected the PLC
        self.selection = sel
        self.geometry = SettingGeometry(sel.plan, sel.recipe, self.cell_cfg)
        self.images.set_geometry(self.geometry)
        self.live.set_plan(sel.plan, truth=built.supply.conforms if built.supply is not None else None)

    def _close_cell(self) -> None:
        if self._heartbeat is not None:
            self._heartbeat.stop()
            self._heartbeat = None
        if self._built is not None:
            self._built.cell.close()
            self._built, self.engine = None, None

    # ------------------------------------------------------------------ commands
    def allowed(self) -> list[str]:
        """The commands a button may offer now: the PackML table's, with a cell, and only Stop
        and Abort while another command is being carried out."""
        if self.engine is None:
            return []
        cmds = allowed_commands(self.machine.state)
        if self._busy:
            keep = (Command.STOP, Command.ABORT) if self._busy in RUN_COMMANDS else (Command.ABORT,)
            cmds = [c for c in cmds if c in keep]
        return [str(c) for c in cmds]

    def command(self, name: str, user: str, parts: int | None = None) -> str:
        """Admit one operator command -> ``accepted`` (a job), ``requested`` (asked of the running
        engine); Refused 409 naming the state, 422 for a bad command or part count."""
        try:
            cmd = Command(name)
        except ValueError:
            raise Refused(422, f"unknown command {name!r} (known: {', '.join(str(c) for c in Command)})") from None
        with self._lock:
            st = self.machine.state
            if not self.machine.can(cmd):
                raise Refused(409, str(IllegalCommand(cmd, st)), state=str(st))
            if self.engine is None:
                raise Refused(409, f"command {cmd} refused in state {st}: no recipe and plan selected", state=str(st))
            if cmd in (Command.STOP, Command.ABORT) and (self.running or self._busy in RUN_COMMANDS):
                return self._request(cmd)
            if self.running and st is State.EXECUTE and cmd in REQUESTS:
                return self._request(cmd)
            if self._busy and cmd is not Command.ABORT:
                raise Refused(409, f"command {cmd} refused in state {st}: {self._busy} in progress", state=str(st))
            if cmd is Command.START:
                if parts is None or not (1 <= int(parts) <= MAX_ORDER):
                    raise Refused(422, f"parts: a production order of 1..{MAX_ORDER} parts, got {parts!r}")
                self.order = {"parts": int(parts), "done": 0}
            token = self._admit(str(cmd))
        job = (lambda: self._run(cmd, user, token)) if cmd in RUN_COMMANDS else (lambda: self._do(cmd, user))
        self._submit(job, token)
        self.live.changed()
        return "accepted"

    def _request(self, cmd: Command) -> str:
        self.engine.request(cmd)
        self.requested.append(str(cmd))
        self.live.changed()
        return "requested"

    def _do(self, cmd: Command, user: str) -> None:
        """A PackML command outside a run (engine.command: Reset and Clear connect the devices)."""
        from controller.run_setup import latch_text
        from controller.sequencer.messages import StepFault

        try:
            self.engine.command(cmd, f"operator {cmd} ({user})")
        except StepFault as f:
            self._fault(f)
            return
        except IllegalCommand as e:       # the state moved since admission (a run ended)
            self.live.alarm("station", "REFUSED", str(e))
            return
        if cmd is Command.CLEAR:
            cleared = self.store.clear_fault(run_id=self.run_id)
            if cleared:
                self.say("cleared: " + "; ".join(latch_text(f) for f in cleared))

    def _run(self, first: Command, user: str, token: list[str]) -> None:
        """Start / Unhold / Unsuspend, then run the rest of the production order."""
        from controller.sequencer.cycle import run_parts
        from controller.sequencer.messages import StepFault

        sel, built, eng = self.selection, self._built, self.engine
        assert sel is not None and built is not None and eng is not None
        self.running, self.requested = True, []
        summary = None
        try:
            try:
                eng.command(first, f"operator {first} ({user})")
            except StepFault as f:
                self._fault(f)
                return
            self._done(token)                      # in Execute: Hold, Suspend, Stop, Abort may come
            left = self.order["parts"] - self.order["done"]
            self._run_base = self.live.counters["parts"]
            summary = run_parts(built.cell, sel.plan, sel.recipe, self.store, built.measure, left,
                                config=built.config, engine=eng, run_id=self.run_id, docs=self.docs)
        finally:
            with self._lock:
                if summary is not None:
                    self.order["done"] += len(summary.outcomes)
                self.running, self._run_base = False, None
        self._after_run(summary, user)

    def _after_run(self, summary, user: str) -> None:
        if summary.ended_by == "fault":
            self._fault(summary.error, reason=summary.reason)
        elif summary.ended_by == "starved":
            self.live.alarm("plc", "STARVED", summary.reason)
        late = [Command(c) for c in self.requested if c in ("Stop", "Abort")]
        self.requested = []
        for cmd in late[-1:]:                      # asked for as the run ended between parts
            if self.machine.can(cmd):
                self._do(cmd, user)

    def _fault(self, fault, reason: str | None = None) -> None:
        """An alarm for the fault; latched in the store when it left the cell Aborted (as viper run)."""
        from controller.store import StoreError

        code = getattr(fault, "code", None)
        device = getattr(fault, "device", "") or "cell"
        text = reason or getattr(fault, "reason", None) or str(fault)
        self.live.alarm(device, code.name if code is not None else type(fault).__name__, text)
        if self.machine.state is State.ABORTED:
            try:
                self.store.latch_fault(run_id=self.run_id, reason=text, code=code, device=device)
            except StoreError as e:
                self.live.alarm("store", "FAULT_STORE", f"could not latch the fault: {e}")

    # ------------------------------------------------------------------ the page
    def snapshot(self) -> dict:
        with self._lock:
            snap = self.live.snapshot()
            order, base = dict(self.order), self._run_base
        if base is not None:                       # parts done in run_parts so far
            order["done"] += snap["counters"]["parts"] - base
        st = self.machine.state
        snap.update({"state": str(st), "reason": self.machine.reason, "allowed": self.allowed(),
                     "running": self.running, "busy": self._busy, "requested": list(self.requested),
                     "order": order, "run_id": self.run_id, "cell": self.cell_cfg.name,
                     "selection": self.selection.describe() if self.selection else None,
                     "images": self.images.describe(),
                     "can_select": self.engine is None or (st in SELECT_STATES and not self.running
                                                           and not self._busy),
                     "time": time.time()})
        return snap
