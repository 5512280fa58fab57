"""`ugvnet reproduce`: the whole paper in one command -> DIR/index.html.

Runs the §5.1 tracking study (Figs 4-6) and the §5.2 network campaign (Figs 7-14), then
writes one self-contained HTML report: every claim of the paper, our measured value with its
confidence interval, and a verdict computed from the measured numbers. The campaign is
resumable: running the same command again reuses every finished run.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import typer

from ugvnet.errors import InputError

#: Tracking realizations: ``--quick`` keeps the study small, ``--full`` uses the paper's 100.
TRACKING_RUNS = 100  # the paper averages over 100 realizations (about 10 s)


def reproduce(
    out: Path,
    full: bool = False,
    jobs: int | None = None,
    dask: str | None = None,
    campaign_file: Path | None = None,
    tracking_runs: int | None = None,
    resume_hint: str = "the same command",
    force: bool = False,
) -> Path:
    """Run tracking + campaign and write ``out/index.html``; returns its path.

    Exits with status 1 after writing the report when campaign runs failed."""
    from ugvnet import budget
    from ugvnet.cli.campaign import run_with_progress
    from ugvnet.cli.options import check_output_dir
    from ugvnet.experiments.config import load_campaign
    from ugvnet.progress import Heartbeat
    from ugvnet.report import html as H
    from ugvnet.report.campaign_report import campaign_sections, claims_table, versions_section
    from ugvnet.report.tracking_report import run_tracking_section

    if tracking_runs is not None and not 1 <= tracking_runs <= 1_000_000:
        raise InputError("--tracking-runs", tracking_runs, "a whole number from 1 to 1000000")
    campaign = load_campaign(campaign_file or ("paper" if full else "quick"))
    check_output_dir(out, "--out")
    budget.check(budget.campaign_estimate(campaign), "reproduce", force)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    typer.echo("tracking study (§5.1, Figs 4-6) ...", err=True)
    runs = tracking_runs or TRACKING_RUNS
    with Heartbeat("reproduce", lambda: f"tracking study (§5.1), {runs} realizations"):
        tracking = run_tracking_section(out / "tracking", runs=runs)

    typer.echo(f"network campaign '{campaign.name}' (§5.2, Figs 7-14) ...", err=True)
    campaign_dir = out / "campaign"
    outcome = run_with_progress(campaign, campaign_dir, jobs, dask, resume_hint)
    with Heartbeat("reproduce", lambda: "figures and report of the campaign"):
        net_sections, net_claims, facts = campaign_sections(campaign, campaign_dir, outcome.runs)
    total_s = time.perf_counter() - started

    all_claims = tracking.claims + net_claims
    counts = {
        v: sum(c.verdict == v for c in all_claims)
        for v in ("reproduced", "not reproduced", "not comparable")
    }
    intro = (
        "<p>Thulasiraman, Clark &amp; Beach (2016), <i>Applying location estimation for "
        "reliable routing in tactical unmanned ground vehicle networks</i>, re-run by ugvnet. "
        f"Campaign preset: <b>{H.esc(campaign.name)}</b> ({H.esc(campaign.mode)} mode, "
        f"{facts['runs']} runs); tracking study: {runs} realizations. Every verdict below is "
        "computed from the numbers measured in this run (rules: docs/experiments.md).</p>"
        f"<p>Claims: {counts['reproduced']} reproduced, {counts['not reproduced']} not "
        f"reproduced, {counts['not comparable']} not comparable.</p>" + claims_table(all_claims)
    )
    times = {
        "tracking study": f"{tracking.elapsed_s:.1f} s",
        "campaign (this invocation)": f"{outcome.wall_s:.1f} s on {outcome.backend}, "
        f"{outcome.executed} runs executed, {outcome.skipped} reused",
        "sum of stored run times": f"{facts['sum_run_time_s']:.1f} s",
        "total (this invocation)": f"{total_s:.1f} s",
        "tracking configuration": H.esc(str(tracking.config)),
    }
    sections = [*tracking.sections, *net_sections, versions_section(times)]
    index = out / "index.html"
    index.write_text(H.render("ugvnet: reproduction report", intro, sections), encoding="utf-8")
    if outcome.failed:
        from ugvnet.cli.campaign import exit_on_failures

        typer.echo(f"report: {index}")
        exit_on_failures(outcome)
    return index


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
            None, "--tracking-runs", help="Realizations of the tracking study."
        ),
        force: bool = typer.Option(
            False, "--force", help="Run even beyond the work budget (docs/budget.md)."
        ),
    ) -> None:
        """Reproduce the paper (Figs 4-14) and write DIR/index.html."""
        from ugvnet.cli.campaign import check_jobs

        check_jobs(jobs)
        hint = " ".join(["ugvnet", *sys.argv[1:]])
        index = reproduce(out, full, jobs, dask, campaign, tracking_runs, hint, force)
        typer.echo(f"report: {index}")
