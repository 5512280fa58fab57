"""Record campaign runs for the animated view: the runs of one cell, re-run with a recorder.

Campaign runs store metrics only. To show one in ``ugvnet view`` (and in the report), pick
the runs of one cell (the protocols of one network size, distribution and (s, d) pair:
same motion, flows and seeds) and re-run them here with
:class:`~ugvnet.netsim.runlog.RunRecorder` and paths on; the metrics come out the same as
the stored ones (the recorder changes nothing). The report then only reads the saved file
(:func:`ugvnet.view.embed.report_view`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ugvnet.errors import InputError
from ugvnet.experiments.expand import RunSpec


def cell_runs(runs: list[RunSpec], n_nodes: int, distribution: int, pair: int) -> list[RunSpec]:
    """The runs (one per protocol) of the cell ``(n_nodes, distribution, pair)``."""
    cell = [r for r in runs if (r.n_nodes, r.distribution, r.pair) == (n_nodes, distribution, pair)]
    if not cell:
        raise InputError(
            "cell", (n_nodes, distribution, pair), "a (nodes, distribution, pair) of the campaign"
        )
    return cell


def record_runs(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """The saved-run documents of ``specs`` (see :func:`ugvnet.netsim.runlog.saved_run`)."""
    from ugvnet.experiments.netsim_run import build_run_mobility, simulation_config
    from ugvnet.netsim.runlog import RunRecorder, saved_run
    from ugvnet.netsim.simulation import simulate

    docs = []
    for spec in specs:
        config = simulation_config(spec)
        config = config.model_copy(
            update={"outputs": config.outputs.model_copy(update={"record_paths": True})}
        )
        recorder = RunRecorder()
        result = simulate(config, mobility=build_run_mobility(spec, config), recorder=recorder)
        docs.append(saved_run(result, recorder))
    return docs


def save_cell_view(specs: list[RunSpec], path: str | Path) -> Path:
    """Record ``specs`` and write them as one saved-run file (``ugvnet view`` reads it)."""
    from ugvnet.view.runfile import save_run

    return save_run(path, record_runs(specs))
