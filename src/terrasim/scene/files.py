"""Reading data files: TOML in, validated models out, and errors that name the field, the value and what is accepted.

Scene files are data: they are parsed by ``tomllib`` and validated by pydantic; nothing in them is evaluated or
imported.
"""

from __future__ import annotations

import functools
import re
import sys
from pathlib import Path
from typing import Annotated, TypeVar

from pydantic import BaseModel, ConfigDict, TypeAdapter, ValidationError

from terrasim.errors import InputError, shown

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

Model = TypeVar("Model", bound=BaseModel)


class SceneError(InputError):
    """One or more invalid fields of a data file; the message lists each as ``field = value: accepted ...``, as an
    ``InputError`` words one."""

    def __init__(self, source: str, problems: list[tuple[str, object, str]]):
        self.source = source
        self.problems = problems
        field, value, accepted = problems[0]
        super().__init__(field, value, accepted)
        lines = [f"{source}: {len(problems)} invalid field(s)"]
        lines += [f"  {field} = {shown(value)}: accepted {accepted}" for field, value, accepted in problems]
        self.args = ("\n".join(lines),)

    def __str__(self) -> str:
        return self.args[0]


def read_toml(path: str | Path, field: str = "scene") -> dict:
    """Parse a TOML file; a missing file or broken TOML is an ``InputError`` on ``field`` that says where."""
    path = Path(path)
    if not path.is_file():
        raise InputError(field, str(path), "an existing TOML file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise InputError(field, str(path), f"a UTF-8 text file ({error.reason})") from None
    except tomllib.TOMLDecodeError as error:
        raise InputError(field, str(path), f"valid TOML ({error})") from None


def validate(model: type[Model], data: object, *, source: str, prefix: str = "") -> Model:
    """Validate ``data`` against ``model``; every problem is reported with its dotted field name."""
    try:
        return model.model_validate(data)
    except ValidationError as error:
        raise SceneError(source, [_problem(item, prefix) for item in error.errors()]) from None


_VALIDATOR_TAG = re.compile(r"^function-(?:after|before|wrap|plain)\[.*, (\w+)\]$")


def _location_part(part) -> str:
    """A union member validated with a model validator is tagged 'function-after[check(), Model]': name it Model."""
    match = _VALIDATOR_TAG.match(str(part))
    return match.group(1) if match else str(part)


def _problem(item: dict, prefix: str) -> tuple[str, object, str]:
    location = ".".join(_location_part(part) for part in item["loc"])
    field = f"{prefix}.{location}" if prefix and location else (prefix or location or "<root>")
    value = item.get("input")
    if item["type"] == "missing":
        return field, "<missing>", "a required field"
    if item["type"] == "extra_forbidden":
        return field, value, "no such field (unknown key)"
    if isinstance(value, dict):
        value = "{...}"
    return field, value, accepted_text(item)


# A value checked outside a file (a sweep axis, a command-line option) by the rules of a schema field: no inf/nan,
# but a float that is a whole number is taken as an integer (a TOML array of numbers reaches a sweep as floats)
_LENIENT = ConfigDict(allow_inf_nan=False)


@functools.cache
def _field_adapter(model: type[BaseModel], name: str) -> TypeAdapter:
    field = model.model_fields[name]
    annotation = field.annotation
    if getattr(annotation, "__args__", None) and type(None) in annotation.__args__:  # `float | None`: the float
        annotation = next(a for a in annotation.__args__ if a is not type(None))
    # (the tuple form, not Annotated[a, *m]: that needs Python 3.11)
    return TypeAdapter(Annotated[(annotation, *field.metadata)] if field.metadata else annotation, config=_LENIENT)


def check_field(field: str, value, model: type[BaseModel], name: str, source: str):
    """``value`` if ``model``'s field ``name`` takes it, else an ``InputError`` on ``field`` that says what is
    accepted, ``as`` the ``source`` whose rules those are (``the scene's render.fps``)."""
    try:
        return _field_adapter(model, name).validate_python(value)
    except ValidationError as error:
        raise InputError(field, value, f"{accepted_text(error.errors()[0])}, as {source}") from None


def accepted_text(item: dict) -> str:
    """What pydantic's error ``item`` says is accepted, as a phrase that reads after "accepted" (``> 0``, ``< 1``, ``a
    number``), not pydantic's sentence (``Input should be less than 1``)."""
    kind, context = item["type"], item.get("ctx") or {}
    if kind in _BOUNDS:
        symbol, key = _BOUNDS[kind]
        return f"{symbol} {_number(context[key])}"
    if kind in _PHRASES:
        return _PHRASES[kind]
    if kind == "literal_error":
        return f"one of {context['expected']}"
    if kind in ("too_short", "too_long"):
        count = context["min_length" if kind == "too_short" else "max_length"]
        return f"{'at least' if kind == 'too_short' else 'at most'} {count} item{'s' if count != 1 else ''}"
    message = item["msg"]
    for prefix in ("Input should be ", "Value error, ", "Assertion failed, "):  # a model validator's own phrase
        message = message.removeprefix(prefix)
    return message


# pydantic's bound errors: the comparison the value failed, and the key of its bound in the error's ctx
_BOUNDS = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"), "less_than": ("<", "lt"),
           "less_than_equal": ("<=", "le")}
_PHRASES = {
    "float_parsing": "a number", "float_type": "a number", "int_parsing": "an integer", "int_type": "an integer",
    "int_from_float": "an integer", "finite_number": "a finite number", "bool_parsing": "true or false",
    "bool_type": "true or false", "string_type": "text (a quoted string)", "list_type": "a list",
    "dict_type": "a table", "model_type": "a table", "model_attributes_type": "a table",
}


def _number(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)
