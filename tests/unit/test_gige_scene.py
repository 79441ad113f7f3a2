"""The scene a run hands the GigE camera emulator (sim/gige_scene.py): what travels is what the
in-process run renders with, and a port that is not there or refuses is a clear device error."""
from __future__ import annotations

import socket

import numpy as np
import pytest

from controller.recipe import load_recipe
from drivers.errors import DeviceConnectionError, DeviceFault
from planner.mesh import mesh_from_recipe
from sim.gige_scene import PinholeCamera, SceneServer, scene_payload, send_scene, supply_from_payload
from sim.sim_cell import PartSupply


def _stepped():
    recipe = load_recipe("config/recipes/stepped_block.yaml")
    mesh = mesh_from_recipe(recipe).mesh
    ents = {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in recipe.entities}
    return recipe, mesh, ents


def test_the_payload_is_the_in_process_runs_parts_and_camera():
    recipe, mesh, ents = _stepped()
    sd = {"e1": 0.05, "e4": 0.02}
    p = scene_payload(vertices=mesh.vertices, faces=mesh.faces, entities=ents, camera_model=recipe.camera,
                      seed=3, scale_sd=0.0, entity_sd=sd)
    import json
    there = supply_from_payload(json.loads(json.dumps(p)))          # through the wire's JSON
    here = PartSupply(np.asarray(mesh.vertices), np.asarray(mesh.faces), ents, seed=3, scale_sd=0.0, entity_sd=sd)
    for part in (1001, 1002, 1777):
        assert there.true_lengths(part) == here.true_lengths(part)   # bit for bit
        np.testing.assert_array_equal(there.true_vertices(part), here.true_vertices(part))
    cam = PinholeCamera(**{k: (tuple(v) if k == "pixel_pitch_mm" else v) for k, v in p["camera"].items()})
    for d in (None, 16.5):
        np.testing.assert_array_equal(cam.intrinsics(d), recipe.camera.intrinsics(d))   # planner's CameraModel
    assert cam.d == recipe.camera.d and cam.f_number == recipe.camera.f_number


def test_no_emulator_on_the_port_is_a_connection_error_naming_it():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]                      # free, nothing listens
    with pytest.raises(DeviceConnectionError) as ei:
        send_scene("127.0.0.1", port, {"command": "scene"}, timeout_s=2.0)
    assert f"127.0.0.1:{port}" in str(ei.value) and "viper sim up" in str(ei.value)


def test_a_scene_the_emulator_cannot_take_is_refused_with_its_reason():
    def take(payload):
        raise ValueError(f"no mesh in {sorted(payload)}")
    srv = SceneServer(take).start()
    try:
        with pytest.raises(DeviceFault) as ei:
            send_scene(srv.host, srv.port, {"command": "scene", "seed": 0}, timeout_s=5.0)
        assert "refused the scene: error: ValueError: no mesh in ['command', 'seed']" in str(ei.value)
        with pytest.raises(DeviceFault, match="expected"):
            send_scene(srv.host, srv.port, {"command": "other"}, timeout_s=5.0)
        assert srv.alive and srv.scenes == 0
    finally:
        srv.stop()
