"""Controller overhead per sensor setting with instant FAKE devices, and the
peak memory of a 200-part run.

Devices are the in-process fakes of tests/unit/test_cycle_fakes.py (they
return at once); every device and measure call is timed and subtracted, so
what remains is the controller's own time: engine dispatch, PackML, decision,
frame check, bookkeeping and the SQLite commits (WAL, synchronous=FULL, on
the folder given by --dir, default a temporary folder).

Targets (issue 7): <= 20 ms per setting on one core; peak RSS < 400 MB.
"""
from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "unit"))

from controller.sequencer.cycle import CycleConfig, run_parts          # noqa: E402
from controller.plan_model import Plan                        # noqa: E402
from controller.store import ResultsStore                     # noqa: E402
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict  # noqa: E402


class Timed:
    """Wraps a device (or callable) and adds the time spent in it to a counter."""

    def __init__(self, inner, acc):
        self._inner, self._acc = inner, acc

    def __getattr__(self, name):
        attr = getattr(self._inner, name)
        if not callable(attr):
            return attr

        def call(*a, **k):
            t = time.perf_counter()
            try:
                return attr(*a, **k)
            finally:
                self._acc[0] += time.perf_counter() - t
        return call

    def __call__(self, *a, **k):
        t = time.perf_counter()
        try:
            return self._inner(*a, **k)
        finally:
            self._acc[0] += time.perf_counter() - t


class TimedCell:
    def __init__(self, cell, acc):
        self.robot = Timed(cell.robot, acc)
        self.lens = Timed(cell.lens, acc)
        self.camera = Timed(cell.camera, acc)
        self.plc = Timed(cell.plc, acc)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--parts", type=int, default=200)
    ap.add_argument("--settings", type=int, default=4)
    ap.add_argument("--image", default="1024x1280", help="HxW of the fake frames")
    ap.add_argument("--dir", default=None, help="folder for the results database")
    args = ap.parse_args()
    h, w = (int(v) for v in args.image.split("x"))
    rng = np.random.default_rng(7)
    names = [f"e{k}" for k in range(args.settings * 2)]
    ents = {n: dict(nominal_mm=20.0 + k, tolerance_mm=0.02, threshold=0.95, mean_mm=0.0, sd_mm=0.002)
            for k, n in enumerate(names)}
    plan = Plan.from_dict(make_plan_dict(ents, n_settings=args.settings))
    truths = {n: ents[n]["nominal_mm"] for n in names}
    cell = FakeCell(make_parts(args.parts, lambda k: dict(truths)), rng)
    cell.camera.image = rng.integers(10, 240, size=(h, w), dtype=np.uint8)
    acc = [0.0]
    meas = Timed(FakeMeasure(cell, rng), acc)
    tmp = tempfile.TemporaryDirectory() if args.dir is None else None
    folder = Path(args.dir or tmp.name)
    store = ResultsStore(folder / "bench.db", image_policy="failures")
    store_t = [0.0]
    for meth in ("begin_part", "finalise_part", "record_plc"):
        inner = getattr(store, meth)

        def timed(*a, _inner=inner, **k):
            t = time.perf_counter()
            try:
                return _inner(*a, **k)
            finally:
                store_t[0] += time.perf_counter() - t
        setattr(store, meth, timed)
    cfg = CycleConfig(part_timeout_s=1.0, ack_timeout_s=1.0)
    t0 = time.perf_counter()
    s = run_parts(TimedCell(cell, acc), plan, None, store, meas, args.parts, config=cfg)
    wall = time.perf_counter() - t0
    store.close()
    settings_run = sum(o.settings_run for o in s.outcomes)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    own = wall - acc[0]
    print(f"parts {len(s.outcomes)} ({s.ended_by}, {s.n_pass} pass), settings run {settings_run}, "
          f"frames {h}x{w} uint8")
    print(f"wall {wall:.3f} s, in fake devices+measure {acc[0]:.3f} s")
    print(f"controller overhead per setting: {1e3 * own / settings_run:.2f} ms "
          f"(of which SQLite commits {1e3 * store_t[0] / settings_run:.2f} ms; "
          f"{1e3 * store_t[0] / max(len(s.outcomes), 1):.2f} ms per part)  target <= 20 ms")
    print(f"peak RSS of the {args.parts}-part run: {peak_mb:.0f} MB  target < 400 MB")
    if tmp is not None:
        tmp.cleanup()
    return 0 if s.ended_by == "done" else 1


if __name__ == "__main__":
    sys.exit(main())
