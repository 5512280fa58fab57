"""`ugvnet simulate --html/--save-run/--snapshot` and `ugvnet view`: outputs and bad input."""

import gzip
import json
import xml.etree.ElementTree as ET

import pytest

from ugvnet.cli.app import main
from ugvnet.view.runfile import FORMAT, VERSION, load_run

CHAIN_ARGS = ["-n", "4", "-d", "6", "-m", "static", "--flow", "0:3", "--seed", "2"]


def run(capsys, *args: str) -> tuple[int, str, str]:
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """One paired run saved with --save-run (and its page, from the same command)."""
    d = tmp_path_factory.mktemp("view")
    main(
        ["simulate", *CHAIN_ARGS, "-p", "aodv,locpred", "--save-run", str(d / "run.gz")]
        + ["--html", str(d / "paired.html"), "--json"]
    )
    return d


def test_save_run_holds_both_protocols_with_one_motion(saved) -> None:
    runs = load_run(saved / "run.gz")
    assert [r["meta"]["protocol"] for r in runs] == ["aodv", "locpred"]
    assert runs[0]["positions"] == runs[1]["positions"]
    raw = json.loads(gzip.decompress((saved / "run.gz").read_bytes()))
    assert (raw["format"], raw["version"]) == (FORMAT, VERSION)


def test_view_rewrites_the_page_and_snapshots(saved, capsys) -> None:
    code, out, err = run(
        capsys, "view", str(saved / "run.gz"), "--html", str(saved / "again.html"),
        "--snapshot", "1,5", "--out", str(saved / "snaps"),
    )  # fmt: skip
    assert code == 0, err
    assert (saved / "again.html").read_text() == (saved / "paired.html").read_text()
    png = (saved / "snaps" / "snapshot_t1.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert png != (saved / "snaps" / "snapshot_t5.png").read_bytes()
    svg = ET.parse(saved / "snaps" / "snapshot_t5.svg").getroot()
    assert svg.tag.endswith("svg")
    assert len(out.splitlines()) == 5  # the page and 2 x (PNG, SVG)


@pytest.mark.parametrize(
    "args, field",
    [
        (["view", "{d}/missing.gz", "--html", "{d}/x.html"], "run"),
        (["view", "{d}/not_gzip.gz", "--html", "{d}/x.html"], "run"),
        (["view", "{d}/other.gz", "--html", "{d}/x.html"], "run"),
        (["view", "{d}/future.gz", "--html", "{d}/x.html"], "run.version"),
        (["view", "{d}/run.gz", "--snapshot", "7", "--out", "{d}/s"], "snapshot"),
        (["view", "{d}/run.gz", "--snapshot", "a,b", "--out", "{d}/s"], "snapshot"),
        (["view", "{d}/run.gz", "--snapshot", "1"], "snapshot"),
        (["simulate", *CHAIN_ARGS, "--snapshot", "-1", "--out", "{d}/s"], "snapshot"),
    ],
)
def test_bad_input_is_one_line_and_status_2(saved, capsys, args, field) -> None:
    (saved / "not_gzip.gz").write_text("hello")
    (saved / "other.gz").write_bytes(gzip.compress(b'{"format": "something-else"}'))
    (saved / "future.gz").write_bytes(
        gzip.compress(json.dumps({"format": FORMAT, "version": 99, "runs": []}).encode())
    )
    code, out, err = run(capsys, *(a.format(d=saved) for a in args))
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("ugvnet: error:") and field in err
    assert "Traceback" not in err


def test_the_pcap_is_the_same_with_the_view_on(tmp_path, capsys) -> None:
    assert run(capsys, "simulate", *CHAIN_ARGS, "--pcap", str(tmp_path / "a.pcap"))[0] == 0
    code, _, err = run(
        capsys, "simulate", *CHAIN_ARGS, "--pcap", str(tmp_path / "b.pcap"),
        "--html", str(tmp_path / "b.html"),
    )  # fmt: skip
    assert code == 0, err
    assert (tmp_path / "a.pcap").read_bytes() == (tmp_path / "b.pcap").read_bytes()
    assert (tmp_path / "b.html").stat().st_size > 0
