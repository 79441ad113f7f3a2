"""Focus at the printed stop (issue 19): the planner stops the lens down from the recipe's
f-number to the lens's first stop that holds the depth range (planner/optics.py lens_stop),
focus is checked there, the budget is taken there, and a lens with no such stop says so."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner.camera import CameraModel, with_lens_stops
from planner.constraints import focus_margins
from planner.geometry import cam_T_world_look_at
from planner.optics import (depth_range, diffraction_sd_px, f_number_needed, lens_blur_sd_px, lens_stop, max_aperture,
                            optimal_image_distance, solve_optics)

ROOT = Path(__file__).resolve().parents[2]
SIM_LENS = yaml.safe_load((ROOT / "config" / "cells" / "sim.yaml").read_text())["lens"]["calibration"]
CAM = CameraModel((0.00345, 0.00345), 2448, 2048, 16.0, f_number=8.0)      # the shipped recipes' camera
STOPPED = with_lens_stops(CAM, SIM_LENS)


def _plate(tilt_deg: float):
    """A 120 mm plate 500 mm away, tilted about x: its near and far edges set the depth range."""
    t = np.radians(tilt_deg)
    y, z = 60 * np.cos(t), 60 * np.sin(t)
    A = np.array([[-60.0, -y, -z], [-60.0, y, z]])
    B = np.array([[60.0, -y, -z], [60.0, y, z]])
    return cam_T_world_look_at([0.0, 0.0, 500.0], [0.0, 0.0, 0.0]), A, B


def _dof_hyperfocal(s, f, N, c):
    """Independent depth of field (the photographers' closed form): with the hyperfocal distance
    H = f^2 / (N c) + f, a lens focused at object distance s holds [s (H - f) / (H + s - 2 f),
    s (H - f) / (H - s)] (far: inf when s >= H)."""
    H = f * f / (N * c) + f
    near = s * (H - f) / (H + s - 2 * f)
    far = s * (H - f) / (H - s) if s < H else np.inf
    return near, far


def test_lens_stops_are_the_aperture_table_at_every_step():
    st = np.array(STOPPED.f_stops)
    assert st.size == 65 and st[0] == 2.8 and st[32] == 8.0 and st[-1] == 32.0    # rows come back exactly
    assert np.all(np.diff(st) > 0)
    # between rows log N is linear in step (common/lens_table.py): step 36 is the geometric mean of f/8, f/11
    assert st[36] == pytest.approx(np.sqrt(8.0 * 11.0))
    with pytest.raises(ValueError, match="camera.f_stops"):
        dataclasses.replace(CAM, f_stops=(8.0, 4.0))


def test_f_number_needed_is_f_over_a_max_at_d_optimal_and_holds_any_d(rng):
    f, c = 16.0, 0.00345
    Dn = rng.uniform(250, 900, 300)
    Dfar = Dn + rng.uniform(0.5, 300, 300)
    d = optimal_image_distance(Dn, Dfar, f)
    np.testing.assert_allclose(f_number_needed(Dn, Dfar, f, d, c), f / max_aperture(Dn, Dfar, f, c), rtol=1e-9)
    # at another image distance: the geometric blur at the worse end is exactly c at the needed stop
    d2 = d * (1 + rng.uniform(-2e-3, 2e-3, 300))
    N = f_number_needed(Dn, Dfar, f, d2, c)
    a = f / N

    def blur(D):
        dD = f * D / (D - f)
        return a * np.abs(d2 - dD) / dD
    np.testing.assert_allclose(np.maximum(blur(Dn), blur(Dfar)), c, rtol=1e-7)


def test_a_setting_out_of_focus_at_f8_holds_focus_stopped_down():
    """A tilted plate the recipe's f/8 cannot hold: without lens stops it fails focus; with the
    sim lens's the lens stops down to its first stop past f / a_max and focus holds, checked by
    the hyperfocal closed form; the stop before it would not hold the range."""
    T, A, B = _plate(40.0)
    f, c = CAM.focal_length_mm, CAM.c
    fn, ff = focus_margins(T, A, B, CAM)
    assert max(fn[0], ff[0]) > 0                                   # out of focus at f/8
    o = solve_optics(T, A, B, STOPPED)
    need, stop = float(o.f_number_min[0]), float(o.f_number[0])
    assert 8.0 < need <= stop and bool(o.in_focus[0])
    st = np.array(STOPPED.f_stops)
    k = int(np.flatnonzero(st == stop)[0])
    assert st[k - 1] < need                                        # the first stop that holds it
    fn, ff = focus_margins(T, A, B, STOPPED)
    assert fn[0] <= 0 and ff[0] <= 0
    Dn, Dfar = (float(v[0]) for v in depth_range(T, A, B))
    near, far = _dof_hyperfocal(float(o.focus_distance_mm[0]), f, stop, c)
    assert near <= Dn and Dfar <= far
    near, far = _dof_hyperfocal(float(o.focus_distance_mm[0]), f, st[k - 1], c)
    assert near > Dn or Dfar > far
    # a range the recipe's f/8 holds is not stopped down
    T2, A2, B2 = _plate(2.0)
    assert float(solve_optics(T2, A2, B2, STOPPED).f_number[0]) == 8.0


def test_a_lens_with_no_stop_that_holds_focus_is_out_of_focus_and_says_so():
    """The sim lens cut at f/11: the steep plate needs more, so focus fails at f/11 (the lens's
    narrowest), the margins say so, and the evaluate record names the stop and the reason."""
    from planner.constraints import stop_record
    short = {"focus": SIM_LENS["focus"], "aperture": [r for r in SIM_LENS["aperture"] if r[1] <= 11.0]}
    cam = with_lens_stops(CAM, short)
    T, A, B = _plate(75.0)
    o = solve_optics(T, A, B, cam)
    assert float(o.f_number_min[0]) > 11.0 and float(o.f_number[0]) == 11.0 and not bool(o.in_focus[0])
    fn, ff = focus_margins(T, A, B, cam)
    assert max(fn[0], ff[0]) > 0
    rec = stop_record(o, cam)
    assert rec["in_focus"] is False and rec["f_number"] == 11.0 and rec["lens_stops"] == [2.8, 11.0]
    assert "beyond the lens's narrowest stop f/11" in rec["reason"] and "out of focus" in rec["reason"]
    # and where no real image exists the stop is not invented
    assert float(lens_stop(np.nan, CAM)) == 8.0 and float(lens_stop(np.nan, cam)) == 8.0


def test_diffraction_sd_is_the_gaussian_fit_of_the_airy_pattern():
    """0.42 lambda N (the closed form) against a least-squares Gaussian fit of the Airy intensity
    (2 J1(x) / x)^2, x = pi r / (lambda N), sampled on a fine grid out to the third ring."""
    from scipy.optimize import minimize_scalar
    from scipy.special import j1

    lam, N, pitch = 550e-6, 16.0, 0.00345
    r = np.linspace(1e-9, 3.2 * lam * N, 4000)
    x = np.pi * r / (lam * N)
    airy = (2 * j1(x) / x) ** 2
    w = r                                                   # 2-D fit: area element r dr

    def cost(s):
        return float(np.sum(w * (airy - np.exp(-r * r / (2 * s * s))) ** 2))
    s_fit = minimize_scalar(cost, bounds=(0.1 * lam * N, lam * N), method="bounded").x
    assert diffraction_sd_px(N, pitch) * pitch == pytest.approx(s_fit, rel=0.02)
    assert lens_blur_sd_px(0.3, N, pitch) == pytest.approx(np.hypot(0.3, 0.42 * lam * N / pitch))


def test_the_budget_at_the_stop_is_larger_than_at_the_open_stop():
    """Where the edge is in focus (defocus 0 at f/8 already), stopping down buys nothing: the
    diffraction blur (and, at the cell's exposure, the lost light) make the edge model's sd
    larger at f/22 than at f/8. With the exposure raised to keep the image level (``peak``), the
    diffraction blur alone still makes it larger."""
    from planner.error_model.measurement_noise import edge_sigma_px
    from planner.model import MeasurementNoise

    noise = MeasurementNoise(model="edge", floor_px=0.0)
    pitch = 0.00345
    at = {N: lens_blur_sd_px(0.0, N, pitch) for N in (8.0, 22.0)}
    fixed = {N: float(edge_sigma_px(400.0, 0.3, at[N], N, noise)) for N in at}
    level = {N: float(edge_sigma_px(400.0, 0.3, at[N], N, noise, (N / 8.0) ** 2)) for N in at}
    assert fixed[22.0] > fixed[8.0] and level[22.0] > level[8.0]
    # without the diffraction term the level-kept sd would not grow: the blur is what grows it
    flat = {N: float(edge_sigma_px(400.0, 0.3, 0.0, N, noise, (N / 8.0) ** 2)) for N in at}
    assert flat[22.0] == pytest.approx(flat[8.0], rel=1e-9)


def test_the_planner_stops_down_only_when_the_recipe_lets_it(tmp_path, capsys):
    """planner.stop_down (default false): the stepped block on the sim cell plans every setting at
    the recipe's f/8 by default; with stop_down: true some setting is stopped down, and `viper plan`
    says from which stop (its focus and budget at the stop the lens is set to)."""
    import json
    import shutil
    from pathlib import Path

    import yaml

    from controller.cli.main import main

    root = Path(__file__).resolve().parents[2]
    cfg = tmp_path / "config"
    (cfg / "recipes").mkdir(parents=True)
    shutil.copytree(root / "config" / "parts", cfg / "parts")
    raw = yaml.safe_load((root / "config" / "recipes" / "stepped_block.yaml").read_text())
    cell = str(root / "config" / "cells" / "sim.yaml")
    got = {}
    for stop_down in (False, True):
        raw.setdefault("planner", {})["stop_down"] = stop_down
        rec = cfg / "recipes" / f"stepped_{stop_down}.yaml"
        rec.write_text(yaml.safe_dump(raw))
        assert main(["plan", str(rec), "--cell", cell, "--json", "-o", str(tmp_path / f"p{stop_down}.yaml")]) == 0
        got[stop_down] = json.loads(capsys.readouterr().out)["settings"]
    assert all(s["f_number"] == pytest.approx(8.0, rel=0.05) and not s.get("stopped_down_from") for s in got[False])
    down = [s for s in got[True] if s.get("stopped_down_from")]
    assert down and all(s["stopped_down_from"] == 8.0 and s["f_number"] > 8.0 * 1.05 for s in down)
