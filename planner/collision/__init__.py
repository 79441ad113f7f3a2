"""Whole-arm collision checking of a plan's settings and the moves between them
(docs/motion.md): links.py the UR link envelopes, model.py the cell's model (FCL through
trimesh's CollisionManager), path.py a move checked along its real path, motion.py the
plan's settings and moves with via-points, plan_motion.py the plan's ``model.motion`` record."""
from planner.collision.model import (Clearance, CollisionModel, CollisionSpec, FixtureBox, build_model,
                                     spec_from_config)

__all__ = ["Clearance", "CollisionModel", "CollisionSpec", "FixtureBox", "build_model", "spec_from_config"]
