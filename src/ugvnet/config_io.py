"""Loading TOML configuration into pydantic models with one-line errors.

Configuration is data, validated once at the edge (here); inner code trusts it.
"""

from __future__ import annotations

import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from ugvnet.errors import InputError

ModelT = TypeVar("ModelT", bound=BaseModel)

#: Largest configuration file read, in bytes (a configuration is a few kB; a bigger file is
#: almost certainly the wrong file).
MAX_TOML_BYTES = 4 * 1024 * 1024
#: Deepest nesting of tables and arrays accepted in a TOML file. Our schemas nest 3 levels;
#: the limit keeps the recursive TOML parser and validators far from Python's stack limit.
MAX_TOML_DEPTH = 32


class StrictModel(BaseModel):
    """Base for every configuration model: unknown keys are rejected, values are validated
    on assignment too, and models are immutable once built.

    Numbers are strict: a boolean is not a number (``seed = true`` is refused), and NaN or
    infinity are refused everywhere (an unbounded setting is ``None`` where the schema has
    one, never ``inf``).
    """

    model_config = ConfigDict(
        extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False
    )

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_as_number(cls, value: Any, info: Any) -> Any:
        if _holds_bool(value) and info.field_name is not None:
            field = cls.model_fields.get(info.field_name)
            if field is not None and not _admits_bool(field.annotation):
                raise ValueError("a number, not true/false")
        return value


def _holds_bool(value: Any) -> bool:
    """Whether ``value`` is a boolean or a list/tuple holding one (at any depth)."""
    if isinstance(value, bool):
        return True
    if isinstance(value, list | tuple):
        return any(_holds_bool(v) for v in value)
    return False


def _admits_bool(annotation: Any) -> bool:
    """Whether ``annotation`` accepts a boolean as itself (``bool``, ``Any``, a union with
    ``bool``, a ``dict`` of anything)."""
    if annotation is bool or annotation is Any:
        return True
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _admits_bool(typing.get_args(annotation)[0])
    if origin is typing.Literal:
        return any(isinstance(a, bool) for a in typing.get_args(annotation))
    if origin in (typing.Union, types.UnionType, list, tuple, set, frozenset):
        return any(_admits_bool(a) for a in typing.get_args(annotation))
    return origin is dict or (isinstance(annotation, type) and issubclass(annotation, BaseModel))


def _nesting_depth(text: str) -> int:
    """Upper bound of the table/array nesting of TOML ``text``: brackets and braces outside
    strings, and the dots of dotted keys and table headers (over-counting only makes the
    check stricter). Checked before parsing: the parser recurses, and is slow, on deep
    nesting."""
    depth = deepest = 0
    key_dots = 0  # dots of a dotted key or table header on the current line
    in_key = True  # before the line's first "=" (a key or a [table.header])
    quote = ""
    escaped = False
    for ch in text:
        if quote:
            if escaped:
                escaped = False
            elif ch == "\\" and quote == '"':
                escaped = True
            elif ch == quote:
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth = max(0, depth - 1)
        elif ch == "=":
            in_key = False
        elif ch == "\n":
            in_key, key_dots = True, 0
        elif ch == "." and in_key:
            key_dots += 1
            deepest = max(deepest, key_dots + 1)
    return deepest


def parse_toml(text: str, field: str = "config", source: str = "<text>") -> dict[str, Any]:
    """Parse TOML ``text``; a syntax error or too deep nesting is an :class:`InputError`."""
    too_deep = f"TOML nested at most {MAX_TOML_DEPTH} levels deep"
    if _nesting_depth(text) > MAX_TOML_DEPTH:
        raise InputError(field, source, too_deep)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(field, source, f"valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(field, source, too_deep) from None
    if _data_depth(data) > MAX_TOML_DEPTH:  # dotted keys nest without any bracket
        raise InputError(field, source, too_deep)
    return data


def _data_depth(data: Any) -> int:
    """Nesting depth of parsed TOML (tables and arrays), computed without recursion."""
    deepest = 0
    stack = [(data, 1)]
    while stack:
        value, depth = stack.pop()
        deepest = max(deepest, depth)
        if depth > MAX_TOML_DEPTH:
            break
        children = value.values() if isinstance(value, dict) else value
        stack.extend((v, depth + 1) for v in children if isinstance(v, dict | list))
    return deepest


def read_toml(path: str | Path, field: str = "config") -> dict[str, Any]:
    """Read a TOML file, turning a missing, binary, huge, deeply nested or malformed file
    into :class:`InputError`."""
    p = Path(path)
    if not p.is_file():
        raise InputError(field, str(p), "an existing, readable TOML file")
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_TOML_BYTES + 1)
    except OSError as exc:
        raise InputError(field, str(p), f"a readable TOML file ({exc.strerror})") from None
    if len(raw) > MAX_TOML_BYTES:
        raise InputError(field, str(p), f"a TOML file of at most {MAX_TOML_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(field, str(p), "a UTF-8 text file (this one is binary)") from None
    if "\x00" in text:
        raise InputError(field, str(p), "a UTF-8 text file (this one is binary)")
    return parse_toml(text, field, str(p))


def _known_keys(model: type[BaseModel] | None, loc: tuple[Any, ...]) -> list[str] | None:
    """Field names of the (sub-)model that holds the key at ``loc``, when it can be found."""
    for part in loc[:-1]:
        if model is None:
            return None
        if isinstance(part, int):
            continue  # an index into a list of sub-models
        field = model.model_fields.get(str(part))
        if field is None:
            return None
        model = _model_in(field.annotation)
    return sorted(model.model_fields) if model is not None else None


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside an annotation such as ``Sub``, ``list[Sub]``, ``Sub | None``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _model_in(arg)
        if found is not None:
            return found
    return None


_UNION_TAG = re.compile(
    r"^(constrained-|function-|lax-|json-|nullable|tuple\[|list\[|dict\[|union\[|literal\[|"
    r"float$|int$|str$|bool$|none$|is-instance)"
)


def _is_union_tag(part: Any) -> bool:
    """Whether a pydantic error-location part names a union member rather than a key."""
    return isinstance(part, str) and bool(_UNION_TAG.match(part))


def validation_error_to_input_error(
    exc: ValidationError, prefix: str = "", model: type[BaseModel] | None = None
) -> InputError:
    """Convert the first problem of a pydantic ValidationError into an InputError."""
    err = exc.errors()[0]
    loc_parts = tuple(part for part in err.get("loc", ()) if not _is_union_tag(part))
    inner = (err.get("ctx") or {}).get("error")
    if isinstance(inner, InputError):  # a validator named the key itself, relative to loc
        loc_parts = (*loc_parts, inner.field)
    loc = ".".join(str(part) for part in loc_parts)
    field = f"{prefix}.{loc}" if prefix and loc else (loc or prefix or "config")
    if isinstance(inner, InputError):
        return InputError(field, inner.value, inner.allowed)
    value = err.get("input")
    kind = err.get("type", "")
    if kind == "extra_forbidden":
        keys = _known_keys(model, loc_parts)
        allowed = "one of " + ", ".join(keys) if keys else "a key the schema defines"
        return InputError(field, value, f"{allowed} (unknown key)")
    return InputError(field, value, plain_rule(err))


def plain_rule(err: Any) -> str:
    """What a pydantic error says is allowed, in plain words (``"a number > 0"``), without
    pydantic's phrasing; falls back to pydantic's message for rare error kinds."""
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    bounds = {
        "greater_than": ("> ", "gt"),
        "greater_than_equal": (">= ", "ge"),
        "less_than": ("< ", "lt"),
        "less_than_equal": ("<= ", "le"),
    }
    if kind in bounds:
        op, key = bounds[kind]
        bound = ctx.get(key)
        return f"a number {op}{format(bound, '.6g') if isinstance(bound, float) else bound}"
    if kind == "finite_number":
        return "a finite number (not nan or inf)"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return "a whole number"
    if kind in ("float_type", "float_parsing"):
        return "a number"
    if kind in ("bool_type", "bool_parsing"):
        return "true or false"
    if kind in ("string_type", "path_type"):
        return "a text string"
    if kind == "literal_error":
        return "one of " + str(ctx.get("expected", "")).replace("'", "")
    if kind == "string_pattern_mismatch":
        return f"text matching {ctx.get('pattern')}"
    if kind in ("too_short", "too_long"):
        word = "at least" if kind == "too_short" else "at most"
        count = ctx.get("min_length", ctx.get("max_length"))
        return f"{word} {count} item{'s' if count != 1 else ''}"
    if kind in ("list_type", "tuple_type"):
        return "a list"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return "a table"
    if kind == "missing":
        return "a value (this key is required)"
    if kind == "int_too_big" or kind == "float_too_big":
        return "a smaller number"
    msg = str(err.get("msg", "a valid value"))
    for prefix in ("Value error, ", "Assertion failed, "):
        msg = msg.removeprefix(prefix)
    return msg


def build_model(model: type[ModelT], data: dict[str, Any], prefix: str = "") -> ModelT:
    """Validate ``data`` into ``model``; raise :class:`InputError` on the first problem."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise validation_error_to_input_error(exc, prefix, model) from None


def load_model(model: type[ModelT], path: str | Path, prefix: str = "") -> ModelT:
    """Read a TOML file and validate it into ``model``."""
    return build_model(model, read_toml(path), prefix)
