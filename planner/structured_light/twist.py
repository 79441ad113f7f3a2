"""Minimal-maximum camera view angle over the twist (seed 003 sec. 4.3).

With the laser direction L fixed, camera k turns on a circle of angular radius
delta_k about L.  For a hull point P the squared chord ("angle distance")
||P C_k||^2 to the camera is a sinusoid of the camera's angle theta about L
(eq. 5); the maximum over the hull points is their upper envelope
(Algorithm 3); the envelopes of the m cameras are shifted by their twist
offsets and merged (Algorithm 4), and the lowest point of the merged envelope
is the optimal twist.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .envelope import Envelope, upper_envelope
from .gaussian_map import unit_rows


def view_angle_from_chord(d2: np.ndarray | float) -> np.ndarray:
    """Seed 003 sec. 3: theta = 2 asin(d / 2) for the chord d between two unit
    vectors; takes the squared chord d2 (any shape), returns rad."""
    theta: np.ndarray = 2.0 * np.arcsin(np.clip(np.sqrt(np.clip(d2, 0.0, 4.0)) / 2.0, 0.0, 1.0))
    return theta


def chord2_from_angle(theta: np.ndarray) -> np.ndarray:
    """Inverse of :func:`view_angle_from_chord`: squared chord of an angle (rad)."""
    return (2.0 * np.sin(np.asarray(theta) / 2.0)) ** 2


def reference_axes(laser: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(LX, LY) (3,), (3,): east and north at the laser direction, the fixed
    axis LX from which the twist is measured (see :mod:`.rig`)."""
    L = np.asarray(laser, dtype=float)
    az = np.arctan2(L[1], L[0]) if np.hypot(L[0], L[1]) > 1e-12 else 0.0
    east = np.array([-np.sin(az), np.cos(az), 0.0])
    return east, np.cross(L, east)


def angle_distance_coefficients(points: np.ndarray, laser: np.ndarray, delta: float
                                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seed 003 eqs. (3)-(7), corrected: ||PT||^2 = a cos(theta - theta0) + b.

    points : (n, 3) unit hull points P; laser : (3,) unit L; delta : angle
    (rad) between L and the camera T on its circle.  theta is T's angle about L
    measured from the fixed axis LX of :func:`reference_axes`.
    Returns a (n,), theta0 (n,), b (n,).

    theta0 is the angle of P', the projection of P on the plane through L
    perpendicular to OL, and beta the angle between LP and LP' (= half the arc
    PL).  Eq. (4), the law of cosines in the triangle P L T, is exact.  Eq. (3),
    cos(alpha) = cos(theta - theta0) cos(beta), is not: it treats LT as lying in
    that plane, but LT leaves it at the angle beta_T = delta / 2.  The exact
    relation (spherical law of cosines for the directions of LP and LT) is

        cos(alpha) = cos(theta - theta0) cos(beta) cos(beta_T) + sin(beta) sin(beta_T)

    so eqs. (6)-(7) become

        a = -2 ||PL|| ||LT|| cos(beta) cos(beta_T)          ( = -2 sin(arc PL) sin(delta) )
        b = ||PL||^2 + ||LT||^2 - 2 ||PL|| ||LT|| sin(beta) sin(beta_T)
                                                            ( = 2 - 2 cos(arc PL) cos(delta) )

    The printed a, b are the delta -> 0 limit; at delta = 20 deg and a point 50
    deg from L they misstate the view angle by several degrees (see tests).
    """
    P = unit_rows(points, "points")
    L = np.asarray(laser, dtype=float)
    LX, LY = reference_axes(L)
    pl = np.linalg.norm(P - L, axis=1)                    # ||PL||
    lt = 2.0 * np.sin(delta / 2.0)                        # ||LT||
    theta0 = np.arctan2(P @ LY, P @ LX)
    beta = np.arcsin(np.clip(pl / 2.0, 0.0, 1.0))        # angle of LP below the plane
    beta_t = delta / 2.0
    a = -2.0 * pl * lt * np.cos(beta) * np.cos(beta_t)
    b = pl ** 2 + lt ** 2 - 2.0 * pl * lt * np.sin(beta) * np.sin(beta_t)
    return a, theta0, b


def rotation_distance_coefficients(points: np.ndarray, cameras: np.ndarray, axis: np.ndarray
                                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Squared chords ||P R_u(phi) C_k||^2 = A cos(phi) + B sin(phi) + C when the
    whole rig turns by phi about the unit ``axis`` u (slide X, slide Y and the
    twist of seed 003 sec. 4.4 are such turns).  By Rodrigues,

        N.R C = cos(phi) [N.C - (u.N)(u.C)] + sin(phi) N.(u x C) + (u.N)(u.C).

    points : (n, 3); cameras : (m, 3) unit.  Returns A, B, C each (m * n,),
    camera-major (index k * n + j)."""
    N = np.asarray(points, dtype=float)
    Cm = np.asarray(cameras, dtype=float).reshape(-1, 3)
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u)
    uN = N @ u                                             # (n,)
    uC = Cm @ u                                            # (m,)
    NC = Cm @ N.T                                          # (m, n)
    NuC = np.cross(u, Cm) @ N.T                            # (m, n)
    A = -2.0 * (NC - uC[:, None] * uN[None, :])
    B = -2.0 * NuC
    C = 2.0 - 2.0 * uC[:, None] * uN[None, :]
    return A.reshape(-1), B.reshape(-1), C.reshape(-1)


@dataclass(frozen=True)
class TwistResult:
    """twist (rad, in [0, 2 pi)) minimising the largest camera view angle;
    max_chord2 its squared chord; max_view_angle (rad); envelope: the merged
    envelope over the absolute twist (curve index = k * n + j); camera_envelopes:
    per camera, in that camera's own angle (Algorithm 4 before the shift)."""

    twist: float
    max_chord2: float
    max_view_angle: float
    envelope: Envelope
    camera_envelopes: tuple[Envelope, ...]


def min_max_twist(points: np.ndarray, laser: np.ndarray, deltas: npt.ArrayLike, offsets: npt.ArrayLike,
                  prefer: float | None = None) -> TwistResult:
    """Seed 003 Algorithm 4 (minimal maximum angle distance) for m cameras.

    points : (n, 3) unit hull points; laser : (3,); deltas : (m,) rad (camera
    circle radii); offsets : (m,) twist offsets Delta-theta_k (rad).  Camera k
    sits at the angle twist + o_k about L.  For each camera: eq. (5) per point,
    Algorithm 3 -> its maximum distance function; shift by o_k; merge the
    shifted maxima with Algorithm 3 again; return the lowest point.
    Complexity O(n^2 m).  If every function is constant (all normals at L) the
    twist is free and 0 is returned.  Among equally good twists the one
    nearest to ``prefer`` (rad) is returned.
    """
    P = unit_rows(points, "points")
    d = np.atleast_1d(np.asarray(deltas, dtype=float))
    o = np.atleast_1d(np.asarray(offsets, dtype=float))
    n = P.shape[0]
    cam_envs = []
    cand_A, cand_B, cand_C, cand_id = [], [], [], []
    for k in range(d.size):
        a, th0, b = angle_distance_coefficients(P, laser, float(d[k]))
        env_k = upper_envelope(a * np.cos(th0), a * np.sin(th0), b)   # in theta_k
        cam_envs.append(env_k)
        j = np.unique(env_k.curve)
        # shift: theta_k = twist + o_k  ->  a cos(twist - (theta0 - o_k)) + b
        cand_A.append(a[j] * np.cos(th0[j] - o[k]))
        cand_B.append(a[j] * np.sin(th0[j] - o[k]))
        cand_C.append(b[j])
        cand_id.append(k * n + j)
    A, B, C = (np.concatenate(x) for x in (cand_A, cand_B, cand_C))
    ids = np.concatenate(cand_id)
    env = upper_envelope(A, B, C)
    t, v = env.minimum(prefer)
    if np.ptp(env(np.linspace(0, 2 * np.pi, 16))) < 1e-12:
        t = 0.0
    merged = Envelope(env.start, env.end, ids[env.curve], *_full(P, laser, d, o))
    return TwistResult(float(t), float(v), float(view_angle_from_chord(v)), merged, tuple(cam_envs))


def _full(P: np.ndarray, laser: np.ndarray, d: np.ndarray,
          o: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients of all m * n shifted curves (for the merged envelope's indices)."""
    As, Bs, Cs = [], [], []
    for k in range(d.size):
        a, th0, b = angle_distance_coefficients(P, laser, float(d[k]))
        As.append(a * np.cos(th0 - o[k])); Bs.append(a * np.sin(th0 - o[k])); Cs.append(b)
    return np.concatenate(As), np.concatenate(Bs), np.concatenate(Cs)


def max_chord2(points: np.ndarray, cameras: np.ndarray) -> float:
    """max over points (n, 3) and cameras (m, 3) of the squared chord (direct)."""
    return float((2.0 - 2.0 * np.asarray(cameras) @ np.asarray(points).T).max())
