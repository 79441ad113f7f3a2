"""The tasks of ``viper plan-batch``: one recipe file planned to one plan file.

:func:`plan_one` is the one function both the serial path (:func:`run_serial`) and the
Dask tasks (:func:`run_dask`) call, so a plan from a batch is the plan ``viper plan``
writes for the same recipe, cell, optimizer, seed and groups: the same recipe loader, the
same ``planner.coverage.plan_recipe`` call and the same ``PlanBuilder.dump`` (the file
bytes and the plan digest are equal; tests/unit/test_plan_batch.py checks it). A task never
raises for a recipe's problem: a malformed recipe (file, field, reason) or a mesh the
planner refuses is a result with code 2, an incomplete plan a result with code 3 (the
``viper plan`` exit-3 line; no file is written), so one bad recipe does not stop the batch.

Dask: a LocalCluster of worker processes (one thread each: the planner holds the GIL for
most of its time and limits its BLAS pools itself, planner/optimize/threads.py) unless a
scheduler address is given. Remote workers need this checkout importable and the recipe
files, the cell config and the output folder at the same paths (a shared file system):
a task reads the recipe and writes its plan where the worker runs.
"""
from __future__ import annotations

import asyncio
import functools
import logging
import os
import socket
import time
from dataclasses import dataclass
from typing import Callable, Iterable

_TASKS_IN_PROCESS = [0]     # how many tasks this process ran: the first pays numba's load/compile


@dataclass(frozen=True)
class PlanJob:
    """One task: plan ``recipe`` (a file) to ``output`` for the cell config ``cell`` (None:
    no cell); seed / optimizer None = the recipe's own, as ``viper plan``."""
    recipe: str
    output: str
    cell: str | None
    seed: int | None = None
    optimizer: str | None = None
    groups: str = "auto"


@dataclass(frozen=True)
class PlanResult:
    """What one task gives back. code: 0 planned (plan and digest set), 2 bad input, 3 the
    recipe cannot be fully planned (no file written), 4 the task itself failed (a bug or a
    lost worker). seconds: the whole task (load, plan, write), cpu_seconds its CPU time (this
    process, all its threads). worker: host:pid; first: the
    first task of its process (it pays the planner's imports and numba's first use)."""
    recipe: str
    plan: str | None
    digest: str | None
    seconds: float
    error: str | None
    code: int = 0
    worker: str = ""
    first: bool = False
    warnings: tuple[str, ...] = ()
    cpu_seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.code == 0


@functools.lru_cache(maxsize=8)
def _cell(path: str):
    from controller.cli.plan import planning_cell
    return planning_cell(path)


def plan_one(job: PlanJob) -> PlanResult:
    """Plan one recipe file to one plan file, as ``viper plan RECIPE -o OUTPUT`` does."""
    import warnings

    from controller.cli.plan import _unmeasured_text
    from controller.recipe import load_recipe
    from drivers.errors import ConfigError
    from planner.mesh import MeshWarning

    t0, cpu0 = time.perf_counter(), time.process_time()
    _TASKS_IN_PROCESS[0] += 1
    worker, first = f"{socket.gethostname()}:{os.getpid()}", _TASKS_IN_PROCESS[0] == 1

    def done(plan=None, digest=None, error=None, code=0, warns=()):
        return PlanResult(job.recipe, plan, digest, time.perf_counter() - t0, error, code, warnings=tuple(warns),
                          worker=worker, first=first, cpu_seconds=time.process_time() - cpu0)

    try:
        recipe = load_recipe(job.recipe)
        cell, tables, calibration = _cell(job.cell) if job.cell else (None, None, None)
    except ConfigError as exc:
        return done(error=str(exc), code=2)
    inline = f"{recipe.source}: part: "
    warns = [f"{job.recipe}: part.mesh: {w.removeprefix(inline)}" for w in recipe.extra.get("mesh_warnings", [])]
    warnings.simplefilter("ignore", MeshWarning)        # reported once, above (as viper plan)
    from planner.coverage import plan_recipe
    try:
        plan = plan_recipe(recipe, cell=cell, optimizer=job.optimizer or recipe.planner.optimizer, seed=job.seed,
                           lens_tables=tables, groups=job.groups, camera_calibration=calibration)
    except ValueError as exc:                           # mesh problems (MeshError), bad geometry
        return done(error=f"{job.recipe}: {exc}", code=2, warns=warns)
    if not plan.complete:
        names = ", ".join(_unmeasured_text(u, plan) for u in plan.unmeasured) or "(no setting found)"
        return done(error=f"{job.recipe}: cannot plan every entity ({names}); no plan written", code=3, warns=warns)
    try:
        plan.dump(job.output)
    except OSError as exc:
        return done(error=f"cannot write {job.output}: {exc.strerror or exc}", code=2, warns=warns)
    return done(plan=job.output, digest=plan.to_dict()["plan_digest"], warns=warns)


OnResult = Callable[[PlanResult], None]


def run_serial(jobs: Iterable[PlanJob], on_result: OnResult | None = None) -> list[PlanResult]:
    """Every job in this process, one after the other (the reference for the Dask path)."""
    out = []
    for job in jobs:
        out.append(plan_one(job))
        if on_result:
            on_result(out[-1])
    return out


class SchedulerError(Exception):
    """The Dask scheduler cannot be reached or the cluster cannot be started (one line)."""


def connect(scheduler: str | None, workers: int, timeout_s: float):
    """(client, cluster or None): a Client of the scheduler at ``scheduler``, else of a new
    LocalCluster of ``workers`` processes with one thread each. SchedulerError when the
    address cannot be reached within ``timeout_s``."""
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            # a Client that fails to connect keeps its IO-loop thread and sockets, so reach the
            # scheduler first on a loop of our own (distributed's comm handshake, bounded)
            asyncio.run(_reach(scheduler, timeout_s))
            return Client(scheduler, timeout=timeout_s, set_as_default=False), None
        except (OSError, ValueError, TypeError) as exc:     # TimeoutError is an OSError
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            if not isinstance(exc, OSError):
                raise SchedulerError(f"--scheduler {scheduler}: not a Dask scheduler address ({reason})") from None
            raise SchedulerError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within "
                                 f"{timeout_s:g} s ({reason})") from None
    try:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR, timeout=timeout_s)
    except (OSError, RuntimeError) as exc:
        raise SchedulerError(f"cannot start a local Dask cluster of {workers} workers: {exc}") from None
    try:
        return Client(cluster, timeout=timeout_s, set_as_default=False), cluster
    except BaseException:
        cluster.close()
        raise


async def _reach(address: str, timeout_s: float) -> None:
    from distributed.comm import connect as comm_connect
    async def reach():
        comm = await comm_connect(address, timeout=timeout_s)
        await comm.close()
    try:
        await asyncio.wait_for(reach(), timeout_s)      # the handshake too: a silent port does not hang
    except asyncio.TimeoutError:
        raise TimeoutError("no handshake from a Dask scheduler there") from None


def run_dask(jobs: list[PlanJob], *, scheduler: str | None = None, workers: int = 2, connect_timeout_s: float = 10.0,
             batch_timeout_s: float | None = None, on_result: OnResult | None = None) -> list[PlanResult]:
    """Every job as one Dask task; results in job order (``on_result`` as each finishes).
    A task that raises (a bug, a lost worker) is a code-4 result; tasks still running when
    ``batch_timeout_s`` runs out are cancelled and reported as code 4. The client and a
    local cluster are closed on the way out."""
    from distributed import as_completed
    client, cluster = connect(scheduler, workers, connect_timeout_s)
    results: list[PlanResult | None] = [None] * len(jobs)
    try:
        futures = client.map(plan_one, jobs, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures, loop=client.loop, timeout=batch_timeout_s):
                i = index[fut.key]
                results[i] = res = _result_of(fut, jobs[i])
                if on_result:
                    on_result(res)
        except TimeoutError:
            client.cancel([f for f in futures if results[index[f.key]] is None])
        for i, r in enumerate(results):
            if r is None:
                results[i] = res = PlanResult(jobs[i].recipe, None, None, float(batch_timeout_s or 0), "not "
                                              f"finished within the batch timeout of {batch_timeout_s:g} s", 4)
                if on_result:
                    on_result(res)
    finally:
        client.close(timeout=connect_timeout_s)
        if cluster is not None:
            cluster.close(timeout=connect_timeout_s)
    return [r for r in results if r is not None]


def _result_of(fut, job: PlanJob) -> PlanResult:
    try:
        return fut.result()
    except Exception as exc:        # a bug in a task or a worker lost: the batch goes on
        reason = (str(exc).strip().splitlines() or [""])[0]
        return PlanResult(job.recipe, None, None, 0.0, f"{job.recipe}: task failed: {type(exc).__name__}: "
                          f"{reason}", 4)
