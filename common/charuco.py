"""The ChArUco calibration target: its geometry, read from a target file
(config/targets/*.yaml), and the OpenCV board made from it.

A target file::

    name: charuco_9x7_10mm
    squares_x: 9          # chessboard squares across (>= 3)
    squares_y: 7          # and down
    square_mm: 10.0       # side of one square, as printed and measured
    marker_mm: 7.5        # side of the ArUco marker inside a white square (< square_mm)
    dictionary: 5X5_100   # ArUco dictionary (cv2.aruco.DICT_<name>)

Print it with ``viper calibrate target FILE -o target.png`` at the stated size and measure a
printed square: the calibration's scale is only as good as ``square_mm``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from pydantic import Field, model_validator

from common.errors import ConfigError
from common.schema import ConfigModel, Integer, Number, problem, validate
from common.yamlio import load_config_file

Dictionary = Literal["4X4_50", "4X4_100", "4X4_250", "4X4_1000", "5X5_50", "5X5_100", "5X5_250", "5X5_1000",
                     "6X6_50", "6X6_100", "6X6_250", "6X6_1000"]


class TargetModel(ConfigModel):
    name: str = Field(min_length=1)
    squares_x: Integer = Field(ge=3, le=100)
    squares_y: Integer = Field(ge=3, le=100)
    square_mm: Number = Field(gt=0)
    marker_mm: Number = Field(gt=0)
    dictionary: Dictionary = "5X5_100"
    description: str = ""

    @model_validator(mode="after")
    def _fits(self) -> "TargetModel":
        if self.marker_mm >= self.square_mm:
            raise problem("marker_mm", f"{self.marker_mm:g} mm must be smaller than square_mm ({self.square_mm:g} mm)")
        markers = self.squares_x * self.squares_y // 2
        size = int(self.dictionary.split("_")[1])
        if markers > size:
            raise problem("dictionary", f"{self.dictionary} has {size} markers; a {self.squares_x} x "
                                        f"{self.squares_y} board needs {markers}")
        return self


@dataclass(frozen=True)
class Target:
    """A ChArUco target (see the module doc). Board frame: origin at the board's outer
    corner, x along squares_x, y along squares_y, z out of the board's back (OpenCV's)."""

    name: str
    squares_x: int
    squares_y: int
    square_mm: float
    marker_mm: float
    dictionary: str
    source: str = ""

    def board(self) -> Any:
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, "DICT_" + self.dictionary))
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_mm, self.marker_mm, d)

    @property
    def size_mm(self) -> tuple[float, float]:
        return self.squares_x * self.square_mm, self.squares_y * self.square_mm

    @property
    def n_corners(self) -> int:
        return (self.squares_x - 1) * (self.squares_y - 1)

    def image(self, px_per_mm: float, margin_mm: float = 0.0) -> np.ndarray:
        """The board as an 8-bit image at ``px_per_mm`` (no margin by default: pixel (0, 0) is
        the board's corner)."""
        w, h = self.size_mm
        m = int(round(margin_mm * px_per_mm))
        size = (int(round(w * px_per_mm)) + 2 * m, int(round(h * px_per_mm)) + 2 * m)
        img: np.ndarray = self.board().generateImage(size, marginSize=m, borderBits=1)
        return img

    def record(self) -> dict[str, Any]:
        return {"name": self.name, "squares_x": self.squares_x, "squares_y": self.squares_y,
                "square_mm": self.square_mm, "marker_mm": self.marker_mm, "dictionary": self.dictionary}


def target_from_dict(doc: Any, file: str) -> Target:
    """A target from a parsed document; ConfigError (the first problem) naming file and field."""
    m, errors = validate(TargetModel, doc, file)
    if errors:
        raise errors[0]
    assert m is not None
    return Target(m.name, m.squares_x, m.squares_y, float(m.square_mm), float(m.marker_mm), m.dictionary, file)


def load_target(path: str | Path) -> Target:
    """Read a target file; ConfigError naming the file, the field and the reason."""
    doc = load_config_file(path)
    if not isinstance(doc, dict):
        raise ConfigError(str(path), "(top level)", f"must be a mapping, got {type(doc).__name__}")
    return target_from_dict(doc, str(path))
