"""Mobility models by name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ugvnet.errors import InputError
from ugvnet.mobility import registry
from ugvnet.mobility.gauss_markov_mobility import GaussMarkovMobility
from ugvnet.mobility.ns2_trace import TraceMobility, write_setdest
from ugvnet.mobility.random_waypoint import RandomWaypoint
from ugvnet.mobility.static import StaticMobility

AREA = (0.0, 2000.0, 0.0, 1500.0)


def test_builtin_names_build_their_models(tmp_path: Path) -> None:
    assert registry.available() == ["gauss-markov", "rwp", "static", "trace"]
    rng = np.random.default_rng
    rwp = registry.build("rwp", 8, AREA, 50.0, rng(0), speed_mps=(1.0, 2.0), pause_s=1.0)
    assert isinstance(rwp, RandomWaypoint) and rwp.speed_range_mps == (1.0, 2.0)
    gm = registry.build("gauss-markov", 8, AREA, 50.0, rng(0), alpha=0.3, p_stay=0.9)
    assert isinstance(gm, GaussMarkovMobility) and gm.model.alpha == 0.3
    assert gm.model.command.transition[0, 0] == pytest.approx(0.9)
    st = registry.build("static", 8, AREA, 50.0, rng(0))
    assert isinstance(st, StaticMobility) and st.n_nodes == 8
    given = registry.build("static", 2, AREA, 50.0, rng(0), positions=[[1, 2], [3, 4]])
    np.testing.assert_array_equal(given.positions(0), [[1, 2], [3, 4]])
    path = tmp_path / "t.ns_movements"
    write_setdest(path, rwp)
    tr = registry.build("trace", 8, AREA, 50.0, rng(0), path=str(path))
    assert isinstance(tr, TraceMobility)
    np.testing.assert_allclose(tr.positions(12.3), rwp.positions(12.3), atol=1e-6)
    # Same seed, same motion through the registry too.
    again = registry.build("rwp", 8, AREA, 50.0, rng(0), speed_mps=(1.0, 2.0), pause_s=1.0)
    np.testing.assert_array_equal(again.positions(33.0), rwp.positions(33.0))


def test_unknown_name_and_parameter_are_input_errors() -> None:
    with pytest.raises(InputError) as err:
        registry.build("manhattan", 5, AREA, 10.0, np.random.default_rng(0))
    assert err.value.field == "mobility"
    assert "gauss-markov, rwp, static, trace" in err.value.allowed
    with pytest.raises(InputError) as err:
        registry.build("rwp", 5, AREA, 10.0, np.random.default_rng(0), sped=3.0)
    assert err.value.field == "mobility.sped" and "speed_mps" in err.value.allowed
    with pytest.raises(InputError) as err:
        registry.build("trace", 5, AREA, 10.0, np.random.default_rng(0))
    assert err.value.field == "mobility.path"
    with pytest.raises(InputError) as err:
        registry.build("static", 3, AREA, 10.0, np.random.default_rng(0), positions=[[0, 0]])
    assert err.value.field == "mobility.positions"
    with pytest.raises(InputError) as err:
        registry.build("rwp", 5, (0, 1, 1, 0), 10.0, np.random.default_rng(0))
    assert err.value.field == "mobility.area"


def test_a_new_model_is_one_register_call(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(registry.MOBILITY_REGISTRY, "_runtime", {})
    registry.register("corner", _corner)
    assert "corner" in registry.available()
    assert registry.parameters("corner") == ["corner_m"]
    mob = registry.build("corner", 3, AREA, 10.0, np.random.default_rng(0), corner_m=(5, 6))
    np.testing.assert_array_equal(mob.positions(1.0), [[5, 6]] * 3)


def _corner(n_nodes, area, duration_s, rng, corner_m=(0.0, 0.0)):
    return StaticMobility(np.tile(corner_m, (n_nodes, 1)), duration_s)
