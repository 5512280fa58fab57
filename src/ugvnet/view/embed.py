"""What the HTML report embeds: one paired snapshot and a link to the animated view.

For :mod:`ugvnet.report` (which only reads): given a saved-run file (for a campaign,
written by :func:`ugvnet.experiments.run_view.save_cell_view`), write the view page next to
the report and return a report section body with the snapshot inlined as base64 PNG.
"""

from __future__ import annotations

import base64
import html
import io
import os
from pathlib import Path

from ugvnet.view.page import write_page
from ugvnet.view.runfile import check_times, duration_s, load_run
from ugvnet.view.snapshot import snapshot_figure


def report_view_section(
    saved: str | Path, report_dir: str | Path, t_s: float | None = None
) -> tuple[str, str]:
    """``(title, body HTML)`` of a report section for the runs in ``saved``.

    Writes ``report_dir/view/<name>.html`` (the animated page) and links to it relative to
    ``report_dir/index.html``; the snapshot at ``t_s`` (default: mid-run) is inlined.
    """
    runs = load_run(saved)
    t = duration_s(runs[0]) / 2 if t_s is None else float(t_s)
    check_times(runs, [t], "snapshot")
    page = Path(report_dir) / "view" / (Path(saved).name.split(".")[0] + ".html")
    page.parent.mkdir(parents=True, exist_ok=True)
    write_page(page, runs)
    buf = io.BytesIO()
    snapshot_figure(runs, t).savefig(buf, format="png", dpi=110)
    img = base64.b64encode(buf.getvalue()).decode("ascii")
    meta = runs[0]["meta"]
    link = os.path.relpath(page, Path(report_dir)).replace(os.sep, "/")
    protocols = ", ".join(r["meta"]["protocol"] for r in runs)
    body = (
        f'<figure><img alt="topology snapshot" src="data:image/png;base64,{img}">'
        f"<figcaption>{html.escape(protocols)} on the same motion at t = {t:g} s: nodes, "
        f"links in range (grey) and each flow's route from the routers' tables. "
        f'<a href="{html.escape(link + f"#t={t:g}")}">Watch the run</a> '
        f"({meta['nodes']} nodes, {meta['duration_s']:g} s, seed {meta['seed']}).</figcaption>"
        f"</figure>"
    )
    return "One run, animated", body
