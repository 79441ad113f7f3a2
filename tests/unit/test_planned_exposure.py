"""planner/exposure.py: each setting's exposure from the predicted image levels, checked against
the sim renderer (an independent image formation: per-pixel head-light shading, the sensor's
electrons and DN), the edge model's DN, the plan file, and the cycle's camera set-points."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from planner.camera import CameraModel
from planner.error_model.measurement_noise import edge_sigma_px
from planner.exposure import candidate_exposure_scale, part_peak_radiance, peak_exposure_scale
from planner.geometry import cam_T_world_look_at
from planner.mesh import mesh_from_arrays
from planner.model import MeasurementNoise
from sim.render import Scene, render

BOX = trimesh.creation.box(extents=(100, 100, 100))
BOX.apply_translation((50, 50, 50))
PART = mesh_from_arrays(BOX.vertices, BOX.faces)
CAM = CameraModel((0.01, 0.01), 400, 300, 16.0, f_number=8.0)
PEAK = MeasurementNoise("edge", exposure="peak")


def _view(eye):
    return cam_T_world_look_at(np.asarray(eye, float), np.array([50.0, 50.0, 50.0]))


def test_a_face_square_on_is_the_brightest_radiance():
    # straight above the top face's centre: the foot of the perpendicular is on the face, cos 1
    assert part_peak_radiance(_view([50, 50, 900]), PART) == pytest.approx(0.8 * (0.15 + 0.85))


def test_off_the_face_the_nearest_point_sets_the_cosine():
    # camera at C = (300, 50, 400): the top face's foot (300, 50, 100) lies 200 mm beyond its edge
    # x = 100 (nearest point (100, 50, 100), h 300, d 200); the face x = 100 (+x): foot (100, 50,
    # 400), 300 mm above it (nearest (100, 50, 100), h 200, d 300). The larger cosine wins.
    want = 0.8 * (0.15 + 0.85 * 300.0 / np.hypot(300.0, 200.0))
    assert part_peak_radiance(_view([300, 50, 400]), PART) == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("eye", [[50, 50, 900], [400, -250, 500], [260, 150, 650]])
def test_the_rendered_image_peaks_where_the_plan_puts_it(eye):
    """The renderer's brightest pixel at the planned exposure: peak_level x full scale, and
    nothing on the part clips (the sim cell: 2000 us at f/8 gives the recipe's 166 DN/radiance)."""
    T = _view(eye)
    scale = float(peak_exposure_scale(part_peak_radiance(T, PART), 8.0, PEAK))
    d = float(np.linalg.norm(T[:3, 3]))                  # focus on the cube's centre
    r = render(Scene.from_trimesh(BOX), CAM, T, focus_distance_mm=d, f_number=8.0, exposure_us=2000.0 * scale,
               rng=np.random.default_rng(0), noise=False, defocus=False, keep_radiance=True)
    target = PEAK.peak_level * PEAK.full_scale_dn      # 204 DN
    top = float(np.max(r.image))
    assert top < 255                                     # no clipping on the part
    # the brightest pixel centre samples the shading within a pixel of the exact peak point
    assert top == pytest.approx(target, abs=0.02 * target)
    assert float(r.radiance.max()) == pytest.approx(part_peak_radiance(T, PART), rel=0.02)


def test_the_scale_is_clipped_and_follows_the_f_number_squared():
    k8 = float(peak_exposure_scale(0.6, 8.0, PEAK))
    assert k8 == pytest.approx(0.8 * 255 / (0.6 * 166.0))
    assert float(peak_exposure_scale(0.6, 16.0, PEAK)) == pytest.approx(4 * k8)
    assert float(peak_exposure_scale(1e-4, 8.0, PEAK)) == PEAK.exposure_scale_max
    assert float(peak_exposure_scale(0.8, 1.0, PEAK)) == PEAK.exposure_scale_min
    with pytest.raises(ValueError, match="peak_radiance"):
        peak_exposure_scale(0.0, 8.0, PEAK)


def test_candidates_are_assessed_at_the_smallest_scale_a_setting_can_get():
    assert candidate_exposure_scale(8.0, MeasurementNoise("edge")) == 1.0          # fixed
    k = candidate_exposure_scale(8.0, PEAK)
    for eye in ([50, 50, 900], [400, -250, 500], [300, 50, 400]):
        assert float(peak_exposure_scale(part_peak_radiance(_view(eye), PART), 8.0, PEAK)) >= k - 1e-12


def test_the_edge_model_sees_the_exposure_in_its_contrast_and_shot_noise():
    """sd at scale s equals the closed form with the DN gain x s (contrast and mid-grey level)."""
    n = MeasurementNoise("edge")
    L, c, blur, N, s = 400.0, 0.3, 0.8, 11.0, 2.5
    gain = n.dn_per_radiance_f8 * (8.0 / N) ** 2 * s
    n2 = 0.5 * gain / n.e_per_dn + (n.read_noise_e / n.e_per_dn) ** 2 + 1.0 / 12.0
    want = 1.12 * np.sqrt(8 * np.sqrt(np.pi) * np.sqrt(blur ** 2 + 1 / 12) * n2 / ((c * gain) ** 2 * L))
    assert float(edge_sigma_px(L, c, blur, N, n, s)) == pytest.approx(want, rel=1e-12)
    assert float(edge_sigma_px(L, c, blur, N, n, s)) < float(edge_sigma_px(L, c, blur, N, n))


def test_noise_model_refuses_bad_exposure_fields():
    for kw, field in ((dict(exposure="auto"), "exposure"), (dict(peak_level=1.5), "peak_level"),
                      (dict(exposure_scale_min=5.0, exposure_scale_max=2.0), "exposure_scale_min")):
        with pytest.raises(ValueError, match=field):
            dataclasses.replace(PEAK, **kw)


def test_a_bright_face_outside_the_frame_does_not_lower_the_exposure():
    """Only what the image holds counts: from above the cube's top face, aimed at its far
    corner, the point square under the camera (cos 1) is outside the frame; the brightest
    radiance the renderer (an independent image formation) draws is the clipped prediction's,
    below the frameless one, and the image at its planned exposure peaks at the planned level."""
    T = cam_T_world_look_at(np.array([50.0, 50.0, 200.0]), np.array([100.0, 100.0, 100.0]))
    framed, frameless = part_peak_radiance(T, PART, CAM), part_peak_radiance(T, PART)
    assert frameless == pytest.approx(0.8) and framed < 0.95 * frameless
    scale = float(peak_exposure_scale(framed, 8.0, PEAK))
    r = render(Scene.from_trimesh(BOX), CAM, T, focus_distance_mm=float(np.linalg.norm(T[:3, 3])), f_number=8.0,
               exposure_us=2000.0 * scale, rng=np.random.default_rng(0), noise=False, defocus=False,
               keep_radiance=True)
    assert float(r.radiance.max()) == pytest.approx(framed, rel=0.01)
    assert float(np.max(r.image)) == pytest.approx(PEAK.peak_level * PEAK.full_scale_dn, rel=0.02)
    # a view that misses the part keeps the background's level
    away = cam_T_world_look_at(np.array([50.0, 50.0, 600.0]), np.array([50.0, 2000.0, 600.0]))
    assert part_peak_radiance(away, PART, CAM) == pytest.approx(0.08)
