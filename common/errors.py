"""The one configuration error of every layer (recipe, cell, plan, structured-light config)."""
from __future__ import annotations


class ConfigError(ValueError):
    """A configuration file is invalid: names the file, the field and the reason."""

    def __init__(self, file: str, field: str, reason: str):
        super().__init__(f"{file}: {field}: {reason}")
        self.file = file
        self.field = field
        self.reason = reason
