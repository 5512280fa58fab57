"""Collect measured numbers into docs/measured.json: the one source the docs quote.

    python benchmarks/bench_ekf.py --json /tmp/ekf.json
    python benchmarks/bench_kernel.py --json /tmp/kernel.json
    for s in 1 2 2016 7; do ugvnet track --preset paper --seed $s --out /tmp/track-$s; done
    ugvnet track --preset random-truth --out /tmp/track-random
    python -m pytest --collect-only -q > /tmp/collect.txt
    python benchmarks/record_measured.py --ekf /tmp/ekf.json --kernel /tmp/kernel.json \\
        --track /tmp/track-1 /tmp/track-2 /tmp/track-2016 /tmp/track-7 /tmp/track-random \\
        --collect /tmp/collect.txt

A benchmark's printed output may be given instead of its --json file. Each entry of
docs/measured.json is ``{"value": number, "command": "...", "note": "..."}``,
with the value in the unit the docs quote it in (steps/s, a ratio, metres, a count). Inputs
not given keep their previous entries, so one benchmark can be rerun alone. The docs quote
a number followed by ``<!--m:KEY-->``; tests/test_measured_numbers.py checks every such
number against this file (docs/experiments.md, "Measured numbers").
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

OUT = Path(__file__).resolve().parents[1] / "docs" / "measured.json"
SHARED = "2-core development machine (ratios measured in the same run; the docs say how loaded)"


def _entry(value: float, command: str, note: str = "") -> dict[str, Any]:
    return {"value": value, "command": command, "note": note}


def _ekf_text(text: str) -> dict[str, dict[str, float]]:
    """The rates printed by bench_ekf.py (for a run made without --json)."""
    data: dict[str, dict[str, float]] = {}
    size = None
    for line in text.splitlines():
        head = re.match(r"(\d+) realizations x (\d+) steps", line)
        if head:
            size = f"{head.group(1)}x{head.group(2)}"
            data[size] = {}
            continue
        rate = re.match(r"\s+(batched|loop|filterpy)\s+([\d,]+) \|", line)
        if rate and size is not None:
            data[size][f"{rate.group(1)}_cpu_steps_per_s"] = float(rate.group(2).replace(",", ""))
    return data


def _kernel_text(text: str) -> dict[str, Any]:
    """The wall times printed by bench_kernel.py (for a run made without --json)."""
    events = int(re.search(r"workload: (\d+) events", text).group(1))
    walls = {
        m.group(1).strip(): float(m.group(2))
        for m in re.finditer(r"^(.+?)\s+([\d.]+) s\s", text, re.M)
    }
    return {"events": events, "wall_s": walls}


def _load(path: Path, parse_text) -> Any:
    """A benchmark's --json file, or its printed output."""
    text = path.read_text()
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return parse_text(text)


def from_ekf(path: Path) -> dict[str, dict[str, Any]]:
    data = _load(path, _ekf_text)
    cmd = "python benchmarks/bench_ekf.py"
    out = {}
    for size, rates in data.items():
        batched = rates["batched_cpu_steps_per_s"]
        out[f"ekf.{size}.batched_steps_per_s"] = _entry(batched, cmd, f"CPU time; {SHARED}")
        for base in ("loop", "filterpy"):
            if f"{base}_cpu_steps_per_s" in rates:
                ratio = batched / rates[f"{base}_cpu_steps_per_s"]
                out[f"ekf.{size}.vs_{base}"] = _entry(ratio, cmd, f"CPU-time ratio; {SHARED}")
        first = rates.get("streaming_first_call_cpu_steps_per_s")
        if first is not None and "filterpy_cpu_steps_per_s" in rates:
            out[f"ekf.{size}.streaming_first_call_steps_per_s"] = _entry(
                first, cmd, f"CPU time, first call in a fresh process; {SHARED}"
            )
            out[f"ekf.{size}.streaming_first_call_vs_filterpy"] = _entry(
                first / rates["filterpy_cpu_steps_per_s"], cmd, f"CPU-time ratio; {SHARED}"
            )
    return out


def from_kernel(path: Path) -> dict[str, dict[str, Any]]:
    data = _load(path, _kernel_text)
    cmd = "python benchmarks/bench_kernel.py"
    walls = data["wall_s"]
    ours = walls["ugvnet Kernel"]
    return {
        "kernel.events_per_s": _entry(data["events"] / ours, cmd, f"wall time; {SHARED}"),
        "kernel.vs_simpy_callbacks": _entry(
            walls["SimPy timeouts+callbacks"] / ours, cmd, "SimPy wall time / ours"
        ),
        "kernel.vs_simpy_processes": _entry(
            walls["SimPy processes"] / ours, cmd, "SimPy wall time / ours"
        ),
    }


def from_track(folder: Path) -> dict[str, dict[str, Any]]:
    summary = json.loads((folder / "summary.json").read_text())
    params = summary["parameters"]
    preset = "paper" if params["truth_sigma_w"] == 0.0 else "random-truth"
    seed = params["seed"]
    cmd = f"ugvnet track --preset {preset} --seed {seed}"
    ekf = summary["estimators"]["ekf"]
    key = f"track.{preset}.seed{seed}"
    bounds = summary["sqrt_pcrlb_after_convergence"]
    out = {
        f"{key}.position_rmse_m": _entry(ekf["rmse_after_convergence"]["position_m"], cmd),
        f"{key}.sqrt_pcrlb_estimator_model_m": _entry(bounds["estimator_model"]["position_m"], cmd),
        f"{key}.sqrt_pcrlb_true_model_m": _entry(bounds["true_model"]["position_m"], cmd),
        f"{key}.position_ratio": _entry(
            ekf["rmse_over_sqrt_bound"]["estimator_model"]["position"], cmd
        ),
        f"{key}.velocity_ratio": _entry(
            ekf["rmse_over_sqrt_bound"]["estimator_model"]["velocity"], cmd
        ),
    }
    for i, row in enumerate(summary.get("distance_breakdown", []), start=1):
        note = "median distance to the nearest station {:.0f}-{:.0f} m, {} realizations".format(
            *row["median_distance_m"], row["runs"]
        )
        out[f"{key}.distance_q{i}.rmse_position_m"] = _entry(
            row["rmse_position_m"]["ekf"], cmd, note
        )
        out[f"{key}.distance_q{i}.sqrt_pcrlb_m"] = _entry(row["sqrt_pcrlb_position_m"], cmd, note)
    for test, check in ekf["realization_checks"].items():
        out[f"{key}.{test}_realizations_passing"] = _entry(
            check["passed"], cmd, f"of {check['runs']} realizations"
        )
    return out


def from_collect(path: Path) -> dict[str, dict[str, Any]]:
    text = path.read_text()
    match = re.search(r"(\d+) tests? collected", text)
    if match is None:
        raise SystemExit(f"{path}: no 'N tests collected' line")
    cmd = "python -m pytest --collect-only -q"
    return {"tests.collected": _entry(int(match.group(1)), cmd)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ekf", type=Path, help="bench_ekf.py --json file (or its printed output)")
    ap.add_argument(
        "--kernel", type=Path, help="bench_kernel.py --json file (or its printed output)"
    )
    ap.add_argument("--track", type=Path, nargs="*", default=[], help="ugvnet track --out dirs")
    ap.add_argument("--collect", type=Path, help="output of pytest --collect-only -q")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    measured = json.loads(args.out.read_text()) if args.out.is_file() else {}
    if args.ekf:
        measured.update(from_ekf(args.ekf))
    if args.kernel:
        measured.update(from_kernel(args.kernel))
    for folder in args.track:
        measured.update(from_track(folder))
    if args.collect:
        measured.update(from_collect(args.collect))
    args.out.write_text(json.dumps(dict(sorted(measured.items())), indent=2) + "\n")
    print(f"{len(measured)} numbers -> {args.out}")


if __name__ == "__main__":
    main()
