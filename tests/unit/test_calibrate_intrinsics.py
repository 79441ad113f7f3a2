"""Camera intrinsics from ChArUco images (controller/calibrate/intrinsics.py), checked against
simulated images of a known camera (sim/charuco_views.py): the truth recovered within the
calibration's own reported sd, the reported sd honest over repeated calibrations with new
noise and poses, and every refusal with its reason."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from common.charuco import load_target, target_from_dict
from common.errors import ConfigError
from controller.calibrate.intrinsics import CalibrationRefused, Limits, calibrate_intrinsics
from controller.cli.main import main
from sim.charuco_views import camera_matrix, render_views

TARGET = "config/targets/charuco_9x7_10mm.yaml"
SIZE = (512, 480)
K = camera_matrix(25.0, (0.01, 0.013), SIZE, (3.0, -2.0))     # the simulated cell's camera, offset
DIST = np.array([-0.3, 0.5, 0.0005, -0.0003, 0.0])


@pytest.fixture(scope="module")
def target():
    return load_target(TARGET)


def _images(target, n, seed, **kw):
    return [(v.name, v.image) for v in render_views(target, K, DIST, SIZE, n, seed=seed, **kw)]


def _z(res) -> dict[str, float]:
    truth = dict(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], k1=DIST[0], p1=DIST[2], p2=DIST[3])
    got = dict(fx=res.camera_matrix[0, 0], fy=res.camera_matrix[1, 1], cx=res.camera_matrix[0, 2],
               cy=res.camera_matrix[1, 2], k1=res.distortion[0], p1=res.distortion[2], p2=res.distortion[3])
    return {k: (got[k] - truth[k]) / res.sd[k] for k in truth}


def test_the_truth_is_recovered_within_the_reported_sd_and_the_sd_is_honest(target):
    """10 calibrations (new poses and noise each): every parameter within 4 of its reported sd
    of the truth, and the reported sd not a flattering figure (RMS of the z-scores below 2) nor
    a padded one beyond what OpenCV's Jacobian estimate gives (see the measured figures)."""
    zs = []
    for seed in range(10):
        res = calibrate_intrinsics(_images(target, 10, seed), target)
        assert res.rms_px < 0.3 and res.coverage >= 0.6 and len(res.views) >= 8
        z = _z(res)
        assert all(abs(v) < 4 for v in z.values()), (seed, z)
        zs.append(list(z.values()))
    rms = np.sqrt(np.mean(np.square(zs), axis=0))          # fx fy cx cy k1 p1 p2
    # measured: 0.80 0.75 0.66 0.70 0.57 0.58 0.43 -- OpenCV's Jacobian sd is honest to
    # conservative (up to ~2x on the distortion terms), never flattering
    assert np.all((rms[:4] > 0.5) & (rms[:4] < 2.0)), rms
    assert np.all((rms[4:] > 0.3) & (rms[4:] < 2.0)), rms


def test_the_record_carries_its_provenance(target):
    imgs = _images(target, 9, 11)
    res = calibrate_intrinsics(imgs, target)
    rec = res.record(imgs, when="2026-12-24T12:00:00+00:00")
    assert rec["intrinsics"]["width_px"] == 512 and len(rec["intrinsics"]["distortion"]) == 5
    prov = rec["provenance"]
    assert prov["date"] == "2026-12-24T12:00:00+00:00" and prov["target"]["name"] == "charuco_9x7_10mm"
    assert [v["name"] for v in prov["views"]] == [n for n, _ in imgs] and all(v["sha256_16"] for v in prov["views"])
    assert set(rec["sd"]) >= {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"}


def test_refusals_name_the_reason(target):
    imgs = _images(target, 9, 3)
    with pytest.raises(CalibrationRefused, match=r"3 usable views of the target \(need >= 8\)"):
        calibrate_intrinsics(imgs[:3], target)
    blank = [(f"blank_{i}", np.full((480, 512), 120, np.uint8)) for i in range(9)]
    with pytest.raises(CalibrationRefused) as exc:
        calibrate_intrinsics(blank, target)
    assert all("0 target corners found" in why for _, why in exc.value.dropped) and len(exc.value.dropped) == 9
    with pytest.raises(CalibrationRefused, match=r"odd.png: image size 640 x 480 px differs from the first"):
        calibrate_intrinsics(imgs + [("odd.png", np.zeros((480, 640), np.uint8))], target)
    centred = _images(target, 9, 4, fill=(0.4, 0.45), centre_box=(0.45, 0.55, 0.45, 0.55), max_tilt_deg=25)
    with pytest.raises(CalibrationRefused, match=r"the target covers \d+ % of the image"):
        calibrate_intrinsics(centred, target)
    with pytest.raises(CalibrationRefused, match=r"reprojection RMS .* above the limit 0.01 px"):
        calibrate_intrinsics(imgs, target, limits=Limits(max_rms_px=0.01))
    # a target file that is not the printed target: nothing detected as a board of that size
    other = target_from_dict({"name": "other", "squares_x": 5, "squares_y": 4, "square_mm": 10, "marker_mm": 7.5,
                              "dictionary": "4X4_50"}, "other.yaml")
    with pytest.raises(CalibrationRefused, match="usable views"):
        calibrate_intrinsics(imgs, other)


def test_bad_target_files_name_the_field(tmp_path):
    for doc, field in (({"name": "t", "squares_x": 9, "squares_y": 7, "square_mm": 10, "marker_mm": 12}, "marker_mm"),
                       ({"name": "t", "squares_x": 30, "squares_y": 30, "square_mm": 10, "marker_mm": 7,
                         "dictionary": "4X4_50"}, "dictionary"),
                       ({"name": "t", "squares_x": 9, "squares_y": 7, "square_mm": 10, "marker_mm": 7, "dict": 1},
                        "dict")):
        p = tmp_path / "t.yaml"
        p.write_text(yaml.safe_dump(doc))
        with pytest.raises(ConfigError) as exc:
            load_target(p)
        assert exc.value.file == str(p) and exc.value.field == field


def test_the_commands_as_a_commissioning_technician_runs_them(tmp_path, capsys):
    imgs = tmp_path / "imgs"
    assert main(["sim", "charuco", "--target", TARGET, "-o", str(imgs), "--views", "9", "--seed", "5"]) == 0
    out = tmp_path / "cal.yaml"
    assert main(["calibrate", "intrinsics", str(imgs), "--target", TARGET, "-o", str(out)]) == 0
    cal = yaml.safe_load(out.read_text())["camera_calibration"]
    truth = yaml.safe_load((imgs / "truth.yaml").read_text())
    assert abs(cal["intrinsics"]["fx_px"] - truth["camera_matrix"][0][0]) < 4 * cal["sd"]["fx"]
    assert "reprojection RMS" in capsys.readouterr().out
    # refused: nothing written, exit 2, the reason on one line
    out2 = tmp_path / "cal2.yaml"
    few = sorted(imgs.glob("*.png"))[:4]
    code = main(["calibrate", "intrinsics", *map(str, few), "--target", TARGET, "-o", str(out2)])
    err = capsys.readouterr().err
    assert code == 2 and not out2.exists() and "calibration refused: 4 usable views" in err and "Traceback" not in err
    assert main(["calibrate", "intrinsics", str(tmp_path / "nope"), "--target", TARGET]) == 2
    assert main(["calibrate", "target", TARGET, "-o", str(tmp_path / "t.png")]) == 0
    assert (tmp_path / "t.png").stat().st_size > 1000
