"""The measurement overlay (controller/measure/overlay.py): labels beside their edges that do
not overlap at shared corners, lengths in mm, the failure reason instead of a bare FAILED."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from controller.measure.overlay import label_text, place_labels
from controller.measure.records import EntityMeasurement


def test_labels_of_edges_meeting_at_one_corner_do_not_overlap():
    corner = (200.0, 200.0)
    segs = [(corner, (400.0, 200.0)), (corner, (200.0, 30.0)), (corner, (350.0, 350.0)),
            (corner, (60.0, 300.0))]
    sizes = [(150, 14)] * len(segs)
    boxes = place_labels(segs, sizes, (480, 640))
    for i, a in enumerate(boxes):
        assert 0 <= a.x0 and a.x1 <= 640 and 0 <= a.y0 and a.y1 <= 480        # inside the image
        for b in boxes[i + 1:]:
            assert a.overlap(b) == 0, (a, b)
    for (p1, p2), b in zip(segs, boxes):                  # beside its edge, not on it
        mid = (np.asarray(p1) + np.asarray(p2)) / 2
        assert not (b.x0 <= mid[0] <= b.x1 and b.y0 <= mid[1] <= b.y1)
    # the old placement (every label at its edge's first endpoint) put all four on one spot
    assert len({(round(b.x0), round(b.y0)) for b in boxes}) == 4


def test_labels_say_mm_and_the_reason():
    ok = EntityMeasurement(True, 412.345, 60.0123, {"p1_px": [1, 2], "p2_px": [3, 4]})
    bad = EntityMeasurement.failed("no adjacent edge found for a corner", entity="rim")
    assert label_text("rim", ok) == "rim 60.012 mm (412.3 px)"
    assert label_text("rim", bad) == "rim: no adjacent edge found for a corner"
    assert "FAILED" not in label_text("rim", bad)
    assert label_text("rim", EntityMeasurement(False)) == "rim: no reason given"


def test_the_overlay_draws_each_label_in_its_colour():
    from controller.measure.overlay import draw_overlay

    img = np.full((240, 320), 90, np.uint8)
    t = [SimpleNamespace(name="a", p1_px=(100.0, 120.0), p2_px=(250.0, 120.0)),
         SimpleNamespace(name="b", p1_px=(100.0, 120.0), p2_px=(100.0, 20.0))]
    res = {"a": EntityMeasurement(True, 150.0, 30.0, {"p1_px": [100.0, 120.0], "p2_px": [250.0, 120.0]}),
           "b": EntityMeasurement.failed("edge contrast too low", entity="b")}
    out = draw_overlay(img, res, t)
    assert out.shape == (240, 320, 3)
    green = (out[..., 1] > 150) & (out[..., 2] < 80)
    red = (out[..., 2] > 200) & (out[..., 1] < 80)
    assert green.sum() > 50 and red.sum() > 50
