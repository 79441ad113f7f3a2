"""``viper measure IMAGE --plan plan.yaml --setting N [--json] [-o overlay.png]``

Measures the entities of one plan setting in an image (PNG/TIFF/... or a .npy array):
per entity the endpoints (px), the length (px, and mm by back-projection at the planned
pose onto the CAD line) and the quality record. Exit code 0 when every entity was
measured, 1 when at least one measurement failed (reported, with its reason), 2 for
unusable input (plan, setting, image). The plan format is in docs/measurement.md.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def register(subparsers) -> None:
    p = subparsers.add_parser("measure", help="measure a plan setting's edges in an image",
                              description=__doc__)
    p.add_argument("image", help="image file (8/16-bit grey or colour) or .npy array")
    p.add_argument("--plan", required=True, help="a plan from `viper plan` (with --recipe), or a measurement "
                                                 "plan (YAML, docs/measurement.md)")
    p.add_argument("--recipe", help="the recipe the `viper plan` plan was made for (camera, entities, mesh)")
    p.add_argument("--setting", type=int, required=True, help="setting index in the plan")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("-o", "--overlay", help="write the image with fitted edges and endpoints (PNG)")
    p.set_defaults(func=run)


def read_image(path: str) -> np.ndarray:
    """Decode an image file (cv2, unchanged depth) or load a .npy array. Raises ValueError."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{path}: no such image file")
    if p.suffix.lower() == ".npy":
        try:
            return np.load(p, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: not a readable .npy array ({exc})") from None
    import cv2
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"{path}: cannot decode the image (unsupported or corrupt file)")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    return img


def _clean(v):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def measure_setting(image, plan, index):
    """Measure one plan setting: -> (results {name: EntityMeasurement}, targets)."""
    from controller.measure.edges import measure_edges
    from controller.measure.engine import plan_targets

    st = plan.setting(index)
    K = plan.intrinsics(st)
    # corners: every plan entity and extra edge may serve as an adjacent edge, and with the
    # part mesh its visible feature edges
    all_ents = [(n, a, b) for n, (a, b) in plan.entities.items()]
    shape = (plan.camera.height_px, plan.camera.width_px)
    targets = plan_targets(all_ents, list(st.entities), st.cam_T_part, K, shape, part=plan.part,
                           adjacent_edges=plan.adjacent_edges)
    res = measure_edges(image, targets, K, st.cam_T_part, options=plan.options,
                        expected_shape=(plan.camera.height_px, plan.camera.width_px))
    return res, targets


def draw_overlay(image, results, targets, path):
    """The overlay (controller/measure/overlay.py: lengths in mm, failure reasons, labels that
    do not overlap at shared corners) written to ``path`` as PNG."""
    import cv2

    from controller.measure.overlay import draw_overlay as overlay

    if not cv2.imwrite(str(path), overlay(image, results, targets)):
        raise ValueError(f"{path}: cannot write the overlay image")


def format_table(results) -> str:
    rows = [f"{'entity':<16} {'ok':<3} {'p1 (px)':>22} {'p2 (px)':>22} {'length px':>11} {'length mm':>10} "
            f"{'contrast':>8} {'blur':>5} {'snr':>6}  note"]
    for name, m in results.items():
        q = m.quality
        def xy(k):
            v = q.get(k)
            return f"({v[0]:9.3f},{v[1]:9.3f})" if v else "-"
        rows.append(f"{name:<16} {'yes' if m.ok else 'NO':<3} {xy('p1_px'):>22} {xy('p2_px'):>22} "
                    f"{m.length_px:11.4f} {m.length_mm:10.4f} {q.get('contrast_dn', math.nan):8.1f} "
                    f"{q.get('blur_px', math.nan):5.2f} {q.get('snr', math.nan):6.1f}  {m.reason}")
    return "\n".join(rows)


def _load_plan(args):
    """A `viper plan` plan (needs --recipe) or a measurement plan, by its format."""
    from common.yamlio import load_config_file
    from controller.measure.plan import load_measure_plan, measure_plan_from_viper_plan
    from drivers.errors import ConfigError

    raw = load_config_file(args.plan, json_suffix=False)      # ConfigError naming the file
    if isinstance(raw, dict) and isinstance(raw.get("model"), dict) and \
            str(raw["model"].get("format", "")).startswith("viper-plan/"):
        if not args.recipe:
            raise ConfigError(args.plan, "(plan)", "a plan from `viper plan`: give its recipe with --recipe")
        from controller.recipe import load_recipe
        return measure_plan_from_viper_plan(args.plan, load_recipe(args.recipe))
    return load_measure_plan(args.plan)


def run(args) -> int:
    from controller.measure.edges import MeasureInputError
    from drivers.errors import ConfigError

    try:
        plan = _load_plan(args)
        plan.setting(args.setting)
        image = read_image(args.image)
        results, targets = measure_setting(image, plan, args.setting)
    except (ConfigError, MeasureInputError, ValueError) as exc:
        print(f"viper: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.json:
        out = {"image": args.image, "plan": args.plan, "setting": args.setting,
               "entities": {n: {"ok": m.ok, "length_px": m.length_px, "length_mm": m.length_mm,
                                "reason": m.reason, "quality": m.quality} for n, m in results.items()}}
        print(json.dumps(_clean(out), indent=2))
    else:
        print(format_table(results))
    if args.overlay:
        try:
            draw_overlay(image, results, targets, args.overlay)
        except ValueError as exc:
            print(f"viper: {exc}", file=sys.stderr)
            return EXIT_USAGE
    return EXIT_OK if all(m.ok for m in results.values()) else EXIT_FAILED
