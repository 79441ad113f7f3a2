"""The camera pose of a command line, one form for every command (evaluate, curve, view):
``--pose`` (six numbers, comma- or space-separated) in a ``--convention`` (seed, opencv,
ur), or ``--look-from X,Y,Z``; ``--cell`` for the ur convention and the lens table."""
from __future__ import annotations

import argparse
import math

import numpy as np

CONVENTIONS = ("seed", "opencv", "ur")


# ----------------------------------------------------------------- poses


def parse_numbers(text: str, n: int, what: str) -> np.ndarray:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise ValueError(f"{what}: expected {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{what}: expected {n} finite comma-separated numbers, got {text!r}")
    return np.array(vals)


def cam_T_part_from_args(args, recipe, cell=None) -> np.ndarray:
    """The camera pose the user gave, as OpenCV cam_T_part.

    --pose with --convention:
      seed    (tx, ty, tz, phi, theta, psi): seed 000's convention (t the camera position, mm;
              angles in rad; R = (Rz Ry Rx)^T).
      opencv  (tx, ty, tz, rx, ry, rz): tvec (mm) and rvec of cam_T_part, as solvePnP returns them.
      ur      (x, y, z, rx, ry, rz): the robot's base_T_tcp (mm, rotation vector); the cell's
              hand-eye tcp_T_cam and fixture base_T_part complete the chain.
    --look-from X,Y,Z: camera at that point (part frame, mm) looking at the entities' centroid.
    """
    from planner import geometry as g

    if getattr(args, "look_from", None) and getattr(args, "pose", None):
        raise ValueError("give either --pose or --look-from, not both")
    if getattr(args, "look_from", None):
        eye = parse_numbers(args.look_from, 3, "--look-from")
        A, B = recipe.endpoints
        target = np.vstack([A, B]).mean(axis=0)
        if np.linalg.norm(eye - target) < 1e-6:
            raise ValueError("--look-from: the camera cannot sit on the entities' centroid")
        return g.cam_T_world_look_at(eye, target)
    if not getattr(args, "pose", None):
        raise ValueError("give --pose TX,TY,TZ,A,B,C (with --convention) or --look-from X,Y,Z")
    pose = args.pose
    if isinstance(pose, (list, tuple)):           # --pose 1 2 3 ... or --pose 1,2,3,...
        pose = ",".join(pose)
    p = parse_numbers(pose, 6, "--pose")
    conv = args.convention
    if conv == "seed":
        return g.cam_T_world_from_seed_pose(p, recipe.camera.d)
    if conv == "opencv":
        return g.transform(g.matrix_from_rotvec(p[3:]), p[:3])
    if conv == "ur":
        tcp_T_cam, base_T_part = _cell_frames(cell)
        base_T_tcp = g.matrix_from_pose6(p)
        cam_T_base = g.invert(base_T_tcp @ tcp_T_cam)
        return cam_T_base @ base_T_part
    raise ValueError(f"--convention: must be one of {', '.join(CONVENTIONS)}, got {conv!r}")


def _cell_frames(cell):
    from planner import geometry as g

    if cell is None:
        return np.eye(4), np.eye(4)
    raw = getattr(cell, "raw", cell)
    get = (lambda k: raw.get(k)) if isinstance(raw, dict) else (lambda k: getattr(cell, k, None))
    out = []
    for key in ("tcp_T_cam", "base_T_part"):
        v = get(key)
        out.append(np.eye(4) if v is None else g.matrix_from_pose6(np.asarray(v, float)))
    return tuple(out)


def load_cell_or_none(path):
    if not path:
        return None
    try:
        from drivers.cell_config import load_cell_config
    except ModuleNotFoundError:
        raise ValueError("--cell: cell configs are not supported by this installation") from None
    return load_cell_config(path)


def add_pose_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pose", nargs="+", metavar="V", help="TX,TY,TZ,A,B,C or TX TY TZ A B C (see --convention)")
    p.add_argument("--convention", choices=CONVENTIONS, default="seed",
                   help="seed: (tx,ty,tz,phi,theta,psi) mm/rad; opencv: tvec,rvec of cam_T_part; "
                        "ur: base_T_tcp (mm, rotation vector) with the cell's hand-eye and fixture")
    p.add_argument("--look-from", metavar="X,Y,Z", help="camera at X,Y,Z (part frame, mm) looking at the entities")
    p.add_argument("--cell", help="cell config (for --convention ur and the lens table)")
