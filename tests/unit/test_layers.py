"""The layering the README draws, checked on every import of every source file (module level
and inside functions, absolute and relative), plus a cycle check.

    controller -> planner, drivers, common
    sim        -> drivers' contract (protocols, errors, cell_config, factory registration), common
    planner    -> common            (and numpy/scipy/... : pure numerics)
    drivers    -> common
    common     -> nothing of viper
"""
from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("common", "planner", "drivers", "sim", "controller")
MAY_IMPORT = {
    "common": set(),
    "planner": {"common"},
    "drivers": {"common"},
    "sim": {"common", "drivers"},
    "controller": {"common", "planner", "drivers"},
}
# drivers modules that make up the contract the simulated backends build on
SIM_MAY_USE_DRIVERS = {"drivers.protocols", "drivers.errors", "drivers.cell_config", "drivers.factory"}
# Known imports past that contract, each with its reason; the list may only shrink.
SIM_DRIVER_DEBT = {
    ("sim.sim_lens", "drivers.ef232_lens"): "SimLens is the real EF-232 driver over an in-memory transport",
    ("sim.sim_camera", "drivers.opencv_camera"): "the camera's frame checks (FrameChecks, check_frame)",
    ("sim.modbus_plc_server", "drivers.modbus_plc"): "check_signal_value of the register map",
    ("sim.sim_plc", "drivers.modbus_plc"): "check_signal_value of the register map",
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path):
    """(imported module, line, at module level?) for every import in the file."""
    mod = _module_name(path)
    is_pkg = path.name == "__init__.py"
    tree = ast.parse(path.read_text(), str(path))
    top = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno, id(node) in top
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            yield target, node.lineno, id(node) in top
            for a in node.names:   # `from pkg import mod`: the name may be a module itself
                yield "=" + target + "." + a.name, node.lineno, id(node) in top


def _sources():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob("*.py"))


def _resolve(name: str, known: set[str]) -> str | None:
    """The viper module an import names (longest known prefix), or None for third-party.
    A name marked '=' (an imported name that may be a module) counts only as itself."""
    if name.startswith("="):
        return name[1:] if name[1:] in known else None
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        cand = ".".join(parts[:k])
        if cand in known:
            return cand
    return None


def _graph():
    known = {_module_name(p) for p in _sources()}
    edges = []
    for p in _sources():
        src = _module_name(p)
        for name, line, at_top in _imports(p):
            tgt = _resolve(name, known)
            if tgt is not None and tgt != src:
                edges.append((src, tgt, f"{p.relative_to(ROOT)}:{line}", at_top))
    return known, edges


def test_every_import_respects_the_layers():
    _, edges = _graph()
    bad = []
    for src, tgt, where, _ in edges:
        a, b = src.split(".")[0], tgt.split(".")[0]
        if a == b:
            continue
        if b not in MAY_IMPORT[a]:
            bad.append(f"{where}: {src} imports {tgt} ({a} may import {sorted(MAY_IMPORT[a]) or 'nothing'})")
        elif a == "sim" and b == "drivers" and tgt not in SIM_MAY_USE_DRIVERS and (src, tgt) not in SIM_DRIVER_DEBT:
            bad.append(f"{where}: {src} imports {tgt}, past the drivers' contract {sorted(SIM_MAY_USE_DRIVERS)}")
    assert not bad, "\n".join(bad)


def test_known_debt_is_still_real():
    """An entry of SIM_DRIVER_DEBT that no longer occurs must be struck from the list."""
    _, edges = _graph()
    seen = {(s, t) for s, t, _, _ in edges}
    stale = [k for k in SIM_DRIVER_DEBT if k not in seen]
    assert not stale, stale


def test_no_import_cycles_between_modules():
    """No cycle among viper's modules, counting every import (function-level ones too: a
    function-level import that closes a circle only hides it)."""
    _, edges = _graph()
    g = nx.DiGraph()
    g.add_edges_from((s, t) for s, t, _, _ in edges)
    cycles = [c for c in nx.simple_cycles(g, length_bound=6)]
    assert not cycles, "\n".join(" -> ".join(c + [c[0]]) for c in cycles[:20])


def test_the_check_sees_function_level_and_relative_imports(tmp_path):
    """The parser itself: a function-level import and a relative import are both found."""
    src = ROOT / "drivers" / "factory.py"
    names = {n for n, _, _ in _imports(src)}
    assert "drivers.cell_config" in names            # `from .cell_config import ...`
    main = {n for n, _, _ in _imports(ROOT / "controller" / "cli" / "main.py")}
    assert "=controller.cli.view" in main            # `from controller.cli import view as view_cmd`
    assert any(not top for _, _, top in _imports(src))  # the backends' imports inside functions
