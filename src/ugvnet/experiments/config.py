"""Campaign configuration: the schema of a campaign TOML file, validated once at the edge.

A *campaign* is a set of network-simulation runs over sweep axes (network sizes, spatial
distributions, (source, destination) pairs, protocols). It is pure data; the expansion into
individual runs lives in :mod:`ugvnet.experiments.expand`.

Two modes (see docs/experiments.md):

``paired`` (the default for any claim we make ourselves)
    every protocol runs on the same mobility trace, the same (s, d) pair and the same seeds,
    so a difference between protocols is the protocol's alone.
``paper``
    §5.2.1 literally: AODV runs over Random Waypoint; the LocPred protocols run with the
    source fixed at the EKF estimate at a converged sample k_c of one Gauss-Markov trajectory
    and the destination fixed at a uniformly drawn position.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from ugvnet.config_io import StrictModel, build_model, read_toml
from ugvnet.errors import InputError

#: The protocols of the paper, a campaign's default.
PAPER_PROTOCOLS = ("aodv", "locpred", "locpred-let")

#: The run function used unless a campaign names another one ("module:function").
DEFAULT_SIMULATOR = "ugvnet.experiments.netsim_run:run"


def _registered_protocol(name: str) -> str:
    from ugvnet.routing.registry import PROTOCOL_REGISTRY

    return PROTOCOL_REGISTRY.validate(name)


#: A name of the protocol registry (``ugvnet.protocols``).
ProtocolName = Annotated[str, AfterValidator(_registered_protocol)]
PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
#: Times in seconds up to about 30 years of simulated time; the work budget refuses far less.
TimeS = Annotated[float, Field(ge=0, le=1e9)]


class NetworkConfig(StrictModel):
    """Radio network: area in metres, range in metres, reception model."""

    area_m: tuple[Annotated[float, Field(ge=1, le=1e6)], Annotated[float, Field(ge=1, le=1e6)]] = (
        2000.0,
        1500.0,
    )
    range_m: Annotated[float, Field(gt=0, le=1e6)] = 250.0
    #: A registered channel model (``ugvnet.channels``).
    channel: str = "rician"
    #: Rician K-factor (linear); None keeps the simulator's default. Rayleigh at 0.
    rician_k: Annotated[float, Field(ge=0, le=1e4)] | None = None
    collisions: bool = False
    #: A MAC of :mod:`ugvnet.netsim.mac_registry` (docs/netsim.md): "ideal" (no
    #: contention), "csma" (carrier sense, DCF-style backoff), "dcf" (IEEE 802.11 DCF).
    #: "none" is a deprecated name of "ideal".
    mac: str = "ideal"

    @field_validator("mac")
    @classmethod
    def _known_mac(cls, v: str) -> str:
        from ugvnet.netsim.mac_registry import validate

        return validate(v)

    @field_validator("channel")
    @classmethod
    def _known_channel(cls, value: str) -> str:
        from ugvnet.netsim.channel_registry import CHANNEL_REGISTRY

        return CHANNEL_REGISTRY.validate(value)


class MobilityConfig(StrictModel):
    """Motion of the nodes (every node in paired mode; the RWP nodes in paper mode)."""

    #: A registered mobility model (``ugvnet.mobility``).
    model: str = "rwp"
    #: Mapped to the model's own parameters by its registration (mobility.registry).
    speed_mps: Annotated[float, Field(gt=0, le=1000.0)] = 45.0
    pause_s: Annotated[float, Field(ge=0, le=1e6)] = 0.0

    @field_validator("model")
    @classmethod
    def _known_model(cls, value: str) -> str:
        from ugvnet.mobility.registry import MOBILITY_REGISTRY

        return MOBILITY_REGISTRY.validate(value)


class TrafficConfig(StrictModel):
    """One CBR/UDP flow from the pair's source to its destination."""

    rate_pps: Annotated[float, Field(gt=0, le=1e6)] = 4.0
    packet_bytes: Annotated[int, Field(ge=1, le=65507)] = 512
    start_s: TimeS = 1.0
    #: None: until the end of the run.
    stop_s: Annotated[float, Field(gt=0, le=1e9)] | None = None


class SweepConfig(StrictModel):
    """The axes of the experiment (§5.2.1: N_nodes, N_dist, N_pairs)."""

    n_nodes: Annotated[list[Annotated[int, Field(ge=2, le=100000)]], Field(min_length=1)] = [
        50,
        75,
        100,
        125,
    ]
    distributions: Annotated[int, Field(ge=1, le=100_000)] = 5
    pairs: Annotated[int, Field(ge=1, le=100_000)] = 10

    @field_validator("n_nodes")
    @classmethod
    def _unique_sizes(cls, value: list[int]) -> list[int]:
        if len(set(value)) != len(value):
            raise ValueError("network sizes must be distinct")
        return value


class PaperModeConfig(StrictModel):
    """Parameters used only in ``paper`` mode (the LocPred source of §5.2.1)."""

    #: The "manually-chosen time sample k_c at which the EKF has converged", in seconds.
    converged_time_s: Annotated[float, Field(gt=0, le=1e7)] = 100.0
    #: Length of the one Gauss-Markov trajectory the EKF tracks, seconds (>= converged_time_s).
    trajectory_s: Annotated[float, Field(gt=0, le=1e7)] = 150.0


class CampaignConfig(StrictModel):
    """A whole campaign (one TOML file)."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")] = "campaign"
    mode: Literal["paired", "paper"] = "paired"
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 2016
    duration_s: Annotated[float, Field(gt=0, le=1e9)] = 100.0
    # The simulator comes before the protocols: its module is imported first, so protocols
    # it registers when imported are known when the protocol names are checked.
    simulator: Annotated[str, Field(pattern=r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")] = DEFAULT_SIMULATOR
    protocols: Annotated[list[ProtocolName], Field(min_length=1)] = list(PAPER_PROTOCOLS)
    network: NetworkConfig = NetworkConfig()
    mobility: MobilityConfig = MobilityConfig()
    traffic: TrafficConfig = TrafficConfig()
    sweep: SweepConfig = SweepConfig()
    paper: PaperModeConfig = PaperModeConfig()

    @field_validator("simulator")
    @classmethod
    def _importable_simulator(cls, value: str) -> str:
        # Imported now: a simulator module may register protocols of its own when imported.
        import importlib

        module = value.partition(":")[0]
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise PydanticCustomError(
                "simulator", "an importable 'module:function' ({error})", {"error": str(exc)}
            ) from None
        return value

    @field_validator("name")
    @classmethod
    def _not_a_parent(cls, value: str) -> str:
        # "." or ".." would put the store into the current or the parent folder
        if set(value) == {"."}:
            raise ValueError("a name that is not only dots (letters, digits, _ . -)")
        return value

    @field_validator("protocols")
    @classmethod
    def _known_protocols(cls, value: list[str]) -> list[str]:
        if len(set(value)) != len(value):
            raise ValueError("protocols must be distinct")
        return value

    @model_validator(mode="after")
    def _consistent_times(self) -> CampaignConfig:
        if self.traffic.start_s >= self.duration_s:
            raise ValueError(
                f"traffic.start_s ({self.traffic.start_s}) must be < duration_s ({self.duration_s})"
            )
        if self.traffic.stop_s is not None and self.traffic.stop_s <= self.traffic.start_s:
            raise ValueError("traffic.stop_s must be > traffic.start_s")
        if self.traffic.stop_s is not None and self.traffic.stop_s > self.duration_s:
            raise ValueError(
                f"traffic.stop_s ({self.traffic.stop_s}) must be <= duration_s ({self.duration_s})"
            )
        if self.paper.trajectory_s < self.paper.converged_time_s:
            raise ValueError("paper.trajectory_s must be >= paper.converged_time_s")
        return self


def _campaign_error(exc: InputError) -> InputError:
    """Make a model-validator message name the key it is about."""
    if exc.field in ("", "config") and isinstance(exc.allowed, str):
        return InputError("campaign", exc.value if exc.value is not None else "", exc.allowed)
    return exc


def build_campaign(data: dict, source: str = "campaign") -> CampaignConfig:
    """Validate a dict (parsed TOML) into a :class:`CampaignConfig`; InputError on error."""
    if not isinstance(data, dict):
        raise InputError(source, data, "a TOML table")
    try:
        return build_model(CampaignConfig, data)
    except InputError as exc:
        raise _campaign_error(exc) from None


# ---------------------------------------------------------------------------------------
# Presets shipped as package data.


def preset_names() -> list[str]:
    """Names of the built-in presets (``paper``, ``paper-literal``, ``quick``, ...)."""
    folder = resources.files("ugvnet.experiments") / "presets"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def preset_text(name: str) -> str:
    """The TOML text of a built-in preset; InputError naming the presets if unknown."""
    if name not in preset_names():
        raise InputError("preset", name, "one of " + ", ".join(preset_names()))
    return (resources.files("ugvnet.experiments") / "presets" / f"{name}.toml").read_text("utf-8")


def load_campaign(source: str | Path) -> CampaignConfig:
    """Load a campaign from a TOML file path, or from a preset name."""
    import tomllib

    p = Path(source)
    if not p.is_file() and str(source) in preset_names():
        return build_campaign(tomllib.loads(preset_text(str(source))))
    if not p.is_file():
        raise InputError(
            "campaign",
            str(source),
            "an existing TOML file or a preset: " + ", ".join(preset_names()),
        )
    data = read_toml(p, field="campaign")
    if not data:
        raise InputError(
            "campaign",
            str(p),
            "a campaign file with at least one setting (an empty file is not the default "
            "campaign; `ugvnet config show quick` prints one to start from)",
        )
    return build_campaign(data)
