"""A self-contained HTML report from one Jinja2 template (``templates/report.html.j2``).

The report is built from plain blocks (:class:`Paragraph`, :class:`Table`, :class:`Figure`,
:class:`Pre`, :class:`Details`) grouped in :class:`Section` s; the template renders them with
autoescaping on, so every text is escaped exactly once. Figures are embedded as base64 PNG:
the page needs no external resource.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

#: CSS class of each verdict level in a table cell.
VERDICT_CLASS = {
    "reproduced": "ok",
    "same direction, different size": "size",
    "not reproduced": "bad",
    "inconclusive": "na",
}


@dataclass(frozen=True)
class Paragraph:
    text: str
    note: bool = False
    kind: str = "paragraph"


@dataclass(frozen=True)
class Cell:
    text: str
    css: str = ""


@dataclass(frozen=True)
class Table:
    """A table; ``classes[i][j]`` optionally styles a cell (numbers are right-aligned)."""

    header: Sequence[str]
    rows: Sequence[Sequence[object]]
    classes: Sequence[Sequence[str | None]] | None = None
    title: str = ""
    note: str = ""
    kind: str = "table"

    def cells(self) -> list[list[Cell]]:
        out = []
        for i, row in enumerate(self.rows):
            cells = []
            for j, value in enumerate(row):
                css = (self.classes[i][j] if self.classes is not None else None) or ""
                if not css and isinstance(value, int | float) and not isinstance(value, bool):
                    css = "num"
                cells.append(Cell(str(value), css))
            out.append(cells)
        return out


@dataclass(frozen=True)
class Figure:
    """A PNG embedded as a data URI, with its caption (what is plotted, over what)."""

    path: Path
    caption: str
    kind: str = "figure"
    #: Optional relative link after the caption (e.g. the animated view of the run shown).
    link: str = ""
    link_text: str = ""

    @property
    def data_uri(self) -> str:
        data = base64.b64encode(Path(self.path).read_bytes()).decode("ascii")
        return f"data:image/png;base64,{data}"


@dataclass(frozen=True)
class Pre:
    text: str
    title: str = ""
    kind: str = "pre"


@dataclass(frozen=True)
class Details:
    summary: str
    blocks: Sequence[object] = field(default_factory=list)
    kind: str = "details"


@dataclass(frozen=True)
class Section:
    """One ``<h2>`` section: a title, an anchor and its blocks."""

    title: str
    blocks: Sequence[object]
    anchor: str


def verdict_cell_class(verdict: str) -> str:
    return VERDICT_CLASS.get(verdict, "")


@lru_cache(maxsize=1)
def _template():
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    env = Environment(
        loader=PackageLoader("ugvnet.report", "templates"),
        autoescape=select_autoescape(["html", "j2"], default_for_string=True),
        undefined=StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    return env.get_template("report.html.j2")


def render(title: str, intro: Sequence[object], sections: Sequence[Section]) -> str:
    """The whole document."""
    return _template().render(title=title, intro=list(intro), sections=list(sections))
