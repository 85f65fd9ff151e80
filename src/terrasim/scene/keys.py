"""Every key a scene file takes, as ``--set`` names it, generated from the scene's pydantic schema: dotted key, type,
unit, accepted range, default and meaning. The schema is the one source: a key's meaning is its Field's
``description``, its unit ``json_schema_extra["unit"]``, its range the Field's constraints (or a Literal's values).
``terrasim scene-keys`` prints the list; docs/scenes.md holds it as Markdown.

Keys inside the tables of an array are written ``terrain.features[].x`` (set as the whole array: ``--set
'terrain.features=[{kind="bump", x=1.0, length=0.2, height=0.01}]'``); a key of the sweep's own choosing is written
``sweep.axes.<axis>``. An inline soil or vehicle table takes the keys of a soil or vehicle file, listed once, under
``terrain.soil`` and ``vehicle.inline``.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import math
import types
import typing

import annotated_types
from pydantic import BaseModel

from terrasim.scene.scene_schema import SceneFile
from terrasim.scene.schema import SoilFile, VehicleFile

FILE_SCHEMAS = (SoilFile, VehicleFile)  # whole files of their own: listed in a section of their own, once
TYPE_NAMES = {float: "float", int: "integer", bool: "boolean", str: "string", dict: "table"}


@dataclasses.dataclass(frozen=True)
class Key:
    section: str  # the table it is listed under: scene, terrain, ..., sweep; terrain.soil for an inline soil
    key: str  # dotted, as --set takes it
    type: str
    unit: str  # "" for words; "-" for a pure number; "paper | SI" where a file's units decide
    range: str
    default: str  # as TOML (as --set takes it), "required", or "unset"
    meaning: str

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Section:
    name: str
    summary: str  # the first paragraph of its model's docstring


def scene_keys() -> tuple[list[Section], list[Key]]:
    """The sections (each top-level table of a scene file, then each inline file table) and their keys."""
    from terrasim.sweep.spec import SweepSpec  # the sweep table's own schema (sweep imports scene: not at the top)

    sections, keys, seen = {}, [], {}
    for name, field in SceneFile.model_fields.items():
        model = SweepSpec if name == "sweep" else field.annotation
        sections[name] = Section(name, _summary(model))
        keys += _walk(model, name, name, seen, sections)
    order = list(sections)
    keys.sort(key=lambda k: order.index(k.section))  # the inline file tables after the scene's own
    return [sections[name] for name in order], keys


def _summary(model) -> str:
    return " ".join(inspect.cleandoc(model.__doc__ or "").split("\n\n")[0].split())


def _walk(model: type[BaseModel], prefix: str, section: str, seen: dict, sections: dict) -> list[Key]:
    keys = []
    for name, field in model.model_fields.items():
        keys += _field(f"{prefix}.{name}", field, section, seen, sections)
    return keys


def _is_model(annotation) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _members(annotation) -> tuple[list, bool]:
    """The alternatives of a union (``str | SoilFile``) without None, and whether None was one."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        members = list(typing.get_args(annotation))
        return [m for m in members if m is not type(None)], type(None) in members
    return [annotation], False


def _field(key: str, field, section: str, seen: dict, sections: dict) -> list[Key]:
    members, optional = _members(field.annotation)
    models = [m for m in members if _is_model(m)]
    items = [typing.get_args(m)[0] for m in members if typing.get_origin(m) is list and typing.get_args(m)]
    extra = field.json_schema_extra or {}
    row = Key(section, key, _type_name(field.annotation, field.metadata), extra.get("unit", ""),
              _range(field), _default(field), field.description or "")
    if models and len(members) == 1 and not optional and models[0] not in FILE_SCHEMAS:
        return _walk(models[0], key, section, seen, sections)  # a sub-table every file has (front_wheel)
    if models:
        model = models[0]
        if model in seen:
            return [dataclasses.replace(row, meaning=f"{row.meaning} (an inline table takes the keys of "
                                                     f"{seen[model]}.*)")]
        inner = section
        if model in FILE_SCHEMAS:
            seen[model], inner = key, key
            sections[key] = Section(key, _summary(model))
        return [row, *_walk(model, key, inner, seen, sections)]
    if items and _is_model(items[0]):
        return [row, *_walk(items[0], f"{key}[]", section, seen, sections)]
    if typing.get_origin(members[0]) is dict and "key" in extra:  # a table of named entries (the sweep's axes)
        value_type = typing.get_args(members[0])[1]
        entry = Key(section, f"{key}.<{extra['key']}>", _type_name(value_type, []), "the axis's",
                    f"{extra['key']}: one of " + ", ".join(extra["keys"]), "", extra["entry"])
        ranges = [m for m in _members(value_type)[0] if _is_model(m)]
        return [row, entry, *(k for m in ranges for k in _walk(m, entry.key, section, seen, sections))]
    return [row]


def _type_name(annotation, metadata) -> str:
    names = [_one_type(member, metadata) for member in _members(annotation)[0]]
    return " or ".join([", ".join(names[:-1]), names[-1]] if len(names) > 2 else names)


def _one_type(annotation, metadata) -> str:
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Literal:
        return TYPE_NAMES[type(args[0])]
    if origin is typing.Annotated:
        return _one_type(args[0], [m for a in args[1:] for m in getattr(a, "metadata", [a])])
    if _is_model(annotation):
        return "table"
    if origin is list:
        lengths = {type(m): m for m in metadata if isinstance(m, (annotated_types.MinLen, annotated_types.MaxLen))}
        low, high = lengths.get(annotated_types.MinLen), lengths.get(annotated_types.MaxLen)
        item = _one_type(args[0], []) if args else "value"
        if low and high and low.min_length == high.max_length:  # a fixed-length array: [low, high], [x, value]
            return "[" + ", ".join([item] * high.max_length) + "]"
        return f"array of {_plural(item)}"
    if origin is dict:
        return "table"
    return TYPE_NAMES.get(annotation, getattr(annotation, "__name__", str(annotation)))


def _plural(name: str) -> str:
    if name == "table":
        return "tables"
    if name.startswith("["):
        return name
    return " or ".join(part + "s" for part in name.split(" or "))


def _number(value: float) -> str:
    for fraction, text in ((0.5, "pi/2"), (1.0, "pi")):
        if abs(abs(value) - fraction * math.pi) < 1e-12:
            return ("-" if value < 0 else "") + text
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


def _range(field) -> str:
    members, _ = _members(field.annotation)
    literals = [a for m in members for a in typing.get_args(m) if typing.get_origin(m) is typing.Literal]
    if literals:
        return "one of: " + ", ".join(map(str, literals))
    inner = [typing.get_args(typing.get_args(m)[0]) for m in members
             if typing.get_origin(m) is list and typing.get_args(m)
             and typing.get_origin(typing.get_args(m)[0]) is typing.Literal]
    if inner:
        return "each one of: " + ", ".join(map(str, inner[0]))
    bounds = {type(m).__name__: m for m in field.metadata}
    low = ("(", _number(bounds["Gt"].gt)) if "Gt" in bounds else ("[", _number(bounds["Ge"].ge)) if "Ge" in bounds \
        else None
    high = (_number(bounds["Lt"].lt), ")") if "Lt" in bounds else (_number(bounds["Le"].le), "]") if "Le" in bounds \
        else None
    if low and high:
        return f"{low[0]}{low[1]}, {high[0]}{high[1]}"
    if low:
        return (">" if low[0] == "(" else ">=") + f" {low[1]}"
    if high:
        return ("<" if high[1] == ")" else "<=") + f" {high[0]}"
    length = bounds.get("MinLen")
    if length and members[0] is str:
        return "non-empty"
    if length and typing.get_origin(members[0]) is list and "MaxLen" not in bounds:
        return f"at least {length.min_length} item" + ("s" if length.min_length > 1 else "")
    return ""


def _default(field) -> str:
    if field.is_required():
        return "required"
    value = field.get_default(call_default_factory=True)
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, BaseModel):
        return ""
    return json.dumps(value)  # a TOML value too: strings, numbers, arrays of them, {}
