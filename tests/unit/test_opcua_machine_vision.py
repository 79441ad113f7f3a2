"""The station as an instance of OPC 40100-1's published types (controller/opcua/machine_vision.py),
read by asyncua's client against a real server: the type definitions come from the NodeSet the
server imported (a client that knows only the NodeSet finds VisionSystemType and its state
machines), the two CurrentState variables with their Ids pointing at the NodeSet's state nodes
(whose StateNumber the NodeSet fixes), and the 40100 methods carried out as PackML commands."""
from __future__ import annotations

import asyncio

import pytest
from asyncua import Client, ua

from controller.opcua import machine_vision as MV
from controller.opcua.mapping import CONTINUOUS, ERROR, HALTED, PREOPERATIONAL, READY, SINGLE, VISION_STATES
from controller.store import ResultsStore
from controller.hmi.users import Users
from controller.opcua.management import filter_recipes, matches
from test_opcua import ENG, NS, WATCHDOG_S, Recorder, Station_, wait_for

I32, S = ua.VariantType.Int32, ua.VariantType.String


def test_every_flat_vision_state_is_a_40100_state_pair():
    assert {v: MV.states(v) for v in VISION_STATES} == {
        PREOPERATIONAL: ("Preoperational", None), HALTED: ("Halted", None), ERROR: ("Error", None),
        READY: ("Operational", "Ready"), SINGLE: ("Operational", "SingleExecution"),
        CONTINUOUS: ("Operational", "ContinuousExecution")}
    with pytest.raises(ValueError):
        MV.states("Running")


def test_methods_map_to_packml_commands_by_state():
    assert MV.packml_command("Reset", "Aborted") == ("Clear", None)          # Error -> Preoperational
    assert MV.packml_command("Reset", "Held") == ("Stop", None)              # Halted -> Preoperational
    assert MV.packml_command("Reset", "Suspended") == ("Stop", None)
    assert MV.packml_command("Reset", "Stopped") == ("Reset", None)          # -> Operational / Ready
    assert MV.packml_command("StartSingleJob", "Idle") == ("Start", 1)
    assert MV.packml_command("StartContinuous", "Idle") == ("Start", MV.CONTINUOUS_ORDER)
    assert MV.packml_command("Halt", "Execute") == ("Hold", None)
    assert MV.packml_command("Abort", "Execute") == ("Abort", None)
    with pytest.raises(ValueError):
        MV.packml_command("Explode", "Idle")


def test_a_missing_nodeset_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv(MV.NODESET_ENV, str(tmp_path))
    with pytest.raises(MV.NodeSetMissing, match="make setup"):
        asyncio.run(MV.build(None, 1, lambda name: None))


async def _state(c: Client, var) -> tuple[str, int | None]:
    """A CurrentState's text and the StateNumber of the state node its Id names (None: no Id)."""
    text = (await var.read_value()).Text or ""
    sid = await (await var.get_child(["0:Id"])).read_value()
    if sid is None or sid.is_null():
        return text, None
    return text, await (await c.get_node(sid).get_child(["0:StateNumber"])).read_value()


def test_the_station_is_a_40100_vision_system_and_runs_a_single_job(tmp_path):
    with Station_(tmp_path) as st:
        st.select()

        async def go():
            async with Client(st.url, timeout=30, watchdog_intervall=WATCHDOG_S) as c:
                await c.load_data_type_definitions()
                mv, idx = await c.get_namespace_index(MV.MV_URI), await c.get_namespace_index(NS)
                root = c.get_node(ua.NodeId("MachineVision", idx))
                assert await c.get_node(await root.read_type_definition()).read_browse_name() == \
                    ua.QualifiedName("VisionSystemType", mv)
                top = await root.get_child([f"{mv}:VisionStateMachine"])
                auto = await top.get_child([f"{mv}:AutomaticModeStateMachine"])
                for node, name in ((top, "VisionStateMachineType"), (auto, "VisionAutomaticModeStateMachineType")):
                    assert await c.get_node(await node.read_type_definition()).read_browse_name() == \
                        ua.QualifiedName(name, mv)
                cur, acur = await top.get_child(["0:CurrentState"]), await auto.get_child(["0:CurrentState"])
                assert await _state(c, cur) == ("Preoperational", 1)            # the NodeSet's numbers
                assert await _state(c, acur) == ("", None)
                with pytest.raises(ua.uaerrors.BadInvalidState):               # Halt is Hold: not in Stopped
                    await top.call_method(f"{mv}:Halt", ua.Variant(0, I32), ua.Variant("", S))
                assert await top.call_method(f"{mv}:Reset", ua.Variant(0, I32), ua.Variant("", S)) == 0
                await wait_for(lambda: _state(c, acur), lambda v: v == ("Ready", 6), 60, "Operational/Ready")
                assert await _state(c, cur) == ("Operational", 4)
                await wait_for(_allowed(c, idx), lambda v: "Start" in v, 10, "Start allowed")
                rec = Recorder()
                sub = await c.create_subscription(20, rec)
                await sub.subscribe_data_change([cur, acur], queuesize=50)
                ready = await c.nodes.base_event_type.get_child([f"{mv}:ResultReadyEventType"])
                await sub.subscribe_events(root, ready)
                job, error = await auto.call_method(
                    f"{mv}:StartSingleJob", ua.MeasIdDataType(Id="m-1"), ua.PartIdDataType(Id="p-1"),
                    ua.RecipeIdExternalDataType(Id=""), ua.ProductIdDataType(Id=""), ua.Variant(None))
                assert error == 0 and job.Id == f"{st.station.cell_cfg.name}-1"
                produced = c.get_node(ua.NodeId("VisionSystem.ResultManagement.PartsProduced", idx))
                await wait_for(produced.read_value, lambda v: v == 1, 240, "one part produced")
                await wait_for(lambda: _state(c, cur), lambda v: v[0] == "Preoperational", 30, "job done")
                await asyncio.sleep(0.3)
                await sub.delete()
                results = c.get_node(ua.NodeId("MachineVision.ResultManagement", idx))
                inspection = await c.get_node(ua.NodeId("VisionSystem.ResultManagement.LastResult.InspectionId",
                                                        idx)).read_value()
                _, result, error = await results.call_method(
                    f"{mv}:GetResultById", ua.ResultIdDataType(Id=str(inspection)), ua.Variant(1000, I32))
                assert error == 0
                with pytest.raises(ua.uaerrors.BadInvalidArgument):               # no such inspection
                    await results.call_method(f"{mv}:GetResultById", ua.ResultIdDataType(Id="999999"),
                                              ua.Variant(1000, I32))
                comps = await results.call_method(f"{mv}:GetResultComponentsById",
                                                  ua.ResultIdDataType(Id=str(inspection)), ua.Variant(1000, I32))

                async def listed(part_id):
                    none = {t: getattr(ua, t)(Id="") for t in ("MeasIdDataType", "RecipeIdExternalDataType",
                                                               "RecipeIdInternalDataType", "ConfigurationIdDataType",
                                                               "ProductIdDataType", "JobIdDataType")}
                    out = await results.call_method(
                        f"{mv}:GetResultListFiltered", ua.Variant(0, I32), none["MeasIdDataType"],
                        ua.PartIdDataType(Id=part_id), none["RecipeIdExternalDataType"],
                        none["RecipeIdInternalDataType"], none["ConfigurationIdDataType"],
                        none["ConfigurationIdDataType"], none["ProductIdDataType"], none["JobIdDataType"],
                        ua.Variant(0, ua.VariantType.UInt32), ua.Variant(0, ua.VariantType.UInt32),
                        ua.Variant(1000, I32))
                    return out
                found, nothing = await listed(result.PartId.Id), await listed("no-such-part")
                return [v.Text or "" for _, v in rec.changes], rec.events, result, comps, found, nothing
        seen, events, result, comps, found, nothing = asyncio.run(asyncio.wait_for(go(), 360))
    assert "SingleExecution" in seen and seen[-1] in ("", "Preoperational")
    store = ResultsStore(st.db)
    try:
        (row,) = store.parts()
    finally:
        store.close()
    (ev,) = events                                  # one part, one ResultReady
    assert ev.ResultId.Id == str(row["id"]) and ev.PartId.Id == row["part_id"]
    assert ev.JobId.Id == f"{st.station.cell_cfg.name}-1" and ev.IsPartial is False
    assert ev.ResultState == MV.result_state(row["result_code"])
    assert [v.Value if hasattr(v, "Value") else v for v in ev.ResultContent] == \
        [row["verdict"], row["result_code"], row["result_name"]]
    assert ev.InternalRecipeId.Id == row["plan_digest"] == st.station.selection.plan.plan_digest
    # the stored result through ResultManagement.GetResultById, as the event told it
    assert result.ResultId.Id == ev.ResultId.Id and result.PartId.Id == row["part_id"]
    assert result.ResultState == ev.ResultState and result.JobId.Id == ev.JobId.Id
    assert result.InternalRecipeId.Id == ev.InternalRecipeId.Id
    assert [v.Value for v in result.ResultContent] == [row["verdict"], row["result_name"]]
    assert result.InternalConfigurationId.Id == st.station.cell_cfg.name
    # the same field by field (GetResultComponentsById's outputs in the method's order)
    assert len(comps) == 17 and comps[-1] == 0 and comps[3] is True            # the sim camera: simulated
    assert comps[4] == result.ResultState and comps[6].Id == row["part_id"] and comps[12].Id == ev.JobId.Id
    complete, count, _, items, error = found                                # the list, filtered by part id
    assert complete and error == 0 and count == 1 and items[0].ResultId.Id == str(row["id"])
    assert nothing[0] is True and nothing[1] == 0 and not nothing[3]


def test_result_state_by_result_code():
    from controller.sequencer.result_codes import ResultCode as C
    got = {c.name: MV.result_state(int(c)) for c in C}
    assert {k for k, v in got.items() if v == MV.RESULT_COMPLETED} == \
        {"OK", "REJECT_OUT_OF_TOLERANCE", "REJECT_UNDECIDED"}
    assert got["REJECT_WITHDRAWN"] == got["STOPPED_OPERATOR"] == got["ABORTED_RESTART"] == MV.RESULT_ABORTED
    assert got["FAULT_CAMERA"] == got["REJECT_MEASUREMENT_FAILED"] == got["FAULT_PLC_TIMEOUT"] == MV.RESULT_FAILED


def _allowed(c: Client, idx: int):
    return c.get_node(ua.NodeId("VisionSystem.VisionStateMachine.AllowedCommands", idx)).read_value


def test_recipe_list_filter():
    names = ["a.yaml", "b.yaml", "c.yaml"]
    assert filter_recipes(names, "b.yaml", "", 2, 0, 0) == (names, True)
    assert filter_recipes(names, "b.yaml", "", 1, 0, 0) == (["b.yaml"], True)
    assert filter_recipes(names, "b.yaml", "", 0, 0, 0) == (["a.yaml", "c.yaml"], True)
    assert filter_recipes(names, "", "c", 2, 0, 0) == (["c.yaml"], True)
    assert filter_recipes(names, "", "", 2, 1, 1) == (["b.yaml"], False)
    assert filter_recipes(names, "", "", 2, 2, 5) == (["c.yaml"], True)


def test_40100_recipe_management_prepares_a_recipe(tmp_path):
    users = Users(tmp_path / "users.json")
    users.add(ENG[0], "engineer", ENG[1])
    with Station_(tmp_path, users) as st:
        async def go():
            async with Client(st.url, timeout=30, watchdog_intervall=WATCHDOG_S) as anon:
                await anon.load_data_type_definitions()
                mv, idx = await anon.get_namespace_index(MV.MV_URI), await anon.get_namespace_index(NS)
                rm = anon.get_node(ua.NodeId("MachineVision.RecipeManagement", idx))
                assert await anon.get_node(await rm.read_type_definition()).read_browse_name() == \
                    ua.QualifiedName("RecipeManagementType", mv)
                with pytest.raises(ua.uaerrors.BadUserAccessDenied):        # an operator may not prepare
                    await rm.call_method(f"{mv}:PrepareRecipe", ua.RecipeIdExternalDataType(Id=""),
                                         ua.RecipeIdInternalDataType(Id="stepped_block.yaml"))
            c = Client(st.url, timeout=60, watchdog_intervall=WATCHDOG_S)
            c.set_user(ENG[0])
            c.set_password(ENG[1])
            async with c:
                await c.load_data_type_definitions()
                mv, idx = await c.get_namespace_index(MV.MV_URI), await c.get_namespace_index(NS)
                rm = c.get_node(ua.NodeId("MachineVision.RecipeManagement", idx))

                async def listed(prepared):
                    complete, count, _, items, error = await rm.call_method(
                        f"{mv}:GetRecipeListFiltered", ua.RecipeIdExternalDataType(Id=""), ua.ProductIdDataType(Id=""),
                        ua.Variant(prepared, ua.VariantType.Int32), ua.Variant(0, ua.VariantType.UInt32),
                        ua.Variant(0, ua.VariantType.UInt32), ua.Variant(1000, ua.VariantType.Int32))
                    assert complete and error == 0 and count == len(items or [])
                    return [i.Id for i in items or []]
                every = await listed(2)
                assert "stepped_block.yaml" in every and await listed(1) == []
                with pytest.raises(ua.uaerrors.BadInvalidArgument):          # no such file
                    await rm.call_method(f"{mv}:PrepareRecipe", ua.RecipeIdExternalDataType(Id=""),
                                         ua.RecipeIdInternalDataType(Id="no_such.yaml"))
                out, completed, error = await rm.call_method(
                    f"{mv}:PrepareRecipe", ua.RecipeIdExternalDataType(Id=""),
                    ua.RecipeIdInternalDataType(Id="stepped_block.yaml"))
                assert completed is True and error == 0 and out.Id == "stepped_block.yaml"
                assert out.Description.Text == st.station.selection.recipe.name
                assert await listed(1) == ["stepped_block.yaml"]
                assert sorted(await listed(0) + ["stepped_block.yaml"]) == sorted(every)
                with pytest.raises(ua.uaerrors.BadInvalidState):
                    await rm.call_method(f"{mv}:UnprepareRecipe", ua.RecipeIdExternalDataType(Id=""), out)
        asyncio.run(asyncio.wait_for(go(), 240))


def test_result_list_filter():

    class R:                                           # the fields matches() reads
        def __init__(self, state, part, recipe="p1", cell="sim", job="j1"):
            self.ResultState = state
            self.PartId, self.InternalRecipeId = _Id(part), _Id(recipe)
            self.InternalConfigurationId, self.JobId = _Id(cell), _Id(job)
    want = {"state": 0, "part": "", "recipe": "", "cell": "", "job": ""}
    assert matches(R(1, "1001"), want)
    assert matches(R(1, "1001"), {**want, "part": "1001", "state": 1})
    assert not matches(R(4, "1001"), {**want, "state": 1})
    assert not matches(R(1, "1001"), {**want, "part": "1002"})
    assert not matches(R(1, "1001"), {**want, "job": "j2"})
    assert not matches(R(1, "1001"), {**want, "cell": "other"})


class _Id:
    def __init__(self, text):
        self.Id = text
