"""The station's OPC UA server (asyncua) on a thread and event loop of its own.

It drives the same :class:`controller.hmi.station.Station` as ``viper hmi``'s page: a method call
is :meth:`Station.command` (the PackML table's admission: an illegal command is refused naming
the state, here as the status code BadInvalidState with the station's words in the method's
``Message`` output and in ``LastCommandResult``) or :meth:`Station.select`. Nothing else reaches
the station: the server only reads it.

What the clients see is fed from the station's own sources, as the page is:
- the PackML machine's transitions (its listener) -> the state variables, in order, each one
  (a client subscribed with a queue sees Resetting, then Idle, ...);
- the document stream (a subscriber of the station's Dispatcher): ``start`` -> the current part
  id, ``stop`` -> the last result (per entity: length with EngineeringUnits mm, decision,
  P_conform) and the counters;
- every ``poll_s`` the station's snapshot: allowed commands, the order, the selection, and each
  new alarm as a fault event (time, device, code, text).
"""
from __future__ import annotations

import asyncio
import logging
import math
import threading
from concurrent.futures import Future
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from asyncua import Server, ua

from controller.opcua import machine_vision as MV
from controller.opcua import nodes as N
from controller.opcua.mapping import PACKML_NUMBER, vision_state
from controller.opcua.pki import Pki, load_into, policies
from controller.opcua.management import RecipeManagement, ResultManagement
from controller.opcua.security import (CALLER, StationRuleset, StationUsers, check_access, parse_endpoint)
from controller.sequencer.packml import State

log = logging.getLogger("controller.opcua")
STATUS = {409: ua.StatusCodes.BadInvalidState, 422: ua.StatusCodes.BadInvalidArgument,
          403: ua.StatusCodes.BadUserAccessDenied}
SELECT_TIMEOUT_S = 120.0
LINGER_S = 0.3              # at stop: time for the last notifications to be published


class OpcuaServer:
    """``with OpcuaServer(station, "opc.tcp://127.0.0.1:4840", users=...) as srv: ...``; or
    :meth:`start` / :meth:`stop`. ``users``: a controller.hmi.users.Users (None: anonymous, loopback
    only); ``config_dir``: the folder of recipes/ and plans/ SelectRecipe chooses from; ``pki``: a
    controller.opcua.pki.Pki (the server's certificate and trusted clients: encrypted channels;
    None: SecurityPolicy None only, which a non-loopback endpoint refuses)."""

    def __init__(self, station, url: str, *, users=None, audit=None, config_dir: str | Path | None = None,
                 poll_s: float = 0.1, pki: Pki | None = None):
        self.station, self.endpoint = station, parse_endpoint(url)
        check_access(self.endpoint, users, pki)              # OpcuaRefused before anything is served
        self.pki = pki
        self.users = StationUsers(users, self.endpoint.loopback)
        self.audit, self.poll_s = audit, poll_s
        self.config_dir = Path(config_dir) if config_dir is not None else None
        self.nodes: N.Nodes | None = None
        self.mv: MV.MachineVision | None = None
        self._jobs = 0
        self._job: str | None = None          # the 40100 job of the order running (ResultReady's JobId)
        self._job_pending: str | None = None  # a 40100 Start taken: its order's Starting is next
        self._plan_digest = ""                 # the part in progress's plan (its start document)
        self.jobs_by_result: dict[int, str] = {}   # inspection id -> the 40100 job it was measured in
        self._loop: asyncio.AbstractEventLoop | None = None
        self._queue: asyncio.Queue | None = None
        self._stopping: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self._written: dict[str, Any] = {}
        self._state: State = station.machine.state
        self._alarm_seen = 0
        self._selection: Any = None
        self._docs_token: int | None = None
        self._events: Any = None

    # ------------------------------------------------------------------ life
    def start(self, timeout_s: float = 60.0) -> "OpcuaServer":
        ready: Future = Future()
        self._thread = threading.Thread(target=self._serve, args=(ready,), name="viper-opcua", daemon=True)
        self._thread.start()
        try:
            ready.result(timeout=timeout_s)
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self, timeout_s: float = 15.0) -> None:
        loop, stopping, thread = self._loop, self._stopping, self._thread
        if thread is None:
            return
        if loop is not None and stopping is not None:
            try:
                loop.call_soon_threadsafe(stopping.set)
            except RuntimeError:              # the loop has ended already
                pass
        thread.join(timeout_s)
        self._thread = None

    def security_text(self) -> str:
        """What the endpoint offers, for the command's start line."""
        if self.pki is None:
            return "SecurityPolicy None"
        what = "None or " if self.endpoint.loopback else ""
        return f"SecurityPolicy {what}Basic256Sha256/Aes256Sha256RsaPss SignAndEncrypt, clients trusted in {self.pki.trusted}"

    def __enter__(self) -> "OpcuaServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _serve(self, ready: Future) -> None:
        try:
            asyncio.run(self._main(ready))
        except BaseException as e:
            if not ready.done():
                ready.set_exception(e)

    async def _main(self, ready: Future) -> None:
        logging.getLogger("asyncua").setLevel(logging.CRITICAL)     # its errors reach the caller or our log
        self._loop, self._queue, self._stopping = asyncio.get_running_loop(), asyncio.Queue(), asyncio.Event()
        server = Server(user_manager=self.users)
        await server.init()
        server.set_endpoint(self.endpoint.url)
        server.set_server_name(f"viper station {self.station.cell_cfg.name}")
        await server.set_application_uri(N.NAMESPACE)
        if self.pki is not None:
            await load_into(server, self.pki, N.NAMESPACE, self.endpoint.host)
        server.set_security_policy(policies(self.endpoint.loopback) if self.pki is not None
                                   else [ua.SecurityPolicyType.NoSecurity], permission_ruleset=StationRuleset())
        server.set_identity_tokens([ua.AnonymousIdentityToken, ua.UserNameIdentityToken]
                                   if self.endpoint.loopback else [ua.UserNameIdentityToken])
        self.nodes = await N.build(server, self._handler)
        self.mv = await MV.build(server, self.nodes.idx, self._mv_handler)
        for management in (RecipeManagement, ResultManagement):
            await management(self).build(server, self.mv, self.nodes.idx)
        self._events = await server.get_event_generator(self.nodes.fault_type, self.nodes.root)
        self._subscribe()
        try:
            await server.start()
            try:
                await self._write_state()
                await self._sync()
                ready.set_result(None)
                await self._run()
            finally:
                await server.stop()
        finally:
            self._unsubscribe()

    async def _run(self) -> None:
        assert self._stopping is not None and self._queue is not None
        pump = asyncio.create_task(self._pump())
        try:
            while not self._stopping.is_set():
                try:
                    await asyncio.wait_for(self._stopping.wait(), self.poll_s)
                except asyncio.TimeoutError:
                    await self._guarded(self._sync())
        finally:
            pump.cancel()
            await asyncio.gather(pump, return_exceptions=True)
            await self._flush()

    # ------------------------------------------------------------------ the station's sources
    def _subscribe(self) -> None:
        self.station.machine.subscribe(self._on_transition)
        if self.station.docs is not None:
            self._docs_token = self.station.docs.subscribe(self._on_document)

    def _unsubscribe(self) -> None:
        self.station.machine.unsubscribe(self._on_transition)
        if self._docs_token is not None:
            self.station.docs.unsubscribe(self._docs_token)
            self._docs_token = None

    def _push(self, item: tuple) -> None:
        """From the station's threads: hand ``item`` to the server's loop (a closed loop: dropped)."""
        loop, q = self._loop, self._queue
        if loop is None or q is None:
            return
        try:
            loop.call_soon_threadsafe(q.put_nowait, item)
        except RuntimeError:
            pass

    def _on_transition(self, tr) -> None:
        self._push(("transition", tr))

    def _on_document(self, doc: dict) -> None:
        if doc["type"] in ("start", "stop"):
            self._push((doc["type"], doc))

    async def _pump(self) -> None:
        assert self._queue is not None
        while True:
            await self._guarded(self._handle(*(await self._queue.get())))

    async def _guarded(self, work) -> None:
        """One update; a failure is logged and the server serves on (a display must not die)."""
        try:
            await work
        except Exception:
            log.exception("viper OPC UA server: an update failed")

    async def _handle(self, kind: str, item: Any) -> None:
        if kind == "transition":
            self._state = item.target
            if item.target == State.STARTING:       # an order starts: a 40100 job's, or one from elsewhere
                self._job, self._job_pending = self._job_pending, None
            await self._write_state(item.reason)
        elif kind == "refresh":
            await self._write_state()
        elif kind == "start":
            self._plan_digest = str(item.get("plan_digest") or "")
            await self._set("CurrentPartId", str(item["part_id"]), N.S)
        elif kind == "stop":
            await self._last_result(item)

    async def _flush(self) -> None:
        """At the end: what the station said last (a run's final state, its fault), then a moment
        for the subscriptions to publish it."""
        assert self._queue is not None
        while not self._queue.empty():
            await self._handle(*self._queue.get_nowait())
        await self._sync()
        await asyncio.sleep(LINGER_S)

    async def _set(self, key: str, value: Any, vt: ua.VariantType) -> None:
        """Write one variable if its value changed."""
        if key in self._written and self._written[key] == value:
            return
        assert self.nodes is not None
        self._written[key] = value
        await self.nodes.vars[key].write_value(ua.Variant(value, vt))

    async def _write_state(self, reason: str | None = None) -> None:
        st = self._state
        await self._set("PackMLState", str(st), N.S)
        await self._set("PackMLStateNumber", PACKML_NUMBER[st], N.I32)
        vision = vision_state(st, selected=self.station.engine is not None, order_parts=int(self.station.order["parts"]))
        if self._written.get("CurrentState") != vision and self.mv is not None:
            await MV.write_states(self.mv, vision)
        await self._set("CurrentState", vision, N.S)
        await self._set("StateReason", self.station.machine.reason if reason is None else reason, N.S)

    async def _last_result(self, doc: dict) -> None:
        assert self.nodes is not None
        when = datetime.fromtimestamp(doc["time"], timezone.utc).isoformat()
        values = {"PartId": (str(doc["part_id"]), N.S), "InspectionId": (int(doc["inspection_id"] or 0), N.I32),
                  "Verdict": (doc["verdict"], N.S), "ResultCode": (int(doc["code"]), N.I32),
                  "ResultCodeName": (doc["code_name"], N.S), "Reason": (doc["reason"] or "", N.S),
                  "CycleTimeS": (float(doc["cycle_time_s"] or 0.0), N.D), "Time": (when, N.S)}
        for name, ent in sorted(doc["entities"].items()):   # before the part id: a reader keyed on it sees them
            en = await N.entity_nodes(self.nodes, name)
            await en["LengthMm"].write_value(ua.Variant(_finite(ent["length_mm"]), N.D))
            await en["Decision"].write_value(ua.Variant(ent["decision"], N.S))
            await en["PConform"].write_value(ua.Variant(_finite(ent["p_conform"]), N.D))
            await en["Attempts"].write_value(ua.Variant(int(ent["attempts"]), N.I32))
        for name, (v, vt) in values.items():
            self._written.pop(f"LastResult.{name}", None)        # every part is a new value, even if equal
            await self._set(f"LastResult.{name}", v, vt)
        await self._set("CurrentPartId", "", N.S)
        await self._counters()
        if self.mv is not None:
            if self._job and doc["inspection_id"]:
                self.jobs_by_result[int(doc["inspection_id"])] = self._job
            await MV.result_ready(self.mv, doc, job=self._job or "", plan_digest=self._plan_digest,
                                  when=datetime.fromtimestamp(doc["time"], timezone.utc))

    async def _counters(self, snap: dict | None = None) -> None:
        c = (snap or self.station.live.snapshot())["counters"]
        await self._set("PartsProduced", int(c["parts"]), N.U32)
        await self._set("PartsPassed", int(c["passes"]), N.U32)
        await self._set("PartsRejected", int(c["rejects"]), N.U32)

    async def _sync(self) -> None:
        """What the station's snapshot says that no event carries."""
        st = self.station
        await self._set("AllowedCommands", st.allowed(), N.S)
        order = dict(st.order)
        await self._set("OrderParts", int(order["parts"]), N.U32)
        await self._set("OrderDone", int(order["done"]), N.U32)
        if st.selection is not self._selection:
            self._selection = sel = st.selection
            if sel is not None:
                d = sel.describe()
                await self._set("LoadedRecipe", d["recipe_name"], N.S)
                await self._set("LoadedRecipeFile", d["recipe"], N.S)
                await self._set("LoadedPlan", d["plan"], N.S)
                await self._set("Certified", bool(d["certified"]), N.B)
                assert self.nodes is not None
                for e in d["entities"]:
                    await N.entity_nodes(self.nodes, e)
            self._push(("refresh", None))            # the vision state depends on the selection
        await self._set("AvailableRecipes", self._choices("recipes"), N.S)
        await self._set("AvailablePlans", self._choices("plans"), N.S)
        snap = st.live.snapshot()
        await self._counters(snap)
        await self._alarms(snap["alarms"])

    def _choices(self, sub: str) -> list[str]:
        d = self.config_dir / sub if self.config_dir is not None else None
        return sorted(p.name for p in d.glob("*.yaml")) if d is not None and d.is_dir() else []

    async def _alarms(self, alarms: list[dict]) -> None:
        """Each alarm not yet sent (the snapshot lists the newest first) as a fault event."""
        for a in sorted((a for a in alarms if a["id"] > self._alarm_seen), key=lambda a: a["id"]):
            self._alarm_seen = a["id"]
            ev = self._events.event
            ev.Device, ev.Code, ev.AlarmId, ev.Severity = a["device"], a["code"], a["id"], 800
            await self._events.trigger(time_attr=datetime.fromtimestamp(a["time"], timezone.utc),
                                       message=f"{a['device']} {a['code']}: {a['text']}")

    # ------------------------------------------------------------------ methods
    def _handler(self, name: str):
        async def handler(parent, *args):
            try:
                return await self._call(name, [getattr(a, "Value", a) for a in args])
            except Exception as e:              # a bug: the caller is told, the server serves on
                log.exception("viper OPC UA server: %s failed", name)
                res, text = N.internal_error(name, e)
                res.OutputArguments = [ua.Variant(text, N.S)]
                return res
        return handler

    def _mv_handler(self, method: str):
        """An OPC 40100 method (machine_vision.METHODS) as the PackML command it maps to."""
        async def handler(parent, *args):
            try:
                return await self._mv_call(method)
            except Exception as e:              # a bug: the caller is told, the server serves on
                log.exception("viper OPC UA server: %s failed", method)
                res, text = N.internal_error(method, e)
                await self._set("LastCommandResult", text, N.S)   # 40100's methods have no text output
                return res
        return handler

    async def _mv_call(self, method: str) -> Any:
        """Outputs as OPC 40100 declares them: [JobId,] Error (0). A refusal is the Bad status
        alone (the method has no text output); its words are in LastCommandResult."""
        from controller.hmi.station import Refused

        command, parts = MV.packml_command(method, str(self.station.machine.state))
        label = f"{method} ({command})"
        user = CALLER.get()
        role = self.users.role(user)
        who = (user.name if user is not None else None) or "?"
        try:
            if role is None:
                raise Refused(403, f"{method} refused: user {who} (role none) may not {method}")
            outcome = self.station.command(command, f"OPC UA {who} ({method})", parts)
        except Refused as e:
            res = await self._refuse(label, who, role, e)
            res.OutputArguments = []
            return res
        out = [ua.Variant(0, ua.VariantType.Int32)]
        if command == "Start":       # before any await: the order's Starting is queued behind this call
            self._jobs += 1
            self._job_pending = job = f"{self.station.cell_cfg.name}-{self._jobs}"
            out.insert(0, ua.Variant(MV.job_id(job), ua.VariantType.ExtensionObject))
        await self._set("LastCommandResult", f"{label}: {outcome}", N.S)
        self._audit(who, role, command, outcome, method=method)
        return out

    async def _call(self, name: str, args: list) -> Any:
        from controller.hmi.station import Refused

        user = CALLER.get()
        role = self.users.role(user)
        who = (user.name if user is not None else None) or "?"
        if role is None or (name == "SelectRecipe" and role != "engineer"):
            return await self._refuse(name, who, role, Refused(403, f"{name} refused: user {who} "
                                                                     f"(role {role or 'none'}) may not {name}"))
        try:
            if name == "SelectRecipe":
                outcome = await self._select(args, who)
            else:
                parts = int(args[0]) if name == "Start" and args else None
                outcome = self.station.command(name, f"OPC UA {who}", parts)
        except Refused as e:
            return await self._refuse(name, who, role, e)
        await self._set("LastCommandResult", f"{name}: {outcome}", N.S)
        self._audit(who, role, name, outcome)
        return [ua.Variant(outcome, N.S)]

    async def _select(self, args: list, who: str) -> str:
        from controller.hmi.station import Refused

        recipe = str(args[0]) if args else ""
        plan = str(args[1]) if len(args) > 1 and args[1] else recipe
        if self.config_dir is None:
            raise Refused(409, f"SelectRecipe refused in state {self.station.machine.state}: this server has "
                               f"no recipes to choose from")
        paths = []
        for sub, name in (("recipes", recipe), ("plans", plan)):
            name = name if name.endswith(".yaml") else f"{name}.yaml"
            if Path(name).name != name or not (self.config_dir / sub / name).is_file():
                raise Refused(422, f"SelectRecipe: no {sub[:-1]} {name!r} in {self.config_dir / sub} "
                                   f"(known: {', '.join(self._choices(sub)) or 'none'})")
            paths.append(str(self.config_dir / sub / name))
        fut = await asyncio.to_thread(self.station.select, paths[0], paths[1], f"OPC UA {who}")
        await asyncio.wait_for(asyncio.wrap_future(fut), SELECT_TIMEOUT_S)
        await self._sync()
        return "selected"

    async def _refuse(self, name: str, who: str, role: str | None, e) -> ua.CallMethodResult:
        res = ua.CallMethodResult()
        res.StatusCode = ua.StatusCode(ua.UInt32(STATUS.get(e.status, ua.StatusCodes.BadInvalidArgument)))
        res.OutputArguments = [ua.Variant(e.message, N.S)]
        await self._set("LastCommandResult", f"{name} refused: {e.message}", N.S)
        self._audit(who, role or "", name, "refused", message=e.message)
        return res

    def _audit(self, who: str, role: str, command: str, outcome: str, **detail) -> None:
        if self.audit is not None:
            self.audit.write(user=who, role=role, action="command" if command != "SelectRecipe" else "select",
                             outcome=outcome, command=command, via="opcua", state=str(self.station.machine.state),
                             **detail)

    @property
    def url(self) -> str:
        return self.endpoint.url


def _finite(x) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return float("nan")
    return v if math.isfinite(v) else float("nan")
