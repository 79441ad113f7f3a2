"""Re-measurement with correlated looks: where to look again, how, and what to decide on.

An entity's error at a setting splits into a part shared by repeated looks and a part
drawn anew per look (controller.decision.ErrorSplit; the certified split when the plan
has a gauge study, else the planner's, else all shared). So:

- the rule decides a repeated look at the same setting on the **mean** of that setting's
  looks, with the distribution of that mean (only the per-look part averages);
- it looks again at the entity's best setting, **in place** (capture again, the arm
  stays) or **moving away and back** (a retract of ``CycleConfig.remeasure_away_mm``
  along the flange's -z, then the setting again) only where that draws the robot's
  repeatability anew and so lowers the mean's sd (ErrorSplit.remeasure_mode);
- where neither helps by the split (the error is nearly all shared, e.g. a plan without a
  split) it goes to the next-best setting measuring the entity; with no other setting it
  moves away and back: the split counts on nothing from that look (the mean is judged with
  the full sd, which is conservative), but of the physical choices it is the one most
  likely to draw part of the error anew (the robot's repeatability).

The mode taken is written into the measurement row (``quality.remeasure``: mode, looks
averaged, mean length, sd decided with).
"""
from __future__ import annotations

import numpy as np

from controller import decision


def choose(plan, name: str, rnd: int, usable) -> tuple | None:
    """The setting and mode of re-measure round ``rnd`` (0-based) of entity ``name`` ->
    (Setting, mode) or None (no usable setting). ``usable(setting)``: window still open."""
    cands = [c for c in plan.candidates(name) if usable(c)]
    if not cands:
        return None
    best = cands[0]
    mode = best.entities[name].decision_split.remeasure_mode()
    if mode != decision.NEXT_SETTING:
        return best, mode
    if len(cands) == 1:
        return best, decision.MOVE_AWAY
    s = cands[(rnd + 1) % len(cands)]
    return s, decision.MOVE_AWAY if s.index == best.index else decision.NEXT_SETTING


def away_pose(base_T_tcp: np.ndarray, away_mm: float) -> np.ndarray:
    """The pose to move away to before coming back: the flange retracted by ``away_mm``
    along its own -z (away from the part for a camera looking along the tool axis)."""
    T = np.eye(4)
    T[2, 3] = -float(away_mm)
    return np.asarray(base_T_tcp, float) @ T


def decision_input(setting, name: str, lengths: list[float], mode: str | None):
    """(length to decide on, error distribution, note) for the looks ``lengths`` of entity
    ``name`` at ``setting`` (the newest last). One look: that length and the setting's
    distribution (certified, else planned). More: their mean and the distribution of
    the mean of k looks in ``mode``."""
    se = setting.entities[name]
    err = se.decision_error
    k = len(lengths)
    if k <= 1:
        return lengths[-1], err, None
    mode = mode or decision.IN_PLACE
    split = se.decision_split
    dist = split.distribution_of_mean(k, mode, err.distribution)
    mean = float(np.mean(lengths))
    note = {"mode": mode, "looks": k, "mean_length_mm": mean, "decision_sd_mm": split.looks_sd(k, mode),
            "split": split.source}
    return mean, dist, note
