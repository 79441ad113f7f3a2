"""The rule's predicted risks for a truth run (benchmarks/truth_run.py): per entity and per part,
with the simulated parts' known prior, and the binomial check of an observed count."""
from __future__ import annotations

import numpy as np
from scipy import stats

CONFIDENCE = 0.99


def part_risks(plan, supply, max_remeasure: int) -> dict:
    """The rule's risks per entity (decision.correlated_rule_risks: repeated looks share
    their error as the split of the entity's best setting says, certified or planned; all
    shared without a split) with the simulated parts' known prior: true length = s * (CAD
    length), s ~ N(1, scale_sd); error = the decision's distribution at the entity's best
    setting (the one measured first). A re-measure the rule takes at the next setting is
    scored as a look at the best one (for an all-shared split: no gain, so the predicted
    false rejects are an upper estimate). Per part, the
    union bound over the entities: P(part falsely accepted) <= sum of the entities'
    false-accept risks (a part is falsely accepted only if some nonconforming entity
    was accepted), likewise for false rejects."""
    from controller import decision as dc

    per = {}
    for name, spec in plan.entities.items():
        a, b, _, _ = supply.entities[name]
        cad = float(np.linalg.norm(np.subtract(b, a)))
        prior = dc.Gaussian(cad, float(np.hypot(cad * supply.scale_sd, (supply.entity_sd or {}).get(name, 0.0))))
        se = plan.candidates(name)[0].entities[name]
        per[name] = dc.correlated_rule_risks(spec.nominal_mm, spec.tolerance_mm, spec.threshold, prior,
                                             se.decision_split, max_remeasure=max_remeasure,
                                             single=se.decision_error.distribution)
    return dict(per_entity=per,
                false_accept=min(1.0, sum(r.false_accept for r in per.values())),
                false_reject=min(1.0, sum(r.false_reject for r in per.values())))


def part_risks_exact(plan, supply, max_remeasure: int, n_scale: int = 4001, n_error: int = 2000) -> dict:
    """The part-level risks without the union bound. The simulated part's entities share
    one scale s ~ N(1, scale_sd), so they are not independent; given s every true length
    is fixed and (assumption) the measurement errors of different entities are independent;
    an entity's repeated looks share their error as its split says. Per entity k and scale
    s: P_k(accepted | s) = decision.accept_given_true(s L_k) (the rule with correlated
    looks); the part is accepted with prod_k of that and conforms when every T_k = s L_k is
    within tolerance.
    false accept = E[P(acc | s); s nonconforming], false reject = E[1 - P(acc | s); s conforming].
    Also returns each entity's marginal false accept, an independent check of
    decision.rule_risks (different grid and summation). Grids: s over +-7 sd in
    ``n_scale`` cells plus, as extra cell edges, every entity's tolerance limits
    (s = (nominal +- tol) / L), so no cell straddles a limit (without them the marginal
    was 4.6 % low at scale sd 0.004 on 2001 cells); the error between its 1e-9 quantiles
    in ``n_error`` cells. Shapes: (S,) scale cells, (S, E) measured lengths per entity."""
    from controller import decision as dc

    if supply.scale_sd == 0:
        # no common scale: the entities' true lengths are independent (per-entity process
        # spread), so the part's risks are products of the entities' (decision.rule_risks)
        per = part_risks(plan, supply, max_remeasure)["per_entity"]
        pc = float(np.prod([r.p_conforming for r in per.values()]))
        keep = float(np.prod([1.0 - r.false_reject_given_conforming for r in per.values()]))
        pa = float(np.prod([r.p_accept for r in per.values()]))
        acc_conf = float(np.prod([(1.0 - r.false_reject_given_conforming) * r.p_conforming for r in per.values()]))
        return dict(false_accept=max(pa - acc_conf, 0.0), false_reject=pc * (1.0 - keep), p_conforming=pc,
                    p_accept=pa, marginal_false_accept={n: r.false_accept for n, r in per.items()})
    cad = {}
    breaks = []
    for name, spec in plan.entities.items():
        a_, b_, _, _ = supply.entities[name]
        cad[name] = float(np.linalg.norm(np.subtract(b_, a_)))
        for lim in (spec.nominal_mm - spec.tolerance_mm, spec.nominal_mm + spec.tolerance_mm):
            breaks.append((lim / cad[name] - 1.0) / supply.scale_sd)
    z_edges = np.linspace(-7.0, 7.0, n_scale + 1)
    z_edges = np.union1d(z_edges, [z for z in breaks if -7.0 < z < 7.0])
    w = np.diff(stats.norm.cdf(z_edges))                          # (S,)
    s = 1.0 + supply.scale_sd * (z_edges[:-1] + z_edges[1:]) / 2  # (S,)
    p_acc = np.ones_like(s)
    conf = np.ones(s.shape, bool)
    marginal = {}
    for name, spec in plan.entities.items():
        T = s * cad[name]                                         # (S,)
        se = plan.candidates(name)[0].entities[name]
        pa = dc.accept_given_true(T, spec.nominal_mm, spec.tolerance_mm, spec.threshold, se.decision_split,
                                  max_remeasure, single=se.decision_error.distribution)
        ck = np.abs(T - spec.nominal_mm) <= spec.tolerance_mm
        marginal[name] = float(np.sum(w[~ck] * pa[~ck]))
        p_acc = p_acc * pa
        conf &= ck
    return dict(false_accept=float(np.sum(w[~conf] * p_acc[~conf])),
                false_reject=float(np.sum(w[conf] * (1.0 - p_acc[conf]))),
                p_conforming=float(np.sum(w[conf])), p_accept=float(np.sum(w * p_acc)),
                marginal_false_accept=marginal)


def binomial_check(observed: int, n: int, p: float, confidence: float = CONFIDENCE) -> dict:
    """Is ``observed`` events in ``n`` consistent with probability ``p`` at ``confidence``:
    observed <= the binomial's ``confidence`` quantile; also P(X >= observed) and the
    two-sided p-value 2 min(P(X <= observed), P(X >= observed)) (capped at 1)."""
    limit = int(stats.binom.ppf(confidence, n, p))
    p_value = float(stats.binom.sf(observed - 1, n, p)) if observed > 0 else 1.0
    two = min(1.0, 2 * min(float(stats.binom.cdf(observed, n, p)), p_value))
    return dict(observed=observed, n=n, p=p, expected=n * p, limit=limit, p_value=p_value,
                p_two_sided=two, consistent=observed <= limit)
