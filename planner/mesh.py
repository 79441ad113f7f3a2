"""Part meshes: load (STL/OBJ/PLY/OFF via trimesh), check, and answer occlusion queries.

Checks on load, each reported as a :class:`MeshWarning` naming the problem (and kept
in ``PartMesh.warnings``):

- not watertight (open boundary edges): ray casting still works on the triangles
  present, but a hole lets sight lines through where the real part would block them;
- inconsistent winding: repaired (trimesh.repair.fix_winding) so face normals agree;
- normals pointing inward (negative enclosed volume, "flipped"): inverted, so the
  front half-space test of planner/visibility.py sees outward normals.

Occlusion queries (:meth:`PartMesh.occluded`) are segment tests (does any triangle
cut the open segment from a point to a target, shortened by a tolerance) answered by
Embree (embreex, float32, OCCLUDED query with tfar) when installed, else by trimesh's
rtree-based triangle intersector (large meshes) or a float64 brute-force numpy
Moller-Trumbore (small meshes, faster than rtree there). :func:`check_entities_on_mesh` raises
:class:`MeshError` naming an entity whose endpoint is farther than a tolerance from
the surface.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import trimesh

if TYPE_CHECKING:
    from trimesh.ray.ray_triangle import RayMeshIntersector

try:  # optional accelerated ray engine
    from embreex import mesh_construction as _embree_mesh
    from embreex import rtcore_scene as _embree_scene
except Exception:  # pragma: no cover - depends on the install
    _embree_mesh = _embree_scene = None

SUFFIXES = (".stl", ".obj", ".ply", ".off")
MAX_COORD_MM = 1e6     # |vertex coordinate| beyond 1 km: a unit mistake (and trimesh's merge overflows)


class MeshError(ValueError):
    """A mesh cannot be used (unreadable, empty) or an entity is not on it."""


class MeshWarning(UserWarning):
    """A mesh problem that was worked around; the message names it."""


@dataclass
class PartMesh:
    """A checked triangle mesh of the part, in the part (world) frame, mm.

    ``mesh``: the trimesh.Trimesh (merged vertices, outward normals when closed).
    ``warnings``: the problems found on load. ``engine``: "embree", "rtree" or "numpy".
    ``tol_mm``: the distance tolerance of the occlusion and on-mesh tests
    (default 1e-5 of the bounding-box diagonal, at least 1e-3 mm).
    """

    mesh: trimesh.Trimesh
    source: str = ""
    warnings: list[str] = field(default_factory=list)
    engine: str = "rtree"
    tol_mm: float = 1e-3
    _scene: Any = field(default=None, repr=False)    # embreex.rtcore_scene.EmbreeScene (untyped)
    _rti: RayMeshIntersector | None = field(default=None, repr=False)

    @property
    def triangles(self) -> np.ndarray:
        """(T, 3, 3) triangle vertices."""
        tri: np.ndarray = self.mesh.triangles
        return tri

    @property
    def face_normals(self) -> np.ndarray:
        return self.mesh.face_normals

    @property
    def scale(self) -> float:
        return float(np.linalg.norm(self.mesh.extents))

    def occluded(self, origins: npt.ArrayLike, targets: npt.ArrayLike, tol_mm: float | None = None) -> np.ndarray:
        """Is the segment origin -> target cut by a triangle before the target?

        origins, targets (M, 3) -> (M,) bool. A hit within ``tol_mm`` (default
        ``self.tol_mm``) of the target, or of the origin, does not count, so a target
        lying on a face, or on an edge between faces, is not occluded by those faces.
        """
        o = np.asarray(origins, float).reshape(-1, 3)
        t = np.asarray(targets, float).reshape(-1, 3)
        tol = self.tol_mm if tol_mm is None else float(tol_mm)
        vec = t - o
        dist = np.linalg.norm(vec, axis=1)
        out = np.zeros(len(o), bool)
        live = dist > 2 * tol
        if not np.any(live):
            return out
        dirs = vec[live] / dist[live, None]
        tfar = dist[live] * (1 - 1e-7) - tol
        if self.engine == "embree":
            # float32: widen the tolerance by a few ulps of the coordinates involved
            ulp = 4e-7 * (np.abs(o[live]).max(axis=1) + np.abs(t[live]).max(axis=1) + dist[live])
            start = o[live] + dirs * tol          # tnear = tol: skip hits at the origin
            start32, dirs32 = start.astype(np.float32), dirs.astype(np.float32)
            dists32 = (tfar - tol - ulp).astype(np.float32)
            hit = np.asarray(self._scene.run(start32, dirs32, dists=dists32, query="OCCLUDED")) != -1
            if np.any(hit):
                hit[hit] = self._grazing_recheck(start32[hit], dirs32[hit], dists32[hit],
                                                 o[live][hit], dirs[hit], t[live][hit], tol, tfar[hit])
            out[live] = hit
            return out
        if self.engine == "numpy":
            out[live] = _segments_hit(self.triangles, o[live], dirs, tol, tfar)
            return out
        assert self._rti is not None, "engine 'rtree' builds its intersector in _build"
        locs, iray, _ = self._rti.intersects_location(o[live], dirs, multiple_hits=True)
        if len(iray):
            s = np.einsum("ij,ij->i", locs - o[live][iray], dirs[iray])
            hit = (s > tol) & (s < tfar[iray])
            idx = np.flatnonzero(live)
            out[idx[np.unique(iray[hit])]] = True
        return out

    def _grazing_recheck(self, start32: np.ndarray, dirs32: np.ndarray, dists32: np.ndarray, o: np.ndarray,
                         dirs: np.ndarray, targets: np.ndarray, tol: float, tfar: np.ndarray) -> np.ndarray:
        """Rays Embree (float32) found occluded: are they, in float64? -> (M,) bool.

        A triangle whose plane passes through the target cannot occlude it: the segment
        meets that plane once, at the target (the origin is off the plane, or the
        half-space test has refused the pose). At a grazing sight line float32 rounding
        moves that crossing by up to ulp / sin(elevation) along the ray -- 0.2 mm at
        0.2 mm over 800 mm -- past the tolerance, so Embree reports the faces an edge lies
        on as occluders. A ray whose first hit is such a triangle is re-cast in float64
        against every triangle whose plane does not pass through its target; any other
        first hit is a real occluder (float32 error near that hit is far below the
        clearance it leaves)."""
        first = np.asarray(self._scene.run(start32, dirs32, dists=dists32, query="INTERSECT"))
        tri = self.triangles
        n = self.face_normals
        own = first >= 0
        through = np.zeros(len(first), bool)
        idx = first[own]
        through[own] = np.abs(np.einsum("mj,mj->m", n[idx], targets[own] - tri[idx, 0])) < tol
        out = np.ones(len(first), bool)
        if np.any(through):
            out[through] = _segments_hit(tri, o[through], dirs[through], tol, tfar[through],
                                         skip_through=targets[through], skip_tol=tol, normals=n)
        return out


NUMPY_MAX_TRIANGLES = 5000


def _segments_hit(tri: np.ndarray, O: np.ndarray, D: np.ndarray, tnear: float, tfar: np.ndarray,
                  budget: int = 4_000_000, skip_through: np.ndarray | None = None, skip_tol: float = 0.0,
                  normals: np.ndarray | None = None) -> np.ndarray:
    """Brute-force Moller-Trumbore over every triangle, float64, chunked: does the ray
    O + s D (unit D) hit a triangle with tnear < s < tfar? (M,) bool. ``skip_through``
    (M, 3): per ray, triangles whose plane (``normals``) passes within ``skip_tol`` of
    that point do not count."""
    v0 = tri[:, 0]
    e1 = tri[:, 1] - v0
    e2 = tri[:, 2] - v0
    out = np.zeros(len(O), bool)
    step = max(1, budget // max(1, len(tri)))
    for a in range(0, len(O), step):
        o, d, tf = O[a:a + step], D[a:a + step], tfar[a:a + step]
        h = np.cross(d[:, None, :], e2[None])
        det = np.einsum("tj,mtj->mt", e1, h)
        ok = np.abs(det) > 1e-12
        inv = 1.0 / np.where(ok, det, 1.0)
        sv = o[:, None, :] - v0[None]
        u = inv * np.einsum("mtj,mtj->mt", sv, h)
        q = np.cross(sv, e1[None])
        v = inv * np.einsum("mj,mtj->mt", d, q)
        t = inv * np.einsum("tj,mtj->mt", e2, q)
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > tnear) & (t < tf[:, None])
        if skip_through is not None and normals is not None:
            plane = np.einsum("tj,mtj->mt", normals, skip_through[a:a + step, None, :] - v0[None])
            hit &= np.abs(plane) >= skip_tol
        out[a:a + step] = hit.any(axis=1)
    return out


def _build(mesh: trimesh.Trimesh, source: str, engine: str | None) -> PartMesh:
    if len(mesh.faces) == 0:
        raise MeshError(f"{source}: mesh has no triangles")
    problems = []
    if not mesh.is_winding_consistent:
        try:
            trimesh.repair.fix_winding(mesh)      # needs networkx
            problems.append(f"{source}: inconsistent face winding (repaired so neighbouring normals agree)")
        except Exception as exc:  # pragma: no cover - depends on the install
            problems.append(f"{source}: inconsistent face winding, NOT repaired ({exc}); the front/back "
                            f"half-space test may be wrong on the flipped faces")
    if not mesh.is_watertight:
        uses = np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique))
        n_open, n_many = int(np.sum(uses == 1)), int(np.sum(uses > 2))
        what = (f"{n_open} open boundary edges" if n_open or not n_many
                else f"non-manifold: {n_many} edges shared by more than two faces")
        problems.append(f"{source}: not watertight ({what}): sight lines pass "
                        f"through holes; front/back of faces is taken from the stored normals")
    elif mesh.volume < 0:
        mesh.invert()
        problems.append(f"{source}: normals point inward (flipped; enclosed volume < 0): inverted")
    for p in problems:
        warnings.warn(p, MeshWarning, stacklevel=3)
    want = engine or ("embree" if _embree_scene is not None
                      else "numpy" if len(mesh.faces) <= NUMPY_MAX_TRIANGLES else "rtree")
    if want == "embree" and _embree_scene is None:
        raise MeshError("ray engine 'embree' requested but embreex is not installed")
    if want not in ("embree", "rtree", "numpy"):
        raise MeshError(f"ray engine: expected 'embree', 'rtree' or 'numpy', got {want!r}")
    pm = PartMesh(mesh=mesh, source=source, warnings=problems, engine=want)
    pm.tol_mm = max(1e-3, 1e-5 * pm.scale)
    if want == "embree":
        pm._scene = _embree_scene.EmbreeScene()
        _embree_mesh.TriangleMesh(scene=pm._scene, vertices=mesh.vertices.astype(np.float32),
                                  indices=mesh.faces.astype(np.int32))
    elif want == "rtree":
        from trimesh.ray.ray_triangle import RayMeshIntersector
        pm._rti = RayMeshIntersector(mesh)
    return pm


def load_mesh(path: str | Path, engine: str | None = None) -> PartMesh:
    """Load a mesh file (.stl, .obj, .ply, .off), merge vertices, check it.

    engine: "embree", "rtree", "numpy" or None (embree when installed, else numpy brute force
    for meshes up to NUMPY_MAX_TRIANGLES triangles, else rtree). Raises MeshError for a
    missing, unreadable or empty file; warns (MeshWarning) about repairable problems.
    """
    p = Path(path)
    if p.suffix.lower() not in SUFFIXES:
        raise MeshError(f"{p}: unsupported mesh format {p.suffix!r} (use {', '.join(SUFFIXES)})")
    if not p.is_file():
        raise MeshError(f"{p}: file not found")
    if p.suffix.lower() == ".stl" and (why := stl_problem(p)):
        raise MeshError(f"{p}: not an STL file: {why}")
    try:
        raw = trimesh.load(str(p), force="mesh", process=False)
        if isinstance(raw, trimesh.Trimesh):
            check_vertices(raw.vertices, str(p))     # before trimesh's merge drops or overflows them
        mesh = trimesh.load(str(p), force="mesh", process=True)
    except MeshError:
        raise
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshError(f"{p}: cannot be read as a mesh: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"{p}: contains no triangles")
    return _build(mesh, str(p), engine)


def check_vertices(vertices: npt.ArrayLike, source: str) -> None:
    """Refuse vertices that are not finite or beyond MAX_COORD_MM (MeshError naming the first)."""
    v = np.asarray(vertices, float).reshape(-1, 3)
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    if len(bad):
        raise MeshError(f"{source}: {len(bad)} vertices are not finite (nan or inf), the first is "
                        f"vertex {int(bad[0])} {v[bad[0]].tolist()}")
    big = np.flatnonzero(np.abs(v).max(axis=1) > MAX_COORD_MM) if len(v) else bad
    if len(big):
        raise MeshError(f"{source}: vertex {int(big[0])} {v[big[0]].tolist()} is beyond {MAX_COORD_MM:g} mm "
                        f"from the origin ({len(big)} such vertices): meshes are in mm; check the file's units")


def stl_problem(path: Path) -> str:
    """'' when the file is a binary STL (84 + 50 n bytes for its n triangles) or begins as an
    ASCII STL ('solid'); else why it is neither."""
    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(84)
    if size >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little"):
        return ""
    if head.lstrip()[:5].lower() == b"solid":
        return ""
    n = int.from_bytes(head[80:84], "little") if size >= 84 else 0
    binary = (f"its header gives {n} triangles, which need {84 + 50 * n} bytes, and it has {size}"
              if size >= 84 else f"it has {size} bytes, fewer than a binary STL's 84-byte header")
    return f"neither a binary STL ({binary}) nor an ASCII STL (it does not begin with 'solid')"


def mesh_from_arrays(vertices: npt.ArrayLike, faces: npt.ArrayLike, source: str = "(inline mesh)",
                     engine: str | None = None) -> PartMesh:
    """A PartMesh from vertex (V, 3) and face (F, 3) arrays (e.g. a recipe's inline part)."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, int)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise MeshError(f"{source}: expected vertices (V, 3) and faces (F, 3)")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{source}: face index out of range 0..{len(v) - 1}")
    check_vertices(v, source)
    return _build(trimesh.Trimesh(v, f, process=True), source, engine)


_CACHE: dict[tuple[str, int, str | None], PartMesh] = {}


def mesh_from_recipe(recipe: Any, engine: str | None = None) -> PartMesh | None:
    """The recipe's part mesh (file or inline), or None when it has none. Files are cached."""
    if getattr(recipe, "mesh_path", None):
        try:
            mtime = Path(recipe.mesh_path).stat().st_mtime_ns
        except OSError:
            raise MeshError(f"{recipe.mesh_path}: file not found") from None
        key = (recipe.mesh_path, mtime, engine)
        if key not in _CACHE:
            _CACHE[key] = load_mesh(recipe.mesh_path, engine)
        return _CACHE[key]
    if getattr(recipe, "mesh_vertices", None) is not None:
        return mesh_from_arrays(recipe.mesh_vertices, recipe.mesh_faces, f"{recipe.source}: part", engine)
    return None


def surface_distance(pm: PartMesh, points: npt.ArrayLike) -> np.ndarray:
    """Unsigned distance (mm) from points (M, 3) to the surface. -> (M,)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    _, dist, _ = trimesh.proximity.closest_point(pm.mesh, pts)
    return np.asarray(dist)


def check_entities_on_mesh(pm: PartMesh, A: npt.ArrayLike, B: npt.ArrayLike, names: Sequence[str],
                           tol_mm: float | None = None) -> np.ndarray:
    """Raise MeshError naming the first entity with an endpoint off the surface.

    A, B (k, 3); names (k,); tol_mm default: max(0.01 mm, 1e-4 of the part size).
    Returns the (k, 2) endpoint distances.
    """
    tol = max(0.01, 1e-4 * pm.scale) if tol_mm is None else float(tol_mm)
    Aa = np.asarray(A, float).reshape(-1, 3)
    Ba = np.asarray(B, float).reshape(-1, 3)
    dist = surface_distance(pm, np.concatenate([Aa, Ba])).reshape(2, -1).T
    for i, name in enumerate(names):
        for j, which in enumerate(("endpoints[0]", "endpoints[1]")):
            if dist[i, j] > tol:
                P = (Aa, Ba)[j][i]
                raise MeshError(f"entity {name!r}: {which} {np.round(P, 4).tolist()} is {dist[i, j]:.4g} mm "
                                f"from the part surface (tolerance {tol:g} mm)")
    return dist


@dataclass(frozen=True)
class EdgeFaces:
    """The face planes bounding an entity (for the front half-space test).

    kind: ``"face"`` (lies on one plane: inside a face, or on an open boundary),
    ``"convex"`` / ``"concave"`` (on the edge between two planes), ``"span"`` (only the
    endpoints are on the surface: a distance across air; no half-space test), or
    ``"complex"`` (more than two planes; no half-space test). normals: (m, 3) outward.
    """

    kind: str
    normals: np.ndarray


def edge_faces(pm: PartMesh, a: npt.ArrayLike, b: npt.ArrayLike, n_probe: int = 5) -> EdgeFaces:
    """Classify the entity a->b against the mesh faces it lies on. Kept on the part: the
    planner asks for the same entities' faces at every candidate batch (the contrast) and
    for every visibility model (a pure function of the mesh, the endpoints and n_probe)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    cache: dict[tuple[int, bytes, bytes, int], EdgeFaces] = vars(pm).setdefault("_edge_faces", {})
    key = (id(pm.mesh), a.tobytes(), b.tobytes(), int(n_probe))
    if key not in cache:
        cache[key] = _edge_faces(pm, a, b, n_probe)
    return cache[key]


def _edge_faces(pm: PartMesh, a: np.ndarray, b: np.ndarray, n_probe: int) -> EdgeFaces:
    tol = max(0.01, 1e-4 * pm.scale)
    u = (b - a) / np.linalg.norm(b - a)
    probes = a + np.outer((np.arange(n_probe) + 0.5) / n_probe, b - a)
    if np.any(surface_distance(pm, probes) > tol):
        return EdgeFaces("span", np.zeros((0, 3)))
    tri = pm.triangles
    n = pm.face_normals
    in_plane = (np.abs(np.einsum("tj,tj->t", n, a - tri[:, 0])) < tol) & \
               (np.abs(np.einsum("tj,tj->t", n, b - tri[:, 0])) < tol)
    idx = np.flatnonzero(in_plane)
    # every in-plane triangle against every probe in one call (row by row the same as one
    # triangle at a time; a curved part has thousands of in-plane triangles)
    touching: list[int] = []
    if idx.size:
        P = np.tile(probes, (idx.size, 1))
        cp = trimesh.triangles.closest_point(np.repeat(tri[idx], n_probe, 0), P)
        near = np.linalg.norm(cp - P, axis=1).reshape(idx.size, n_probe) < tol
        touching = [int(t) for t in idx[np.any(near, axis=1)]]
    groups: list[tuple[np.ndarray, int]] = []
    for ti in touching:
        for g, (nn, _) in enumerate(groups):
            if nn @ n[ti] > 1 - 1e-6:
                break
        else:
            groups.append((n[ti], ti))
    if len(groups) == 1:
        return EdgeFaces("face", groups[0][0][None, :])
    if len(groups) != 2:
        return EdgeFaces("complex", np.array([g[0] for g in groups]).reshape(-1, 3))
    (n1, t1), (n2, t2) = groups
    c2 = tri[t2].mean(axis=0) - a
    into2 = c2 - (c2 @ u) * u                 # from the edge into face 2
    kind = "convex" if n1 @ into2 < 0 else "concave"
    return EdgeFaces(kind, np.stack([n1, n2]))


def check_recipe_mesh(recipe: Any, engine: str | None = None) -> tuple[list[tuple[str, str]], list[str]]:
    """Check a recipe's part mesh and entities; for ``viper check`` / the recipe loader.

    Returns ``(errors, warnings)``: errors as ``(field, reason)`` pairs naming the recipe
    field (``part.mesh``, ``entities[i] (name).endpoints[j]``), ready for
    ``ConfigError(recipe.source, field, reason)``; warnings as strings (mesh problems that
    were worked around). A recipe without a part gives ([], []).
    """
    errors: list[tuple[str, str]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        try:
            pm = mesh_from_recipe(recipe, engine)
        except MeshError as exc:
            return [("part.mesh", str(exc))], []
    if pm is None:
        return [], []
    tol = max(0.01, 1e-4 * pm.scale)
    A, B = recipe.endpoints
    dist = surface_distance(pm, np.concatenate([A, B])).reshape(2, -1).T
    for i, e in enumerate(recipe.entities):
        for j in range(2):
            if dist[i, j] > tol:
                P = (A, B)[j][i]
                errors.append((f"entities[{i}] ({e.name}).endpoints[{j}]",
                               f"{np.round(P, 4).tolist()} is {dist[i, j]:.4g} mm from the part surface "
                               f"(tolerance {tol:g} mm)"))
    return errors, list(pm.warnings)
