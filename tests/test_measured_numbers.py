"""Every number the README and docs quote with a ``<!--m:KEY-->`` marker equals the entry KEY
of docs/measured.json (written by benchmarks/record_measured.py from benchmark and study
outputs), to the digits shown.

Convention (docs/experiments.md, "Measured numbers"): the marker follows the quoted number
and its unit, e.g. ``912 k steps/s<!--m:ekf.1000x600.batched_steps_per_s-->`` or
``30.3×<!--m:ekf.1000x600.vs_filterpy-->``; ``k`` / ``M`` right after the number scale it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MEASURED = ROOT / "docs" / "measured.json"
MARKER = re.compile(r"<!--m:([\w.\-]+)-->")
#: The last number before a marker: digits (thousands separators allowed), an optional
#: fraction, an optional k/M scale, then only unit text up to the marker.
NUMBER = re.compile(r"([-+]?\d[\d,]*(?:\.\d+)?)(?:\s?([kM])(?![a-zA-Z]))?[^\d]*$")
SCALE = {None: 1.0, "k": 1e3, "M": 1e6}


FENCED = re.compile(r"^```.*?^```", re.S | re.M)


def quoted_numbers(text: str) -> list[tuple[str, float, float]]:
    """(key, shown value, tolerance) for every marker in ``text`` outside fenced code
    blocks (where the convention itself is shown)."""
    text = FENCED.sub("", text)
    out = []
    for match in MARKER.finditer(text):
        before = MARKER.sub("", text[max(0, match.start() - 40) : match.start()])
        num = NUMBER.search(before)
        if num is None:
            raise AssertionError(f"marker {match.group(1)} follows no number: {before!r}")
        digits, scale = num.group(1).replace(",", ""), SCALE[num.group(2)]
        decimals = len(digits.split(".")[1]) if "." in digits else 0
        tolerance = 0.5 * 10.0**-decimals * scale
        out.append((match.group(1), float(digits) * scale, tolerance))
    return out


def documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_marker_convention_reads_numbers_and_their_precision() -> None:
    text = (
        "EKF 912 k steps/s<!--m:a--> and 30.3×<!--m:b--> faster; "
        "1,234 tests<!--m:c-->, 0.95<!--m:d-->"
    )
    assert quoted_numbers(text) == [
        ("a", 912e3, 500.0),
        ("b", 30.3, pytest.approx(0.05)),
        ("c", 1234.0, 0.5),
        ("d", 0.95, pytest.approx(0.005)),
    ]


@pytest.mark.parametrize("doc", documents(), ids=lambda p: p.name)
def test_quoted_numbers_match_the_measured_file(doc: Path) -> None:
    measured = json.loads(MEASURED.read_text())
    for key, shown, tolerance in quoted_numbers(doc.read_text(encoding="utf-8")):
        assert key in measured, f"{doc.name}: {key} is not in docs/measured.json"
        value = measured[key]["value"]
        assert abs(value - shown) <= tolerance * (1 + 1e-9), (
            f"{doc.name}: {key} quoted as {shown}, measured {value} ({measured[key]['command']})"
        )


def test_every_measured_number_names_its_command() -> None:
    measured = json.loads(MEASURED.read_text())
    assert measured
    for key, entry in measured.items():
        assert isinstance(entry["value"], int | float), key
        assert entry["command"].startswith(("python ", "ugvnet ")), key


def test_the_docs_quote_measured_numbers() -> None:
    quoted = {k for d in documents() for k, _, _ in quoted_numbers(d.read_text("utf-8"))}
    assert any(k.startswith("ekf.") for k in quoted)
    assert any(k.startswith("track.paper.") for k in quoted)
