"""Static topology snapshots for papers: nodes, links in range and flow routes at given
times, as PNG and SVG, one panel per run (paired runs side by side).

Uses matplotlib's object-oriented API only (``Figure`` + the Agg/SVG canvases through
``Figure.savefig``): no pyplot state, no backend switching.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from ugvnet.errors import InputError
from ugvnet.view.runfile import check_times, links_at, positions_at, routes_at

FLOW_COLOURS = ("#1f77b4", "#e377c2", "#17becf", "#393b79", "#bcbd22", "#637939")


def snapshot_figure(runs: list[dict[str, Any]], t_s: float) -> Figure:
    """A figure with one panel per run at ``t_s``."""
    meta = runs[0]["meta"]
    aspect = meta["height_m"] / meta["width_m"]
    width = 4.2 * len(runs)
    fig = Figure(figsize=(width, 4.2 * aspect + 0.6), layout="constrained")
    axes = fig.subplots(1, len(runs), squeeze=False)[0]
    for ax, run in zip(axes, runs, strict=True):
        draw_snapshot(ax, run, t_s)
    return fig


def draw_snapshot(ax: Any, run: dict[str, Any], t_s: float) -> None:
    """Draw ``run`` at ``t_s`` on the matplotlib axes ``ax``."""
    meta = run["meta"]
    pos = positions_at(run, t_s)
    for i, j in links_at(pos, meta["range_m"]):
        ax.plot(*pos[[i, j]].T, color="0.8", lw=0.6, zorder=1)
    for flow, path in enumerate(routes_at(run, t_s)):
        if len(path) < 2:
            continue
        complete = path[-1] == meta["flows"][flow][1]
        ax.plot(
            *pos[path].T,
            color=FLOW_COLOURS[flow % len(FLOW_COLOURS)],
            lw=3,
            alpha=0.6,
            ls="-" if complete else "--",
            zorder=2,
            label=f"flow {meta['flows'][flow][0]}→{meta['flows'][flow][1]}",
        )
    stations = run.get("stations") or []
    if stations:
        xs, ys = zip(*stations, strict=True)
        ax.scatter(xs, ys, marker="s", s=18, color="0.35", zorder=2, label="base station")
    ax.scatter(pos[:, 0], pos[:, 1], s=14, color="#2c3e50", zorder=3)
    if meta["nodes"] <= 60:
        for i, (x, y) in enumerate(pos):
            ax.annotate(str(i), (x, y), xytext=(2, 2), textcoords="offset points", fontsize=6)
    ax.set_xlim(0, meta["width_m"])
    ax.set_ylim(0, meta["height_m"])
    ax.set_aspect("equal")
    ax.set_title(f"{meta['protocol']}, t = {t_s:g} s", fontsize=9)
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6, loc="upper right")


def write_snapshots(
    runs: list[dict[str, Any]], times_s: list[float], out_dir: str | Path
) -> list[Path]:
    """Write ``snapshot_t<time>.png`` and ``.svg`` for each time into ``out_dir``."""
    check_times(runs, times_s, "snapshot")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("out", str(out_dir), f"a directory we can create ({exc})") from None
    written = []
    for t in times_s:
        fig = snapshot_figure(runs, t)
        for ext in ("png", "svg"):
            path = out / f"snapshot_t{t:g}.{ext}"
            fig.savefig(path, dpi=150)
            written.append(path)
    return written


def parse_times(text: str) -> list[float]:
    """``"5,60"`` -> [5.0, 60.0]; :class:`InputError` on anything else."""
    try:
        times = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise InputError("snapshot", text, "comma-separated times in seconds, e.g. 5,60") from None
    if not times:
        raise InputError("snapshot", text, "comma-separated times in seconds, e.g. 5,60")
    return times
