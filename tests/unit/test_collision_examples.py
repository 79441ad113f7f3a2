"""Issue 20's proof for the example recipes: their plans for the sim cell with a collision model
(config/plans/sim_motion/, made by `viper plan RECIPE --cell config/cells/sim_motion.yaml`) are
collision-free, every move with its reported minimum clearance above the cell's clearance.

Each plan's moves are re-walked here every 5 mm along the flange's line (the move into each
setting from the previous one, via its via-points; the first setting from home and from the
last setting), the joints followed by IK from the recorded home joints, and the distances taken
by trimesh's CollisionManager from the model's meshes: another code path than the planner's
(planner/collision/scene.py: fcl pair by pair, convex-hull bounds, certified steps)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from trimesh.collision import CollisionManager

from controller.plan_checks import cell_kinematics
from controller.plan_model import Plan
from controller.recipe import load_recipe
from drivers.cell_config import load_cell_config
from planner.collision.links import SELF_PAIRS, frames
from planner.collision.path import follow_ik, line_pose
from planner.collision.plan_motion import model_for_cell
from planner.mesh import mesh_from_recipe

ROOT = Path(__file__).resolve().parents[2]
CELL = ROOT / "config" / "cells" / "sim_motion.yaml"
PLANS = sorted((ROOT / "config" / "plans" / "sim_motion").glob("*.yaml"))
STEP_MM = 5.0


class Independent:
    """The model's meshes in trimesh CollisionManagers: the environment distance of a
    configuration (the table plane by the lowest vertex of each object but the shoulder) and
    its self contacts. Where an obstacle's bounding box's distance stays beyond the
    clearance its mesh is not asked (the box holds the mesh: a lower bound)."""

    def __init__(self, m):
        self.m = m
        self.arm, self.me, self.env = CollisionManager(), CollisionManager(), CollisionManager()
        self.parts = [(ln.name, ln.mesh, ln.frame) for ln in m.links] + [("camera", m.camera_mesh, 6)]
        for name, mesh, _ in self.parts:
            self.arm.add_object(name, mesh)
            self.me.add_object(name, mesh)
        self.mesh = CollisionManager()          # the obstacles' meshes; self.env: their bounding boxes
        for name, (mesh, T) in m.env.items():
            if name != "table":
                box = trimesh.creation.box(bounds=mesh.bounds)
                self.env.add_object(name, box, transform=T)
                self.mesh.add_object(name, mesh, transform=T)
        self.pairs = {frozenset(p) for p in SELF_PAIRS}

    def distance(self, q) -> tuple[float, bool]:
        """The smallest environment distance (mm; to an obstacle's bounding box where that is
        already beyond the clearance, a lower bound, else to its mesh) and any self contact."""
        F = frames(q, self.m.arm)
        for name, _, k in self.parts:
            self.arm.set_transform(name, F[k])
            self.me.set_transform(name, F[k])
        d = float(self.arm.min_distance_other(self.env))
        if d < self.m.clearance_mm + 1.0:
            d = float(self.arm.min_distance_other(self.mesh))
        z0 = self.m.spec.table_z_mm
        for name, mesh, k in self.parts:
            if name != "shoulder" and z0 is not None:
                d = min(d, float((mesh.vertices @ F[k, :3, :3].T + F[k, :3, 3])[:, 2].min()) - z0)
        _, hits = self.me.in_collision_internal(return_names=True)
        return d, any(frozenset(h) in self.pairs for h in hits)


def _walk(ind, T, q, poses):
    """Follow the linear moves T -> poses[0] -> ... at STEP_MM -> (smallest distance, any self
    contact, end joints)."""
    worst, touched = np.inf, False
    for P in poses:
        n = max(2, int(np.ceil(np.linalg.norm(P[:3, 3] - T[:3, 3]) / STEP_MM)) + 1)
        for f in np.linspace(0.0, 1.0, n)[1:]:
            q2 = follow_ik(ind.m, line_pose(T, P, f), q)
            assert q2 is not None and np.max(np.abs(q2 - q)) < 0.5, "the recorded chain does not follow"
            q = q2
            d, hit = ind.distance(q)
            worst, touched = min(worst, d), touched or hit
        T = P
    return worst, touched, q


@pytest.fixture(scope="module")
def cell():
    cfg = load_cell_config(str(CELL))
    return cfg, cell_kinematics(cfg)


def test_the_example_recipes_have_plans_for_the_motion_cell():
    """Every example recipe, the pocket block included (its rim_back, which covered_sets drops
    beside rim_front for the joint depth of field, gets a setting of its own: coverage.py
    focus_rescue; docs/motion.md)."""
    recipes = {p.stem for p in (ROOT / "config" / "recipes").glob("*.yaml")}
    assert {p.stem for p in PLANS} == recipes


@pytest.mark.parametrize("path", PLANS, ids=[p.stem for p in PLANS])
def test_the_example_plan_is_collision_free_with_its_minimum_clearance_per_move(cell, path):
    cfg, ck = cell
    plan = Plan.load(str(path))
    recipe = load_recipe(str(ROOT / "config" / "recipes" / f"{path.stem}.yaml"))
    m = model_for_cell(ck, mesh_from_recipe(recipe).mesh)
    motion = plan.model["motion"]
    assert motion["model_digest"] == m.digest                 # checked against this cell's model
    clearance = cfg.raw["collision"]["clearance_mm"]
    moves = {mv["to"]: mv for mv in motion["moves"]}
    assert sorted(moves) == [s.index for s in plan.settings]
    ind = Independent(m)
    home_T, q = ck.home_base_T_tcp, np.asarray(motion["home_joints_rad"], float)
    T = home_T
    for s in plan.settings:
        mv = moves[s.index]
        assert mv["min_clearance_mm"] > clearance
        d, hit, q = _walk(ind, T, q, [*s.via_base_T_tcp, s.base_T_tcp])
        assert not hit and d >= clearance - 1.0, (s.index, d)     # the certificate: c, less 1 mm at worst
        np.testing.assert_allclose(q, plan.model["settings"][s.index]["joints_rad"], atol=1e-6)
        T = s.base_T_tcp
    if len(plan.settings) > 1:                                 # every later part: last setting -> first
        s0 = plan.settings[0]
        d, hit, q0 = _walk(ind, T, q, [*s0.via_base_T_tcp, s0.base_T_tcp])
        assert not hit and d >= clearance - 1.0
        # ... arriving in the joints the first part's pass was checked from (not a wrist wound a
        # turn, which ran joint 6 into its limit on the next move of the pocket block's old plan)
        np.testing.assert_allclose(q0, plan.model["settings"][0]["joints_rad"], atol=1e-6)


def _remeasure(ck, path):
    from planner.collision.remeasure import remeasure_moves
    plan = Plan.load(str(path))
    recipe = load_recipe(str(ROOT / "config" / "recipes" / f"{path.stem}.yaml"))
    m = model_for_cell(ck, mesh_from_recipe(recipe).mesh)
    joints = [np.asarray(plan.model["settings"][s.index]["joints_rad"], float) for s in plan.settings]
    n = len(plan.settings)
    pairs = None if n < 5 else [(n - 1, s) for s in range(n)] + [(i, (i + 1) % n) for i in range(n - 1)]
    moves = remeasure_moves(m, [s.base_T_tcp for s in plan.settings], joints,
                            [list(s.via_base_T_tcp) for s in plan.settings], pairs=pairs)
    return plan, m, joints, moves


def test_the_re_measure_moves_of_the_example_plans(cell):
    """The sequencer's re-measure moves (planner/collision/remeasure.py: to any setting from any
    other, away 20 mm and back) are not the tour's: the stepped block's and shiny part's are all
    clear; the pocket block's are not (docs/motion.md), and one refused move, from its last
    setting to setting 1 (the first re-measure of an entity there after the pass; cable /
    forearm), is confirmed by the independent walk: a self contact or the clearance broken."""
    cfg, ck = cell
    clearance = cfg.raw["collision"]["clearance_mm"]
    for stem in ("stepped_block", "shiny_part"):
        _, _, _, moves = _remeasure(ck, ROOT / "config" / "plans" / "sim_motion" / f"{stem}.yaml")
        assert moves and all(mv.ok for mv in moves), [(mv.src, mv.to, mv.reason) for mv in moves if not mv.ok]
    plan, m, joints, moves = _remeasure(ck, ROOT / "config" / "plans" / "sim_motion" / "pocket_block.yaml")
    n = len(plan.settings)
    assert len(moves) == 2 * n - 1          # from the last setting (after the pass), and the tour's
    bad = {(mv.src, mv.to): mv for mv in moves if not mv.ok}
    assert (n - 1, 1) in bad and bad[(n - 1, 1)].reason.startswith("contact:")
    for i in range(n):                 # the tour's own moves stay clear, arriving as the plan records
        assert (i, (i + 1) % n) not in bad
    ind = Independent(m)
    T, q, P = plan.settings[n - 1].base_T_tcp, joints[n - 1], plan.settings[1].base_T_tcp
    worst, touched = np.inf, False
    for f in np.linspace(0.0, 1.0, int(np.linalg.norm(P[:3, 3] - T[:3, 3]) / STEP_MM) + 2)[1:]:
        q2 = follow_ik(m, line_pose(T, P, f), q)
        if q2 is None or np.max(np.abs(q2 - q)) > 0.5:
            break
        q = q2
        d, hit = ind.distance(q)
        worst, touched = min(worst, d), touched or hit
    assert touched or worst < clearance
