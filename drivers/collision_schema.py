"""The cell config's ``collision:`` section (docs/motion.md): the collision model the planner
checks every setting and move against (planner/collision/).

    collision:
      robot_model: ur5e           # the link geometry: ur3e | ur5e | ur10e | ur16e
      clearance_mm: 5.0           # every link and the camera body keep this from the table,
                                  # the fixture boxes and the part (>= 0, within the workspace)
      table_z_mm: 0.0             # the table top in the base frame (null: no table)
      fixtures:                   # boxes: name, size (x y z mm), centre pose (x y z mm, rotation vector)
        - {name: post, size_mm: [40, 40, 300], pose: [200, -300, 150, 0, 0, 0]}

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


class CollisionSectionModel(ConfigModel):
    robot_model: Text = "ur5e"
    clearance_mm: Number = Field(default=5.0, ge=0, le=MAX_CLEARANCE_MM)
    table_z_mm: Maybe[Number] = 0.0
    fixtures: list[FixtureBoxModel] = []

    @model_validator(mode="after")
    def _known(self) -> CollisionSectionModel:
        if self.robot_model.lower() not in ROBOT_MODELS:
            raise problem("robot_model", f"no link geometry for robot model {self.robot_model!r} "
                                         f"(known: {', '.join(ROBOT_MODELS)})")
        return self
