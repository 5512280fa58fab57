"""`ugvnet reproduce` end to end on a tiny campaign with the real simulators."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "report"))
from report_browser import chromium_image_check  # noqa: E402

from ugvnet.routing import registry  # noqa: E402

TINY = """
name = "tiny-reproduce"
seed = 3
duration_s = 4.0
[area]
width_m = 1000.0
height_m = 800.0
[channel]
model = "rician"
[mobility]
params = {{ speed_mps = 45.0, pause_s = 0.0 }}
[sweep]
nodes = [50]
"protocol.name" = {protocols}
distributions = 1
pairs = 2
"""


def test_reproduce_writes_a_report_with_every_figure_and_table(tmp_path) -> None:
    protocols = [p for p in ("aodv", "locpred", "locpred-let") if p in registry.available()]
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY.format(protocols=protocols))
    out = tmp_path / "report"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "ugvnet.cli.app",
            "reproduce",
            "--campaign",
            str(cfg),
            "--tracking-runs",
            "2",
            "--out",
            str(out),
            "--jobs",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    page = (out / "index.html").read_text()
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", page)
    for fig in (
        "Fig. 7:",
        "Fig. 11:",
        "Average PDR against N",
        "Average end-to-end delay excluding route discovery against N",
        "divided by its reachability bound",
    ):
        assert any(fig in c for c in captions), fig
    if len(protocols) > 1:
        assert any("Relative difference mean(LocPred)" in c for c in captions)
    try:
        import ugvnet.report.tracking_figures  # noqa: F401
    except ModuleNotFoundError:
        pass
    else:
        tracking = page.split('id="tracking-figures"', 1)[1].split("</section>", 1)[0]
        assert tracking.count("<img") >= 3  # Figs 4, 5, 6 at least
    for section in (
        "Claims",
        "Tracking study (§5.1)",
        "Tracking accuracy against the PCRLB",
        "Network campaign (§5.2)",
        "Campaign configuration",
        "Runs, seeds and run times",
        "Versions and run times",
        "Tracking performance indices",
    ):
        assert section in page, section
    verdicts = re.findall(
        r'<td class="(ok|size|bad|na)">'
        r"(reproduced|same direction, different size|not reproduced|inconclusive)<",
        page,
    )
    assert len(verdicts) >= 9  # the tracking claims at least, each with a verdict
    assert page.count("<h2>Claims</h2>") == 1  # each claim once, in one table
    assert "&amp;#" not in page and "&amp;amp;" not in page  # escaped exactly once
    # The whiteness rows show the compared statistic and the limit it is compared with.
    assert "% of lags outside ±" in page and "&lt; 5 % of lags" in page
    assert "[area]" in page and "preset paper (TOML)" in page  # configurations as TOML
    # One campaign cell, animated: the paired snapshot links to its view page at that time.
    assert "One run, animated" in page
    link = re.search(r'<a href="(view/[^"#]+\.html)#t=([0-9.]+)">Watch the run</a>', page)
    assert link is not None and (out / link.group(1)).is_file()
    assert page.count('src="data:image/png;base64,') == len(captions)
    n_images = len(captions)
    assert chromium_image_check(out / "index.html") == f"images {n_images}/{n_images}"


def test_reproduce_rejects_bad_options(tmp_path) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "ugvnet.cli.app",
            "reproduce",
            "--jobs",
            "0",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "jobs" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("flag", ["--quick", "--full"])
def test_help_lists_quick_and_full(flag) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ugvnet.cli.app", "reproduce", "--help"],
        capture_output=True,
        text=True,
    )
    assert flag in proc.stdout


def test_background_work_returns_its_value_or_raises_its_error_when_awaited() -> None:
    import threading

    from ugvnet.cli.reproduce import Background
    from ugvnet.errors import InputError

    release = threading.Event()

    def work() -> str:
        release.wait(30)
        return threading.current_thread().name

    background = Background("ugvnet-test-work", work)
    release.set()  # the caller went on while the work waited
    assert background.result() == "ugvnet-test-work"

    def failing() -> None:
        raise InputError("--tracking-runs", 0, "a whole number from 1 to 1000000")

    with pytest.raises(InputError, match="tracking-runs"):
        Background("ugvnet-test-failing", failing).result()


SLOW_SYNTHETIC = """
name = "slow-synthetic"
seed = 3
duration_s = 20.0
simulator = "ugvnet.experiments.synthetic:run"
[sweep]
nodes = [10]
"protocol.name" = ["aodv"]
distributions = 1
pairs = 40
"""


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failed_tracking_study_stops_the_campaign_at_once_and_keeps_its_runs(
    tmp_path, monkeypatch, capsys, jobs
) -> None:
    import time

    from ugvnet.cli import reproduce as rep
    from ugvnet.experiments.store import ResultStore
    from ugvnet.experiments.synthetic import DELAY_ENV

    # 40 runs of 0.25 s: 10 s of campaign on one worker, 5 s on two
    monkeypatch.setenv(DELAY_ENV, "0.25")
    store_dir = tmp_path / "report" / "campaign"

    def failing_study(*args: object) -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # fail once the campaign has stored a run
            if (store_dir / "results.sqlite").exists():
                with ResultStore.open_existing(store_dir) as store:
                    if store.finished_ids():
                        break
            time.sleep(0.05)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(rep, "_stored_tracking", failing_study)
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SLOW_SYNTHETIC)
    with pytest.raises(OSError, match="No space left"):
        rep.reproduce(tmp_path / "report", jobs=jobs, campaign_file=cfg, tracking_runs=2)
    with ResultStore.open_existing(store_dir) as store:
        stored = len(store.finished_ids())
    # stopped at once: the study fails after the first stored run, and the 39 others
    # sleep at least 39 x 0.25 s / jobs whatever the load; without the stop all 40 are stored
    # (the failure surfaced after the campaign). (No wall-clock bound: worker start-up alone
    # took 5 s at load 12.)
    assert 1 <= stored < 30, stored
    err = capsys.readouterr().err
    assert "tracking study failed (OSError: [Errno 28] No space left on device)" in err
    assert f"{stored} of 40 runs are stored" in err  # the campaign's resume message


SMALL_PAIRED = """
name = "small-paired"
seed = 4
duration_s = 5.0
[area]
width_m = 800.0
height_m = 600.0
[channel]
model = "rician"
range_m = 400.0
[sweep]
nodes = [8]
"protocol.name" = ["aodv", "locpred"]
distributions = 1
pairs = 1
"""


def test_reproduce_takes_the_view_from_the_campaign_runs_instead_of_rerunning_them(
    tmp_path, monkeypatch
) -> None:
    from ugvnet.cli import reproduce as rep
    from ugvnet.experiments import run_view
    from ugvnet.view.runfile import load_run

    def rerun(spec):
        raise AssertionError(f"the view re-ran {spec.run_id}")

    monkeypatch.setattr(run_view, "record_run", rerun)
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL_PAIRED)
    rep.reproduce(tmp_path / "report", jobs=1, campaign_file=cfg, tracking_runs=2)
    docs = load_run(tmp_path / "report" / "campaign" / "view-n8.run.gz")
    assert [d["meta"]["protocol"] for d in docs] == ["aodv", "locpred"]
    assert "One run, animated" in (tmp_path / "report" / "index.html").read_text()
