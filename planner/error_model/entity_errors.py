"""The error models' result record (planner.error_model.models.evaluate)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EntityErrors:
    """Per pose (N) and entity (k). Lengths in mm on the sensor."""

    model: str
    image_length_mm: np.ndarray     # (N, k) nominal image length L
    image_length_px: np.ndarray     # (N, k)
    dL_mm: np.ndarray               # (N, k) tolerance on the image length, (1 - accuracy) L (eq. 40)
    mean_mm: np.ndarray             # (N, k) mean length error (NaN where not measurable)
    mse_mm2: np.ndarray             # (N, k) mean squared length error (NaN where not measurable)
    probability: np.ndarray         # (N, k) P(|eps| <= dL), failed measurements count against it
    p_lost: np.ndarray              # (N, k) P(an endpoint leaves the sensor or goes behind the camera)
    total_mse_mm2: np.ndarray       # (N,)  eq. (17) + (22) + (23) for the set; +inf where an entity
                                    #       of the set is not measurable or certainly lost (p_lost
                                    #       1: never a good total; a set with nothing measurable used
                                    #       to sum to 0.0, one off the sensor to a small MSE)
    measurable: np.ndarray          # (N, k) bool: in front of the camera and at least a pixel long
    extra: dict = field(default_factory=dict)


# p_lost at or above this is an entity certainly lost (both endpoints never on the sensor together)
CERTAINLY_LOST = 1.0 - 1e-9


def set_total(total: np.ndarray, measurable: np.ndarray, p_lost: np.ndarray) -> np.ndarray:
    """The set's total MSE where every entity is measurable and not certainly lost, else +inf
    (EntityErrors.total_mse_mm2: no optimizer may take such a pose for a good one)."""
    ok = measurable.all(axis=-1) & ~(np.nan_to_num(p_lost, nan=0.0) >= CERTAINLY_LOST).any(axis=-1)
    return np.where(ok, total, np.inf)
