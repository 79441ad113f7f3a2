"""A gauge study's certification of a plan (the ``certification`` block ``viper study`` writes,
controller/cli/study.py): what the study certifies (:func:`as_studied`) and the certified
distributions and splits it attaches to the plan's setting entities (:func:`certify`), for the
one plan loader (planner/plan_model.py).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

from planner.error_model.distributions import ErrorSplit
from planner.plan_reader import FieldReader
from planner.plan_records import ErrorModel, Setting, SettingEntity

CERTIFIED_ENTITY_FIELDS = {"mean_mm", "sd_mm", "shared_sd_mm", "move_sd_mm", "independent_sd_mm", "n"}
CERTIFIED_ENTITY_EXTRA = {"quantiles", "planned_sd_mm", "ratio", "bias_mm", "cg", "cgk", "gof_p", "gof", "reference_mm"}


def as_studied(top: dict) -> dict:
    """The plan file as a gauge study saw it: without ``certification`` and ``plan_digest``,
    and with the planner's ``model.capability.certified`` false (the study sets it true
    when it writes the block; controller/cli/study.py certify_plan_file)."""
    d = {k: v for k, v in top.items() if k not in ("certification", "plan_digest")}
    model = d.get("model")
    cap = model.get("capability") if isinstance(model, dict) else None
    if isinstance(model, dict) and isinstance(cap, dict) and "certified" in cap:
        d["model"] = dict(model, capability=dict(cap, certified=False))
    return d


CERTIFICATION_KEYS = {"kind", "date", "n", "cell", "certifies", "settings"}
CERTIFICATION_OPTIONAL = {"cell_name", "seed", "note", "reference"}


def certify(r: FieldReader, settings: Sequence[Setting], uncertified: str, block: Any) -> tuple[Setting, ...]:
    """A gauge study's certified distributions (``certification``, written by ``viper study``)
    attached to the plan's setting entities: ``settings`` with every certified entity's
    ``certified`` and ``certified_split``. The block must certify this very plan
    (``certifies``: ``uncertified``, the content digest of the plan as studied,
    :func:`as_studied`), name a kind (virtual: the simulated cell; type1: a master part on a
    real cell), a date, the repeats n, the cell; and give, per setting index and entity,
    mean_mm, sd_mm, the split and n."""
    f = "certification"
    r.mapping(block, f, CERTIFICATION_KEYS, CERTIFICATION_OPTIONAL)
    if block["kind"] not in ("virtual", "type1"):
        r.fail(f + ".kind", f"expected virtual or type1, got {block['kind']!r}")
    r.string(block["date"], f + ".date")
    r.integer(block["n"], f + ".n", lo=2)
    r.string(block["cell"], f + ".cell")
    want = uncertified
    if r.string(block["certifies"], f + ".certifies") != want:
        r.fail(f + ".certifies", f"the study certified another plan ({block['certifies']}); this plan is {want}: "
                                 "it changed after the study, run `viper study` again")
    sets = block["settings"]
    if not isinstance(sets, list) or not sets:
        r.fail(f + ".settings", "expected a non-empty list of {index, entities}")
    by_index = {s.index: s for s in settings}
    certified: dict[tuple[int, str], tuple[ErrorModel, ErrorSplit]] = {}
    for i, cs in enumerate(sets):
        g = f"{f}.settings[{i}]"
        r.mapping(cs, g, {"index", "entities"}, set())
        idx = r.integer(cs["index"], g + ".index", lo=0)
        if idx not in by_index:
            r.fail(g + ".index", f"the plan has no setting {idx}")
        ents = cs["entities"]
        if not isinstance(ents, dict):
            r.fail(g + ".entities", "expected a mapping of entity name -> certified distribution")
        for name, ce in ents.items():
            h = f"{g}.entities.{name}"
            if str(name) not in by_index[idx].entities:
                r.fail(h, f"setting {idx} does not measure {name!r}")
            r.mapping(ce, h, CERTIFIED_ENTITY_FIELDS, CERTIFIED_ENTITY_EXTRA)
            mean = r.number(ce["mean_mm"], h + ".mean_mm")
            sd = r.number(ce["sd_mm"], h + ".sd_mm", lo=0)
            parts = [r.number(ce[k], f"{h}.{k}", lo=0) for k in ("shared_sd_mm", "move_sd_mm", "independent_sd_mm")]
            r.integer(ce["n"], h + ".n", lo=2)
            shared, move, indep = parts
            if move > shared * (1 + 1e-9):
                r.fail(h + ".move_sd_mm", f"{move} exceeds shared_sd_mm {shared}")
            fixed = math.sqrt(max(shared ** 2 - move ** 2, 0.0))
            quants = r.quantiles(ce["quantiles"], h + ".quantiles") if "quantiles" in ce else ()
            try:
                em = ErrorModel(mean, sd, quants)
            except ValueError as e:
                r.fail(h + (".quantiles" if quants else ".sd_mm"), str(e))
            certified[(idx, str(name))] = (em, ErrorSplit(mean, fixed, move, indep, "certified"))
    out = []
    for s in settings:
        ents = {}
        for n, se in s.entities.items():
            c = certified.get((s.index, n))
            ents[n] = se if c is None else SettingEntity(se.name, se.error, se.p_planned, se.planner, c[0], c[1],
                                                         se.capability)
        out.append(dataclasses.replace(s, entities=ents))
    return tuple(out)
