"""The recipe's ``structured_light:`` section as pydantic models (common/schema.py): the one
description of its keys, types, ranges and the rules that need no mesh.

planner/structured_light/config.py validates the section with :class:`Section` (every
problem in one pass), loads the mesh, checks what needs the mesh (face indices in range, a
selection or a region that holds no face) and builds :class:`StructuredLightConfig`.
docs/structured_light.md describes the format.
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from common.schema import ConfigModel, Integer, Maybe, Number, Problems, Vector, problem

Positive = Annotated[Number, Field(gt=0)]
Kd = Annotated[Number, Field(gt=0, le=1)]                  # a diffuse coefficient: 1 = fully diffuse
FaceIds = Annotated[list[Annotated[Integer, Field(ge=0)]], Field(min_length=1)]
NumberList = Annotated[tuple[Positive, ...], Field(min_length=1)]
MAX_GRID_POINTS = 200_000


def _nonzero(field: str, v: tuple[float, float, float]) -> None:
    if np.linalg.norm(v) < 1e-12:
        raise problem(field, "direction must not be zero")


class Cone(ConfigModel):
    """Faces whose normal is within ``half_angle_deg`` of ``axis``."""
    axis: Vector(3)                                            # type: ignore[valid-type]
    half_angle_deg: Number = Field(ge=0, le=180)

    @model_validator(mode="after")
    def _axis(self) -> Cone:
        _nonzero("axis", self.axis)
        return self


class Surfaces(ConfigModel):
    select: Literal["all", "normal_cone", "faces"]
    axis: Maybe[Vector(3)] = None                              # type: ignore[valid-type]
    half_angle_deg: Maybe[Number] = Field(default=None, ge=0, le=180)
    faces: Maybe[FaceIds] = None
    exclude_faces: Maybe[FaceIds] = None

    @model_validator(mode="after")
    def _select(self) -> Surfaces:
        p = Problems()
        need = {"normal_cone": ("axis", "half_angle_deg"), "faces": ("faces",)}.get(self.select, ())
        for k in need:
            if getattr(self, k) is None:
                p.add(k, f"missing (select: {self.select} needs it)")
        p.raise_if_any()
        if self.select == "normal_cone" and self.axis is not None:
            _nonzero("axis", self.axis)
        return self


class Box(ConfigModel):
    min: Vector(3)                                             # type: ignore[valid-type]
    max: Vector(3)                                             # type: ignore[valid-type]

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        if any(hi < lo for lo, hi in zip(self.min, self.max)):
            raise problem("", "max must be >= min on every axis")
        return self


class Region(ConfigModel):
    name: Maybe[str] = None
    kd: Kd
    box_mm: Maybe[Box] = None
    faces: Maybe[FaceIds] = None
    normal_cone: Maybe[Cone] = None

    @model_validator(mode="after")
    def _one_shape(self) -> Region:
        if sum(s is not None for s in (self.box_mm, self.faces, self.normal_cone)) != 1:
            raise problem("", "give exactly one of box_mm, faces, normal_cone")
        return self


class Diffuse(ConfigModel):
    default: Kd = 1.0
    regions: list[Region] = []


class Camera(ConfigModel):
    name: Maybe[str] = None
    baseline_mm: Positive
    twist_offset_deg: Number = Field(ge=-360, le=360)


class Sensor(ConfigModel):
    standoff_mm: Positive
    cameras: list[Camera] = Field(min_length=1)
    k_c: Positive = 1.0
    depth_of_field_mm: Positive = math.inf                     # the defaults: no limit
    max_magnification_error_pct: Positive = math.inf
    min_sensitivity: Number = Field(default=0.0, ge=0)
    min_triangulation_deg: Number = Field(default=0.0, ge=0, le=89)


class Existing(ConfigModel):
    elevation_deg: Number = Field(ge=-90, le=90)
    azimuth_deg: Number = Field(ge=-360, le=360)
    twist_deg: Number = Field(default=0.0, ge=-360, le=360)


class Refine(ConfigModel):
    perturbations: Integer = Field(default=8, ge=0)
    perturbation_deg: Number = Field(default=10.0, gt=0, le=90)
    seed: Integer = Field(default=0, ge=0)


class Grid(ConfigModel):
    half_width_deg: Number = Field(default=6.0, ge=0, le=45)
    step_deg: Number = Field(default=2.0, gt=0, le=45)
    standoffs_mm: NumberList = ()
    baseline_scales: NumberList = (1.0,)

    @model_validator(mode="after")
    def _size(self) -> Grid:
        n = (2 * int(self.half_width_deg / self.step_deg + 1e-9) + 1) ** 3 \
            * max(1, len(self.standoffs_mm)) * len(self.baseline_scales)
        if n > MAX_GRID_POINTS:
            raise problem("", f"{n} grid points: too many (limit {MAX_GRID_POINTS}); widen step_deg or "
                              "narrow the lists")
        return self


def _all(v: Any) -> Any:
    return {"select": "all"} if v == "all" else v


class Section(ConfigModel):
    """``structured_light:``; ``surfaces`` absent, empty or ``all``: every face; ``diffuse``
    absent or empty: kd 1 everywhere."""
    surfaces: Annotated[Surfaces | None, BeforeValidator(_all)] = None
    diffuse: Diffuse | None = None
    sensor: Sensor
    existing: Existing
    refine: Refine = Refine()
    grid: Grid = Grid()
