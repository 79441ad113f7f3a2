"""A gauge study's certification of a plan (the ``certification`` block ``viper study`` writes,
controller/cli/study.py): what the study certifies (:func:`as_studied`) and the certified
distributions and splits it attaches to the plan's setting entities (:func:`certify`), for the
one plan loader (planner/plan_model.py).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Sequence

from planner.error_model.distributions import ErrorSplit
from planner.plan_records import ErrorModel, Setting, SettingEntity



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


def certify(settings: Sequence[Setting], block: Any) -> tuple[Setting, ...]:
    """A gauge study's certified distributions (``certification``, written by ``viper study``)
    attached to the plan's setting entities: ``settings`` with every certified entity's
    ``certified`` and ``certified_split``. ``block`` is the block as checked by the plan's
    schema (planner.plan_schema.Certification: it certifies this very plan, the content digest
    of the plan as studied, :func:`as_studied`; a kind, virtual or type1; a date, the repeats
    n, the cell; and per setting index and entity mean_mm, sd_mm, the split and n)."""
    certified: dict[tuple[int, str], tuple[ErrorModel, ErrorSplit]] = {}
    for cs in block.settings:
        for name, ce in cs.entities.items():
            em = ErrorModel(ce.mean_mm, ce.sd_mm, tuple(ce.quantiles or ()))
            certified[(cs.index, str(name))] = (em, ErrorSplit(ce.mean_mm, ce.fixed_sd_mm, ce.move_sd_mm,
                                                               ce.independent_sd_mm, "certified", ce.n))
    out = []
    for s in settings:
        ents = {}
        for n, se in s.entities.items():
            c = certified.get((s.index, n))
            ents[n] = se if c is None else SettingEntity(se.name, se.error, se.p_planned, se.planner, c[0], c[1],
                                                         se.capability)
        out.append(dataclasses.replace(s, entities=ents))
    return tuple(out)
