"""The station as an instance of OPC 40100-1's own types (OPC UA for Machine Vision).

The published NodeSet (Opc.Ua.MachineVision.NodeSet2.xml, OPC Foundation MIT licence; `make setup`
fetches it, pinned by hash, into the venv: :func:`nodeset_path`) is imported into the server, and
the object ``MachineVision`` (namespace ``urn:viper:station``) is made an instance of its
``VisionSystemType``: a client generated from the NodeSet finds a VisionSystemType with its
mandatory ``VisionStateMachine`` (VisionStateMachineType) and the optional
``AutomaticModeStateMachine`` (VisionAutomaticModeStateMachineType) beneath it. Their
``CurrentState`` (LocalizedText, with ``Id`` the state's node in the type, as OPC UA Part 16's
FiniteStateVariable has it) follow the station through :func:`states`, and their methods
(:data:`METHODS`) go to the station's PackML commands; every finished part raises a
ResultReadyEventType event (:func:`result_ready`). docs/opcua.md has the mapping and where it
departs from 40100's own transitions.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from asyncua import ua

from controller.opcua.mapping import CONTINUOUS, ERROR, HALTED, PREOPERATIONAL, READY, SINGLE

MV_URI = "http://opcfoundation.org/UA/MachineVision"
NODESET_FILE = "Opc.Ua.MachineVision.NodeSet2.xml"
NODESET_ENV = "VIPER_OPCUA_NODESETS"
ROOT = "MachineVision"

TOP, AUTO = "VisionStateMachine", "AutomaticModeStateMachine"
OPERATIONAL, INITIALIZED = "Operational", "Initialized"
TOP_STATES = (PREOPERATIONAL, HALTED, ERROR, OPERATIONAL)
AUTO_STATES = (INITIALIZED, READY, SINGLE, CONTINUOUS)

METHODS: dict[tuple[str, str], str] = {
    (TOP, "Halt"): "Halt", (TOP, "Reset"): "Reset",
    (AUTO, "StartSingleJob"): "StartSingleJob", (AUTO, "StartContinuous"): "StartContinuous",
    (AUTO, "Stop"): "Stop", (AUTO, "Abort"): "Abort",
}
"""(state machine, 40100 method) -> the name :func:`packml_command` takes."""

RESULT_COMPLETED, RESULT_ABORTED, RESULT_FAILED = 1, 3, 4
"""OPC 40100-1's ResultStateDataType values the station uses (12.19: 1 Completed, 3 Aborted, 4 Failed)."""

CONTINUOUS_ORDER = 10000
"""StartContinuous's production order: the most parts one Start takes (the station's limit)."""


class NodeSetMissing(RuntimeError):
    """The OPC 40100 NodeSet file is not where the server looks."""


def nodeset_path() -> Path:
    """The NodeSet file: ``$VIPER_OPCUA_NODESETS/<file>`` if that is set, else the venv's
    ``share/viper/nodesets/<file>`` (where `make setup` puts it)."""
    base = os.environ.get(NODESET_ENV)
    folder = Path(base) if base else Path(sys.prefix) / "share" / "viper" / "nodesets"
    return folder / NODESET_FILE


def states(vision: str) -> tuple[str, str | None]:
    """The 40100 (VisionStateMachine, AutomaticModeStateMachine) states of the station's flat
    vision state (controller/opcua/mapping.py): Ready and the executions are Operational's
    automatic-mode sub-states; outside Operational the sub-machine has no state (None)."""
    if vision in (READY, SINGLE, CONTINUOUS):
        return OPERATIONAL, vision
    if vision not in TOP_STATES:
        raise ValueError(f"unknown vision state {vision!r}")
    return vision, None


def packml_command(method: str, packml_state: str) -> tuple[str, int | None]:
    """The PackML command (and Start's order size) a 40100 method call is, in ``packml_state``.

    Reset leaves Error and Halted for Preoperational as 40100's Reset does: from Aborted it is
    PackML's Clear (-> Stopped), from Held or Suspended PackML's Stop (-> Stopped); elsewhere
    PackML's Reset (Stopped -> Idle: Preoperational -> Operational/Ready). Halt is Hold.
    StartSingleJob is Start of one part, StartContinuous of :data:`CONTINUOUS_ORDER`."""
    if method == "Reset":
        if packml_state == "Aborted":
            return "Clear", None
        if packml_state in ("Held", "Suspended"):
            return "Stop", None
        return "Reset", None
    if method == "StartSingleJob":
        return "Start", 1
    if method == "StartContinuous":
        return "Start", CONTINUOUS_ORDER
    if method == "Halt":
        return "Hold", None
    if method in ("Stop", "Abort"):
        return method, None
    raise ValueError(f"unknown OPC 40100 method {method!r}")


def result_state(code: int) -> int:
    """The ResultReady event's ResultState for the station's result code (docs/sequencer.md):
    a part measured and decided (accepted, out of tolerance, undecided: codes 0-2) is Completed,
    whatever its verdict; withdrawn by the PLC (5) or stopped/aborted by the operator or a
    restart (60-62) is Aborted; a failed measurement, a missed schedule or a device fault is
    Failed."""
    if 0 <= code <= 2:
        return RESULT_COMPLETED
    if code == 5 or 60 <= code <= 62:
        return RESULT_ABORTED
    return RESULT_FAILED


@dataclass
class MachineVision:
    mv: int                                     # the MachineVision namespace's index
    root: Any
    current: dict[str, Any] = field(default_factory=dict)        # TOP / AUTO -> CurrentState
    state_ids: dict[str, dict[str, ua.NodeId]] = field(default_factory=dict)   # machine -> state -> type node
    results: Any = None                                   # the ResultReady event generator


async def _state_nodes(type_node) -> dict[str, ua.NodeId]:
    out = {}
    for c in await type_node.get_children():
        if await c.read_type_definition() in (ua.NodeId(ua.Int32(ua.ObjectIds.StateType)),
                                              ua.NodeId(ua.Int32(ua.ObjectIds.InitialStateType))):
            out[(await c.read_browse_name()).Name] = c.nodeid
    return out


async def build(server, idx: int, call: Callable[[str], Callable]) -> MachineVision:
    """Import the NodeSet and make the station's ``MachineVision`` object; ``call(name)`` -> the
    async handler of one of :data:`METHODS`' names."""
    path = nodeset_path()
    if not path.is_file():
        raise NodeSetMissing(f"OPC 40100 NodeSet {path} not found: `make setup` fetches it "
                             f"(or set {NODESET_ENV} to the folder that holds {NODESET_FILE})")
    await server.import_xml(str(path))
    await server.load_data_type_definitions()       # JobIdDataType, StartSingleJob's arguments
    mv = await server.get_namespace_index(MV_URI)
    fsm = ["0:StateMachineType", "0:FiniteStateMachineType"]
    system_type = await server.nodes.base_object_type.get_child([f"{mv}:VisionSystemType"])
    top_type = await server.nodes.base_object_type.get_child(fsm + [f"{mv}:VisionStateMachineType"])
    auto_type = await server.nodes.base_object_type.get_child(fsm + [f"{mv}:VisionAutomaticModeStateMachineType"])
    root = await server.nodes.objects.add_object(ua.NodeId(ua.String(ROOT), ua.Int16(idx)),
                                                 ua.QualifiedName(ROOT, idx), objecttype=system_type.nodeid,
                                                 instantiate_optional=False)
    top = await root.get_child([f"{mv}:{TOP}"])
    auto = await top.add_object(ua.NodeId(ua.String(f"{ROOT}.{TOP}.{AUTO}"), ua.Int16(idx)),
                                ua.QualifiedName(AUTO, mv), objecttype=auto_type.nodeid, instantiate_optional=False)
    m = MachineVision(mv, root)
    m.state_ids = {TOP: await _state_nodes(top_type), AUTO: await _state_nodes(auto_type)}
    for machine, node in ((TOP, top), (AUTO, auto)):
        m.current[machine] = await node.get_child(["0:CurrentState"])
    for (machine, method), name in METHODS.items():
        node = await (top if machine == TOP else auto).get_child([f"{mv}:{method}"])
        server.link_method(node, call(name))
    ready = await server.nodes.base_event_type.get_child([f"{mv}:ResultReadyEventType"])
    m.results = await server.get_event_generator(ready.nodeid, root)
    return m


def _struct(name: str, **fields) -> Any:
    """An instance of one of the NodeSet's structures (asyncua makes their classes in ``ua`` when
    the server loads the data type definitions)."""
    return getattr(ua, name)(**fields)


def job_id(text: str) -> Any:
    """A JobIdDataType (StartSingleJob's output, the ResultReady event's and a result's JobId)."""
    return _struct("JobIdDataType", Id=text)


async def result_ready(m: MachineVision, doc: dict, *, job: str, plan_digest: str, when) -> None:
    """One ResultReadyEventType event from ``MachineVision`` for a finished part (``doc``: the
    station's ``stop`` document). ResultId is the inspection id (the store's row, which the PLC was
    given); InternalRecipeId is the plan's digest, as GetResultById has it; ResultContent is
    [verdict, result code, result code name]; the per-entity values are
    VisionSystem.ResultManagement.LastResult's."""
    ev = m.results.event
    vt = ua.VariantType
    # asyncua's generator leaves the type of a property whose DataType the NodeSet names by an
    # alias (Boolean, UtcTime, Int32 subtypes, BaseDataType) as Null: each field gets its own here
    fields = {"ResultId": (_struct("ResultIdDataType", Id=str(doc["inspection_id"] or "")), vt.ExtensionObject),
              "IsPartial": (False, vt.Boolean),
              "ResultState": (result_state(int(doc["code"])), vt.Int32),
              "PartId": (_struct("PartIdDataType", Id=str(doc["part_id"])), vt.ExtensionObject),
              "JobId": (job_id(job), vt.ExtensionObject),
              "InternalRecipeId": (_struct("RecipeIdInternalDataType", Id=plan_digest), vt.ExtensionObject),
              "CreationTime": (when, vt.DateTime),
              "ResultContent": ([ua.Variant(str(doc["verdict"]), vt.String), ua.Variant(int(doc["code"]), vt.Int32),
                                 ua.Variant(str(doc["code_name"]), vt.String)], vt.Variant)}
    for name, (value, kind) in fields.items():
        ev.add_property(name, value, kind)
    ev.Severity = 100
    await m.results.trigger(time_attr=when, message=f"part {doc['part_id']}: {doc['verdict']} ({doc['code_name']})")


async def write_states(m: MachineVision, vision: str) -> None:
    """Both CurrentState variables (and their Id) for the station's flat vision state."""
    top, sub = states(vision)
    for machine, name in ((TOP, top), (AUTO, sub)):
        var = m.current[machine]
        text = ua.LocalizedText(name or "")
        await var.write_value(ua.DataValue(ua.Variant(text, ua.VariantType.LocalizedText)))
        sid = m.state_ids[machine].get(name) if name else None
        id_node = await var.get_child(["0:Id"])
        await id_node.write_value(ua.Variant(sid if sid is not None else ua.NodeId(), ua.VariantType.NodeId))
