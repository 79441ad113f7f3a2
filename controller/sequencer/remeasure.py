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


def choose(plan, name: str, rnd: int, usable, at: int | None = None, moves=None,
           notes: list | None = None) -> tuple | None:
    """The setting and mode of re-measure round ``rnd`` (0-based) of entity ``name`` ->
    (Setting, mode) or None (no usable setting). ``usable(setting)``: window still open.

    ``moves`` (a :class:`MoveCheck`, on a cell with a collision model; None: nothing is
    checked) with ``at``, the setting the arm is at: a candidate reached by a refused move is
    skipped, and a refused away and back becomes an in-place look where that helps by the split
    (:func:`controller.decision.mode_without_away`), else the next candidate; in place as
    the last resort. Each refusal is appended to ``notes``."""
    cands = [c for c in plan.candidates(name) if usable(c)]
    if not cands:
        return None
    best = cands[0]
    first = best.entities[name].decision_split.remeasure_mode()
    if first != decision.NEXT_SETTING:
        order = [(best, first)] + [(c, decision.NEXT_SETTING) for c in cands[1:]]
    elif len(cands) == 1:
        order = [(best, decision.MOVE_AWAY)]
    else:
        k = (rnd + 1) % len(cands)
        order = [(c, decision.MOVE_AWAY if c.index == best.index else decision.NEXT_SETTING)
                 for c in cands[k:] + cands[:k]]
    if moves is None:
        return order[0]
    last_resort = None
    for s, mode in order:
        why = moves.refused(plan, at, s.index, mode)
        if why is None:
            return s, mode
        if mode == decision.MOVE_AWAY and at == s.index:     # the away and back refused: stay?
            stay = decision.mode_without_away(s.entities[name].decision_split)
            if stay == decision.IN_PLACE and moves.refused(plan, at, s.index, stay) is None:
                add_note(notes, f"setting {s.index}: {why}; re-measured in place (the looks share the error)")
                return s, stay
            last_resort = last_resort or s
        add_note(notes, why)
    if last_resort is not None and moves.refused(plan, at, last_resort.index, decision.IN_PLACE) is None:
        add_note(notes, f"setting {last_resort.index}: re-measured in place, the only checked look left")
        return last_resort, decision.IN_PLACE
    return None


def add_note(notes: list | None, text: str) -> None:
    if notes is not None and text not in notes:
        notes.append(text)


_CHECKED: dict[tuple, tuple[bool, str]] = {}     # (plan, model, a, s, away mm) -> (ok, why): kept in memory


class MoveCheck:
    """The re-measure moves a plan may make on a cell with a collision model: each move a -> s
    (a == s: the away and back) checked by planner/collision/remeasure.py ``remeasure_moves``
    at its first use, the verdict kept in memory by (plan digest, model digest, a, s, away mm)
    for the process (a later part, run or HMI selection of the same plan on the same cell asks
    again for free). Lazily: the pocket block's 49 cost 1.4 s at run start (n * n for n
    settings), one about 60 ms, and most parts make none. A refused revisit goes along the
    tour where it can (:meth:`path`), and a part that ends where the next part's first move is
    refused goes on along the tour to the last setting (:meth:`park`): the plan checked the
    tour's moves, from the joints it records, and the last setting -> the first."""

    def __init__(self, model, away_mm: float):
        self.model, self.away_mm = model, float(away_mm)

    def allowed(self, plan, a: int, s: int, away_mm: float | None = None) -> tuple[bool, str]:
        """(ok, why refused) of the move from setting a to s (a == s: away by ``away_mm``, default
        the cycle's, and back)."""
        away = self.away_mm if away_mm is None else float(away_mm)
        key = (plan.plan_digest, self.model.digest, a, s, away)
        if key not in _CHECKED:
            _CHECKED[key] = self._check(plan, a, s, away)
        return _CHECKED[key]

    def _check(self, plan, a: int, s: int, away_mm: float) -> tuple[bool, str]:
        from planner.collision.remeasure import remeasure_moves

        byi = {st.index: st for st in plan.settings}
        rec = {int(r.get("index", i)): r for i, r in enumerate((plan.model or {}).get("settings") or [])}
        if a not in byi or s not in byi or rec.get(a, {}).get("joints_rad") is None or \
                rec.get(s, {}).get("joints_rad") is None:
            return False, "the plan records no joints for it"
        n = max(byi) + 1
        poses = [byi[i].base_T_tcp if i in byi else np.eye(4) for i in range(n)]
        joints = [np.asarray(rec[i]["joints_rad"], float) if i in rec else np.zeros(6) for i in range(n)]
        vias = [list(byi[i].via_base_T_tcp) if i in byi else [] for i in range(n)]
        try:
            mv = remeasure_moves(self.model, poses, joints, vias, away_mm, pairs=[(a, s)])[0]
        except Exception as e:                          # fail safe: a check that fails refuses
            return False, f"check failed ({type(e).__name__}: {e})"
        return mv.ok, mv.reason

    def path(self, plan, at: int | None, s: int, mode: str) -> tuple[list[int] | None, str | None]:
        """How the arm reaches setting ``s`` in ``mode`` from ``at`` -> (hops, note): the settings
        it passes through first, in tour order ([]: the direct move, or none: already there and
        not moving away), and why not directly (None if it is); hops None: no checked way, the
        note says why. A refused revisit a -> s goes along the tour a -> a+1 -> ... -> s where
        there is a setting between (each the plan's own checked move); else it is not made."""
        if at is None:
            return None, f"to setting {s}: where the arm is is not known (no checked move from there)"
        if at == s and mode != decision.MOVE_AWAY:
            return [], None
        ok, why = self.allowed(plan, at, s)
        if ok:
            return [], None
        if at == s:
            return None, f"the away and back at setting {s} refused: {why}"
        hops = tour(plan, at, s)
        if not hops:
            return None, f"the revisit {at} -> {s} refused: {why}"
        return hops, f"the revisit {at} -> {s} refused ({why}): along the tour through {hops}"

    def refused(self, plan, at: int | None, s: int, mode: str) -> str | None:
        """Why there is no checked way to setting ``s`` in ``mode`` from ``at`` (:meth:`path`), or None."""
        hops, why = self.path(plan, at, s, mode)
        return why if hops is None else None

    def park(self, plan, at: int | None) -> tuple[list[int], str | None]:
        """Where the arm goes at the end of a part so that the next part's first move (to the
        first setting) is a checked one: ([], None) if the move at -> first is allowed (or at is
        the last setting, whose move on the tour checked), else the tour on to the last setting
        (its settings, the last included) and why."""
        first, last = plan.settings[0].index, plan.settings[-1].index
        if at is None or at == last or (at == first and not plan.settings[0].via_base_T_tcp):
            return [], None
        ok, why = self.allowed(plan, at, first, 0.0 if at == first else None)
        if ok:
            return [], None
        hops = tour(plan, at, last) + [last]
        return hops, f"the next part's move {at} -> {first} refused ({why}): along the tour to setting {last}"


def tour(plan, a: int, s: int) -> list[int]:
    """The settings strictly between setting a and setting s along the plan's tour (its order,
    the last followed by the first)."""
    order = [st.index for st in plan.settings]
    i, j = order.index(a), order.index(s)
    n = len(order)
    return [order[(i + k) % n] for k in range(1, (j - i) % n)]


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
