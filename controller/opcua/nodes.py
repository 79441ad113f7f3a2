"""The station's address space (docs/opcua.md has the node map).

One object ``VisionSystem`` (namespace ``urn:viper:station``), laid out after OPC 40100-1 (OPC UA
for Machine Vision): ``VisionStateMachine`` (the state, the PackML state, mode and the command
methods), ``RecipeManagement`` (the loaded recipe and plan, the selection method),
``ResultManagement`` (the part in progress, the last result with per-entity values, the counters).
Fault events (:data:`FAULT_EVENT`) are emitted by ``VisionSystem``. Every node id is a string id
``ns=<urn:viper:station>;s=VisionSystem.<path>``; every variable is read-only for clients.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from asyncua import ua

NAMESPACE = "urn:viper:station"
FAULT_EVENT = "ViperFaultEventType"
COMMANDS = ("Start", "Stop", "Hold", "Unhold", "Suspend", "Unsuspend", "Reset", "Clear", "Abort")
MM = ua.EUInformation(NamespaceUri="http://www.opcfoundation.org/UA/units/un/cefact", UnitId=5066068,
                      DisplayName=ua.LocalizedText("mm"), Description=ua.LocalizedText("millimetre"))
"""UNECE code MMT (millimetre), as OPC UA Part 8 EUInformation."""

S, D, I32, U32, B = (ua.VariantType.String, ua.VariantType.Double, ua.VariantType.Int32, ua.VariantType.UInt32,
                     ua.VariantType.Boolean)
STATE_VARS = {"CurrentState": ("", S), "PackMLState": ("", S), "PackMLStateNumber": (0, I32), "StateReason": ("", S),
              "Mode": ("Production", S), "AllowedCommands": ([], S), "LastCommandResult": ("", S),
              "OrderParts": (0, U32), "OrderDone": (0, U32)}
RECIPE_VARS = {"LoadedRecipe": ("", S), "LoadedRecipeFile": ("", S), "LoadedPlan": ("", S), "Certified": (False, B),
               "AvailableRecipes": ([], S), "AvailablePlans": ([], S)}
RESULT_VARS = {"CurrentPartId": ("", S), "PartsProduced": (0, U32), "PartsPassed": (0, U32),
               "PartsRejected": (0, U32)}
LAST_VARS = {"PartId": ("", S), "InspectionId": (0, I32), "Verdict": ("", S), "ResultCode": (0, I32),
             "ResultCodeName": ("", S), "Reason": ("", S), "CycleTimeS": (0.0, D), "Time": ("", S)}


@dataclass
class Nodes:
    idx: int
    root: Any
    vars: dict[str, Any] = field(default_factory=dict)        # "CurrentState", "LastResult.Verdict", ...
    entities_folder: Any = None
    entities: dict[str, dict[str, Any]] = field(default_factory=dict)
    methods: dict[str, Any] = field(default_factory=dict)
    fault_type: Any = None


def nid(idx: int, path: str) -> ua.NodeId:
    return ua.NodeId(ua.String(f"VisionSystem.{path}"), ua.Int16(idx))


def at(idx: int, path: str) -> tuple[ua.NodeId, ua.QualifiedName]:
    """The node id of ``path`` and its browse name (the path's last part), in the station's namespace."""
    return nid(idx, path), ua.QualifiedName(path.rsplit(".", 1)[-1], idx)


async def _vars(parent, idx: int, prefix: str, spec: dict, out: dict) -> None:
    for name, (value, vt) in spec.items():
        out[name] = await parent.add_variable(*at(idx, f"{prefix}{name}"), ua.Variant(value, vt))


def _arg(name: str, vt: ua.VariantType, text: str) -> ua.Argument:
    a = ua.Argument()
    a.Name, a.DataType, a.ValueRank = name, ua.NodeId(ua.Int32(vt.value)), -1
    a.Description = ua.LocalizedText(text)
    return a


MESSAGE = _arg("Message", S, "what the station did (accepted / requested), or why it refused")


async def build(server, call: Callable[[str], Callable]) -> Nodes:
    """The address space; ``call(method_name)`` -> its async handler ``(parent, *args)``."""
    idx = await server.register_namespace(NAMESPACE)
    root = await server.nodes.objects.add_object(ua.NodeId(ua.String("VisionSystem"), ua.Int16(idx)),
                                                 ua.QualifiedName("VisionSystem", idx))
    n = Nodes(idx, root)
    sm = await root.add_object(*at(idx, "VisionStateMachine"))
    await _vars(sm, idx, "VisionStateMachine.", STATE_VARS, n.vars)
    for c in COMMANDS:
        inputs = [_arg("Parts", U32, "the production order: parts to run (1..10000)")] if c == "Start" else []
        n.methods[c] = await sm.add_method(*at(idx, f"VisionStateMachine.{c}"), call(c), inputs, [MESSAGE])
    rm = await root.add_object(*at(idx, "RecipeManagement"))
    await _vars(rm, idx, "RecipeManagement.", RECIPE_VARS, n.vars)
    n.methods["SelectRecipe"] = await rm.add_method(
        *at(idx, "RecipeManagement.SelectRecipe"), call("SelectRecipe"),
        [_arg("Recipe", S, "recipe file name in the station's recipes/ (e.g. stepped_block.yaml)"),
         _arg("Plan", S, "plan file name in plans/ (empty: the recipe's name)")], [MESSAGE])
    res = await root.add_object(*at(idx, "ResultManagement"))
    await _vars(res, idx, "ResultManagement.", RESULT_VARS, n.vars)
    last = await res.add_object(*at(idx, "ResultManagement.LastResult"))
    for name, (value, vt) in LAST_VARS.items():
        n.vars[f"LastResult.{name}"] = await last.add_variable(*at(idx, f"ResultManagement.LastResult.{name}"),
                                                               ua.Variant(value, vt))
    n.entities_folder = await last.add_folder(*at(idx, "ResultManagement.LastResult.Entities"))
    n.fault_type = await server.create_custom_event_type(
        idx, FAULT_EVENT, ua.ObjectIds.BaseEventType,
        [("Device", ua.VariantType.String), ("Code", ua.VariantType.String), ("AlarmId", ua.VariantType.UInt32)])
    return n


async def entity_nodes(n: Nodes, name: str) -> dict[str, Any]:
    """The nodes of one entity of the last result (made the first time it is seen)."""
    if name in n.entities:
        return n.entities[name]
    base = f"ResultManagement.LastResult.Entities.{name}"
    obj = await n.entities_folder.add_object(nid(n.idx, base), ua.QualifiedName(name, n.idx))
    length = await obj.add_variable(*at(n.idx, f"{base}.LengthMm"), ua.Variant(float("nan"), D),
                                    datatype=ua.NodeId(ua.Int32(ua.ObjectIds.Double)))
    await length.add_property(nid(n.idx, f"{base}.LengthMm.EngineeringUnits"),
                              ua.QualifiedName("EngineeringUnits", 0), MM)   # the standard property's name
    nodes = {"LengthMm": length,
             "Decision": await obj.add_variable(*at(n.idx, f"{base}.Decision"), ua.Variant("", S)),
             "PConform": await obj.add_variable(*at(n.idx, f"{base}.PConform"),
                                                ua.Variant(float("nan"), D)),
             "Attempts": await obj.add_variable(*at(n.idx, f"{base}.Attempts"), ua.Variant(0, I32))}
    n.entities[name] = nodes
    return nodes


def internal_error(name: str, e: Exception) -> tuple[ua.CallMethodResult, str]:
    """A method handler's own failure (a bug, logged by the caller): BadInternalError for the
    client, and the text the station says about it; the server serves on."""
    res = ua.CallMethodResult()
    res.StatusCode = ua.StatusCode(ua.UInt32(ua.StatusCodes.BadInternalError))
    return res, f"{name} failed: {type(e).__name__}: {e}"
