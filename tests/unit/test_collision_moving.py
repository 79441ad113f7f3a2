"""Moving obstacles in the collision model as the volumes they sweep (planner/collision/moving.py,
docs/motion.md "Moving obstacles"): a hand-built cell whose obstacle's path crosses a setting or
a move refuses it naming the pair; the swept volume against an independent computation (a box
in pure translation is the static box of its path's extent; a rotating one holds the obstacle
at every sampled time); the cell config's ``obstacles:`` reach the model (and its digest) the
way `viper plan` and `viper run` build it."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial import ConvexHull

from common.errors import ConfigError
from planner.collision import CollisionSpec, FixtureBox, build_model, spec_from_config
from planner.collision.moving import swept_meshes
from planner.collision.motion import MotionRefused, check_setting, home_branch
from planner.collision.path import check_movel
from planner.geometry import matrix_from_pose6
from planner.kinematics import Arm
from planner.obstacles import parse_obstacles

ROOT = Path(__file__).resolve().parents[2]
TCP_T_CAM = matrix_from_pose6([0, 0, 60, 0, 0, 0])
BODY = (60.0, 60.0, 110.0)
A = matrix_from_pose6([600, -150, 200, 0, np.pi, 0])
B = matrix_from_pose6([150, -600, 200, 0, np.pi, 0])


def bar(start, end, size=(60.0, 60.0, 60.0), rot_end=(0.0, 0.0, 0.0), name="bar"):
    return dict(name=name, box=list(size), trajectory=[{"t": 0.0, "pose": [*start, 0.0, 0.0, 0.0]},
                                                        {"t": 10.0, "pose": [*end, *rot_end]}])


def model(*obstacles, boxes=()):
    spec = CollisionSpec(clearance_mm=5.0, fixtures=tuple(boxes),
                         obstacles=tuple(parse_obstacles(list(obstacles), file="cell.yaml")))
    return build_model(spec, Arm(), TCP_T_CAM, BODY, np.eye(4), None)


def test_a_box_in_pure_translation_is_the_static_box_of_its_path():
    """Independent: the swept box moving 300 mm along x equals a fixture box 360 mm long at the
    path's middle, configuration by configuration (the nearest pair's distance and name)."""
    moving = model(bar([250, -400, 300], [550, -400, 300]))
    static = model(boxes=[FixtureBox("bar", (360.0, 60.0, 60.0), matrix_from_pose6([400, -400, 300, 0, 0, 0]))])
    assert moving.digest != static.digest and len(moving.moving) == 1
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (25, 6)):
        a, b = moving.clearance(q), static.clearance(q)
        assert a.distance_mm == pytest.approx(b.distance_mm, abs=1e-6) and a.pair == b.pair


def test_a_rotating_obstacle_lies_inside_its_swept_pieces_at_every_time():
    """A 400 mm bar turning 90 degrees while it moves: at 200 sampled times each vertex is inside
    some piece (their convex hulls); in the model, asking the hull of all pieces first gives the
    distances of every piece asked alone."""
    ob = parse_obstacles([bar([0, 500, 400], [200, 500, 400], size=(400.0, 40.0, 40.0), rot_end=(0, 0, np.pi / 2))])[0]
    T = matrix_from_pose6([10, 20, 30, 0, 0, 0.3])                   # a fixture pose: the base frame
    pieces = swept_meshes(ob, T)
    assert len(pieces) >= 18                                         # 5 degree steps
    eqs = [ConvexHull(m.vertices).equations for m in pieces]        # n . x + b <= 0 inside
    for t in np.linspace(0.0, 10.0, 200):
        V = ob.vertices_at([t])[0] @ T[:3, :3].T + T[:3, 3]
        inside = np.zeros(len(V), bool)
        for e in eqs:
            inside |= np.all(V @ e[:, :3].T + e[:, 3] <= 1e-6, axis=1)
        assert inside.all(), t
    # the model asks the hull of all pieces first: the same distances as every piece asked alone
    m = model(bar([0, 500, 400], [200, 500, 400], size=(400.0, 40.0, 40.0), rot_end=(0, 0, np.pi / 2)))
    alone = dataclasses.replace(m, moving=[(f"bar{j}", p) for j, (_, p) in enumerate(m.moving)])
    assert len(m.scene.groups) == 1 and not alone.scene.groups
    for q in np.random.default_rng(5).uniform(-np.pi, np.pi, (25, 6)):
        a, b = m.sample(q), alone.sample(q)
        assert np.allclose(a.env, b.env, atol=1e-9) and [t.rstrip("0123456789") for t in b.env_to] == a.env_to


def test_a_setting_inside_the_volume_an_obstacle_sweeps_is_refused_naming_it():
    """The camera at A: clear of the bar where it starts and where it ends, but the bar's path
    crosses A's camera: refused naming the bar; a path that stops short leaves A free."""
    x, y = A[0, 3], A[1, 3]
    cam_z = A[2, 3] - 30.0                         # the camera body, between the flange and the camera 60 mm below
    through = model(bar([x, y + 600, cam_z], [x, y - 600, cam_z]))
    with pytest.raises(MotionRefused) as e:
        check_setting(through, 0, A)
    assert "/ bar" in str(e.value) and e.value.setting == 0
    short = model(bar([x, y + 600, cam_z], [x, y + 300, cam_z]))
    assert check_setting(short, 0, A).free >= 1


def test_a_move_through_the_volume_an_obstacle_sweeps_is_refused_naming_the_pair():
    """A and B are clear, the obstacle's path (a column falling at the straight line's middle)
    is not: the direct move A -> B is refused with the pair naming the bar; without the obstacle
    it passes."""
    mid = (A[:3, 3] + B[:3, 3]) / 2
    m = model(bar([mid[0], mid[1], 1400.0], [mid[0], mid[1], mid[2] - 60.0], size=(40.0, 40.0, 40.0)))
    qa = home_branch(m, A)
    assert check_setting(m, 0, A).free and check_setting(m, 1, B).free
    r = check_movel(m, A, B, qa)
    assert not r.ok and r.pair[1] == "bar", (r.reason, r.pair)
    assert check_movel(model(), A, B, home_branch(model(), A)).ok


def test_the_cell_configs_obstacles_reach_the_model_as_viper_plan_builds_it(tmp_path):
    """sim_motion.yaml with an obstacle: controller/plan_checks.py cell_kinematics -> the model has
    its pieces and another digest; without obstacles the digest is the committed plans' (their
    bytes unchanged); a bad obstacle is a ConfigError naming its field."""
    from controller.plan_checks import cell_kinematics
    from drivers.cell_config import load_cell_config
    from planner.collision.plan_motion import model_for_cell

    raw = yaml.safe_load((ROOT / "config" / "cells" / "sim_motion.yaml").read_text())
    plain = model_for_cell(cell_kinematics(load_cell_config(str(ROOT / "config" / "cells" / "sim_motion.yaml"))),
                           None)
    raw["obstacles"] = [bar([0, 400, 300], [400, 400, 300])]
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump(raw))
    m = model_for_cell(cell_kinematics(load_cell_config(str(tmp_path / "cell.yaml"))), None)
    assert len(m.moving) == 1 and m.moving[0][0] == "bar" and m.digest != plain.digest
    from controller.recipe import load_recipe
    from controller.run_setup import cell_collision_model

    committed = yaml.safe_load((ROOT / "config" / "plans" / "sim_motion" / "stepped_block.yaml").read_text())
    stepped = cell_collision_model(load_cell_config(str(ROOT / "config" / "cells" / "sim_motion.yaml")),
                                   load_recipe(str(ROOT / "config" / "recipes" / "stepped_block.yaml")))
    assert stepped.digest == committed["model"]["motion"]["model_digest"] and not stepped.moving
    with pytest.raises(ConfigError) as e:
        spec_from_config(raw["collision"], "cell.yaml", [dict(raw["obstacles"][0], trajectory=[
            {"t": 1.0, "pose": [0, 0, 0, 0, 0, 0]}, {"t": 0.5, "pose": [0, 0, 0, 0, 0, 0]}])])
    assert e.value.field == "obstacles[0] (bar).trajectory[1].t" and e.value.file == "cell.yaml"
