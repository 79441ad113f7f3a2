"""A plan's settings and the moves between them checked against the cell's collision model;
via-points where the direct move collides.

The moves are the ones the sequencer makes (controller/sequencer/inspection.py): linear
moves (moveL) to each setting in the plan's order; the first setting of every part is
reached from the home pose (the first part) or from the last setting (every later part),
so that move is checked from both. For each setting every IK branch within the joint limits
is checked with all links: a setting whose every branch collides is refused naming the
pair; the move arrives in the branch the arm's path leads to (moveL keeps the branch), and
its joints are recorded.

Where the direct move collides (or crosses a singularity), via-points are tried in turn,
each chain of linear moves checked as a whole: a retreat along the camera axes (away from
the part) at the start and the goal, the same with a transit at a safe height between, then
the same through the home pose (the way round the arm's base, between views on its two sides), then
single via-points drawn in the box around both poses (seeded, deterministic). The first that
passes is kept; none: :class:`MotionRefused` naming the pair of the direct move.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.collision.model import CollisionModel
from planner.collision.path import PathCheck, check_movel, line_pose, scan_movel
from planner.kinematics import solutions_within_limits

RETREATS_MM = (100.0, 200.0)
TRANSIT_ABOVE_MM = 250.0
SAMPLED_VIAS = 40


class MotionRefused(ValueError):
    """A setting or a move the collision model cannot make safe; the message names the pair.
    ``setting``: the refused setting's index, or ``move``: (from: "home" or a setting index,
    to: a setting index) of the refused move (None when neither: the home pose)."""

    def __init__(self, message: str, setting: int | None = None, move: tuple | None = None):
        super().__init__(message)
        self.setting, self.move = setting, move


@dataclass
class SettingCheck:
    index: int
    branches: int                 # IK branches within the joint limits
    free: int                     # of them, keeping the clearance
    best_clearance_mm: float
    best_pair: tuple[str, str]
    limit_margin_rad: float       # the best free branch's smallest distance to a joint limit
    q_best: np.ndarray | None = None   # that branch: the most clearance (counted to 100 mm), then margin
    ranked: list = field(default_factory=list)   # every free branch, best first


@dataclass
class MoveCheck:
    to: int
    starts: list                  # "home" or a setting index
    via: list = field(default_factory=list)      # flange poses (4, 4) before the setting
    min_clearance_mm: float = float("nan")
    pair: tuple[str, str] = ("", "")
    samples: int = 0
    strategy: str = "direct"


def _branch_name(q: np.ndarray) -> str:
    return (f"shoulder q1 {q[0]:+.2f}, elbow q3 {'+' if q[2] >= 0 else '-'} ({q[2]:+.2f}), "
            f"wrist q5 {'+' if q[4] >= 0 else '-'}")


def check_setting(model: CollisionModel, index: int, base_T_tcp) -> SettingCheck:
    """Every IK branch of one setting with all links; MotionRefused when every branch collides
    (or none is within the joint limits), naming the pair of each branch."""
    sols = solutions_within_limits(np.asarray(base_T_tcp, float), model.arm)
    lo, hi = np.asarray(model.arm.q_min), np.asarray(model.arm.q_max)
    rows = []
    for q in sols:
        c = model.clearance(q)
        ok = not c.self_contacts and c.distance_mm >= model.clearance_mm
        margin = float(np.min(np.minimum(q - lo, hi - q)))
        rows.append((ok, min(c.distance_mm, 100.0), margin, c, q))
    free = [r for r in rows if r[0]]
    if not free:
        if not rows:
            raise MotionRefused(f"setting {index}: no inverse-kinematics solution within the joint limits", index)
        why = "; ".join(f"{_branch_name(q)}: {c.names()} "
                        f"({'contact' if c.in_contact else f'{c.distance_mm:.1f} mm'})" for _, _, _, c, q in rows)
        raise MotionRefused(f"setting {index}: every IK branch collides or comes closer than "
                            f"{model.clearance_mm:g} mm: {why}", index)
    free.sort(key=lambda r: (r[1], r[2]), reverse=True)
    best = free[0]
    return SettingCheck(index, len(rows), len(free), best[3].distance_mm, best[3].pair, best[2], best[4],
                        [r[4] for r in free])


def _movel(model: CollisionModel, T, P, q) -> PathCheck:
    """check_movel, each segment checked once per model (candidates share segments, and the
    tour re-walks the moves it planned)."""
    key = (np.round(T, 9).tobytes(), np.round(q, 9).tobytes(), np.round(np.asarray(P, float), 9).tobytes())
    memo = model.memo
    if key not in memo:
        memo[key] = check_movel(model, T, P, q)
    return memo[key]


def _scan(model: CollisionModel, T, P, q):
    """scan_movel, each exact (T, P, q) scanned once per model memo (a move's via chains share
    segments: 15 % of the pocket block's scans repeat one). The key is the exact bytes, so a
    repeat gets the very answer a new scan would."""
    key = ("scan", np.asarray(T, float).tobytes(), np.asarray(P, float).tobytes(), np.asarray(q, float).tobytes())
    memo = model.memo
    if key not in memo:
        memo[key] = scan_movel(model, T, P, q)
    return memo[key]


def _refuted(model: CollisionModel, Ta, qa, poses) -> tuple[PathCheck | None, int]:
    """The coarse scan of a chain (planner/collision/path.py scan_movel): (the failed check when
    it shows the chain cannot pass, else None; samples)."""
    T, q, n = np.asarray(Ta, float), np.asarray(qa, float), 0
    for P in poses:
        bad, q2, k = _scan(model, T, P, q)
        n += k
        if bad is not None or q2 is None:
            return bad, n
        T, q = np.asarray(P, float), q2
    return None, n


def _scan_chain(model: CollisionModel, Ta, qa, poses) -> tuple[PathCheck, int]:
    """The chain scanned, then walked unless the scan refutes it (:func:`_chain`)."""
    bad, k = _refuted(model, Ta, qa, poses)
    if bad is not None:
        return bad, k
    r, n = _chain(model, Ta, qa, poses)
    return r, n + k


def _chain(model: CollisionModel, Ta, qa, poses) -> tuple[PathCheck, int]:
    """Linear moves Ta -> poses[0] -> ... -> poses[-1] from joints qa -> (the worst segment's
    check, or the failing one; total samples)."""
    T, q, worst, n = np.asarray(Ta, float), np.asarray(qa, float), None, 0
    for P in poses:
        r = _movel(model, T, P, q)
        n += r.samples
        if not r.ok:
            return r, n
        if worst is None or r.min_clearance_mm < worst.min_clearance_mm:
            worst = r
        assert r.q_end is not None          # a passed move ends somewhere
        T, q = np.asarray(P, float), r.q_end
    assert worst is not None
    out = PathCheck(True, worst.min_clearance_mm, worst.pair, q, n)
    return out, n


def _retreat(model: CollisionModel, T, r: float) -> np.ndarray:
    """The flange pose moved by r mm against the camera's viewing axis."""
    z_cam = (np.asarray(T, float) @ model.tcp_T_cam)[:3, 2]
    out = np.array(T, float)
    out[:3, 3] -= r * z_cam
    return out


def _lifted(T, z: float) -> np.ndarray:
    out = np.array(T, float)
    out[2, 3] = z
    return out


def via_candidates(model: CollisionModel, Ta, Tb, seed: int = 0, home_T=None):
    """(strategy, via poses) to try, in order (module docstring)."""
    top = max([float(mesh.bounds[1, 2] + T[2, 3]) for name, (mesh, T) in model.env.items() if name != "table"]
              or [0.0])
    for r in RETREATS_MM:
        yield f"retreat {r:g} mm", [_retreat(model, Ta, r), _retreat(model, Tb, r)]
    for r in RETREATS_MM:
        a, b = _retreat(model, Ta, r), _retreat(model, Tb, r)
        z = max(a[2, 3], b[2, 3], top + TRANSIT_ABOVE_MM)
        yield f"retreat {r:g} mm, transit at z {z:.0f} mm", [a, _lifted(a, z), _lifted(b, z), b]
    if home_T is not None:                # through the home pose: the way round the arm's base
        H = np.asarray(home_T, float)
        for r in RETREATS_MM:
            a, b = _retreat(model, Ta, r), _retreat(model, Tb, r)
            yield f"retreat {r:g} mm, through home", [a, H, b]
            z = max(a[2, 3], b[2, 3], top + TRANSIT_ABOVE_MM)
            yield f"retreat {r:g} mm, transit at z {z:.0f} mm through home", [a, _lifted(a, z), H, _lifted(b, z), b]
    rng = np.random.default_rng(seed)
    lo = np.minimum(Ta[:3, 3], Tb[:3, 3]) - 300.0
    hi = np.maximum(Ta[:3, 3], Tb[:3, 3]) + 300.0
    lo[2] = max(lo[2], top)
    for k in range(SAMPLED_VIAS):
        V = line_pose(Ta, Tb, 0.5)
        V[:3, 3] = rng.uniform(lo, np.maximum(hi, lo + 1.0))
        yield f"sampled via-point {k}", [V]


def plan_move(model: CollisionModel, starts: list, Tb, to: int, labels: list, seed: int = 0,
              home_T=None) -> MoveCheck:
    """The move to flange pose Tb from every start (T, q): direct, else the first via-point
    chain that passes from all of them. MotionRefused naming the direct move's pair. Each
    (starts, goal, labels, seed) planned once per model memo (the choice's orders share moves)."""
    b = lambda a: np.round(np.asarray(a, float), 9).tobytes()  # noqa: E731
    key = ("move", tuple((b(T), b(q)) for T, q in starts), b(Tb), to, tuple(map(str, labels)), seed,
           None if home_T is None else b(home_T))
    if key not in model.memo:
        try:
            model.memo[key] = _plan_move(model, starts, Tb, to, labels, seed, home_T)
        except MotionRefused as exc:
            model.memo[key] = exc
    got = model.memo[key]
    if isinstance(got, MotionRefused):
        raise MotionRefused(str(got), got.setting, got.move)
    return got


def _plan_move(model: CollisionModel, starts: list, Tb, to: int, labels: list, seed: int = 0,
               home_T=None) -> MoveCheck:
    """:func:`plan_move`, not memoized."""
    direct = [_scan_chain(model, T, q, [Tb]) for T, q in starts]
    if all(r.ok for r, _ in direct):
        worst = min((r for r, _ in direct), key=lambda r: r.min_clearance_mm)
        return MoveCheck(to, labels, [], worst.min_clearance_mm, worst.pair, sum(n for _, n in direct))
    bad = next(r for r, _ in direct if not r.ok)
    total = sum(n for _, n in direct)
    for T0, _ in starts[:1]:
        for strategy, vias in via_candidates(model, np.asarray(T0, float), np.asarray(Tb, float), seed + to,
                                                 home_T):
            res = []
            for T, q in starts:                  # every start, up to the first that fails
                res.append(_scan_chain(model, T, q, vias + [Tb]))
                total += res[-1][1]
                if not res[-1][0].ok:
                    break
            if len(res) == len(starts) and all(r.ok for r, _ in res):
                worst = min((r for r, _ in res), key=lambda r: r.min_clearance_mm)
                return MoveCheck(to, labels, vias, worst.min_clearance_mm, worst.pair, total, strategy)
    src = labels[[r.ok for r, _ in direct].index(False)]
    raise MotionRefused(f"move from {'home' if src == 'home' else f'setting {src}'} to setting {to}: "
                        f"{bad.reason} at {100 * bad.where:.0f} % of the path, and no via-point "
                        f"(retreat, transit height, through home, {SAMPLED_VIAS} sampled) avoids it",
                        move=(src, to))


def _tour(model: CollisionModel, poses: list, T, q, first: MoveCheck | None, seed: int, memo: dict):
    """The moves from (T, q) through every setting in order, the first one ``first`` when given
    (``memo``: the moves already planned, by destination and start joints).
    -> (move checks, arrival joints)."""
    moves, joints = [], []
    for i, P in enumerate(poses):
        key = (i, tuple(np.round(q, 9)))
        if i == 0 and first is not None:
            mv = first
        elif key in memo:
            mv = memo[key]
        else:
            mv = memo[key] = plan_move(model, [(T, q)], P, i, ["home" if i == 0 else i - 1], seed,
                                       memo["home"])
        r, _ = _chain(model, T, q, mv.via + [P])
        moves.append(mv)
        T, q = np.asarray(P, float), r.q_end
        joints.append(q)
    return moves, joints


def home_branches(model: CollisionModel, home_T) -> list:
    """The arm's free IK branches at the home pose, best first: the most clearance (counted to
    100 mm), then joint-limit margin (:func:`check_setting`); MotionRefused when there is none."""
    try:
        c = check_setting(model, -1, home_T)
    except MotionRefused as exc:
        raise MotionRefused(str(exc).replace("setting -1", "the home pose")) from None   # neither field
    return c.ranked


def home_branch(model: CollisionModel, home_T) -> np.ndarray:
    """The best of :func:`home_branches`."""
    out: np.ndarray = home_branches(model, home_T)[0]
    return out


def check_motion(model: CollisionModel, poses: list, home_T, home_q=None, seed: int = 0):
    """Every setting (flange poses in the plan's order) and every move of the sequencer's cycle,
    from the home joints ``home_q`` (None: :func:`home_branch`).
    -> (setting checks, move checks, the joints each setting is reached in). MotionRefused."""
    if not model.keep_memo:
        model.memo.clear()              # each linear move checked once per plan (_movel)
    checks = [check_setting(model, i, T) for i, T in enumerate(poses)]
    if not poses:
        return checks, [], []
    home_q = home_branch(model, home_T) if home_q is None else home_q
    home = (np.asarray(home_T, float), np.asarray(home_q, float))
    memo: dict = {"home": home[0]}
    moves, joints = _tour(model, poses, *home, None, seed, memo)
    if len(poses) > 1:
        # every later part's first move starts at the last setting: plan it from both starts
        last = (np.asarray(poses[-1], float), joints[-1])
        first = plan_move(model, [home, last], poses[0], 0, ["home", len(poses) - 1], seed, home[0])
        moves, joints = _tour(model, poses, *home, first, seed, memo)
        if np.max(np.abs(joints[-1] - last[1])) > 1e-6:
            first = plan_move(model, [home, (last[0], joints[-1])], poses[0], 0,
                              ["home", len(poses) - 1], seed, home[0])
            moves, joints2 = _tour(model, poses, *home, first, seed, memo)
            if np.max(np.abs(joints2[-1] - joints[-1])) > 1e-6:
                raise MotionRefused("the first setting's move does not settle: the arm reaches the last "
                                    "setting in another IK branch every part", move=(len(poses) - 1, 0))
            joints = joints2
        _later_parts(model, poses, moves, joints)
    return checks, moves, joints


def arrival_text(q, q_plan) -> str:
    """How arrival joints q differ from q_plan: a joint wound by whole turns (the same pose) or
    another IK branch."""
    dq = np.asarray(q, float) - np.asarray(q_plan, float)
    turns = np.rint(dq / (2 * np.pi))
    if np.max(np.abs(dq - 2 * np.pi * turns)) <= 1e-3:
        return "with " + ", ".join(f"joint {j + 1} {int(t):+d} turn" for j, t in enumerate(turns) if t)
    return "in another IK branch"


def _later_parts(model: CollisionModel, poses: list, moves: list, joints: list) -> None:
    """Every later part's pass: the move from the last setting arrives at the first in joints
    that may differ from the first part's (a wrist wound a whole turn: the same pose, but a
    joint limit nearer), and the tour's moves (their via-points) run on from there. Each must
    pass, and the pass must end at the last setting in the joints it started from (settled).
    MotionRefused naming the move, as the move from the last setting to the first (the order's
    pair that leads there)."""
    n = len(poses)
    r, _ = _chain(model, poses[-1], joints[-1], moves[0].via + [poses[0]])
    assert r.q_end is not None                        # plan_move passed this chain
    if np.max(np.abs(r.q_end - joints[0])) <= 1e-6:
        return
    how = arrival_text(r.q_end, joints[0])
    T, q = np.asarray(poses[0], float), r.q_end
    for i in range(1, n):
        r, _ = _chain(model, T, q, moves[i].via + [poses[i]])
        if not r.ok:
            raise MotionRefused(f"every later part: the move from setting {n - 1} arrives at setting 0 {how} (against the first "
                                f"part's joints), and from there the move from setting {i - 1} to setting {i} fails: "
                                f"{r.reason} at {100 * r.where:.0f} % of the path", move=(n - 1, 0))
        assert r.q_end is not None
        T, q = np.asarray(poses[i], float), r.q_end
    if np.max(np.abs(q - joints[-1])) > 1e-6:
        raise MotionRefused(f"every later part: the move from setting {n - 1} arrives at setting 0 {how}, and the "
                            f"pass then reaches setting {n - 1} {arrival_text(q, joints[-1])} (it does not settle)",
                            move=(n - 1, 0))
