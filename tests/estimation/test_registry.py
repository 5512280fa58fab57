import numpy as np
import pytest

from ugvnet.errors import InputError
from ugvnet.estimation import registry
from ugvnet.estimation.ekf import ExtendedKalmanFilter
from ugvnet.estimation.models import gauss_markov_transition
from ugvnet.mobility.gauss_markov import GaussMarkovModel
from ugvnet.sensing.rssi import RssiSensor


def _models():
    tr = gauss_markov_transition(GaussMarkovModel(), "known")
    sensor = RssiSensor.create([[0, 0], [1000, 0], [0, 1000]])
    return tr, sensor


def test_ekf_is_registered_and_built_from_the_two_models() -> None:
    assert "ekf" in registry.available()
    tr, sensor = _models()
    est = registry.create("ekf", tr, sensor, rng=np.random.default_rng(0))
    assert isinstance(est, ExtendedKalmanFilter)
    assert est.transition is tr and est.measurement is sensor


def test_unknown_name_is_an_input_error_listing_the_names() -> None:
    with pytest.raises(InputError) as info:
        registry.get("kalman-magic")
    assert info.value.field == "estimators"
    assert "ekf" in info.value.allowed


def test_register_adds_a_factory(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = {}

    def factory(transition, measurement, *, rng, options):
        seen["particles"] = options.particles
        return ExtendedKalmanFilter(transition, measurement)

    monkeypatch.setattr(registry.ESTIMATOR_REGISTRY, "_runtime", {})
    registry.register("mine", factory)
    tr, sensor = _models()
    registry.create(
        "mine", tr, sensor, rng=np.random.default_rng(1), options=registry.EstimatorOptions(7)
    )
    assert seen == {"particles": 7}


def test_every_builtin_estimator_is_declared_and_imports() -> None:
    # The paper's EKF and the extensions of docs/estimation.md; a missing one is a failure.
    assert registry.available() == ["ekf", "imm", "pf", "pf-sir", "rbpf", "ukf"]
    for name in registry.available():
        assert callable(registry.get(name))


def test_an_estimator_refuses_settings_it_does_not_declare() -> None:
    tr, sensor = _models()
    rng = np.random.default_rng(0)
    pf = registry.create(
        "pf", tr, sensor, rng=rng, options=registry.EstimatorOptions(extra={"particles": 7})
    )
    assert pf.n_particles == 7
    with pytest.raises(InputError) as info:
        registry.create(
            "ekf", tr, sensor, rng=rng, options=registry.EstimatorOptions(extra={"q": 1})
        )
    assert info.value.field == "estimator_params.ekf.q" and "(none)" in info.value.allowed
    assert registry.settings("ukf") == ("ukf_alpha", "ukf_beta", "ukf_kappa")
