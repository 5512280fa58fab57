"""`ugvnet reproduce`: the whole paper in one command -> DIR/index.html.

Runs (or reuses) the §5.1 tracking study (Figs 4-6, :mod:`ugvnet.experiments.tracking_run`)
and the §5.2 network campaign (Figs 7-14), then writes one self-contained HTML report from
the stored results: every claim of the paper once, our measured value with its interval, and
a verdict computed from the measured numbers. Both parts are resumable: the same command
reuses every result that the running code produced; results made by other code are rerun
unless ``--reuse-stale`` keeps them (the report then marks them).
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import typer

from ugvnet.errors import InputError, printable

if TYPE_CHECKING:  # (imported in the tracking thread at run time: SciPy, Matplotlib)
    from ugvnet.estimation.config import TrackingConfig
    from ugvnet.experiments.tracking_run import TrackingRun

T = TypeVar("T")

#: Tracking realizations: the paper averages over 100 (a few seconds).
TRACKING_RUNS = 100
#: The tracking preset of the report: the paper's own §5.1 setting.
TRACKING_PRESET = "paper"


def reproduce(
    out: Path,
    full: bool = False,
    jobs: int | None = None,
    dask: str | None = None,
    campaign_file: Path | None = None,
    tracking_runs: int | None = None,
    resume_hint: str = "the same command",
    reuse_stale: bool = False,
    tracking_preset: str = TRACKING_PRESET,
    force: bool = False,
) -> Path:
    """Run tracking + campaign and write ``out/index.html``; returns its path.

    Exits with status 1 after writing the report when campaign runs failed."""
    from ugvnet import budget
    from ugvnet.cli.campaign import run_with_progress
    from ugvnet.cli.options import check_output_dir
    from ugvnet.estimation.config import load_tracking_config
    from ugvnet.experiments.backends import check_dask_address
    from ugvnet.experiments.config import load_campaign
    from ugvnet.experiments.expand import expand
    from ugvnet.progress import Heartbeat

    if tracking_runs is not None and not 1 <= tracking_runs <= 1_000_000:
        raise InputError("--tracking-runs", tracking_runs, "a whole number from 1 to 1000000")
    tracking_config = load_tracking_config(
        None, preset=tracking_preset, runs=tracking_runs or TRACKING_RUNS
    )
    campaign = load_campaign(campaign_file or ("paper" if full else "quick"))
    check_output_dir(out, "--out")
    if dask:  # before the tracking study starts, not when the campaign makes its backend
        check_dask_address(dask)
    budget.check(budget.campaign_estimate(campaign), "reproduce", force)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    typer.echo(
        f"tracking study (§5.1, Figs 4-6, preset {tracking_preset}), beside the campaign ...",
        err=True,
    )
    tracking_run = Background(
        "ugvnet-tracking-study",
        lambda: _stored_tracking(tracking_config, tracking_preset, out / "tracking", reuse_stale),
    )

    typer.echo(f"network campaign '{campaign.name}' (§5.2, Figs 7-14) ...", err=True)
    campaign_dir = out / "campaign"
    runs = expand(campaign)
    view_specs = _view_cell(campaign, runs)
    try:
        # A failed study stops the campaign at once (as Ctrl-C does: every finished run is
        # stored, the same command resumes), instead of surfacing after all of it.
        with tracking_run.interrupting_on_failure("tracking study"):
            outcome = run_with_progress(
                campaign,
                campaign_dir,
                jobs,
                dask,
                resume_hint,
                reuse_stale=reuse_stale,
                runs=runs,
                # the view's cell records itself in its own campaign runs (same metrics)
                record=[spec.run_id for spec in view_specs],
            )
    except (KeyboardInterrupt, typer.Exit):
        tracking_run.raise_failure()
        raise
    with Heartbeat(
        "reproduce", lambda: f"tracking study (§5.1), {tracking_config.runs} realizations"
    ):
        run = tracking_run.result()
    typer.echo(
        "tracking study: "
        + ("run" if run.executed else "reused (stale, --reuse-stale)" if run.stale else "reused"),
        err=True,
    )
    # Imported only now (the tracking thread has loaded Matplotlib and SciPy meanwhile), so
    # that the campaign's workers start without waiting for them.
    from ugvnet.report import html as H
    from ugvnet.report.campaign_report import campaign_report, claims_table, versions_section
    from ugvnet.report.tracking_report import tracking_report
    from ugvnet.report.verdicts import LEVELS

    tracking = tracking_report(out / "tracking")
    view_sections = []
    # The view's runs the campaign did not run now (stored earlier) are recorded in worker
    # processes while this one draws the figures.
    with _view_recording(view_specs, outcome.views, campaign_dir, jobs) as recording:
        with Heartbeat("reproduce", lambda: "figures and report of the campaign"):
            network = campaign_report(campaign, campaign_dir, outcome.runs, reuse_stale=reuse_stale)
        if recording is not None:
            typer.echo("animated view of one campaign cell ...", err=True)
            with Heartbeat("reproduce", lambda: "animated view of one campaign cell"):
                view_sections.append(_campaign_view_section(recording, campaign_dir, out))
    total_s = time.perf_counter() - started

    all_claims = tracking.claims + network.claims
    counts = ", ".join(f"{sum(c.verdict == level for c in all_claims)} {level}" for level in LEVELS)
    intro = [
        H.Paragraph(
            "Thulasiraman, Clark & Beach (2016), Applying location estimation for reliable "
            "routing in tactical unmanned ground vehicle networks, re-run by ugvnet. "
            f"Tracking study: preset {tracking_preset}, {tracking_config.runs} realizations. "
            f"Network campaign: {campaign.name} ({campaign.mode} mode, {network.runs} runs). "
            "Every verdict is computed from the numbers stored by this code; the rules are in "
            "docs/experiments.md (reproduced: the estimate lies in the claimed band; same "
            "direction, different size: the interval excludes zero on the claimed side but the "
            "estimate lies outside the band; not reproduced: the interval excludes the claimed "
            "direction, or a criterion fails; inconclusive: the interval contains zero, or "
            "there is no number)."
        ),
        H.Paragraph(f"Claims: {counts}."),
    ]
    if tracking.stale or network.stale:
        intro.append(
            H.Paragraph(
                "Some results were made by other code and kept with --reuse-stale; they are "
                "marked stale below.",
                note=True,
            )
        )
    times = {
        "tracking study": f"{run.record.elapsed_s:.1f} s"
        + ("" if run.executed else " (stored, reused)"),
        "campaign (this invocation)": f"{outcome.wall_s:.1f} s on {outcome.backend}, "
        f"{outcome.executed} runs executed, {outcome.skipped} reused",
        "sum of stored run times": f"{network.sum_run_time_s:.1f} s",
        "total (this invocation)": f"{total_s:.1f} s",
    }
    produced = {
        "tracking study": {tracking.record.code.label(): 1},
        f"campaign {campaign.name}": network.produced_by,
    }
    sections = [
        H.Section("Claims", [claims_table(all_claims)], "claims"),
        *tracking.sections,
        *network.sections,
        *view_sections,
        versions_section(produced, times),
    ]
    index = out / "index.html"
    index.write_text(H.render("ugvnet: reproduction report", intro, sections), encoding="utf-8")
    if outcome.failed:
        from ugvnet.cli.campaign import exit_on_failures

        typer.echo(f"report: {index}")
        exit_on_failures(outcome)
    return index


def _stored_tracking(
    config: TrackingConfig, preset: str, folder: Path, reuse_stale: bool
) -> TrackingRun:
    """:func:`~ugvnet.experiments.tracking_run.run_stored_tracking` with the report's
    figures; its imports (SciPy's statistics, Matplotlib: seconds) happen here, in the
    tracking thread, not before the campaign starts."""
    from ugvnet.experiments.tracking_run import run_stored_tracking
    from ugvnet.report.tracking_figures import write_tracking_outputs

    return run_stored_tracking(config, preset, folder, write_tracking_outputs, reuse_stale)


#: The signal a failed background work sends the main thread to interrupt it (its handler,
#: installed only meanwhile, raises KeyboardInterrupt there). Not SIGINT: a shell starts a
#: background job with SIGINT ignored, and Python then keeps it ignored.
INTERRUPT_SIGNAL = signal.SIGUSR1


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


class Background(Generic[T]):
    """``work()`` running in a daemon thread; :meth:`result` waits for it and returns its
    value (or raises its exception).

    ``reproduce`` runs the tracking study this way while the campaign's workers start and
    run: the parent process is otherwise idle then, and the study (a few seconds of NumPy
    and Agg figures, :mod:`ugvnet.report.tracking_figures` uses no pyplot state) no longer
    leaves a core idle before the campaign. A daemon thread, so Ctrl-C during the campaign
    does not wait for it; an interrupted study leaves no ``record.json`` and is rerun
    (:func:`~ugvnet.experiments.tracking_run.run_stored_tracking`)."""

    def __init__(self, name: str, work: Callable[[], T]) -> None:
        self._box: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._interrupt: str | None = None  # what to name when interrupting the main thread
        self._thread = threading.Thread(target=self._target, args=(work,), name=name, daemon=True)
        self._thread.start()

    def _target(self, work: Callable[[], T]) -> None:
        try:
            self._box["value"] = work()
        except BaseException as exc:  # noqa: BLE001 - re-raised in the waiting thread
            self._box["error"] = exc
            with self._lock:
                if self._interrupt is not None:
                    sys.stderr.write(
                        f"ugvnet: {self._interrupt} failed ({type(exc).__name__}: "
                        f"{printable(str(exc))}); stopping the campaign, its finished runs "
                        "stay stored\n"
                    )
                    signal.pthread_kill(threading.main_thread().ident or 0, INTERRUPT_SIGNAL)

    @contextmanager
    def interrupting_on_failure(self, what: str) -> Iterator[None]:
        """While inside (in the main thread), a failure of the work is announced on stderr
        at once, naming ``what``, and raises KeyboardInterrupt in the main thread, so a
        campaign running there stops cleanly; the caller then calls
        :meth:`raise_failure`. A work that failed already fails the entry. Elsewhere than
        in the main thread (no signal handler can be set there) the failure waits for
        :meth:`result`."""
        self.raise_failure()
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = signal.signal(INTERRUPT_SIGNAL, _raise_interrupt)
        try:
            with self._lock:
                self._interrupt = what
            self.raise_failure()  # failed between the check above and arming
            yield
        finally:
            with self._lock:
                self._interrupt = None
            # (a signal sent just before disarming is handled here, before the handler goes)
            signal.signal(INTERRUPT_SIGNAL, previous)

    def raise_failure(self) -> None:
        """Raise the work's exception if it has failed; otherwise return at once."""
        if "error" in self._box:
            raise self._box["error"]

    def result(self) -> T:
        """Wait for the work; its value, or its exception raised here."""
        self._thread.join()
        self.raise_failure()
        return self._box["value"]


def _view_cell(campaign, runs) -> list:
    """The runs of the cell the report animates: in a paired campaign run by the default
    simulator, the largest network, first distribution and pair, every protocol on the
    same motion; none otherwise."""
    from ugvnet.experiments.config import DEFAULT_SIMULATOR
    from ugvnet.experiments.run_view import cell_runs

    if campaign.mode != "paired" or not runs or campaign.simulator != DEFAULT_SIMULATOR:
        return []
    return cell_runs(runs, max(campaign.sizes), 0, 0)


def _view_recording(specs, recorded, campaign_dir: Path, jobs: int | None):
    """The recording (:class:`~ugvnet.experiments.run_view.CellRecording`) of the cell
    ``specs``: the documents ``recorded`` by their campaign runs, the others started in up
    to ``jobs`` worker processes (default: all cores). A context manager that gives None
    when there is nothing to show."""
    import os
    from contextlib import nullcontext

    from ugvnet.experiments.run_view import CellRecording
    from ugvnet.experiments.store import ResultStore

    if not specs:
        return nullcontext(None)
    with ResultStore.open_existing(campaign_dir) as store:
        stored = {r.run_id: r.duration_s for r in store.records(s.run_id for s in specs)}
    expected = [stored.get(s.run_id, 0.0) for s in specs]
    return CellRecording(specs, jobs or os.cpu_count() or 1, expected, recorded)


def _campaign_view_section(recording, campaign_dir: Path, out: Path):
    """Save the cell ``recording`` beside the campaign and return the report section that
    shows its snapshot and links to its animated view."""
    from ugvnet.experiments.run_view import save_recording
    from ugvnet.report import html as H
    from ugvnet.view.embed import report_view

    n_nodes = recording.specs[0].n_nodes
    saved = save_recording(recording, campaign_dir / f"view-n{n_nodes}.run.gz")
    view = report_view(saved, out)
    figure = H.Figure(view.png, view.caption, link=view.link, link_text="Watch the run")
    return H.Section("One run, animated", [figure], "view")


def register(app: typer.Typer) -> None:
    """Add `ugvnet reproduce`."""

    @app.command("reproduce")
    def reproduce_command(
        full: bool = typer.Option(
            False,
            "--full/--quick",
            help="--quick (default): small campaign, minutes on 2 "
            "cores; --full: the paper's campaign (N = 50..125, 5 distributions x 10 pairs).",
        ),
        out: Path = typer.Option(Path("ugvnet-report"), "--out", help="Report folder."),
        jobs: int | None = typer.Option(None, "--jobs", help="Worker processes (default: all)."),
        dask: str | None = typer.Option(None, "--dask", help="tcp://host:port or local:N."),
        campaign: Path | None = typer.Option(
            None, "--campaign", help="Use this campaign TOML (or preset) instead."
        ),
        tracking_runs: int | None = typer.Option(
            None, "--tracking-runs", help="Realizations of the tracking study [100]."
        ),
        tracking_preset: str = typer.Option(
            TRACKING_PRESET,
            "--tracking-preset",
            help="Tracking study: paper (one noise-free §5.1 track) or random-truth.",
        ),
        reuse_stale: bool = typer.Option(
            False,
            "--reuse-stale",
            help="Keep stored results made by other code instead of rerunning them; the "
            "report marks them stale.",
        ),
        force: bool = typer.Option(
            False, "--force", help="Run even beyond the work budget (docs/budget.md)."
        ),
    ) -> None:
        """Reproduce the paper (Figs 4-14) and write DIR/index.html."""
        from ugvnet.cli.campaign import check_jobs

        check_jobs(jobs)
        hint = " ".join(["ugvnet", *sys.argv[1:]])
        index = reproduce(
            out,
            full,
            jobs,
            dask,
            campaign,
            tracking_runs,
            hint,
            reuse_stale,
            tracking_preset,
            force,
        )
        typer.echo(f"report: {index}")
