"""A move checked along the path the robot really takes, with a certified clearance.

- **moveJ**: the joints interpolate linearly, q(s) = qa + s (qb - qa), 0 <= s <= 1.
- **moveL** (what the sequencer sends: drivers/ur_rtde_session.py moveL): the flange's
  position runs on the straight line and its orientation on the shortest rotation (the
  UR controller's linear move); the joints follow by inverse kinematics, each step the
  solution nearest the previous joints (the branch the arm is in). A jump of a joint by more
  than ``MAX_BRANCH_JUMP_RAD`` over a vanishing step is a wrist / elbow singularity or a
  branch change the controller would refuse: the move fails, naming the joint.

The step (conservative advancement; Schwarzer, Saha and Latombe, "Adaptive dynamic collision
checking for single and multiple articulated robots in complex environments", IEEE T-RO
21(3), 2005), object by object. Arm object a (a link envelope, or the camera body) rides on
DH frame k_a, so only joints j < k_a move it, and a joint step dq moves any of its points by
at most sum_{j < k_a} (R_aj + m_a) |dq_j|: R_aj is the largest distance of a's points from
joint j's axis at the sample (its bounding spheres', planner/collision/scene.py Scene.reach)
and m_a what that distance can grow by during a step that moves the points by at most m_a.
With d_a the object's environment distance at the sample (exact, or a lower bound from the
part's convex hull, which only shortens the step) and its margin m_a = d_a - c (c the
required clearance), a step with that sum at most m_a for every object keeps every object
at least c from the environment at every configuration between the samples. Self pairs
(links two joints apart or more, the camera) the same way, relative to each other: the
joints between their frames move one against the other; their margin is their distance
less ``SELF_MIN_MM`` (1 mm), so they never touch between samples. Where a margin is
below ``MIN_ADVANCE_MM`` the step uses that much, so the certificate is c - MIN_ADVANCE_MM
(1 mm) where the path hugs the clearance, c elsewhere (self pairs: > 0); a sample closer
than c (a self pair closer than 1 mm) fails the move. The bound is geometric, so it holds on
this path at any speed, the arm's maximum joint speeds included (the path does not change
with the speed). Between two moveL samples the joints are taken as linear (the IK samples
are at most ``MAX_MOVEL_STEP_MM`` / ``MAX_MOVEL_STEP_RAD`` apart, where that is exact to
second order).

Via-point candidates are first looked at coarsely (:func:`scan_movel`: a sample every 40 mm,
inverse kinematics and distance only): a candidate the scan refutes is not walked; a chain is
accepted only by the certified walk.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.collision.kernels import newton_ik
from planner.collision.links import dh_arrays
from planner.collision.model import CollisionModel
from planner.collision.scene import SELF_MIN_MM, Sample
from common.transforms import matrix_from_rotvec, rotvec_from_matrix
from planner.kinematics import inverse, within_limits

MIN_ADVANCE_MM = 1.0
MAX_MOVEL_STEP_MM = 50.0
MAX_MOVEL_STEP_RAD = 0.12
MAX_BRANCH_JUMP_RAD = 0.5
MAX_SAMPLES = 20000
SCAN_STEP_MM = 40.0       # the coarse scan's step (scan_movel)
REFINE_MM = 25.0          # the part's mesh is asked (not only its hull) for objects this near the clearance


@dataclass
class PathCheck:
    """The result of one move: passed, the smallest sampled clearance (mm) and its pair, the
    joints at the end, the number of samples, and why it failed (empty when it passed)."""
    ok: bool
    min_clearance_mm: float
    pair: tuple[str, str]
    q_end: np.ndarray | None
    samples: int
    reason: str = ""
    where: float = float("nan")          # path fraction of the failure


BIG_MM = 1e5               # an object with nothing near (no obstacle of its pairs): its margin


def _margins(model: CollisionModel, smp: Sample, need: float):
    """Each arm object's and self pair's margin at a sample (floored at MIN_ADVANCE_MM, capped
    at BIG_MM), or None when the sample itself is too close."""
    m, ms = smp.env - need, smp.self_d - SELF_MIN_MM
    if (m < 0).any() or (ms < 0).any():
        return None
    return np.clip(m, MIN_ADVANCE_MM, BIG_MM), np.clip(ms, MIN_ADVANCE_MM, BIG_MM)


def _self_reach(model: CollisionModel, R: np.ndarray) -> np.ndarray:
    """The reach rows of each self pair (i, k): object k's, for the joints between them (the
    only ones that move k relative to i)."""
    sc = model.scene
    out = np.zeros((len(sc.self_pairs), 6))
    for p, (i, k) in enumerate(sc.self_pairs):
        lo, hi = sc.frame[i], sc.frame[k]
        out[p, lo:hi] = R[k, lo:hi]
    return out


def _ratio(model: CollisionModel, R: np.ndarray, mg, dq) -> float:
    """How many times joint step |dq| the certificate allows (>= 1: the step is certified):
    min over objects of margin / (sum_j (R_aj + margin) |dq_j|) (module docstring)."""
    m, ms = mg
    v = np.abs(np.asarray(dq, float))
    moved = (R + m[:, None]) @ v
    moved_self = (_self_reach(model, R) + ms[:, None]) @ v
    with np.errstate(divide="ignore"):
        r = min(float(np.min(m / moved)), float(np.min(ms / moved_self)) if len(ms) else np.inf)
    return r


def _fail(model: CollisionModel, smp: Sample, q, n, s, best) -> PathCheck:
    c = model.clearance_of(smp)
    what = "contact" if c.in_contact else f"{c.distance_mm:.1f} mm apart, under the clearance"
    return PathCheck(False, min(best[0], c.distance_mm), c.self_contacts[0] if c.self_contacts else c.pair, q, n,
                     f"{what}: {c.names()}", s)


def check_movej(model: CollisionModel, qa, qb, need_mm: float | None = None) -> PathCheck:
    """The joint move qa -> qb (rad), certified to keep ``need_mm`` (None: the model's
    clearance; module docstring)."""
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    s, n, best = 0.0, 0, (np.inf, ("", ""))
    need = model.clearance_mm if need_mm is None else need_mm
    while n < MAX_SAMPLES:
        q = qa + s * (qb - qa)
        smp = model.sample(q, need + REFINE_MM)
        n += 1
        if smp.best < best[0]:
            best = (smp.best, smp.pair)
        mg = _margins(model, smp, need)
        if mg is None:
            return _fail(model, smp, q, n, s, best)
        if s >= 1.0:
            return PathCheck(True, best[0], best[1], qb, n)
        s = min(1.0, s + _ratio(model, model.scene.reach(smp.F), mg, qb - qa))
    return PathCheck(False, best[0], best[1], q, n, f"more than {MAX_SAMPLES} samples (hugging the clearance)", s)


def line_pose(Ta: np.ndarray, Tb: np.ndarray, s: float) -> np.ndarray:
    """The flange pose at fraction s of the linear move Ta -> Tb (position on the line,
    orientation on the shortest rotation)."""
    rel = rotvec_from_matrix(Tb[:3, :3] @ Ta[:3, :3].T)
    T = np.eye(4)
    T[:3, :3] = matrix_from_rotvec(s * rel) @ Ta[:3, :3]
    T[:3, 3] = Ta[:3, 3] + s * (Tb[:3, 3] - Ta[:3, 3])
    return T


class Line:
    """The linear move Ta -> Tb, its rotation computed once (:func:`line_pose`)."""

    def __init__(self, Ta, Tb) -> None:
        self.Ta, self.Tb = np.asarray(Ta, float), np.asarray(Tb, float)
        self.rel = rotvec_from_matrix(self.Tb[:3, :3] @ self.Ta[:3, :3].T)

    def pose(self, s: float) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = matrix_from_rotvec(s * self.rel) @ self.Ta[:3, :3]
        T[:3, 3] = self.Ta[:3, 3] + s * (self.Tb[:3, 3] - self.Ta[:3, 3])
        return T


def _newton_ik(model: Any, T: np.ndarray, q0: np.ndarray, iters: int = 8) -> np.ndarray | None:
    """Newton steps on the pose error from q0 (planner/collision/kernels.py newton_ik): the
    solution of the branch q0 is in, for a pose a small step away; None when it does not
    converge to 1e-5 mm / 1e-8 rad (the caller then takes the closed form)."""
    q, ok = newton_ik(np.ascontiguousarray(T, dtype=float), np.asarray(q0, float), *dh_arrays(model.arm), iters)
    return q if ok else None


def follow_ik(model: Any, T, q_prev, guess=None) -> np.ndarray | None:
    """The IK solution of flange pose T nearest q_prev (the 2 pi copy nearest it), within the
    limits of ``model.arm`` (a CollisionModel, or anything with an ``arm``):
    Newton from q_prev when it converges to a solution near it, else the closed form's nearest.
    None when there is none, or when the solution near q_prev is outside the limits (the path
    runs into a joint limit: any other solution is a jump)."""
    T = np.asarray(T, float)
    q = _newton_ik(model, T, np.asarray(q_prev if guess is None else guess, float))
    if q is not None and np.max(np.abs(q - q_prev)) < MAX_BRANCH_JUMP_RAD:
        return q if bool(within_limits(q, model.arm)) else None
    sols = inverse(T, model.arm)
    if not len(sols):
        return None
    sols = sols + 2 * np.pi * np.round((q_prev - sols) / (2 * np.pi))
    sols = sols[within_limits(sols, model.arm)]
    if not len(sols):
        return None
    out: np.ndarray = sols[np.argmin(np.max(np.abs(sols - q_prev), axis=1))]
    return out


def _line_step_limit(Ta, Tb) -> float:
    """The largest path fraction between moveL IK samples."""
    dist = float(np.linalg.norm(Tb[:3, 3] - Ta[:3, 3]))
    ang = float(np.linalg.norm(rotvec_from_matrix(Tb[:3, :3] @ Ta[:3, :3].T)))
    return min(1.0, MAX_MOVEL_STEP_MM / max(dist, 1e-9), MAX_MOVEL_STEP_RAD / max(ang, 1e-9))


def _jump(q, dq, n, s, best) -> PathCheck:
    j = int(np.argmax(dq))
    return PathCheck(False, best[0], best[1], q, n, f"joint {j + 1} jumps {dq[j]:.2f} rad on the line: "
                     "a singularity or a branch change (the controller stops)", s)


def check_movel(model: CollisionModel, Ta, Tb, qa) -> PathCheck:
    """The linear move from flange pose Ta (the arm at joints qa) to Tb, certified to keep the
    model's clearance; fails at a singularity, a branch change or the joint limits."""
    line = Line(Ta, Tb)
    q, need = np.asarray(qa, float), model.clearance_mm
    smax = _line_step_limit(line.Ta, line.Tb)
    s, n, best, ds, dq_prev, vel = 0.0, 0, (np.inf, ("", "")), smax, None, None
    while n < MAX_SAMPLES:
        smp = model.sample(q, need + REFINE_MM)
        n += 1
        if smp.best < best[0]:
            best = (smp.best, smp.pair)
        mg = _margins(model, smp, need)
        if mg is None:
            return _fail(model, smp, q, n, s, best)
        if s >= 1.0:
            return PathCheck(True, best[0], best[1], q, n)
        R = model.scene.reach(smp.F)
        # the first try: the last step's joint motion scaled to what this sample's margins allow
        ds = min(smax, 1.0 - s, 0.9 * ds * _ratio(model, R, mg, dq_prev) if dq_prev is not None else smax)
        while True:
            q2 = follow_ik(model, line.pose(s + ds), q, None if vel is None else q + vel * ds)
            if q2 is None:
                return PathCheck(False, best[0], best[1], q, n, "no inverse kinematics within the joint "
                                 "limits on the line (out of reach or at a joint limit)", s + ds)
            dq = np.abs(q2 - q)
            jump = float(np.max(dq)) > MAX_BRANCH_JUMP_RAD
            r = _ratio(model, R, mg, dq)
            if r >= 1.0 and (not jump or ds < 1e-6):
                break
            if ds < 1e-6:
                return _jump(q, dq, n, s, best)
            ds *= 0.5 if jump or r >= 1.0 else max(0.9 * r, 0.05)
        if jump:
            return _jump(q, dq, n, s, best)
        vel, dq_prev = (q2 - q) / ds, dq      # the next IK's first guess: the joints' rate on the line
        s, q = (1.0 if s + ds >= 1.0 - 1e-12 else s + ds), q2
    return PathCheck(False, best[0], best[1], q, n, f"more than {MAX_SAMPLES} samples (hugging the clearance)", s)


def scan_movel(model: CollisionModel, Ta, Tb, qa, step_mm: float = SCAN_STEP_MM):
    """A coarse look at the linear move Ta -> Tb from joints qa, to refute a move cheaply before
    the certified walk: a sample every ``step_mm`` of flange motion (and at most
    MAX_MOVEL_STEP_RAD of rotation). -> (the failed PathCheck or None, the joints at the end or
    None, samples): failed when a sample has no inverse kinematics within the limits or comes
    closer than the clearance (a move the walk would refuse, or pass only within its 1 mm);
    the joints None when the scan cannot tell (a joint jumps between its samples: the walk decides)."""
    line = Line(Ta, Tb)
    dist = float(np.linalg.norm(line.Tb[:3, 3] - line.Ta[:3, 3]))
    k = max(1, int(np.ceil(max(dist / step_mm, float(np.linalg.norm(line.rel)) / MAX_MOVEL_STEP_RAD))))
    q, best = np.asarray(qa, float), (np.inf, ("", ""))
    for i in range(1, k + 1):
        q2 = follow_ik(model, line.pose(i / k), q)
        if q2 is None:
            return PathCheck(False, best[0], best[1], q, i, "no inverse kinematics within the joint limits on "
                             "the line (out of reach or at a joint limit)", i / k), None, i
        if float(np.max(np.abs(q2 - q))) > MAX_BRANCH_JUMP_RAD:
            return None, None, i
        q = q2
        smp = model.sample(q)
        best = min(best, (smp.best, smp.pair))
        if smp.best < model.clearance_mm or bool((smp.self_d < SELF_MIN_MM).any()):
            return _fail(model, smp, q, i, i / k, best), None, i
    return None, q, k
