"""The cell config's ``collision:`` section (docs/motion.md): the collision model the planner
checks every setting and move against (planner/collision/).

    collision:
      robot_model: ur5e           # the link geometry: ur3e | ur5e | ur10e | ur16e
      clearance_mm: 5.0           # every link and the camera body keep this from the table,
                                  # the fixture boxes and the part (>= 0, within the workspace)
      table_z_mm: 0.0             # the table top in the base frame (null: no table)
      fixtures:                   # boxes: name, size (x y z mm), centre pose (x y z mm, rotation vector)
        - {name: post, size_mm: [40, 40, 300], pose: [200, -300, 150, 0, 0, 0]}
      camera_cable:               # optional: the camera cable's bend where it leaves the camera
        exit_mm: [0, 30, 20]      #   the connector, in the tool (flange) frame
        direction: [0, 1, 0]      #   the cable leaves along this ...
        bend_toward: [0, 0, -1]   #   ... and bends, at its minimum bend radius, toward this
        bend_radius_mm: 50.0
        diameter_mm: 8.0

The planner checks the clearance against the arm's reach (planner/collision/model.py).
"""
from __future__ import annotations

from pydantic import Field, model_validator

from common.schema import ConfigModel, Maybe, Number, Text, Vector, problem

# The models planner/collision/links.py has link geometry for.
ROBOT_MODELS = ("ur3e", "ur5e", "ur10e", "ur16e")
MAX_CLEARANCE_MM = 2000.0          # beyond any UR's workspace (UR16e/UR10e reach 1300 mm)


class FixtureBoxModel(ConfigModel):
    name: Text
    size_mm: Vector(3, gt=0)                    # type: ignore[valid-type]
    pose: Vector(6) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)   # type: ignore[valid-type]


class CableModel(ConfigModel):
    exit_mm: Vector(3)                          # type: ignore[valid-type]
    direction: Vector(3)                        # type: ignore[valid-type]
    bend_toward: Vector(3)                      # type: ignore[valid-type]
    bend_radius_mm: Number = Field(gt=0, le=MAX_CLEARANCE_MM)
    diameter_mm: Number = Field(gt=0, le=200.0)

    @model_validator(mode="after")
    def _directions(self) -> CableModel:
        import numpy as np

        d, t = np.asarray(self.direction, float), np.asarray(self.bend_toward, float)
        if np.linalg.norm(d) < 1e-9:
            raise problem("direction", "must not be zero")
        off_axis = float(np.linalg.norm(t - float(np.dot(t, d) / np.dot(d, d)) * d))
        if off_axis < 1e-6 * max(float(np.linalg.norm(t)), 1.0):
            raise problem("bend_toward", "must not be zero or parallel to direction")
        return self


class CollisionSectionModel(ConfigModel):
    robot_model: Text = "ur5e"
    clearance_mm: Number = Field(default=5.0, ge=0, le=MAX_CLEARANCE_MM)
    table_z_mm: Maybe[Number] = 0.0
    fixtures: list[FixtureBoxModel] = []
    camera_cable: Maybe[CableModel] = None

    @model_validator(mode="after")
    def _known(self) -> CollisionSectionModel:
        if self.robot_model.lower() not in ROBOT_MODELS:
            raise problem("robot_model", f"no link geometry for robot model {self.robot_model!r} "
                                         f"(known: {', '.join(ROBOT_MODELS)})")
        return self
