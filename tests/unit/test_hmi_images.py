"""The page's drawings (controller/hmi/images.py): each look drawn by controller/measure/overlay.py
in the colour of its decision, with its mm value or reason; the live images follow the
document stream (a descriptor's frame, the events' looks)."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from controller.hmi.images import LastImages, draw_looks, look_label, stored_images
from controller.measure.targets import EdgeTarget


def _look(entity, y, decision, *, mm=100.0, p=0.5, reason=None, measured=True):
    q = {"p1_px": [20.0, float(y)], "p2_px": [280.0, float(y)]} if measured else {}
    return {"entity": entity, "decision": decision, "length_mm": mm if measured else math.nan,
            "length_px": 260.0 if measured else math.nan, "p_conform": p, "reason": reason, "quality": q,
            "setting_index": 0, "attempt": 0}


LOOKS = [_look("acc", 40, "accept", p=0.999), _look("rej", 100, "reject", mm=101.234, p=0.012),
         _look("und", 160, "undecided", mm=100.4, p=0.8),
         _look("bad", 220, "failed", reason="no adjacent edge found for a corner", measured=False)]


def _colour_on(img, y, x=60):
    """The strongest-coloured pixel of column x within 1 px of row y (BGR, int)."""
    col = img[y - 1:y + 2, x].astype(int)
    return col[np.argmax(col.max(axis=1) - col.min(axis=1))]


def test_each_decision_has_its_colour_and_its_text():
    img = np.full((260, 300), 60, np.uint8)
    predicted = [EdgeTarget("bad", (20.0, 220.0), (280.0, 220.0))]       # where the failed edge should be
    out = draw_looks(img, LOOKS, predicted)
    assert out.shape == (260, 300, 3) and out.dtype == np.uint8
    b, g, r = _colour_on(out, 40)
    assert g > 150 and r < 60 and b < 60                                 # accept: green
    b, g, r = _colour_on(out, 100)
    assert r > 200 and g < 60 and b < 60                                 # reject: red
    b, g, r = _colour_on(out, 160)
    assert r > 200 and 120 < g < 200 and b < 60                          # undecided: amber
    b, g, r = _colour_on(out, 220)
    assert r > 200 and g < 60                                            # failed: red, at the predicted edge
    assert abs(int(out[10, 150].max()) - 60) <= 2 or out[10, 150].tolist() == [0, 0, 0]   # no stray drawing
    assert look_label(LOOKS[1])[0].reason == "rejected 101.234 mm, P(conform) 0.012"
    assert look_label(LOOKS[2])[0].reason == "undecided 100.400 mm, P(conform) 0.800"
    assert look_label(LOOKS[3])[0].reason == "no adjacent edge found for a corner"
    res, seg = look_label(LOOKS[0])
    assert res.ok and res.length_mm == 100.0 and seg == ((20.0, 40.0), (280.0, 40.0))


def test_an_undecided_look_is_amber_edge_and_label_and_nothing_red():
    img = np.full((260, 300), 60, np.uint8)
    out = draw_looks(img, [LOOKS[2]], []).astype(int)
    b, g, r = out[..., 0], out[..., 1], out[..., 2]
    red = (r > 200) & (g < 60)
    amber = (r > 200) & (g > 120) & (g < 200) & (b < 60)
    assert not red.any()                                                 # the label is not red
    assert amber[150:170].sum() > 100 and amber[:150].sum() + amber[170:].sum() > 30   # edge, and label text


def test_a_failed_look_with_nowhere_to_draw_is_still_labelled():
    img = np.full((120, 300), 60, np.uint8)
    out = draw_looks(img, [LOOKS[3]], [])                  # no prediction: draw_overlay lists it top-left
    assert (out[:30, :150] != 60).any() and (out[60:, :] == 60).all()


def _doc(kind, **f):
    return {"type": kind, "uid": f.pop("uid", kind), **f}


def test_last_images_follow_the_document_stream():
    live = LastImages()
    frame = np.full((260, 300), 60, np.uint8)
    live(_doc("start", part_id="P7"))
    assert live.describe() == [] and live.jpeg(0) is None
    live(_doc("descriptor", uid="d0", setting_index=0, attempt=0, frame=frame))
    first = live.describe()
    assert first == [{"setting": 0, "version": first[0]["version"], "part_id": "P7", "attempt": 0, "looks": 0}]
    live(_doc("event", descriptor="d0", data=LOOKS[0]))
    live(_doc("event", descriptor="unknown", data=LOOKS[1]))           # another acquisition's look: not here
    now = live.describe()[0]
    assert now["looks"] == 1 and now["version"] > first[0]["version"]
    data = live.jpeg(0)
    assert data is live.jpeg(0)                                         # drawn once per version
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    b, g, r = _colour_on(img, 40)
    assert g > 120 and r < 90                                           # the accepted look, green (JPEG)
    live(_doc("descriptor", uid="d1", setting_index=0, attempt=1, frame=frame))   # a re-measure replaces it
    assert live.describe()[0]["attempt"] == 1 and live.describe()[0]["looks"] == 0
    live.set_geometry(None)                                             # a new selection: nothing shown
    assert live.describe() == []


def test_stored_images_one_per_acquisition():
    looks = [{**_look("a", 1, "accept"), "image_ref": "part1/s0_0.pgm"},
             {**_look("b", 1, "reject"), "image_ref": "part1/s0_0.pgm"},
             {**_look("c", 1, "accept"), "setting_index": 1, "image_ref": None}]
    assert stored_images(looks) == [{"setting": 0, "attempt": 0, "entities": ["a", "b"]}]


@pytest.mark.parametrize("decision", ["reject", "undecided"])
def test_a_look_without_endpoints_is_labelled_with_its_reason(decision):
    look = {**_look("x", 10, decision, reason="edge response too weak"), "quality": {}}
    res, seg = look_label(look)
    assert seg is None and not res.ok and res.reason == "edge response too weak"


def test_a_frame_that_cannot_be_drawn_is_a_500_naming_it_and_the_run_goes_on(tmp_path):
    from fastapi.testclient import TestClient

    from controller.cli.defaults import cell_path
    from controller.hmi.app import create_app
    from controller.hmi.audit import AuditLog
    from controller.hmi.station import Station
    from controller.hmi.users import Users

    users = Users(tmp_path / "users.json")
    users.add("erik", "engineer", "engineer-pw-1")
    station = Station(cell_path(None), str(tmp_path / "viper.db"))
    station.start()
    app = create_app(station, users, AuditLog(tmp_path / "audit.jsonl"), tmp_path)
    try:
        station.images(_doc("descriptor", uid="d0", setting_index=0, attempt=0, frame=np.zeros((4, 4, 7))))
        station.images(_doc("event", descriptor="d0", data=LOOKS[0]))
        with TestClient(app, base_url="http://127.0.0.1") as client:
            assert client.post("/api/login", json={"user": "erik", "password": "engineer-pw-1"}).status_code == 200
            r = client.get("/api/images/live/0.jpg")
            assert r.status_code == 500 and r.json()["detail"].startswith("cannot draw the image of setting 0: ")
            assert client.get("/api/state").json()["state"] == "Stopped"
    finally:
        app.state.parts_reader.close()
        station.close()
