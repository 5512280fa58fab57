"""Configurations as TOML text for the report (the format users write them in).

A small writer for the data our configurations hold (``model_dump(mode="json")``): strings,
booleans, numbers, lists (nested for matrices) and tables. TOML has no null: a key whose
value is None is written as a comment saying it is not set (the model's default applies).
"""

from __future__ import annotations

import json
import math
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a TOML basic string is a JSON string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def to_toml(data: dict[str, Any], _prefix: str = "") -> str:
    """``data`` as a TOML document: scalars and lists first, then one ``[table]`` per dict."""
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []
    for key, v in data.items():
        if isinstance(v, dict):
            tables.append((f"{_prefix}{key}", v))
        elif v is None:
            lines.append(f"# {key}: not set (the default applies)")
        elif isinstance(v, list | tuple) and v and all(isinstance(x, list | tuple) for x in v):
            # A matrix: one row per line, so a 6 x 6 covariance reads as one.
            rows = ",\n".join(f"    {_value(x)}" for x in v)
            lines.append(f"{key} = [\n{rows},\n]")
        else:
            lines.append(f"{key} = {_value(v)}")
    for name, table in tables:
        lines.append("")
        lines.append(f"[{name}]")
        lines.append(to_toml(table, f"{name}.").rstrip("\n"))
    return "\n".join(line for line in lines) + "\n"
