"""`ugvnet view`: the animated page and static snapshots of a saved run (thin)."""

from __future__ import annotations

from pathlib import Path

import typer

from ugvnet.errors import InputError


def write_view_outputs(
    runs: list[dict],
    html: Path | None,
    snapshot: str | None,
    out: Path | None,
) -> list[Path]:
    """Write the page and/or the snapshots of ``runs``; the paths written."""
    from ugvnet.view.runfile import check_times
    from ugvnet.view.snapshot import write_snapshots

    written: list[Path] = []
    times = check_snapshot_options(snapshot, out)
    if times:
        check_times(runs, times, "snapshot")
    if html is not None:
        from ugvnet.view.page import write_page

        written.append(write_page(html, runs))
    if times:
        assert out is not None  # check_snapshot_options: --snapshot comes with --out
        written += write_snapshots(runs, times, out)
    return written


def check_snapshot_options(snapshot: str | None, out: Path | None) -> list[float]:
    """The snapshot times; :class:`InputError` when only one of --snapshot/--out is given."""
    from ugvnet.view.snapshot import parse_times

    if snapshot is None and out is None:
        return []
    if snapshot is None or out is None:
        raise InputError("snapshot", snapshot, "--snapshot T1,T2,... together with --out DIR")
    return parse_times(snapshot)


def register(app: typer.Typer) -> None:
    """Add ``view`` to the application."""

    @app.command("view")
    def view_command(
        run: Path = typer.Argument(..., help="A run saved with 'ugvnet simulate --save-run'."),
        html: Path = typer.Option(None, "--html", help="Write the animated page here."),
        snapshot: str = typer.Option(
            None, "--snapshot", help="Times (s), comma-separated, for PNG/SVG snapshots."
        ),
        out: Path = typer.Option(None, "--out", help="Directory for the snapshots."),
    ) -> None:
        """Write the animated HTML view and/or topology snapshots of a saved run."""
        from ugvnet.view.runfile import load_run

        if html is None and snapshot is None and out is None:
            raise InputError("view", str(run), "--html FILE and/or --snapshot T1,... --out DIR")
        runs = load_run(run)
        for path in write_view_outputs(runs, html, snapshot, out):
            typer.echo(str(path))
