"""Campaign configuration: a base ``simulate`` configuration plus sweep axes.

A *campaign* is a set of network-simulation runs. Its file is a ``ugvnet simulate --config``
file (:class:`~ugvnet.netsim.config.SimulationConfig`, the same keys: ``nodes``,
``channel.range_m``, ``traffic.size_bytes``, ``protocol.params``, ``services``, ...) plus the
campaign's own keys: ``name``, ``mode``, ``simulator``, ``[paper]`` and ``[sweep]``.
``[sweep]`` holds the axes, each a dotted path of the simulate configuration with a list of
values (``nodes = [50, 75]``, ``"protocol.name" = ["aodv", "locpred-let"]``,
``"protocol.params.k_sigma" = [1, 2, 3]``, ``"channel.range_m" = [200, 250]``), and the
repetitions of each combination: ``distributions`` (spatial node distributions, one mobility
seed each) and ``pairs`` ((source, destination) pairs per distribution). ``seed`` is the
campaign seed every run seed derives from. The expansion into runs lives in
:mod:`ugvnet.experiments.expand`; files in the old campaign names are rewritten by
:mod:`ugvnet.experiments.legacy_keys`.

Two modes (see docs/experiments.md):

``paired`` (the default for any claim we make ourselves)
    every combination of axis values runs on the same mobility trace, the same (s, d) pair
    and the same seeds, so a difference between protocols (or parameter values) is theirs
    alone.
``paper``
    §5.2.1 literally: AODV runs over Random Waypoint; the LocPred protocols run with the
    source fixed at the EKF estimate at a converged sample k_c of one Gauss-Markov trajectory
    and the destination fixed at a uniformly drawn position.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from ugvnet.config_io import StrictModel, build_model, read_toml
from ugvnet.errors import InputError
from ugvnet.experiments import legacy_keys
from ugvnet.experiments.paths import check_path, flatten, set_path
from ugvnet.netsim.config import SimulationConfig, config_from_dict

#: The protocols of the paper.
PAPER_PROTOCOLS = ("aodv", "locpred", "locpred-let")

#: The run function used unless a campaign names another one ("module:function").
DEFAULT_SIMULATOR = "ugvnet.experiments.netsim_run:run"

#: The campaign's own top-level keys; every other key of a campaign file belongs to its
#: base simulate configuration.
CAMPAIGN_KEYS = ("name", "mode", "simulator", "sweep", "paper")

#: Settings of the simulate configuration that the campaign decides per run, so a campaign
#: file may neither set nor sweep them: key -> why.
PER_RUN_KEYS = {
    "traffic.flows": "nothing: a campaign runs one flow per (source, destination) pair "
    "(sweep.pairs)",
    "traffic.pairs": "nothing: the campaign draws its pairs (sweep.pairs)",
    "outputs": "nothing: campaign runs store metrics only (record one cell with "
    "`ugvnet reproduce` or experiments.run_view)",
}

#: Most combinations of axis values in one campaign (each is repeated distributions x
#: pairs times); a bigger product is almost certainly a mistake.
MAX_CELLS = 10_000

#: The axes that are coordinates of their own in the result store (not part of a series).
SIZE_AXIS = "nodes"
PROTOCOL_AXIS = "protocol.name"


class SweepConfig(StrictModel):
    """The axes of a campaign and the repetitions of each combination of their values
    (§5.2.1: N_dist spatial distributions x N_pairs pairs).

    ``axes``: dotted path of the simulate configuration -> the values it takes, in the
    file's order. In a file, every key of ``[sweep]`` other than ``distributions`` and
    ``pairs`` is an axis (quoted dotted keys or nested tables alike).
    """

    axes: dict[str, Any] = Field(default_factory=dict)
    distributions: Annotated[int, Field(ge=1, le=100_000)] = 5
    pairs: Annotated[int, Field(ge=1, le=100_000)] = 10

    @model_validator(mode="before")
    @classmethod
    def _file_layout(cls, data: Any) -> Any:
        if not isinstance(data, dict) or "axes" in data:
            return data
        counts = {k: data[k] for k in ("distributions", "pairs") if k in data}
        axes = flatten({k: v for k, v in data.items() if k not in counts})
        return {**counts, "axes": axes}


class PaperModeConfig(StrictModel):
    """Parameters used only in ``paper`` mode (the LocPred source of §5.2.1)."""

    #: The "manually-chosen time sample k_c at which the EKF has converged", in seconds.
    converged_time_s: Annotated[float, Field(gt=0, le=1e7)] = 100.0
    #: Length of the one Gauss-Markov trajectory the EKF tracks, seconds (>= converged_time_s).
    trajectory_s: Annotated[float, Field(gt=0, le=1e7)] = 150.0


@dataclass(frozen=True)
class Cell:
    """One combination of axis values: ``axes`` (path -> value, the file's axis order) and
    the simulate configuration it gives (``config``, validated; seed and flows are still
    the base's: the expansion sets them per run)."""

    axes: dict[str, Any]
    config: SimulationConfig

    @property
    def series(self) -> str:
        """The label of this combination in tables and figures: the protocol's name, then
        the values of the axes other than the network size and the protocol's name
        (``locpred-let channel.range_m=200.0 protocol.params.k_sigma=1``)."""
        return series_label(self.config.protocol.name, self.axes)


def series_label(protocol: str, axes: dict[str, Any]) -> str:
    """``protocol`` followed by ``path=value`` for every axis but nodes and protocol.name."""
    rest = [
        f"{path}={json.dumps(value, sort_keys=True, separators=(',', ':'))}"
        for path, value in axes.items()
        if path not in (SIZE_AXIS, PROTOCOL_AXIS)
    ]
    return " ".join([protocol, *rest])


class CampaignConfig(StrictModel):
    """A whole campaign (one TOML file): the base simulate configuration, the sweep axes
    and the campaign's own settings."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")] = "campaign"
    mode: Literal["paired", "paper"] = "paired"
    # The simulator comes before the base: its module is imported first, so protocols it
    # registers when imported are known when the protocol names are checked.
    simulator: Annotated[str, Field(pattern=r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")] = DEFAULT_SIMULATOR
    #: The simulate configuration every run starts from; its ``seed`` is the campaign seed.
    base: SimulationConfig = Field(default_factory=SimulationConfig)
    sweep: SweepConfig = Field(default_factory=SweepConfig)
    paper: PaperModeConfig = Field(default_factory=PaperModeConfig)

    @model_validator(mode="before")
    @classmethod
    def _file_layout(cls, data: Any) -> Any:
        # A file is flat: the campaign's keys beside the simulate configuration's.
        if not isinstance(data, dict) or "base" in data:
            return data
        base = {k: v for k, v in data.items() if k not in CAMPAIGN_KEYS}
        for key, allowed in PER_RUN_KEYS.items():
            head, _, tail = key.partition(".")
            section = base.get(head)
            if section is not None and (
                not tail or (isinstance(section, dict) and tail in section)
            ):
                value = section if not tail else section[tail]
                raise InputError(key, value, allowed)
        return {**{k: data[k] for k in CAMPAIGN_KEYS if k in data}, "base": base}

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

    @model_validator(mode="after")
    def _consistent(self) -> CampaignConfig:
        from ugvnet.netsim.config import check_config

        check_config(self.base)
        if self.paper.trajectory_s < self.paper.converged_time_s:
            raise InputError(
                "paper.trajectory_s",
                self.paper.trajectory_s,
                f"at least paper.converged_time_s ({self.paper.converged_time_s:g} s)",
            )
        _check_axes(self)
        self.cells  # every combination validated now, at the edge (and cached)  # noqa: B018
        return self

    # ----------------------------------------------------------------- derived views
    @property
    def seed(self) -> int:
        """The campaign seed (the base configuration's ``seed``)."""
        return self.base.seed

    @property
    def duration_s(self) -> float:
        """The base run length, seconds (an axis may change it per cell)."""
        return self.base.duration_s

    @property
    def cells(self) -> tuple[Cell, ...]:
        """Every combination of axis values (the first axis varies slowest)."""
        return _cells(self.model_dump_json(include={"base", "sweep"}))

    @property
    def sizes(self) -> list[int]:
        """The network sizes of the campaign, in axis order."""
        return _unique(c.config.nodes for c in self.cells)

    @property
    def protocols(self) -> list[str]:
        """The protocol names of the campaign, in axis order."""
        return _unique(c.config.protocol.name for c in self.cells)

    @property
    def series(self) -> list[str]:
        """The series labels (:attr:`Cell.series`) of the campaign, in axis order; with no
        axis but nodes and protocol.name, these are the protocol names."""
        return _unique(c.series for c in self.cells)

    @property
    def run_count(self) -> int:
        """How many runs the campaign has (cells x distributions x pairs)."""
        return len(self.cells) * self.sweep.distributions * self.sweep.pairs

    def file_dict(self) -> dict[str, Any]:
        """The campaign in its file layout (flat; what :func:`build_campaign` reads back)."""
        base = self.base.model_dump(mode="json", exclude_defaults=True)
        base.setdefault("seed", self.base.seed)
        out: dict[str, Any] = {"name": self.name, "mode": self.mode, "simulator": self.simulator}
        out.update(base)
        out["sweep"] = {
            **self.sweep.axes,
            "distributions": self.sweep.distributions,
            "pairs": self.sweep.pairs,
        }
        out["paper"] = self.paper.model_dump(mode="json")
        return out


def _unique(values: Any) -> list[Any]:
    """The distinct ``values`` in order of first appearance."""
    return list(dict.fromkeys(values))


def _axis_error(path: str, value: Any, exc: InputError) -> InputError:
    """The error of one axis value, named by the axis (``sweep.<path>``)."""
    inner = exc.field.removeprefix("config").strip(".")
    where = "" if inner in ("", path) else f" ({inner})"
    return InputError(f"sweep.{path}", value, f"{exc.allowed}{where}")


def _check_axes(campaign: CampaignConfig) -> None:
    """Each axis names a setting, lists distinct valid values, and the axes do not overlap;
    :class:`InputError` naming ``sweep.<path>``."""
    axes = campaign.sweep.axes
    base = campaign.base.model_dump(mode="json")
    paths = list(axes)
    cells = 1
    for path in paths:
        field = f"sweep.{path}"
        values = axes[path]
        check_path(SimulationConfig, path, base, field)
        for key, why in (
            *PER_RUN_KEYS.items(),
            (
                "seed",
                "nothing: seed is the campaign seed; "
                "repeat with sweep.distributions and sweep.pairs",
            ),
        ):
            if path == key or path.startswith(key + "."):
                raise InputError(field, values, why)
        for other in paths:
            if other != path and other.startswith(path + "."):
                raise InputError(field, values, f"an axis that does not contain sweep.{other}")
        if campaign.mode == "paper" and (path == "area" or path.startswith("area.")):
            raise InputError(
                field,
                values,
                "no area axis in paper mode (the LocPred source "
                "is one EKF estimate in the base area)",
            )
        if not isinstance(values, list) or not values:
            raise InputError(field, values, "a non-empty list of values")
        seen: dict[str, Any] = {}
        for value in values:
            try:
                config = config_from_dict(set_path(base, path, value))
            except InputError as exc:
                raise _axis_error(path, value, exc) from None
            key = config.model_dump_json()
            if key in seen:
                raise InputError(
                    field, value, f"distinct values ({seen[key]!r} gives the same configuration)"
                )
            seen[key] = value
        cells *= len(values)
        if cells > MAX_CELLS:
            raise InputError(
                "sweep", f"{cells} combinations", f"at most {MAX_CELLS} combinations of axis values"
            )


@lru_cache(maxsize=16)
def _cells(base_and_sweep_json: str) -> tuple[Cell, ...]:
    """The cells of a campaign, from its base and sweep as JSON (a pure function of its
    text, so the cache never hands out the cells of an edited campaign)."""
    data = json.loads(base_and_sweep_json)
    axes = data["sweep"]["axes"]
    base = data["base"]
    out = []
    for values in itertools.product(*axes.values()):
        chosen = dict(zip(axes, values, strict=True))
        data = base
        for path, value in chosen.items():
            data = set_path(data, path, value)
        try:
            config = config_from_dict(data)
        except InputError as exc:  # valid alone, not together (e.g. two time axes)
            raise InputError("sweep", chosen, f"axis values that go together: {exc}") from None
        out.append(Cell(chosen, config))
    return tuple(out)


def _campaign_error(exc: InputError) -> InputError:
    """Name keys as the file does: base settings without the ``base.`` prefix; a
    model-validator message as ``campaign``."""
    if exc.field.startswith("base."):
        return InputError(exc.field.removeprefix("base."), exc.value, exc.allowed)
    if exc.field in ("", "config", "base") and isinstance(exc.allowed, str):
        return InputError("campaign", exc.value if exc.value is not None else "", exc.allowed)
    return exc


def build_campaign(data: dict, source: str = "campaign") -> CampaignConfig:
    """Validate a dict (a parsed campaign file) into a :class:`CampaignConfig`;
    :class:`InputError` on error. Old campaign keys are renamed (one
    :class:`~ugvnet.errors.DeprecatedKeyWarning` per key, :mod:`.legacy_keys`)."""
    if not isinstance(data, dict):
        raise InputError(source, data, "a TOML table")
    upgraded = legacy_keys.upgrade(data)
    try:
        campaign = build_model(CampaignConfig, upgraded.data)
    except InputError as exc:
        exc = _campaign_error(exc)
        raise InputError(upgraded.name_as_written(exc.field), exc.value, exc.allowed) from None
    legacy_keys.warn(upgraded.notes)  # only for a file that loads: an error stays one line
    return campaign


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
