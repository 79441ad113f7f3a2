"""The station's OPC UA server (controller/opcua/) with asyncua's own client against a real server
on a free loopback port, driving the HMI's Station on the simulated cell (config/cells/sim.yaml)
and the example plan (config/plans/stepped_block.yaml): the address space, the PackML table's
refusals as BadInvalidState naming the state, a production order seen through subscriptions
and against the results store, a robot fault as an event with the state Error, and who may
connect (anonymous on loopback only)."""
from __future__ import annotations

import asyncio
import socket
import time
from pathlib import Path

import pytest
from asyncua import Client, ua

from controller.cli.defaults import cell_path
from controller.hmi.station import Station
from controller.hmi.users import Users
from controller.opcua.mapping import VISION_STATE, vision_state
from controller.opcua.pki import Pki
from controller.opcua.security import OpcuaRefused, check_access, is_loopback, parse_endpoint
from controller.opcua.server import OpcuaServer
from controller.sequencer.packml import State
from controller.store import ResultsStore
from common.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
NS = "urn:viper:station"
ENG = ("erik", "engineer-pw-1")
# asyncua's client probes the server's state every watchdog_intervall with that as the probe's
# timeout (1 s by default) and drops the connection when a probe is late: on a loaded 2-core
# machine a server busy loading a plan in the station's thread answers later than that
WATCHDOG_S = 30.0
OP = ("olga", "operator-pw-1")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Station_:
    """A station and its OPC UA server, both closed at the end."""

    def __init__(self, tmp_path: Path, users: Users | None = None, pki: Pki | None = None):
        self.db = tmp_path / "viper.db"
        self.pki = pki
        self.station = Station(cell_path(None), str(self.db))
        self.url = f"opc.tcp://127.0.0.1:{free_port()}"
        self.users = users
        self.server: OpcuaServer | None = None

    def __enter__(self):
        self.station.start()
        try:
            self.server = OpcuaServer(self.station, self.url, users=self.users, config_dir=CONFIG,
                                      pki=self.pki).start()
        except BaseException:
            self.station.close()
            raise
        return self

    def __exit__(self, *exc):
        try:
            if self.server is not None:
                self.server.stop()
        finally:
            self.station.close()

    def select(self) -> None:
        self.station.select(str(CONFIG / "recipes/stepped_block.yaml"), str(CONFIG / "plans/stepped_block.yaml"),
                            "test").result(timeout=60)


class Recorder:
    """asyncua subscription handler: every data change and event, in arrival order."""

    def __init__(self) -> None:
        self.changes: list[tuple[str, object]] = []
        self.events: list = []

    def datachange_notification(self, node, val, data) -> None:
        self.changes.append((node.nodeid.Identifier, val))

    def event_notification(self, event) -> None:
        self.events.append(event)

    def values(self, suffix: str) -> list:
        return [v for k, v in self.changes if k.endswith(suffix)]


def node(client: Client, idx: int, path: str):
    return client.get_node(ua.NodeId(f"VisionSystem.{path}", idx))


async def wait_for(read, pred, timeout_s: float = 120.0, what: str = ""):
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        last = await read()
        if pred(last):
            return last
        await asyncio.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}; last value {last!r}")


async def call_raw(client: Client, idx: int, obj: str, method: str, *args) -> ua.CallMethodResult:
    """A method call without the client's status check: the status and the Message output."""
    req = ua.CallMethodRequest(ObjectId=ua.NodeId(f"VisionSystem.{obj}", idx),
                               MethodId=ua.NodeId(f"VisionSystem.{obj}.{method}", idx),
                               InputArguments=[ua.Variant(a, ua.VariantType.UInt32 if isinstance(a, int)
                                                          else ua.VariantType.String) for a in args])
    return (await client.uaclient.call([req]))[0]


def state_of(client, idx):
    sm = node(client, idx, "VisionStateMachine.PackMLState")
    return sm.read_value


# ---------------------------------------------------------------------- no server
async def reset_to_idle(c, idx, sm):
    """Call Reset; wait for Idle and for Start to be allowed. -> Reset's result."""
    res = await sm.call_method(f"{idx}:Reset")
    await wait_for(state_of(c, idx), lambda v: v == "Idle", 60, "Idle")
    await wait_for(node(c, idx, "VisionStateMachine.AllowedCommands").read_value,
                   lambda v: "Start" in v, 10, "Start allowed")
    return res


def test_every_packml_state_has_a_vision_state():
    assert set(VISION_STATE) == set(State)
    assert vision_state(State.EXECUTE, selected=True, order_parts=1) == "SingleExecution"
    assert vision_state(State.EXECUTE, selected=True, order_parts=5) == "ContinuousExecution"
    assert vision_state(State.IDLE, selected=False, order_parts=0) == "Preoperational"
    assert vision_state(State.ABORTED, selected=True, order_parts=0) == "Error"


def test_endpoint_and_access_rules(tmp_path):
    assert parse_endpoint("opc.tcp://127.0.0.1:4841").loopback
    assert parse_endpoint("opc.tcp://localhost:4840/viper").port == 4840
    assert is_loopback("::1") and is_loopback("127.0.0.2")
    assert not is_loopback("0.0.0.0") and not is_loopback("plant-host") and not is_loopback("192.0.2.7")
    for bad in ("http://127.0.0.1:4840", "opc.tcp://:4840", "opc.tcp://127.0.0.1:99999"):
        with pytest.raises(ConfigError) as e:
            parse_endpoint(bad)
        assert e.value.file == "--opcua" and e.value.field == "url"
    check_access(parse_endpoint("opc.tcp://127.0.0.1:4840"), None)     # loopback: anonymous is fine
    users = Users(tmp_path / "users.json")
    with pytest.raises(OpcuaRefused, match="not a loopback address, and no users"):
        check_access(parse_endpoint("opc.tcp://0.0.0.0:4840"), users)
    users.add(*OP[:1], "operator", OP[1])
    with pytest.raises(OpcuaRefused, match="no certificate folder"):        # users, but in clear: refused
        check_access(parse_endpoint("opc.tcp://0.0.0.0:4840"), users)
    check_access(parse_endpoint("opc.tcp://0.0.0.0:4840"), users, Pki(tmp_path / "pki"))


def test_non_loopback_endpoint_without_users_does_not_start(tmp_path):
    station = Station(cell_path(None), str(tmp_path / "viper.db"))     # not even started: refused first
    with pytest.raises(OpcuaRefused, match="0.0.0.0.*no users"):
        OpcuaServer(station, f"opc.tcp://0.0.0.0:{free_port()}", users=Users(tmp_path / "none.json"))


# ---------------------------------------------------------------------- a real server
def test_browse_and_refusals_name_the_state(tmp_path):
    users = Users(tmp_path / "users.json")
    users.add(ENG[0], "engineer", ENG[1])
    with Station_(tmp_path, users) as st:
        async def go():
            async with Client(st.url, timeout=10, watchdog_intervall=WATCHDOG_S) as c:
                idx = await c.get_namespace_index(NS)
                root = c.get_node(ua.NodeId("VisionSystem", idx))
                kids = {(await k.read_browse_name()).Name for k in await root.get_children()}
                assert kids == {"VisionStateMachine", "RecipeManagement", "ResultManagement"}
                sm = node(c, idx, "VisionStateMachine")
                names = {(await k.read_browse_name()).Name for k in await sm.get_children()}
                assert {"Start", "Stop", "Hold", "Unhold", "Suspend", "Unsuspend", "Reset", "Clear", "Abort",
                        "CurrentState", "PackMLState", "Mode"} <= names
                assert await node(c, idx, "VisionStateMachine.CurrentState").read_value() == "Preoperational"
                assert await node(c, idx, "VisionStateMachine.PackMLState").read_value() == "Stopped"
                assert await node(c, idx, "VisionStateMachine.PackMLStateNumber").read_value() == 2
                with pytest.raises(ua.UaStatusCodeError):                 # clients only read
                    await node(c, idx, "VisionStateMachine.PackMLState").write_value("Execute")
                assert await node(c, idx, "VisionStateMachine.PackMLState").read_value() == "Stopped"
                r = await call_raw(c, idx, "VisionStateMachine", "Unhold")
                assert r.StatusCode.value == ua.StatusCodes.BadInvalidState
                assert r.OutputArguments[0].Value == \
                    "command Unhold refused in state Stopped (accepted there: Abort, Reset)"
                with pytest.raises(ua.uaerrors.BadInvalidState):          # a client's ordinary call
                    await sm.call_method(f"{idx}:Reset")
                last = await node(c, idx, "VisionStateMachine.LastCommandResult").read_value()
                assert "Reset refused" in last and "state Stopped" in last and "no recipe" in last
                r = await call_raw(c, idx, "RecipeManagement", "SelectRecipe", "stepped_block", "")
                assert r.StatusCode.value == ua.StatusCodes.BadUserAccessDenied   # anonymous: an operator
                assert st.station.selection is None
            bad = Client(st.url, timeout=10, watchdog_intervall=WATCHDOG_S)
            bad.set_user(ENG[0])
            bad.set_password("wrong-password")
            with pytest.raises(ua.UaError):
                await bad.connect()
            c = Client(st.url, timeout=60, watchdog_intervall=WATCHDOG_S)          # SelectRecipe loads and checks the plan: seconds under load
            c.set_user(ENG[0])
            c.set_password(ENG[1])
            async with c:
                idx = await c.get_namespace_index(NS)
                r = await call_raw(c, idx, "RecipeManagement", "SelectRecipe", "no_such", "")
                assert r.StatusCode.value == ua.StatusCodes.BadInvalidArgument
                assert "no recipe 'no_such.yaml'" in r.OutputArguments[0].Value
                assert "stepped_block.yaml" in r.OutputArguments[0].Value     # the known recipes are named
                r = await call_raw(c, idx, "RecipeManagement", "SelectRecipe", "pocket_block", "stepped_block")
                assert r.StatusCode.value == ua.StatusCodes.BadInvalidArgument
                assert "recipe_digest" in r.OutputArguments[0].Value
                rm = node(c, idx, "RecipeManagement")
                assert await rm.call_method(f"{idx}:SelectRecipe", "stepped_block.yaml", "") == "selected"
                assert await node(c, idx, "RecipeManagement.LoadedRecipe").read_value() == \
                    st.station.selection.recipe.name
                assert await node(c, idx, "RecipeManagement.LoadedPlan").read_value() == "stepped_block.yaml"
                allowed = node(c, idx, "VisionStateMachine.AllowedCommands")
                await wait_for(allowed.read_value, lambda v: v == ["Abort", "Reset"], 10, "the allowed commands")
                ents = node(c, idx, "ResultManagement.LastResult.Entities")
                shown = sorted([(await k.read_browse_name()).Name for k in await ents.get_children()])
                assert shown == sorted(e.name for e in st.station.selection.recipe.entities)
        asyncio.run(asyncio.wait_for(go(), 120))


def test_production_order_through_subscriptions_matches_the_store(tmp_path):
    with Station_(tmp_path) as st:
        st.select()

        async def go():
            async with Client(st.url, timeout=10, watchdog_intervall=WATCHDOG_S) as c:
                idx = await c.get_namespace_index(NS)
                rec = Recorder()
                sub = await c.create_subscription(20, rec)
                watched = [node(c, idx, f"VisionStateMachine.{v}") for v in ("PackMLState", "CurrentState")]
                await sub.subscribe_data_change(watched, queuesize=100)
                produced = node(c, idx, "ResultManagement.PartsProduced")
                assert await produced.read_value() == 0
                sm = node(c, idx, "VisionStateMachine")
                assert await reset_to_idle(c, idx, sm) == "accepted"
                assert await sm.call_method(f"{idx}:Start", ua.Variant(2, ua.VariantType.UInt32)) == "accepted"
                await wait_for(state_of(c, idx), lambda v: v == "Complete", 240, "Complete")
                await wait_for(produced.read_value, lambda v: v == 2, 10, "two parts produced")
                await asyncio.sleep(0.3)                                  # the last notifications
                await sub.delete()
                last = {k: await node(c, idx, f"ResultManagement.LastResult.{k}").read_value()
                        for k in ("PartId", "InspectionId", "Verdict", "ResultCode", "ResultCodeName")}
                rejected = await node(c, idx, "ResultManagement.PartsRejected").read_value()
                ents = {}
                for e in st.station.selection.recipe.entities:
                    base = f"ResultManagement.LastResult.Entities.{e.name}"
                    length = node(c, idx, f"{base}.LengthMm")
                    eu = await (await length.get_child("0:EngineeringUnits")).read_value()
                    assert eu.UnitId == 5066068 and eu.DisplayName.Text == "mm"
                    ents[e.name] = (await length.read_value(), await node(c, idx, f"{base}.Decision").read_value())
                return rec, last, rejected, ents
        rec, last, rejected, ents = asyncio.run(asyncio.wait_for(go(), 300))
    assert rec.values("PackMLState") == ["Stopped", "Resetting", "Idle", "Starting", "Execute", "Completing",
                                         "Complete"]
    vision = rec.values("CurrentState")
    assert vision == ["Preoperational", "Ready", "ContinuousExecution", "Preoperational"]
    store = ResultsStore(st.db)
    try:
        rows = store.parts()
        looks = store.measurements(part_row=rows[-1]["id"])
    finally:
        store.close()
    assert len(rows) == 2 and rejected == sum(r["verdict"] != "pass" for r in rows)
    r = rows[-1]
    assert last == {"PartId": r["part_id"], "InspectionId": r["id"], "Verdict": r["verdict"],
                    "ResultCode": r["result_code"], "ResultCodeName": r["result_name"]}
    final = {m["entity"]: (m["length_mm"], m["final_decision"] or m["decision"]) for m in looks if m["final"]}
    assert set(final) == set(ents)
    for name, (length, decision) in ents.items():
        assert length == pytest.approx(final[name][0], abs=1e-9) and decision == final[name][1], name


def test_a_robot_fault_raises_an_event_and_the_state_goes_to_error(tmp_path):
    with Station_(tmp_path) as st:
        st.select()

        async def go():
            async with Client(st.url, timeout=10, watchdog_intervall=WATCHDOG_S) as c:
                idx = await c.get_namespace_index(NS)
                rec = Recorder()
                sub = await c.create_subscription(20, rec)
                etype = await c.nodes.base_event_type.get_child(f"{idx}:ViperFaultEventType")
                await sub.subscribe_events(c.get_node(ua.NodeId("VisionSystem", idx)), etype)
                sm = node(c, idx, "VisionStateMachine")
                await reset_to_idle(c, idx, sm)
                await sm.call_method(f"{idx}:Start", ua.Variant(3, ua.VariantType.UInt32))
                await wait_for(node(c, idx, "ResultManagement.CurrentPartId").read_value, bool, 120, "a part")
                st.station.engine.cell.robot.inject_fault("protective_stop")   # the next move stops part-way
                await wait_for(state_of(c, idx), lambda v: v == "Aborted", 120, "Aborted")
                current = node(c, idx, "VisionStateMachine.CurrentState")
                assert await wait_for(current.read_value, lambda v: v == "Error", 10, "Error") == "Error"
                await wait_for(lambda: asyncio.sleep(0, rec.events), bool, 10, "a fault event")
                r = await call_raw(c, idx, "VisionStateMachine", "Start", 1)
                assert r.StatusCode.value == ua.StatusCodes.BadInvalidState and "Aborted" in \
                    r.OutputArguments[0].Value
                await sub.delete()
                return rec.events
        events = asyncio.run(asyncio.wait_for(go(), 300))
    ev = events[0]
    assert ev.Device == "robot" and ev.Code == "FAULT_PROTECTIVE_STOP" and ev.AlarmId == 1
    assert "FAULT_PROTECTIVE_STOP" in ev.Message.Text and abs(ev.Time.timestamp() - time.time()) < 300
    assert st.station.live.alarms[0].code == "FAULT_PROTECTIVE_STOP"


def test_viper_run_serves_state_and_takes_stop_only(tmp_path):
    """``viper run --opcua``: the batch run seen from the line; Start refused (BadInvalidState,
    the state named), Stop requested: the run ends Stopped, the process exits 1."""
    import subprocess
    import sys

    url = f"opc.tcp://127.0.0.1:{free_port()}"
    cmd = [sys.executable, "-m", "controller.cli.main", "run", str(CONFIG / "recipes/stepped_block.yaml"),
           "--plan", str(CONFIG / "plans/stepped_block.yaml"), "--parts", "50", "--db", str(tmp_path / "v.db"),
           "--opcua", url]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        async def go():
            deadline = time.monotonic() + 120
            while True:                                           # the server comes up before motion
                try:
                    c = Client(url, timeout=5, watchdog_intervall=WATCHDOG_S)
                    await c.connect()
                    break
                except (OSError, asyncio.TimeoutError):
                    assert proc.poll() is None and time.monotonic() < deadline, "viper run ended / no server"
                    await asyncio.sleep(0.3)
            try:
                idx = await c.get_namespace_index(NS)
                produced = node(c, idx, "ResultManagement.PartsProduced")
                await wait_for(produced.read_value, lambda v: v >= 1, 180, "a part")
                assert await node(c, idx, "VisionStateMachine.CurrentState").read_value() == "ContinuousExecution"
                assert await node(c, idx, "RecipeManagement.LoadedRecipeFile").read_value() == "stepped_block.yaml"
                r = await call_raw(c, idx, "VisionStateMachine", "Reset")
                assert r.StatusCode.value == ua.StatusCodes.BadInvalidState
                assert "refused in state Execute" in r.OutputArguments[0].Value
                r = await call_raw(c, idx, "VisionStateMachine", "Start", 1)
                assert r.StatusCode.value == ua.StatusCodes.BadInvalidState
                r = await call_raw(c, idx, "RecipeManagement", "SelectRecipe", "stepped_block", "")
                assert r.StatusCode.value == ua.StatusCodes.BadUserAccessDenied     # anonymous: an operator
                sm = node(c, idx, "VisionStateMachine")
                assert await sm.call_method(f"{idx}:Stop") == "requested"
                await wait_for(state_of(c, idx), lambda v: v == "Stopped", 60, "Stopped")
            finally:
                try:
                    await c.disconnect()
                except Exception:                                 # the server may have gone with the run
                    pass
        asyncio.run(asyncio.wait_for(go(), 300))
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)
    assert proc.returncode == 1, out
    assert "OPC UA on " + url in out and "state Stopped (operator Stop)" in out, out
    store = ResultsStore(tmp_path / "v.db")
    try:
        rows = store.parts()
    finally:
        store.close()
    assert 1 <= len(rows) < 50 and all(r["state"] == "done" for r in rows)    # ended by the Stop, all recorded


def test_viper_run_refuses_a_non_loopback_endpoint_without_users_before_motion(tmp_path):
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "controller.cli.main", "run", str(CONFIG / "recipes/stepped_block.yaml"),
           "--plan", str(CONFIG / "plans/stepped_block.yaml"), "--parts", "1", "--db", str(tmp_path / "v.db"),
           "--opcua", f"opc.tcp://0.0.0.0:{free_port()}"]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr            # bad input (README: exit codes)
    assert "--opcua: opc.tcp://0.0.0.0:" in r.stderr and "no users are configured" in r.stderr
    assert "Nothing was moved" in r.stderr and "Traceback" not in r.stderr
    store = ResultsStore(tmp_path / "v.db")
    try:
        assert store.parts() == []
    finally:
        store.close()


def test_a_port_in_use_is_an_error_at_start_and_leaves_nothing_running(tmp_path):
    station = Station(cell_path(None), str(tmp_path / "viper.db"))
    station.start()
    try:
        with socket.socket() as taken:
            taken.bind(("127.0.0.1", 0))
            taken.listen()
            with pytest.raises(OSError, match="address already in use"):
                OpcuaServer(station, f"opc.tcp://127.0.0.1:{taken.getsockname()[1]}").start(timeout_s=30)
    finally:
        station.close()
