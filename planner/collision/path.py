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
21(3), 2005): a joint step dq moves any point of the arm by at most sum_j rho_j |dq_j|
(rho_j bounds the distance of the points joint j carries from its axis: at the sample's
configuration, CollisionModel.reach_now, plus the step's own bound, since a step moving
points by at most m changes their distance to an axis by at most m; the configuration-free
bound is planner/collision/links.py reach_bounds; with a common bound, sum(r_i) * max|dq|). So from a
configuration with clearance d the next sample can be as far as the step that moves no
point by more than d - c (c the required clearance): every configuration between the two
keeps the clearance. Where d - c is below ``MIN_ADVANCE_MM`` the step moves points by that
much, so the certificate is c - MIN_ADVANCE_MM (1 mm) where the path hugs the clearance, c
elsewhere; a sample closer than c fails the move. The bound is geometric, so it holds on this path
at any speed, the arm's maximum joint speeds included (the path does not change with the
speed). Between two moveL samples the joints are taken as linear (the IK samples are at
most ``MAX_MOVEL_STEP_MM`` / ``MAX_MOVEL_STEP_RAD`` apart, where that is exact to second order).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.collision.links import frames
from planner.collision.model import CollisionModel
from common.transforms import matrix_from_rotvec, rotvec_from_matrix
from planner.kinematics import inverse, within_limits

MIN_ADVANCE_MM = 1.0
MAX_MOVEL_STEP_MM = 50.0
MAX_MOVEL_STEP_RAD = 0.12
MAX_BRANCH_JUMP_RAD = 0.5
MAX_SAMPLES = 20000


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


def _advance(model: CollisionModel, q, rate_mm: float, need_mm: float | None = None):
    """The clearance at q and the path step it allows at ``rate_mm`` (mm of point motion per
    unit of path fraction), keeping ``need_mm`` (None: the model's clearance).
    -> (Clearance, step or None when the sample is too close)."""
    c = model.clearance(q)
    margin = c.distance_mm - (model.clearance_mm if need_mm is None else need_mm)
    if c.self_contacts or margin < 0:
        return c, None
    return c, max(margin, MIN_ADVANCE_MM) / max(rate_mm, 1e-9)


def _fail(c, q, n, s, best) -> PathCheck:
    what = "contact" if c.in_contact else f"{c.distance_mm:.1f} mm apart, under the clearance"
    return PathCheck(False, min(best[0], c.distance_mm), c.self_contacts[0] if c.self_contacts else c.pair, q, n,
                     f"{what}: {c.names()}", s)


def check_movej(model: CollisionModel, qa, qb, need_mm: float | None = None) -> PathCheck:
    """The joint move qa -> qb (rad), certified to keep ``need_mm`` (None: the model's
    clearance; module docstring)."""
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    s, n, best = 0.0, 0, (np.inf, ("", ""))
    need = model.clearance_mm if need_mm is None else need_mm
    while True:
        q = qa + s * (qb - qa)
        c0 = model.clearance(q)
        # points move at most (rho_j(q) + the step's own motion) |dq_j| per joint over the step
        rate = float(np.dot(model.reach_now(q) + max(c0.distance_mm - need, MIN_ADVANCE_MM), np.abs(qb - qa)))
        c, step = _advance(model, q, rate, need_mm)
        n += 1
        if c.distance_mm < best[0]:
            best = (c.distance_mm, c.pair)
        if step is None:
            return _fail(c, q, n, s, best)
        if s >= 1.0:
            return PathCheck(True, best[0], best[1], qb, n)
        s = min(1.0, s + step)


def line_pose(Ta: np.ndarray, Tb: np.ndarray, s: float) -> np.ndarray:
    """The flange pose at fraction s of the linear move Ta -> Tb (position on the line,
    orientation on the shortest rotation)."""
    rel = rotvec_from_matrix(Tb[:3, :3] @ Ta[:3, :3].T)
    T = np.eye(4)
    T[:3, :3] = matrix_from_rotvec(s * rel) @ Ta[:3, :3]
    T[:3, 3] = Ta[:3, 3] + s * (Tb[:3, 3] - Ta[:3, 3])
    return T


def _newton_ik(model: Any, T: np.ndarray, q0: np.ndarray, iters: int = 6) -> np.ndarray | None:
    """Newton steps on the pose error from q0 (the geometric Jacobian of the DH frames): the
    solution of the branch q0 is in, for a pose a small step away; None when it does not
    converge to 1e-6 mm / 1e-9 rad (the caller then takes the closed form)."""
    q = np.array(q0, float)
    for _ in range(iters):
        F = frames(q, model.arm)
        p = F[6, :3, 3]
        E = T[:3, :3] @ F[6, :3, :3].T       # the rotation still to go; its skew part is the
        w = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])   # angle's sine
        err = np.concatenate([T[:3, 3] - p, w])
        if np.max(np.abs(err[:3])) < 1e-5 and np.max(np.abs(err[3:])) < 1e-8 and np.trace(E) > 0:
            return q
        z, r = F[:6, :3, 2], p - F[:6, :3, 3]
        J = np.empty((6, 6))
        J[0], J[1], J[2] = z[:, 1] * r[:, 2] - z[:, 2] * r[:, 1], z[:, 2] * r[:, 0] - z[:, 0] * r[:, 2], \
            z[:, 0] * r[:, 1] - z[:, 1] * r[:, 0]
        J[3:] = z.T
        try:
            q = q + np.linalg.solve(J, err)
        except np.linalg.LinAlgError:
            return None
    return None


def follow_ik(model: Any, T, q_prev, guess=None) -> np.ndarray | None:
    """The IK solution of flange pose T nearest q_prev (the 2 pi copy nearest it), within the
    limits of ``model.arm`` (a CollisionModel, or anything with an ``arm``):
    Newton from q_prev when it converges to a solution near it, else the closed form's nearest."""
    T = np.asarray(T, float)
    q = _newton_ik(model, T, np.asarray(q_prev if guess is None else guess, float))
    if q is not None and np.max(np.abs(q - q_prev)) < MAX_BRANCH_JUMP_RAD and within_limits(q, model.arm):
        return q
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


def check_movel(model: CollisionModel, Ta, Tb, qa) -> PathCheck:
    """The linear move from flange pose Ta (the arm at joints qa) to Tb, certified to keep the
    model's clearance; fails at a singularity, a branch change or the joint limits."""
    Ta, Tb, q = np.asarray(Ta, float), np.asarray(Tb, float), np.asarray(qa, float)
    smax = _line_step_limit(Ta, Tb)
    s, n, best, rate, vel = 0.0, 0, (np.inf, ("", "")), 0.0, None
    c, step = _advance(model, q, 0.0)
    while n < MAX_SAMPLES:
        n += 1
        if c.distance_mm < best[0]:
            best = (c.distance_mm, c.pair)
        if step is None:
            return _fail(c, q, n, s, best)
        if s >= 1.0:
            return PathCheck(True, best[0], best[1], q, n)
        margin = max(c.distance_mm - model.clearance_mm, MIN_ADVANCE_MM)
        rho = model.reach_now(q)
        ds = min(smax, 1.0 - s, 0.9 * margin / rate if rate > 0 else smax)
        while True:
            q2 = follow_ik(model, line_pose(Ta, Tb, s + ds), q, None if vel is None else q + vel * ds)
            if q2 is None:
                return PathCheck(False, best[0], best[1], q, n, "no inverse kinematics within the joint "
                                 "limits on the line (out of reach or at a joint limit)", s + ds)
            dq = np.abs(q2 - q)
            moved = float(np.dot(rho + margin, dq))
            if moved <= margin and (np.max(dq) <= MAX_BRANCH_JUMP_RAD or ds < 1e-6):
                break
            if ds < 1e-6:
                j = int(np.argmax(dq))
                return PathCheck(False, best[0], best[1], q, n, f"joint {j + 1} jumps {dq[j]:.2f} rad on the "
                                 "line: a singularity or a branch change (the controller stops)", s)
            ds /= 2
        if np.max(dq) > MAX_BRANCH_JUMP_RAD:
            j = int(np.argmax(dq))
            return PathCheck(False, best[0], best[1], q, n, f"joint {j + 1} jumps {dq[j]:.2f} rad on the line: "
                             "a singularity or a branch change (the controller stops)", s)
        rate = moved / ds
        vel = (q2 - q) / ds                   # the next IK's first guess: the joints' rate on the line
        s, q = s + ds, q2
        c, step = _advance(model, q, 0.0)
    return PathCheck(False, best[0], best[1], q, n, f"more than {MAX_SAMPLES} samples (hugging the clearance)", s)


def contact_check(model: CollisionModel):
    """A contact check for an emulated controller (sim/ur_controller.py ``contact_check``):
    (start joints, goal joints) rad -> (path fraction, what touches) of the first place the
    joint path comes within MIN_ADVANCE_MM of contact, or None (the path is clear)."""
    def check(qa, qb):
        r = check_movej(model, qa, qb, need_mm=0.0)
        return None if r.ok else (float(r.where), r.reason)
    return check
