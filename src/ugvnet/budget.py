"""The work budget: estimate what a command will cost before running it, refuse the absurd.

A typo such as ``--duration 1e9`` or ``--particles 100000000`` must not start a run that
never ends or exhausts the machine's memory. Each command estimates, from its validated
configuration alone and in microseconds, the number of simulator events (or filter
operations), the peak memory and the bytes it will write, and refuses a run beyond the
documented limits with the estimate and the option that lifts the limit (``--force``).

The estimates are deliberately generous upper-end figures (they over-count broadcasts
and hops), accurate to a small factor, not a prediction of the run time.

Limits (docs/budget.md):

================================  ==========================================
:data:`MAX_EVENTS`                10^9 simulator events or filter operations
memory                            the machine's available memory
:data:`MAX_OUTPUT_BYTES`          1 GB written by one command
:data:`MAX_CAMPAIGN_RUNS`         100 000 runs in one campaign
================================  ==========================================
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from ugvnet.errors import InputError

MAX_EVENTS = 1e9
MAX_OUTPUT_BYTES = 1e9
MAX_CAMPAIGN_RUNS = 100_000

#: The option every refusal names.
FORCE_OPTION = "--force"

#: Bytes per stored float (all our arrays are float64).
_F8 = 8


@dataclass(frozen=True)
class WorkEstimate:
    """What a command is expected to cost.

    events: simulator events (``simulate``, per run for campaigns) or filter operations
    (``track``); memory_bytes: peak memory; output_bytes: bytes written to files the user
    asked for (pcap, ``--save-data``); runs: number of runs (campaigns).
    """

    events: float
    memory_bytes: float
    output_bytes: float = 0.0
    runs: int = 1


def available_memory_bytes() -> float:
    """Memory the machine can give a new process now (``MemAvailable``), in bytes."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass  # not Linux: fall back to the physical memory size below
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def human_bytes(n: float) -> str:
    """``1.2 GB``-style size (decimal units)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1000.0
    return f"{n:.3g} PB"  # pragma: no cover - loop always returns


def check(estimate: WorkEstimate, what: str, force: bool = False) -> WorkEstimate:
    """Raise :class:`InputError` when ``estimate`` exceeds a limit, unless ``force``.

    ``what`` names the work in the message (``"simulate"``)."""
    if force:
        return estimate
    problems = []
    if estimate.events > MAX_EVENTS:
        problems.append(f"{estimate.events:.3g} events (limit {MAX_EVENTS:.0e})")
    memory = available_memory_bytes()
    if estimate.memory_bytes > memory:
        problems.append(
            f"{human_bytes(estimate.memory_bytes)} of memory (available {human_bytes(memory)})"
        )
    if estimate.output_bytes > MAX_OUTPUT_BYTES:
        problems.append(
            f"{human_bytes(estimate.output_bytes)} of output "
            f"(limit {human_bytes(MAX_OUTPUT_BYTES)})"
        )
    if estimate.runs > MAX_CAMPAIGN_RUNS:
        problems.append(f"{estimate.runs} runs (limit {MAX_CAMPAIGN_RUNS})")
    if problems:
        raise BudgetError(what, "estimated " + ", ".join(problems))
    return estimate


class BudgetError(InputError):
    """A run beyond the work budget: the message gives the estimate and the way out."""

    def __init__(self, what: str, estimate: str) -> None:
        super().__init__(what, estimate, f"work within docs/budget.md, or {FORCE_OPTION}")
        ValueError.__init__(
            self,
            f"{what}: {estimate}; this is beyond the work budget (docs/budget.md): "
            f"check the options, or add {FORCE_OPTION} to run it anyway",
        )


# --------------------------------------------------------------------------- simulate


def _mean_degree(nodes: int, range_m: float, width_m: float, height_m: float) -> float:
    """Mean number of neighbours of a node placed uniformly (capped at nodes - 1)."""
    return min(nodes - 1.0, nodes * math.pi * range_m**2 / (width_m * height_m))


def simulation_estimate(config) -> WorkEstimate:  # noqa: ANN001 - SimulationConfig (no cycle)
    """Events, memory and pcap bytes of one run of ``config``
    (a :class:`~ugvnet.netsim.config.SimulationConfig`)."""
    n = config.nodes
    duration = config.duration_s
    width, height = config.area.width_m, config.area.height_m
    reach = config.channel.range_m * (2.0 if config.channel.model == "rician" else 1.0)
    degree = _mean_degree(n, reach, width, height)
    diagonal = math.hypot(width, height)
    hops = min(n - 1.0, 0.6 * diagonal / config.channel.range_m + 1.0)
    params = config.protocol.params
    hello_s = float(params.get("hello_interval_s", 1.0))
    route_timeout_s = float(params.get("active_route_timeout_s", 3.0))

    flows = len(config.traffic.flows) or config.traffic.pairs
    packets = flows * config.traffic.rate_pps * (config.traffic_stop_s - config.traffic.start_s)
    # each hop: transmit, receive, link-layer ack or retry timers, router handling
    data_events = packets * hops * 6.0
    hello_events = n * duration / hello_s * (1.0 + degree)
    discoveries = flows * (duration / route_timeout_s + 1.0)
    flood_events = discoveries * n * (1.0 + degree)
    service_events = sum(
        n * duration / float(s.params.get("period_s", 0.5)) for s in config.services
    )
    events = data_events + hello_events + flood_events + service_events

    segments = n * _segments_per_node(config)
    memory = segments * 6 * _F8 * 4  # segment table, its complex form, lookups
    memory += packets * (hops + 2) * 120.0  # per-packet records and recorded paths
    memory += n * 64e3  # one router, its tables and queues per node
    frames = data_events / 6.0 + hello_events / (1.0 + degree) + flood_events / (1.0 + degree)
    pcap_bytes = 0.0
    if config.outputs.pcap is not None:
        pcap_bytes = frames * (config.traffic.size_bytes + 80.0)
    trace_bytes = 0.0
    if config.outputs.trace_out is not None:
        trace_bytes = segments * 90.0
    return WorkEstimate(events, memory, pcap_bytes + trace_bytes)


def _segments_per_node(config) -> float:  # noqa: ANN001
    """Linear motion segments one node needs over the run (bounded below by 1)."""
    mob = config.mobility
    duration = config.duration_s
    if mob.model == "rwp":
        speed = mob.params.get("speed_mps", 45.0)
        fastest = max(speed) if isinstance(speed, list | tuple) else float(speed)
        pause = float(mob.params.get("pause_s", 0.0))
        # a leg is ~0.52 diagonals long on average; 0.3 over-counts legs, and the fastest
        # speed gives the most of them. Two segments per leg: the move and the pause.
        leg_s = 0.3 * math.hypot(config.area.width_m, config.area.height_m) / fastest
        return 2.0 * (duration / (leg_s + pause) + 1.0)
    if mob.model == "gauss-markov":
        step = float(mob.params.get("T", 0.5))
        return duration / min(step, mob.sample_step_s) + 2.0
    if mob.model == "static":
        return 1.0
    return duration / mob.sample_step_s + 2.0


# --------------------------------------------------------------------------- track

#: Estimators that carry a particle cloud per realization.
PARTICLE_ESTIMATORS = ("pf", "pf-sir", "rbpf")


def tracking_estimate(  # noqa: ANN001 - TrackingConfig (no import cycle)
    config, save_data: bool = False, store: str = "full", chunk: int = 250
) -> WorkEstimate:
    """Filter operations, memory and ``--save-data`` bytes of the tracking study of
    ``config`` (a :class:`~ugvnet.estimation.config.TrackingConfig`).

    ``store = "full"`` holds every filter output of every realization; ``"summary"``
    (:func:`ugvnet.estimation.study.run_tracking_study`) holds the inputs and outputs of
    ``chunk`` realizations at a time, with about three times the outputs in temporaries
    while the indices of a chunk are computed, plus per realization its WSSR per window."""
    from ugvnet.estimation.config import station_count

    runs, steps = config.runs, config.steps
    m = station_count(config.stations)
    per_run = steps * _F8 * (6 + 6 + 36 + 36 + m + m * m)  # one realization's outputs
    inputs_per_run = steps * _F8 * (6 + 2 + 2 * m) * 2  # truth, commands, measurements
    held = runs if store == "full" else min(chunk, runs)
    ops = 0.0
    memory = held * inputs_per_run
    for name in config.estimators:
        if name in PARTICLE_ESTIMATORS:
            ops += runs * steps * config.particles * 6.0
            memory += held * config.particles * 6 * _F8 * 6  # cloud, weights, resampling
        else:
            ops += runs * steps * 10.0
        if store == "full":
            memory += runs * per_run
        else:
            memory += 4 * held * per_run + runs * steps * _F8  # chunk + temporaries, WSSR
    output = (
        len(config.estimators) * runs * per_run + runs * steps * _F8 * (8 + m) if save_data else 0.0
    )
    return WorkEstimate(ops, memory, output)


# --------------------------------------------------------------------------- campaigns


def campaign_estimate(campaign) -> WorkEstimate:  # noqa: ANN001 - CampaignConfig
    """Run count and the events and memory of the campaign's largest run (the heaviest
    combination of axis values)."""
    ones = [simulation_estimate(cell.config) for cell in campaign.cells]
    one = max(ones, key=lambda e: (e.events, e.memory_bytes))
    return WorkEstimate(one.events, one.memory_bytes, 0.0, campaign.run_count)
