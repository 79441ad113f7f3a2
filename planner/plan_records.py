"""The records of an inspection plan as it is read (planner/plan_model.py): the entity, the
error model of an entity at a setting, the setting; the file format's name and its digest rule.

:class:`EntityRequirement` (also :data:`EntitySpec`) is the one record of an inspected entity,
shared by the planner's builder (planner/plan.py) and the plan as read. An entity's error at a
setting builds its distribution and split from planner/error_model/distributions.py, which the
decision (controller/decision.py) uses.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from planner.error_model.distributions import (CdfDistribution, ErrorDistribution, ErrorSplit, Gaussian,
                                               QuantileTable, split_from_fields)

PLAN_FORMAT = "viper-plan/1"


def content_digest(d: dict) -> str:
    """sha256 of the canonical JSON of a plan dict without its own digest (the sequencer's rule)."""
    d = {k: v for k, v in d.items() if k != "plan_digest"}
    blob = json.dumps(d, sort_keys=True, separators=(",", ":")).encode()
    return "sha256:" + hashlib.sha256(blob).hexdigest()


@dataclass(frozen=True)
class EntityRequirement:
    """An inspected entity (a length): nominal +- tolerance, decision threshold. The one record
    of it: the planner's builder (planner.plan.PlanBuilder) and the plan (planner.plan_model.Plan,
    where it is also called EntitySpec) share it."""
    name: str
    nominal_mm: float
    tolerance_mm: float
    threshold: float


EntitySpec = EntityRequirement     # an inspected entity: name, nominal_mm, tolerance_mm, threshold


@dataclass(frozen=True)
class ErrorModel:
    """The planner's predicted error of one entity at one setting (mm).
    ``distribution`` is what the decision uses: the quantile table if given,
    else the callable ``cdf`` if given, else Gaussian(mean_mm, sd_mm)."""
    mean_mm: float
    sd_mm: float
    quantiles: tuple[tuple[float, float], ...] = ()
    cdf: Callable | None = None
    distribution: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.distribution is None:
            if self.quantiles:
                p, x = zip(*self.quantiles)
                dist: ErrorDistribution = QuantileTable(p, x, mean=self.mean_mm)
            elif self.cdf is not None:
                dist = CdfDistribution(self.cdf, self.mean_mm)
            else:
                dist = Gaussian(self.mean_mm, self.sd_mm)
            object.__setattr__(self, "distribution", dist)


# Optional per-setting entity fields the planner writes (error budget, tolerance basis): kept
# and written back as they are; shared_sd_mm / independent_sd_mm / budget feed the split.
PLANNER_ENTITY_FIELDS = {"basis", "tolerance_mm", "k", "u95_mm", "tur", "probability", "budget",
                         "shared_sd_mm", "independent_sd_mm", "predicted_cg", "false_reject_rate",
                         "false_accept_rate"}


@dataclass(frozen=True)
class SettingEntity:
    name: str
    error: ErrorModel
    p_planned: float          # planned probability that |error| is within the accuracy asked
    planner: dict = field(default_factory=dict, compare=False)   # PLANNER_ENTITY_FIELDS given
    certified: ErrorModel | None = None        # from a gauge study (plan's certification block)
    certified_split: ErrorSplit | None = field(default=None, compare=False)
    capability: dict = field(default_factory=dict, compare=False)  # model.capability's split fields

    @property
    def split(self) -> ErrorSplit:
        """The planned split into shared and per-look parts (split_from_fields):
        the planner's shared_sd_mm / independent_sd_mm / budget (this entry's own fields,
        else the plan's model.capability record for this setting), else all shared."""
        p = {**self.capability, **self.planner}
        return split_from_fields(self.error.mean_mm, self.error.sd_mm, p.get("shared_sd_mm"),
                                 p.get("independent_sd_mm"), p.get("budget"))

    @property
    def decision_error(self) -> ErrorModel:
        """What the decision uses: the certified distribution when the plan has one, else
        the planned one."""
        return self.certified if self.certified is not None else self.error

    @property
    def decision_split(self) -> ErrorSplit:
        return self.certified_split if self.certified_split is not None else self.split


@dataclass(frozen=True)
class Setting:
    index: int
    base_T_tcp: np.ndarray    # (4, 4) mm. This and focus_counts are None only in a plan read
    focus_counts: int         # with motion=False (viper measure), which never reaches the cycle
    aperture_step: int | None
    f_number: float | None
    entities: dict[str, SettingEntity]
    window_s: tuple[float, float] | None = None   # [t0, t1] s after the part trigger: capture
                                                  # starts no earlier than t0 and before t1
    exposure: tuple[float, float] | None = None   # (scale, f-number): the camera at scale x the
                                                  # cell's exposure_us at that f-number (planner/
                                                  # exposure.py); None: the cell's exposure rule
    cam_T_part: np.ndarray | None = field(default=None, compare=False)   # (4, 4) camera pose, part
    image_distance_mm: float | None = field(default=None, compare=False)  # frame (viper plan files)
    focus_distance_mm: float | None = field(default=None, compare=False)
    via_base_T_tcp: tuple = field(default=(), compare=False)   # flange poses passed on the way in
                                                               # (model.motion, planner/collision/)
