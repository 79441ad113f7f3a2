"""Example part for the structured-light planner: a plate with a crowned ridge.

A closed triangle mesh (numpy only): a 120 x 80 mm block, bottom at z = -20
mm, whose top has a flat platform (y < 20 mm) and a crowned ridge (20 <= y <= 80 mm),
z = H(x) (sin(pi s) + 0.25 sin(2 pi s)), s = (y - 20) / 60, with H growing
linearly from 14 mm to 26 mm along x: an asymmetric crown (steep towards the
platform, gentle on the far side) whose top normals fan out over about 55 deg
towards -y, 30 deg towards +y and 8 deg towards -x; the end x > 100 mm is chamfered down at 35
deg, which adds a second branch to the map towards +x: a Gaussian map with a platform point and a 2-D patch,
like the airfoil-and-platform map of seed 003 Fig. 3.  The recipe marks the
crest as polished (k_d = 0.05).

``python -m planner.structured_light.example_part OUT.stl`` writes the mesh
(binary STL, via trimesh).
"""
from __future__ import annotations

import sys

import numpy as np

H0, H1, SKEW = 14.0, 26.0, 0.25
CHAMFER_X, CHAMFER_DEG = 100.0, 35.0


def ridge_height(x: np.ndarray, y: np.ndarray, h0: float = H0, h1: float = H1, skew: float = SKEW,
                 chamfer_x: float = CHAMFER_X, chamfer_deg: float = CHAMFER_DEG) -> np.ndarray:
    """Top surface height z(x, y) in mm (arrays broadcast)."""
    s = np.clip((y - 20.0) / 60.0, 0.0, 1.0)
    crown = (h0 + (h1 - h0) * x / 120.0) * (np.sin(np.pi * s) + skew * np.sin(2 * np.pi * s))
    z: np.ndarray = crown - np.maximum(0.0, x - chamfer_x) * np.tan(np.radians(chamfer_deg))
    return z


def ridge_part_mesh(nx: int = 49, ny: int = 41, thickness: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (v, 3) mm, faces (f, 3)) of the closed part, outward normals
    (counter-clockwise seen from outside)."""
    xs = np.linspace(0.0, 120.0, nx)
    ys = np.linspace(0.0, 80.0, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    top = np.stack([X, Y, ridge_height(X, Y)], axis=-1).reshape(-1, 3)
    bot = np.stack([X, Y, np.full_like(X, -thickness)], axis=-1).reshape(-1, 3)
    V = np.concatenate([top, bot])
    nb = top.shape[0]
    idx = np.arange(nb).reshape(nx, ny)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    quads = np.stack([a, b, c, d], axis=-1).reshape(-1, 4)
    top_f = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])        # +z outward
    bot_f = top_f[:, ::-1] + nb                                                # -z outward
    # boundary loop counter-clockwise seen from +z
    loop = np.concatenate([idx[:, 0], idx[-1, 1:], idx[-2::-1, -1], idx[0, -2:0:-1]])
    nxt = np.roll(loop, -1)
    side = np.concatenate([np.stack([loop, loop + nb, nxt], axis=1),
                           np.stack([nxt, loop + nb, nxt + nb], axis=1)])
    return V, np.concatenate([top_f, bot_f, side]).astype(np.int64)


def main(argv: list[str]) -> int:
    import trimesh

    if len(argv) != 1:
        print("usage: python -m planner.structured_light.example_part OUT.stl", file=sys.stderr)
        return 2
    V, F = ridge_part_mesh()
    mesh = trimesh.Trimesh(V, F, process=False)
    if not mesh.is_watertight or mesh.volume <= 0:
        print("example part is not a closed, outward-oriented solid", file=sys.stderr)
        return 1
    mesh.export(argv[0])
    print(f"{argv[0]}: {len(F)} faces, volume {mesh.volume:.0f} mm^3")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
