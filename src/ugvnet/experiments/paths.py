"""Dotted paths into a :class:`~ugvnet.netsim.config.SimulationConfig` (``channel.range_m``,
``protocol.params.k_sigma``, ``services.0.params.spacing_m``): the names a campaign's sweep
axes use. A leaf module (no campaign imports): the schema, the expansion and the legacy-key
upgrade share it.

A path is checked against the models' fields: every part up to a free-form table
(``protocol.params``, ``mobility.params``, a service's ``params``) must be a field; below
such a table any key is allowed (the owning model validates it when the configuration is
built); an index selects an entry of a list (``services.0``) that the base configuration has.
"""

from __future__ import annotations

import copy
import typing
from typing import Any

from pydantic import BaseModel

from ugvnet.errors import InputError


def get_path(tree: dict[str, Any], path: str) -> Any:
    """The value at ``path`` in a nested dict (lists indexed by integer parts); KeyError if
    absent."""
    node: Any = tree
    for part in path.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def has_path(tree: dict[str, Any], path: str) -> bool:
    """Whether ``path`` is present in ``tree``."""
    try:
        get_path(tree, path)
    except (KeyError, IndexError, ValueError, TypeError):
        return False
    return True


def set_path(tree: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """A copy of ``tree`` with ``path`` set to ``value`` (missing tables are created)."""
    out = copy.deepcopy(tree)
    parts = path.split(".")
    node: Any = out
    for part in parts[:-1]:
        if isinstance(node, list):
            node = node[int(part)]
        else:
            node = node.setdefault(part, {})
    if isinstance(node, list):
        node[int(parts[-1])] = copy.deepcopy(value)
    else:
        node[parts[-1]] = copy.deepcopy(value)
    return out


def pop_path(tree: dict[str, Any], path: str) -> Any:
    """Remove ``path`` from ``tree`` in place and return its value; a table left empty is
    removed too. KeyError if absent."""
    parts = path.split(".")
    parents = [tree]
    for part in parts[:-1]:
        parents.append(parents[-1][part])
    value = parents[-1].pop(parts[-1])
    for depth in range(len(parts) - 1, 0, -1):
        if parents[depth]:
            break
        del parents[depth - 1][parts[depth - 1]]
    return value


def flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as ``{dotted path: leaf}``; anything that is not a table is a leaf.
    Keys that already contain dots (quoted TOML keys) join the same way."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict) and value:
            out.update(flatten(value, path))
        else:
            out[path] = value
    return out


def _unwrap(annotation: Any) -> Any:
    """The type inside ``Annotated[...]`` and ``X | None``."""
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, type(int | None)) and len(args) == 1:
        return _unwrap(args[0])
    return annotation


def check_path(model: type[BaseModel], path: str, base: dict[str, Any], field: str) -> None:
    """Raise :class:`InputError` (named ``field``) unless ``path`` names a setting of
    ``model``; ``base`` is the base configuration as a dict (for list lengths)."""
    parts = path.split(".")
    current: Any = model
    node: Any = base
    for i, part in enumerate(parts):
        where = ".".join(parts[:i]) or "the top level"
        if isinstance(current, type) and issubclass(current, BaseModel):
            if part not in current.model_fields:
                keys = ", ".join(sorted(current.model_fields))
                raise InputError(
                    field,
                    path,
                    f"a setting of the simulate configuration: "
                    f"{part!r} is not a key of {where} (one of {keys})",
                )
            current = _unwrap(current.model_fields[part].annotation)
            node = node.get(part) if isinstance(node, dict) else None
            continue
        origin = typing.get_origin(current)
        if origin is dict or current is dict:
            return  # a free-form table: its owner checks the keys when the config is built
        if origin in (list, tuple) or current in (list, tuple):
            length = len(node) if isinstance(node, list) else 0
            if not part.isdigit() or int(part) >= length:
                raise InputError(
                    field,
                    path,
                    f"an index 0..{length - 1} of {where} (the base has {length})"
                    if length
                    else f"an entry of {where}, which the base configuration lacks",
                )
            node = node[int(part)]
            args = typing.get_args(current)
            current = _unwrap(args[0]) if args else Any
            continue
        raise InputError(
            field,
            path,
            f"a setting of the simulate configuration: {where} is a single value, it has no keys",
        )
