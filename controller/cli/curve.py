"""``viper curve``: P(|eps| <= dL) against the error bound dL, per entity (as seed 000 Fig. 4):
the paper model, the default model and Monte Carlo points.

A grid of panels (at most 3 a row), one per entity, titled with its name, nominal and
tolerance. The x axis is the bound on the part, in mm (the bound on the image length scaled
by the part-to-image ratio of that entity: the quantity the tolerance is written in), from 0
to twice the planner's bound (k x tolerance, requirements.capability) or four planned sd,
whichever is larger, so the rise of P is visible rather than a step at the origin; the top
axis gives the same bound as a fraction of the tolerance, the vertical line marks the
planner's bound, the horizontal line the probability threshold.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:                    # matplotlib is imported when a curve is drawn, not with every command
    from matplotlib.figure import Figure


def register(sub, add_pose_args) -> None:
    p = sub.add_parser("curve", help="P against the error bound on the part (mm) per entity (as seed 000 "
                                     "Fig. 4): paper vs default vs Monte Carlo")
    p.add_argument("recipe")
    add_pose_args(p)
    p.add_argument("-o", "--output", default="curve.png")
    p.add_argument("--samples", type=int, default=200_000)
    p.set_defaults(func=cmd_curve)


def cmd_curve(args) -> int:
    from controller.cli.poses import cam_T_part_from_args, load_cell_or_none
    from controller.recipe import load_recipe

    recipe = load_recipe(args.recipe)
    cell = load_cell_or_none(getattr(args, "cell", None))
    T = cam_T_part_from_args(args, recipe, cell)
    out = Path(args.output)
    if out.parent and not out.parent.exists():
        raise ValueError(f"-o: folder {out.parent} does not exist")
    fig = curve_figure(recipe, T, args.samples)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    return 0


def panel_grid(k: int, per_row: int = 3) -> tuple[int, int]:
    """(rows, columns) of the grid for ``k`` entities."""
    cols = max(1, min(per_row, k))
    return int(math.ceil(k / cols)), cols


def curve_figure(recipe, T: np.ndarray, samples: int) -> "Figure":
    """The grid of panels for the camera pose ``T`` (4x4 cam_T_part)."""
    from matplotlib.figure import Figure

    from planner.error_model.models import evaluate, montecarlo_samples, seed_frame

    A, B = recipe.endpoints
    cam, pe, noise = recipe.camera, recipe.pose_error, recipe.planner.measurement_noise
    base = evaluate(T[None], A, B, cam, pe, noise, 0.5, "paper")
    L = base.image_length_mm[0]
    k = len(recipe.entities)
    rows, cols = panel_grid(k)
    fig = Figure(figsize=(4.4 * cols, 3.6 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    rng = np.random.default_rng(recipe.planner.seed)
    Ca, Cb = seed_frame(T[None], A, cam.d)[0], seed_frame(T[None], B, cam.d)[0]
    eps, ok, _ = montecarlo_samples(Ca, Cb, L, cam, pe, noise, rng, samples)
    bound = (1 - recipe.accuracy_for()) * np.linalg.norm(B - A, axis=1)   # the planner's bound, part mm
    thr = recipe.requirements.probability_threshold
    for j, e in enumerate(recipe.entities):
        ax = axes[j // cols, j % cols]
        part_len = float(np.linalg.norm(B[j] - A[j]))
        ax.set_title(f"{e.name} ({e.nominal_mm:g} +-{e.tolerance_mm:g} mm)", fontsize=10)
        if not base.measurable[0, j]:
            ax.text(0.5, 0.5, "not measurable from this pose", ha="center", va="center", transform=ax.transAxes)
            continue
        ratio = part_len / float(L[j])                      # part mm per image mm
        sd_part = math.sqrt(max(float(base.mse_mm2[0, j]), 1e-30)) * ratio
        dls = np.linspace(0.0, max(2.0 * float(bound[j]), 4.0 * sd_part), 41)[1:]   # part mm
        accs = np.clip(1.0 - dls / part_len, 1e-9, 1 - 1e-12)
        one = (A[j:j + 1], B[j:j + 1])
        pp = [evaluate(T[None], *one, cam, pe, noise, float(a), "paper").probability[0, 0] for a in accs]
        pd = [evaluate(T[None], *one, cam, pe, noise, float(a), "default").probability[0, 0] for a in accs]
        eps_part = eps[:, j] * ratio
        pm = [np.mean((np.abs(eps_part) <= dl) & ok[:, j]) for dl in dls[::4]]
        ax.plot(dls, pp, "--", label="paper (seed 000)")
        ax.plot(dls, pd, "-", label="default")
        ax.plot(dls[::4], pm, "o", ms=4, label=f"Monte Carlo ({samples:,})")
        ax.axhline(thr, color="grey", lw=0.7)
        ax.axvline(float(bound[j]), color="tab:red", lw=0.8, ls=":")
        ax.text(float(bound[j]), 0.02, " planner's bound", color="tab:red", fontsize=7, rotation=90, va="bottom")
        ax.set_xlabel("error bound dL on the part (mm)")
        ax.set_ylabel("P(|eps| <= dL)")
        ax.set_xlim(0, float(dls[-1]))
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        tol = float(e.tolerance_mm)
        top = ax.secondary_xaxis("top", functions=(lambda x, t=tol: x / t, lambda f, t=tol: f * t))
        top.set_xlabel("dL / tolerance", fontsize=8)
    for j in range(k, rows * cols):
        axes[j // cols, j % cols].set_visible(False)
    axes[0, 0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{recipe.name}: probability against the error bound on the part (as seed 000 Fig. 4); "
                 f"threshold {thr:g}")
    return fig
