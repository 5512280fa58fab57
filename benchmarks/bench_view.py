"""Cost, size and frame rate of the run view (``ugvnet simulate --html``).

    python benchmarks/bench_view.py                      # 125 nodes, 100 s, aodv + locpred-let
    python benchmarks/bench_view.py --protocols aodv --repeat 1 --play-s 5

For each protocol: the run alone, and the run with the recorder plus writing the page
(:func:`~ugvnet.netsim.runlog.saved_run` + :func:`~ugvnet.view.page.write_page`), timed as
process CPU time (``time.process_time``; on a shared, oversubscribed machine far less noisy
than wall time, which is printed too), best of ``--repeat`` runs alternating the two. The
ratio is the overhead the issue bounds (<= 1.20). Then the page of the last protocol (one
panel) and of all protocols side by side is opened in headless Chromium, played at 1x for
``--play-s`` seconds after a 1 s warm-up, and the frame rate is taken from the
``requestAnimationFrame`` timestamps the page records (``window.ugvnetView.frameTimes``):
mean rate and the rate of the 95th-percentile frame interval. Also printed: the JS time of
one render (60 seeks) and the load average, since Chromium shares the CPUs.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.runlog import RunRecorder, saved_run
from ugvnet.netsim.simulation import build_mobility, random_streams, simulate
from ugvnet.view.headless import Browser
from ugvnet.view.page import write_page


def _config(protocol: str, nodes: int, duration_s: float, pairs: int):
    return config_from_dict(
        {
            "nodes": nodes,
            "duration_s": duration_s,
            "protocol": {"name": protocol},
            "traffic": {"pairs": pairs},
        }
    )


def _timed(fn):
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c0, time.perf_counter() - w0


def measure_overhead(protocol: str, args, out_dir: Path) -> dict:
    cfg = _config(protocol, args.nodes, args.duration, args.pairs)
    mobility = build_mobility(cfg, random_streams(cfg.seed)["mobility"])
    plain_cpu, view_cpu, plain_wall, view_wall = [], [], [], []
    doc = None
    for _ in range(args.repeat):
        _, cpu, wall = _timed(lambda: simulate(cfg, mobility=mobility))
        plain_cpu.append(cpu)
        plain_wall.append(wall)

        def with_view():
            recorder = RunRecorder()
            result = simulate(cfg, mobility=mobility, recorder=recorder)
            run = saved_run(result, recorder)
            write_page(out_dir / f"{protocol}.html", [run])
            return run

        doc, cpu, wall = _timed(with_view)
        view_cpu.append(cpu)
        view_wall.append(wall)
    size = (out_dir / f"{protocol}.html").stat().st_size
    return {
        "protocol": protocol,
        "doc": doc,
        "plain_cpu": min(plain_cpu),
        "view_cpu": min(view_cpu),
        "plain_wall": min(plain_wall),
        "view_wall": min(view_wall),
        "html_bytes": size,
    }


def measure_fps(browser: Browser, page: Path, play_s: float) -> dict:
    browser.open(page.as_uri() + "#t=10")
    render_ms = browser.evaluate(
        """(() => { const v = window.ugvnetView, t0 = performance.now();
        for (let k = 0; k < 60; k++) v.seek(10 + k / 30);
        return (performance.now() - t0) / 60; })()"""
    )
    browser.evaluate("window.ugvnetView.seek(10); window.ugvnetView.play()")
    time.sleep(1.0)
    start = len(browser.evaluate("window.ugvnetView.frameTimes"))
    time.sleep(play_s)
    times = np.array(browser.evaluate("window.ugvnetView.frameTimes")[start:])
    browser.evaluate("window.ugvnetView.pause()")
    dt = np.diff(times) / 1000.0
    return {
        "frames": int(dt.size),
        "fps_mean": float(dt.size / dt.sum()) if dt.size else 0.0,
        "fps_p95_interval": float(1.0 / np.percentile(dt, 95)) if dt.size else 0.0,
        "render_ms": float(render_ms),
        "errors": list(browser.errors),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocols", default="aodv,locpred-let")
    parser.add_argument("--nodes", type=int, default=125)
    parser.add_argument("--duration", type=float, default=100.0)
    parser.add_argument("--pairs", type=int, default=5)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--play-s", type=float, default=5.0)
    parser.add_argument("--width", type=int, default=1400)
    parser.add_argument("--height", type=int, default=800)
    args = parser.parse_args()
    protocols = [p.strip() for p in args.protocols.split(",") if p.strip()]
    out_dir = Path(tempfile.mkdtemp(prefix="ugvnet-bench-view-"))
    print(f"{args.nodes} nodes, {args.duration:g} s, {args.pairs} flows; load {os.getloadavg()}")
    rows = [measure_overhead(p, args, out_dir) for p in protocols]
    for r in rows:
        print(
            f"{r['protocol']:>12}: run {r['plain_cpu']:.2f} s CPU ({r['plain_wall']:.2f} s wall), "
            f"run + recorder + page {r['view_cpu']:.2f} s CPU ({r['view_wall']:.2f} s wall): "
            f"x{r['view_cpu'] / r['plain_cpu']:.3f} CPU; page {r['html_bytes'] / 1e6:.2f} MB"
        )
    paired = out_dir / "paired.html"
    write_page(paired, [r["doc"] for r in rows])
    print(f"paired page ({len(rows)} panels): {paired.stat().st_size / 1e6:.2f} MB")
    with Browser(width=args.width, height=args.height) as browser:
        for label, page in ((protocols[-1], out_dir / f"{protocols[-1]}.html"), ("paired", paired)):
            f = measure_fps(browser, page, args.play_s)
            print(
                f"{label:>12}: {f['fps_mean']:.1f} fps mean, {f['fps_p95_interval']:.1f} fps at "
                f"the 95th-percentile frame interval ({f['frames']} frames), "
                f"{f['render_ms']:.1f} ms JS per render; console errors {len(f['errors'])}"
            )
    print(f"load after: {os.getloadavg()}; window {args.width}x{args.height}; pages in {out_dir}")


if __name__ == "__main__":
    main()
