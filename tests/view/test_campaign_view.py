"""A campaign cell re-run for the view gives the stored metrics and a report section."""

from ugvnet.experiments import netsim_run
from ugvnet.experiments.backends import reproducible_metrics
from ugvnet.experiments.config import build_campaign
from ugvnet.experiments.expand import expand
from ugvnet.experiments.run_view import cell_runs, save_cell_view
from ugvnet.view.embed import report_view
from ugvnet.view.runfile import load_run


def _cell():
    campaign = build_campaign(
        {
            "seed": 4,
            "duration_s": 5.0,
            "area": {"width_m": 800.0, "height_m": 600.0},
            "channel": {"model": "rician", "range_m": 400.0},
            "sweep": {
                "nodes": [8],
                "protocol.name": ["aodv", "locpred"],
                "distributions": 1,
                "pairs": 1,
            },
        }
    )
    return cell_runs(expand(campaign), 8, 0, 0)


def test_recorded_cell_matches_the_campaign_run_and_embeds(tmp_path) -> None:
    specs = _cell()
    saved = save_cell_view(specs, tmp_path / "cell.run.gz")
    docs = load_run(saved)
    for spec, doc in zip(specs, docs, strict=True):
        stored = reproducible_metrics(netsim_run.run(spec))
        assert doc["meta"]["protocol"] == spec.protocol
        assert doc["meta"]["metrics"]["pdr"] == stored["pdr"]
        assert doc["meta"]["metrics"]["control_packets"] == stored["control_packets"]
    view = report_view(saved, tmp_path / "report", t_s=2.5)
    assert view.link == "view/cell.html#t=2.5"
    assert (tmp_path / "report" / "view" / "cell.html").exists()
    assert view.png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "aodv, locpred" in view.caption


def test_recording_in_two_workers_writes_the_same_file_as_one_process(tmp_path) -> None:
    specs = _cell()
    serial = save_cell_view(specs, tmp_path / "serial.run.gz")
    parallel = save_cell_view(specs, tmp_path / "parallel.run.gz", workers=2)
    assert parallel.read_bytes() == serial.read_bytes()


def test_leaving_a_recording_early_stops_its_workers() -> None:
    from ugvnet.experiments.run_view import CellRecording

    with CellRecording(_cell(), workers=2, expected_s=[1.0, 2.0]) as recording:
        pool = recording._pool
        workers = list(pool._processes.values())
        assert len(workers) == 2
    for process in workers:
        process.join(timeout=10)
        assert not process.is_alive()


def _campaign():
    return build_campaign(
        {
            "seed": 4,
            "duration_s": 5.0,
            "area": {"width_m": 800.0, "height_m": 600.0},
            "channel": {"model": "rician", "range_m": 400.0},
            "sweep": {
                "nodes": [6, 8],
                "protocol.name": ["aodv", "locpred"],
                "distributions": 1,
                "pairs": 1,
            },
        }
    )


def test_a_campaign_records_the_views_it_is_asked_for_with_unchanged_results(tmp_path) -> None:
    import json

    from ugvnet.experiments.backends import ProcessPoolBackend, SerialBackend
    from ugvnet.experiments.run_view import record_run
    from ugvnet.experiments.runner import run_campaign
    from ugvnet.experiments.store import ResultStore

    campaign = _campaign()
    specs = cell_runs(expand(campaign), 8, 0, 0)
    wanted = [s.run_id for s in specs]
    plain = run_campaign(campaign, tmp_path / "plain", SerialBackend())
    recorded = run_campaign(campaign, tmp_path / "rec", ProcessPoolBackend(2), record=wanted)
    assert plain.views == {} and sorted(recorded.views) == sorted(wanted)
    for spec in specs:  # the document a separate re-run for the view records
        assert json.dumps(recorded.views[spec.run_id]) == json.dumps(record_run(spec))

    def stored(folder):
        with ResultStore.open_existing(folder) as store:
            return [(r.run_id, r.status, r.metrics) for r in store.records()]

    assert stored(tmp_path / "rec") == stored(tmp_path / "plain")
    again = run_campaign(campaign, tmp_path / "rec", SerialBackend(), record=wanted)
    assert again.executed == 0 and again.views == {}  # stored runs are not rerun for a view


def test_reproduce_reruns_only_the_view_runs_its_campaign_did_not_run(tmp_path, monkeypatch):
    from ugvnet.experiments import run_view

    calls = []
    real = run_view.record_run
    monkeypatch.setattr(run_view, "record_run", lambda spec: calls.append(spec) or real(spec))
    specs = _cell()
    docs = [real(spec) for spec in specs]
    with run_view.CellRecording(specs, 1, recorded={specs[0].run_id: docs[0]}) as recording:
        got = recording.documents()
    assert [s.run_id for s in calls] == [specs[1].run_id]
    assert got == docs
