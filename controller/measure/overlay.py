"""The measurement overlay (``viper measure -o overlay.png``): the image with every fitted
edge and its endpoints, and a label per entity: its length in mm (and px) when measured,
its failure reason when not (never a bare FAILED).

Edges of a part meet at shared corners, so a label anchored at an endpoint lands on its
neighbours'. Each label is anchored at its edge's midpoint instead, offset along the edge's
normal, and placed greedily: the first candidate position (both sides of the edge, further
out, then at the edge's thirds) whose box lies inside the image and overlaps no label placed
before it (:func:`place_labels`, pure, tested on its own); if none is free, the one with the
least overlap.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FONT_SCALE = 0.45
PAD = 2                          # px around a label's box


@dataclass(frozen=True)
class Box:
    x0: float
    y0: float
    x1: float
    y1: float

    def overlap(self, o: "Box") -> float:
        w = min(self.x1, o.x1) - max(self.x0, o.x0)
        h = min(self.y1, o.y1) - max(self.y0, o.y0)
        return max(w, 0.0) * max(h, 0.0)


def _candidates(p1, p2, w: float, h: float):
    """Top-left corners to try for a w x h label beside the segment p1-p2."""
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    d = p2 - p1
    n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) or 1.0)
    clear = abs(n[0]) * w / 2 + abs(n[1]) * h / 2 + 3.0     # the box's centre distance that clears the edge
    for t in (0.5, 1 / 3, 2 / 3, 0.2, 0.8):
        at = p1 + t * d
        for dist in (clear, clear + h, clear + 2 * h, clear + 3 * h):
            for side in (1.0, -1.0):
                c = at + side * dist * n                        # the label's centre
                yield c[0] - w / 2, c[1] - h / 2


def place_labels(segments, sizes, shape) -> list[Box]:
    """Boxes for labels of ``sizes`` (w, h) beside ``segments`` ((p1, p2) in px), inside an
    image of ``shape`` (rows, cols), without overlapping one another where possible."""
    rows, cols = shape[:2]
    placed: list[Box] = []
    for (p1, p2), (w, h) in zip(segments, sizes):
        best, best_cost = None, math.inf
        for x, y in _candidates(p1, p2, w + 2 * PAD, h + 2 * PAD):
            x = min(max(x, 0.0), max(cols - w - 2 * PAD, 0.0))      # kept inside the image
            y = min(max(y, 0.0), max(rows - h - 2 * PAD, 0.0))
            box = Box(x, y, x + w + 2 * PAD, y + h + 2 * PAD)
            cost = sum(box.overlap(b) for b in placed)
            if cost < best_cost:
                best, best_cost = box, cost
            if cost == 0:
                break
        assert best is not None
        placed.append(best)
    return placed


def label_text(name: str, m) -> str:
    if m.ok:
        return f"{name} {m.length_mm:.3f} mm ({m.length_px:.1f} px)"
    reason = (m.reason or "no reason given").strip()
    return f"{name}: {reason[:70] + '...' if len(reason) > 70 else reason}"


def draw_overlay(image, results, targets, edge_colours: dict | None = None):
    """The overlay as a BGR uint8 array (measured edges green, failed ones red with the reason);
    ``edge_colours``: entity name -> BGR for its edge and label instead (e.g. the HMI's amber for a
    look the rule left undecided)."""
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8:
        top = float(img.max()) or 1.0
        img = np.clip(img.astype(float) * (255.0 / top), 0, 255).astype(np.uint8)
    out = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img.copy()
    sh = 4                                  # sub-pixel drawing: coordinates x 16

    def pt(p):
        return (int(round(p[0] * (1 << sh))), int(round(p[1] * (1 << sh))))

    segs: list[tuple] = []
    texts: list[str] = []
    colours: list[tuple[int, int, int]] = []
    for t in targets:
        m = results[t.name]
        ok = m.ok
        p1, p2 = (m.quality["p1_px"], m.quality["p2_px"]) if ok else (t.p1_px, t.p2_px)
        col = (edge_colours or {}).get(t.name) or ((0, 200, 0) if ok else (0, 0, 255))
        finite = all(np.isfinite(p1)) and all(np.isfinite(p2))
        if finite:
            cv2.line(out, pt(p1), pt(p2), col, 1, cv2.LINE_AA, sh)
            if ok:
                for p in (p1, p2):
                    cv2.circle(out, pt(p), 4 << sh, (0, 200, 255), 1, cv2.LINE_AA, sh)
        else:                               # nowhere to anchor: list it in the top-left corner
            p1 = p2 = (4.0, 14.0 * (len(segs) + 1))
        segs.append((p1, p2))
        texts.append(label_text(t.name, m))
        colours.append(col)
    sizes = []
    for text in texts:
        (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, FONT_SCALE, 1)
        sizes.append((w, h + base))
    for box, text, col in zip(place_labels(segs, sizes, out.shape), texts, colours):
        x0, y0, x1, y1 = (int(round(v)) for v in (box.x0, box.y0, box.x1, box.y1))
        cv2.rectangle(out, (x0, y0), (x1, y1), (0, 0, 0), -1)           # legible on any background
        cv2.putText(out, text, (x0 + PAD, y1 - PAD - 3), cv2.FONT_HERSHEY_SIMPLEX, FONT_SCALE, col, 1,
                    cv2.LINE_AA)
    return out
