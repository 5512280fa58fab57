"""The page in headless Chromium: what it draws is what the run did (skipped without it)."""

import importlib.util

import numpy as np
import pytest

from ugvnet.view.headless import Browser, find_chromium
from ugvnet.view.page import write_page

from .scenarios import chain_run, held_route, mobile_run, mobile_truncated

pytestmark = [
    pytest.mark.skipif(find_chromium() is None, reason="chromium is not installed"),
    pytest.mark.skipif(
        importlib.util.find_spec("websocket") is None,
        reason="websocket-client (test extra) is not installed",
    ),
]


@pytest.fixture(scope="module")
def browser():
    with Browser(width=1000, height=800) as b:
        yield b


@pytest.fixture(scope="module")
def mobile_page(tmp_path_factory):
    path = tmp_path_factory.mktemp("page") / "run.html"
    write_page(path, [mobile_run("aodv")[2]])
    return path


def test_page_at_5_and_60_s_shows_the_run(browser, mobile_page) -> None:
    result = mobile_run("aodv")[0]
    shots = {}
    for t in (5.0, 60.0):
        browser.open(f"{mobile_page.as_uri()}#t={t:g}")
        state = browser.evaluate("window.ugvnetView.panels[0]")
        assert browser.evaluate("window.ugvnetView.t") == t
        err = np.hypot(*(np.array(state["positions"]) - result.topology.positions(t)).T)
        assert err.max() <= 1.0
        truncated = mobile_truncated(t)
        drawn = {r["flow"]: r["path"] for r in state["routes"]}
        for flow, (src, dst) in enumerate(result.flows):
            assert drawn[flow] == held_route(truncated, src, dst, t)
        shots[t] = browser.screenshot()
    assert shots[5.0] != shots[60.0]
    assert browser.errors == []
    assert browser.evaluate("window.ugvnetView.errors") == []


def test_time_beyond_the_end_clamps_to_the_end(browser, mobile_page) -> None:
    browser.open(f"{mobile_page.as_uri()}#t=1e6")
    assert browser.evaluate("window.ugvnetView.t") == 70.0
    browser.evaluate("window.location.hash = 't=-5'")
    browser.wait_for("window.ugvnetView.t === 0")


def test_static_chain_draws_exactly_the_hops_of_the_paths(browser, tmp_path) -> None:
    result, doc = chain_run()
    write_page(tmp_path / "chain.html", [doc])
    browser.open((tmp_path / "chain.html").as_uri())
    # step the clock finer than a mark stays drawn and collect every hop the page drew
    drawn = browser.evaluate(
        """(() => { const v = window.ugvnetView, seen = new Map();
        for (let t = 0; t <= v.duration; t += 0.05) {
          v.seek(t);
          for (const h of v.panels[0].hops) seen.set(`${h.uid}/${h.from}/${h.to}`, h);
        }
        return Array.from(seen.values()); })()"""
    )
    got = sorted((h["uid"], h["from"], h["to"], round(h["t"], 4)) for h in drawn)
    want = sorted((uid, s, r, round(t, 4)) for uid, p in result.paths.items() for t, s, r in p)
    assert got == want
    assert len(want) == 3 * result.metrics["received"] > 0
