"""Expansion of a campaign into runs, each a pure function of its own configuration.

Every run carries everything that determines its result: its whole simulate configuration
(the campaign's base with the cell's axis values, the chosen (source, destination) flow and
the simulation seed), pinned node positions (paper mode) and three seeds. Its identity is
:func:`config_hash`, the SHA-256 of the run's canonical JSON, so a changed parameter gives a
new run and stale results are never reused.

Seeds are derived with :class:`numpy.random.SeedSequence` whose ``spawn_key`` is the run's
*coordinates* (network size, distribution index, pair index) and a stream tag, never its
position in a list: adding a network size or a pair leaves every other run's seed unchanged.
The protocol and every other axis value but the network size are deliberately not part of
any key, so all combinations of one (N, distribution, pair) share the same mobility, pair and
simulation seeds (paired comparison).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from ugvnet.config_io import StrictModel
from ugvnet.experiments.config import CampaignConfig, series_label
from ugvnet.experiments.seeds import (
    STREAM_MOBILITY,
    STREAM_PAIR,
    STREAM_SIMULATION,
    derive_seed,
)
from ugvnet.netsim.config import FlowConfig, OutputConfig, ServiceConfig, SimulationConfig

#: Protocols that use location prediction; in paper mode they get the §5.2.1 LocPred setup.
LOCPRED_PROTOCOLS = ("locpred", "locpred-let")


class PinnedNode(StrictModel):
    """A node held at a fixed position for the whole run (paper mode), metres."""

    node: Annotated[int, Field(ge=0)]
    x_m: float
    y_m: float


class RunSeeds(StrictModel):
    """The three independent seeds of a run."""

    mobility: int
    pair: int
    simulation: int


class RunSpec(StrictModel):
    """One network-simulation run; its result depends on these fields only.

    ``config`` is the whole simulate configuration of the run: the base with the cell's
    axis values, the simulation seed as ``seed``, one flow ``source -> destination`` and
    the services the protocol declares. The mobility is built from ``seeds.mobility``
    (shared by every run of a network size and distribution), with ``pinned`` nodes held in
    place. ``axes`` are the cell's swept values (path -> value), for labels and grouping.
    """

    simulator: str
    mode: Literal["paired", "paper"]
    distribution: int
    pair: int
    axes: dict[str, Any] = {}
    config: SimulationConfig
    pinned: tuple[PinnedNode, ...] = ()
    seeds: RunSeeds

    @property
    def run_id(self) -> str:
        """Stable identity: :func:`config_hash` of this run."""
        return config_hash(self)

    @property
    def protocol(self) -> str:
        """The routing protocol's registry name."""
        return self.config.protocol.name

    @property
    def n_nodes(self) -> int:
        """The network size."""
        return self.config.nodes

    @property
    def duration_s(self) -> float:
        """Simulated seconds."""
        return self.config.duration_s

    @property
    def source(self) -> int:
        """The flow's source node."""
        return self.config.traffic.flows[0].src

    @property
    def destination(self) -> int:
        """The flow's destination node."""
        return self.config.traffic.flows[0].dst

    @property
    def series(self) -> str:
        """The run's series label (:func:`~ugvnet.experiments.config.series_label`)."""
        return series_label(self.protocol, self.axes)

    @property
    def coordinates(self) -> tuple[int, int, int, str]:
        """(n_nodes, distribution, pair, series): the sort key of results."""
        return (self.n_nodes, self.distribution, self.pair, self.series)


def canonical_json(run: RunSpec) -> str:
    """The run's configuration as canonical JSON (sorted keys, no whitespace)."""
    return json.dumps(run.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))


def config_hash(run: RunSpec) -> str:
    """SHA-256 (hex) of :func:`canonical_json`; the run's id in the result store."""
    return hashlib.sha256(canonical_json(run).encode("utf-8")).hexdigest()


def choose_pair(pair_seed: int, n_nodes: int) -> tuple[int, int]:
    """The (source, destination) node indices of a pair: two distinct nodes, uniform."""
    rng = np.random.default_rng(pair_seed)
    s, d = rng.choice(n_nodes, size=2, replace=False)
    return int(s), int(d)


#: Computes the paper-mode source position (x, y) in metres from the campaign; replaceable
#: for tests. The default runs one Gauss-Markov trajectory and the EKF (see paper_mode.py).
SourcePositionFn = Callable[[CampaignConfig], tuple[float, float]]


def with_declared_services(config: SimulationConfig) -> list[ServiceConfig]:
    """``config.services`` plus the services its protocol declares (``required_services``
    of the registry factory, with their defaults) that it does not list; the simulator
    would start them anyway, the run's configuration says so."""
    from ugvnet.routing import registry

    declared = getattr(registry.get(config.protocol.name), "required_services", {}) or {}
    listed = {s.name for s in config.services}
    extra = [
        ServiceConfig(name=name, params=dict(params))
        for name, params in declared.items()
        if name not in listed
    ]
    return [*config.services, *extra]


def expand(
    campaign: CampaignConfig, source_position: SourcePositionFn | None = None
) -> list[RunSpec]:
    """All runs of ``campaign``, sorted by coordinates (N, distribution, pair, series).

    Seeds depend on (N, distribution, pair) only, never on the other axis values: every
    cell of one network size shares the mobility, the pairs and the simulation seeds
    (paired comparison across protocols and parameter values).
    """
    runs: list[RunSpec] = []
    lp_source: tuple[float, float] | None = None
    needs_source = campaign.mode == "paper" and any(
        p in LOCPRED_PROTOCOLS for p in campaign.protocols
    )
    if needs_source:
        if source_position is None:
            from ugvnet.experiments.paper_mode import ekf_source_position

            source_position = ekf_source_position
        lp_source = source_position(campaign)
    seed = campaign.seed
    no_outputs = OutputConfig(record_paths=False)
    for cell in campaign.cells:
        base = cell.config
        n_nodes = base.nodes
        width_m, height_m = base.area.width_m, base.area.height_m
        services = with_declared_services(base)
        for dist in range(campaign.sweep.distributions):
            mobility_seed = derive_seed(seed, STREAM_MOBILITY, n_nodes, dist)
            for pair in range(campaign.sweep.pairs):
                pair_seed = derive_seed(seed, STREAM_PAIR, n_nodes, dist, pair)
                sim_seed = derive_seed(seed, STREAM_SIMULATION, n_nodes, dist, pair)
                source, destination = choose_pair(pair_seed, n_nodes)
                pinned: tuple[PinnedNode, ...] = ()
                if lp_source is not None and base.protocol.name in LOCPRED_PROTOCOLS:
                    # §5.2.1 steps (1)-(2): source at the EKF estimate at k_c; the
                    # destination fixed at a uniformly drawn position (own stream, so the
                    # choice of s and d above is unaffected).
                    rng = np.random.default_rng(
                        derive_seed(seed, STREAM_PAIR, n_nodes, dist, pair, 1)
                    )
                    dx, dy = rng.uniform((0.0, 0.0), (width_m, height_m))
                    pinned = (
                        PinnedNode(node=source, x_m=lp_source[0], y_m=lp_source[1]),
                        PinnedNode(node=destination, x_m=float(dx), y_m=float(dy)),
                    )
                traffic = base.traffic.model_copy(
                    update={"flows": [FlowConfig(src=source, dst=destination)], "pairs": 0}
                )
                config = base.model_copy(
                    update={
                        "seed": sim_seed,
                        "traffic": traffic,
                        "services": services,
                        "outputs": no_outputs,
                    }
                )
                runs.append(
                    RunSpec(
                        simulator=campaign.simulator,
                        mode=campaign.mode,
                        distribution=dist,
                        pair=pair,
                        axes=cell.axes,
                        config=config,
                        pinned=pinned,
                        seeds=RunSeeds(mobility=mobility_seed, pair=pair_seed, simulation=sim_seed),
                    )
                )
    runs.sort(key=lambda r: r.coordinates)
    return runs
