"""Expansion of a campaign into runs, each a pure function of its own configuration.

Every run carries everything that determines its result: the network, mobility and traffic
parameters, the protocol, the chosen (source, destination) nodes, pinned node positions
(paper mode) and three seeds. Its identity is :func:`config_hash`, the SHA-256 of the run's
canonical JSON, so a changed parameter gives a new run and stale results are never reused.

Seeds are derived with :class:`numpy.random.SeedSequence` whose ``spawn_key`` is the run's
*coordinates* (network size, distribution index, pair index) and a stream tag, never its
position in a list: adding a network size or a pair leaves every other run's seed unchanged.
The protocol is deliberately not part of any key, so all protocols of one cell share the same
mobility, pair and simulation seeds (paired comparison).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from ugvnet.config_io import StrictModel
from ugvnet.experiments.config import (
    CampaignConfig,
    MobilityConfig,
    NetworkConfig,
    TrafficConfig,
)
from ugvnet.experiments.seeds import (
    STREAM_MOBILITY,
    STREAM_PAIR,
    STREAM_SIMULATION,
    derive_seed,
)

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
    """One network-simulation run; its result depends on these fields only."""

    simulator: str
    mode: Literal["paired", "paper"]
    protocol: str
    n_nodes: int
    distribution: int
    pair: int
    source: int
    destination: int
    duration_s: float
    network: NetworkConfig
    mobility: MobilityConfig
    traffic: TrafficConfig
    pinned: tuple[PinnedNode, ...] = ()
    seeds: RunSeeds

    @property
    def run_id(self) -> str:
        """Stable identity: :func:`config_hash` of this run."""
        return config_hash(self)

    @property
    def coordinates(self) -> tuple[int, int, int, str]:
        """(n_nodes, distribution, pair, protocol): the sort key of results."""
        return (self.n_nodes, self.distribution, self.pair, self.protocol)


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


def expand(
    campaign: CampaignConfig, source_position: SourcePositionFn | None = None
) -> list[RunSpec]:
    """All runs of ``campaign``, sorted by coordinates (N, distribution, pair, protocol)."""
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
    width_m, height_m = campaign.network.area_m
    for n_nodes in campaign.sweep.n_nodes:
        for dist in range(campaign.sweep.distributions):
            mobility_seed = derive_seed(campaign.seed, STREAM_MOBILITY, n_nodes, dist)
            for pair in range(campaign.sweep.pairs):
                pair_seed = derive_seed(campaign.seed, STREAM_PAIR, n_nodes, dist, pair)
                sim_seed = derive_seed(campaign.seed, STREAM_SIMULATION, n_nodes, dist, pair)
                source, destination = choose_pair(pair_seed, n_nodes)
                for protocol in sorted(campaign.protocols):
                    pinned: tuple[PinnedNode, ...] = ()
                    if lp_source is not None and protocol in LOCPRED_PROTOCOLS:
                        # §5.2.1 steps (1)-(2): source at the EKF estimate at k_c; the
                        # destination fixed at a uniformly drawn position (own stream, so
                        # the choice of s and d above is unaffected).
                        rng = np.random.default_rng(
                            derive_seed(campaign.seed, STREAM_PAIR, n_nodes, dist, pair, 1)
                        )
                        dx, dy = rng.uniform((0.0, 0.0), (width_m, height_m))
                        pinned = (
                            PinnedNode(node=source, x_m=lp_source[0], y_m=lp_source[1]),
                            PinnedNode(node=destination, x_m=float(dx), y_m=float(dy)),
                        )
                    runs.append(
                        RunSpec(
                            simulator=campaign.simulator,
                            mode=campaign.mode,
                            protocol=protocol,
                            n_nodes=n_nodes,
                            distribution=dist,
                            pair=pair,
                            source=source,
                            destination=destination,
                            duration_s=campaign.duration_s,
                            network=campaign.network,
                            mobility=campaign.mobility,
                            traffic=campaign.traffic,
                            pinned=pinned,
                            seeds=RunSeeds(
                                mobility=mobility_seed, pair=pair_seed, simulation=sim_seed
                            ),
                        )
                    )
    runs.sort(key=lambda r: r.coordinates)
    return runs
