"""Campaign files written for the old campaign schema: their keys renamed to the one schema.

Before the campaign schema became "a ``simulate`` configuration plus sweep axes", a campaign
file had its own names (``network.range_m``, ``network.rician_k``, ``traffic.packet_bytes``,
``protocols``, ``sweep.n_nodes``, ...) and its own defaults (Rician channel, seed 2016, 100 s
runs, N = 50..125, the paper's three protocols, 45 m/s). :func:`upgrade` rewrites such a file
into the new names, keeping what it meant: each old key moves to its new key, and where the
file relied on an old default that differs from the new one, that default is written in.
Each old key gives one :class:`~ugvnet.errors.DeprecatedKeyWarning` naming its new key.

A file is *old-style* when it holds at least one old key (:data:`RENAMED`); a file without
any is read with the new schema and its defaults.
"""

from __future__ import annotations

import copy
import warnings
from dataclasses import dataclass, field
from typing import Any

from ugvnet.errors import DeprecatedKeyWarning, InputError
from ugvnet.experiments.paths import get_path, has_path, pop_path, set_path

#: Old key -> its new key (docs/experiments.md, "Old campaign keys").
RENAMED: dict[str, str] = {
    "protocols": "sweep.protocol.name",
    "network.area_m": "area.width_m, area.height_m",
    "network.range_m": "channel.range_m",
    "network.channel": "channel.model",
    "network.rician_k": "channel.k_factor",
    "network.collisions": "link.collisions",
    "network.mac": "link.mac",
    "mobility.speed_mps": "mobility.params (the model's speed parameter, e.g. speed_mps)",
    "mobility.pause_s": "mobility.params.pause_s",
    "traffic.packet_bytes": "traffic.size_bytes",
    "sweep.n_nodes": "sweep.nodes",
}

#: Old defaults that differ from the new schema's, as new key -> value; written into an
#: old-style file that does not set them, so it means what it meant.
OLD_DEFAULTS: dict[str, Any] = {
    "seed": 2016,
    "duration_s": 100.0,
    "channel.model": "rician",
    "sweep.nodes": [50, 75, 100, 125],
    "sweep.protocol.name": ["aodv", "locpred", "locpred-let"],
}
#: The old generic mobility settings' defaults (m/s, s).
OLD_SPEED_MPS = 45.0
OLD_PAUSE_S = 0.0

#: The plain (one-value) renames, old key -> new key.
_MOVES = {
    "network.range_m": "channel.range_m",
    "network.channel": "channel.model",
    "network.rician_k": "channel.k_factor",
    "network.collisions": "link.collisions",
    "network.mac": "link.mac",
    "traffic.packet_bytes": "traffic.size_bytes",
}


def is_old_style(data: dict[str, Any]) -> bool:
    """Whether ``data`` (a parsed campaign file) uses at least one old key."""
    return any(has_path(data, key) for key in RENAMED)


def _sweep_axis(data: dict[str, Any], axis: str) -> bool:
    """Whether the new-style ``[sweep]`` of ``data`` already has the axis ``axis`` (written
    as a quoted dotted key or as nested tables)."""
    sweep = data.get("sweep")
    return isinstance(sweep, dict) and (axis in sweep or has_path(sweep, axis))


def _refuse_both(old: str, new: str, value: Any) -> None:
    raise InputError(old, value, f"{new} alone (this file sets both the old key and its new one)")


@dataclass
class Upgrade:
    """An upgraded campaign file: ``data`` in the new names, the deprecation ``notes`` (one
    per old key, plus one for the old defaults written in) and ``old_names`` (new key -> the
    old key the file wrote), so that an error can name the key as the file spells it."""

    data: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    old_names: dict[str, str] = field(default_factory=dict)

    def name_as_written(self, key: str) -> str:
        """``key`` (an error's field) with a renamed prefix spelled as the file has it."""
        for new, old in self.old_names.items():
            if key == new or key.startswith(new + "."):
                return old + key[len(new) :]
        return key


#: Sections that must be tables for the old keys to move into them.
_SECTIONS = ("network", "mobility", "traffic", "sweep", "channel", "link", "area")

#: Old key -> the new key an error about its value is reported under.
_ERROR_NAMES = {
    "network.range_m": "channel.range_m",
    "network.channel": "channel.model",
    "network.rician_k": "channel.k_factor",
    "network.collisions": "link.collisions",
    "network.mac": "link.mac",
    "network.area_m": "area",
    "traffic.packet_bytes": "traffic.size_bytes",
    "protocols": "sweep.protocol.name",
    "sweep.n_nodes": "sweep.nodes",
}


def upgrade(data: dict[str, Any]) -> Upgrade:
    """``data`` in the new names, with its deprecation notes; ``data`` unchanged and no
    notes when it is not old-style. :class:`InputError` when a file sets an old key and its
    new one, or an old section is not a table."""
    if not isinstance(data, dict) or not is_old_style(data):
        return Upgrade(data)
    for section in _SECTIONS:
        if section in data and not isinstance(data[section], dict):
            raise InputError(section, data[section], "a table")
    out = copy.deepcopy(data)
    result = Upgrade(out)
    notes = result.notes

    def note(old: str) -> None:
        notes.append(f"campaign key {old} is deprecated; it is now {RENAMED[old]}")
        if old in _ERROR_NAMES:
            result.old_names[_ERROR_NAMES[old]] = old

    for old, new in _MOVES.items():
        if has_path(out, old):
            if has_path(out, new):
                _refuse_both(old, new, get_path(out, old))
            out = set_path(out, new, pop_path(out, old))
            note(old)
    if has_path(out, "network.area_m"):
        area = pop_path(out, "network.area_m")
        if "area" in out:
            _refuse_both("network.area_m", "area", area)
        if not (isinstance(area, list | tuple) and len(area) == 2):
            raise InputError("network.area_m", area, "[width_m, height_m] in metres")
        out["area"] = {"width_m": area[0], "height_m": area[1]}
        note("network.area_m")
    if isinstance(out.get("network"), dict) and not out["network"]:
        del out["network"]  # every key moved
    for old, axis in (("protocols", "protocol.name"), ("sweep.n_nodes", "nodes")):
        if has_path(out, old):
            values = pop_path(out, old)
            if _sweep_axis(out, axis):
                _refuse_both(old, f"sweep.{axis}", values)
            out.setdefault("sweep", {})[axis] = values
            note(old)
    applied = _upgrade_mobility(out, note)
    for key, value in OLD_DEFAULTS.items():
        is_axis = key.startswith("sweep.")
        present = _sweep_axis(out, key.removeprefix("sweep.")) if is_axis else has_path(out, key)
        if is_axis and not present and has_path(out, key.removeprefix("sweep.")):
            continue  # the base sets the value; no axis needed
        if not present:
            if is_axis:
                out.setdefault("sweep", {})[key.removeprefix("sweep.")] = list(value)
            else:
                out = set_path(out, key, value)
            applied.append(f"{key} = {value!r}")
    if applied:
        notes.append(
            "an old-style campaign file keeps the old campaign defaults: "
            + ", ".join(applied)
            + " (write them into the file to read it with the new schema)"
        )
    result.data = out
    return result


def _upgrade_mobility(out: dict[str, Any], note: Any) -> list[str]:
    """``mobility.speed_mps`` and ``mobility.pause_s`` -> the model's own ``params`` (the
    mapping each model registers, :func:`ugvnet.mobility.registry.campaign_params`); returns
    the old defaults it wrote in."""
    from ugvnet.mobility import registry

    mobility = out.get("mobility")
    if mobility is not None and not isinstance(mobility, dict):
        return []  # not a table: the schema reports it
    mobility = dict(mobility or {})
    old_keys = [k for k in ("speed_mps", "pause_s") if k in mobility]
    if "params" in mobility:
        if old_keys:
            _refuse_both(f"mobility.{old_keys[0]}", "mobility.params", mobility[old_keys[0]])
        return []
    speed = mobility.pop("speed_mps", OLD_SPEED_MPS)
    pause = mobility.pop("pause_s", OLD_PAUSE_S)
    for key in old_keys:
        note(f"mobility.{key}")
    model = mobility.get("model", "rwp")
    try:
        registry.MOBILITY_REGISTRY.validate(model)
    except ValueError:
        out["mobility"] = mobility  # an unknown model: the schema names it
        return []
    for key, value in (("speed_mps", speed), ("pause_s", pause)):
        if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
            raise InputError(f"mobility.{key}", value, "a number >= 0")
    mobility["params"] = registry.campaign_params(model, float(speed), float(pause))
    out["mobility"] = mobility
    if len(old_keys) == 2:
        return []
    return [f"mobility.params = {mobility['params']!r}"]


def warn(notes: list[str]) -> None:
    """Issue each note as a :class:`DeprecatedKeyWarning` (shown once per process)."""
    for text in notes:
        warnings.warn(text, DeprecatedKeyWarning, stacklevel=3)
