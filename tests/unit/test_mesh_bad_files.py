"""planner/mesh.py refuses mesh files a user can hand it by mistake, naming the file and the
reason: vertices that are not finite (trimesh's merge would drop their faces silently),
coordinates beyond MAX_COORD_MM (a unit mistake; trimesh's merge overflows there), and files
that are neither a binary nor an ASCII STL (trimesh's text sniffing names a missing module)."""
from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
import trimesh

from planner.mesh import MAX_COORD_MM, MeshError, load_mesh, mesh_from_arrays


def _box_file(tmp_path, name, scale=1.0, nan_vertex=None):
    b = trimesh.creation.box((10.0, 20.0, 30.0))
    v = b.vertices.copy() * scale
    if nan_vertex is not None:
        v[nan_vertex] = np.nan
    path = tmp_path / name
    trimesh.Trimesh(v, b.faces, process=False).export(str(path))
    return path


@pytest.mark.parametrize("name", ["nan.stl", "nan.ply", "nan.obj"])
def test_nan_vertex_refused(tmp_path, name):
    path = _box_file(tmp_path, name, nan_vertex=0)
    with pytest.raises(MeshError, match=r"not finite \(nan or inf\)") as e:
        load_mesh(path)
    assert str(path) in str(e.value)


def test_inline_inf_vertex_refused():
    b = trimesh.creation.box((1.0, 1.0, 1.0))
    v = b.vertices.copy()
    v[3, 1] = np.inf
    with pytest.raises(MeshError, match=r"\(inline mesh\): 1 vertices are not finite.*vertex 3"):
        mesh_from_arrays(v, b.faces)


def test_coordinates_beyond_limit_refused_without_numpy_warning(tmp_path):
    path = _box_file(tmp_path, "huge.stl", scale=1e9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # trimesh's "invalid value encountered in cast" must not come
        with pytest.raises(MeshError, match=r"beyond 1e\+06 mm.*units"):
            load_mesh(path)


def test_coordinates_within_limit_load(tmp_path):
    # the largest box whose half-extent stays under the limit loads, closed and unwarned
    scale = 0.9 * MAX_COORD_MM / 15.0
    path = _box_file(tmp_path, "big.stl", scale=scale)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pm = load_mesh(path)
    assert len(pm.mesh.faces) == 12 and pm.mesh.is_watertight


@pytest.mark.parametrize("content,why", [
    (b"", "0 bytes"),
    (b"abc", "3 bytes"),
    (None, "header gives"),
])
def test_not_an_stl(tmp_path, content, why):
    path = tmp_path / "part.stl"
    path.write_bytes(os.urandom(1000) if content is None else content)
    if content is None:     # a random header could, by chance, count the right triangles: make sure not
        raw = bytearray(path.read_bytes())
        raw[80:84] = (7).to_bytes(4, "little")
        path.write_bytes(bytes(raw))
    with pytest.raises(MeshError, match="not an STL file: neither a binary STL") as e:
        load_mesh(path)
    assert why in str(e.value) and "module" not in str(e.value)


def test_ascii_and_binary_stl_still_load(tmp_path):
    b = trimesh.creation.box((10.0, 20.0, 30.0))
    for name, kind in (("ascii.stl", "ascii"), ("bin.stl", "binary")):
        path = tmp_path / name
        path.write_bytes(trimesh.exchange.stl.export_stl_ascii(b).encode() if kind == "ascii"
                         else trimesh.exchange.stl.export_stl(b))
        assert len(load_mesh(path).mesh.faces) == 12


def test_a_recipe_without_a_part_mesh_is_warned_of_at_check(tmp_path, capsys):
    """No part mesh: no occlusion model, no endpoint-on-surface check (a plan can look through the
    part): `viper check` (and plan, run: the same warn_mesh) says so; a recipe with a mesh does not."""
    import yaml

    from controller.cli.main import main

    root = os.path.join(os.path.dirname(__file__), "..", "..", "config", "recipes")
    doc = yaml.safe_load(open(os.path.join(root, "stepped_block.yaml")))
    doc.pop("part")
    bare = os.path.join(root, f"_test_no_mesh_{os.getpid()}.yaml")   # in config/: the recipe's root
    try:
        with open(bare, "w") as f:
            yaml.safe_dump(doc, f)
        assert main(["check", bare]) == 0
        err = capsys.readouterr().err
        assert "part.mesh: none given: the planner has no occlusion model" in err, err
    finally:
        os.unlink(bare)
    assert main(["check", os.path.join(root, "stepped_block.yaml")]) == 0
    assert "part.mesh" not in capsys.readouterr().err
