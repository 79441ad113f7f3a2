"""The controller process killed (SIGKILL) mid-cycle, then restarted: the part
in progress is rejected ABORTED_RESTART exactly once, nothing lost or doubled."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path


from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.packml import State
from controller.plan_model import Plan
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import ResultsStore
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

HERE = Path(__file__).resolve().parent

CHILD = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from controller.sequencer.cycle import CycleConfig, run_parts
    from controller.plan_model import Plan
    from controller.store import ResultsStore
    from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict
    rng = np.random.default_rng(5)
    cell = FakeCell(make_parts(3, lambda k: {"width": 25.0, "height": 12.0}), rng)
    def hook(n):
        if n == 3:                       # first capture of part 2
            os.kill(os.getpid(), signal.SIGKILL)
    cell.camera.hook = hook
    store = ResultsStore(sys.argv[1])
    run_parts(cell, Plan.from_dict(make_plan_dict()), None, store, FakeMeasure(cell, rng), 3,
              config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))
    print("not killed")
""")


def test_sigkill_mid_cycle_then_restart(tmp_path, rng):
    db = tmp_path / "r.db"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", CHILD, str(db)], env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    with ResultsStore(db) as store:
        rows = store.parts()
        assert [(r["part_id"], r["state"]) for r in rows] == [("1", "done"), ("2", "in_progress")]
        # restart: the PLC still presents part 2, then part 3
        cell = FakeCell(make_parts(2, lambda k: {"width": 25.0, "height": 12.0}, start_id=2), rng)
        plan = Plan.from_dict(make_plan_dict())
        s = run_parts(cell, plan, "sha256:recipe-a", store, FakeMeasure(cell, rng), 1,
                      config=CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2))
        assert s.state is State.COMPLETE and [r["part_id"] for r in s.recovered] == ["2"]
        rows = store.parts()
        assert [r["part_id"] for r in rows] == ["1", "2", "3"]
        r2 = rows[1]
        assert r2["verdict"] == "reject" and r2["result_code"] == int(RC.ABORTED_RESTART)
        assert r2["recovered"] == 1 and r2["plc_verdict"] == "reject" and r2["plc_acked"] == 1
        assert cell.plc.told[0] == dict(part_id=2, pass_=0, fail=1, result_code=int(RC.ABORTED_RESTART))
        assert rows[2]["verdict"] == "pass"
        assert store.recover_in_progress() == []                     # exactly once
        assert [r["result_code"] for r in store.parts()] == [0, int(RC.ABORTED_RESTART), 0]
