"""`ugvnet campaign run`, `ugvnet config show`, `ugvnet results export`."""

from __future__ import annotations

import sys
from collections.abc import Collection
from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from ugvnet.errors import InputError

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import TaskID

    from ugvnet.experiments.backends import Backend, RunOutcome
    from ugvnet.experiments.config import CampaignConfig
    from ugvnet.experiments.expand import RunSpec
    from ugvnet.experiments.runner import CampaignOutcome


def _progress_runner(
    campaign: CampaignConfig,
    out: Path,
    backend: Backend,
    quiet: bool = False,
    reuse_stale: bool = False,
    runs: list[RunSpec] | None = None,
    record: Collection[str] = (),
) -> tuple[CampaignOutcome, Console]:
    """Run a campaign with a rich progress bar (done/total, failures, ETA) on stderr;
    ``runs`` and ``record`` go to :func:`~ugvnet.experiments.runner.run_campaign`."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from ugvnet.experiments.runner import run_campaign
    from ugvnet.progress import Heartbeat

    console = Console(stderr=True)
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("failed: {task.fields[failed]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        disable=quiet,
        transient=False,
    )
    task: TaskID | None = None
    failed = 0

    def on_start(total: int, skipped: int) -> None:
        if skipped:
            console.print(f"resuming: {skipped} of {total} runs already stored in {out}")
        nonlocal task
        task = progress.add_task(campaign.name, total=total, completed=skipped, failed=0)

    def on_result(res: RunOutcome) -> None:
        nonlocal failed
        failed += res.status != "ok"
        assert task is not None  # run_campaign calls on_start first
        progress.update(task, advance=1, failed=failed)

    done = [0, 0]  # runs stored, of total (for the plain progress lines)

    def status() -> str:
        return f"{done[0]} of {done[1]} runs done, {failed} failed"

    def count_start(total: int, skipped: int) -> None:
        done[:] = [skipped, total]
        on_start(total, skipped)

    def count_result(res: RunOutcome) -> None:
        done[0] += 1
        on_result(res)

    # rich draws the bar in a terminal; in a log the heartbeat writes timestamped lines
    heartbeat = Heartbeat(f"campaign {campaign.name}", status)
    with progress, heartbeat if not console.is_terminal else nullcontext():
        outcome = run_campaign(
            campaign,
            out,
            backend,
            on_result=count_result,
            on_start=count_start,
            runs=runs,
            reuse_stale=reuse_stale,
            record=record,
        )
    return outcome, console


def run_with_progress(
    campaign: CampaignConfig,
    out: Path,
    jobs: int | None,
    dask: str | None,
    resume_hint: str,
    quiet: bool = False,
    reuse_stale: bool = False,
    runs: list[RunSpec] | None = None,
    record: Collection[str] = (),
) -> CampaignOutcome:
    """Run ``campaign`` into ``out`` with the CLI's backend options and a progress bar;
    print a summary, or on Ctrl-C how to resume (exit status 130). ``runs``: its
    expansion if the caller has it; ``record``: run ids whose views to record as well
    (:func:`~ugvnet.experiments.runner.run_campaign`)."""
    from ugvnet.experiments.backends import make_backend

    backend = make_backend(jobs=jobs, dask=dask)
    try:
        outcome, console = _progress_runner(
            campaign, out, backend, quiet=quiet, reuse_stale=reuse_stale, runs=runs, record=record
        )
    finally:
        backend.close()
    if outcome.interrupted:
        console.print(
            f"interrupted: {outcome.done} of {outcome.total} runs are stored in "
            f"{out / 'results.sqlite'}; resume with: {resume_hint}"
        )
        raise typer.Exit(130)
    if outcome.stale:
        console.print(
            f"{outcome.stale} stored runs were made by other code: "
            + ("kept (--reuse-stale)" if outcome.reuse_stale else "rerun")
        )
    console.print(
        f"{outcome.total} runs ({outcome.skipped} already stored, {outcome.executed} executed, "
        f"{outcome.failed} failed) in {outcome.wall_s:.1f} s on {outcome.backend}; "
        f"results in {out / 'results.sqlite'}"
    )
    return outcome


def check_jobs(jobs: int | None) -> None:
    """Refuse a ``--jobs`` below 1 or far beyond the machine's cores."""
    from ugvnet.experiments.backends import MAX_JOBS_PER_CORE, max_local_workers

    limit = max_local_workers()
    if jobs is not None and not 1 <= jobs <= limit:
        raise InputError(
            "--jobs", jobs, f"a whole number from 1 to {limit} ({MAX_JOBS_PER_CORE} per core)"
        )


def exit_on_failures(outcome: CampaignOutcome) -> None:
    """Exit with status 1, naming the count, when runs of the campaign failed."""
    failed = outcome.failed  # failed runs are retried on resume, so none hides in the store
    if failed:
        sys.stderr.write(
            f"ugvnet: error: {failed} of {outcome.total} runs failed (their tracebacks are "
            f"stored in {outcome.out_dir / 'results.sqlite'}; `ugvnet results export` lists "
            "them)\n"
        )
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add the `campaign`, `config` and `results` command groups."""
    campaign_app = typer.Typer(help="Run experiment campaigns.", no_args_is_help=True)
    config_app = typer.Typer(help="Built-in campaign presets.", no_args_is_help=True)
    results_app = typer.Typer(help="Campaign results.", no_args_is_help=True)

    @campaign_app.command("run")
    def campaign_run(
        config: Path = typer.Argument(..., help="Campaign TOML file, or a preset name."),
        out: Path | None = typer.Option(None, "--out", help="Output folder (default ./NAME)."),
        jobs: int | None = typer.Option(None, "--jobs", help="Worker processes (default: all)."),
        dask: str | None = typer.Option(
            None, "--dask", help="Dask scheduler tcp://host:port, or local:N for a LocalCluster."
        ),
        report: bool = typer.Option(True, "--report/--no-report", help="Write figures + HTML."),
        reuse_stale: bool = typer.Option(
            False,
            "--reuse-stale",
            help="Keep stored runs made by other code (another ugvnet version or source) "
            "instead of rerunning them; the report marks them stale.",
        ),
        force: bool = typer.Option(
            False, "--force", help="Run even beyond the work budget (docs/budget.md)."
        ),
    ) -> None:
        """Run (or resume) a campaign; finished runs are skipped. Exits 1 if any run
        failed (the count is printed), 130 on Ctrl-C."""
        from ugvnet import budget
        from ugvnet.cli.options import check_output_dir
        from ugvnet.experiments.config import load_campaign

        check_jobs(jobs)
        campaign = load_campaign(config)
        out_dir = check_output_dir(out or Path(campaign.name), "--out")
        budget.check(budget.campaign_estimate(campaign), "campaign", force)
        hint = " ".join(["ugvnet", *sys.argv[1:]]) if sys.argv else "the same command"
        outcome = run_with_progress(campaign, out_dir, jobs, dask, hint, reuse_stale=reuse_stale)
        if report:
            from ugvnet.report.campaign_report import write_campaign_report

            index = write_campaign_report(
                campaign, out_dir, runs=outcome.runs, reuse_stale=reuse_stale
            )
            typer.echo(f"report: {index}")
        exit_on_failures(outcome)

    @config_app.command("show")
    def config_show(
        name: str = typer.Argument("paper", help="Preset name (paper, paper-literal, quick)."),
    ) -> None:
        """Print a preset campaign as TOML, to edit and run with `ugvnet campaign run`."""
        from ugvnet.experiments.config import preset_text

        typer.echo(preset_text(name), nl=False)

    @results_app.command("export")
    def results_export(
        folder: Path = typer.Argument(..., help="Campaign output folder."),
        fmt: str = typer.Option("csv", "--format", help="csv or parquet."),
        output: Path | None = typer.Option(None, "--output", "-o", help="File to write."),
        every: bool = typer.Option(
            False, "--all", help="Also export runs made by other code (stale runs)."
        ),
    ) -> None:
        """Export the stored runs made by the running code (metrics flattened to columns) as
        CSV or Parquet; --all adds the runs made by other code."""
        from ugvnet.cli.options import check_output_file, option_names
        from ugvnet.experiments.code_identity import current_code
        from ugvnet.experiments.store import ResultStore, export_csv, export_parquet

        if fmt not in ("csv", "parquet"):
            raise InputError("--format", fmt, "csv or parquet")
        target = check_output_file(output or folder / f"results.{fmt}", "--output")
        with option_names({"out": "FOLDER"}), ResultStore.open_existing(folder) as store:
            records = store.records(current=None if every else current_code())
        (export_csv if fmt == "csv" else export_parquet)(records, target)
        typer.echo(f"{len(records)} runs -> {target}")

    app.add_typer(campaign_app, name="campaign")
    app.add_typer(config_app, name="config")
    app.add_typer(results_app, name="results")
