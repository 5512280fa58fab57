"""One campaign run with the recorder on: its metrics and its saved-run document.

Its own module because both sides need it: a campaign worker
(:func:`ugvnet.experiments.backends.execute_run`) records the runs a campaign is asked to
record, and :mod:`ugvnet.experiments.run_view` re-runs cells that were stored earlier in
worker processes of :mod:`~ugvnet.experiments.backends`; neither imports the other's
module for it, so the package keeps no import cycle.
"""

from __future__ import annotations

from typing import Any

from ugvnet.experiments.expand import RunSpec


def recorded_run(spec: RunSpec) -> tuple[dict[str, Any], dict[str, Any]]:
    """One run of ``spec`` with the recorder and paths on: its metrics (those of the
    campaign's run function, :func:`ugvnet.experiments.netsim_run.run`: neither the
    recorder nor the paths change a result) and its saved-run document (see
    :func:`ugvnet.netsim.runlog.saved_run`)."""
    from ugvnet.experiments.netsim_run import build_run_mobility, simulation_config
    from ugvnet.netsim.runlog import RunRecorder, saved_run
    from ugvnet.netsim.simulation import simulate

    config = simulation_config(spec)
    config = config.model_copy(
        update={"outputs": config.outputs.model_copy(update={"record_paths": True})}
    )
    recorder = RunRecorder()
    result = simulate(config, mobility=build_run_mobility(spec, config), recorder=recorder)
    metrics = dict(result.metrics)
    # the recorder's samples are kernel events of this run only: the events of the run
    # without it are the others (the recorder changes no other event, simulate's contract)
    metrics["events"] -= recorder.samples
    return metrics, saved_run(result, recorder)
