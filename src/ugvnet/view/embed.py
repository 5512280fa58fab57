"""What the HTML report embeds: one paired snapshot and a link to the animated view.

For :mod:`ugvnet.report` (which only reads): given a saved-run file (for a campaign,
written by :func:`ugvnet.experiments.run_view.save_cell_view`), write the view page and a
snapshot PNG next to the report and say what to show: the picture, its caption and the
link, as plain data (the report's template does the HTML and its escaping).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ugvnet.view.page import write_page
from ugvnet.view.runfile import check_times, duration_s, load_run
from ugvnet.view.snapshot import snapshot_figure


@dataclass(frozen=True)
class ReportView:
    """A paired snapshot (``png``) at ``t_s`` and the relative ``link`` to its view page."""

    png: Path
    caption: str
    link: str
    t_s: float


def report_view(saved: str | Path, report_dir: str | Path, t_s: float | None = None) -> ReportView:
    """Write ``report_dir/view/<name>.html`` (the animated page) and ``<name>.png`` (the
    snapshot at ``t_s``, default mid-run) for the runs in ``saved``."""
    runs = load_run(saved)
    t = duration_s(runs[0]) / 2 if t_s is None else float(t_s)
    check_times(runs, [t], "snapshot")
    stem = Path(saved).name.split(".")[0]
    view_dir = Path(report_dir) / "view"
    view_dir.mkdir(parents=True, exist_ok=True)
    page = view_dir / f"{stem}.html"
    write_page(page, runs)
    png = view_dir / f"{stem}.png"
    snapshot_figure(runs, t).savefig(png, format="png", dpi=110)
    meta = runs[0]["meta"]
    protocols = ", ".join(r["meta"]["protocol"] for r in runs)
    caption = (
        f"{protocols} on the same motion at t = {t:g} s ({meta['nodes']} nodes, "
        f"{meta['duration_s']:g} s, seed {meta['seed']}): nodes, links in range (grey) and "
        "each flow's route from the routers' tables."
    )
    link = os.path.relpath(page, Path(report_dir)).replace(os.sep, "/") + f"#t={t:g}"
    return ReportView(png, caption, link, t)
