"""See a run: the animated, self-contained HTML page and static topology snapshots.

Reads saved runs (:mod:`ugvnet.view.runfile`) and knows nothing of how they were produced:
:mod:`ugvnet.view.page` writes the page (Jinja2 template, inlined canvas front end),
:mod:`ugvnet.view.snapshot` the PNG/SVG figures (matplotlib), :mod:`ugvnet.view.headless`
drives the system Chromium for tests and the frame-rate benchmark.
"""
