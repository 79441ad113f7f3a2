"""Candidates whose endpoints the measurement would fail at the image border are infeasible
(planner/assessment.py SENSOR_BORDER_PX against controller/measure/edges.py's border check)."""
import textwrap

import numpy as np
from scipy.optimize import brentq

from controller.measure.targets import MeasureOptions
from controller.recipe import load_recipe
from planner import constraints as cons
from planner.assessment import SENSOR_BORDER_PX, assess
from planner.geometry import cam_T_world_look_at

RECIPE = """
name: t
entities:
  - {name: E1, endpoints: [[0, 0, 0], [100, 0, 0]], nominal_mm: 100, tolerance_mm: 0.5}
requirements: {probability_threshold: 0.95, process_relative_sd: 0.002}
camera: {pixel_pitch_mm: [0.00345, 0.00345], width_px: 2448, height_px: 2048, focal_length_mm: 16}
robot_error: {translation_var_mm2: [1.0e-12, 1.0e-12, 1.0e-12], rotation_var_rad2: [1.0e-18, 1.0e-18, 1.0e-18]}
planner: {measurement_noise: {model: subpixel, sigma_px: 0.3}}
"""


def test_the_planners_border_covers_the_measurements():
    """The measurement fails an endpoint nearer the border than border_px + 2 blur sd (blur sd at
    least 0.5 px): the planner's border is at least that, with room for a 1 px blur sd."""
    assert SENSOR_BORDER_PX >= MeasureOptions().border_px + 2 * 1.0


def _pose(shift_mm: float) -> np.ndarray:
    eye = np.array([[50.0 + shift_mm, -400.0, 300.0]])
    return cam_T_world_look_at(eye, np.array([[50.0 + shift_mm, 0.0, 0.0]]), (0.0, 0.0, 1.0))


def test_an_endpoint_two_pixels_inside_the_sensor_is_not_a_candidate(tmp_path):
    p = tmp_path / "config" / "recipes" / "t.yaml"
    p.parent.mkdir(parents=True)
    p.write_text(textwrap.dedent(RECIPE))
    recipe = load_recipe(p)
    A, B = recipe.endpoints
    cam = recipe.camera

    def inside_by(shift):          # sensor margin at 0 px border: -2 means 2 px inside the sensor
        T = _pose(shift)
        return float(cons.sensor_margin(T, A, B, cam, cons.image_distance_for(T, A, B, cam))[0, 0]) + 2.0
    shift = brentq(inside_by, 0.0, 400.0, xtol=1e-6)         # the camera slides until an end is 2 px in
    asm = assess(np.concatenate([_pose(0.0), _pose(shift)]), recipe)
    sensor = asm.names.index("sensor")
    assert asm.margins[0, 0, sensor] <= 0                    # centred: the entity is on the sensor
    assert asm.margins[1, 0, sensor] > 0                     # 2 px from the border: refused
