"""The page is one offline file, and nothing in the run data can escape its script element."""

import json
import re

from ugvnet.view.page import render_page

from .scenarios import chain_run


def _data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="ugvnet-data">(.*?)</script>', html, re.S)
    assert m is not None
    return json.loads(m.group(1))


def test_page_is_self_contained_and_carries_the_run() -> None:
    _, doc = chain_run()
    html = render_page([doc])
    assert not re.search(r'(src|href)\s*=\s*["\']?(https?:)?//', html)
    assert "<link" not in html and "@import" not in html
    assert _data(html)["runs"][0] == json.loads(json.dumps(doc))


def test_markup_in_the_data_stays_data() -> None:
    _, doc = chain_run()
    evil = "</script><script>alert(1)</script>"
    doc = {**doc, "meta": {**doc["meta"], "protocol": evil}}
    html = render_page([doc])
    assert evil not in html
    assert _data(html)["runs"][0]["meta"]["protocol"] == evil
    assert "&lt;/script&gt;" in html  # the title, autoescaped
