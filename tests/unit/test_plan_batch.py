"""viper plan-batch: the Dask batch gives the plans serial planning gives (bytes and digests),
a malformed recipe's error (file, field, reason) with the others planned, exit codes 0/2/3,
an unreachable scheduler as one line and exit 2 within its timeout, no process left behind."""
import argparse
import json
import os
import socket
import threading
import time

import psutil
import pytest
import yaml

from controller.cli import plan as cmd_plan
from controller.cli import plan_batch as cmd_batch
from controller.cli.batch_tasks import PlanJob, PlanResult, plan_one, run_serial

from test_plan_cli import _recipe


def _run(module, name, argv):
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    module.register(sub)
    args = ap.parse_args([name] + argv)
    return args.func(args)


def _malformed(tmp_path):
    p = _recipe(tmp_path, "bad", 2e-5, 0.95)
    doc = yaml.safe_load(p.read_text())
    doc["entities"][0]["tolerance_mm"] = -0.5
    p.write_text(yaml.safe_dump(doc))
    return p


def _records(out: str) -> dict:
    return {json.loads(line)["recipe"].rsplit("/", 1)[-1]: json.loads(line) for line in out.splitlines()}


def _sockets() -> set[str]:
    out = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:"):
            out.add(target)
    return out


def _assert_cluster_gone(threads_before, sockets_before, wait_s=5.0):
    """No worker, nanny or scheduler process, thread or socket left, save what the libraries
    keep for the process's life by design: distributed's one offload thread (Dask-Offload, a
    module-level executor reused by every later client) and multiprocessing's resource
    tracker (one per parent process, started by the first spawned child)."""
    deadline = time.monotonic() + wait_s
    while True:
        threads = {t.name for t in threading.enumerate() if t not in threads_before and t.is_alive()}
        threads = {n for n in threads if not n.startswith("Dask-Offload")}
        sockets = _sockets() - sockets_before
        kids = [c.cmdline() for c in psutil.Process().children(recursive=True)
                if "multiprocessing.resource_tracker" not in " ".join(c.cmdline())]
        if not (threads or sockets or kids) or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert not threads and not sockets and not kids, (threads, len(sockets), kids)


@pytest.mark.allow_leaks(reason="distributed keeps one Dask-Offload thread per process by design; the test "
                                "checks everything else itself (_assert_cluster_gone)")
def test_local_cluster_batch_equals_serial_and_reports_the_malformed_recipe(tmp_path, capsys):
    threads_before, sockets_before = set(threading.enumerate()), _sockets()
    recipes = tmp_path / "recipes"
    recipes.mkdir()
    a, b = _recipe(recipes, "box_a", 2e-5, 0.95), _recipe(recipes, "box_b", 5e-5, 0.9)
    bad = _malformed(recipes)
    t0 = time.perf_counter()
    code = _run(cmd_batch, "plan-batch", [str(recipes), "-o", str(tmp_path / "plans"), "--workers", "2", "--json"])
    cap = capsys.readouterr()
    assert code == 2, cap.err                       # some bad input, the others planned
    rec = _records(cap.out)
    assert rec["bad.yaml"]["code"] == 2 and rec["bad.yaml"]["plan"] is None
    err = rec["bad.yaml"]["error"]
    assert str(bad) in err and "tolerance_mm" in err and "must be > 0" in err
    assert f"BAD   {err}" in cap.err and "Traceback" not in cap.err
    assert {rec[n]["code"] for n in ("box_a.yaml", "box_b.yaml")} == {0}
    assert len({rec[n]["worker"] for n in rec}) >= 1
    # the same jobs serially in this process: the same digests, the same bytes
    serial = tmp_path / "serial"
    serial.mkdir()
    cell = cmd_batch.make_jobs(argparse.Namespace(seeds=None, optimizers=None, no_cell=False, cell=None,
                                                  output=str(serial), inputs=[str(a), str(b)],
                                                  groups="auto"))[0].cell
    ref = run_serial([PlanJob(str(p), str(serial / f"{p.stem}.yaml"), cell) for p in (a, b)])
    for p, r in zip((a, b), ref):
        assert r.ok and rec[p.name]["digest"] == r.digest
        assert (tmp_path / "plans" / f"{p.stem}.yaml").read_bytes() == (serial / f"{p.stem}.yaml").read_bytes()
    # and what `viper plan` writes for the same recipe
    assert _run(cmd_plan, "plan", [str(a), "-o", str(tmp_path / "viper_plan.yaml")]) == 0
    assert (tmp_path / "viper_plan.yaml").read_bytes() == (tmp_path / "plans" / "box_a.yaml").read_bytes()
    _assert_cluster_gone(threads_before, sockets_before)
    assert time.perf_counter() - t0 < 240


def test_seeds_are_variants_and_an_incomplete_recipe_exits_3(tmp_path, capsys):
    ok = _recipe(tmp_path, "ok", 2e-5, 0.95)
    hopeless = _recipe(tmp_path, "hopeless", 0.03, 0.9999)
    code = _run(cmd_batch, "plan-batch", [str(ok), str(hopeless), "-o", str(tmp_path / "p"), "--workers", "0",
                                          "--seeds", "1,2", "--no-cell", "--json"])
    cap = capsys.readouterr()
    assert code == 3
    lines = [json.loads(x) for x in cap.out.splitlines()]
    assert [(x["plan"] or "").rsplit("/", 1)[-1] for x in lines] == ["ok.seed1.yaml", "ok.seed2.yaml", "", ""]
    assert yaml.safe_load((tmp_path / "p" / "ok.seed2.yaml").read_text())["model"]["seed"] == 2
    assert all("cannot plan every entity (top_front: best P" in x["error"] and "no plan written" in x["error"]
               for x in lines[2:])
    assert not (tmp_path / "p" / "hopeless.seed1.yaml").exists()


def test_unreachable_scheduler_is_one_line_exit_2_within_the_timeout(tmp_path, capsys):
    r = _recipe(tmp_path, "ok", 2e-5, 0.95)
    with socket.socket() as closed, socket.socket() as silent:
        closed.bind(("127.0.0.1", 0))               # a port nobody listens on
        silent.bind(("127.0.0.1", 0))
        silent.listen(4)                            # one that accepts and never answers the handshake
        for sock in (closed, silent):
            port = sock.getsockname()[1]
            t0 = time.perf_counter()
            code = _run(cmd_batch, "plan-batch", [str(r), "-o", str(tmp_path / "p"), "--scheduler",
                                                  f"tcp://127.0.0.1:{port}", "--connect-timeout", "2"])
            took = time.perf_counter() - t0
            err = capsys.readouterr().err.strip().splitlines()
            assert code == 2 and took < 15
            assert err[-1].startswith(f"viper: --scheduler tcp://127.0.0.1:{port}: cannot reach the Dask scheduler "
                                      "within 2 s ("), err
    assert _run(cmd_batch, "plan-batch", [str(r), "-o", str(tmp_path / "p"), "--scheduler", "bogus://x"]) == 2
    assert "not a Dask scheduler address (unknown address scheme 'bogus'" in capsys.readouterr().err
    assert not list((tmp_path / "p").glob("*.yaml"))


def test_bad_batch_input_is_exit_2_before_any_task(tmp_path, capsys):
    r = _recipe(tmp_path, "ok", 2e-5, 0.95)
    other = tmp_path / "other"
    other.mkdir()
    _recipe(other, "ok", 1e-5, 0.95)
    for argv, text in [([str(tmp_path / "missing.yaml")], "no such recipe file or folder"),
                       ([str(r), str(other / "ok.yaml")], "two recipes named 'ok'"),
                       ([str(r), "--seeds", "1,x"], "--seeds: expected a comma-separated list"),
                       ([str(r), "--optimizers", "nope"], "--optimizers: 'nope' is not one of"),
                       ([str(r), "--workers", "-1"], "--workers must be >= 1")]:
        assert _run(cmd_batch, "plan-batch", argv + ["-o", str(tmp_path / "p")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("viper: ") and text in err, (argv, err)


def test_exit_code_precedence_and_a_task_is_plan_one():
    def r(code):
        return PlanResult("x", None, None, 0.0, None, code)
    assert cmd_batch.exit_code([r(0), r(0)]) == 0
    assert cmd_batch.exit_code([r(3), r(2), r(0)]) == 2
    assert cmd_batch.exit_code([r(3), r(0)]) == 3
    assert cmd_batch.exit_code([r(2), r(4)]) == 4
    res = plan_one(PlanJob("/nonexistent/recipe.yaml", "/tmp/never.yaml", None))
    assert res.code == 2 and "/nonexistent/recipe.yaml" in res.error


@pytest.mark.allow_leaks(reason="distributed keeps one Dask-Offload thread per process by design; the test "
                                "checks everything else itself (_assert_cluster_gone)")
def test_a_running_scheduler_given_by_address_plans_the_batch(tmp_path, capsys):
    from distributed import LocalCluster
    threads_before, sockets_before = set(threading.enumerate()), _sockets()
    r = _recipe(tmp_path, "ok", 2e-5, 0.95)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        code = _run(cmd_batch, "plan-batch", [str(r), "-o", str(tmp_path / "p"), "--scheduler",
                                              cluster.scheduler_address, "--no-cell", "--seeds", "0,5", "--json"])
        cap = capsys.readouterr()
        assert code == 0, cap.err
        assert f"on {cluster.scheduler_address}" in cap.err
        # the batch timeout: unfinished tasks cancelled and reported, exit 4, the cluster still usable
        t0 = time.perf_counter()
        code = _run(cmd_batch, "plan-batch", [str(r), "-o", str(tmp_path / "late"), "--scheduler",
                                              cluster.scheduler_address, "--no-cell", "--timeout", "0.05"])
        late = capsys.readouterr().err
        assert code == 4 and time.perf_counter() - t0 < 15, late
        assert "not finished within the batch timeout of 0.05 s" in late
    ref = plan_one(PlanJob(str(r), str(tmp_path / "ref.yaml"), None, 5))
    rec = [json.loads(x) for x in cap.out.splitlines()]
    assert rec[1]["digest"] == ref.digest and rec[0]["digest"] != ref.digest
    assert (tmp_path / "p" / "ok.seed5.yaml").read_bytes() == (tmp_path / "ref.yaml").read_bytes()
    _assert_cluster_gone(threads_before, sockets_before)


def test_a_calibrated_cell_gives_the_same_plan_to_plan_batch_and_viper_plan(tmp_path):
    """The cell's camera calibration enters the plan's error budget (its calibration term):
    `viper plan --cell`, plan-batch's task and `viper run`'s own planning read the cell the
    same way (controller/cli/plan.py planning_cell), so a batch plan for a calibrated cell is
    the file `viper plan` writes, and not the uncalibrated cell's."""
    from test_cell_calibration import cell_with, record

    cal_cell = tmp_path / "calibrated.yaml"
    cal_cell.write_text(yaml.safe_dump(cell_with(record())))
    box = _recipe(tmp_path, "box", 2e-5, 0.95)
    ref = tmp_path / "viper_plan.yaml"
    assert _run(cmd_plan, "plan", [str(box), "--cell", str(cal_cell), "-o", str(ref)]) == 0
    got = plan_one(PlanJob(str(box), str(tmp_path / "batch.yaml"), str(cal_cell)))
    assert got.ok and (tmp_path / "batch.yaml").read_bytes() == ref.read_bytes()
    plain = plan_one(PlanJob(str(box), str(tmp_path / "plain.yaml"), "config/cells/sim.yaml"))
    assert plain.ok and plain.digest != got.digest
