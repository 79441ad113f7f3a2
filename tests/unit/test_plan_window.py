"""`viper plan --window`: settings scheduled around the cell's moving obstacles (seed 002
sec. 3), made full sequencer settings with their time windows, and run by the sequencer
in the in-process simulated cell with the windows honoured (on a fake engine clock).

Test case: a bar 60 mm above the pocket block's top sweeps over it in x during the cycle
(x -160 -> 560 mm over 10 s), occluding the pocket's floor_right edge from every single
viewpoint for part of [0, 10] s: no one setting covers the whole window, two do. rim_back is
scheduled as a second group (one setting covers it over the whole window)."""
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from controller.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
BAR = {"name": "bar", "box": [80, 1400, 60],
       "trajectory": [{"t": 0.0, "pose": [-160, 150, 290, 0, 0, 0]}, {"t": 10.0, "pose": [560, 150, 290, 0, 0, 0]}]}


def write_cell(tmp_path, obstacles=(BAR,), **changes) -> Path:
    doc = yaml.safe_load((ROOT / "config" / "cells" / "sim.yaml").read_text())
    doc["obstacles"] = list(obstacles)
    doc.update(changes)
    p = tmp_path / "cell.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def small_recipe(tmp_path: Path) -> Path:
    """The pocket block with three entities and a 2x-binned sensor (quick to plan and render)."""
    cfg = tmp_path / "config"
    (cfg / "parts").mkdir(parents=True)
    (cfg / "recipes").mkdir()
    shutil.copy(ROOT / "config" / "parts" / "pocket_block.stl", cfg / "parts")
    doc = yaml.safe_load((ROOT / "config" / "recipes" / "pocket_block.yaml").read_text())
    doc["entities"] = [e for e in doc["entities"] if e["name"] in ("floor_front", "floor_right", "rim_back")]
    doc["camera"].update(pixel_pitch_mm=[0.0069, 0.0069], width_px=1224, height_px=1024)
    # the binned sensor's pixels are twice as coarse: plan on U95 <= tolerance / 2 (TUR 2) so the
    # scheduling, not the capability, is what these tests exercise
    doc["requirements"]["capability"] = 0.5
    p = cfg / "recipes" / "small.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.fixture
def cell_with_bar(tmp_path):
    return write_cell(tmp_path)


@pytest.fixture(scope="module")
def bar_plan(tmp_path_factory):
    """`viper plan --window 0,10` of the small pocket block against the moving bar, floor_right
    and rim_back scheduled (separate groups), floor_front ordinary (once for the module)."""
    tmp = tmp_path_factory.mktemp("bar")
    recipe, cell, out = small_recipe(tmp), write_cell(tmp), tmp / "plan.yaml"
    import contextlib
    import io
    err, txt = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(txt):
        code = main(["plan", str(recipe), "--cell", str(cell), "--window", "0,10", "--min-interval", "1",
                     "--schedule-entities", "floor_right,rim_back", "--json", "-o", str(out)])
    return dict(code=code, err=err.getvalue(), out=txt.getvalue(), recipe=recipe, cell=cell, plan=out)


def test_moving_bar_window_writes_two_full_windowed_settings(bar_plan):
    assert bar_plan["code"] == 0, bar_plan["err"]
    doc = yaml.safe_load(bar_plan["plan"].read_text())
    sched = doc["model"]["schedule"]
    assert sched["complete"] and sched["entities"] == ["floor_right", "rim_back"]
    assert sched["groups"] == [["floor_right"], ["rim_back"]]
    fr_windows = [(s["t0_s"], s["t1_s"]) for s in sched["settings"] if s["entities"] == ["floor_right"]]
    assert fr_windows == [(0.0, 5.0), (5.0, 10.0)]                # one setting cannot, two can
    assert [(s["t0_s"], s["t1_s"]) for s in sched["settings"] if s["entities"] == ["rim_back"]] == [(0.0, 10.0)]
    sets = doc["settings"]
    windowed = [s for s in sets if "window_s" in s]
    # the scheduled settings come first, sorted by t0, and are the only ones measuring their entities
    assert [s["window_s"] for s in sets[:3]] == [[0.0, 5.0], [0.0, 10.0], [5.0, 10.0]] and len(windowed) == 3
    assert [s["setting_index"] for s in sched["settings"]] == [0, 1, 2]
    assert [list(s["entities"]) for s in windowed] == [["floor_right"], ["rim_back"], ["floor_right"]]
    assert {n for s in sets[3:] for n in s["entities"]} == {"floor_front"}
    assert "setting 3 (no time window) sees floor_front through the swept volume of bar" in bar_plan["err"]
    # --json: stdout is the summary of the plan as written (the schedule's text went to stderr)
    import json
    summ = json.loads(bar_plan["out"])
    assert [s["window_s"] for s in summ["settings"]] == [[0.0, 5.0], [0.0, 10.0], [5.0, 10.0], None]
    assert "schedule over [0, 10] s" in bar_plan["err"]

    # each windowed setting is a full sequencer setting, checked independently here:
    from controller.cli.plan import load_cell
    from controller.recipe import load_recipe
    from planner.geometry import invert
    from planner.kinematics import forward, solutions_within_limits
    from drivers.cell_config import load_cell_config
    from planner.obstacles import obstacles_from_cell

    recipe = load_recipe(str(bar_plan["recipe"]))
    kin, _ = load_cell(str(bar_plan["cell"]))
    obstacle = obstacles_from_cell(load_cell_config(str(bar_plan["cell"])))[0]
    extra = {s["index"]: s for s in doc["model"]["settings"]}
    fr = next(e for e in recipe.entities if e.name == "floor_right")
    calib = load_cell_config(str(bar_plan["cell"])).lens.calibration
    for s in windowed:
        x = extra[s["index"]]
        cam_T_part = np.array(x["cam_T_part"])
        base_T_tcp = np.array(s["base_T_tcp"])
        # flange pose = fixture . camera pose^-1 . hand-eye^-1, and the stored IK solution reaches it
        np.testing.assert_allclose(base_T_tcp, kin.base_T_part @ invert(cam_T_part) @ invert(kin.tcp_T_cam),
                                   atol=1e-6)
        q = np.array(x["joints_rad"])
        np.testing.assert_allclose(forward(q, kin.arm), base_T_tcp, atol=1e-6)
        assert len(solutions_within_limits(base_T_tcp, kin.arm))
        # lens: the focus counts give the planned focus distance through the cell's table,
        # interpolated in 1/D (common.lens_table's rule, which the planner and the driver share)
        rows = np.array(calib.as_tables()["focus"], float)
        D = 1.0 / float(np.interp(s["focus_counts"], rows[:, 0], 1.0 / rows[:, 1]))
        assert D == pytest.approx(x["focus_distance_mm"], rel=1e-9)
        assert x["f_number"] >= recipe.camera.f_number * (1 - 1e-9)        # the recipe's stop or narrower
        # P and the object-scale error distribution
        (name,) = s["entities"]
        e = s["entities"][name]
        assert e["p_planned"] >= recipe.requirements.probability_threshold
        xe = x["entities"][name]
        assert xe["object_per_image"] > 1.0
        assert e["sd_mm"] == pytest.approx(xe["image_sd_mm"] * xe["object_per_image"])
        # the lines of sight to the edge clear the bar at every sampled time of the window
        ent = next(e for e in recipe.entities if e.name == name)
        W = invert(cam_T_part)[:3, 3]
        for t in np.linspace(*s["window_s"], 21):
            for target in (ent.a, 0.5 * (ent.a + ent.b), ent.b):
                pts = W + np.linspace(0, 1, 200)[:, None] * (np.asarray(target) - W)
                assert not obstacle.contains(pts, t).any(), (s["window_s"], t)
    # and the bar blocks the first setting's view late in the cycle: one setting could not do it all
    W0 = invert(np.array(extra[0]["cam_T_part"]))[:3, 3]
    mid = np.array([fr.a, fr.b]).mean(axis=0)
    blocked = [obstacle.contains(W0 + np.linspace(0, 1, 400)[:, None] * (mid - W0), t).any()
               for t in np.linspace(5, 10, 51)]
    assert any(blocked)


def test_text_output_is_the_plan_as_written(bar_plan, tmp_path):
    """Without --json, `viper plan --window` prints the settings of the file it writes (the
    windowed ones included, numbered as in the file), not the plan from before scheduling."""
    import contextlib
    import io
    out = tmp_path / "plan.yaml"
    err, txt = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(txt):
        code = main(["plan", str(bar_plan["recipe"]), "--cell", str(bar_plan["cell"]), "--window", "0,10",
                     "--min-interval", "1", "--schedule-entities", "floor_right,rim_back", "-o", str(out)])
    assert code == 0, err.getvalue()
    written = yaml.safe_load(out.read_text())["settings"]
    lines = [ln for ln in txt.getvalue().splitlines() if ln.startswith("setting ")]
    assert [ln.split(":")[0] for ln in lines] == [f"setting {i}" for i in range(len(written))]
    for ln, s in zip(lines, written):
        if "window_s" in s:
            assert f"window [{s['window_s'][0]:g}, {s['window_s'][1]:g}] s" in ln
        else:
            assert "window" not in ln
    assert sum("window_s" in s for s in written) == 3


def test_moving_bar_plan_runs_in_the_simulated_cell_with_the_windows_honoured(bar_plan, tmp_path):
    """The plan `viper plan --window` wrote, loaded by the sequencer, one part on the
    in-process sim cell (rendered, measured). Obstacles are not rendered by sim/render.py:
    this checks the timing, not the occlusion. Fake engine clock: the 5 s wait is instant."""
    assert bar_plan["code"] == 0, bar_plan["err"]
    from controller.sequencer.cycle import CycleConfig, run_parts
    from controller.sequencer.engine import RunEngine
    from controller.measure.engine import make_measure
    from controller.plan_model import Plan
    from controller.recipe import load_recipe
    from controller.sequencer.result_codes import ResultCode as RC
    from controller.store import ResultsStore
    from drivers.cell_config import load_cell_config
    from drivers.factory import build_cell
    from planner.geometry import matrix_from_pose6
    from planner.mesh import mesh_from_recipe
    from sim.sim_camera import SimCamera
    from sim.sim_cell import PartSupply, make_render_hook
    from sim.sim_plc import PartFeeder

    recipe = load_recipe(str(bar_plan["recipe"]))
    plan = Plan.load(bar_plan["plan"])
    windows = [s.window_s for s in plan.settings if s.window_s is not None]
    assert windows == [(0.0, 5.0), (0.0, 10.0), (5.0, 10.0)]
    cfg = load_cell_config(str(bar_plan["cell"]))
    cell = build_cell(cfg)
    mesh = mesh_from_recipe(recipe)
    supply = PartSupply(np.asarray(mesh.mesh.vertices), np.asarray(mesh.mesh.faces),
                        {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in recipe.entities},
                        seed=0, scale_sd=0.0)
    cell.plc.feeder = PartFeeder([1001], result_timeout_s=120.0, ack_timeout_s=5.0, interval_s=0.0)
    tcp_T_cam = matrix_from_pose6(np.asarray(cfg.tcp_T_cam, float))
    base_T_part = matrix_from_pose6(np.asarray(cfg.base_T_part, float))
    hook = make_render_hook(supply=supply, camera_model=recipe.camera, robot=cell.robot, lens=cell.lens,
                            calibration=cfg.lens.calibration, plc=cell.plc, tcp_T_cam=tcp_T_cam,
                            base_T_part=base_T_part, rng=np.random.default_rng(7))

    class Clock:
        t = 50.0

        def now(self):
            return self.t

        def sleep(self, dt):
            self.t += dt

    clock = Clock()
    captured = []

    def render(**kw):
        captured.append(clock.t)
        return hook(**kw)
    cam = cell.camera
    cell.camera = SimCamera(recipe.camera.width_px, recipe.camera.height_px, render=render,
                            exposure_us=cam.exposure_us, gain_db=cam.gain_db, name=cam.name, checks=cam.checks)
    measure = make_measure({e.name: (e.a, e.b) for e in recipe.entities}, recipe.camera, tcp_T_cam, base_T_part,
                           focus_distance_mm=lambda s: cfg.lens.calibration.distance_from_counts(s.focus_counts),
                           part=mesh)
    eng = RunEngine(cell, measure=measure, clock=clock.now, sleep=clock.sleep)
    store = ResultsStore(tmp_path / "r.db")
    trigger = []
    read = cell.plc.read

    def plc_read(name):
        if name == "part_id" and not trigger:
            trigger.append(clock.t)
        return read(name)
    cell.plc.read = plc_read
    try:
        s = run_parts(cell, plan, recipe, store, measure, 1, config=CycleConfig.from_cell_config(cfg),
                      engine=eng)
        o = s.outcomes[0]
        assert s.ended_by == "done", s.reason
        t = [c - trigger[0] for c in captured]
        assert len(t) >= len(plan.settings)
        for tc, (a, b) in zip(t, windows):                       # each windowed capture inside its window
            assert a <= tc < b, (t, windows)
        assert 5.0 <= t[2] < 5.05 and t[1] < 1.0, t                # waited for 5 s, not for the open one
        assert o.code is not RC.REJECT_SCHEDULE_MISSED and o.cycle_time_s >= 5.0
        meas = store.measurements()
        fr = [m for m in meas if m["entity"] == "floor_right"]
        assert fr and all(m["setting_index"] in (0, 2) for m in fr)     # measured by the scheduled settings
        assert fr[0]["ok"], fr[0]["reason"]
        assert {m["setting_index"] for m in meas if m["entity"] == "rim_back"} == {1}
        assert o.verdict == "pass", o.reason                              # a nominal part
    finally:
        cell.close()
        store.close()


def test_unreachable_scheduled_viewpoints_fail_the_schedule_with_the_reason():
    """With a cell, a viewpoint is accepted only as a full setting: an arm that cannot reach
    any of them leaves the schedule incomplete and says why (planner level: quick)."""
    from controller.recipe import load_recipe
    from planner.kinematics import cell_kinematics_from_config
    from planner.obstacles import parse_obstacles
    from planner.schedule import schedule_for_recipe

    recipe = load_recipe(str(ROOT / "config" / "recipes" / "pocket_block.yaml"))
    obs = parse_obstacles([BAR])
    # the arm stands 3 m away from the fixture: nothing is reachable
    far = cell_kinematics_from_config([2870.0, -490.0, 480.0, 0.0, 3.14159, 0.0], [0, 0, 60, 0, 0, 0],
                                      [3000.0, -490.0, 0.0, 0, 0, 0], (60, 60, 110))
    s, d = schedule_for_recipe(recipe, obs, 0.0, 10.0, 2.5, entities=["floor_right"], cell=far,
                               workspace=(np.array([-600.0, -400.0, 0.0]), np.array([1000.0, 700.0, 900.0])))
    assert not s.complete and not d["complete"] and "arm cannot reach" in d["message"], d["message"]


def test_setting_for_viewpoint_reproduces_the_plan_and_refuses_a_low_probability(bar_plan):
    """The plan's first windowed pose, converted again: the same flange pose, lens commands and
    P; under a much stricter capability the same pose is refused, naming P and the threshold."""
    import dataclasses

    from controller.cli.plan import load_cell
    from controller.recipe import load_recipe
    from planner.schedule import setting_for_viewpoint

    doc = yaml.safe_load(bar_plan["plan"].read_text())
    recipe = load_recipe(str(bar_plan["recipe"]))
    kin, tables = load_cell(str(bar_plan["cell"]))
    j = [e.name for e in recipe.entities].index("floor_right")
    T = np.array(doc["model"]["settings"][0]["cam_T_part"])
    st, why = setting_for_viewpoint(recipe, T, [j], cell=kin, lens_tables=tables, window_s=(0.0, 5.0))
    assert st is not None, why
    s0 = doc["settings"][0]
    np.testing.assert_allclose(st.base_T_tcp, s0["base_T_tcp"], atol=1e-9)
    assert (st.focus_counts, st.aperture_step, st.window_s) == (s0["focus_counts"], s0["aperture_step"], (0.0, 5.0))
    assert st.entities[0].probability == pytest.approx(s0["entities"]["floor_right"]["p_planned"])
    strict = dataclasses.replace(recipe, requirements=dataclasses.replace(recipe.requirements, capability=1e-5))
    st, why = setting_for_viewpoint(strict, T, [j], cell=kin, lens_tables=tables)
    assert st is None and "floor_right: P = " in why and "below the threshold 0.95" in why, why


@pytest.mark.parametrize("argv,needle", [
    (["--window", "0,10", "--min-interval", "0"], "--min-interval"),
    (["--window", "ten"], "--window"),
    (["--window", "5,2"], "0 <= T0 < T1"),
    (["--window=-1,2"], "0 <= T0 < T1"),
    (["--window", "0,10", "--schedule-entities", "nope"], "unknown entit"),
    (["--window", "0,10", "--schedule-entities", "e1,e1"], "named twice"),
    (["--window", "0,10", "--schedule-entities", "e1,"], "an empty group"),
])
def test_bad_window_arguments_are_clear_errors_before_planning(tmp_path, cell_with_bar, capsys, argv, needle):
    out = tmp_path / "plan.yaml"
    code = main(["plan", str(ROOT / "config" / "recipes" / "stepped_block.yaml"), "--cell", str(cell_with_bar),
                 "-o", str(out)] + argv)
    cap = capsys.readouterr()
    assert code == 2 and needle in cap.err and "Traceback" not in cap.err
    assert "setting 0" not in cap.out                  # refused before the planning ran
    assert not out.exists()


def test_window_needs_a_cell(tmp_path, capsys):
    code = main(["plan", str(ROOT / "config" / "recipes" / "stepped_block.yaml"), "--window", "0,10",
                 "-o", str(tmp_path / "p.yaml")])
    assert code == 2 and "needs --cell" in capsys.readouterr().err


def _ps(index, names, window=None):
    from planner.plan import PlannedEntity, PlannedSetting
    ents = [PlannedEntity(n, 0.99, 0.0, 0.001, 1e-6, 0.01, 500.0, "focus", -1.0, 30.0) for n in names]
    return PlannedSetting(index, np.eye(4), ents, 600.0, 16.4, 8.0, base_T_tcp=np.eye(4), focus_counts=1000,
                          aperture_step=32, source="t", window_s=window)


def test_apply_schedule_replaces_coverage_orders_by_time_and_renumbers():
    from planner.plan import EntityRequirement, PlanBuilder, apply_schedule
    names = ["a", "b", "c", "d"]
    plan = PlanBuilder("r", "sha256:x", [_ps(0, ["a", "b"]), _ps(1, ["c"]), _ps(2, ["d"])],
                [EntityRequirement(n, 10.0, 0.1, 0.95) for n in names], model={"k": 1}, tour_cost=3.0)
    sched = [_ps(0, ["c"], (5.0, 10.0)), _ps(0, ["b"], (0.0, 10.0)), _ps(0, ["c"], (0.0, 5.0))]
    out = apply_schedule(plan, sched, ["b", "c"])
    assert [s.window_s for s in out.settings] == [(0.0, 5.0), (0.0, 10.0), (5.0, 10.0), None, None]
    assert [[e.name for e in s.entities] for s in out.settings] == [["c"], ["b"], ["c"], ["a"], ["d"]]
    assert [s.index for s in out.settings] == [0, 1, 2, 3, 4] and out.tour_cost is None
    # the input plan and settings are untouched
    assert [s.index for s in plan.settings] == [0, 1, 2] and [e.name for e in plan.settings[0].entities] == ["a", "b"]
    assert sched[0].index == 0 and plan.tour_cost == 3.0
    # and the file round trip keeps the windows (planner writer -> sequencer loader)
    from controller.plan_model import Plan as SeqPlan
    seq = SeqPlan.from_dict(out.to_dict())
    assert [s.window_s for s in seq.settings] == [(0.0, 5.0), (0.0, 10.0), (5.0, 10.0), None, None]
    assert seq.stated_digest and seq.content_digest() == seq.plan_digest == out.to_dict()["plan_digest"]
    with pytest.raises(ValueError, match="no scheduled setting measures a"):
        apply_schedule(plan, sched, ["a", "b"])
    with pytest.raises(ValueError, match="window_s"):
        apply_schedule(plan, [_ps(0, ["b"])], ["b"])


def test_a_group_no_schedule_covers_exits_3_and_writes_no_plan(tmp_path, capsys):
    """floor_front: at a 3 s minimum interval no accepted viewpoint covers [0, 5] s."""
    recipe, cell, out = small_recipe(tmp_path), write_cell(tmp_path), tmp_path / "plan.yaml"
    code = main(["plan", str(recipe), "--cell", str(cell), "--window", "0,10", "--min-interval", "3",
                 "--schedule-entities", "floor_front", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 3 and "no schedule for floor_front covers [0, 10] s" in err and "no plan written" in err
    assert "[0, 5] s" in err and "Traceback" not in err
    assert not out.exists()
