"""`ugvnet emulate` with stderr not a terminal: a timestamped progress line per interval
(1 s here through UGVNET_PROGRESS_INTERVAL_S) from the set-up to the end of the run."""

from __future__ import annotations

import json
import re
import subprocess

from tests.live.conftest import needs_netns
from tests.live.test_exits import T_TOPOLOGY, _cli

pytestmark = needs_netns

LINE = re.compile(r"^\d\d:\d\d:\d\d ugvnet emulate: (.*) \((\d+) s elapsed\)$")


def test_emulate_reports_the_wall_clock_seconds_emulated(tmp_path, run_id, clean_host, monkeypatch):
    monkeypatch.setenv("UGVNET_PROGRESS_INTERVAL_S", "1")
    cfg = tmp_path / "t.toml"
    cfg.write_text(T_TOPOLOGY)
    proc = _cli(
        "emulate", "--duration", "4", "--prefix", run_id, "--json",
        config=cfg, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    statuses = [m[1] for m in map(LINE.match, err.splitlines()) if m]
    emulated = [int(m[1]) for s in statuses if (m := re.match(r"emulated (\d+) of 4 s", s))]
    assert len(emulated) >= 2, err  # one line a second over a 4 s run
    assert emulated == sorted(emulated), statuses
    assert json.loads(out)["sent"] > 0  # --json keeps stdout one JSON object
