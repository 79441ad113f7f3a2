"""``viper view --plan PLAN --cell CELL``: the arm at each of a plan's settings and the path
swept between them, in the robot's base frame (docs/motion.md).

The part mesh at the cell's fixture pose, the table top, the cell's fixture boxes, the arm's
DH skeleton (base, shoulder, elbow, wrists, flange) and camera at home and at every setting
(the joints the plan's ``model.motion`` records), and the flange's path along every move,
via-points marked; the title gives each move's minimum clearance. A plan without
``model.motion`` is drawn with its settings only (its moves were not checked).
"""
from __future__ import annotations

import numpy as np


def draw_motion(plan, recipe, cell_cfg, n_path: int = 40):
    """The figure of ``plan`` (controller.plan_model.Plan) in the cell ``cell_cfg``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from controller.plan_checks import cell_kinematics
    from planner.collision.links import frames
    from planner.collision.path import follow_ik, line_pose
    from planner.mesh import mesh_from_recipe

    kin = cell_kinematics(cell_cfg)
    motion = plan.model.get("motion") or {}
    fig = plt.figure(figsize=(9, 8))
    ax = fig.add_subplot(111, projection="3d")
    pm = mesh_from_recipe(recipe)
    if pm is not None:
        V = pm.mesh.vertices @ kin.base_T_part[:3, :3].T + kin.base_T_part[:3, 3]
        ax.plot_trisurf(V[:, 0], V[:, 1], V[:, 2], triangles=pm.mesh.faces, color="0.75", alpha=0.5, linewidth=0)
    _fixtures(ax, cell_cfg.raw.get("collision") or {})
    q = motion.get("home_joints_rad")
    T = kin.home_base_T_tcp
    colors = plt.get_cmap("tab10")
    if q is not None:
        _arm(ax, frames(q, kin.arm), "k", "home")
    for k, s in enumerate(plan.settings):
        c = colors(k % 10)
        chain = [T, *s.via_base_T_tcp, s.base_T_tcp]
        if q is not None:
            path = []
            for Ta, Tb in zip(chain[:-1], chain[1:]):
                for f in np.linspace(0, 1, n_path):
                    q2 = follow_ik(_Model(kin.arm), line_pose(Ta, Tb, f), np.asarray(q, float))
                    if q2 is not None:
                        q = q2
                        path.append(frames(q, kin.arm)[6, :3, 3])
            P = np.array(path)
            if len(P):
                ax.plot(P[:, 0], P[:, 1], P[:, 2], color=c, lw=1)
            _arm(ax, frames(q, kin.arm), c, f"setting {s.index}")
        for V in s.via_base_T_tcp:
            ax.scatter(*V[:3, 3], color=c, marker="^")
        T = s.base_T_tcp
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=8)
    ax.set_title(_title(motion), fontsize=9)
    return fig


class _Model:
    """What follow_ik reads of a collision model: the arm."""
    def __init__(self, arm):
        self.arm = arm


def _arm(ax, F, color, label) -> None:
    P = F[:, :3, 3]
    ax.plot(P[:, 0], P[:, 1], P[:, 2], "-o", color=color, lw=3, ms=3, label=label)


def _fixtures(ax, section: dict) -> None:
    from planner.geometry import matrix_from_pose6
    z = section.get("table_z_mm", 0.0)
    if z is not None:
        g = np.linspace(-800, 800, 2)
        X, Y = np.meshgrid(g, g)
        ax.plot_surface(X, Y, np.full_like(X, float(z)), color="tan", alpha=0.15)
    for b in section.get("fixtures") or ():
        T = matrix_from_pose6(b.get("pose", [0, 0, 0, 0, 0, 0]))
        h = np.asarray(b["size_mm"], float) / 2
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        W = corners @ T[:3, :3].T + T[:3, 3]
        for i in range(8):
            for j in range(i + 1, 8):
                if bin(i ^ j).count("1") == 1:
                    ax.plot(*W[[i, j]].T, color="firebrick", lw=1)


def _title(motion: dict) -> str:
    if not motion:
        return "moves not checked (the plan has no model.motion)"
    parts = [f"{mv['to']}: {mv['min_clearance_mm']:.0f} mm" + (f" ({len(mv['via'])} via)" if mv["via"] else "")
             for mv in motion.get("moves", [])]
    return (f"min clearance per move (clearance {motion.get('clearance_mm', 0):g} mm): " + ", ".join(parts))


def run_motion_view(args) -> int:
    """`viper view RECIPE --plan PLAN --cell CELL [-o FILE]`."""
    from controller.cli.defaults import cell_path
    from controller.plan_model import Plan
    from controller.recipe import load_recipe
    from drivers.cell_config import load_cell_config

    recipe = load_recipe(args.recipe)
    cell_cfg = load_cell_config(cell_path(args.cell))
    plan = Plan.load(args.plan)
    fig = draw_motion(plan, recipe, cell_cfg)
    fig.savefig(args.output, dpi=args.dpi)
    import matplotlib.pyplot as plt
    plt.close(fig)
    print(f"wrote {args.output}")
    return 0
