"""Moving obstacles (seed 002 sec. 3): format and its errors, swept volume, occluder test,
temporal interval search, the moving-bar case."""
from __future__ import annotations

import os

import numpy as np
import pytest

from controller.recipe import load_recipe
from drivers.errors import ConfigError
from planner.mesh import mesh_from_recipe
from planner.obstacles import (check_min_interval, parse_obstacles, segment_meets_polytope, swept_volume,
                               temporal_interval_search)
from planner.schedule import plan_schedule
from planner.visibility import VisibilityModel

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
POCKET = os.path.join(ROOT, "config", "recipes", "pocket_block.yaml")

BAR = {"name": "bar", "box": [80, 1400, 60],
       "trajectory": [{"t": 0.0, "pose": [-160, 150, 290, 0, 0, 0]}, {"t": 10.0, "pose": [560, 150, 290, 0, 0, 0]}]}


def _arm():
    return {"name": "arm", "box": [400, 60, 40],
            "trajectory": [{"t": 0, "pose": [200, 0, 400, 0, 0, 0]}, {"t": 2, "pose": [250, 50, 450, 0, 0, 1.2]},
                           {"t": 3, "pose": [300, 0, 420, 0.4, 0, 2.5]}]}


def test_parse_valid_and_pose_interpolation():
    obs = parse_obstacles([BAR, _arm()], file="cell.yaml")
    assert [o.name for o in obs] == ["bar", "arm"]
    R, p = obs[0].pose_at([0.0, 5.0, 10.0, 12.0])
    assert np.allclose(p[:, 0], [-160, 200, 560, 560])       # linear, held after the last knot
    assert np.allclose(R, np.eye(3))


@pytest.mark.parametrize("mutate, field, reason", [
    (lambda o: o["trajectory"].__setitem__(1, {"t": -1.0, "pose": [0] * 6}), "obstacles[0] (bar).trajectory[1].t",
     "increase strictly"),
    (lambda o: o["trajectory"].__setitem__(1, {"t": 0.0, "pose": [0] * 6}), "obstacles[0] (bar).trajectory[1].t",
     "increase strictly"),
    (lambda o: o.__setitem__("mesh", "bar.stl"), "obstacles[0] (bar)", "exactly one of"),
    (lambda o: o.__setitem__("box", [10, 0, 10]), "obstacles[0] (bar).box[1]", "must be > 0, got 0"),
    (lambda o: o.__setitem__("speed", 3), "obstacles[0] (bar).speed", "unknown key"),
    (lambda o: o["trajectory"].__setitem__(0, {"t": 0.0, "pose": [0] * 5}), "obstacles[0] (bar).trajectory[0].pose",
     "6 numbers"),
    (lambda o: o.__setitem__("trajectory", []), "obstacles[0] (bar).trajectory", "at least 1 items"),
])
def test_bad_obstacles_are_config_errors(mutate, field, reason):
    import copy
    o = copy.deepcopy(BAR)
    mutate(o)
    with pytest.raises(ConfigError) as ei:
        parse_obstacles([o], file="cells/hil.yaml")
    assert ei.value.field == field and reason in ei.value.reason and ei.value.file == "cells/hil.yaml"


def test_missing_mesh_file_is_a_config_error(tmp_path):
    o = {"name": "clamp", "mesh": "nope.stl", "trajectory": [{"t": 0, "pose": [0] * 6}]}
    with pytest.raises(ConfigError, match="cannot load"):
        parse_obstacles([o], file=str(tmp_path / "cell.yaml"))


@pytest.mark.parametrize("value", [0, 0.0, -1.0, float("nan"), "1"])
def test_minimum_interval_must_be_positive(value):
    with pytest.raises(ConfigError) as ei:
        check_min_interval(value, "cell.yaml", "planning.min_interval_s")
    assert ei.value.field == "planning.min_interval_s"
    with pytest.raises(ConfigError):
        temporal_interval_search(lambda occ, a, b: "x", [], 0.0, 1.0, value)


@pytest.mark.parametrize("spec", [BAR, _arm()])
def test_swept_volume_contains_the_obstacle_at_every_sampled_time(spec, rng):
    ob = parse_obstacles([spec])[0]
    t0, t1 = float(ob.times[0]), float(ob.times[-1])
    sv = swept_volume(ob, t0, t1)
    for t in np.r_[rng.uniform(t0, t1, 300), ob.times]:
        V = ob.vertices_at([t])[0]
        P = np.concatenate([V, rng.dirichlet(np.ones(len(V)), 40) @ V])
        assert sv.contains(P).all(), f"obstacle at t={t} leaves the swept volume"
    # conservative but not absurd: points well outside every sampled pose stay outside
    far = ob.vertices_at([t0])[0].mean(axis=0) + np.array([0, 0, 5000.0])
    assert not sv.contains(far[None])[0]


def test_swept_volume_of_a_translating_box_is_exact():
    ob = parse_obstacles([BAR])[0]
    sv = swept_volume(ob, 0.0, 5.0)
    assert sv.growth_mm == 0.0
    # the exact sweep is the box x in [-200, 240], y in [-550, 850], z in [260, 320]
    assert sv.contains(np.array([[-199, 0, 261], [239, 849, 319]])).all()
    assert not sv.contains(np.array([[-201, 0, 290], [241, 0, 290], [0, 0, 321], [0, 851, 290]])).any()


def test_occluder_test_against_dense_sampling(rng):
    ob = parse_obstacles([_arm()])[0]
    sv = swept_volume(ob, 0.0, 3.0)
    O = rng.uniform(-600, 1000, size=(400, 3))
    T = rng.uniform(-600, 1000, size=(400, 3))
    hit = sv.occludes(O, T)
    s = np.linspace(0, 1, 2001)
    dense = np.array([sv.contains(o + s[:, None] * (t - o)).any() for o, t in zip(O, T)])
    assert 20 < hit.sum() < 380
    assert np.array_equal(hit | ~dense, np.ones_like(hit))   # every densely found hit is reported
    assert (hit & ~dense).sum() <= 4                          # misses of the dense sampling only


def test_segment_meets_polytope_simple_cube():
    planes = np.array([[1, 0, 0, -1], [-1, 0, 0, -1], [0, 1, 0, -1], [0, -1, 0, -1], [0, 0, 1, -1], [0, 0, -1, -1.0]])
    O = np.array([[-5, 0, 0], [-5, 3, 0], [0, 0, 0], [2, 2, 2]], float)
    D = np.array([[10, 0, 0], [10, 0, 0], [0.1, 0, 0], [1, 1, 1]], float)
    assert segment_meets_polytope(O, D, planes).tolist() == [True, False, True, False]


def test_temporal_search_halves_and_continues():
    # a planner that can cover at most 3 s of the interval at a time
    calls = []

    def plan_fn(occ, a, b):
        calls.append((a, b))
        return f"setting@{a:g}" if b - a <= 3.0 else None

    s = temporal_interval_search(plan_fn, [], 0.0, 8.0, 0.5)
    assert s.complete
    assert [(e.t0, e.t1) for e in s.entries] == [(0, 2), (2, 5), (5, 8)]
    fail = temporal_interval_search(lambda occ, a, b: None, [], 0.0, 8.0, 1.5)
    assert not fail.complete and fail.failed_at == 0.0 and "minimum interval" in fail.message
    assert [(a, b) for a, b, _ in fail.attempts] == [(0, 8), (0, 4), (0, 2)]


def test_moving_bar_needs_two_settings():
    """A bar passes over the pocket during [0, 10] s: no viewpoint sees the floor edge under it for
    the whole cycle, but one from the right does for the first half and one from the left for the
    second."""
    r = load_recipe(POCKET)
    mesh = mesh_from_recipe(r)
    A, B = r.endpoints
    i = [e.name for e in r.entities].index("floor_right")
    vm = VisibilityModel(mesh, A[[i]], B[[i]], ["floor_right"])
    obs = parse_obstacles([BAR])
    s = plan_schedule(A[[i]], B[[i]], r.camera, obs, 0.0, 10.0, 1.0, visibility_model=vm)
    assert s.attempts[0] == (0.0, 10.0, False)
    assert s.complete
    assert [(e.t0, e.t1) for e in s.entries] == [(0.0, 5.0), (5.0, 10.0)]
    first, second = (e.setting for e in s.entries)
    assert first.satisfied and second.satisfied
    # each viewpoint is clear of the bar over its own interval (checked densely in time) ...
    S = A[i] + np.linspace(0, 1, 33)[:, None] * (B[i] - A[i])
    for e in s.entries:
        for t in np.linspace(e.t0, e.t1, 41):
            V = obs[0].vertices_at([t])[0]
            lo, hi = V.min(axis=0), V.max(axis=0)
            for q in S:
                seg = e.setting.position + np.linspace(0, 1, 400)[:, None] * (q - e.setting.position)
                assert not np.any(np.all((seg > lo) & (seg < hi), axis=1))
    # ... and the first is blocked at some time of the second half (so one setting cannot do both)
    blocked = False
    for t in np.linspace(5, 10, 51):
        V = obs[0].vertices_at([t])[0]
        lo, hi = V.min(axis=0), V.max(axis=0)
        for q in S:
            seg = first.position + np.linspace(0, 1, 400)[:, None] * (q - first.position)
            blocked |= bool(np.any(np.all((seg > lo) & (seg < hi), axis=1)))
    assert blocked


def test_obstacles_from_a_cell_config(tmp_path):
    import yaml

    from drivers.cell_config import load_cell_config
    from planner.obstacles import obstacles_from_cell
    import copy
    with open(os.path.join(ROOT, "config", "cells", "sim.yaml")) as fh:
        raw = yaml.safe_load(fh)
    raw["obstacles"] = [copy.deepcopy(BAR)]
    path = str(tmp_path / "cell.yaml")
    with open(path, "w") as fh:
        yaml.safe_dump(raw, fh)
    cell = load_cell_config(path)
    obs = obstacles_from_cell(cell)
    assert [o.name for o in obs] == ["bar"] and len(obs[0].vertices) == 8
    raw["obstacles"][0]["trajectory"][1]["t"] = -2.0
    with open(path, "w") as fh:
        yaml.safe_dump(raw, fh)
    with pytest.raises(ConfigError) as ei:
        obstacles_from_cell(load_cell_config(path))
    assert ei.value.file == path and ei.value.field == "obstacles[0] (bar).trajectory[1].t"


def test_schedule_for_recipe_is_plan_ready():
    import json

    from planner.schedule import schedule_for_recipe
    r = load_recipe(POCKET)
    obs = parse_obstacles([BAR])
    s, d = schedule_for_recipe(r, obs, 0.0, 10.0, 1.0, entities=["floor_right"])
    json.dumps(d)
    assert d["complete"] and [(e["t0_s"], e["t1_s"]) for e in d["settings"]] == [(0.0, 5.0), (5.0, 10.0)]
    assert d["entities"] == ["floor_right"] and d["settings"][0]["setting"]["satisfied"]
    with pytest.raises(ConfigError):
        schedule_for_recipe(r, obs, 0.0, 10.0, 0.0, entities=["floor_right"])


def test_every_obstacle_problem_in_one_pass():
    """check_obstacles lists every problem of every obstacle (parse_obstacles raises the first)."""
    import copy

    from planner.obstacles import check_obstacles
    bad = copy.deepcopy(BAR)
    bad["box"] = [10, 0, 10]
    bad["trajectry"] = bad.pop("trajectory")
    arm = _arm()
    arm["trajectory"][2]["t"] = 1.5
    obs, errors = check_obstacles([bad, arm, copy.deepcopy(BAR), copy.deepcopy(BAR)], file="cell.yaml")
    assert obs == []
    assert [(e.field, e.reason) for e in errors] == [
        ("obstacles[0] (bar).trajectry", "unknown key (did you mean 'trajectory'?) (allowed: box, mesh, name, "
                                         "trajectory)"),
        ("obstacles[0] (bar).box[1]", "must be > 0, got 0"),
        ("obstacles[0] (bar).trajectory", "missing"),
        ("obstacles[1] (arm).trajectory[2].t", "times must increase strictly: 1.5 s follows 2 s"),
    ]
    _, errors = check_obstacles([copy.deepcopy(BAR), copy.deepcopy(BAR)], file="cell.yaml")
    assert [(e.field, e.reason) for e in errors] == [("obstacles[1] (bar).name", "duplicate obstacle name 'bar'")]


def test_viper_check_checks_the_cells_obstacles(tmp_path, capsys):
    """`viper check --cell` lists the obstacles' problems too (the cell loader keeps the list;
    the planner's schema checks its items)."""
    import copy

    import yaml

    from controller.cli.main import main
    with open(os.path.join(ROOT, "config", "cells", "sim.yaml")) as fh:
        raw = yaml.safe_load(fh)
    bad = copy.deepcopy(BAR)
    bad["box"] = [80, -1, 60]
    bad["speeed"] = 3
    raw["obstacles"] = [bad]
    cell = tmp_path / "cell.yaml"
    cell.write_text(yaml.safe_dump(raw))
    recipe = os.path.join(ROOT, "config", "recipes", "stepped_block.yaml")
    assert main(["check", recipe, "--cell", str(cell)]) == 2
    err = capsys.readouterr().err
    assert f"viper: {cell}: obstacles[0] (bar).speeed: unknown key" in err
    assert f"viper: {cell}: obstacles[0] (bar).box[1]: must be > 0, got -1" in err and "2 problem(s) found" in err
    raw["obstacles"] = [copy.deepcopy(BAR)]
    cell.write_text(yaml.safe_dump(raw))
    assert main(["check", recipe, "--cell", str(cell)]) == 0
