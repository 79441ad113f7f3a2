"""Declarative config validation on pydantic v2: the one way a config section is described.

Every config (recipe, cell, plan, structured-light config) is a tree of
:class:`ConfigModel` classes: fields with their types and ranges, cross-field rules in
``model_validator(mode="after")`` methods. :func:`validate` runs one model over a parsed
document (common.yamlio) and returns either the model or EVERY problem, each a
:class:`common.errors.ConfigError` naming the file, the dotted field and the reason in the
project's words (not pydantic's):

- a key a section does not know: ``unknown key (did you mean 'x'?) (allowed: ...)``;
- a required key absent: ``missing``; present with nothing after it: ``missing (the key
  has no value)``;
- a bool, a string or None where a number belongs: ``must be a number, got 'x'``; a
  fraction where an integer belongs: ``must be an integer, got 2.5``; inf/nan: ``must be
  finite, got inf``;
- ranges: ``must be > 0, got -1`` (``>=``, ``<``, ``<=``);
- a choice: ``must be one of a, b, got 'x' (did you mean 'a'?)``;
- a fixed-length vector: ``must be a list of 3 numbers, got [1, 2]``;
- a cross-field rule: whatever reason the rule gives, at the field it names
  (:func:`problem` for one, :class:`Problems` for several in one pass).

Dotted fields: ``camera.width_px``, ``entities[2].nominal_mm``; a list item that is a
mapping with a string ``name`` is labelled with it, ``entities[2] (top_front).nominal_mm``,
as the hand-written readers did.

Number types (:data:`Number`, :data:`Integer`, :func:`Vector`) refuse bools and strings
(pydantic's lax mode would take ``True`` as 1 and ``"3"`` as 3.0) while containers stay
lax (a YAML list fills a tuple).
"""
from __future__ import annotations

import math
import re
import types
from typing import Annotated, Any, TypeVar, Union, get_args, get_origin

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict, ValidationError
from pydantic_core import PydanticCustomError

from common.errors import ConfigError, did_you_mean, unknown_key_reason

M = TypeVar("M", bound=BaseModel)

_PROBLEMS = "viper_problems"     # the error type that carries (field, reason) pairs


class ConfigModel(BaseModel):
    """A config section: unknown keys refused, inf/nan refused, immutable once read."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True,
                              arbitrary_types_allowed=True)


def problem(field: str, reason: str) -> PydanticCustomError:
    """One cross-field problem, raised from a model validator: ``field`` is relative to the
    model ('' for the model itself), ``reason`` is the message."""
    return PydanticCustomError(_PROBLEMS, "{reason}", {"problems": [(field, reason)], "reason": reason})


class Problems:
    """Several cross-field problems of one model, reported together::

        p = Problems()
        if ...: p.add("tolerance_mm", "...")
        p.raise_if_any()
    """

    def __init__(self) -> None:
        self.items: list[tuple[str, str]] = []

    def add(self, field: str, reason: str) -> None:
        self.items.append((field, reason))

    def raise_if_any(self) -> None:
        if self.items:
            raise PydanticCustomError(_PROBLEMS, "{reason}",
                                      {"problems": list(self.items), "reason": self.items[0][1]})


# ---- number types ---------------------------------------------------------------------------

def _number(v: Any) -> Any:
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)):
        raise PydanticCustomError("viper_number", "must be a number, got {got}", {"got": repr(v)})
    if not math.isfinite(float(v)):
        raise PydanticCustomError("viper_number", "must be finite, got {got}", {"got": repr(v)})
    return v


def _integer(v: Any) -> Any:
    _number(v)
    if not float(v).is_integer():
        raise PydanticCustomError("viper_number", "must be an integer, got {got}", {"got": repr(v)})
    return int(v)


Number = Annotated[float, BeforeValidator(_number)]
"""A finite int or float (not a bool, not a string); constrain with ``Field(gt=..)`` etc."""

Integer = Annotated[int, BeforeValidator(_integer)]
"""A whole number (an integral float such as 2048.0 is taken as 2048)."""


def Vector(n: int, *, ge: float | None = None, gt: float | None = None) -> Any:
    """A list of exactly ``n`` numbers, as a tuple of floats; ``ge``/``gt``: a bound on each
    (reported at the item, ``pixel_pitch_mm[0]``)."""

    def check(v: Any) -> Any:
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise PydanticCustomError("viper_vector", "must be a list of {n} numbers, got {got}",
                                      {"n": n, "got": repr(v)})
        return v

    item: Any = Number
    if ge is not None or gt is not None:
        item = Annotated[float, BeforeValidator(_number), Field(ge=ge, gt=gt)]
    return Annotated[tuple[(item,) * n], BeforeValidator(check)]   # type: ignore[misc]


def Choice(*choices: str) -> Any:
    """One of ``choices`` (a tuple the code already has, e.g. planner.model.BASES), reported as
    ``must be one of a, b, got 'x' (did you mean 'a'?)`` like a Literal."""

    def check(v: Any) -> Any:
        if v not in choices:
            hint = did_you_mean(v, choices) if isinstance(v, str) else ""
            raise PydanticCustomError("viper_choice", "must be one of {choices}, got {got}{hint}",
                                      {"choices": ", ".join(choices), "got": repr(v), "hint": hint})
        return v

    return Annotated[str, BeforeValidator(check)]


# ---- validation -----------------------------------------------------------------------------

def validate(model: type[M], doc: Any, file: str, *, prefix: str = "",
             context: dict[str, Any] | None = None) -> tuple[M | None, list[ConfigError]]:
    """Validate ``doc`` against ``model`` -> (the model, []) or (None, every problem).
    ``prefix``: the dotted field of ``doc`` inside its file ('' for the whole file);
    ``context``: passed to the validators (``info.context``), e.g. the file's folder."""
    if not isinstance(doc, dict):
        where = prefix or "(top level)"
        return None, [ConfigError(file, where, f"must be a mapping, got {type(doc).__name__}")]
    try:
        return model.model_validate(doc, context=context), []
    except ValidationError as exc:
        return None, errors_of(exc, model, doc, file, prefix=prefix)


def errors_of(exc: ValidationError, model: type[BaseModel], doc: Any, file: str, *,
              prefix: str = "") -> list[ConfigError]:
    """pydantic's errors as ConfigErrors in the project's words, in the document's order."""
    out: list[ConfigError] = []
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        if err["type"] == _PROBLEMS:
            for fld, reason in err["ctx"]["problems"]:
                sub = tuple(p for p in re.split(r"\.", fld) if p) if fld else ()
                out.append(ConfigError(file, _dotted(prefix, doc, loc + sub), reason))
            continue
        out.append(ConfigError(file, _dotted(prefix, doc, loc), _reason(err, model, doc, loc)))
    return out


def _dotted(prefix: str, doc: Any, loc: tuple[Any, ...]) -> str:
    """('entities', 2, 'nominal_mm') -> 'entities[2] (top_front).nominal_mm'."""
    parts = [prefix] if prefix else []
    node: Any = doc
    for key in loc:
        if isinstance(key, int):
            label = f"[{key}]"
            item = node[key] if isinstance(node, list) and 0 <= key < len(node) else None
            if isinstance(item, dict) and isinstance(item.get("name"), str) and item["name"]:
                label += f" ({item['name']})"
            if parts:
                parts[-1] += label
            else:
                parts.append(label)
            node = item
        else:
            parts.append(str(key))
            node = node.get(key) if isinstance(node, dict) else None
    return ".".join(parts) or "(top level)"


def _at(doc: Any, loc: tuple[Any, ...]) -> tuple[bool, Any]:
    """(present, value) of ``loc`` in the raw document."""
    node = doc
    for key in loc:
        if isinstance(key, int) and isinstance(node, list) and 0 <= key < len(node):
            node = node[key]
        elif isinstance(key, str) and isinstance(node, dict) and key in node:
            node = node[key]
        else:
            return False, None
    return True, node


def _fmt(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _reason(err: Any, model: type[BaseModel], doc: Any, loc: tuple[Any, ...]) -> str:
    typ, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
    present, raw = _at(doc, loc)
    if typ == "missing":
        return "missing"
    if typ == "extra_forbidden":
        allowed = _allowed_keys(model, loc[:-1])
        return unknown_key_reason(loc[-1], allowed) if allowed else "unknown key"
    if present and raw is None and (not loc or not isinstance(loc[-1], int)):
        return "missing (the key has no value)"           # a list item's None keeps its reason
    if typ.startswith("viper_"):
        return str(err["msg"])
    ops = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"),
           "less_than": ("<", "lt"), "less_than_equal": ("<=", "le")}
    if typ in ops:
        sym, key = ops[typ]
        return f"must be {sym} {_fmt(ctx[key])}, got {value!r}"
    if typ in ("literal_error", "enum"):
        choices = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        return (f"must be one of {', '.join(choices)}, got {value!r}"
                f"{did_you_mean(value, choices) if isinstance(value, str) else ''}")
    if typ in ("model_type", "dict_type", "model_attributes_type"):
        return f"must be a mapping, got {type(value).__name__}"
    if typ in ("list_type", "tuple_type", "sequence_type"):
        return f"must be a list, got {type(value).__name__}"
    if typ in ("string_type", "string_too_short"):
        return f"must be a non-empty string, got {value!r}" if typ == "string_too_short" or value == "" \
            else f"must be a string, got {value!r}"
    if typ == "too_short":
        return f"must have at least {ctx.get('min_length')} items, got {ctx.get('actual_length')}"
    if typ == "too_long":
        return f"must have at most {ctx.get('max_length')} items, got {ctx.get('actual_length')}"
    if typ in ("bool_type", "bool_parsing"):
        return f"must be true or false, got {value!r}"
    return str(err["msg"])                                    # pydantic's own words, as a last resort


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """The keys the section at ``loc`` accepts (aliases where given)."""
    cls = _model_at(model, loc)
    if cls is None:
        return []
    return [f.alias or name for name, f in cls.model_fields.items()]


def _model_at(model: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The ConfigModel class that describes the section at ``loc`` (None if not a model)."""
    tp: Any = model
    for key in loc:
        tp = _unwrap(tp)
        if isinstance(key, str) and isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(key) or next(
                (f for f in tp.model_fields.values() if f.alias == key), None)
            if field is None:
                return None
            tp = field.annotation
        elif get_origin(tp) in (list, tuple, dict):
            args = get_args(tp)
            tp = args[-1] if args else Any        # list/tuple item, dict value
        else:
            return None
    tp = _unwrap(tp)
    return tp if _is_model(tp) else None


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _unwrap(tp: Any) -> Any:
    """Annotated[X, ...] -> X; X | None -> X (one model among the union's members)."""
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            tp = get_args(tp)[0]
        elif origin in (Union, types.UnionType):
            members = [a for a in get_args(tp) if a is not type(None)]
            tp = next((m for m in members if _is_model(_unwrap(m))), members[0] if members else Any)
        else:
            return tp


# ---- added for the cell and structured-light configs ------------------------------------------

Bool = Annotated[bool, Strict()]
"""true or false only (pydantic's lax mode would take 1, "yes", "on")."""

Text = Annotated[str, Field(min_length=1)]
"""A non-empty string (a number or a bool is refused, not turned into text)."""


T = TypeVar("T")


def _present(v: Any) -> Any:
    if v is None:
        raise PydanticCustomError("viper_null", "missing (the key has no value)")
    return v


Maybe = Annotated[T | None, BeforeValidator(_present)]
"""An optional key: ``x: Maybe[Number] = Field(default=None, gt=0)`` is None when the key is
absent, while a key written with no value is refused (``missing (the key has no value)``),
as for every other key."""


def field_name(doc: Any, loc: tuple[Any, ...], prefix: str = "") -> str:
    """The dotted field of ``loc`` in ``doc`` as validate() writes it (list items labelled with
    their ``name``): for a rule checked after validation, e.g. against a mesh."""
    return _dotted(prefix, doc, tuple(loc))


def typos_first(errors: list[ConfigError]) -> list[ConfigError]:
    """``errors`` with each unknown key moved ahead of the other problems of its own section
    (and of the sections inside it): a misspelt key shows first, ``robot.backedn: unknown key
    (did you mean 'backend'?)``, its consequence ``robot.backend: missing`` after it, so a
    loader that raises the first problem shows the typo. Otherwise the order is kept."""
    def parent(e: ConfigError) -> str:
        return e.field.rpartition(".")[0]

    def inside(e: ConfigError, section: str) -> bool:
        return not section or parent(e) == section or e.field.startswith(section + ".")

    out: list[ConfigError] = []
    for e in errors:
        at = len(out)
        if e.reason.startswith("unknown key"):
            at = next((i for i, o in enumerate(out) if inside(o, parent(e))
                       and not o.reason.startswith("unknown key")), at)
        out.insert(at, e)
    return out


__all__ = ["Bool", "Choice", "ConfigModel", "Integer", "Maybe", "Number", "Problems", "Text", "Vector",
           "errors_of", "field_name", "problem", "typos_first", "validate"]
