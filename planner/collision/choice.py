"""The view choice that knows the arm (issue 20): the set cover's settings checked with all
links before the plan is built, refused ones replaced, and covers whose moves the arm cannot
make replaced by the next best (planner/coverage.py drives it; docs/motion.md).

1. :func:`free_cover`: the minimum set cover (planner/set_cover.py), each chosen setting
   checked (planner/collision/motion.py ``check_setting``: every IK branch within the joint
   limits with all links); a refused one is removed and the cover re-solved, with the
   program's undominated candidates (the few it can choose from) checked together from the
   second round on. It ends when every chosen setting passes: the cover is then the
   lexicographic optimum (size, worst P, objective) over the covers whose every setting
   has a collision-free IK branch (the program is exact and only refused candidates are
   removed). A cover whose first choice passes is the plain cover, byte for byte.
2. Moves (planner/coverage.py): the tour's order is checked (``apply_motion``); a refused
   move (from, to) is forbidden and the next cheapest order that avoids every forbidden
   move is tried (:func:`planner.tour.order_avoiding`), up to MAX_ORDERS; then the cover is
   excluded (minimum_cover ``exclude``) and step 1 runs again, up to MAX_COVERS covers. The
   plan is then optimal over all covers but the excluded ones, each of which was refused
   for its moves in every order tried. Nothing left: :class:`MotionRefused` naming each
   cover's refused moves and pairs.

Deterministic: the checks are, the programs are (HiGHS), and the orders are enumerated in a
fixed order."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from planner.collision.model import CollisionModel
from planner.collision.motion import MotionRefused, check_setting
from planner.set_cover import Cover, minimum_cover, undominated
from planner.tour import order_avoiding, tour_length

MAX_ROUNDS = 40      # set-cover re-solves after refused settings, per cover
MAX_ORDERS = 6       # orders of one cover whose moves are checked
MAX_COVERS = 5       # covers whose moves are checked


class ArmScreen:
    """Candidate settings checked with all links, each once (``check_setting``); ``why[i]``:
    None (a free IK branch) or the refusal's text naming each branch's pair. ``flange(i)``:
    candidate i's flange pose in the robot base frame (4, 4)."""

    def __init__(self, model: CollisionModel, flange: Callable[[int], np.ndarray]):
        self.model, self.flange = model, flange
        self.why: dict[int, str | None] = {}

    def refused_of(self, rows) -> list[int]:
        """The candidates of ``rows`` refused (checked now where not yet)."""
        out = []
        for i in (int(r) for r in rows):
            if i not in self.why:
                try:
                    check_setting(self.model, i, self.flange(i))
                    self.why[i] = None
                except MotionRefused as exc:
                    self.why[i] = str(exc).removeprefix(f"setting {i}: ")
            if self.why[i] is not None:
                out.append(i)
        return out

    @property
    def refused(self) -> list[int]:
        return sorted(i for i, w in self.why.items() if w is not None)

    @property
    def checked(self) -> int:
        return len(self.why)


def free_cover(covers, probability, cost, screen: ArmScreen, exclude=()) -> tuple[Cover, np.ndarray]:
    """The minimum cover (planner.set_cover.minimum_cover, ``exclude`` passed on) whose every
    chosen setting passes ``screen``; refused candidates removed and the program re-solved
    (module docstring, step 1). -> (the cover, covers with the refused candidates' rows
    cleared). MotionRefused after MAX_ROUNDS re-solves."""
    C = np.array(covers, bool)
    C[screen.refused] = False
    P = np.asarray(probability, float)
    for _ in range(MAX_ROUNDS):
        cover = minimum_cover(C, P, cost, exclude=exclude)
        bad = screen.refused_of(cover.chosen)
        if not bad:
            return cover, C
        C[bad] = False
        # the candidates the next program can choose from (8-18 of thousands): checked together
        protect = np.zeros(C.shape[0], bool)
        for S in exclude:
            protect[np.asarray(S, int)] = True
        keep = undominated(C, np.where(C, P, 0.0), None if cost is None else np.where(C, cost, 0.0),
                           protect if len(exclude) else None)
        C[screen.refused_of(keep)] = False
    raise MotionRefused(f"the arm's collision check refused {len(screen.refused)} of {screen.checked} candidate "
                        f"settings checked and the set cover still chose refused ones after {MAX_ROUNDS} re-solves")


@dataclass
class Choice:
    """:func:`choose`'s result: the cover, its order (rows), the order's cost, what ``attempt``
    returned for it, and each cover refused for its moves: (its rows, the refusals' texts)."""
    cover: Cover
    order: list
    tour_cost: float | None
    result: Any
    log: list = field(default_factory=list)


def choose(covers, probability, cost, screen: ArmScreen, first_order: Callable, attempt: Callable) -> Choice:
    """The arm-aware choice (module docstring): :func:`free_cover`, then its moves in order.

    first_order(chosen rows) -> (order (rows), its cost, the joint cost matrix with home first
    and then the chosen rows in their order); attempt(cover, order) -> the plan's parts for that
    order, or MotionRefused whose ``move`` is (a row or "home", a row). A cover with nothing to
    measure is returned with attempt's result for it. MotionRefused naming every cover's
    refused moves when no cover's moves pass."""
    exclude: list = []
    log: list = []
    for _ in range(MAX_COVERS):
        cover, _ = free_cover(covers, probability, cost, screen, exclude)
        if not cover.chosen.size and not exclude:      # nothing measurable: the plan is incomplete
            return Choice(cover, [], None, attempt(cover, []))
        if not cover.chosen.size:
            break
        chosen = [int(r) for r in cover.chosen]
        order, tour_cost, D = first_order(chosen)
        forbidden: set = set()
        tried: list = []
        msgs: list = []
        for _ in range(MAX_ORDERS):
            tried.append(tuple(chosen.index(r) + 1 for r in order))
            try:
                return Choice(cover, order, tour_cost, attempt(cover, order), log)
            except MotionRefused as exc:
                if exc.move is None:
                    raise
                msgs.append(str(exc))
                a, b = exc.move
                forbidden.add((0 if a == "home" else chosen.index(a) + 1, chosen.index(b) + 1))
            nxt = order_avoiding(D, forbidden, tried)
            if nxt is None:
                break
            order, tour_cost = [chosen[v - 1] for v in nxt[1:]], tour_length(D, nxt)
        log.append((chosen, msgs))
        exclude.append(chosen)
    raise MotionRefused(refusal_text(log) if log else "no cover left: every candidate setting that measures "
                        "some entity is refused by the arm's collision check")


def collision_reason(screen: ArmScreen, covers_before, probability, j: int) -> str | None:
    """Why entity j is unmeasured when every candidate measuring it was refused by the arm
    check (None when some was not): the refusal of the one with the best P."""
    rows = np.flatnonzero(np.asarray(covers_before, bool)[:, j])
    if not rows.size or any(screen.why.get(int(i)) is None for i in rows):
        return None
    best = int(rows[np.argmax(np.asarray(probability)[rows, j])])
    return (f"every candidate setting that measures it ({rows.size}) is refused by the arm's collision check; "
            f"the best (P {float(probability[best, j]):.4f}): {screen.why[best]}")


def refusal_text(log: list) -> str:
    """The final refusal: each cover tried, with its refused moves. ``log``: [(cover's settings
    as candidate indices, [MotionRefused text of each order tried])]."""
    parts = [f"cover {n + 1} ({len(c)} settings): " + "; ".join(dict.fromkeys(msgs)) for n, (c, msgs) in enumerate(log)]
    return (f"no cover's moves are collision-free ({len(log)} covers tried, up to {MAX_ORDERS} orders each): "
            + " | ".join(parts))
