"""OPC 40100-1's RecipeManagement and ResultManagement on the station's ``MachineVision`` object.

RecipeManagement (RecipeManagementType, its three mandatory methods) works on the same selection
as ``VisionSystem.RecipeManagement.SelectRecipe``:

- ``PrepareRecipe(ExternalId, InternalIdIn)``: selects the recipe file named by ``InternalIdIn.Id``
  (else ``ExternalId.Id``) with the plan of the same name, checked as SelectRecipe checks it.
  Engineer role. Outputs ``InternalIdOut`` (Id = the recipe file, Description = the recipe's name),
  ``IsCompleted`` true, ``Error`` 0.
- ``GetRecipeListFiltered(ExternalId, ProductId, IsPrepared, MaxResults, StartIndex, Timeout)``:
  the recipe files of the station's ``recipes/``, filtered by ``ExternalId.Id`` (when given) and
  ``IsPrepared`` (0 not prepared, 1 prepared, 2 either), from ``StartIndex``, at most
  ``MaxResults`` (0: all). ``RecipeHandle`` is 0: the whole list fits one call.
- ``UnprepareRecipe``: refused (BadInvalidState): the station keeps its recipe until another is
  prepared; a station without a recipe cannot take parts anyway.

ResultManagement (ResultManagementType) reads the results store through controller/store/reader.py's
read-only view. ``GetResultById(ResultId, Timeout)``: the part stored under that inspection id
(the id the PLC was told and the ResultReady event's ResultId) as a ResultDataType;
``GetResultComponentsById``: the same, field by field; ``GetResultListFiltered``: the stored parts
(oldest first) filtered by ResultState (0: any), PartId, JobId, InternalRecipeId (the plan's
digest) and InternalConfigurationId (the cell), each when given, from StartIndex, at most
MaxResults (0: up to :data:`MAX_LIST`); MeasId, ProductId and the external ids are not kept by
the store and do not filter.

GetResultListFiltered reads every part row of the store's scope: a long-lived store makes it slow.

A refusal is a Bad status with the station's words in
``VisionSystem.VisionStateMachine.LastCommandResult``, as for the other 40100 methods.
"""
from __future__ import annotations

import asyncio
import logging
from datetime import datetime, timezone
from typing import Any

from asyncua import ua

from controller.opcua import machine_vision as MV
from controller.opcua import nodes as N
from controller.opcua.security import CALLER

log = logging.getLogger("controller.opcua")
RECIPE_METHODS = ("GetRecipeListFiltered", "PrepareRecipe", "UnprepareRecipe")
RESULT_METHODS = ("GetResultById", "GetResultComponentsById", "GetResultListFiltered")
MAX_LIST = 1000
PREPARED_FALSE, PREPARED_TRUE, PREPARED_ANY = 0, 1, 2
"""TriStateBooleanDataType (40100-1 12.3): FALSE_0, TRUE_1, DONTCARE_2."""


def _text(value: Any) -> str:
    return str(getattr(value, "Id", None) or "") if value is not None else ""


def matches(result: Any, want: dict) -> bool:
    """GetResultListFiltered's rule: every filter given (a state other than 0, a non-empty id)
    equals the result's."""
    return ((not want["state"] or result.ResultState == want["state"])
            and all(not want[k] or getattr(result, f).Id == want[k]
                    for k, f in (("part", "PartId"), ("recipe", "InternalRecipeId"),
                                 ("cell", "InternalConfigurationId"), ("job", "JobId"))))


def filter_recipes(names: list[str], prepared: str, external_id: str, is_prepared: int,
                   start: int, max_results: int) -> tuple[list[str], bool]:
    """The recipe files GetRecipeListFiltered returns, and whether the list is complete."""
    kept = [n for n in names if (not external_id or n == external_id or n == f"{external_id}.yaml")
            and (is_prepared == PREPARED_ANY or (n == prepared) == (is_prepared == PREPARED_TRUE))]
    end = len(kept) if max_results <= 0 else min(len(kept), start + max_results)
    return kept[start:end], end >= len(kept)


class _Management:
    """One 40100 management object under ``MachineVision``: ``await X(srv).build(server, m, idx)``;
    ``srv``: the OpcuaServer (its station, users, selection and refusal paths)."""

    TYPE = NAME = ""
    METHODS: tuple[str, ...] = ()

    def __init__(self, srv) -> None:
        self.srv = srv

    async def build(self, server, m: MV.MachineVision, idx: int) -> None:
        kind = await server.nodes.base_object_type.get_child([f"{m.mv}:{self.TYPE}"])
        node = await m.root.add_object(ua.NodeId(ua.String(f"{MV.ROOT}.{self.NAME}"), ua.Int16(idx)),
                                       ua.QualifiedName(self.NAME, m.mv), objecttype=kind.nodeid,
                                       instantiate_optional=False)
        for name in self.METHODS:
            server.link_method(await node.get_child([f"{m.mv}:{name}"]), self._handler(name))

    def _handler(self, name: str):
        async def handler(parent, *args):
            from controller.hmi.station import Refused

            srv = self.srv
            user = CALLER.get()
            role = srv.users.role(user)
            who = (user.name if user is not None else None) or "?"
            try:
                return await self._call(name, [getattr(a, "Value", a) for a in args], who, role)
            except Refused as e:
                res = await srv._refuse(name, who, role, e)
                res.OutputArguments = []
                return res
            except Exception as e:               # a bug: the caller is told, the server serves on
                log.exception("viper OPC UA server: %s failed", name)
                res, text = N.internal_error(name, e)
                await srv._set("LastCommandResult", text, N.S)
                return res
        return handler

    async def _call(self, name: str, args: list, who: str, role: str | None) -> Any:
        raise NotImplementedError


class RecipeManagement(_Management):
    TYPE, NAME, METHODS = "RecipeManagementType", "RecipeManagement", RECIPE_METHODS

    async def _call(self, name: str, args: list, who: str, role: str | None) -> Any:
        from controller.hmi.station import Refused

        srv = self.srv
        if role is None or (name != "GetRecipeListFiltered" and role != "engineer"):
            raise Refused(403, f"{name} refused: user {who} (role {role or 'none'}) may not {name}")
        if name == "GetRecipeListFiltered":
            return self._list(args)
        if name == "UnprepareRecipe":
            raise Refused(409, f"UnprepareRecipe refused in state {srv.station.machine.state}: the station "
                               f"keeps its recipe until another is prepared")
        recipe = _text(args[1] if len(args) > 1 else None) or _text(args[0] if args else None)
        await srv._select([recipe, ""], who)
        file = str(srv._written.get("LoadedRecipeFile", ""))
        await srv._set("LastCommandResult", f"{name}: prepared {file}", N.S)
        srv._audit(who, role, name, "selected", recipe=file)
        out = MV._struct("RecipeIdInternalDataType", Id=file,
                         Description=ua.LocalizedText(str(srv._written.get("LoadedRecipe", ""))))
        return [ua.Variant(out, ua.VariantType.ExtensionObject), ua.Variant(True, ua.VariantType.Boolean),
                ua.Variant(0, ua.VariantType.Int32)]

    def _list(self, args: list) -> list:
        ext = _text(args[0] if args else None)
        is_prepared = int(args[2]) if len(args) > 2 and args[2] is not None else PREPARED_ANY
        max_results = int(args[3]) if len(args) > 3 and args[3] is not None else 0
        start = int(args[4]) if len(args) > 4 and args[4] is not None else 0
        names, complete = filter_recipes(self.srv._choices("recipes"), str(self.srv._written.get("LoadedRecipeFile", "")),
                                         ext, is_prepared, start, max_results)
        items = [MV._struct("RecipeIdInternalDataType", Id=n) for n in names]
        return [ua.Variant(complete, ua.VariantType.Boolean), ua.Variant(len(items), ua.VariantType.UInt32),
                ua.Variant(0, ua.VariantType.UInt32), ua.Variant(items, ua.VariantType.ExtensionObject),
                ua.Variant(0, ua.VariantType.Int32)]


class ResultManagement(_Management):
    TYPE, NAME, METHODS = "ResultManagementType", "ResultManagement", RESULT_METHODS

    def __init__(self, srv) -> None:
        super().__init__(srv)
        self._reader: Any = None

    async def _call(self, name: str, args: list, who: str, role: str | None) -> Any:
        from controller.hmi.station import Refused

        if role is None:
            raise Refused(403, f"{name} refused: user {who} may not read results")
        if name == "GetResultListFiltered":
            return await self._listed(args)
        text = _text(args[0] if args else None)
        if not text.isdigit():
            raise Refused(422, f"{name}: ResultId {text!r} is not an inspection id (a whole number)")
        row = await asyncio.to_thread(self._part, int(text))
        if row is None:
            raise Refused(422, f"{name}: no result {text} in this station's store")
        r = self.result(row)
        if name == "GetResultById":
            return [ua.Variant(0, ua.VariantType.UInt32), ua.Variant(r, ua.VariantType.ExtensionObject),
                    ua.Variant(0, ua.VariantType.Int32)]
        return self._components(r)

    def _components(self, r: Any) -> list:
        """GetResultComponentsById's outputs, in the method's order."""
        vt, X = ua.VariantType, ua.VariantType.ExtensionObject
        simulated = getattr(getattr(self.srv.station.cell_cfg, "camera", None), "backend", "") == "sim"
        empty = {k: MV._struct(t, Id="") for k, t in (("MeasId", "MeasIdDataType"), ("ProductId", "ProductIdDataType"),
                                                      ("ExternalRecipeId", "RecipeIdExternalDataType"),
                                                      ("ExternalConfigurationId", "ConfigurationIdDataType"))}
        return [ua.Variant(False, vt.Boolean), ua.Variant(0, vt.UInt32), ua.Variant(False, vt.Boolean),
                ua.Variant(simulated, vt.Boolean), ua.Variant(r.ResultState, vt.Int32),
                ua.Variant(empty["MeasId"], X), ua.Variant(r.PartId, X), ua.Variant(empty["ExternalRecipeId"], X),
                ua.Variant(r.InternalRecipeId, X), ua.Variant(empty["ProductId"], X),
                ua.Variant(empty["ExternalConfigurationId"], X), ua.Variant(r.InternalConfigurationId, X),
                ua.Variant(r.JobId, X), ua.Variant(r.CreationTime, vt.DateTime),
                ua.Variant(MV._struct("ProcessingTimesDataType"), X), ua.Variant(r.ResultContent, vt.Variant),
                ua.Variant(0, vt.Int32)]

    async def _listed(self, args: list) -> list:
        def arg(i: int, default: Any = None) -> Any:
            return args[i] if len(args) > i and args[i] is not None else default
        want = {"state": int(arg(0, 0)), "part": _text(arg(2)), "recipe": _text(arg(4)), "cell": _text(arg(6)),
                "job": _text(arg(8))}
        rows = await asyncio.to_thread(self._rows)
        results = [r for r in (self.result(row) for row in rows) if matches(r, want)]
        start, limit = int(arg(10, 0)), int(arg(9, 0)) or MAX_LIST
        page = results[start:start + limit]
        return [ua.Variant(start + len(page) >= len(results), ua.VariantType.Boolean),
                ua.Variant(len(page), ua.VariantType.UInt32), ua.Variant(0, ua.VariantType.UInt32),
                ua.Variant(page, ua.VariantType.ExtensionObject), ua.Variant(0, ua.VariantType.Int32)]

    def _rows(self) -> list[dict]:
        self._part(0)                                   # opens the reader
        rows: list[dict] = self._reader.parts()
        return rows

    def _part(self, inspection_id: int) -> dict | None:
        if self._reader is None:
            from controller.store.reader import StoreReader

            st = self.srv.station
            self._reader = StoreReader(st.db, cell=st.cell_cfg.name)
        part: dict | None = self._reader.part(inspection_id)
        return part

    def result(self, row: dict) -> Any:
        """The stored part ``row`` as a ResultDataType: ResultState by its result code as the
        ResultReady event has it, ResultContent [verdict, code name], JobId the 40100 job the
        server saw it under (else the run id), InternalRecipeId the plan's digest,
        InternalConfigurationId the cell."""
        from controller.sequencer.result_codes import ResultCode

        name = str(row.get("result_name") or "")
        code = int(ResultCode[name]) if name in ResultCode.__members__ else -1
        ended = row.get("ended_at") or row.get("started_at")
        when = datetime.fromtimestamp(float(ended), timezone.utc) if ended else None
        job = self.srv.jobs_by_result.get(int(row["id"])) or str(row.get("run_id") or "")
        return MV._struct(
            "ResultDataType", ResultId=MV._struct("ResultIdDataType", Id=str(row["id"])), IsPartial=False,
            ResultState=MV.result_state(code) if code >= 0 else MV.RESULT_FAILED,
            PartId=MV._struct("PartIdDataType", Id=str(row.get("part_id") or "")),
            InternalRecipeId=MV._struct("RecipeIdInternalDataType", Id=str(row.get("plan_digest") or "")),
            InternalConfigurationId=MV._struct("ConfigurationIdDataType", Id=str(row.get("cell") or "")),
            JobId=MV.job_id(job), CreationTime=when,
            ResultContent=[ua.Variant(str(row.get("verdict") or ""), ua.VariantType.String),
                           ua.Variant(name, ua.VariantType.String)])
