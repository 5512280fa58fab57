"""The Python API for notebooks and scripts: :func:`simulate`, :func:`track`, :func:`campaign`.

Each function takes a configuration (a model object, a plain dict, a TOML path, or nothing
for the defaults) plus keyword overrides of its top-level fields, validates it exactly as
the command line does (an :class:`~ugvnet.errors.InputError` names the bad field), runs it,
and returns a result object with ``.to_pandas()`` (needs ``pandas``: ``pip install
ugvnet[notebook]``) and figures as :class:`matplotlib.figure.Figure` objects built without
pyplot, so a notebook's backend is left alone::

    import ugvnet

    run = ugvnet.simulate(nodes=20, duration_s=30, protocol="locpred", seed=3)
    run.metrics["pdr"], run.to_pandas()
    study = ugvnet.track(runs=20, duration_s=100, estimators=["ekf", "ukf"])
    study.figure()
    c = ugvnet.campaign("quick", out_dir="quick", jobs=2)
    c.to_pandas().groupby("protocol")["pdr"].mean()
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ugvnet.errors import InputError

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure
    from pydantic import BaseModel

    from ugvnet.estimation.config import TrackingConfig
    from ugvnet.estimation.study import TrackingStudy
    from ugvnet.experiments.config import CampaignConfig
    from ugvnet.experiments.runner import CampaignOutcome
    from ugvnet.experiments.store import RunRecord
    from ugvnet.netsim.config import SimulationConfig
    from ugvnet.netsim.simulation import RunResult

__all__ = ["CampaignRun", "SimulationRun", "TrackingRun", "campaign", "simulate", "track"]

#: ``simulate`` shorthands: a string for these sections is the name of the model they pick.
_NAME_KEYS = {"protocol": "name", "mobility": "model", "channel": "model"}


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:
        raise InputError(
            "to_pandas", "pandas", "an installed pandas (`pip install ugvnet[notebook]`)"
        ) from None
    return pandas


def _base_dict(config: Any, model: type[BaseModel], load: Any) -> dict[str, Any]:
    """``config`` as a plain dict: None, a model instance, a mapping or a TOML path."""
    if config is None:
        return {}
    if isinstance(config, model):
        return config.model_dump(mode="python", exclude_unset=True)
    if isinstance(config, Mapping):
        return dict(config)
    if isinstance(config, str | Path):
        return load(config)
    raise InputError("config", type(config).__name__, "a config object, a dict or a TOML path")


def _merged(data: dict[str, Any], fields: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` with ``fields`` laid over it: tables merged key by key, other values
    replaced."""
    out = dict(data)
    for key, value in fields.items():
        old = out.get(key)
        if isinstance(value, Mapping) and isinstance(old, Mapping):
            out[key] = _merged(dict(old), value)
        else:
            out[key] = value
    return out


def _read_toml(path: str | Path) -> dict[str, Any]:
    from ugvnet.config_io import read_toml

    return read_toml(path)


# --------------------------------------------------------------------------- simulate


@dataclass(frozen=True)
class SimulationRun:
    """One network-simulation run: its configuration, metrics and the full result.

    ``metrics`` are those of ``ugvnet simulate --json`` (docs/netsim.md); ``result`` is the
    simulator's :class:`~ugvnet.netsim.simulation.RunResult` (routers, mobility, paths).
    """

    config: SimulationConfig
    result: RunResult

    @property
    def metrics(self) -> dict[str, Any]:
        """The run's metrics (JSON-able; nested tables such as ``drops``)."""
        return self.result.metrics

    def to_pandas(self) -> pd.DataFrame:
        """One row: every metric, nested ones flattened to ``a.b`` columns."""
        from ugvnet.experiments.store import flatten_metrics

        return _pandas().DataFrame([flatten_metrics(self.metrics)])

    def figure(self, time_s: float | None = None) -> Figure:
        """Node positions (metres) at ``time_s`` (default: the end), radio links within
        range, and each flow's source and destination."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        t = self.config.duration_s if time_s is None else float(time_s)
        pos = self.result.mobility.positions(t)
        fig = Figure(figsize=(6.4, 4.8), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        range_m = self.config.channel.range_m
        for i in range(len(pos)):
            d = ((pos[i + 1 :] - pos[i]) ** 2).sum(axis=1) ** 0.5
            for j in (d <= range_m).nonzero()[0]:
                other = pos[i + 1 + j]
                ax.plot([pos[i, 0], other[0]], [pos[i, 1], other[1]], color="0.8", lw=0.6)
        ax.scatter(pos[:, 0], pos[:, 1], s=14, color="tab:blue", zorder=3, label="node")
        for src, dst in self.result.flows:
            ax.annotate(
                "",
                xy=pos[dst],
                xytext=pos[src],
                arrowprops={"arrowstyle": "->", "color": "tab:red"},
            )
        ax.set_xlim(0, self.config.area.width_m)
        ax.set_ylim(0, self.config.area.height_m)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(
            f"{self.config.protocol.name}, {self.config.nodes} nodes at t = {t:g} s "
            f"(links <= {range_m:g} m, flows in red)",
            fontsize=9,
        )
        return fig


def simulate(config: SimulationConfig | Mapping[str, Any] | str | Path | None = None, **fields):
    """Run one network simulation and return a :class:`SimulationRun`.

    ``fields`` override top-level keys of the configuration (``nodes=20``,
    ``duration_s=30``, ``traffic={"pairs": 2}``); ``protocol``, ``mobility`` and ``channel``
    also accept a bare name (``protocol="locpred"``). Same seed, same metrics.
    """
    from ugvnet.netsim.config import SimulationConfig, config_from_dict
    from ugvnet.netsim.simulation import simulate as run

    data = _base_dict(config, SimulationConfig, _read_toml)
    for key, value in fields.items():
        if key in _NAME_KEYS and isinstance(value, str):
            section = dict(data.get(key) or {})
            if section.get(_NAME_KEYS[key]) != value:
                section = {_NAME_KEYS[key]: value}  # another model: its own defaults
            data[key] = section
        else:
            data[key] = value
    cfg = config_from_dict(data)
    return SimulationRun(cfg, run(cfg))


# --------------------------------------------------------------------------- track


@dataclass(frozen=True)
class TrackingRun:
    """A tracking study (Monte Carlo over realizations, one or more estimators)."""

    config: TrackingConfig
    study: TrackingStudy

    @property
    def summary(self) -> dict[str, Any]:
        """The study's summary (per-estimator errors, consistency tests, timings)."""
        return self.study.summary

    def to_pandas(self) -> pd.DataFrame:
        """Per estimator and measurement time: position, velocity and speed RMSE (m, m/s)
        and the PCRLB position bound; columns ``estimator, time_s, position_rmse_m,
        velocity_rmse_mps, speed_rmse_mps``."""
        import numpy as np

        frames = []
        for name, outcome in self.study.outcomes.items():
            frames.append(
                {
                    "estimator": np.full(len(self.study.times_s), name),
                    "time_s": self.study.times_s,
                    "position_rmse_m": outcome.position_rmse,
                    "velocity_rmse_mps": outcome.velocity_rmse,
                    "speed_rmse_mps": outcome.speed_rmse,
                }
            )
        pd = _pandas()
        return pd.concat([pd.DataFrame(f) for f in frames], ignore_index=True)

    def figure(self) -> Figure:
        """Position RMSE of each estimator against the PCRLB (paper Fig. 6 style)."""
        from ugvnet.report.tracking_figures import rmse_vs_pcrlb

        return rmse_vs_pcrlb(self.study)

    def track_figure(self) -> Figure:
        """One realization's true and estimated track (paper Fig. 4)."""
        from ugvnet.report.tracking_figures import fig4_track

        return fig4_track(self.study)


def track(
    config: TrackingConfig | Mapping[str, Any] | str | Path | None = None,
    *,
    store: str = "full",
    chunk: int = 250,
    **fields,
):
    """Run a tracking study (``ugvnet track``) and return a :class:`TrackingRun`.

    ``fields`` override keys of :class:`~ugvnet.estimation.config.TrackingConfig`
    (``runs=20``, ``estimators=["ekf", "pf"]``). ``store="summary"`` filters ``chunk``
    realizations at a time and keeps only the statistics (``ugvnet track --store
    summary``; the same summary, and ``study.truth`` and each outcome's ``result`` hold
    realization 0 only).
    """
    from ugvnet.config_io import build_model
    from ugvnet.estimation.config import TrackingConfig
    from ugvnet.estimation.study import run_tracking_study

    data = {**_base_dict(config, TrackingConfig, _read_toml), **fields}
    cfg = build_model(TrackingConfig, data)
    return TrackingRun(cfg, run_tracking_study(cfg, store=store, chunk=chunk))


# --------------------------------------------------------------------------- campaign


@dataclass(frozen=True)
class CampaignRun:
    """A finished (or resumed) campaign: its configuration, outcome and stored runs."""

    config: CampaignConfig
    outcome: CampaignOutcome
    records: list[RunRecord]

    @property
    def out_dir(self) -> Path:
        """Folder of the result store (``results.sqlite``)."""
        return self.outcome.out_dir

    def to_pandas(self) -> pd.DataFrame:
        """One row per run of this campaign: coordinates, status and flattened metrics (the
        columns of ``ugvnet results export``)."""
        from ugvnet.experiments.store import export_rows

        columns, rows = export_rows(self.records)
        return _pandas().DataFrame(rows, columns=columns)

    def figure(self, metric: str = "pdr") -> Figure:
        """``metric`` (``pdr``, ``delay_ms`` or ``pdr_of_bound``) averaged over
        distributions and pairs against N, one line per protocol, 95 % t-intervals."""
        from ugvnet.report.aggregate import build_table
        from ugvnet.report.network_figures import versus_n_figure

        labels = {
            "pdr": "average PDR",
            "delay_ms": "average E2E delay excl. discovery [ms]",
            "pdr_of_bound": "PDR / reachability bound",
        }
        if metric not in labels:
            raise InputError("metric", metric, "one of " + ", ".join(labels))
        c = self.config
        table = build_table(
            self.records,
            c.sizes,
            c.sweep.distributions,
            c.sweep.pairs,
            c.series,
            c.mode,
            {run.run_id for run in self.outcome.runs},
        )
        return versus_n_figure(table, metric, labels[metric], f"{c.name}: {labels[metric]}")


def campaign(
    config: CampaignConfig | Mapping[str, Any] | str | Path,
    out_dir: str | Path | None = None,
    *,
    jobs: int = 1,
    dask: str | None = None,
    **fields: Any,
) -> CampaignRun:
    """Run (or resume) a campaign and return a :class:`CampaignRun`.

    ``config`` is a :class:`~ugvnet.experiments.config.CampaignConfig`, a dict in the file
    layout, a TOML path or a preset name (``"quick"``); ``fields`` override its top-level
    keys, a table merged key by key into the one it replaces, e.g.
    ``ugvnet.campaign("quick", duration_s=20, channel={"range_m": 200},
    sweep={"protocol.params.k_sigma": [1, 2, 3]})`` (docs/experiments.md). Results go to
    ``out_dir`` (default ``./<name>``); finished runs are not run again. ``jobs`` worker
    processes (1: in this process) or a Dask scheduler ``dask`` as on the command line.
    """
    from ugvnet.experiments.backends import make_backend
    from ugvnet.experiments.config import (
        CampaignConfig,
        build_campaign,
        preset_names,
        preset_text,
    )
    from ugvnet.experiments.runner import run_campaign
    from ugvnet.experiments.store import ResultStore

    def load(source: str | Path) -> dict[str, Any]:
        import tomllib

        if not Path(source).is_file() and str(source) in preset_names():
            return tomllib.loads(preset_text(str(source)))
        return _read_toml(source)

    data = config.file_dict() if isinstance(config, CampaignConfig) else None
    data = _base_dict(config, CampaignConfig, load) if data is None else data
    cfg = build_campaign(_merged(data, fields))
    target = Path(out_dir) if out_dir is not None else Path(cfg.name)
    backend = make_backend(jobs, dask)
    try:
        outcome = run_campaign(cfg, target, backend)
    finally:
        backend.close()
    ids = {run.run_id for run in outcome.runs}
    with ResultStore.open_existing(target) as store:
        records = [r for r in store.records(campaign=cfg.name) if r.run_id in ids]
    return CampaignRun(cfg, outcome, records)
