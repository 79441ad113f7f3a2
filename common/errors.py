"""The one configuration error of every layer (recipe, cell, plan, structured-light config)."""
from __future__ import annotations

from collections.abc import Iterable


class ConfigError(ValueError):
    """A configuration file is invalid: names the file, the field and the reason."""

    def __init__(self, file: str, field: str, reason: str):
        super().__init__(f"{file}: {field}: {reason}")
        self.file = file
        self.field = field
        self.reason = reason


def did_you_mean(word: object, choices: Iterable[object]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices`` to a misspelt ``word``, or ''."""
    import difflib

    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_key_reason(key: object, allowed: Iterable[object]) -> str:
    """The reason for a key a section does not know: a suggestion, then every allowed key."""
    return f"unknown key{did_you_mean(key, allowed)} (allowed: {', '.join(sorted(map(str, allowed)))})"


def unknown_value_reason(value: object, choices: Iterable[object]) -> str:
    return f"unknown value {value!r}{did_you_mean(value, choices)} (choose one of: {', '.join(map(str, choices))})"
