"""Configuration of one network-simulation run (validated once, at the edge).

A run is a pure function of a :class:`SimulationConfig`: the seed is part of it, and every
random stream (mobility, traffic pairs, jitter, channel draws, services) is spawned from it.
Defaults follow the paper's §5.2.1 scenario: 2000 m x 1500 m, range 250 m, 45 m/s Random
Waypoint, CBR/UDP 4 packets/s x 512 bytes, 802.11b-like 11 Mb/s link.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from ugvnet.config_io import StrictModel, build_model, load_model
from ugvnet.errors import InputError, require
from ugvnet.netsim.reachability import ReachabilityConfig


class AreaConfig(StrictModel):
    """Bounded simulation area [0, width_m] x [0, height_m]."""

    width_m: float = Field(2000.0, ge=1.0, le=1e6)
    height_m: float = Field(1500.0, ge=1.0, le=1e6)


class MobilityConfig(StrictModel):
    """Mobility model by registry name plus its own parameters.

    ``params`` go to the mobility model unchanged (for ``rwp`` e.g. ``speed_mps``,
    ``pause_s``; for ``trace`` the ``path``). ``sample_step_s`` is the grid on which the
    simulator samples a non-sampled model once (vectorised over nodes) and interpolates
    linearly in between; traces and other sampled models are used on their own grid.
    """

    model: str = "rwp"
    params: dict[str, Any] = Field(default_factory=dict)
    sample_step_s: float = Field(0.1, ge=1e-3, le=60.0)

    @field_validator("model")
    @classmethod
    def _known_model(cls, v: str) -> str:
        from ugvnet.mobility.registry import MOBILITY_REGISTRY

        return MOBILITY_REGISTRY.validate(v)

    @model_validator(mode="after")
    def _known_params(self) -> MobilityConfig:
        from ugvnet.mobility.registry import check_params

        try:
            check_params(self.model, self.params)
        except InputError as exc:  # report the TOML key path: mobility.params.<key>
            key = exc.field.removeprefix("mobility.")
            raise InputError(f"params.{key}", exc.value, exc.allowed) from None
        return self


class ChannelConfig(StrictModel):
    """Reception model.

    ``unit-disk``: a frame is received iff the distance is <= ``range_m``.
    ``rician``: log-distance path loss with exponent ``path_loss_exponent`` and Rician
    fading with factor ``k_factor`` (linear, 0 = Rayleigh); the receive threshold is
    calibrated so that without fading the range is exactly ``range_m`` (docs/netsim.md).
    """

    model: str = "unit-disk"
    range_m: float = Field(250.0, gt=0, le=1e6)
    k_factor: float = Field(6.0, ge=0, le=1e12)  # 1e8: no fading in effect
    path_loss_exponent: float = Field(3.0, ge=1.0, le=10.0)
    tx_power_dbm: float = Field(20.0, ge=-100.0, le=100.0)
    frequency_hz: float = Field(2.412e9, ge=1e3, le=1e12)
    reference_distance_m: float = Field(1.0, ge=1e-3, le=1e3)
    propagation_speed_mps: float = Field(299_792_458.0, ge=1e3, le=299_792_458.0)

    @field_validator("model")
    @classmethod
    def _known_model(cls, v: str) -> str:
        from ugvnet.netsim.channel_registry import CHANNEL_REGISTRY

        return CHANNEL_REGISTRY.validate(v)


#: 802.11b (DSSS/CCK) PHY rates in bit/s (IEEE 802.11-2016 §16, §17).
DSSS_RATES_BPS = (1e6, 2e6, 5.5e6, 11e6)


class PhyConfig(StrictModel):
    """The interference PHY of the ``dcf`` MAC (:mod:`ugvnet.netsim.phy.sinr`).

    Powers in dBm, ratios in dB. A frame is decoded when its SINR stays at or above
    ``decode_sinr_db`` of its rate (1, 2, 5.5, 11 Mb/s) over its whole duration. The
    standard specifies receiver sensitivities, not SINR thresholds; the defaults are the
    SINR at which the bit-error rates of ns-3's ``DsssErrorRateModel`` (DBPSK and DQPSK in
    closed form, CCK by its fitted curves) give a 10 % error rate for a 576-byte MPDU
    (negative at 1 Mb/s: the 11-chip spreading gain). ``noise_dbm`` None: thermal noise
    over 22 MHz with a 7 dB noise figure (-93.97 dBm, ns-3's default). On the Rician channel
    the link budget is shifted so that the fade-free received power at ``channel.range_m``
    is ``power_at_range_dbm``.
    """

    decode_sinr_db: tuple[float, float, float, float] = (-3.4, 1.2, 6.0, 10.0)
    preamble_detect_sinr_db: float = Field(4.0, ge=0)
    preamble_min_dbm: float = -82.0
    cca_ed_dbm: float = -62.0  # energy detection (ns-3 CcaEdThreshold)
    cca_preamble_dbm: float = -82.0  # preamble detection (ns-3 CcaSensitivity)
    capture_margin_db: float | None = Field(None, ge=0)  # None: no frame capture (ns-3)
    #: Preamble detection decided this long after a frame arrives, for the strongest frame
    #: that arrived in the meantime, against all of them (ns-3: 4 us); 0: at the instant
    #: it arrives, the first of frames arriving together winning (docs/netsim.md). At most
    #: the long PLCP preamble (144 us), within which detection has to happen.
    preamble_window_s: float = Field(0.0, ge=0, le=144e-6)
    noise_dbm: float | None = None
    power_at_range_dbm: float = -82.0  # = preamble_min_dbm: range_m is where detection ends
    #: Beyond the distance where a fade-free frame arrives this far below the noise, its
    #: power is left out of the interference sum (Rician channel only).
    interference_floor_db: float = Field(10.0, ge=0)


class DcfConfig(StrictModel):
    """IEEE 802.11-2016 §10.3 DCF for 802.11b (the ``dcf`` MAC, :mod:`ugvnet.netsim.mac.dcf`).

    Times in seconds, rates in bit/s, sizes in bytes. Unicast data at ``data_rate_bps``;
    broadcasts and RTS at ``basic_rate_bps``; ACK and CTS at ``basic_rate_bps`` too, or with
    ``response_rate_bps`` set at the highest rate not above it nor above the rate of the
    frame they answer (IEEE 802.11-2016 §10.6.6.5 with that rate as the highest of the basic
    rate set; ns-3 3.44's 802.11b: 11 Mb/s, its basic set holding all four DSSS rates).
    ``arrival_access``: what a frame does that reaches a node with no backoff pending while
    its medium is idle: ``"immediate"`` (default) goes at once if the medium has been idle
    for DIFS (EIFS) already and draws a backoff otherwise; ``"defer"`` (ns-3 3.44's
    ``ChannelAccessManager``) goes DIFS after its arrival (after the EIFS, if later), without
    a backoff even if the medium turns busy meanwhile (then DIFS after it turns idle). A
    frame that finds the medium busy draws a backoff either way. ``eifs_start``: the EIFS
    after a frame received in error runs from the instant the medium turns idle
    (``"idle"``, default, the standard's §10.3.2.3.7) or from that frame's end, no earlier
    than DIFS after the medium turns idle (``"error-end"``, ns-3 3.44's
    ``ChannelAccessManager``). ``rts_threshold_bytes`` None: no
    RTS/CTS (ns-3's default); else MPDUs longer than it are preceded by RTS/CTS.
    ``propagation_delay`` True: every receiver sees a frame from its start + d/c to its
    end + d/c (d the distance at the frame's start, c ``channel.propagation_speed_mps``),
    for carrier sense, reception and the ACK's round trip, as ns-3's
    ``ConstantSpeedPropagationDelayModel``; False (default): from its start to its end.
    """

    data_rate_bps: float = 11e6
    basic_rate_bps: float = 1e6
    slot_s: float = Field(20e-6, gt=0)
    sifs_s: float = Field(10e-6, gt=0)
    plcp_s: float = Field(192e-6, ge=0)  # long PLCP preamble + header
    cw_min: int = Field(31, ge=1)
    cw_max: int = Field(1023, ge=1)
    short_retry_limit: int = Field(7, ge=1)
    long_retry_limit: int = Field(4, ge=1)
    rts_threshold_bytes: int | None = Field(None, ge=0)
    mac_header_bytes: int = Field(36, ge=0)  # MAC header 24 + LLC/SNAP 8 + FCS 4
    propagation_delay: bool = False
    #: A frame still untransmitted this long after it was queued is discarded when the MAC
    #: wins channel access for it (ns-3's WifiMacQueue MaxDelay, 0.5 s); None: no limit.
    queue_lifetime_s: float | None = Field(None, gt=0, le=1e6)
    #: A discarded unicast reaches the router as LinkFailure, as in ns-3 3.44's AODV, whose
    #: NotifyTxError ignores why the MAC dropped a frame; False: it is only counted.
    queue_expiry_feedback: bool = False
    response_rate_bps: float | None = None
    arrival_access: Literal["immediate", "defer"] = "immediate"
    eifs_start: Literal["idle", "error-end"] = "idle"

    @field_validator("data_rate_bps", "basic_rate_bps", "response_rate_bps")
    @classmethod
    def _known_rate(cls, v: float | None) -> float | None:
        if v is not None and v not in DSSS_RATES_BPS:
            raise ValueError(
                f"an 802.11b rate: {', '.join(f'{r:g}' for r in DSSS_RATES_BPS)} bit/s"
            )
        return v

    @model_validator(mode="after")
    def _window(self) -> DcfConfig:
        if self.cw_max < self.cw_min:
            raise ValueError(f"cw_max {self.cw_max} < cw_min {self.cw_min}")
        if self.queue_expiry_feedback and self.queue_lifetime_s is None:
            raise InputError("queue_expiry_feedback", True, "false unless queue_lifetime_s is set")
        return self


class ArpConfig(StrictModel):
    """Optional ARP between the node drivers and the MAC (:mod:`ugvnet.netsim.arp`); off by
    default. Defaults are ns-3's ``ArpCache``: cache entries live ``alive_timeout_s``, a
    request is repeated after ``wait_reply_timeout_s`` up to ``max_retries`` times, at most
    ``pending_frames`` frames wait per unresolved address."""

    enabled: bool = False
    alive_timeout_s: float = Field(120.0, gt=0)
    wait_reply_timeout_s: float = Field(1.0, gt=0)
    max_retries: int = Field(3, ge=0)
    pending_frames: int = Field(3, ge=1)


#: Most whole steps a jittered broadcast's window may hold (``LinkConfig.jitter_step_s``).
MAX_JITTER_STEPS = 1e9


class LinkConfig(StrictModel):
    """Link layer: the MAC by registry name (:mod:`ugvnet.netsim.mac_registry`) and its
    parameters (docs/netsim.md).

    ``ideal`` (default): 802.11b-like timing without contention. Airtime of a frame of ``b``
    IP bytes: ``access_delay_s + phy_preamble_s + 8 (b + mac_overhead_bytes) /
    data_rate_bps``; a unicast adds ``ack_s`` (SIFS + ACK). A failed unicast is retried up
    to ``unicast_retries`` times before link-layer feedback reaches the router. ``csma``:
    the constant ``access_delay_s`` is replaced by carrier sense over
    ``carrier_sense_range_m``, ``difs_s`` and a backoff of ``U{0..CW}`` slots of ``slot_s``,
    CW starting at ``cw_min`` and doubling per failed unicast attempt up to ``cw_max``.
    ``dcf``: the standard's DCF with the parameters of ``dcf`` over the PHY of ``phy``
    (the fields above other than ``queue_frames`` and the jitter fields do not apply).
    ``none`` is a deprecated name of ``ideal``.

    Broadcast jitter: a router's jittered broadcast waits ``U(0, jitter_max_s)`` s (RFC
    5148) before it is queued; with ``jitter_step_s`` > 0 a whole number of steps instead,
    0 to ``floor(jitter_max_s / jitter_step_s)`` inclusive (ns-3 3.44's AODV: 0..10 ms in
    1 ms steps, :mod:`ugvnet.netsim.jitter`). Off (0) by default.
    """

    data_rate_bps: float = Field(11e6, ge=1e3, le=1e12)
    mac_overhead_bytes: int = Field(36, ge=0, le=65535)  # MAC header 24 + LLC/SNAP 8 + FCS 4
    phy_preamble_s: float = Field(192e-6, ge=0, le=1.0)  # long PLCP preamble + header at 1 Mb/s
    access_delay_s: float = Field(
        360e-6, ge=0, le=1.0
    )  # DIFS 50 us + mean idle backoff 15.5 x 20 us
    ack_s: float = Field(314e-6, ge=0, le=1.0)  # SIFS 10 us + ACK (PLCP 192 us + 14 B at 1 Mb/s)
    unicast_retries: int = Field(6, ge=0, le=255)  # 802.11 short retry limit 7 attempts in total
    slot_s: float = Field(20e-6, ge=0, le=1.0)  # 802.11b slot time
    cw_min: int = Field(31, ge=0, le=1_000_000)  # retry backoff window (slots), doubled per retry
    cw_max: int = Field(1023, ge=0, le=1_000_000)
    queue_frames: int = Field(64, ge=1, le=1_000_000)
    jitter_max_s: float = Field(0.010, ge=0, le=10.0)
    jitter_step_s: float = Field(0.0, ge=0, le=10.0)
    collisions: bool = False
    mac: str = "ideal"
    difs_s: float = Field(50e-6, ge=0, le=1.0)  # 802.11b DIFS = SIFS 10 us + 2 slots (csma only)
    # None: max(2 x channel range_m, the channel's candidate radius) (csma only)
    carrier_sense_range_m: float | None = Field(None, gt=0, le=1e7)
    dcf: DcfConfig = Field(default_factory=DcfConfig)
    phy: PhyConfig = Field(default_factory=PhyConfig)
    arp: ArpConfig = Field(default_factory=ArpConfig)

    @field_validator("mac")
    @classmethod
    def _known_mac(cls, v: str) -> str:
        from ugvnet.netsim.mac_registry import validate

        return validate(v)

    @model_validator(mode="after")
    def _window_order(self) -> LinkConfig:
        if self.cw_min > self.cw_max:
            raise InputError("cw_min", self.cw_min, f"at most cw_max ({self.cw_max})")
        if self.jitter_step_s > self.jitter_max_s:
            raise InputError(
                "jitter_step_s", self.jitter_step_s, f"at most jitter_max_s ({self.jitter_max_s})"
            )
        # the steps are drawn as integers: a step far below the window would overflow them
        if 0 < self.jitter_step_s < self.jitter_max_s / MAX_JITTER_STEPS:
            raise InputError(
                "jitter_step_s",
                self.jitter_step_s,
                f"0 (off) or at least jitter_max_s / {MAX_JITTER_STEPS:.0e}"
                f" ({self.jitter_max_s / MAX_JITTER_STEPS:g} s)",
            )
        return self


class FlowConfig(StrictModel):
    """One CBR flow from node ``src`` to node ``dst``."""

    src: int = Field(ge=0)
    dst: int = Field(ge=0)

    @model_validator(mode="after")
    def _distinct(self) -> FlowConfig:
        if self.src == self.dst:
            raise ValueError(f"source equals destination ({self.src})")
        return self


class TrafficConfig(StrictModel):
    """CBR over UDP. Either explicit ``flows`` or ``pairs`` random (src, dst) pairs drawn
    from the run's seed (distinct sources and destinations within a pair)."""

    flows: list[FlowConfig] = Field(default_factory=list)
    pairs: int = Field(1, ge=0, le=1_000_000)
    rate_pps: float = Field(4.0, gt=0, le=1e6)
    size_bytes: int = Field(512, ge=1, le=65507)
    start_s: float = Field(1.0, ge=0, le=1e9)
    stop_s: float | None = Field(None, ge=0, le=1e9)
    port: int = Field(9, ge=1, le=65535)
    ttl: int = Field(64, ge=1, le=255)


class ProtocolConfig(StrictModel):
    """Routing protocol by registry name; ``params`` go to its factory (None if empty)."""

    name: str = "aodv"
    params: dict[str, Any] = Field(default_factory=dict)

    @field_validator("name")
    @classmethod
    def _known_protocol(cls, v: str) -> str:
        from ugvnet.routing.registry import PROTOCOL_REGISTRY

        return PROTOCOL_REGISTRY.validate(v)

    @model_validator(mode="after")
    def _known_params(self) -> ProtocolConfig:
        from ugvnet.routing.registry import PROTOCOL_REGISTRY

        # The factory validates its own parameter model; building one router checks them
        # now rather than after the mobility has been generated.
        try:
            PROTOCOL_REGISTRY.get(self.name)(0, dict(self.params) or None)
        except InputError as exc:
            raise InputError(exc.field.removeprefix("protocol."), exc.value, exc.allowed) from None
        return self


class ServiceConfig(StrictModel):
    """A per-node service (e.g. localization) by name from :mod:`ugvnet.netsim.services`."""

    name: str
    params: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _known_params(self) -> ServiceConfig:
        from ugvnet.netsim import services

        try:
            services.check_params(self.name, self.params)
        except InputError as exc:
            field = "name" if exc.field == "services.name" else exc.field
            raise InputError(field, exc.value, exc.allowed) from None
        return self


class OutputConfig(StrictModel):
    """Optional artefacts of a run."""

    pcap: Path | None = None
    trace_out: Path | None = None
    record_paths: bool = True


class SimulationConfig(StrictModel):
    """Everything that determines one run."""

    nodes: int = Field(50, ge=2, le=1_000_000)
    area: AreaConfig = Field(default_factory=AreaConfig)
    duration_s: float = Field(200.0, gt=0, le=1e9)
    seed: int = Field(1, ge=0, lt=2**63)
    mobility: MobilityConfig = Field(default_factory=MobilityConfig)
    channel: ChannelConfig = Field(default_factory=ChannelConfig)
    link: LinkConfig = Field(default_factory=LinkConfig)
    traffic: TrafficConfig = Field(default_factory=TrafficConfig)
    protocol: ProtocolConfig = Field(default_factory=ProtocolConfig)
    services: list[ServiceConfig] = Field(default_factory=list)
    outputs: OutputConfig = Field(default_factory=OutputConfig)
    reachability: ReachabilityConfig = Field(default_factory=ReachabilityConfig)

    @property
    def traffic_stop_s(self) -> float:
        """When the CBR sources stop (the run's duration unless set)."""
        stop = self.traffic.stop_s
        return self.duration_s if stop is None else min(stop, self.duration_s)


def check_config(config: SimulationConfig) -> SimulationConfig:
    """Checks across sections (flow endpoints are nodes, stop after start); raises
    :class:`InputError` naming the field. Called by :func:`config_from_dict` and by
    :func:`ugvnet.netsim.simulation.simulate`."""
    for i, flow in enumerate(config.traffic.flows):
        for end in ("src", "dst"):
            node = getattr(flow, end)
            require(
                node < config.nodes,
                f"traffic.flows.{i}.{end}",
                node,
                f"a node index 0..{config.nodes - 1}",
            )
    traffic = config.traffic
    has_traffic = bool(traffic.flows) or traffic.pairs > 0
    require(
        not has_traffic or traffic.start_s < config.duration_s,
        "traffic.start_s",
        traffic.start_s,
        f"a time before the end of the run (duration_s = {config.duration_s:g} s)",
    )
    stop = traffic.stop_s
    require(
        stop is None or traffic.start_s < stop <= config.duration_s,
        "traffic.stop_s",
        stop,
        f"a time after traffic.start_s ({traffic.start_s:g} s) and at most duration_s "
        f"({config.duration_s:g} s)",
    )
    max_pairs = config.nodes * (config.nodes - 1)
    require(
        traffic.pairs <= max_pairs,
        "traffic.pairs",
        traffic.pairs,
        f"at most {max_pairs} distinct (source, destination) pairs of {config.nodes} nodes",
    )
    return config


def config_from_dict(data: dict[str, Any]) -> SimulationConfig:
    """Validate a plain dict (e.g. from TOML) into a :class:`SimulationConfig`.

    Raises :class:`ugvnet.errors.InputError` on the first problem.
    """
    return check_config(build_model(SimulationConfig, data))


def load_config(path: str | Path) -> SimulationConfig:
    """Read and validate a TOML configuration file."""
    return check_config(load_model(SimulationConfig, path))
