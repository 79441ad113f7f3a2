"""The four setups of seed 003 Table 1 for one part.

existing      the setup in use (from the recipe);
near-optimal  laser at the centre of the minimal enclosing circle of the
              Gaussian map (sec. 4.2), twist from Algorithm 4 (sec. 4.3);
free-optimal  sec. 4.4 descent with perturbation from the near-optimal one;
constrained   sec. 4.4 grid around the free optimum under the optical limits.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .enclosing_circle import Cap, minimal_enclosing_cap
from .gaussian_map import GaussianMap, GaussianMapError
from .intensity import OpticalModel, setup_figures
from .refine import GridResult, GridSpec, RefineResult, constrained_grid_search, refine_free_optimal
from .rig import Setup
from .spherical_hull import (SphericalHull, hemisphere_center, same_cycle, spherical_convex_hull,
                             spherical_convex_hull_gnomonic)
from .twist import TwistResult, min_max_twist

SETUP_NAMES = ("existing", "near-optimal", "free-optimal", "constrained-optimal")


@dataclass(frozen=True)
class SetupStudy:
    """Everything computed for one part: the map, its hull (and the independent
    cross-check), the enclosing circle, the four setups (None for a
    constrained optimum that the grid could not find) and their figures."""

    gmap: GaussianMap
    hull: SphericalHull
    hull_check: SphericalHull
    hull_agrees: bool
    cap: Cap
    near_twist: TwistResult
    refine: RefineResult
    grid: GridResult
    setups: dict[str, Setup | None]
    figures: dict[str, dict[str, Any] | None]

    @property
    def hull_points(self) -> np.ndarray:
        pts: np.ndarray = self.gmap.points[self.hull.vertices]
        return pts


def _antipodal_faces(gmap: GaussianMap, tol: float = 1e-6) -> tuple[int, int] | None:
    """Face ids of one pair of (nearly) antipodal normals, or None."""
    from scipy.spatial import cKDTree

    P = gmap.points
    dist, j = cKDTree(P).query(-P, k=1)
    i = int(np.argmin(dist))
    if dist[i] > tol:
        return None
    fi = gmap.face_ids[np.nonzero(gmap.point_of_face == i)[0][0]]
    fj = gmap.face_ids[np.nonzero(gmap.point_of_face == int(j[i]))[0][0]]
    return int(fi), int(fj)


def hull_of_map(gmap: GaussianMap) -> tuple[SphericalHull, SphericalHull, bool]:
    """Hull by Algorithm 2 and by the gnomonic method; raise GaussianMapError
    (naming the faces when two normals are antipodal) if not hemispherical."""
    check = spherical_convex_hull_gnomonic(gmap.points)
    # Algorithm 1 costs O(n^2) on a set that is not hemispherical; when the LP
    # already proves that by a clear margin, skip it (large meshes, "select: all")
    clearly_not = not check.hemispherical and hemisphere_center(gmap.points)[1] < -1e-6
    hull = check if clearly_not else spherical_convex_hull(gmap.points)
    if not hull.hemispherical:
        pair = _antipodal_faces(gmap)
        if pair is not None:
            raise GaussianMapError(f"faces {pair[0]} and {pair[1]} have antipodal normals: no sensor "
                                   "direction sees both; split the selection into two setups")
        raise GaussianMapError("the inspected normals do not lie in an open hemisphere: no single "
                               "setup sees every face; split the selection (seed 003 inspects each "
                               "side of a blade in its own setup)")
    agrees = check.hemispherical and same_cycle(hull.vertices, check.vertices)
    return hull, check, agrees


def figures_of(gmap: GaussianMap, geometry: np.ndarray, setup: Setup, model: OpticalModel) -> dict[str, Any]:
    """Figures (intensity.Figures.row) of one setup."""
    f = setup_figures(gmap.normals, gmap.kd, gmap.areas, geometry, setup.laser[None], setup.cameras[None],
                      np.array([setup.standoff]), setup.baselines[None], model)
    return f.row(0)


def four_setups(gmap: GaussianMap, geometry: np.ndarray, existing: Setup, model: OpticalModel,
                grid: GridSpec = GridSpec(), rng: np.random.Generator | int = 0,
                perturbations: int = 8, perturbation_deg: float = 10.0) -> SetupStudy:
    """Compute the four setups of seed 003 Table 1.

    gmap : the Gaussian map of the inspected faces; geometry : (v, 3) their
    vertices about the part reference point (mm); existing : the setup in use
    (its standoff, baselines and offsets define the sensor); model : optical
    constants and limits; grid : the constrained search grid; rng : Generator
    or seed (enclosing circle order, perturbations).
    """
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    hull, check, agrees = hull_of_map(gmap)
    hp = gmap.points[hull.vertices]
    cap = minimal_enclosing_cap(hp, gen)
    start = existing.with_laser(cap.center)
    tw = min_max_twist(hp, start.laser, start.deltas, start.offsets, prefer=existing.angles()[2])
    near = start.with_twist(tw.twist)
    ref = refine_free_optimal(hp, near, gen, perturbations=perturbations, perturbation_deg=perturbation_deg)
    gres = constrained_grid_search((gmap.normals, gmap.kd, gmap.areas), geometry, ref.setup, model, grid)
    setups = {"existing": existing, "near-optimal": near, "free-optimal": ref.setup,
              "constrained-optimal": gres.setup}
    figs = {k: (figures_of(gmap, geometry, s, model) if s is not None else None) for k, s in setups.items()}
    return SetupStudy(gmap, hull, check, agrees, cap, tw, ref, gres, setups, figs)


def table(study: SetupStudy) -> list[dict[str, Any]]:
    """Rows of seed 003 Table 1 (plus standoff, baseline, coverage, feasible),
    one dict per setup name with angles in degrees."""
    rows: list[dict[str, Any]] = []
    for name in SETUP_NAMES:
        s, f = study.setups[name], study.figures[name]
        if s is None or f is None:
            rows.append({"setup": name, "available": False, "message": study.grid.message})
            continue
        el, az, tw = (float(np.degrees(x)) for x in s.angles())
        row = {"setup": name, "available": True, "elevation_deg": el, "azimuth_deg": az,
               "twist_deg": float((tw + 180.0) % 360.0 - 180.0),
               "dynamic_range": float(f["dynamic_range"]), "sensitivity": float(f["sensitivity"])}
        for k, a in enumerate(np.degrees(f["camera_angle"])):
            row[f"camera_{k + 1}_angle_deg"] = float(a)
        row.update({"laser_angle_deg": float(np.degrees(f["laser_angle"])),
                    "delta_dof_mm": float(f["delta_dof"]),
                    "magnification_error_pct": float(f["magnification_error_pct"]),
                    "coverage_pct": 100.0 * float(f["coverage"]),
                    "standoff_mm": s.standoff, "baselines_mm": [float(b) for b in s.baselines],
                    "feasible": bool(f["feasible"])})
        rows.append(row)
    return rows
