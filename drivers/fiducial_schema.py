"""The cell config's ``fiducials:`` section (issue 17 item 5, docs/commissioning.md section 8):
square ArUco markers fixed on the fixture, seen in the same images as the part's entities, whose
corners give each image's camera pose by PnP (controller/measure/fiducial_pose.py).

    fiducials:
      dictionary: DICT_4X4_50     # the ArUco dictionary the markers are printed from
      markers:                    # each: its id in the dictionary, its printed side (the black
                                  # square, mm) and its pose in the part frame (x y z mm, rotation
                                  # vector): origin at the marker's centre, x to the right of the
                                  # printed image, y up, z out of the printed face
        - {id: 0, size_mm: 20, pose: [-30, -30, 0, 0, 0, 0]}
      min_corners: 8              # optional: corners each setting must see (planner) and an image
                                  # must show (measurement); at least 4 (PnP), default 8
      on_too_few: fail            # optional: an image with fewer -> fail (the setting's entities
                                  # fail: the part is re-measured or rejected; default) or
                                  # reported_pose (back-project with the arm's pose, flagged)
      corner_sd_px: 0.15          # optional: the corner noise the planner predicts the PnP with

The marker frame is OpenCV's (cv2.aruco: corners top-left, top-right, bottom-right, bottom-left at
(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2)). A marker lying face up on the fixture in the
part's x-y plane has the rotation (0, 0, 0).
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from common.schema import ConfigModel, Integer, Number, Problems, Text, Vector

# the predefined cv2.aruco dictionaries and their sizes (ids 0 .. size - 1)
DICTIONARIES = {f"DICT_{b}X{b}_{n}": n for b in (4, 5, 6, 7) for n in (50, 100, 250, 1000)}
DICTIONARIES["DICT_ARUCO_ORIGINAL"] = 1024
MAX_MARKER_MM = 1000.0


class MarkerModel(ConfigModel):
    id: Integer = Field(ge=0)
    size_mm: Number = Field(gt=0, le=MAX_MARKER_MM)
    pose: Vector(6)                             # type: ignore[valid-type]


class FiducialsModel(ConfigModel):
    dictionary: Text = "DICT_4X4_50"
    markers: list[MarkerModel] = Field(min_length=1)
    min_corners: Integer = Field(default=8, ge=4)
    on_too_few: Literal["fail", "reported_pose"] = "fail"
    corner_sd_px: Number = Field(default=0.15, gt=0, le=10.0)

    @model_validator(mode="after")
    def _ids(self) -> FiducialsModel:
        p = Problems()
        size = DICTIONARIES.get(self.dictionary)
        if size is None:
            p.add("dictionary", f"unknown ArUco dictionary {self.dictionary!r} (one of DICT_4X4_50 ... "
                  f"DICT_7X7_1000, DICT_ARUCO_ORIGINAL)")
        seen: set[int] = set()
        for k, m in enumerate(self.markers):
            if size is not None and m.id >= size:
                p.add(f"markers[{k}].id", f"id {m.id} is not in {self.dictionary} (ids 0 to {size - 1})")
            if m.id in seen:
                p.add(f"markers[{k}].id", f"id {m.id} is used by another marker: each marker must be unique")
            seen.add(m.id)
        p.raise_if_any()
        return self
