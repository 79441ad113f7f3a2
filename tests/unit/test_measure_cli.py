"""``viper measure`` and its plan loader, on a rendered example part."""
from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest
import trimesh
import yaml

from controller.cli import measure as cmd_measure
from controller.measure.plan import load_measure_plan
from drivers.errors import ConfigError
from planner.camera import CameraModel
from planner.geometry import cam_T_world_look_at
from sim.render import Light, Scene, render

RIM = [(100, 75, 200), (300, 75, 200), (300, 225, 200), (100, 225, 200)]
ENTS = {"rim_front": (RIM[0], RIM[1]), "rim_right": (RIM[1], RIM[2]),
        "rim_back": (RIM[2], RIM[3]), "rim_left": (RIM[3], RIM[0])}
CAM = {"pixel_pitch_mm": [0.01, 0.01], "width_px": 640, "height_px": 480, "focal_length_mm": 16.0, "f_number": 8.0}


def pocket_block():
    """The example part (config/parts/pocket_block.stl)."""
    from pathlib import Path
    p = Path(__file__).resolve().parents[2] / "config/parts/pocket_block.stl"
    if not p.exists():
        pytest.skip("example part mesh not present")
    return trimesh.load(p)


@pytest.fixture
def rendered(tmp_path, rng):
    cam = CameraModel((0.01, 0.01), 640, 480, 16.0, f_number=8.0)
    target = np.array([200.0, 150.0, 150.0])
    eye = target + np.array([15.0, 30.0, 1100.0])
    T = cam_T_world_look_at(eye, target, up=(0.0, 1.0, 0.0))
    D = float(np.linalg.norm(eye - target))
    scene = Scene.from_trimesh(pocket_block(), albedo=0.75, background=0.1,
                               light=Light(direction_part=(0.35, 0.6, 0.75)), entities=ENTS)
    r = render(scene, cam, T, focus_distance_mm=D, exposure_us=3000.0, rng=rng)
    img_path = tmp_path / "frame.png"
    cv2.imwrite(str(img_path), r.image)
    plan = {"camera": CAM,
            "entities": [{"name": n, "endpoints": [list(a), list(b)]} for n, (a, b) in ENTS.items()],
            "settings": [{"index": 3, "cam_T_part": T.tolist(), "focus_distance_mm": D,
                          "entities": list(ENTS)}]}
    plan_path = tmp_path / "plan.yaml"
    plan_path.write_text(yaml.safe_dump(plan))
    return img_path, plan_path, r


def run_cli(argv):
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    cmd_measure.register(sub)
    args = ap.parse_args(argv)
    return args.func(args)


def test_measure_json_matches_truth(rendered, capsys, tmp_path):
    img, plan, r = rendered
    overlay = tmp_path / "overlay.png"
    code = run_cli(["measure", str(img), "--plan", str(plan), "--setting", "3", "--json", "-o", str(overlay)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    for name, rec in out["entities"].items():
        assert rec["ok"], rec["reason"]
        tr = r.truth["entities"][name]
        assert rec["length_px"] == pytest.approx(tr["length_px"], abs=0.03)
        assert np.allclose(rec["quality"]["p1_px"], tr["p1_px"], atol=0.03)
        # the planned pose is the true pose here: back-projection recovers the CAD length
        assert rec["length_mm"] == pytest.approx(tr["length_mm"], abs=0.05)
    ov = cv2.imread(str(overlay))
    assert ov is not None and ov.shape == (480, 640, 3)


def test_measure_table(rendered, capsys):
    img, plan, _ = rendered
    assert run_cli(["measure", str(img), "--plan", str(plan), "--setting", "3"]) == 0
    text = capsys.readouterr().out
    assert "rim_front" in text and "length px" in text


def test_unknown_setting_is_a_clear_error(rendered, capsys):
    img, plan, _ = rendered
    assert run_cli(["measure", str(img), "--plan", str(plan), "--setting", "7"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("viper: ") and "no setting with index 7 (have 3)" in err


def test_wrong_image_size_is_a_clear_error(rendered, capsys, tmp_path):
    _, plan, _ = rendered
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((100, 120), np.uint8))
    assert run_cli(["measure", str(small), "--plan", str(plan), "--setting", "3"]) == 2
    assert "does not match" in capsys.readouterr().err


def test_unreadable_image_and_black_frame(rendered, capsys, tmp_path):
    _, plan, _ = rendered
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    assert run_cli(["measure", str(bad), "--plan", str(plan), "--setting", "3"]) == 2
    assert "cannot decode" in capsys.readouterr().err
    black = tmp_path / "black.png"
    cv2.imwrite(str(black), np.zeros((480, 640), np.uint8))
    assert run_cli(["measure", str(black), "--plan", str(plan), "--setting", "3", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert all(not e["ok"] and "black frame" in e["reason"] for e in out["entities"].values())


@pytest.mark.parametrize("edit, field", [
    (lambda p: p.pop("camera"), "camera"),
    (lambda p: p["entities"][0].update(endpoints=[[0, 0, 0]]), "entities[0] (rim_front).endpoints"),
    (lambda p: p["settings"][0].update(entities=["nope"]), "settings[0].entities"),
    (lambda p: p["settings"][0].update(cam_T_part=[[1, 0], [0, 1]]), "settings[0].cam_T_part"),
    (lambda p: p["settings"][0].update(pose=[0, 0, 0, 0, 0, 0]), "settings[0]"),
    (lambda p: p.update(extra=1), "extra"),
    (lambda p: p["entities"][0].update(endpoints=[[0, "x", 0], [1, 0, 0]]), "entities[0] (rim_front).endpoints[0]"),
    (lambda p: p.update(adjacent_edges=5), "adjacent_edges"),
    (lambda p: p["settings"][0].update(focus_distance_mm=5.0), "settings[0].focus_distance_mm"),
    (lambda p: p.update(measure={"search_px": "lots"}), "measure.search_px"),
])
def test_plan_errors_name_the_field(tmp_path, edit, field):
    plan = {"camera": dict(CAM),
            "entities": [{"name": n, "endpoints": [list(a), list(b)]} for n, (a, b) in ENTS.items()],
            "settings": [{"index": 1, "cam_T_part": np.eye(4).tolist(), "entities": ["rim_front"]}]}
    edit(plan)
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(plan))
    with pytest.raises(ConfigError) as ei:
        load_measure_plan(p)
    assert ei.value.field == field and ei.value.file == str(p)


def test_plan_pose_form_and_missing_file(tmp_path):
    plan = {"camera": dict(CAM), "entities": [{"name": "e", "endpoints": [[0, 0, 0], [10, 0, 0]]}],
            "settings": [{"index": 2, "pose": [1, 2, 500, 0, 0, 0.1], "image_distance_mm": 16.5,
                          "entities": ["e"]}]}
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(plan))
    mp = load_measure_plan(p)
    st = mp.setting(2)
    assert st.cam_T_part[2, 3] == 500 and st.image_distance_mm == 16.5
    assert mp.intrinsics(st)[0, 0] == pytest.approx(1650.0)
    with pytest.raises(ConfigError, match="not found"):
        load_measure_plan(tmp_path / "missing.yaml")


def test_every_plan_problem_in_one_pass(tmp_path):
    """One measurement plan, a problem in each section: all reported (the old reader stopped at
    the first, and a sensor width of .inf was a traceback)."""
    from planner.plan_reader import PlanErrors

    plan = {"camera": dict(CAM, width_px=float("inf")),
            "entities": [{"name": n, "endpoints": [list(a), list(b)]} for n, (a, b) in ENTS.items()],
            "settings": [{"index": 1, "cam_T_part": np.eye(4).tolist(), "entities": ["rim_front"], "focus_distnce_mm": 1},
                         {"index": 2, "pose": [0, 0, 0, 0, 0, 0], "entities": ["rim_front"], "image_distance_mm": "x"}],
            "measure": {"search_px": "lots"}}
    plan["entities"][1]["endpoints"] = [[0, 0, 0]]
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(plan))
    with pytest.raises(PlanErrors) as ei:
        load_measure_plan(p)
    got = {e.field: e.reason for e in ei.value.errors}
    assert got.pop("camera.width_px") == "must be finite, got inf"
    assert got.pop("entities[1] (rim_right).endpoints") == "expected two points [[x, y, z], [x, y, z]]"
    assert got.pop("settings[0].focus_distnce_mm").startswith("unknown key (did you mean 'focus_distance_mm'?)")
    assert got.pop("settings[1].image_distance_mm") == "image_distance_mm / focus_distance_mm must be numbers"
    assert got.pop("measure.search_px") == "must be a number, got 'lots'"
    assert got == {}
