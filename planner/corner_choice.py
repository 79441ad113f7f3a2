"""The cover's choice with a measurable corner at each endpoint (planner/corner_view.py), used by
planner.coverage.plan_recipe: the chosen settings are checked and a refused (setting, entity)
pair is taken out of the cover matrix and the cover chosen again. Only the chosen settings are
checked, so a plan whose settings pass keeps its bytes. An entity that loses every candidate
this way is unmeasured, binding ``corner`` (planner.assessment.binding_constraint)."""
from __future__ import annotations

import numpy as np


def corner_choice(C, rows, asm, T_all, recipe, pm, choose):
    """``choose(C)`` (planner.coverage._choose) until every chosen setting shows a measurable
    corner (or a trusted extent) at each endpoint of its assigned entities (rows[r]: the
    candidate of row r of C). A refused pair is marked in ``asm.corner`` (for the binding
    constraint ``corner``) and taken out of C. -> choose's result. Ends: each pass removes a pair."""
    from planner.corner_view import corner_mask
    if pm is None:
        return choose(C)
    while True:
        got = choose(C)
        a = np.asarray(got[0].assignment)
        pairs = np.zeros((len(T_all), len(a)), bool)
        js = np.flatnonzero(a >= 0)
        pairs[np.asarray(rows)[a[js]], js] = True
        ok = corner_mask(T_all, recipe, pm, pairs)
        if ok.all():
            return got
        asm.corner = ok if asm.corner is None else asm.corner & ok
        C = np.array(C, bool) & ok[np.asarray(rows)]      # every row of a refused candidate, for it
