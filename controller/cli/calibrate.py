"""``viper calibrate``: commissioning the camera (docs/commissioning.md).

    viper calibrate target config/targets/charuco_9x7_10mm.yaml -o target.png   # the target to print
    viper calibrate intrinsics IMAGES_OR_FOLDERS --target TARGET [-o calibration.yaml] [--json]
                               [--write-cell CELL --focus-distance-mm D]

``intrinsics`` detects the ChArUco target in every image, solves the camera matrix and the
distortion with each parameter's sd, the reprojection RMS and the target's coverage of the
image, and writes the calibration with its provenance (date, target, every image with its
digest); with ``--write-cell`` also into the cell file's ``camera.calibration``, which
``viper run`` measures with (controller/calibrate/cell_write.py). A calibration outside the limits (too few views, poor coverage, RMS too high,
images of different sizes) is refused with the reason and nothing is written: exit 2.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from controller.cli.text import fail as _fail
from controller.cli.text import seed_value

IMAGE_SUFFIXES = (".png", ".pgm", ".ppm", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg")


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="commissioning: calibrate the camera from images of a ChArUco "
                                                "target", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="calibrate_command", metavar="{intrinsics,hand-eye,robot,target}")
    sub.required = True
    i = sub.add_parser("intrinsics", help="camera matrix and distortion from ChArUco images")
    i.add_argument("images", nargs="+", help="image files, or folders of them (png, pgm, tif, bmp, jpg)")
    i.add_argument("--target", required=True, help="target file (config/targets/*.yaml)")
    i.add_argument("-o", "--output", default="calibration.yaml", help="calibration file to write "
                                                                      "(default calibration.yaml)")
    i.add_argument("--json", action="store_true", help="print the calibration as JSON")
    i.add_argument("--write-cell", metavar="CELL", help="also write it into this cell file's camera.calibration "
                                                        "(the rest of the file, comments included, is kept)")
    i.add_argument("--focus-distance-mm", metavar="D", help="with --write-cell: the lens focus distance (mm, or inf) "
                                                            "the images were taken at")
    i.add_argument("--min-views", type=int, default=8, help="usable views needed (default 8)")
    i.add_argument("--max-rms", type=float, default=0.5, help="largest reprojection RMS in px (default 0.5)")
    i.add_argument("--min-coverage", type=float, default=0.6,
                   help="smallest fraction of the image's 6 x 6 cells the target must touch (default 0.6)")
    i.add_argument("--free-k3", action="store_true", help="also solve k3 (wide-angle lenses)")
    i.set_defaults(func=cmd_intrinsics)
    _register_hand_eye(sub)
    _register_robot(sub)
    t = sub.add_parser("target", help="write the printable image of a target file")
    t.add_argument("target", help="target file (config/targets/*.yaml)")
    t.add_argument("-o", "--output", default="target.png")
    t.add_argument("--px-per-mm", type=float, default=10.0, help="print resolution (default 10 px/mm)")
    t.set_defaults(func=cmd_target)




def image_files(args_images: list[str]) -> list[Path]:
    """The image files named, folders expanded (sorted); ValueError naming a missing path."""
    out: list[Path] = []
    for a in args_images:
        p = Path(a)
        if p.is_dir():
            out.extend(sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES))
        elif p.is_file():
            out.append(p)
        else:
            raise ValueError(f"{a}: no such file or folder")
    return out


def read_images(paths: list[Path]) -> list[tuple[str, Any]]:
    import cv2

    images = []
    for p in paths:
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(f"{p}: not a readable image")
        images.append((p.name, img))
    return images


def cmd_intrinsics(args) -> int:
    import yaml

    from common.charuco import load_target
    from common.errors import ConfigError
    from controller.calibrate.intrinsics import CalibrationRefused, Limits, calibrate_intrinsics

    try:
        target = load_target(args.target)
        images = read_images(image_files(args.images))
    except (ConfigError, ValueError) as exc:
        return _fail(str(exc))
    if not (args.min_views >= 3 and args.max_rms > 0 and 0 < args.min_coverage <= 1):
        return _fail("--min-views must be >= 3, --max-rms > 0 and --min-coverage in (0, 1]")
    limits = Limits(min_views=args.min_views, max_rms_px=args.max_rms, min_coverage=args.min_coverage)
    try:
        res = calibrate_intrinsics(images, target, limits=limits, fix_k3=not args.free_k3)
    except CalibrationRefused as exc:
        for name, why in exc.dropped:
            print(f"  dropped {name}: {why}", file=sys.stderr)
        return _fail(f"calibration refused: {exc.reason}; nothing written")
    rec = res.record(images)
    if args.write_cell:
        code = _write_cell(args, rec)
        if code:
            return code
    try:
        Path(args.output).write_text(yaml.safe_dump({"camera_calibration": rec}, sort_keys=False))
    except OSError as exc:
        return _fail(f"cannot write {args.output}: {exc.strerror or exc}")
    if args.json:
        print(json.dumps(rec, indent=1))
    else:
        _print(res)
    print(f"calibration written to {args.output}", file=sys.stderr)
    return 0


def _write_cell(args, rec: dict) -> int:
    from controller.calibrate.cell_write import CellWriteRefused, write_cell_calibration

    d = args.focus_distance_mm
    if d is None:
        return _fail("--write-cell needs --focus-distance-mm: the lens focus (mm, or inf) the images were taken at; "
                     "nothing written")
    try:
        focus: float | str = float(d) if d.strip().lower() not in ("inf", "infinity") else "inf"
    except ValueError:
        return _fail(f"--focus-distance-mm must be a distance in mm or inf, got {d!r}; nothing written")
    cell_rec = {"intrinsics": rec["intrinsics"], "focus_distance_mm": focus, "sd": rec["sd"],
                "provenance": rec["provenance"]}
    try:
        write_cell_calibration(args.write_cell, cell_rec)
    except CellWriteRefused as exc:
        return _fail(str(exc))
    print(f"calibration written into {args.write_cell} (camera.calibration)", file=sys.stderr)
    return 0


def _print(res) -> None:
    K, d, sd = res.camera_matrix, res.distortion, res.sd
    print(f"{len(res.views)} views, {sum(v['corners'] for v in res.views)} corners, reprojection RMS "
          f"{res.rms_px:.3f} px, coverage {100 * res.coverage:.0f} % of the image")
    for name, val in (("fx", K[0, 0]), ("fy", K[1, 1]), ("cx", K[0, 2]), ("cy", K[1, 2])):
        print(f"  {name} {val:10.2f} px   sd {sd[name]:.2f} px")
    for i, name in enumerate(("k1", "k2", "p1", "p2", "k3")):
        print(f"  {name} {d[i]:+10.5f}      sd {sd[name]:.5f}" + ("  (fixed)" if name == "k3" and res.fix_k3 else ""))
    for name, why in res.dropped:
        print(f"  dropped {name}: {why}")


def cmd_target(args) -> int:
    import cv2

    from common.charuco import load_target
    from common.errors import ConfigError

    try:
        target = load_target(args.target)
    except ConfigError as exc:
        return _fail(str(exc))
    if not (1 <= args.px_per_mm <= 100):
        return _fail(f"--px-per-mm must be within 1..100, got {args.px_per_mm:g}")
    img = target.image(args.px_per_mm, margin_mm=5.0)
    if not cv2.imwrite(args.output, img):
        return _fail(f"cannot write {args.output}")
    w, h = target.size_mm
    print(f"{args.output}: {img.shape[1]} x {img.shape[0]} px at {args.px_per_mm:g} px/mm; print so that the board "
          f"is {w:g} x {h:g} mm (5 mm margin) and measure one square ({target.square_mm:g} mm)", file=sys.stderr)
    return 0


def _register_hand_eye(sub) -> None:
    from controller.calibrate import DEFAULT_VIEWS
    h = sub.add_parser("hand-eye", help="the camera on the flange (tcp_T_cam) and the fixture in the base "
                                        "(base_T_part) from views of a ChArUco target on the fixture")
    h.add_argument("--cell", required=True, help="cell config: its drivers move the arm and take the images")
    h.add_argument("--target", required=True, help="target file (config/targets/*.yaml)")
    h.add_argument("--target-on-fixture", default=None, metavar="X,Y,Z,RX,RY,RZ",
                   help="the target's pose on the fixture (mm, rotation vector rad); default 0,0,0,pi,0,0: its "
                        "origin corner on the fixture's origin, printed side up")
    h.add_argument("--views", type=int, default=DEFAULT_VIEWS, help=f"poses to visit (default {DEFAULT_VIEWS})")
    h.add_argument("--standoff-mm", type=float, default=None,
                   help="camera to target distance (default: the target spans 3/4 of the image width)")
    h.add_argument("--tilt-deg", type=float, default=40.0, help="tilt of the views (default 40)")
    h.add_argument("--roll-deg", type=float, default=30.0, help="roll about the optical axis (default 30)")
    h.add_argument("--poses", metavar="FILE", help="visit these poses instead (YAML: poses: [[x,y,z,rx,ry,rz], ...] "
                                                   "base_T_tcp, mm and rotation vector rad)")
    h.add_argument("--min-views", type=int, default=8, help="usable views needed (default 8)")
    h.add_argument("--min-spread-deg", type=float, default=5.0,
                   help="rotation spread needed about a second axis (default 5 deg)")
    h.add_argument("--seed", type=seed_value, default=0, help="seed of the bootstrap (default 0)")
    h.add_argument("-o", "--output", default="hand_eye.yaml", help="calibration file (default hand_eye.yaml)")
    h.add_argument("--json", action="store_true", help="print the calibration as JSON")
    h.add_argument("--write-cell", action="store_true", help="also write tcp_T_cam, base_T_part and "
                                                             "hand_eye_calibration into the --cell file")
    h.set_defaults(func=cmd_hand_eye)


def _pose6_arg(text: str | None, default) -> Any:
    import numpy as np

    from common.transforms import matrix_from_pose6

    if text is None:
        return matrix_from_pose6(default)
    v = [float(x) for x in text.split(",")]
    if len(v) != 6 or not all(np.isfinite(v)):
        raise ValueError("--target-on-fixture takes 6 numbers X,Y,Z,RX,RY,RZ")
    return matrix_from_pose6(v)


def _read_poses(path: str | None) -> Any:
    if path is None:
        return None
    import numpy as np

    from common.transforms import matrix_from_pose6
    from common.yamlio import load_config_file

    doc = load_config_file(path)
    rows = doc.get("poses") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not rows:
        raise ValueError(f"{path}: poses: a list of [x, y, z, rx, ry, rz] is required")
    out = []
    for k, r in enumerate(rows):
        if not (isinstance(r, list) and len(r) == 6 and all(isinstance(x, (int, float)) for x in r)):
            raise ValueError(f"{path}: poses[{k}]: must be 6 numbers [x, y, z, rx, ry, rz], got {r!r}")
        out.append(matrix_from_pose6(np.asarray(r, float)))
    return out


def cmd_hand_eye(args) -> int:
    import yaml

    from common.charuco import load_target
    from common.errors import ConfigError
    from controller.calibrate.acquire import AcquisitionRefused
    from controller.calibrate.hand_eye import HandEyeLimits, HandEyeRefused
    from controller.calibrate.hand_eye_run import DEFAULT_FIXTURE_T_TARGET, PoseSpec, hand_eye_record, run_hand_eye
    from drivers.cell_config import load_cell_config
    from drivers.errors import DeviceError

    try:
        cell_cfg = load_cell_config(args.cell)
        target = load_target(args.target)
        fixture_T_target = _pose6_arg(args.target_on_fixture, DEFAULT_FIXTURE_T_TARGET)
        poses = _read_poses(args.poses)
    except (ConfigError, ValueError) as exc:
        return _fail(str(exc))
    if not (args.min_views >= 3 and args.views >= 1 and args.min_spread_deg >= 0):
        return _fail("--min-views must be >= 3, --views >= 1 and --min-spread-deg >= 0")
    n_poses, given = (len(poses), f"--poses {args.poses}: {len(poses)} poses") if poses is not None \
        else (args.views, f"--views {args.views}")
    if n_poses < args.min_views:        # knowable before any motion: refused before the arm moves
        return _fail(f"{given}: fewer than the {args.min_views} usable views the calibration needs "
                     f"(--min-views); nothing was moved, nothing written")
    if cell_cfg.camera.calibration is None:
        print("viper: warning: the cell has no camera.calibration: the target's poses use the nominal pinhole "
              "(calibrate the intrinsics first: docs/commissioning.md)", file=sys.stderr)
    limits = HandEyeLimits(min_views=args.min_views, min_spread_deg=args.min_spread_deg)
    spec = PoseSpec(args.views, args.standoff_mm, args.tilt_deg, args.roll_deg)
    try:
        res, acq = run_hand_eye(cell_cfg, target, fixture_T_target=fixture_T_target, spec=spec, poses=poses,
                                standoff_mm=args.standoff_mm, limits=limits, seed=args.seed)
    except (HandEyeRefused, AcquisitionRefused, ValueError) as exc:
        return _fail(f"hand-eye calibration refused: {getattr(exc, 'reason', exc)}; nothing written")
    except DeviceError as exc:
        return _fail(f"hand-eye calibration stopped by a device: {exc}; nothing written")
    rec = hand_eye_record(res, acq, target, fixture_T_target)
    if args.write_cell:
        from controller.calibrate.cell_write import CellWriteRefused, write_cell_hand_eye

        try:
            write_cell_hand_eye(args.cell, rec["tcp_T_cam"], rec["base_T_part"],
                                {k: rec[k] for k in ("tcp_T_cam_sd", "base_T_part_sd", "provenance")})
        except CellWriteRefused as exc:
            return _fail(str(exc))
        print(f"hand-eye calibration written into {args.cell} (tcp_T_cam, base_T_part, hand_eye_calibration)",
              file=sys.stderr)
    try:
        Path(args.output).write_text(yaml.safe_dump({"hand_eye_calibration": rec}, sort_keys=False))
    except OSError as exc:
        return _fail(f"cannot write {args.output}: {exc.strerror or exc}")
    print(json.dumps(rec, indent=1) if args.json else _hand_eye_text(res, acq, rec))
    print(f"calibration written to {args.output}", file=sys.stderr)
    return 0


def _hand_eye_text(res, acq, rec) -> str:
    lines = [f"{len(acq.views)} views ({len(acq.dropped)} dropped), orientation spread "
             + " / ".join(f"{s:.1f}" for s in res.spread_deg) + " deg, residual RMS "
             + f"{rec['provenance']['residual_rms_mm']:.3f} mm",
             "consistency (RMS spread of the target's corners in the base, mm): "
             + ", ".join(f"{k} {v:.4f}" for k, v in res.consistency_mm.items())
             + f"; used {res.hand_eye_method} and {res.robot_world_method}"]
    for key in ("tcp_T_cam", "base_T_part"):
        val, sd = rec[key], rec[key + "_sd"]
        lines.append(f"  {key:11s} " + " ".join(f"{v:9.3f}" for v in val[:3]) + " mm  "
                     + " ".join(f"{v:8.5f}" for v in val[3:]) + " rad")
        lines.append(f"  {'sd':11s} " + " ".join(f"{v:9.3f}" for v in sd[:3]) + " mm  "
                     + " ".join(f"{v:8.5f}" for v in sd[3:]) + " rad")
    for name, why in acq.dropped:
        lines.append(f"  dropped {name}: {why}")
    return "\n".join(lines)


def _register_robot(sub) -> None:
    r = sub.add_parser("robot", help="the arm's accuracy and repeatability at a plan's settings (ISO 9283 style), "
                                     "as the recipe's robot_error variances")
    r.add_argument("--cell", required=True, help="cell config (hand-eye calibrated: its tcp_T_cam and base_T_part)")
    r.add_argument("--target", required=True, help="target file (config/targets/*.yaml)")
    src = r.add_mutually_exclusive_group(required=True)
    src.add_argument("--plan", help="plan file: visit its settings (the target must be in view at each)")
    src.add_argument("--poses", metavar="FILE", help="visit these poses (YAML poses: [[x,y,z,rx,ry,rz], ...])")
    r.add_argument("--target-on-fixture", default=None, metavar="X,Y,Z,RX,RY,RZ",
                   help="the target's pose on the fixture (as for hand-eye; default 0,0,0,pi,0,0)")
    r.add_argument("--visits", type=int, default=10, help="visits per setting (default 10)")
    r.add_argument("-o", "--output", default="robot_accuracy.yaml", help="result file (default robot_accuracy.yaml)")
    r.add_argument("--write-recipe", metavar="RECIPE", help="replace this recipe's one-line robot_error with the "
                                                            "measured variances")
    r.set_defaults(func=cmd_robot)


def _robot_settings(args, cell_cfg, base_T_target, target) -> list:
    """The plan's settings, or --poses each focused at its distance to the target's centre."""
    import numpy as np

    from common.transforms import matrix_from_pose6
    from controller.calibrate.robot_accuracy import PoseSetting

    if args.plan:
        from planner.plan_model import Plan

        return list(Plan.load(args.plan).settings)
    table = cell_cfg.lens.calibration
    lo, hi = table.focus_distance_range_mm
    centre = (base_T_target @ np.r_[np.asarray(target.size_mm) / 2.0, 0.0, 1.0])[:3]
    out = []
    for k, p in enumerate(_read_poses(args.poses)):
        d = float(np.linalg.norm((p @ matrix_from_pose6(cell_cfg.tcp_T_cam))[:3, 3] - centre))
        out.append(PoseSetting(k, p, int(round(float(table.counts_from_distance(min(max(d, lo), hi)))))))
    return out


def cmd_robot(args) -> int:
    import yaml

    from common.charuco import load_target
    from common.errors import ConfigError
    from common.transforms import matrix_from_pose6
    from controller.calibrate.hand_eye_run import DEFAULT_FIXTURE_T_TARGET
    from controller.calibrate.robot_accuracy import RobotCheckRefused, measure_robot, robot_record, write_recipe
    from controller.calibrate.session import calibration_cell
    from drivers.cell_config import load_cell_config
    from drivers.errors import DeviceError

    try:
        cell_cfg = load_cell_config(args.cell)
        target = load_target(args.target)
        F = _pose6_arg(args.target_on_fixture, DEFAULT_FIXTURE_T_TARGET)
        X, Y = matrix_from_pose6(cell_cfg.tcp_T_cam), matrix_from_pose6(cell_cfg.base_T_part) @ F
        settings = _robot_settings(args, cell_cfg, Y, target)
    except (ConfigError, ValueError) as exc:
        return _fail(str(exc))
    if args.visits < 3:
        return _fail(f"--visits {args.visits}: need >= 3 visits per setting for a repeatability; nothing written")
    if args.write_recipe and not Path(args.write_recipe).is_file():
        return _fail(f"--write-recipe {args.write_recipe}: no such file")
    if cell_cfg.raw.get("hand_eye_calibration") is None:
        print("viper: warning: the cell's hand-eye is not calibrated (no hand_eye_calibration): its error is "
              "counted as the arm's systematic error", file=sys.stderr)
    try:
        with calibration_cell(cell_cfg, target, F) as cell:
            acc = measure_robot(cell, settings, target, X, Y, visits=args.visits)
    except RobotCheckRefused as exc:
        return _fail(f"robot check refused: {exc}; nothing written")
    except DeviceError as exc:
        return _fail(f"robot check stopped by a device: {exc}; nothing written")
    rec = robot_record(acc, args)
    if args.write_recipe:
        try:
            write_recipe(args.write_recipe, rec["robot_error"], rec["provenance"]["date"])
        except ValueError as exc:
            return _fail(str(exc))
        print(f"robot_error of {args.write_recipe} replaced by the measured variances (plan again)", file=sys.stderr)
    try:
        Path(args.output).write_text(yaml.safe_dump({"robot_accuracy": rec}, sort_keys=False))
    except OSError as exc:
        return _fail(f"cannot write {args.output}: {exc.strerror or exc}")
    for s in acc.settings:
        print(f"setting {s.index}: {s.visits} visits, AP {s.ap_mm:.4f} mm, RP {s.rp_mm:.4f} mm; systematic "
              + " ".join(f"{v:+.4f}" for v in s.systematic[:3]) + " mm, random sd "
              + " ".join(f"{v:.4f}" for v in s.random_sd[:3]) + " mm (camera x y z)")
    for name, why in acc.dropped:
        print(f"  dropped {name}: {why}")
    print("robot_error: " + json.dumps(rec["robot_error"]))
    print(f"result written to {args.output}", file=sys.stderr)
    return 0
