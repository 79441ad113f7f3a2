"""The UR emulator's motion check and start joints (``python -m sim.ur_emulator --cell FILE
[--part-mesh FILE] [--home-joints=J1,...,J6]``).

``--cell``: a cell config; with a ``collision:`` section every commanded move is checked
against the cell's collision model (sim/ur_controller.py ``Controller.motion_check``) and a
contact raises a protective stop. The check is the planner's (planner/collision/contact.py),
which sim may not import (tests/unit/test_layers.py): it is loaded by its entry point,
pyproject.toml group ``viper.motion_check``, name ``ur``, through importlib.metadata, as the
controller loads the simulated devices (``viper.backends``, ``viper.sim_cell``). Only plain
values cross: the cell config's fields and the mesh file's path. ``--part-mesh``: the part
the cell's fixture holds at ``base_T_part`` (the recipe's ``part.mesh`` file); without it the
part is not checked. ``--home-joints``: the arm's start joints (rad), e.g. a plan's
``model.motion.home_joints_rad``, where ``--home`` gives a pose whose IK branch is the
emulator's choice.
"""
from __future__ import annotations

import argparse
import os
import tempfile
from importlib.metadata import entry_points
from typing import Any

import numpy as np

from sim import ur_kinematics as kin

GROUP, NAME = "viper.motion_check", "ur"
FK_TOL_MM = 0.01       # the check's arm and the emulator's kinematics must agree this well


def six(flag: str, text: str) -> list[float]:
    """Six comma-separated numbers of a command-line flag; ValueError naming the flag."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{flag}: not six numbers: {text!r}") from None
    if len(vals) != 6:
        raise ValueError(f"{flag}: expected 6 values x,y,z,rx,ry,rz, got {len(vals)}")
    return vals


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cell", default=None, help="cell config: with a collision: section every commanded move "
                                                "is checked against its collision model (a contact: protective stop)")
    p.add_argument("--part-mesh", default=None, help="mesh file of the part at the cell's base_T_part (with --cell)")
    p.add_argument("--home-joints", default=None, help="start joints, written --home-joints=j1,...,j6 (rad); "
                                                       "overrides --home")


def load_plugin():
    found = entry_points(group=GROUP, name=NAME)
    if not found:
        raise ValueError(f"--cell: no motion check installed (entry point {GROUP}:{NAME}); "
                         "install viper (`pip install -e .`)")
    return next(iter(found)).load()


def motion_check(cell_file: str, part_mesh: str | None, model: str) -> tuple[Any, str]:
    """(the cell's motion check or None, the log line saying what is checked). ValueError with
    the reason for a bad cell, mesh, or an arm that is not the emulator's ``model``."""
    from drivers.cell_config import load_cell_config

    c = load_cell_config(cell_file)             # ConfigError (a ValueError) naming file and field
    if c.raw.get("collision") is None:
        if part_mesh:
            raise ValueError(f"--part-mesh: {cell_file} has no collision: section to check the part with")
        return None, f"motion check: none ({cell_file} has no collision: section; moves are not checked)"
    values = dict(collision=c.raw["collision"], obstacles=c.raw.get("obstacles"), home_pose=c.home_pose, tcp_T_cam=c.tcp_T_cam,
                  base_T_part=c.base_T_part, camera_body_mm=c.camera_body_mm, ur5e_dh=c.ur5e_dh,
                  joint_limits_rad=c.joint_limits_rad, file=c.file)
    check = load_plugin()(values, part_mesh)        # ConfigError, MeshError: ValueErrors
    for q in (kin.HOME_Q, np.array([0.3, -1.0, 1.2, -0.4, 0.8, 2.0])):
        d = float(np.max(np.abs(check.forward_mm(q)[:3, 3] - 1000.0 * kin.forward(q, model)[:3, 3])))
        if d > FK_TOL_MM:
            raise ValueError(f"--cell: the arm of {cell_file} (collision.robot_model, ur5e_dh) is not the "
                             f"emulator's --model {model}: the flange differs by {d:.2f} mm")
    return check, f"motion check: {check.describe()}, from {cell_file}"


def home_joints(text: str) -> np.ndarray:
    q = np.array(six("--home-joints", text))
    if not np.all(np.abs(q) <= kin.JOINT_LIMIT_RAD):
        raise ValueError(f"--home-joints: {q.tolist()} outside the joint limits (+-{kin.JOINT_LIMIT_RAD:.4f} rad)")
    return q


def apply(args: argparse.Namespace, ctl) -> str:
    """Set the controller's start joints and motion check from the arguments -> the log line."""
    if args.home_joints is not None:
        ctl.q = home_joints(args.home_joints)
        ctl.T = kin.forward(ctl.q, ctl.model)
        ctl.target_T = ctl.T.copy()
    if args.cell is None:
        if args.part_mesh:
            raise ValueError("--part-mesh needs --cell (the cell whose collision: section the part is checked in)")
        return "motion check: none (no --cell; moves are not checked)"
    ctl.motion_check, line = motion_check(args.cell, args.part_mesh, ctl.model)
    return line


def _absolute_meshes(raw: dict, base: str) -> dict:
    """``raw`` (a cell config) with its obstacles' relative mesh paths made absolute against ``base``."""
    import copy

    out = copy.deepcopy(raw)
    for ob in out.get("obstacles") or []:
        if isinstance(ob, dict) and isinstance(ob.get("mesh"), str) and not os.path.isabs(ob["mesh"]):
            ob["mesh"] = os.path.normpath(os.path.join(base, ob["mesh"]))
    return out


def emulator_args(cell, part_mesh: str | None) -> tuple[list[str], str | None]:
    """The emulator's ``--cell`` (the CellConfig's file, or a temporary copy of its config when
    the one in memory is not the file's), ``--model`` (the collision section's arm) and
    ``--part-mesh`` -> (the arguments, the copy's path for the caller to remove, or None)."""
    import yaml

    from common.yamlio import load_config_file

    path, copy = cell.file, None
    if not (os.path.isfile(path) and load_config_file(path) == cell.raw):
        # beside the cell file, so that its relative paths (obstacle meshes) resolve as they do
        # for the file itself (drivers/cell_config.py: relative to the cell file); elsewhere
        # only when that folder is not writable, with those paths made absolute
        base = os.path.dirname(os.path.abspath(path)) if not str(path).startswith("<") else os.getcwd()
        try:
            fd, path = tempfile.mkstemp(prefix=".viper-cell-", suffix=".yaml", dir=base)
            raw = cell.raw
        except OSError:
            fd, path = tempfile.mkstemp(prefix="viper-cell-", suffix=".yaml")
            raw = _absolute_meshes(cell.raw, base)
        with os.fdopen(fd, "w") as fh:
            yaml.safe_dump(raw, fh)
        copy = path
    args = ["--cell", path] + (["--part-mesh", part_mesh] if part_mesh else [])
    col = cell.raw.get("collision")
    if col is not None:
        name = {m.lower(): m for m in kin.UR_MODELS}.get(str(col.get("robot_model", "ur5e")).lower())
        args += ["--model", name] if name else []
    return args, copy
