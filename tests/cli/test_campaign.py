import csv
import subprocess
import sys
import tomllib

import pytest

from ugvnet.experiments.config import load_campaign

TINY = """
name = "tiny"
seed = 5
duration_s = 20.0
simulator = "ugvnet.experiments.synthetic:run"
[sweep]
nodes = [10, 20]
"protocol.name" = ["aodv", "locpred", "locpred-let"]
distributions = 2
pairs = 2
"""


def ugvnet(*args: str, cwd=None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ugvnet.cli.app", *args], capture_output=True, text=True, cwd=cwd
    )


def test_config_show_prints_the_preset_as_valid_toml(tmp_path) -> None:
    proc = ugvnet("config", "show", "paper")
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "paper.toml"
    path.write_text(proc.stdout)
    assert tomllib.loads(proc.stdout)["sweep"]["nodes"] == [50, 75, 100, 125]
    assert load_campaign(path) == load_campaign("paper")


@pytest.mark.parametrize(
    ("edit", "names"),
    [
        ("\n[traffic]\nburst = 3\n", "traffic.burst"),
        ('duration_s = "long"\n', "duration_s"),
        ("[sweep]\nnodes = [0]\n", "sweep.nodes"),
        ("[sweep]\nn_nodes = [0]\n", "sweep.n_nodes"),  # an old key: named as written
        ('[sweep]\n"channel.range_m" = [250, -1]\n', "sweep.channel.range_m"),
        ("duration_s = -5.0\n", "duration_s"),
        ('protocols = ["aodv", "olsr"]\n', "protocols"),
    ],
)
def test_invalid_campaign_is_one_line_error_with_status_2(tmp_path, edit, names) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text("simulator = 'ugvnet.experiments.synthetic:run'\n" + edit)
    proc = ugvnet("campaign", "run", str(cfg), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert names in lines[0] and "allowed" in lines[0]


def test_unimportable_simulator_is_a_one_line_error(tmp_path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(TINY.replace("ugvnet.experiments.synthetic:run", "no_such_module:run"))
    proc = ugvnet("campaign", "run", str(cfg), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "simulator" in proc.stderr and "no_such_module" in proc.stderr


def test_campaign_run_then_export_csv(tmp_path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    proc = ugvnet("campaign", "run", str(cfg), "--out", str(out), "--jobs", "1", "--no-report")
    assert proc.returncode == 0, proc.stderr
    assert "24 runs (0 already stored, 24 executed, 0 failed)" in " ".join(proc.stderr.split())
    exp = ugvnet("results", "export", str(out), "--format", "csv")
    assert exp.returncode == 0, exp.stderr
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert len(rows) == 2 * 2 * 2 * 3
    assert {r["protocol"] for r in rows} == {"aodv", "locpred", "locpred-let"}
    assert all(0.0 <= float(r["pdr"]) <= 1.0 for r in rows)
    bad = ugvnet("results", "export", str(out), "--format", "xlsx")
    assert bad.returncode == 2 and "csv or parquet" in bad.stderr


def test_an_old_style_file_runs_with_one_deprecation_line_per_old_key(tmp_path) -> None:
    old = tmp_path / "old.toml"
    old.write_text(
        TINY.replace("nodes = [10, 20]", "n_nodes = [10, 20]") + "[traffic]\npacket_bytes = 512\n"
    )
    proc = ugvnet("campaign", "run", str(old), "--out", str(tmp_path / "o"), "--no-report")
    assert proc.returncode == 0, proc.stderr
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("ugvnet: warning:")]
    assert warnings == [
        "ugvnet: warning: campaign key traffic.packet_bytes is deprecated; it is now "
        "traffic.size_bytes",
        "ugvnet: warning: campaign key sweep.n_nodes is deprecated; it is now sweep.nodes",
        "ugvnet: warning: an old-style campaign file keeps the old campaign defaults: "
        "mobility.params = {'speed_mps': 45.0, 'pause_s': 0.0}, channel.model = 'rician' "
        "(write them into the file to read it with the new schema)",
    ]
