"""Digest of a run for tests that pin results across a refactoring.

sha256 over the run's metrics (JSON, sorted keys, machine timings removed) followed by the
pcap bytes, first 16 hex digits. The pins predate the journey reachability bound, so the
metrics are put back as they were then: ``reachable_frac`` was today's instantaneous
fraction (``reachable_instant_frac``), also per flow, and ``pdr_of_reachable_bound`` was
divided by it.
"""

import hashlib
import json
from pathlib import Path
from typing import Any


def pinned_digest(metrics: dict[str, Any], pcap: Path) -> str:
    metrics = dict(metrics)
    for key in ("wall_s", "events_per_s"):
        metrics.pop(key)
    metrics["reachable_frac"] = metrics.pop("reachable_instant_frac")
    metrics["pdr_of_reachable_bound"] = (
        metrics["pdr"] / metrics["reachable_frac"] if metrics["reachable_frac"] else None
    )
    metrics["flows"] = [dict(flow) for flow in metrics["flows"]]
    for flow in metrics["flows"]:
        flow["reachable_frac"] = flow.pop("reachable_instant_frac")
    h = hashlib.sha256(json.dumps(metrics, sort_keys=True).encode())
    h.update(pcap.read_bytes())
    return h.hexdigest()[:16]
