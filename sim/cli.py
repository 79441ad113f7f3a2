"""``viper sim up`` / ``viper sim check``: run a cell's emulators, check its drivers.

    viper sim up --cell config/cells/hil.yaml      # start emulators, print addresses, Ctrl-C stops
    viper sim check --cell config/cells/hil.yaml   # connect each real driver, print a state table
"""
from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from sim.sim_plc import FAULTS

DEFAULT_CELL = "config/cells/hil.yaml"


def register(subparsers) -> None:
    p = subparsers.add_parser("sim", help="wire-level emulators of a cell (up) and a driver check (check)",
                              description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="sim_command", metavar="{up,check}")
    sub.required = True
    up = sub.add_parser("up", help="start every emulator of the cell; Ctrl-C (SIGINT/SIGTERM) stops them")
    up.add_argument("--cell", default=DEFAULT_CELL, help=f"cell config (default {DEFAULT_CELL})")
    up.add_argument("--no-robot", action="store_true", help="do not start the UR emulator")
    up.add_argument("--parts", type=int, default=None, help="parts the emulated PLC feeds (default plc.sim.feeder.parts)")
    up.add_argument("--feeder-fault", choices=FAULTS, default=None,
                    help="inject a PLC handshake fault for every part (sim/sim_plc.py)")
    up.add_argument("--duration", type=float, default=None, help="stop by itself after this many seconds")
    up.set_defaults(func=cmd_up)
    ck = sub.add_parser("check", help="connect every driver of the cell and print each device's state")
    ck.add_argument("--cell", default=DEFAULT_CELL, help=f"cell config (default {DEFAULT_CELL})")
    ck.add_argument("--initialize-lens", action="store_true",
                    help="also run the lens start-up sequence (learns the focus range)")
    ck.set_defaults(func=cmd_check)


def _err(msg: str) -> None:
    print(f"viper: {msg}", file=sys.stderr)


def _load(path: str):
    from drivers.cell_config import load_cell_config

    # pymodbus logs every failed connect/bind itself; the driver already turns those into
    # typed errors that this command reports, so keep its own log lines off the terminal.
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)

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
    emu = EmulatedCell(cell, robot=not args.no_robot, parts=args.parts, feeder_fault=args.feeder_fault)
    try:
        try:
            rows = emu.start()
        except (OSError, RuntimeError) as exc:
            _err(f"cannot start the emulators of {args.cell}: {exc}")
            return 1
        print(f"cell {cell.name} ({args.cell}): emulators up")
        print(format_table(rows), flush=True)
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


if __name__ == "__main__":
    sys.exit(main())
