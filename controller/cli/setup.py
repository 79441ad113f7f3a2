"""``viper setup RECIPE --sensor structured-light [--json] [-o gaussmap.png]``.

Computes the four setups of seed 003 Table 1 (existing, near-optimal,
free-optimal, constrained-optimal) for the recipe's part and prints them with
the same columns; ``-o`` writes a picture of the Gaussian map with the
spherical hull, the minimal enclosing circle and the laser and camera
directions of each setup.  See docs/structured_light.md.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from drivers.errors import ConfigError

SENSORS = ("structured-light",)

_ROWS = [  # (label, key, format)
    ("Elevation (deg)", "elevation_deg", "{:.4f}"),
    ("Azimuth (deg)", "azimuth_deg", "{:.4f}"),
    ("Twist (deg)", "twist_deg", "{:.4f}"),
    ("Dynamic range", "dynamic_range", "{:.4f}"),
    ("Sensitivity", "sensitivity", "{:.6g}"),
    ("@cameras", None, "{:.4f}"),
    ("Laser angle (deg)", "laser_angle_deg", "{:.4f}"),
    ("Delta DOF (mm)", "delta_dof_mm", "{:.4f}"),
    ("% Magnification", "magnification_error_pct", "{:.4f}"),
    ("Standoff (mm)", "standoff_mm", "{:.1f}"),
    ("Baseline (mm)", "baselines_mm", "{:.1f}"),
    ("Coverage (%)", "coverage_pct", "{:.2f}"),
    ("Feasible", "feasible", "{}"),
]


def register(subparsers) -> None:
    p = subparsers.add_parser("setup", help="sensor setup for a recipe (structured light: seed 003 Table 1)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recipe", help="recipe YAML with part.mesh and a structured_light: section")
    p.add_argument("--sensor", required=True, choices=SENSORS, help="sensor type")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("-o", "--output", metavar="PNG", help="write the Gaussian map picture here")
    p.set_defaults(func=run)


def study_from_recipe(path: str):
    """(config, SetupStudy, seconds) for a recipe file; raises ConfigError."""
    from planner.structured_light import config as slc
    from planner.structured_light.gaussian_map import GaussianMapError
    from planner.structured_light.setups import four_setups

    cfg = slc.load(path)
    gmap = slc.check_map(cfg)
    t0 = time.perf_counter()
    try:
        study = four_setups(gmap, cfg.geometry(gmap), cfg.existing, cfg.model, cfg.grid, cfg.seed,
                            cfg.perturbations, cfg.perturbation_deg)
    except GaussianMapError as exc:
        raise ConfigError(cfg.file, "structured_light.surfaces", str(exc)) from None
    return cfg, study, time.perf_counter() - t0


def summary(cfg, study, seconds: float) -> dict:
    """JSON-ready description of a study."""
    from planner.structured_light.setups import table

    return {
        "recipe": cfg.file, "mesh": cfg.mesh_path, "sensor": "structured-light",
        "cameras": list(cfg.camera_names),
        "gaussian_map": {"faces": study.gmap.n_faces, "points": study.gmap.n_points,
                         "area_mm2": float(study.gmap.areas.sum()),
                         "shiny_area_mm2": float(study.gmap.areas[study.gmap.kd < 1].sum())},
        "region_areas_mm2": {(name or "default"): float(study.gmap.areas[cfg.region[study.gmap.face_ids] == name].sum())
                    for name in sorted(set(cfg.region[study.gmap.face_ids]))},
        "hull": {"vertices": study.hull.n_vertices, "independent_check_agrees": bool(study.hull_agrees)},
        "enclosing_circle": {"center": [float(x) for x in study.cap.center],
                             "radius_deg": float(np.degrees(study.cap.radius))},
        "refine": {"success": study.refine.success, "message": study.refine.message,
                   "sweeps": study.refine.sweeps,
                   "perturbations_accepted": study.refine.perturbations_accepted},
        "grid": {"success": study.grid.success, "message": study.grid.message,
                 "evaluated": study.grid.n_evaluated, "feasible": study.grid.n_feasible},
        "setups": table(study), "seconds": seconds,
    }


def format_table(summ: dict) -> str:
    rows = summ["setups"]
    names = [r["setup"] for r in rows]
    cams = summ["cameras"]
    lines = []
    w0 = 34
    width = max(14, max(len(n) for n in names) + 2)
    lines.append(" " * w0 + "".join(f"{n:>{width}}" for n in names))
    for label, key, fmt in _ROWS:
        specs = ([(f"Camera {i + 1} angle (deg) [{c}]", f"camera_{i + 1}_angle_deg") for i, c in enumerate(cams)]
                 if key is None else [(label, key)])
        for lab, k in specs:
            cells = []
            for r in rows:
                if not r.get("available"):
                    cells.append("n/a")
                    continue
                v = r[k]
                if isinstance(v, list):
                    cells.append("/".join(fmt.format(x) for x in v))
                else:
                    cells.append(fmt.format(v))
            lines.append(f"{lab:<{w0}}" + "".join(f"{c:>{width}}" for c in cells))
    g = summ["gaussian_map"]
    lines.append("")
    lines.append(f"Gaussian map: {g['faces']} faces, {g['points']} distinct normals; "
                 f"spherical hull {summ['hull']['vertices']} vertices "
                 f"(independent check {'agrees' if summ['hull']['independent_check_agrees'] else 'DISAGREES'}); "
                 f"enclosing circle radius {summ['enclosing_circle']['radius_deg']:.4f} deg")
    lines.append(f"free optimum: {summ['refine']['message']} ({summ['refine']['sweeps']} sweeps); "
                 f"constrained: {summ['grid']['message']}; {summ['seconds']:.2f} s")
    return "\n".join(lines)


def _slerp_path(a: np.ndarray, b: np.ndarray, n: int = 24) -> np.ndarray:
    ang = np.arccos(np.clip(a @ b, -1, 1))
    if ang < 1e-12:
        return np.stack([a, b])
    t = np.linspace(0, 1, n)[:, None]
    return (np.sin((1 - t) * ang) * a + np.sin(t * ang) * b) / np.sin(ang)


def draw_gaussian_map(study, path: str, camera_names=()) -> None:
    """Azimuthal-equidistant picture of the Gaussian map about the enclosing
    circle centre: faces (size ~ area, shiny in orange), hull, circle, and the
    laser (square) and cameras (triangles) of the four setups."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.structured_light.gaussian_map import tangent_frame
    from planner.structured_light.setups import SETUP_NAMES

    c = study.cap.center
    e1, e2 = tangent_frame(c)

    def proj(v):
        v = np.atleast_2d(v)
        rho = np.degrees(np.arccos(np.clip(v @ c, -1, 1)))
        psi = np.arctan2(v @ e2, v @ e1)
        return rho * np.cos(psi), rho * np.sin(psi)

    g = study.gmap
    fig, ax = plt.subplots(figsize=(8, 8))
    size = 4 + 60 * g.areas / g.areas.max()
    shiny = g.kd < 1
    x, y = proj(g.normals[~shiny])
    ax.scatter(x, y, s=size[~shiny], c="0.6", alpha=0.5, lw=0, label="face normals (k_d = 1)")
    if shiny.any():
        x, y = proj(g.normals[shiny])
        ax.scatter(x, y, s=size[shiny], c="tab:orange", alpha=0.7, lw=0,
                   label=f"shiny faces (k_d = {g.kd[shiny].min():g})")
    hv = study.hull_points
    loop = np.concatenate([_slerp_path(hv[i], hv[(i + 1) % len(hv)]) for i in range(len(hv))])
    x, y = proj(loop)
    ax.plot(x, y, "k-", lw=1.2, label=f"spherical hull ({len(hv)} vertices)")
    ang = np.linspace(0, 2 * np.pi, 361)
    r = np.degrees(study.cap.radius)
    ax.plot(r * np.cos(ang), r * np.sin(ang), "b--", lw=1,
            label=f"minimal enclosing circle (r = {r:.2f} deg)")
    colors = dict(zip(SETUP_NAMES, ("tab:red", "tab:blue", "tab:green", "tab:purple")))
    for name in SETUP_NAMES:
        s = study.setups[name]
        if s is None:
            continue
        col = colors[name]
        lx, ly = proj(s.laser)
        ax.plot(lx, ly, "s", color=col, ms=9, mec="k", label=f"{name}: laser")
        cams = s.cameras
        cx, cy = proj(cams)
        ax.plot(cx, cy, "^", color=col, ms=9, mec="k", ls="none", label=f"{name}: cameras")
        for k, (px, py) in enumerate(zip(cx, cy)):
            lab = camera_names[k] if k < len(camera_names) else f"C{k + 1}"
            ax.annotate(lab, (px, py), textcoords="offset points", xytext=(5, 5), fontsize=7, color=col)
        for dk in s.deltas:   # the camera circle about the laser
            ring = np.cos(dk) * s.laser + np.sin(dk) * (np.cos(ang)[:, None] * s.part_R_rig[:, 0]
                                                        + np.sin(ang)[:, None] * s.part_R_rig[:, 1])
            rx, ry = proj(ring)
            ax.plot(rx, ry, ":", color=col, lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("deg from the enclosing circle centre (azimuthal equidistant)")
    ax.set_ylabel("deg")
    ax.set_title("Gaussian map, hull, enclosing circle and sensor directions (seed 003)")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def run(args) -> int:
    if args.sensor != "structured-light":
        print(f"viper: --sensor {args.sensor}: not supported (choose from {', '.join(SENSORS)})", file=sys.stderr)
        return 2
    try:
        cfg, study, seconds = study_from_recipe(args.recipe)
    except ConfigError as exc:
        print(f"viper: {exc}", file=sys.stderr)
        return 2
    except (ValueError, RuntimeError) as exc:
        print(f"viper: {args.recipe}: setup computation failed: {exc}", file=sys.stderr)
        return 1
    summ = summary(cfg, study, seconds)
    if args.output:
        try:
            draw_gaussian_map(study, args.output, cfg.camera_names)
        except OSError as exc:
            print(f"viper: cannot write {args.output}: {exc.strerror or exc}", file=sys.stderr)
            return 1
        summ["picture"] = args.output
    if args.json:
        print(json.dumps(_nan_to_none(summ), indent=2, allow_nan=False))
    else:
        print(format_table(summ))
        if args.output:
            print(f"picture: {args.output}")
    return 0


def _nan_to_none(obj):
    """JSON has no NaN/inf: a dynamic range with no visible face becomes null."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_nan_to_none(v) for v in obj]
    return obj


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m controller.cli.setup ...``) until the CLI wires it."""
    parser = argparse.ArgumentParser(prog="viper")
    register(parser.add_subparsers(dest="cmd", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
