import json

import numpy as np
import pytest

from ugvnet.errors import InputError
from ugvnet.estimation.config import TrackingConfig, load_tracking_config
from ugvnet.estimation.study import (
    json_ready,
    run_tracking_study,
    save_tracking_data,
    speed_convergence_time,
)

SMALL = dict(runs=6, duration_s=30.0, transient_s=10.0, wssr_window=5)


def _arrays(study):
    out = {
        "truth": study.truth,
        "commands": study.commands,
        "z": study.measurements,
        "bound": study.bound.filtered,
    }
    for name, o in study.outcomes.items():
        for f in ("x_prior", "P_prior", "x_post", "P_post", "innovations", "S"):
            out[f"{name}.{f}"] = getattr(o.result, f)
    return out


def test_same_seed_gives_identical_arrays_and_other_seed_does_not() -> None:
    cfg = TrackingConfig(**SMALL, p_miss=0.2, seed=5)
    a, b = _arrays(run_tracking_study(cfg)), _arrays(run_tracking_study(cfg))
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    c = _arrays(run_tracking_study(TrackingConfig(**SMALL, p_miss=0.2, seed=6)))
    assert not np.array_equal(a["truth"], c["truth"])
    assert not np.array_equal(a["z"], c["z"], equal_nan=True)


def test_adding_an_estimator_does_not_change_the_others() -> None:
    alone = run_tracking_study(TrackingConfig(**SMALL, estimators=["ekf"]))
    both = run_tracking_study(TrackingConfig(**SMALL, estimators=["ukf", "ekf"]))
    np.testing.assert_array_equal(
        alone.outcomes["ekf"].result.x_post, both.outcomes["ekf"].result.x_post
    )
    assert list(both.summary["estimators"]) == ["ukf", "ekf"]


def test_true_initial_states_are_drawn_from_the_filter_prior() -> None:
    cfg = TrackingConfig(runs=4000, duration_s=1.0, transient_s=0.0, wssr_window=1)
    study = run_tracking_study(cfg)
    x0 = study.truth[:, 0]
    P0 = np.asarray(cfg.P0)
    sd = np.sqrt(np.diag(P0))
    z = (x0.mean(axis=0) - np.asarray(cfg.x0_hat)) / (sd / np.sqrt(cfg.runs))
    assert np.abs(z).max() < 4.5
    np.testing.assert_allclose(np.cov(x0.T) / np.outer(sd, sd), np.eye(6), atol=0.1)
    fixed = run_tracking_study(cfg.model_copy(update={"truth_x0": "estimate", "runs": 3}))
    np.testing.assert_array_equal(fixed.truth[:, 0], np.broadcast_to(cfg.x0_hat, (3, 6)))


def test_known_and_unknown_command_filters_differ_only_in_the_model() -> None:
    known = run_tracking_study(TrackingConfig(**SMALL, command="known", command_process="random"))
    unknown = run_tracking_study(
        TrackingConfig(**SMALL, command="unknown", command_process="random")
    )
    np.testing.assert_array_equal(known.truth, unknown.truth)
    np.testing.assert_array_equal(known.measurements, unknown.measurements)
    # the unknown-command filter carries the command variance: larger predicted covariance
    pk = known.outcomes["ekf"].result.P_prior[:, -1, 1, 1]
    pu = unknown.outcomes["ekf"].result.P_prior[:, -1, 1, 1]
    assert (pu > pk).all()


def test_summary_holds_every_reported_number() -> None:
    study = run_tracking_study(TrackingConfig(**SMALL))
    s = json_ready(study.summary)
    json.dumps(s, allow_nan=False)
    e = s["estimators"]["ekf"]
    for key in (
        "zero_mean",
        "whiteness",
        "wssr",
        "nees",
        "nis",
        "rmse_after_convergence",
        "rmse_over_sqrt_bound",
        "realization_checks",
        "speed_convergence_time_s",
        "cost_per_step_us",
    ):
        assert key in e
    assert len(e["zero_mean"]) == study.stations.shape[0]
    k0 = study.transient_index
    pos = study.outcomes["ekf"].position_rmse[k0:]
    np.testing.assert_allclose(e["rmse_after_convergence"]["position_m"], np.sqrt(np.mean(pos**2)))


def test_save_data_round_trips(tmp_path) -> None:
    study = run_tracking_study(TrackingConfig(**SMALL, p_miss=0.3))
    path = save_tracking_data(study, tmp_path / "d.npz")
    with np.load(path) as data:
        np.testing.assert_array_equal(data["truth"], study.truth)
        np.testing.assert_array_equal(data["measurements"], study.measurements)
        np.testing.assert_array_equal(data["stations_m"], study.stations)
        np.testing.assert_array_equal(data["ekf.P_post"], study.outcomes["ekf"].result.P_post)
        params = json.loads(str(data["parameters_json"]))
    assert TrackingConfig(**params) == study.config


def test_speed_convergence_time_on_a_known_curve() -> None:
    T = 0.5
    t = T * np.arange(1, 201)
    curve = np.where(t < 30.0, 20.0, 1.0)
    curve[64] = 50.0  # a spike at t = 32.5 s, inside the 10 s dwell after 30 s
    assert speed_convergence_time(t, curve, 2.0, 10.0, T) == 33.0
    assert speed_convergence_time(t, curve, 2.0, 0.0, T) == 30.0


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"runs": 0}, "runs"),
        ({"alpha": 1.2}, "alpha"),
        ({"stations": [[0, 0], [100, 0]]}, "stations"),
        ({"stations": "hexagon"}, "stations"),
        ({"P0": (np.eye(6) * -1).tolist()}, "P0"),
        ({"P0": [[1, 0.5, 0, 0, 0, 0], [0] * 6, [0] * 6, [0] * 6, [0] * 6, [0] * 6]}, "P0"),
        ({"duration_s": 0}, "duration_s"),
        ({"estimators": ["nope"]}, "estimators"),
        ({"no_such_key": 1}, "no_such_key"),
    ],
)
def test_bad_configuration_names_the_field(overrides, field) -> None:
    with pytest.raises(InputError) as info:
        load_tracking_config(None, **overrides)
    assert info.value.field == field


def test_transient_longer_than_the_run_is_an_input_error() -> None:
    with pytest.raises(InputError, match="transient_s"):
        run_tracking_study(TrackingConfig(runs=2, duration_s=20.0, transient_s=50.0))
