"""The engineer's view of the HMI (role ``engineer``; 403 for an operator, logged):

- a plan's preview before it is selected: the plan file read by the one plan loader
  (controller.plan_model.Plan.load: structure, digest), then per entity what the plan
  predicts (its ``model.capability``: the setting, the tolerance, P, U95, TUR, the predicted
  Cg and the guard-banded rule's false-reject and false-accept rates) and per part;
- the capability of the station's run so far (controller/report.py, as ``viper report
  --run``): per entity n, Cp/Cpk, Cg/Cgk of repeated part ids, each with its sample size and
  the small-sample warning, the observed scatter against the planned, the drift flag;
- a recipe upload: the text is checked by the recipe loader (controller/recipe.py
  check_recipe on the schema of controller/recipe_schema.py, every problem in one pass, each
  with file, field and reason) in the recipes folder (so its mesh paths resolve as they will),
  and saved as ``config/recipes/NAME`` only when it has no problem; it never replaces a file.

Every action is written to the audit log with the user and the outcome.
"""
from __future__ import annotations

import math
import os
import re
import secrets
import threading
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI
from fastapi.responses import JSONResponse
from pydantic import BaseModel

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,80}\.yaml$")
MAX_RECIPE_BYTES = 1_000_000
ENTITY_FIELDS = ("setting", "tolerance_mm", "probability", "u95_mm", "tur", "predicted_cg", "false_reject_rate",
                 "false_accept_rate")
_upload_lock = threading.Lock()


class Upload(BaseModel):
    name: str
    text: str


def _num(v: Any) -> Any:
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def plan_preview(path: Path) -> dict:
    """What a plan file predicts (module doc); ConfigError (PlanErrors: several) if it is invalid."""
    from controller.plan_model import Plan

    plan = Plan.load(path)
    cap = (plan.model or {}).get("capability") or {}
    per = cap.get("entities") or {}
    entities = []
    for name in sorted(plan.entities):
        spec, c = plan.entities[name], per.get(name) or {}
        entities.append({"name": name, "nominal_mm": spec.nominal_mm, "threshold": spec.threshold,
                         **{k: _num(c.get(k)) if k != "setting" else c.get(k) for k in ENTITY_FIELDS},
                         "tolerance_mm": spec.tolerance_mm})
    return {"plan": path.name, "plan_digest": plan.plan_digest, "recipe_digest": plan.recipe_digest,
            "settings": len(plan.settings), "certified": bool(plan.certified),
            "capability_k": _num(cap.get("k")), "threshold": _num(cap.get("threshold")),
            "max_remeasure": cap.get("max_remeasure"),
            "part": {k: _num(cap.get(k)) for k in ("false_reject_rate", "false_accept_rate", "p_conforming")},
            "entities": entities}


class _ReportSource:
    """The page's StoreReader as controller/report.py:build_report reads a ResultsStore."""

    def __init__(self, reader):
        self.reader = reader

    def parts(self, since: float | None = None, *, cell: Any = None) -> list[dict]:
        return self.reader.parts(since, cell=cell)

    def measurements(self, since: float | None = None, part_row: int | None = None, *,
                     cell: Any = None) -> list[dict]:
        return self.reader.all_measurements(since, cell=cell)


def _clean(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k).rstrip("_"): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, float) or type(o).__module__ == "numpy":
        v = o.item() if hasattr(o, "item") else o
        return v if not isinstance(v, float) or math.isfinite(v) else None
    return o


def run_capability(reader, run_id: str) -> dict:
    """The station's run so far, as ``viper report --run`` computes it (controller/report.py:
    the primary look of each part; Cp/Cpk over production, Cg/Cgk per part id measured 10
    times or more, each with n and the small-sample warning; observed against planned
    scatter and the drift flag)."""
    from controller.report import build_report

    rep = build_report(_ReportSource(reader), run_id=run_id)     # type: ignore[arg-type]
    out = []
    for name, e in sorted(rep.summary["entities"].items()):
        prod, vs = e["production"], e["production_vs_planned"]
        out.append({"name": name, "n": e["n"], "mean_mm": e["mean_mm"], "sd_mm": e["sd_mm"],
                    "tolerance_mm": e["tolerance_mm"], "planned_sd_mm": e["planned_sd_mm"],
                    "production": {k: prod[k] for k in ("n", "cp", "cpk", "warning")},
                    "type1": [{"part_id": pid, **{k: g[k] for k in ("n", "cg", "cgk", "warning")}}
                              for pid, g in sorted(e["type1"].items())],
                    "observed_vs_planned": vs["ratio"], "drift_flag": e["drift_flag"],
                    "n_out_of_tolerance_measured": e["n_out_of_tolerance_measured"]})
    s = rep.summary
    return _clean({"run_id": run_id, "parts": s["n_parts"], "passes": s["n_pass"], "yield": s["yield_"],
                   "by_result_code": s["by_result_code"], "entities": out})


def _problems(errors, temp: Path, shown: str) -> list[dict]:
    out = []
    for e in errors:
        subs = getattr(e, "errors", None) or [e]
        for s in subs:
            out.append({"file": shown if Path(s.file).name == temp.name else s.file, "field": s.field,
                        "reason": s.reason.replace(temp.name, Path(shown).name)})
    return out


def upload_recipe(recipes: Path, name: str, text: str) -> tuple[int, dict]:
    """Check ``text`` as recipe ``name`` in ``recipes`` and save it if it is valid ->
    (HTTP status, body): 201 saved; 422 the problems (file, field, reason each); 409 the
    name is taken."""
    from controller.recipe import check_recipe

    shown = str(recipes / name)
    if not NAME.match(name):
        return 422, {"message": f"name {name!r}: a file name of letters, digits, '_', '-', '.' ending .yaml",
                     "problems": [{"file": shown, "field": "name", "reason": "not a recipe file name"}]}
    if len(text.encode()) > MAX_RECIPE_BYTES:
        return 422, {"message": f"{name}: larger than {MAX_RECIPE_BYTES} bytes",
                     "problems": [{"file": shown, "field": "", "reason": "file too large"}]}
    with _upload_lock:
        target = recipes / name
        if target.exists():
            return 409, {"message": f"{shown} exists: a recipe is not replaced from the station (upload it "
                                    f"under a new name)",
                         "problems": [{"file": shown, "field": "name", "reason": "file exists"}]}
        recipes.mkdir(parents=True, exist_ok=True)
        temp = recipes / f".upload-{secrets.token_hex(6)}.yaml"
        try:
            temp.write_text(text)
            recipe, errors = check_recipe(temp)
            if errors:
                probs = _problems(errors, temp, shown)
                return 422, {"message": f"{name}: {len(probs)} problem(s); nothing saved", "problems": probs}
            os.replace(temp, target)
        finally:
            temp.unlink(missing_ok=True)
    assert recipe is not None
    return 201, {"recipe": name, "name": recipe.name, "entities": [e.name for e in recipe.entities]}


def engineer_routes(app: FastAPI, ctx: Any) -> None:
    """The engineer's routes on the HMI's app (ctx: app.py's _Ctx)."""
    from controller.hmi.station import Refused
    from drivers.errors import ConfigError

    def engineer(u: dict, action: str, **detail) -> JSONResponse | None:
        if u["role"] == "engineer":
            return None
        return ctx.refused(u, action, Refused(403, f"{action}: an engineer's action"), **detail)

    @app.get("/api/plans/{name}/preview")
    def preview(name: str, u: dict = Depends(ctx.user)):
        refused = engineer(u, "plan preview", plan=name)
        if refused is not None:
            return refused
        path = Path(ctx.chosen("plans", name))
        try:
            return plan_preview(path)
        except ConfigError as e:
            subs = getattr(e, "errors", None) or [e]
            return JSONResponse({"message": str(e), "problems": [{"file": s.file, "field": s.field,
                                                                  "reason": s.reason} for s in subs]},
                                status_code=422)

    @app.get("/api/capability")
    def capability(u: dict = Depends(ctx.user)):
        refused = engineer(u, "capability")
        if refused is not None:
            return refused
        return run_capability(ctx.parts, ctx.station.run_id)

    @app.post("/api/recipes")
    def upload(body: Upload, u: dict = Depends(ctx.user)):
        refused = engineer(u, "upload", recipe=body.name)
        if refused is not None:
            return refused
        status, out = upload_recipe(ctx.cfg / "recipes", body.name, body.text)
        ctx.log(u, "upload", "accepted" if status == 201 else "refused", recipe=body.name,
                **({} if status == 201 else {"message": out["message"]}))
        return JSONResponse(out, status_code=status)
