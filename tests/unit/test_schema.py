"""common/schema.py: pydantic models report every problem in the project's words (file,
dotted field, reason), with did-you-mean for unknown keys and choices."""
from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from common.schema import ConfigModel, Integer, Number, Problems, Vector, problem, validate


class Lens(ConfigModel):
    focal_length_mm: Number = Field(gt=0)
    f_number: Number = Field(default=16.0, gt=0, le=64)


class Entity(ConfigModel):
    name: str = Field(min_length=1)
    nominal_mm: Number = Field(gt=0)
    tolerance_mm: Number = Field(gt=0)

    @model_validator(mode="after")
    def _tolerance_below_nominal(self):
        if self.tolerance_mm >= self.nominal_mm:
            raise problem("tolerance_mm", f"{self.tolerance_mm:g} mm is not smaller than the nominal")
        return self


class Doc(ConfigModel):
    name: str
    width_px: Integer = Field(ge=1, le=65536)
    model: Literal["default", "paper", "montecarlo"] = "default"
    pitch_mm: Vector(2)
    lens: Lens
    entities: list[Entity] = Field(min_length=1)
    spread: dict[str, Number] = {}

    @model_validator(mode="after")
    def _spread_names(self):
        p = Problems()
        names = {e.name for e in self.entities}
        for k in sorted(set(self.spread) - names):
            p.add(f"spread.{k}", f"no entity named {k!r}")
        p.raise_if_any()
        return self


GOOD = {"name": "block", "width_px": 2048.0, "pitch_mm": [0.00345, 0.00345], "lens": {"focal_length_mm": 25},
        "entities": [{"name": "e1", "nominal_mm": 10, "tolerance_mm": 0.1}], "spread": {"e1": 0.01}}


def test_a_good_document_is_its_model():
    m, errs = validate(Doc, GOOD, "r.yaml")
    assert errs == [] and m is not None
    assert m.width_px == 2048 and isinstance(m.width_px, int) and m.pitch_mm == (0.00345, 0.00345)
    assert m.lens.f_number == 16.0


def test_every_problem_in_one_pass_in_the_projects_words():
    doc = {"name": "block", "widht_px": 10, "model": "papr", "pitch_mm": [1, 2, 3],
           "lens": {"focal_length_mm": True, "f_number": 0, "extra": 1},
           "entities": [{"name": "e1", "nominal_mm": "ten", "tolerance_mm": float("inf")},
                        {"name": "e2", "nominal_mm": 5, "tolerance_mm": None}]}
    m, errs = validate(Doc, doc, "r.yaml")
    assert m is None
    got = {e.field: e.reason for e in errs}
    assert all(e.file == "r.yaml" for e in errs)
    assert got["widht_px"].startswith("unknown key (did you mean 'width_px'?) (allowed: ")
    assert got["width_px"] == "missing"
    assert got["model"] == "must be one of default, paper, montecarlo, got 'papr' (did you mean 'paper'?)"
    assert got["pitch_mm"] == "must be a list of 2 numbers, got [1, 2, 3]"
    assert got["lens.focal_length_mm"] == "must be a number, got True"
    assert got["lens.f_number"] == "must be > 0, got 0"
    assert got["lens.extra"].startswith("unknown key (allowed: f_number, focal_length_mm")
    assert got["entities[0] (e1).nominal_mm"] == "must be a number, got 'ten'"
    assert got["entities[0] (e1).tolerance_mm"] == "must be finite, got inf"
    assert got["entities[1] (e2).tolerance_mm"] == "missing (the key has no value)"
    assert len(errs) == 10


def test_cross_field_rules_name_their_field():
    doc = dict(GOOD, entities=[{"name": "e1", "nominal_mm": 1, "tolerance_mm": 2}])
    _, errs = validate(Doc, doc, "r.yaml")
    assert [(e.field, e.reason) for e in errs] == [("entities[0] (e1).tolerance_mm",
                                                    "2 mm is not smaller than the nominal")]
    _, errs = validate(Doc, dict(GOOD, spread={"e1": 0.1, "zz": 1, "aa": 2}), "r.yaml")
    assert [(e.field, e.reason) for e in errs] == [("spread.aa", "no entity named 'aa'"),
                                                   ("spread.zz", "no entity named 'zz'")]


def test_integers_ranges_and_shapes():
    for value, reason in ((2.5, "must be an integer, got 2.5"), (0, "must be >= 1, got 0"),
                          (10**6, "must be <= 65536, got 1000000"), ("2", "must be a number, got '2'")):
        _, errs = validate(Doc, dict(GOOD, width_px=value), "r.yaml")
        assert [(e.field, e.reason) for e in errs] == [("width_px", reason)]
    _, errs = validate(Doc, dict(GOOD, entities=[]), "r.yaml")
    assert [(e.field, e.reason) for e in errs] == [("entities", "must have at least 1 items, got 0")]
    _, errs = validate(Doc, dict(GOOD, lens=[1]), "r.yaml")
    assert [(e.field, e.reason) for e in errs] == [("lens", "must be a mapping, got list")]
    _, errs = validate(Doc, [1], "r.yaml", prefix="")
    assert [(e.field, e.reason) for e in errs] == [("(top level)", "must be a mapping, got list")]
    _, errs = validate(Lens, {"focal_length_mm": -1}, "cell.yaml", prefix="camera.lens")
    assert [(e.field, e.reason) for e in errs] == [("camera.lens.focal_length_mm", "must be > 0, got -1")]


def test_choice_vector_bounds_and_list_items():
    """Choice(*tuple) reads like a Literal; Vector(n, ge=..) bounds each item; a None list item
    keeps its reason (it is not a key without a value)."""
    from common.schema import Choice

    class Cam(ConfigModel):
        basis: Choice("tolerance", "relative") = "tolerance"
        var: Vector(3, ge=0)

    m, errs = validate(Cam, {"var": [0, 1, 2]}, "r.yaml")
    assert errs == [] and m.var == (0.0, 1.0, 2.0) and m.basis == "tolerance"
    _, errs = validate(Cam, {"basis": "relativ", "var": [-1, None, 2]}, "r.yaml")
    assert [(e.field, e.reason) for e in errs] == [
        ("basis", "must be one of tolerance, relative, got 'relativ' (did you mean 'relative'?)"),
        ("var[0]", "must be >= 0, got -1"),
        ("var[1]", "must be a number, got None")]
