"""controller/measure_engine.make_measure: the engine's measure(frame, setting) on rendered frames
from a displaced pose (the RenderCamera renders where the robot really is)."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from controller.measure.engine import make_measure
from drivers.protocols import Frame
from planner.camera import CameraModel
from planner.geometry import cam_T_world_look_at, invert, matrix_from_rotvec, transform
from sim.render import Light, Scene
from sim.render_camera import RenderCamera

RIM = [(100, 75, 200), (300, 75, 200), (300, 225, 200), (100, 225, 200)]
ENTS = {"rim_front": (RIM[0], RIM[1]), "rim_right": (RIM[1], RIM[2]),
        "rim_back": (RIM[2], RIM[3]), "rim_left": (RIM[3], RIM[0])}
MESH = Path(__file__).resolve().parents[2] / "config/parts/pocket_block.stl"


@pytest.mark.skipif(not MESH.exists(), reason="example part mesh not present")
def test_measure_from_planned_pose_on_frames_from_the_actual_pose(rng):
    cam = CameraModel((0.01, 0.01), 640, 480, 16.0, f_number=8.0)
    base_T_part = transform(np.eye(3), [600.0, -100.0, 0.0])
    tcp_T_cam = transform(matrix_from_rotvec([0, 0, 0.1]), [0.0, 30.0, 80.0])
    target = np.array([200.0, 150.0, 150.0])
    planned_cam_T_part = cam_T_world_look_at(target + [10.0, 25.0, 1100.0], target, up=(0.0, 1.0, 0.0))
    base_T_tcp = base_T_part @ invert(planned_cam_T_part) @ invert(tcp_T_cam)
    # the robot lands 0.3 mm / 0.5 mrad off: the camera renders from there
    actual = transform(matrix_from_rotvec([5e-4, -3e-4, 2e-4]), [0.3, -0.2, 0.25]) @ planned_cam_T_part
    D = 1100.0
    scene = Scene.from_trimesh(trimesh.load(MESH), albedo=0.75, background=0.1,
                               light=Light(direction_part=(0.35, 0.6, 0.75)), entities=ENTS)
    rc = RenderCamera(scene, cam, lambda: actual, lambda: (D, 8.0), rng, exposure_us=3000.0)
    rc.connect()
    frame = rc.capture(timeout=30.0)
    rc.close()
    setting = SimpleNamespace(base_T_tcp=base_T_tcp, focus_counts=500, entities={n: None for n in ENTS})
    measure = make_measure(ENTS, cam, tcp_T_cam, base_T_part, focus_distance_mm=lambda s: D)
    res = measure(frame, setting)
    truth = frame.meta["truth"]["entities"]
    for name, m in res.items():
        assert m.ok, (name, m.reason)
        assert np.allclose(m.quality["p1_px"], truth[name]["p1_px"], atol=0.05)
        assert m.length_px == pytest.approx(truth[name]["length_px"], abs=0.05)
        # back-projected at the planned pose: off by what the displacement does, not more
        assert m.length_mm == pytest.approx(truth[name]["length_mm"], abs=0.5)
    # a frame of the wrong size: every entity failed, nothing raised
    bad = Frame(image=np.zeros((100, 100), np.uint8), timestamp=0.0, exposure_us=1.0, gain_db=0.0, frame_id=2)
    res = measure(bad, setting)
    assert all(not m.ok and "does not match" in m.reason for m in res.values())
