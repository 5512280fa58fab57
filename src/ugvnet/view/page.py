"""The self-contained run page: one HTML file with the data, the JS and the CSS inlined.

The front end is a small canvas renderer of our own (``assets/view.js``, no library): a
plotting library that embeds itself (Plotly, Bokeh) ships megabytes of JS and redraws
through a scene graph, while one 2D canvas per run redraws 125 nodes, their links and the
packet marks well above 30 frames per second and keeps the file small. The page is
rendered with Jinja2 (autoescaping on); the run data goes into a
``<script type="application/json">`` element with ``<`` escaped, so no value in it can end
the element.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

from ugvnet.errors import InputError


def _asset(name: str) -> str:
    return resources.files("ugvnet.view").joinpath("assets", name).read_text(encoding="utf-8")


def _raw_block(text: str, tag: str) -> Any:
    """``text`` as markup for inside ``<tag>``; refuses text that could close the tag."""
    from markupsafe import Markup

    if f"</{tag}" in text.lower():
        raise ValueError(f"asset contains '</{tag}'")
    return Markup(text)


def render_page(runs: list[dict[str, Any]], title: str | None = None) -> str:
    """The HTML page (a string) showing ``runs`` side by side on one clock."""
    from jinja2 import Environment, select_autoescape
    from markupsafe import Markup

    env = Environment(autoescape=select_autoescape(default=True, default_for_string=True))
    template = env.from_string(_asset("page.html.j2"))
    meta = runs[0]["meta"]
    protocols = ", ".join(r["meta"]["protocol"] for r in runs)
    data = json.dumps({"runs": runs}, separators=(",", ":")).replace("<", "\\u003c")
    return template.render(
        title=title or f"ugvnet run: {protocols}",
        subtitle=(
            f"{meta['nodes']} nodes, {meta['mobility']}, {meta['channel']} (range "
            f"{meta['range_m']:g} m), {meta['width_m']:g} x {meta['height_m']:g} m, "
            f"{meta['duration_s']:g} s, seed {meta['seed']}"
            + ("; same motion, flows and seeds in every panel" if len(runs) > 1 else "")
        ),
        css=_raw_block(_asset("view.css"), "style"),
        js=_raw_block(_asset("view.js"), "script"),
        data_json=Markup(data),
    )


def write_page(path: str | Path, runs: list[dict[str, Any]], title: str | None = None) -> Path:
    """Write the page of ``runs`` to ``path`` (UTF-8); returns the path."""
    target = Path(path)
    try:
        target.write_text(render_page(runs, title), encoding="utf-8")
    except OSError as exc:
        raise InputError("html", str(path), f"a writable file path ({exc})") from None
    return target
