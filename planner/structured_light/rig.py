"""Geometry of a laser-line sensor with m cameras (seed 003 Figs. 2, 4, 5).

All directions live in the part frame and point from the part towards the
device (so a surface normal N sees the laser at the incidence angle
acos(N.L) and camera k at the view angle acos(N.C_k)).

Laser direction from the setup angles (degrees at the boundary, radians here):
``L = (cos el cos az, cos el sin az, sin el)``.  The rig frame has z = L,
x = east = (-sin az, cos az, 0) and y = north = L x ... so that x, y, z is
right-handed; the twist turns the rig about L, measured from east towards
north.  Camera k sits at the twist offset o_k (e.g. 0 and 180 deg for the two
cameras of seed 003 Fig. 2) and at the angle delta_k = atan(BD_k / SD) from the
laser (the circle radius of Fig. 5: "the ratio of baseline distance and
standoff distance corresponds to the radius of the circles"):

    C_k = cos delta_k L + sin delta_k (cos(tw + o_k) east' + sin(tw + o_k) north')

A setup is stored as the rotation ``part_R_rig`` (3, 3) plus SD, BD_k, o_k.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from common.transforms import rotation_about, rz


def laser_from_angles(elevation: float, azimuth: float) -> np.ndarray:
    """Unit laser direction (3,) from elevation and azimuth (rad)."""
    ce = np.cos(elevation)
    return np.array([ce * np.cos(azimuth), ce * np.sin(azimuth), np.sin(elevation)])


def rig_from_angles(elevation: float, azimuth: float, twist: float) -> np.ndarray:
    """part_R_rig (3, 3): columns x', y', z' = L after the twist."""
    L = laser_from_angles(elevation, azimuth)
    east = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
    north = np.cross(L, east)
    base = np.stack([east, north, L], axis=1)
    return base @ rz(twist)


def angles_from_rig(part_R_rig: np.ndarray) -> tuple[float, float, float]:
    """(elevation, azimuth, twist) in rad of a rig rotation; twist in (-pi, pi].

    At the poles (L = +-z) the azimuth is not defined by L; it is then chosen so
    that the twist is 0 (the rig's x axis is the east direction)."""
    R = np.asarray(part_R_rig, dtype=float)
    L = R[:, 2]
    el = float(np.arcsin(np.clip(L[2], -1, 1)))
    if np.hypot(L[0], L[1]) < 1e-12:
        x = R[:, 0]
        az = float(np.arctan2(-x[0], x[1]))
        return el, az, 0.0
    az = float(np.arctan2(L[1], L[0]))
    east = np.array([-np.sin(az), np.cos(az), 0.0])
    north = np.cross(L, east)
    x = R[:, 0]
    tw = float(np.arctan2(x @ north, x @ east))
    return el, az, tw


@dataclass(frozen=True)
class Setup:
    """One sensor setup.

    part_R_rig : (3, 3) rig orientation; standoff : SD in mm (laser to part
    reference point); baselines : (m,) BD_k in mm; offsets : (m,) twist offsets
    o_k in rad.
    """

    part_R_rig: np.ndarray
    standoff: float
    baselines: np.ndarray
    offsets: np.ndarray

    @property
    def laser(self) -> np.ndarray:
        return self.part_R_rig[:, 2].copy()

    @property
    def deltas(self) -> np.ndarray:
        """(m,) laser-camera angles atan(BD_k / SD) in rad."""
        return np.arctan2(np.asarray(self.baselines, dtype=float), self.standoff)

    @property
    def cameras(self) -> np.ndarray:
        """(m, 3) unit camera directions in the part frame."""
        d, o = self.deltas, np.asarray(self.offsets, dtype=float)
        rig = np.stack([np.sin(d) * np.cos(o), np.sin(d) * np.sin(o), np.cos(d)], axis=1)
        return rig @ self.part_R_rig.T

    @property
    def distances(self) -> np.ndarray:
        """(m,) camera to part reference point, sqrt(SD^2 + BD_k^2) in mm."""
        return np.hypot(self.standoff, np.asarray(self.baselines, dtype=float))

    def angles(self) -> tuple[float, float, float]:
        """(elevation, azimuth, twist) in rad."""
        return angles_from_rig(self.part_R_rig)

    def rotated(self, axis: np.ndarray, angle: float) -> "Setup":
        """The rig turned rigidly about ``axis`` (through the part origin)."""
        return replace(self, part_R_rig=rotation_about(axis, angle) @ self.part_R_rig)

    def with_twist(self, twist: float) -> "Setup":
        el, az, _ = self.angles()
        return replace(self, part_R_rig=rig_from_angles(el, az, twist))

    def with_laser(self, laser: np.ndarray, twist: float = 0.0) -> "Setup":
        L = np.asarray(laser, dtype=float)
        L = L / np.linalg.norm(L)
        el = float(np.arcsin(np.clip(L[2], -1, 1)))
        az = float(np.arctan2(L[1], L[0])) if np.hypot(L[0], L[1]) > 1e-12 else 0.0
        return replace(self, part_R_rig=rig_from_angles(el, az, twist))

    def slide_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Seed 003 sec. 4.4 / Fig. 13: X in the plane (O, L, C_1) and
        perpendicular to OL; Y perpendicular to that plane.  Slide X is the
        rig turned about Y, slide Y the rig turned about X.  (3,), (3,)."""
        o = float(np.asarray(self.offsets)[0])
        X = self.part_R_rig @ np.array([np.cos(o), np.sin(o), 0.0])
        Y = self.part_R_rig @ np.array([-np.sin(o), np.cos(o), 0.0])
        return X, Y


def make_setup(elevation: float, azimuth: float, twist: float, standoff: float,
               baselines, offsets) -> Setup:
    """Setup from angles in rad, SD and BD_k in mm, offsets o_k in rad."""
    b = np.atleast_1d(np.asarray(baselines, dtype=float))
    o = np.atleast_1d(np.asarray(offsets, dtype=float))
    if b.shape != o.shape or b.ndim != 1 or b.size == 0:
        raise ValueError("baselines and offsets: one value per camera, at least one camera")
    if not standoff > 0 or np.any(b <= 0):
        raise ValueError("standoff and baselines must be > 0 mm")
    return Setup(rig_from_angles(elevation, azimuth, twist), float(standoff), b, o)
