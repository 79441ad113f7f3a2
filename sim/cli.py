"""``viper sim up`` / ``viper sim check``: run a cell's emulators, check its drivers.

    viper sim up --cell config/cells/hil.yaml      # start emulators, print addresses, Ctrl-C stops
    viper sim check --cell config/cells/hil.yaml   # connect each real driver, print a state table
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

from sim.sim_plc import FAULTS

DEFAULT_CELL = "config/cells/hil.yaml"


def register(subparsers) -> None:
    p = subparsers.add_parser("sim", help="wire-level emulators of a cell (up) and a driver check (check)",
                              description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="sim_command", metavar="{up,check,charuco}")
    sub.required = True
    up = sub.add_parser("up", help="start every emulator of the cell; Ctrl-C (SIGINT/SIGTERM) stops them")
    up.add_argument("--cell", default=DEFAULT_CELL, help=f"cell config (default {DEFAULT_CELL})")
    up.add_argument("--no-robot", action="store_true", help="do not start the UR emulator")
    up.add_argument("--parts", type=int, default=None, help="parts the emulated PLC feeds (default plc.sim.feeder.parts)")
    up.add_argument("--feeder-fault", choices=FAULTS, default=None,
                    help="inject a PLC handshake fault for every part (sim/sim_plc.py)")
    up.add_argument("--duration", type=float, default=None, help="stop by itself after this many seconds")
    up.add_argument("--part-mesh", default=None,
                    help="the part's mesh file (the recipe's part.mesh): the UR emulator's motion check of a cell "
                         "with a collision: section holds it at base_T_part (docs/motion.md)")
    up.add_argument("--home-joints", default=None, metavar="J1,...,J6",
                    help="the arm's start joints (rad), e.g. a plan's model.motion.home_joints_rad "
                         "(default: home_pose in the emulator's IK branch)")
    up.set_defaults(func=cmd_up)
    ck = sub.add_parser("check", help="connect every driver of the cell and print each device's state")
    ck.add_argument("--cell", default=DEFAULT_CELL, help=f"cell config (default {DEFAULT_CELL})")
    ck.add_argument("--initialize-lens", action="store_true",
                    help="also run the lens start-up sequence (learns the focus range)")
    ck.set_defaults(func=cmd_check)
    ch = sub.add_parser("charuco", help="simulated images of a ChArUco target for `viper calibrate intrinsics`, "
                                        "from a camera of known intrinsics (the cell's, with distortion)")
    ch.add_argument("--target", required=True, help="target file (config/targets/*.yaml)")
    ch.add_argument("--cell", default="config/cells/sim.yaml", help="cell whose camera.intrinsics are the truth "
                                                                    "(default config/cells/sim.yaml)")
    ch.add_argument("-o", "--output", required=True, help="folder for the images and truth.yaml")
    ch.add_argument("--views", type=int, default=15, help="number of images (default 15)")
    ch.add_argument("--seed", type=int, default=0)
    ch.add_argument("--distortion", default="-0.3,0.5,0.0005,-0.0003", metavar="K1,K2,P1,P2",
                    help="the true lens distortion (default -0.3,0.5,0.0005,-0.0003)")
    ch.add_argument("--principal-offset", default="3,-2", metavar="DX,DY",
                    help="true principal point minus the image centre, px (default 3,-2)")
    ch.add_argument("--noise-dn", type=float, default=1.0, help="sensor noise sd in DN (default 1)")
    ch.set_defaults(func=cmd_charuco)


def _err(msg: str) -> None:
    print(f"viper: {msg}", file=sys.stderr)


def _load(path: str):
    from drivers.cell_config import load_cell_config
    from drivers.factory import quiet_client_logs

    quiet_client_logs()      # failed connects/binds: this command reports the typed errors
    return load_cell_config(path)


def cmd_up(args) -> int:
    from drivers.errors import ConfigError
    from sim.cell_runner import EmulatedCell, format_table

    try:
        cell = _load(args.cell)
    except ConfigError as exc:
        _err(str(exc))
        return 2
    if args.parts is not None and args.parts < 0:
        _err(f"--parts must be >= 0, got {args.parts}")
        return 2
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    if args.part_mesh is not None and not os.path.isfile(args.part_mesh):
        _err(f"--part-mesh: {args.part_mesh}: file not found")
        return 2
    ur_args = () if args.home_joints is None else (f"--home-joints={args.home_joints}",)
    emu = EmulatedCell(cell, robot=not args.no_robot, parts=args.parts, feeder_fault=args.feeder_fault,
                       part_mesh=args.part_mesh, ur_args=ur_args)
    try:
        try:
            rows = emu.start()
        except (OSError, RuntimeError) as exc:
            _err(f"cannot start the emulators of {args.cell}: {exc}")
            return 1
        print(f"cell {cell.name} ({args.cell}): emulators up")
        print(format_table(rows), flush=True)
        for line in emu.ur_output:            # what the UR emulator checks each commanded move against
            if "motion check:" in line:
                print("robot " + line.replace("[ur-emulator] ", ""), flush=True)
        print("Ctrl-C stops.", flush=True)
        failed = emu.watch(stop, args.duration)       # every emulator checked while it serves
        if failed:
            for f in failed:
                _err(f"emulator down: {f}")
            print("stopping the other emulators ...", flush=True)
            return 1
        print("stopping emulators ...", flush=True)
    finally:
        emu.stop()
        for s, h in old.items():
            signal.signal(s, h)
    print("stopped.", flush=True)
    return 0


def cmd_check(args) -> int:
    from drivers.errors import ConfigError
    from sim.cell_runner import check_cell, format_table

    try:
        cell = _load(args.cell)
    except ConfigError as exc:
        _err(str(exc))
        return 2
    rows = check_cell(cell, initialize_lens=args.initialize_lens)
    print(f"cell {cell.name} ({args.cell})")
    print(format_table(rows), flush=True)
    failed = [r.device for r in rows if r.status != "OK"]
    if failed:
        _err(f"{len(failed)} device(s) failed: {', '.join(failed)}")
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m sim.cli up ...``) until the CLI wires it in."""
    parser = argparse.ArgumentParser(prog="viper")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["sim"] + list(sys.argv[1:] if argv is None else argv))
    return args.func(args)


def cmd_charuco(args) -> int:
    """Write --views images of the target seen by the cell's camera with the given distortion
    and principal point, and truth.yaml with the true camera matrix, distortion and poses."""
    from pathlib import Path

    import cv2
    import numpy as np
    import yaml

    from common.charuco import load_target
    from drivers.errors import ConfigError
    from sim.charuco_views import camera_matrix, render_views

    try:
        target = load_target(args.target)
        cam = _load(args.cell).camera.intrinsics
        dist = np.array([float(v) for v in args.distortion.split(",")] + [0.0])
        off = tuple(float(v) for v in args.principal_offset.split(","))
    except ConfigError as exc:
        _err(str(exc))
        return 2
    except ValueError:
        _err("--distortion takes K1,K2,P1,P2 and --principal-offset DX,DY (numbers)")
        return 2
    if len(dist) != 5 or len(off) != 2 or not 1 <= args.views <= 500:
        _err("--distortion takes 4 numbers, --principal-offset 2, --views 1..500")
        return 2
    size = (cam.width_px, cam.height_px)
    K = camera_matrix(cam.focal_length_mm, tuple(cam.pixel_pitch_mm), size, off)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    views = render_views(target, K, dist, size, args.views, seed=args.seed, noise_dn=args.noise_dn)
    for v in views:
        cv2.imwrite(str(out / f"{v.name}.png"), v.image)
    truth = {"camera_matrix": K.tolist(), "distortion": dist.tolist(), "image_size": list(size),
             "target": target.record(), "seed": args.seed,
             "cam_T_board": {v.name: v.cam_T_board.tolist() for v in views}}
    (out / "truth.yaml").write_text(yaml.safe_dump(truth, sort_keys=False))
    print(f"{len(views)} images of {target.name} in {out} (truth: {out / 'truth.yaml'})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
