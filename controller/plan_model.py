"""The plan as the controller reads it: the one plan model, planner/plan_model.py.

``viper run``, ``check``, ``study`` and ``measure`` import the plan from here; the class, its
parser, records, certification and digest live in the planner (planner/plan_model.py,
plan_schema.py, plan_records.py, plan_certification.py, plan_reader.py), where the planner's builder
(planner.plan.PlanBuilder) produces the same :class:`Plan` in memory.
"""
from __future__ import annotations

from planner.plan_model import Plan, check_plan_for_recipe
from planner.plan_reader import PlanErrors  # noqa: F401
from planner.plan_records import PLANNER_ENTITY_FIELDS, EntitySpec, ErrorModel, Setting, SettingEntity  # noqa: F401

__all__ = ["EntitySpec", "ErrorModel", "SettingEntity", "Setting", "Plan", "PlanErrors", "check_plan_for_recipe"]
