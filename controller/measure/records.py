"""What a measurement routine hands back to the sequencer.

``measure(frame, setting) -> dict[str, EntityMeasurement]`` (entity name ->
result). A measurement that could not be made (an endpoint off the sensor, no
edge found, ...) has ``ok=False`` and a ``reason``; the decision rule never
accepts it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class EntityMeasurement:
    ok: bool
    length_px: float = math.nan
    length_mm: float = math.nan
    quality: dict = field(default_factory=dict)   # JSON-serialisable figures (contrast, residuals, ...)
    reason: str = ""                              # why it failed (ok=False), or a note
    entity: str = ""                              # optional: the entity name

    @classmethod
    def failed(cls, reason: str, entity: str = "", **quality) -> "EntityMeasurement":
        return cls(ok=False, reason=reason, entity=entity, quality=dict(quality))

    @property
    def usable(self) -> bool:
        """ok and a finite length in mm."""
        return bool(self.ok) and math.isfinite(self.length_mm)
