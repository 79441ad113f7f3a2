"""common/schema.py's added types and helpers (Bool, Text, Maybe, field_name,
typos_first): what the cell and structured-light schemas rely on."""
from __future__ import annotations

from pydantic import Field

from common.errors import ConfigError
from common.schema import (Bool, ConfigModel, Maybe, Number, Text, Vector, field_name, typos_first,
                           validate)


class Section(ConfigModel):
    flag: Bool = True
    label: Maybe[Text] = None
    limit: Maybe[Number] = Field(default=None, gt=0, le=5)
    size_mm: Vector(3, gt=0) = (1.0, 1.0, 1.0)     # type: ignore[valid-type]


class Doc(ConfigModel):
    section: Section
    items: list[Section] = []


def test_optional_keys_absent_are_none_written_empty_are_refused():
    m, errors = validate(Doc, {"section": {}}, "f.yaml")
    assert errors == [] and m is not None and m.section.limit is None and m.section.label is None
    _, errors = validate(Doc, {"section": {"limit": None, "label": None}}, "f.yaml")
    assert [(e.field, e.reason) for e in errors] == [("section.label", "missing (the key has no value)"),
                                                     ("section.limit", "missing (the key has no value)")]


def test_bools_texts_and_bounded_vectors_refuse_lax_values():
    _, errors = validate(Doc, {"section": {"flag": 1, "label": 5, "limit": 6, "size_mm": [1, 0, -2]}}, "f.yaml")
    assert [(e.field, e.reason) for e in errors] == [
        ("section.flag", "must be true or false, got 1"), ("section.label", "must be a string, got 5"),
        ("section.limit", "must be <= 5, got 6"), ("section.size_mm[1]", "must be > 0, got 0"),
        ("section.size_mm[2]", "must be > 0, got -2")]
    _, errors = validate(Doc, {"section": {"flag": "yes", "label": "", "size_mm": [1, 2]}}, "f.yaml")
    assert [(e.field, e.reason) for e in errors] == [
        ("section.flag", "must be true or false, got 'yes'"), ("section.label", "must be a non-empty string, got ''"),
        ("section.size_mm", "must be a list of 3 numbers, got [1, 2]")]


def test_field_name_labels_named_items_as_validate_does():
    doc = {"section": {}, "items": [{"label": "a"}, {"name": "b"}]}
    assert field_name(doc, ("items", 1, "limit"), "cell") == "cell.items[1] (b).limit"
    _, errors = validate(Doc, doc, "f.yaml")
    assert errors[0].field == "items[1] (b).name"


def test_typos_first_puts_an_unknown_key_ahead_of_its_sections_other_problems():
    e = [ConfigError("f", "a.x", "missing"), ConfigError("f", "b.y", "must be > 0, got 0"),
         ConfigError("f", "a.sub.z", "must be a number, got 'q'"), ConfigError("f", "a.xx", "unknown key"),
         ConfigError("f", "c", "unknown key")]
    assert [x.field for x in typos_first(e)] == ["a.xx", "c", "a.x", "b.y", "a.sub.z"]
