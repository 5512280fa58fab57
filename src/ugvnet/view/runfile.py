"""The saved-run file: one or several runs (paired protocols) as gzip-compressed JSON.

A file is ``{"format": "ugvnet-run", "version": 1, "runs": [run, ...]}``; each ``run`` is
the document whose layout docs/view.md describes (``meta``, ``positions``, ``hops``, ...).
This module reads and writes such files and answers the two questions the static figures
need (where every node is, which route each flow has, at a time); it does not know how a
run was produced.
"""

from __future__ import annotations

import gzip
import json
import zlib
from bisect import bisect_right
from pathlib import Path
from typing import Any

import numpy as np

from ugvnet.errors import InputError

FORMAT = "ugvnet-run"
VERSION = 1
#: Keys every run document must have (the rest is optional: control, routes, tables, ...).
REQUIRED_KEYS = ("meta", "positions", "hops", "generated", "delivered")


def save_run(path: str | Path, runs: list[dict[str, Any]]) -> Path:
    """Write ``runs`` (one, or several sharing one motion) to ``path``; returns the path."""
    target = Path(path)
    body = json.dumps(
        {"format": FORMAT, "version": VERSION, "runs": runs}, separators=(",", ":")
    ).encode()
    try:
        target.write_bytes(gzip.compress(body, compresslevel=6, mtime=0))
    except OSError as exc:
        raise InputError("save-run", str(path), f"a writable file path ({exc})") from None
    return target


def load_run(path: str | Path) -> list[dict[str, Any]]:
    """The runs of a saved-run file; :class:`InputError` when it is missing or not one."""
    source = Path(path)
    allowed = f"a run saved with 'ugvnet simulate --save-run' ({FORMAT} version {VERSION})"
    try:
        raw = source.read_bytes()
    except OSError as exc:
        raise InputError("run", str(path), f"an existing readable file ({exc.strerror})") from None
    try:
        data = json.loads(gzip.decompress(raw))
    except (OSError, EOFError, zlib.error, UnicodeDecodeError, ValueError):
        raise InputError("run", str(path), allowed) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError("run", str(path), allowed)
    if data.get("version") != VERSION:
        raise InputError("run.version", data.get("version"), f"{VERSION}")
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise InputError("run", str(path), allowed)
    for run in runs:
        if not isinstance(run, dict) or any(key not in run for key in REQUIRED_KEYS):
            raise InputError("run", str(path), allowed)
    return runs


def duration_s(run: dict[str, Any]) -> float:
    """The run's simulated duration in seconds."""
    return float(run["meta"]["duration_s"])


def check_times(runs: list[dict[str, Any]], times_s: list[float], field: str) -> None:
    """:class:`InputError` unless every time lies in ``[0, duration]`` of the runs."""
    end = min(duration_s(r) for r in runs)
    for t in times_s:
        if not 0.0 <= t <= end:
            raise InputError(field, t, f"times in [0, {end:g}] s (the run's duration)")


def positions_at(run: dict[str, Any], t_s: float) -> np.ndarray:
    """Every node's position (N, 2) in metres at ``t_s``, by linear interpolation of the
    keyframes (clamped to the first and last keyframe)."""
    out = np.empty((len(run["positions"]), 2))
    for i, key in enumerate(run["positions"]):
        out[i, 0] = np.interp(t_s, key["t"], key["x"])
        out[i, 1] = np.interp(t_s, key["t"], key["y"])
    return out


def routes_at(run: dict[str, Any], t_s: float) -> list[list[int]]:
    """Each flow's route at ``t_s`` (the routers' next hops from the source on; a route not
    ending at the destination stops where no valid route was held); empty without routes."""
    out = []
    for history in run.get("routes", []):
        k = bisect_right(history["t"], t_s) - 1
        out.append(list(history["path"][k]) if k >= 0 else [])
    return out


def links_at(positions_m: np.ndarray, range_m: float) -> list[tuple[int, int]]:
    """Node pairs ``(i, j)``, ``i < j``, at most ``range_m`` apart."""
    d = np.hypot(*(positions_m[:, None, :] - positions_m[None, :, :]).transpose(2, 0, 1))
    i, j = np.nonzero(np.triu(d <= range_m, k=1))
    return list(zip(i.tolist(), j.tolist(), strict=True))
