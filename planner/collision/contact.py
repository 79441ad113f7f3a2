"""The motion check of an emulated UR controller (sim/ur_controller.py): every commanded move
walked along the path the controller drives, stopped at the first contact (docs/motion.md,
"The emulator's contact stop").

The emulator may import neither planner nor controller (tests/unit/test_layers.py), so it
loads :func:`motion_check` by its entry point (pyproject.toml group ``viper.motion_check``,
name ``ur``) through importlib.metadata, as the controller loads the simulated devices; it
hands over plain values only (the cell config's fields, a mesh file's path) and calls
:class:`EmulatorCheck`'s ``movej`` / ``movel``. The model is the one a plan is checked against
(planner/collision/plan_motion.py model_for_cell: the same digest for the same cell and part
mesh); the paths are planner/collision/path.py's: moveJ the joint line, moveL the flange's
straight line with the joints by inverse kinematics. The stop is at contact, not at the cell's
clearance (the planner's margin: a robot's protective stop is tripped by touching): the walk
keeps ``CONTACT_MM`` (1 mm, its finest step, path.py MIN_ADVANCE_MM), so that no configuration
between two samples comes closer than 0 (a surface is never crossed unseen, whether or not a
mesh distance is signed), and a sample closer than that is the contact. Millimetres, radians.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.collision.model import CollisionModel, spec_from_config
from planner.collision.motion import home_branch
from planner.collision.path import MIN_ADVANCE_MM, check_movej, check_movel
from planner.collision.plan_motion import model_for_cell
from planner.kinematics import cell_kinematics_from_config, forward
from planner.mesh import load_mesh, mesh_from_arrays


CONTACT_MM = MIN_ADVANCE_MM


@dataclass(frozen=True)
class Walk:
    """A commanded move walked: clear (``where`` 1, ``q`` the joints it ends in: a moveL's by
    following the line, the branch the arm stays in), or where it must stop: path fraction,
    joints there (rad), why, and whether it is a contact (a protective stop) or a path the check
    cannot follow (no inverse kinematics on the line, a joint jump at a singularity: the
    program stops)."""
    clear: bool
    where: float
    q: np.ndarray
    reason: str = ""
    contact: bool = False


class EmulatorCheck:
    """The cell's collision model at contact (clearance ``CONTACT_MM``) with the move checks the
    emulator calls. ``digest`` is the model's as plans record it (at the cell's clearance)."""

    def __init__(self, model: CollisionModel, part: str | None):
        self.digest = model.digest
        self.clearance_mm = model.clearance_mm
        self.part = part
        # the same geometry, asked for contact only: the scene is rebuilt, the digest kept
        self.model = dataclasses.replace(model, spec=dataclasses.replace(model.spec, clearance_mm=CONTACT_MM))

    def describe(self) -> str:
        return (f"collision model {self.digest} (cell clearance {self.clearance_mm:g} mm; stops at contact, "
                f"{CONTACT_MM:g} mm), "
                + (f"part {self.part}" if self.part else "no part mesh: the part is not checked"))

    def home_joints(self, T_mm) -> np.ndarray:
        """The best free IK branch at the flange pose T (4 x 4, mm): planner/collision/motion.py
        home_branch, the branch a plan's check tries first (the arm's start when nothing says
        otherwise). MotionRefused when none is free."""
        return home_branch(self.model, np.asarray(T_mm, float))

    def forward_mm(self, q) -> np.ndarray:
        """The flange pose (4 x 4, mm) at joints q (rad) in the model's arm."""
        out: np.ndarray = forward(np.asarray(q, float), self.model.arm)
        return out

    def _walk(self, r, q_at) -> Walk:
        q = np.asarray(q_at if r.q_end is None else r.q_end, float)
        if r.ok:
            return Walk(True, 1.0, q)
        c = self.model.clearance(q)
        touching = c.distance_mm < CONTACT_MM or bool(c.self_contacts)
        why = f"{c.names()} {max(c.distance_mm, 0.0):.1f} mm apart" if touching else r.reason
        return Walk(False, float(np.clip(r.where, 0.0, 1.0)), q, why, touching)

    def movej(self, qa, qb) -> Walk:
        """The joint move qa -> qb (rad)."""
        qa, qb = np.asarray(qa, float), np.asarray(qb, float)
        r = check_movej(self.model, qa, qb)
        return self._walk(r, qa + float(np.nan_to_num(r.where, nan=1.0)) * (qb - qa))

    def movel(self, qa, Ta_mm, Tb_mm) -> Walk:
        """The linear move of the flange Ta -> Tb (4 x 4, mm) from joints qa."""
        return self._walk(check_movel(self.model, Ta_mm, Tb_mm, qa), qa)


def motion_check(cell: Mapping[str, Any], part_mesh: str | tuple | None = None) -> EmulatorCheck | None:
    """The entry point ``viper.motion_check: ur``. ``cell``: a validated cell config's plain
    values (drivers.cell_config.CellConfig: ``collision`` the raw section, ``obstacles`` the raw
    list (optional: moving obstacles, checked as their swept volumes), ``home_pose``,
    ``tcp_T_cam``, ``base_T_part``, ``camera_body_mm``, ``ur5e_dh``, ``joint_limits_rad``,
    ``file``); ``part_mesh`` a mesh file of the part at ``base_T_part``, or its (vertices, faces)
    arrays (the in-process sim robot: sim/sim_robot_check.py), None: no part.
    None when the cell has no ``collision:`` section. ConfigError (a bad clearance, a robot
    model without link geometry), MeshError (the mesh file)."""
    file = str(cell.get("file", "<cell config>"))
    spec = spec_from_config(cell.get("collision"), file, cell.get("obstacles"))
    if spec is None:
        return None
    kin = cell_kinematics_from_config(cell["home_pose"], cell["tcp_T_cam"], cell["base_T_part"],
                                      cell["camera_body_mm"], cell.get("ur5e_dh"), cell.get("joint_limits_rad"),
                                      collision=spec)
    mesh: Any = None
    part: str | None = None
    if isinstance(part_mesh, tuple):
        mesh = mesh_from_arrays(part_mesh[0], part_mesh[1], source="the part's mesh").mesh
        part = f"the run's part ({len(mesh.faces)} triangles)"
    elif part_mesh:
        mesh, part = load_mesh(part_mesh).mesh, part_mesh
    model = model_for_cell(kin, mesh)
    assert model is not None                      # the cell has a collision section
    check = EmulatorCheck(model, part)
    check.movej(np.zeros(6), np.zeros(6))        # the compiled kernels and the scene, before the first move
    return check
