"""How far an entity is found from its prediction, and what that does to its length in mm.

The length in mm back-projects both measured endpoints at the planned pose onto the CAD line
(controller/measure/edges.py). When the part (or the camera) is not where the planned pose
puts it, the image of the entity is displaced from its prediction, and the rays of the
measured points meet the CAD line where the planned pose, not the real one, says: a
foreshortened line then reads the displacement as length. A part displaced by 6 px in the
image measured ok with lengths up to 0.29 mm off (issue 19). ``offset_check`` takes the mean
displacement of the two endpoints from their predictions (the entity's rigid image offset),
and the length in mm of the endpoints moved back by it (what the planned pose reads if the
displacement is an image shift: the first-order estimate of the error it causes; on an
oblique rectangle 6 px off it says 0.326 mm where the error is 0.325). A mean offset beyond
``MeasureOptions.max_offset_px`` (4 px, the search range) whose estimated error exceeds
``max_offset_length_mm`` (0.05 mm; without mm, the offset alone) fails the measurement with
both figures. Within them the planner's robot-error budget is what covers the pose error:
twice the recipes' robot error puts the pocket block's floor_right 5.5 px off at 0.026 mm.
"""
from __future__ import annotations

import math

import numpy as np


def offset_check(pred1, pred2, p1, p2, length_mm, back_project, max_offset_px: float,
                 max_offset_length_mm: float):
    """(quality entries, reason or None). pred1, pred2, p1, p2 (2,) px; length_mm: the
    measured length in mm (nan when there is none); back_project(uv) -> (X (3,) | None, d),
    the planned pose's back-projection onto the CAD line (None: no mm)."""
    off = 0.5 * ((np.asarray(p1, float) - pred1) + (np.asarray(p2, float) - pred2))
    off_px = float(np.hypot(*off))
    q: dict = {"offset_px": [float(off[0]), float(off[1])]}
    d_mm = math.nan
    if back_project is not None and math.isfinite(length_mm):
        X1, _ = back_project(np.asarray(p1, float) - off)
        X2, _ = back_project(np.asarray(p2, float) - off)
        if X1 is not None and X2 is not None:
            d_mm = abs(length_mm - float(np.linalg.norm(X2 - X1)))
            q["offset_length_mm"] = d_mm
    if off_px <= max_offset_px or (math.isfinite(d_mm) and d_mm <= max_offset_length_mm):
        return q, None
    mm = (f"; its length in mm at the planned pose may be off by ~{d_mm:.3f} mm (limit {max_offset_length_mm:g})"
          if math.isfinite(d_mm) else "")
    return q, (f"found {off_px:.1f} px from its prediction (limit {max_offset_px:g} px): the part is "
               f"not where the planned pose puts it{mm}")
