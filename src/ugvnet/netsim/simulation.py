"""One network-simulation run: configuration in, metrics out.

:func:`simulate` assembles the pieces (mobility -> positions/neighbour grid -> channel ->
link layer -> node drivers around routers from :mod:`ugvnet.routing.registry` -> CBR
traffic -> metrics) and runs the event kernel to ``duration_s``. A run is a pure function
of its :class:`~ugvnet.netsim.config.SimulationConfig` (and of a prebuilt mobility, when one
is passed): every random stream is spawned from ``config.seed`` in a fixed order, so the same
configuration gives identical metrics (``wall_s`` aside) and a byte-identical pcap.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ugvnet.errors import InputError
from ugvnet.mobility import registry as mobility_registry
from ugvnet.mobility.base import NodeMobility
from ugvnet.netsim import mac_registry
from ugvnet.netsim import services as service_registry
from ugvnet.netsim.arp import ArpLayer
from ugvnet.netsim.channel import Channel, build_channel
from ugvnet.netsim.config import SimulationConfig, check_config
from ugvnet.netsim.jitter import SteppedJitterSource
from ugvnet.netsim.kernel import Kernel
from ugvnet.netsim.metrics import MetricsCollector
from ugvnet.netsim.node import JitterSource, NodeDriver
from ugvnet.netsim.pcap import PcapWriter
from ugvnet.netsim.reachability import reachability_bounds, source_buffer_s
from ugvnet.netsim.runlog import RunRecorder, frame_tap
from ugvnet.netsim.services import NodeService, ServiceContext
from ugvnet.netsim.topology import NeighbourSearch, PositionTable
from ugvnet.netsim.traffic import flow_pairs, generation_times
from ugvnet.routing import registry as routing_registry
from ugvnet.routing.base import DataPacket, Router
from ugvnet.routing.registry import RouterFactory

#: Order in which the run's random streams are spawned from the seed (never reorder: it
#: would change every result).
STREAMS = ("mobility", "traffic", "jitter", "channel", "services")


@dataclass
class RunResult:
    """Outcome of one run.

    ``metrics`` is JSON-able (see :mod:`ugvnet.netsim.metrics`); ``paths`` maps each data
    packet uid to its hops ``(transmission start s, sender, receiver)`` when
    ``outputs.record_paths`` is on; ``flows`` are the (src, dst) pairs that ran.
    """

    metrics: dict[str, Any]
    config: SimulationConfig
    flows: list[tuple[int, int]]
    paths: dict[int, list[tuple[float, int, int]]]
    routers: list[Router]
    mobility: NodeMobility
    topology: PositionTable
    channel: Channel
    generated: list[tuple[int, int, int, int, float]] = field(default_factory=list)
    delivered_uids: set[int] = field(default_factory=set)
    drop_events: list[tuple[float, int, int, str]] = field(default_factory=list)


def random_streams(seed: int) -> dict[str, np.random.Generator]:
    """The run's independent generators, one per :data:`STREAMS` name."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {
        name: np.random.default_rng(child) for name, child in zip(STREAMS, children, strict=True)
    }


def build_mobility(config: SimulationConfig, rng: np.random.Generator) -> NodeMobility:
    """The configured mobility model (from :mod:`ugvnet.mobility.registry`)."""
    area = (0.0, config.area.width_m, 0.0, config.area.height_m)
    return mobility_registry.build(
        config.mobility.model, config.nodes, area, config.duration_s, rng, **config.mobility.params
    )


def with_channel_range(factory: RouterFactory, params: Any, range_m: float) -> Any:
    """``params`` with ``range_m`` set to the channel's range (metres) when the protocol's
    parameter class has a ``range_m`` (LocPred's link-lifetime prediction) and the
    configuration leaves it unset: the radio range is the simulator's knowledge, so a
    protocol predicts with the range it actually runs on. A params object or an explicit
    ``range_m`` is passed unchanged."""
    params_class = getattr(factory, "params_class", None)
    fields = getattr(params_class, "model_fields", {})
    if "range_m" not in fields or not (params is None or isinstance(params, Mapping)):
        return params
    if params is not None and "range_m" in params:
        return params
    return {**(params or {}), "range_m": range_m}


def simulate(
    config: SimulationConfig,
    *,
    mobility: NodeMobility | None = None,
    services: Sequence[NodeService] = (),
    router_factory: RouterFactory | None = None,
    protocol_params: Any = None,
    neighbour_search: NeighbourSearch = "auto",
    recorder: RunRecorder | None = None,
    on_kernel: Callable[[Kernel], None] | None = None,
) -> RunResult:
    """Run one simulation.

    ``on_kernel`` (optional) receives the event kernel before the run starts, e.g. for a
    progress display that reads ``kernel.now`` from another thread.

    Parameters
    ----------
    config:
        The scenario; validated already.
    mobility:
        A prebuilt motion of ``config.nodes`` nodes (paired runs of several protocols on the
        same trace); default: build ``config.mobility`` from the seed's mobility stream.
    services:
        Extra :class:`~ugvnet.netsim.services.NodeService` instances, run after those named
        in ``config.services``.
    router_factory, protocol_params:
        Override the router factory from the registry and the parameter object passed to it
        (default: ``config.protocol.params`` as a dict, or None when empty).
    neighbour_search:
        ``"auto"`` (default), ``"grid"`` or ``"all"``; all give the same results
        (:class:`~ugvnet.netsim.topology.PositionTable`).
    recorder:
        An optional :class:`~ugvnet.netsim.runlog.RunRecorder` (for ``ugvnet view``): it sees
        every frame put on the air and samples the routers; it changes no result.
    """
    check_config(config)
    streams = random_streams(config.seed)
    if mobility is None:
        mobility = build_mobility(config, streams["mobility"])
    if mobility.n_nodes != config.nodes:
        raise InputError("mobility", f"{mobility.n_nodes} nodes", f"{config.nodes} nodes (nodes)")
    factory = router_factory or routing_registry.get(config.protocol.name)
    params = protocol_params if protocol_params is not None else (config.protocol.params or None)
    params = with_channel_range(factory, params, config.channel.range_m)

    channel = build_channel(config.channel)
    mac_factory = mac_registry.get(config.link.mac)
    topology = PositionTable(
        mobility,
        config.duration_s,
        config.mobility.sample_step_s,
        mac_factory.search_radius_m(config.link, channel),
        neighbour_search,
    )
    kernel = Kernel()
    if on_kernel is not None:
        on_kernel(kernel)
    metrics = MetricsCollector(record_paths=config.outputs.record_paths)
    pcap = (
        PcapWriter(config.outputs.pcap, config.traffic.port)
        if config.outputs.pcap is not None
        else None
    )
    try:
        medium = mac_factory(
            kernel,
            topology,
            channel,
            config.link,
            streams["channel"],
            metrics,
            config.channel.propagation_speed_mps,
            frame_tap(pcap, recorder),
        )
        if config.link.arp.enabled:
            medium = ArpLayer(medium, kernel, config.link.arp, metrics)
        routers = [factory(i, params) for i in range(config.nodes)]
        jitter: JitterSource | None = None
        if config.link.jitter_step_s > 0:
            jitter = SteppedJitterSource(
                streams["jitter"], config.link.jitter_max_s, config.link.jitter_step_s
            )
        elif config.link.jitter_max_s > 0:
            jitter = JitterSource(streams["jitter"], config.link.jitter_max_s)
        nodes = [
            NodeDriver(i, r, kernel, medium, metrics, jitter, config.link.queue_frames)
            for i, r in enumerate(routers)
        ]
        medium.attach(nodes)

        context = ServiceContext(
            config.nodes,
            config.area.width_m,
            config.area.height_m,
            config.duration_s,
            streams["services"],
        )
        # A protocol may declare services it cannot work without (locpred-let needs the
        # on-board localization); start those with their defaults unless configured.
        configured = [(s.name, dict(s.params)) for s in config.services]
        declared = getattr(factory, "required_services", None) or {}
        configured += [
            (name, dict(defaults))
            for name, defaults in declared.items()
            if name not in {n for n, _ in configured}
        ]
        all_services = [service_registry.get(name)(p, context) for name, p in configured]
        all_services.extend(services)
        for node in nodes:  # power on first: services then feed running routers
            kernel.schedule(0.0, _start_node, node)
        for service in all_services:
            _schedule_service(kernel, service, topology, nodes, config.duration_s)
        if recorder is not None:  # after the services: same events, same order without it
            _schedule_service(kernel, recorder, topology, nodes, config.duration_s)

        flows = flow_pairs(config, streams["traffic"])
        if recorder is not None:
            recorder.bind(routers, flows)
        stop_s = config.traffic_stop_s
        uid_counter = [0]
        for flow_id, (src, dst) in enumerate(flows):
            times = generation_times(config.traffic.start_s, stop_s, config.traffic.rate_pps)
            if times.size:
                _schedule_flow(
                    kernel,
                    nodes[src],
                    flow_id,
                    src,
                    dst,
                    times.tolist(),
                    config,
                    metrics,
                    uid_counter,
                )

        wall0 = time.perf_counter()
        kernel.run(until_s=config.duration_s)
        wall_s = time.perf_counter() - wall0
    finally:
        if pcap is not None:
            pcap.close()

    if config.outputs.trace_out is not None:
        from ugvnet.mobility.ns2_trace import write_setdest

        write_setdest(config.outputs.trace_out, mobility, config.duration_s)

    gen = metrics.generated
    bounds = None
    if gen:
        bounds = reachability_bounds(
            topology.positions,
            config.duration_s,
            channel.candidate_radius_m,
            channel.range_m,
            topology.max_speed_mps,
            np.array([g[4] for g in gen]),
            np.array([g[2] for g in gen]),
            np.array([g[3] for g in gen]),
            config.reachability,
            source_buffer_s(config.reachability, routers),
        )
    out = metrics.summary(bounds.journey if bounds else None, bounds.instant if bounds else None)
    out["link"].update(medium.stats())
    router_stats = _sum_stats(routers)
    out["route_discoveries"] = int(router_stats.get("route_discoveries", 0))
    out["router"] = router_stats
    out["services"] = {
        getattr(s, "name", type(s).__name__): s.metrics(routers) for s in all_services
    }
    out["events"] = kernel.events_processed
    out["wall_s"] = wall_s
    out["events_per_s"] = kernel.events_processed / wall_s if wall_s > 0 else None
    out["nodes"] = config.nodes
    out["duration_s"] = config.duration_s
    out["protocol"] = config.protocol.name
    out["mobility"] = config.mobility.model
    out["channel"] = config.channel.model
    out["seed"] = config.seed
    return RunResult(
        metrics=out,
        config=config,
        flows=flows,
        paths=metrics.paths,
        routers=routers,
        mobility=mobility,
        topology=topology,
        channel=channel,
        generated=list(gen),
        delivered_uids=set(metrics.delivered),
        drop_events=list(metrics.drop_events),
    )


def _start_node(node: NodeDriver) -> None:
    node.start(node.kernel.now)


def _schedule_flow(
    kernel: Kernel,
    node: NodeDriver,
    flow_id: int,
    src: int,
    dst: int,
    times: list[float],
    config: SimulationConfig,
    metrics: MetricsCollector,
    uid_counter: list[int],
) -> None:
    """Chain the flow's generation events (one pending at a time keeps the heap small)."""
    size = config.traffic.size_bytes
    ttl = config.traffic.ttl

    def fire(seq: int) -> None:
        now = kernel.now
        uid = uid_counter[0]
        uid_counter[0] = uid + 1
        packet = DataPacket(
            uid=uid,
            src=src,
            dst=dst,
            size_bytes=size,
            created_s=now,
            flow=flow_id,
            seq=seq,
            ttl=ttl,
        )
        metrics.generate(packet)
        if seq + 1 < len(times):
            kernel.schedule(times[seq + 1], fire, seq + 1)
        node.app_send(now, packet)

    kernel.schedule(times[0], fire, 0)


def _schedule_service(
    kernel: Kernel,
    service: NodeService,
    topology: PositionTable,
    nodes: list[NodeDriver],
    duration_s: float,
) -> None:
    start, period = float(service.start_s), float(service.period_s)
    if period <= 0:
        raise InputError("services.period_s", period, "a period > 0 s")

    def fire(k: int) -> None:
        now = kernel.now
        events = service.step(now, topology.positions(now), topology.velocities(now))
        for node, event in events:
            nodes[node].handle(now, event)
        nxt = start + (k + 1) * period
        if nxt <= duration_s:
            kernel.schedule(nxt, fire, k + 1)

    if start <= duration_s:
        kernel.schedule(start, fire, 0)


def _sum_stats(routers: Sequence[Router]) -> dict[str, Any]:
    """Sum the numeric ``stats`` counters of every router (keys in sorted order)."""
    total: dict[str, Any] = {}
    for router in routers:
        for key, value in getattr(router, "stats", {}).items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                continue
            total[key] = total.get(key, 0) + value
    return dict(sorted(total.items()))
