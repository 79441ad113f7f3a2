"""The sequencer's re-measure moves checked against the collision model (issue 20; docs/motion.md
"Re-measure moves"). Not part of planning: a check of a plan's record.

The plan's moves (planner/collision/motion.py) are the tour's: home -> first, each setting to
the next, the last to the first. A re-measure (controller/sequencer/inspection.py, remeasure.py)
makes others:
- **out of order**: to re-measure an entity at setting s, the arm goes from wherever it is
  (after the pass, the last setting; later, the setting of the previous re-measure) through
  s's via-points (planned for the move from s's predecessor) to s;
- **away and back**: at s, the flange retracted along its own -z by the cycle's
  ``remeasure_away_mm`` (CycleConfig, 20 mm by default), then s's via-points and s.

:func:`remeasure_moves` checks every one of them (each directed pair a -> s, and a -> a as
the away and back) along its real path, with the certified walk (planner/collision/path.py), from
the joints the plan records at a; a move that ends in another IK branch than the plan records
at s is refused too (the setting's checks and the next moves assumed that branch), and so is
one that arrives with a joint wound by a whole turn (the same pose, but the moves on were
checked from the plan's joints: a joint limit may be nearer)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.collision.model import CollisionModel
from planner.collision.motion import _scan_chain, arrival_text

AWAY_MM = 20.0          # controller/sequencer/cycle_config.py CycleConfig.remeasure_away_mm's default


@dataclass
class RemeasureMove:
    src: int                      # the setting the arm is at
    to: int                       # the setting re-measured (src == to: away and back)
    ok: bool
    reason: str = ""              # why refused
    min_clearance_mm: float = float("nan")
    pair: tuple[str, str] = ("", "")


def _arrival(q, q_plan) -> str:
    """Why an arrival in joints q is not the plan's q_plan (motion.arrival_text)."""
    how = arrival_text(q, q_plan)
    if how.startswith("with"):
        return f"arrives {how} from the plan's joints (the same pose; the moves on were checked from the plan's)"
    return "arrives in another IK branch than the plan records"


def away_pose(base_T_tcp, away_mm: float) -> np.ndarray:
    """The flange retracted by ``away_mm`` along its own -z (as controller/sequencer/remeasure.py)."""
    T = np.eye(4)
    T[2, 3] = -float(away_mm)
    return np.asarray(base_T_tcp, float) @ T


def remeasure_moves(model: CollisionModel, poses: list, joints: list, vias: list,
                    away_mm: float = AWAY_MM, pairs=None) -> list[RemeasureMove]:
    """Every re-measure move of a plan: poses (flange, 4 x 4 each), the joints the plan records
    at each setting, each setting's via-points (its ``model.motion`` move's) -> one
    RemeasureMove per directed pair (a, s), a == s the away and back, in (a, s) order, or
    only those in ``pairs``."""
    n = len(poses)
    out = []
    for a, s in (pairs if pairs is not None else [(a, s) for a in range(n) for s in range(n)]):
        Ta, qa, Ts = poses[a], joints[a], poses[s]
        chain = ([away_pose(Ta, away_mm)] if a == s else []) + [np.asarray(V, float) for V in vias[s]] + [Ts]
        r, _ = _scan_chain(model, np.asarray(Ta, float), np.asarray(qa, float), chain)
        if not r.ok:
            out.append(RemeasureMove(a, s, False, r.reason, r.min_clearance_mm, r.pair))
        elif r.q_end is None or np.max(np.abs(r.q_end - np.asarray(joints[s], float))) > 1e-3:
            out.append(RemeasureMove(a, s, False, _arrival(r.q_end, joints[s]), r.min_clearance_mm, r.pair))
        else:
            out.append(RemeasureMove(a, s, True, "", r.min_clearance_mm, r.pair))
    return out
