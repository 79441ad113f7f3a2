"""sim/render.py and sim/render_camera.py: geometry, pixel integration, occlusion, defocus,
brightness, noise, ground truth, and the Camera protocol."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import trimesh

from drivers.errors import DeviceConnectionError, DeviceFault, SetpointOutOfRange
from drivers.protocols import Camera, Frame
from planner.camera import CameraModel, seed_camera
from planner.geometry import cam_T_world_look_at, invert
from sim.render import Light, Scene, SensorModel, circle_of_confusion_mm, render
from sim.render_camera import RenderCamera
from sim.render_polygon import polygon_coverage

CAM = CameraModel((0.01, 0.01), 320, 240, 25.0, f_number=8.0)


def plate(ext=(60.0, 40.0, 5.0), at=(0.0, 0.0, 0.0)):
    m = trimesh.creation.box(extents=ext)
    m.apply_translation(at)
    return m


def above(height=800.0, target=(0.0, 0.0, 0.0)):
    """Camera straight above the target looking down (-z), image x along part x."""
    target = np.asarray(target, float)
    return cam_T_world_look_at(target + [0, 0, height], target, up=(0.0, 1.0, 0.0))


def project(T, K, X):
    Xc = T[:3, :3] @ np.asarray(X, float) + T[:3, 3]
    return (K @ (Xc / Xc[2]))[:2]


def test_flat_face_is_the_exact_area_average(rng):
    # straight down onto a plate: only its top face is visible, a quadrilateral in the image
    m = plate()
    T = above()
    scene = Scene.from_trimesh(m, albedo=0.8, background=0.1, light=Light(direction_part=(0, 0, 1)))
    r = render(scene, CAM, T, rng=rng, noise=False, defocus=False, keep_radiance=True, supersample=16)
    K = CAM.intrinsics()
    corners = [(-30, -20, 2.5), (30, -20, 2.5), (30, 20, 2.5), (-30, 20, 2.5)]
    poly = np.array([project(T, K, c) for c in corners])
    cov = polygon_coverage(poly, CAM.width_px, CAM.height_px)
    top = 0.8 * (0.15 + 0.85)
    expected = 0.1 + (top - 0.1) * cov
    diff = (r.radiance - expected) / (top - 0.1)
    assert np.abs(diff).max() < 0.06            # one edge pixel: stratified-sample noise, bounded
    edge = (cov > 0) & (cov < 1)
    assert abs(diff[edge].mean()) < 2e-3        # unbiased along the edges
    assert np.abs(diff[~edge]).max() < 1e-6     # interior and background exact


def test_truth_matches_an_independent_projection(rng):
    m = plate()
    T = cam_T_world_look_at(np.array([90.0, -120.0, 700.0]), np.zeros(3))
    ents = {"long": ((-30, -20, 2.5), (30, -20, 2.5))}
    scene = Scene.from_trimesh(m, entities=ents)
    r = render(scene, CAM, T, focus_distance_mm=720.0, rng=rng)
    tr = r.truth["entities"]["long"]
    d = 25.0 * 720.0 / (720.0 - 25.0)
    K = CAM.intrinsics(d)
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv, _ = cv2.projectPoints(np.array(ents["long"], float), rvec, T[:3, 3], K, None)
    assert np.allclose(tr["p1_px"], uv[0, 0], atol=1e-9) and np.allclose(tr["p2_px"], uv[1, 0], atol=1e-9)
    assert tr["length_px"] == pytest.approx(np.hypot(*(uv[1, 0] - uv[0, 0])))
    assert tr["length_mm"] == pytest.approx(60.0)
    assert tr["p1_in_image"] and not tr["p1_occluded"]
    assert np.allclose(r.truth["K"], K)


def test_occlusion_nearer_part_hides_the_farther(rng):
    back = plate((60, 40, 5), (0, 0, 0))
    front = plate((20, 20, 5), (0, 0, 50))          # 50 mm nearer the camera, centred
    m = trimesh.util.concatenate([back, front])
    ents = {"hidden": ((-5, 0, 2.5), (5, 0, 2.5)), "seen": ((-30, -20, 2.5), (30, -20, 2.5))}
    scene = Scene(m.vertices, m.faces, albedo=np.r_[np.full(12, 0.3), np.full(12, 0.9)],
                  light=Light(direction_part=(0, 0, 1)), entities=ents)
    T = above()
    r = render(scene, CAM, T, rng=rng, noise=False, defocus=False, keep_radiance=True)
    c = r.radiance[120, 160]
    assert c == pytest.approx(0.9 * (0.15 + 0.85), abs=1e-6)     # the front plate
    K = CAM.intrinsics()
    u, v = project(T, K, (25, 0, 2.5))
    assert r.radiance[int(round(v)), int(round(u))] == pytest.approx(0.3, abs=1e-6)
    assert r.truth["entities"]["hidden"]["p1_occluded"]
    assert not r.truth["entities"]["seen"]["p1_occluded"]


def test_back_faces_and_pocket_walls(rng):
    # a box seen from a corner shows three faces with three different shades
    m = plate((40, 40, 40))
    T = cam_T_world_look_at(np.array([300.0, -300.0, 300.0]), np.zeros(3))
    scene = Scene.from_trimesh(m, light=Light(direction_part=(0.2, -0.5, 0.84)), background=0.0)
    r = render(scene, CAM, T, rng=rng, noise=False, defocus=False, keep_radiance=True)
    levels = np.unique(np.round(r.radiance, 6))
    main = [lv for lv in levels if np.mean(np.round(r.radiance, 6) == lv) > 0.01]
    assert len(main) == 4                          # background + three faces


def test_defocus_blur_follows_the_thin_lens(rng):
    from controller.measure.edges import EdgeTarget, measure_edges
    m = plate((40, 30, 5))
    T = above(600.0)
    scene = Scene.from_trimesh(m, light=Light(direction_part=(0, 0, 1)), background=0.1)
    results = {}
    for focus in (597.5, 520.0):                   # on the top face, and 77.5 mm nearer
        r = render(scene, CAM, T, focus_distance_mm=focus, f_number=2.8, rng=rng, noise=False,
                   keep_radiance=True)
        img = r.radiance * 200
        Kf = np.asarray(r.truth["K"])
        p = [project(T, Kf, c) for c in [(-20, -15, 2.5), (20, -15, 2.5), (20, 15, 2.5), (-20, 15, 2.5)]]
        tg = [EdgeTarget(f"s{i}", tuple(p[i]), tuple(p[(i + 1) % 4]), adjacent1_px=tuple(p[(i - 1) % 4]),
                         adjacent2_px=tuple(p[(i + 2) % 4])) for i in range(4)]
        res = measure_edges(img, tg)
        results[focus] = res["s0"].quality["blur_px"]
    c = circle_of_confusion_mm(597.5, 25.0, 25.0 * 520 / (520 - 25.0), 2.8)
    expected = c / 4 / 0.01
    assert results[597.5] < 0.25                 # sharp (blur is hard to see below the pixel footprint)
    assert results[520.0] == pytest.approx(expected, rel=0.1)


def test_brightness_and_noise_follow_the_sensor_model(rng):
    m = plate((200, 150, 5))
    T = above(500.0)
    sensor = SensorModel(bits=12, full_well_e=20000.0, read_noise_e=10.0, e_per_us_f1=100.0)
    scene = Scene.from_trimesh(m, albedo=0.5, light=Light(direction_part=(0, 0, 1), ambient=0.0, diffuse=1.0))
    a = render(scene, CAM, T, exposure_us=4000.0, f_number=4.0, sensor=sensor, rng=rng)
    b = render(scene, CAM, T, exposure_us=2000.0, f_number=4.0, sensor=sensor, rng=rng)
    c = render(scene, CAM, T, exposure_us=4000.0, f_number=8.0, sensor=sensor, rng=rng)
    assert a.image.dtype == np.uint16 and a.image.max() <= 4095
    flat = a.image[100:140, 140:180].astype(float)
    e = 0.5 * 100.0 * 4000.0 / 16.0                  # electrons: radiance x rate x exposure / N^2
    dn = e / sensor.e_per_dn
    assert flat.mean() == pytest.approx(dn, rel=0.01)
    assert b.image[100:140, 140:180].mean() == pytest.approx(dn / 2, rel=0.01)
    assert c.image[100:140, 140:180].mean() == pytest.approx(dn / 4, rel=0.01)
    var_dn = (e + 10.0 ** 2) / sensor.e_per_dn ** 2 + 1 / 12
    assert flat.var() == pytest.approx(var_dn, rel=0.15)
    # saturation clips at the top code
    s = render(scene, CAM, T, exposure_us=1e6, f_number=4.0, sensor=sensor, rng=rng)
    assert s.image.max() == 4095


def test_eight_bit_and_gain(rng):
    m = plate((200, 150, 5))
    T = above(500.0)
    scene = Scene.from_trimesh(m, albedo=0.5, light=Light(direction_part=(0, 0, 1)))
    a = render(scene, CAM, T, exposure_us=3000.0, rng=rng, noise=False)
    g = render(scene, CAM, T, exposure_us=3000.0, gain_db=6.0206, rng=rng, noise=False)
    assert a.image.dtype == np.uint8
    assert g.image[120, 160] == pytest.approx(2 * a.image[120, 160], abs=1)


def test_render_seed_camera_and_5mp_shapes(rng):
    m = plate((300, 200, 20))
    T = above(2500.0)
    r = render(Scene.from_trimesh(m), seed_camera(), T, rng=rng)
    assert r.image.shape == (480, 512)


@pytest.mark.parametrize("kw, match", [
    ({"focus_distance_mm": 10.0}, "focus_distance_mm"),
    ({"f_number": 0.0}, "f_number"),
])
def test_bad_lens_state_is_a_clear_error(rng, kw, match):
    with pytest.raises(ValueError, match=match):
        render(Scene.from_trimesh(plate()), CAM, above(), rng=rng, **kw)


def test_bad_pose_and_scene():
    with pytest.raises(ValueError, match="cam_T_part"):
        render(Scene.from_trimesh(plate()), CAM, np.eye(3), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="faces"):
        Scene(np.zeros((3, 3)), np.array([[0, 1, 5]]))


# ------------------------------------------------------------------------------ RenderCamera

def make_camera(rng, **kw):
    scene = Scene.from_trimesh(plate(), entities={"e": ((-30, -20, 2.5), (30, -20, 2.5))})
    T = above()
    return RenderCamera(scene, CAM, lambda: T, lambda: (797.5, 8.0), rng, **kw), T


def test_render_camera_is_a_camera_and_reports_truth(rng):
    cam, T = make_camera(rng)
    assert isinstance(cam, Camera)
    with pytest.raises(DeviceConnectionError):
        cam.capture()
    cam.connect()
    cam.configure(exposure_us=5000.0, gain_db=0.0)
    f = cam.capture(timeout=30.0)
    assert isinstance(f, Frame) and f.image.shape == (240, 320) and f.frame_id == 1
    assert f.exposure_us == 5000.0
    assert f.meta["truth"]["entities"]["e"]["length_mm"] == pytest.approx(60.0)
    assert f.meta["truth"]["focus_distance_mm"] == 797.5
    cam.close()


def test_render_camera_base_T_cam_pose_kind(rng):
    base_T_part = np.eye(4)
    base_T_part[:3, 3] = [500.0, 100.0, 0.0]
    T = above()
    base_T_cam = base_T_part @ invert(T)
    scene = Scene.from_trimesh(plate(), entities={"e": ((-30, -20, 2.5), (30, -20, 2.5))})
    a = RenderCamera(scene, CAM, lambda: base_T_cam, lambda: (797.5, 8.0), np.random.default_rng(1),
                     pose_kind="base_T_cam", base_T_part=base_T_part)
    b = RenderCamera(scene, CAM, lambda: T, lambda: (797.5, 8.0), np.random.default_rng(1))
    ia, ma = a.render_frame()
    ib, mb = b.render_frame()
    assert np.array_equal(ia, ib)
    assert np.allclose(ma["truth"]["entities"]["e"]["p1_px"], mb["truth"]["entities"]["e"]["p1_px"])


def test_render_camera_errors(rng):
    cam, _ = make_camera(rng)
    cam.connect()
    with pytest.raises(SetpointOutOfRange):
        cam.configure(exposure_us=-1.0, gain_db=0.0)
    with pytest.raises(SetpointOutOfRange):
        cam.configure(exposure_us=100.0, gain_db=99.0)
    bad = RenderCamera(cam.scene, CAM, lambda: np.eye(3), lambda: (797.5, 8.0), rng)
    bad.connect()
    with pytest.raises(DeviceFault, match="invalid transform"):
        bad.capture()
    lens_bad = RenderCamera(cam.scene, CAM, lambda: np.eye(4), lambda: (10.0, 8.0), rng)
    lens_bad.connect()
    with pytest.raises(DeviceFault, match="cannot render"):
        lens_bad.capture()
    with pytest.raises(ValueError, match="base_T_part"):
        RenderCamera(cam.scene, CAM, lambda: np.eye(4), lambda: (1, 1), rng, pose_kind="base_T_cam")


def test_render_camera_plugs_into_sim_camera(rng):
    from sim.sim_camera import SimCamera
    cam, _ = make_camera(rng, exposure_us=5000.0)
    sc = SimCamera(CAM.width_px, CAM.height_px, render=cam.render_frame)
    sc.connect()
    f = sc.capture(timeout=30.0)
    assert f.meta["source"] == "render" and "truth" in f.meta
    assert f.image.shape == (240, 320)
    sc.close()


def test_focus_at_infinity_puts_the_sensor_at_the_focal_length(rng):
    """A lens table may end in an .inf row: focused at infinity the image distance is f (not
    NaN), and the intrinsics follow."""
    scene = Scene.from_trimesh(plate(), light=Light(direction_part=(0, 0, 1)), background=0.1)
    r = render(scene, CAM, above(800.0), focus_distance_mm=float("inf"), f_number=8.0, rng=rng, noise=False)
    K = np.asarray(r.truth["K"])
    assert np.all(np.isfinite(K)) and K[0, 0] == pytest.approx(25.0 / 0.01)
    assert np.isfinite(r.image).all()
