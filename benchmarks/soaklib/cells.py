"""Several cells on one PostgreSQL database (benchmarks/soak.py --cells N): N in-process
stations (soak.soak: PLC and device faults, each its own PLC program, fakes, engine and
store connection, each holding its cell's lease) run at once in threads against one
database. Each cell is checked as the in-process phase checks it, on its own rows; the
database is then checked as a whole: every row belongs to one of the cells, the ids are
unique, the cells' rows together are every row (none lost, none doubled), and
``viper report``'s figures over the database equal the union of the cells'."""
from __future__ import annotations

import collections
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _server():
    """A throwaway PostgreSQL server (tests/pg_cluster.py) and a database on it."""
    sys.path.insert(0, str(ROOT / "tests"))
    from pg_cluster import PgCluster

    cluster = PgCluster().start()
    return cluster, cluster.new_database()


def union_check(url: str, per_cell: dict[str, dict]) -> dict:
    """The database against what each cell recorded (module doc)."""
    from controller.report import build_report
    from controller.store import ResultsStore

    with ResultsStore(url, image_policy="none") as s:
        rows = s.parts()
        rep = build_report(s, type1_min=10 ** 6)
        per_report = {c: build_report(s, cell=c, type1_min=10 ** 6).summary for c in per_cell}
    ids = [r["id"] for r in rows]
    by_cell = collections.Counter(r["cell"] for r in rows)
    problems = []
    if len(set(ids)) != len(ids):
        problems.append(f"{len(ids) - len(set(ids))} duplicate ids")
    if set(by_cell) != set(per_cell):
        problems.append(f"cells in the database {sorted(by_cell)} != the stations' {sorted(per_cell)}")
    for c, f in per_cell.items():
        if by_cell.get(c, 0) != f["rows"]:
            problems.append(f"{c}: {by_cell.get(c, 0)} rows in the database, the station read {f['rows']}")
    if rep.summary["n_parts"] != sum(p["n_parts"] for p in per_report.values()):
        problems.append("the report over the database is not the sum of the cells' reports")
    if rep.summary["n_pass"] != sum(p["n_pass"] for p in per_report.values()):
        problems.append("the report's passes over the database are not the cells' passes together")
    return dict(rows=len(rows), by_cell=dict(by_cell), report_parts=rep.summary["n_parts"], problems=problems)


def cells_soak(n_cells: int, n_parts: int, *, url: str | None, fault_rate: float, seed: int, policy: str,
               folder: Path, max_s: float) -> list[tuple[str, dict]]:
    """Run the cells at once; -> the soak's phases (one per cell), the last carrying the
    union check's problems as violations."""
    import soak

    cluster = None
    if url is None:
        cluster, url = _server()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        names = [f"cell{k + 1}" for k in range(n_cells)]
        out: dict[str, dict] = {}
        errors: list[str] = []

        def one(k: int, name: str) -> None:
            try:
                out[name] = soak.soak(n_parts, fault_rate=fault_rate, seed=seed + k, policy=policy,
                                      folder=folder / name, max_s=max_s, store_target=url, cell_name=name)
            except BaseException as e:          # reported as the phase's failure
                errors.append(f"{name}: {type(e).__name__}: {e}")

        threads = [threading.Thread(target=one, args=(k, n), name=f"soak-{n}") for k, n in enumerate(names)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(max_s + 120)
        errors += [f"{t.name} still running" for t in threads if t.is_alive()]
        if errors or len(out) != n_cells:
            raise RuntimeError("; ".join(errors) or "a cell did not report")
        union = union_check(url, out)
        print(f"== {n_cells} cells on one PostgreSQL database: {union['rows']} rows {union['by_cell']}, report "
              f"over the database {union['report_parts']} parts; union problems: {union['problems'] or 'none'}")
        phases = [(f"cell {n} of {n_cells} on one PostgreSQL database", out[n]) for n in names]
        phases[-1][1]["violations"] = list(phases[-1][1]["violations"]) + union["problems"]
        phases[-1][1]["union"] = union
        return phases
    finally:
        if cluster is not None:
            cluster.stop()


class pg_database:
    """``with pg_database(url) as (url, outage):`` a database for a soak phase and its outage:
    ``url`` None -> a throwaway server (stopped at the end) whose ``outage()`` restarts it
    (pg_ctl restart -m fast: every session ends, connections refused for a moment); a given
    ``url`` -> that database, whose ``outage()`` ends every viper session on it
    (pg_terminate_backend, what a server restart or a network cut does to a client)."""

    def __init__(self, url: str | None):
        self.url, self.cluster = url, None

    def __enter__(self):
        if self.url is None:
            self.cluster, self.url = _server()
            return self.url, self.cluster.restart
        return self.url, self._end_sessions

    def _end_sessions(self) -> None:
        import psycopg

        with psycopg.connect(self.url, autocommit=True, connect_timeout=10) as c:
            c.execute("SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                      "WHERE application_name='viper' AND datname=current_database() AND pid<>pg_backend_pid()")

    def __exit__(self, *exc) -> None:
        if self.cluster is not None:
            self.cluster.stop()
