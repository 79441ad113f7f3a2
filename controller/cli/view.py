"""``viper view``: a picture of one sensor setting, to check at a glance.

Left: the part mesh, the camera, its view frustum (out to the farthest entity depth)
and the sight lines to the entities' sample points, in 3-D. Right: the predicted
image on the real sensor rectangle: the entities projected at the actual image
distance (seed 002 eq. 11), solid where visible, dashed where occluded or behind a
face, with the part's feature edges in grey. The title carries the constraint
summary and the lens settings.

The pose is given exactly as for ``viper evaluate`` (controller/cli/main.py):

- ``--pose TX,TY,TZ,A,B,C`` (commas and/or spaces) with ``--convention``:
  ``seed`` (default) the seeds' pose (camera position in mm, R = (Rz(phi) Ry(theta)
  Rx(psi))^T in rad; seed 000 sec. 6); ``opencv`` tvec (mm) and rvec of cam_T_part, as
  solvePnP returns them; ``ur`` the robot's base_T_tcp (mm, rotation vector), completed
  by the hand-eye and fixture transforms of ``--cell``;
- ``--look-from X,Y,Z``: a camera there looking at the entities' centroid;
- ``--look-at EX EY EZ TX TY TZ``: a camera at E looking at T (mm), image rows pointing
  down (world -z) and columns to the right.

With ``--plan PLAN`` (and ``--cell``) instead: the arm at home and at each of the plan's
settings and the flange's path between them, via-points marked, each move's minimum
clearance in the title (docs/motion.md; controller/cli/view_motion.py).
"""
from __future__ import annotations

import sys

import numpy as np

from planner.geometry import cam_T_world_look_at as look_at  # noqa: F401 (also used by tests)

from controller.cli.poses import CONVENTIONS, cam_T_part_from_args, load_cell_or_none


def register(subparsers) -> None:
    p = subparsers.add_parser("view", help="draw a sensor setting: part, camera, frustum, predicted image",
                              description=__doc__, formatter_class=_raw())
    p.add_argument("recipe", help="recipe YAML (config/recipes/...)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--pose", nargs="+", metavar="V", help="TX,TY,TZ,A,B,C (see --convention)")
    g.add_argument("--look-from", metavar="X,Y,Z", help="camera at X,Y,Z (part frame, mm) looking at the entities")
    g.add_argument("--look-at", nargs=6, type=float, metavar="V", help="EX EY EZ TX TY TZ (mm)")
    g.add_argument("--plan", help="a plan: draw the arm at each setting and the swept path between them "
                                  "(with --cell; controller/cli/view_motion.py)")
    p.add_argument("--convention", choices=CONVENTIONS, default="seed", help="pose convention (default seed)")
    p.add_argument("--cell", help="cell config (for --convention ur)")
    p.add_argument("--entities", help="comma-separated entity names to show (default: all)")
    p.add_argument("--samples", type=int, default=17, help="visibility samples per edge (default 17)")
    p.add_argument("--margin-px", type=float, default=0.0, help="sensor border margin in pixels")
    p.add_argument("--dpi", type=int, default=110)
    p.add_argument("-o", "--output", default="view.png", help="output image (default view.png)")
    p.set_defaults(func=run)


def _raw():
    import argparse
    return argparse.RawDescriptionHelpFormatter


def run(args) -> int:
    from drivers.errors import ConfigError
    from planner.mesh import MeshError

    try:
        if getattr(args, "plan", None):
            from controller.cli.view_motion import run_motion_view
            return run_motion_view(args)
        return _run(args)
    except (ConfigError, MeshError, ValueError, OSError) as exc:
        print(f"viper: {exc}", file=sys.stderr)
        return 2


def cam_T_part_of(args, recipe) -> np.ndarray:
    """The OpenCV cam_T_part the arguments describe (shared with ``viper evaluate``)."""
    if getattr(args, "look_at", None) is not None:
        e, t = np.asarray(args.look_at[:3], float), np.asarray(args.look_at[3:], float)
        if np.linalg.norm(e - t) < 1e-9:
            raise ValueError("--look-at: eye and target coincide")
        return look_at(e, t)
    cell = load_cell_or_none(getattr(args, "cell", None))
    return cam_T_part_from_args(args, recipe, cell)


def _run(args) -> int:
    import warnings

    from controller.recipe import load_recipe
    from planner.mesh import MeshWarning, mesh_from_recipe

    recipe = load_recipe(args.recipe)
    if args.samples < 2:
        raise ValueError(f"--samples: must be >= 2, got {args.samples}")
    ents = list(recipe.entities)
    if args.entities:
        want = [s.strip() for s in args.entities.split(",") if s.strip()]
        known = {e.name for e in ents}
        bad = [w for w in want if w not in known]
        if bad:
            raise ValueError(f"--entities: unknown {', '.join(bad)} (recipe has {', '.join(sorted(known))})")
        ents = [e for e in ents if e.name in want]
    T = cam_T_part_of(args, recipe)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshWarning)
        mesh = mesh_from_recipe(recipe)
    for w in caught:
        print(f"viper: warning: {w.message}", file=sys.stderr)
    fig = draw_view(T, recipe, ents, mesh, n_samples=args.samples, margin_px=args.margin_px)
    fig.savefig(args.output, dpi=args.dpi)
    import matplotlib.pyplot as plt
    plt.close(fig)
    print(f"wrote {args.output}")
    return 0


def _runs(flags):
    """Split sample intervals into runs of equal visibility: [(start, stop, visible), ...]."""
    ok = flags[:-1] & flags[1:]
    out, s = [], 0
    for j in range(1, len(ok) + 1):
        if j == len(ok) or ok[j] != ok[s]:
            out.append((s, j + 1, bool(ok[s])))
            s = j
    return out


def _feature_edges(mesh):
    """(E, 2, 3) mesh edges between faces of different planes (or on an open boundary)."""
    m = mesh.mesh
    adj = m.face_adjacency
    keep = m.face_adjacency_angles > 1e-3
    edges = m.face_adjacency_edges[keep]
    counts = np.bincount(m.edges_unique_inverse, minlength=len(m.edges_unique))
    boundary = m.edges_unique[counts == 1]
    all_e = np.vstack([edges, boundary]) if len(boundary) else edges
    del adj
    return m.vertices[all_e]


def draw_view(cam_T_world, recipe, entities, mesh=None, n_samples: int = 17, margin_px: float = 0.0):
    """Build the figure (matplotlib, Agg). Returns the Figure."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.constraints import all_margins
    from planner.geometry import invert
    from planner.optics import solve_optics
    from planner.visibility import VisibilityModel

    cam = recipe.camera
    T = np.asarray(cam_T_world, float).reshape(4, 4)
    A = np.array([e.a for e in entities], float).reshape(-1, 3)
    B = np.array([e.b for e in entities], float).reshape(-1, 3)
    names = [e.name for e in entities]
    vm = VisibilityModel(mesh, A, B, names) if mesh is not None else None
    samp_vis = vm.sample_visibility(T, n_samples)[0] if vm is not None else np.ones((len(A), n_samples), bool)
    m = all_margins(T, A, B, cam, recipe.requirements.min_feature_mm, recipe.requirements.min_image_length_mm,
                    margin_px=margin_px, visibility_model=vm, n_samples=n_samples)
    opt = solve_optics(T, A, B, cam)
    d = float(opt.d_optimal_mm[0]) if opt.valid[0] else cam.d

    fig = plt.figure(figsize=(14, 6.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    colors = plt.cm.tab10(np.arange(len(A)) % 10)
    _draw_scene(ax, invert(T), cam, opt, d, A, B, names, samp_vis, colors, mesh)
    _draw_image(ax2, T, cam, d, A, B, names, samp_vis, colors, mesh, margin_px)
    fnum = opt.f_number[0]
    fig.suptitle(f"{recipe.name}: {_status(m, names)}\nfocus {opt.focus_distance_mm[0]:.1f} mm, f/{fnum:.2f} "
                 f"(widest allowed f/{opt.f_number_min[0]:.2f}), depth {opt.depth_near_mm[0]:.1f}"
                 f"..{opt.depth_far_mm[0]:.1f} mm, DOF {opt.dof_near_mm[0]:.1f}..{opt.dof_far_mm[0]:.1f} mm",
                 fontsize=10)
    fig.tight_layout()
    return fig


def _draw_scene(ax, world_T_cam, cam, opt, d, A, B, names, samp_vis, colors, mesh) -> None:
    """Left panel: the part, the camera, its frustum and the sight lines (dashed red: occluded)."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    eye = world_T_cam[:3, 3]
    Rwc = world_T_cam[:3, :3]                   # camera axes in world coordinates (columns)
    t = np.linspace(0, 1, samp_vis.shape[1])
    if mesh is not None:
        ax.add_collection3d(Poly3DCollection(mesh.triangles, facecolor=(0.7, 0.75, 0.85, 0.25),
                                             edgecolor=(0.4, 0.4, 0.5, 0.15), linewidths=0.3))
        ax.add_collection3d(Line3DCollection(_feature_edges(mesh), colors="0.35", linewidths=0.6))
    far = float(opt.depth_far_mm[0]) if np.isfinite(opt.depth_far_mm[0]) else 500.0
    far = max(far, 1.0)
    hw, hh = cam.half_extent_mm
    corners_cam = np.array([[-hw, -hh, d], [hw, -hh, d], [hw, hh, d], [-hw, hh, d]]) * (far / d)
    corners = corners_cam @ Rwc.T + eye
    fr = [[eye, c] for c in corners] + [[corners[i], corners[(i + 1) % 4]] for i in range(4)]
    ax.add_collection3d(Line3DCollection(fr, colors="tab:orange", linewidths=0.9))
    ax.scatter(*eye, color="tab:orange", s=30)
    ax.text(*eye, "  camera", fontsize=8, color="tab:orange")
    ax.quiver(*eye, *(Rwc[:, 2] * far * 0.25), color="tab:orange")
    for i in range(len(A)):
        P = A[i] + t[:, None] * (B[i] - A[i])
        for a, b, ok in _runs(samp_vis[i]):
            ax.plot(*P[a:b].T, color=colors[i], lw=2.2, ls="-" if ok else (0, (3, 3)))
        sl = [[eye, p] for p, v in zip(P, samp_vis[i]) if v]
        sh = [[eye, p] for p, v in zip(P, samp_vis[i]) if not v]
        if sl:
            ax.add_collection3d(Line3DCollection(sl, colors=[(*colors[i][:3], 0.25)], linewidths=0.5))
        if sh:
            ax.add_collection3d(Line3DCollection(sh, colors=[(0.8, 0.1, 0.1, 0.35)], linewidths=0.5,
                                                 linestyles="dashed"))
        ax.text(*(0.5 * (A[i] + B[i])), names[i], fontsize=7, color=colors[i])
    pts = np.vstack([A, B, eye[None], corners] + ([mesh.mesh.vertices] if mesh is not None else []))
    c0, r = (pts.max(axis=0) + pts.min(axis=0)) / 2, (pts.max(axis=0) - pts.min(axis=0)).max() / 2
    ax.set_xlim(c0[0] - r, c0[0] + r)
    ax.set_ylim(c0[1] - r, c0[1] + r)
    ax.set_zlim(c0[2] - r, c0[2] + r)
    # look from the side of the camera's line of sight, so the frustum is seen in profile
    side = np.degrees(np.arctan2(eye[1] - c0[1], eye[0] - c0[0])) + 75.0
    ax.view_init(elev=20, azim=side)
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_zlabel("z mm")
    ax.set_title("part, camera, frustum and sight lines (dashed red: occluded)", fontsize=9)


def _draw_image(ax2, T, cam, d, A, B, names, samp_vis, colors, mesh, margin_px) -> None:
    """Right panel: the predicted image (feature edges grey, entities coloured, occluded dashed)."""
    import matplotlib.pyplot as plt

    from planner.geometry import apply

    W, H = cam.width_px, cam.height_px
    t = np.linspace(0, 1, samp_vis.shape[1])
    ax2.add_patch(plt.Rectangle((-0.5, -0.5), W, H, fill=False, color="k", lw=1.2))
    if margin_px > 0:
        ax2.add_patch(plt.Rectangle((margin_px - 0.5, margin_px - 0.5), W - 2 * margin_px, H - 2 * margin_px,
                                    fill=False, color="0.5", lw=0.6, ls=":"))

    def to_px(Xw):
        Xc = apply(T, Xw)
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = Xc[..., :2] * (d / Xc[..., 2:3])
        uv = cam.px_from_mm(xy)
        return np.where(Xc[..., 2:3] > cam.focal_length_mm, uv, np.nan)

    if mesh is not None:
        for seg in _feature_edges(mesh):
            P = seg[0] + np.linspace(0, 1, 20)[:, None] * (seg[1] - seg[0])
            uv = to_px(P)
            ax2.plot(uv[:, 0], uv[:, 1], color="0.75", lw=0.6)
    for i in range(len(A)):
        P = A[i] + t[:, None] * (B[i] - A[i])
        uv = to_px(P)
        for a, b, ok in _runs(samp_vis[i]):
            ax2.plot(uv[a:b, 0], uv[a:b, 1], color=colors[i], lw=2.0, ls="-" if ok else (0, (4, 4)))
        mid = to_px(0.5 * (A[i] + B[i]))
        if np.all(np.isfinite(mid)):
            ax2.annotate(names[i], mid, fontsize=7, color=colors[i])
    pad = 0.15 * max(W, H)
    ax2.set_xlim(-pad, W + pad)
    ax2.set_ylim(H + pad, -pad)                 # image rows grow downwards
    ax2.set_aspect(cam.pixel_pitch_mm[1] / cam.pixel_pitch_mm[0])
    ax2.set_xlabel("u px")
    ax2.set_ylabel("v px")
    ax2.set_title(f"predicted image {W} x {H} px at d = {d:.3f} mm (dashed: occluded)", fontsize=9)


def _status(m, names) -> str:
    """The constraints' verdict for the title."""
    bad = [k for k in ("resolution", "sensor", "fov_cone") if np.any(m[k] > 0)]
    bad += [k for k in ("focus_near", "focus_far") if m[k][0] > 0]
    if "visible" in m and not np.all(m["visible"]):
        bad.append("visibility (" + ", ".join(n for n, v in zip(names, m["visible"][0]) if not v) + ")")
    return "all constraints satisfied" if m["satisfied"][0] else "violated: " + "; ".join(bad)


