import json
import subprocess
import sys

import numpy as np
import pytest

from ugvnet.cli.app import main

SMALL = ["--runs", "4", "--duration", "40"]
#: The EKF plus a second estimator: the tables are generic over the registry.
ESTIMATORS = ["ekf", "ukf"]


def _run(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
        raise SystemExit(0)
    out = capsys.readouterr()
    return info.value.code, out.out, out.err


def _config(tmp_path, text: str):
    path = tmp_path / "track.toml"
    path.write_text("transient_s = 10.0\nwssr_window = 5\n" + text)
    return str(path)


def test_track_end_to_end_writes_figures_summary_and_data(tmp_path, capsys) -> None:
    out_dir = tmp_path / "out"
    npz = tmp_path / "data.npz"
    cfg = _config(tmp_path, "p_miss = 0.1\n")
    code, out, err = _run(
        [
            "track",
            *SMALL,
            "--seed",
            "3",
            "--command",
            "unknown",
            "--config",
            cfg,
            "--out",
            str(out_dir),
            "--save-data",
            str(npz),
            "--estimators",
            ",".join(ESTIMATORS),
        ],
        capsys,
    )
    assert code == 0, err
    for stem in (
        "fig4_track",
        "fig5_speed",
        "fig6_errors_ekf",
        "rmse_vs_pcrlb",
        "consistency",
        "innovations_ekf",
    ):
        for ext in ("png", "svg"):
            assert (out_dir / f"{stem}.{ext}").stat().st_size > 1000
    for name in ESTIMATORS:
        for stem in ("fig6_errors", "innovations"):
            assert (out_dir / f"{stem}_{name}.png").is_file()
    summary = json.loads((out_dir / "summary.json").read_text())
    assert list(summary["estimators"]) == ESTIMATORS
    assert summary["runs"] == 4 and summary["steps"] == 80
    assert summary["parameters"]["command"] == "unknown"
    assert summary["parameters"]["p_miss"] == 0.1
    ekf = summary["estimators"]["ekf"]
    assert {
        "zero_mean",
        "whiteness",
        "wssr",
        "nees",
        "nis",
        "rmse_after_convergence",
        "rmse_over_sqrt_bound",
        "realization_checks",
        "speed_convergence_time_s",
    } <= set(ekf)
    assert set(summary["sqrt_pcrlb_after_convergence"]) == {"estimator_model", "true_model"}
    # the printed table carries the numbers of the summary
    assert f"{ekf['rmse_after_convergence']['position_m']:.3g}" in out
    assert "WSSR" in out and "NEES" in out and "zero-mean" in out
    with np.load(npz) as data:
        assert data["truth"].shape == (4, 81, 6)
        assert data["measurements"].shape == (4, 80, 7)
        for name in ESTIMATORS:
            assert data[f"{name}.x_post"].shape == (4, 80, 6)
        assert json.loads(str(data["parameters_json"]))["seed"] == 3


@pytest.mark.parametrize(
    ("args", "toml", "field"),
    [
        (["--runs", "0"], "", "runs"),
        ([], "alpha = 1.5\n", "alpha"),
        ([], "stations = [[0.0, 0.0], [500.0, 0.0]]\n", "stations"),
        (
            [],
            "P0 = [[1.0, 2.0, 0, 0, 0, 0], [2.0, 1.0, 0, 0, 0, 0], [0, 0, 1.0, 0, 0, 0],"
            " [0, 0, 0, 1.0, 0, 0], [0, 0, 0, 0, 1.0, 0], [0, 0, 0, 0, 0, 1.0]]\n",
            "P0",
        ),
        ([], "speed_of_light = 3e8\n", "speed_of_light"),
        (["--estimators", "ekf,magic"], "", "estimators"),
        (["--command", "maybe"], "", "command"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, toml, field) -> None:
    cfg = _config(tmp_path, toml)
    code, _, err = _run(
        ["track", *SMALL, "--config", cfg, "--out", str(tmp_path / "o"), *args], capsys
    )
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ugvnet: error: ")
    assert field in lines[0]
    assert not (tmp_path / "o").exists()


def test_missing_config_file_is_one_line_and_exit_2(tmp_path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ugvnet.cli.app", "track", "--config", str(tmp_path / "nope.toml")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "config" in proc.stderr and "nope.toml" in proc.stderr
    assert "Traceback" not in proc.stderr


def _pf_summary(tmp_path, capsys, name: str, config_text: str, *extra: str) -> dict:
    out_dir = tmp_path / name
    code, _, err = _run(
        [
            "track",
            *SMALL,
            "--config",
            _config(tmp_path, config_text),
            "--estimators",
            "pf",
            "--out",
            str(out_dir),
            *extra,
        ],
        capsys,
    )
    assert code == 0, err
    return json.loads((out_dir / "summary.json").read_text())["estimators"]["pf"]


def test_estimator_settings_from_the_cli_and_from_toml_are_the_same(tmp_path, capsys) -> None:
    default = _pf_summary(tmp_path, capsys, "default", "particles = 300\n")
    flag = _pf_summary(
        tmp_path, capsys, "flag", "particles = 300\n", "--estimator-param", "pf.particles=40"
    )
    table = _pf_summary(tmp_path, capsys, "table", "[estimator_params.pf]\nparticles = 40\n")
    # 40 instead of 300 particles: another filter; the flag and the TOML table: the same one.
    assert flag["rmse_after_convergence"] != default["rmse_after_convergence"]
    timing = ("elapsed_s", "cost_per_step_us")
    assert {k: v for k, v in flag.items() if k not in timing} == {
        k: v for k, v in table.items() if k not in timing
    }


def test_estimator_settings_are_checked_against_the_estimator(tmp_path, capsys) -> None:
    code, _, err = _run(
        ["track", *SMALL, "--estimators", "pf", "--estimator-param", "pf.particle=40"], capsys
    )
    assert code == 2 and "particles, resample_threshold" in err
    code, _, err = _run(["track", *SMALL, "--estimator-param", "ukf.ukf_alpha=0.1"], capsys)
    assert code == 2 and "estimator_params" in err
    code, _, err = _run(["track", *SMALL, "--estimator-param", "pf-particles"], capsys)
    assert code == 2 and "NAME.KEY=VALUE" in err


def _leaves(value, path=""):
    """(path, value) of every leaf of a JSON tree, wall-clock timings left out."""
    if isinstance(value, dict):
        for key, v in value.items():
            if key not in ("elapsed_s", "cost_per_step_us"):
                yield from _leaves(v, f"{path}.{key}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, value


def test_summary_store_gives_the_full_storage_summary_and_every_figure(tmp_path, capsys) -> None:
    from ugvnet.estimation.config import load_tracking_config
    from ugvnet.estimation.study import json_ready, run_tracking_study

    cfg = _config(tmp_path, "p_miss = 0.1\n")
    code, out, err = _run(
        ["track", "--runs", "9", "--duration", "40", "--config", cfg, "--store", "summary",
         "--chunk", "4", "--out", str(tmp_path / "sum")],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    assert "store summary" in out
    full = json_ready(
        run_tracking_study(
            load_tracking_config(cfg, preset="paper", runs=9, duration_s=40.0)
        ).summary
    )
    summary = json.loads((tmp_path / "sum" / "summary.json").read_text())
    a, b = list(_leaves(full)), list(_leaves(summary))
    assert [p for p, _ in a] == [p for p, _ in b]
    for (path, x), (_, y) in zip(a, b, strict=True):
        if isinstance(x, float) and isinstance(y, float):
            assert x == pytest.approx(y, rel=1e-9), path
        else:
            assert x == y, path
    figures = json.loads((tmp_path / "sum" / "figures.json").read_text())
    assert "over 9 realizations" in figures["rmse_vs_pcrlb"]["caption"]
    for stem in ("fig4_track", "fig5_speed", "fig6_errors_ekf", "rmse_vs_pcrlb",
                 "consistency", "innovations_ekf"):  # fmt: skip
        assert (tmp_path / "sum" / figures[stem]["png"]).stat().st_size > 1000
