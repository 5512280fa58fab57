"""The fuzz targets with a small example count (``ci`` profile): the CLI, every command's
configuration, TOML text, the AODV codec, and the pipeline on mutated valid configs.
``UGVNET_FUZZ_PROFILE=soak`` or ``benchmarks/fuzz.py`` runs 10 000 cases per target."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from . import targets

pytestmark = pytest.mark.filterwarnings("ignore")


@given(argv=targets.cli_args())
def test_cli_arguments(argv, tmp_path_factory) -> None:
    out = tmp_path_factory.mktemp("cli")
    argv = [a.replace("{tmp}", str(out)) for a in argv]
    with contextlib.chdir(out):  # relative output paths a case names land in a temp dir
        targets.run_cli(argv)


@given(data=targets.simulation_configs())
def test_simulation_pipeline_on_mutated_configs(data) -> None:
    targets.check_simulation_config(data)


@given(data=targets.mutated(targets.VALID_TRACKING))
def test_tracking_configs(data) -> None:
    targets.check_tracking_config(data)


@given(data=targets.mutated(targets.VALID_CAMPAIGN))
def test_campaign_configs(data) -> None:
    targets.check_campaign_config(data)


@given(data=targets.mutated(targets.VALID_NODE))
def test_node_configs(data) -> None:
    targets.check_node_config(data)


@given(case=targets.config_files())
def test_config_files_of_every_command(case, tmp_path_factory) -> None:
    with contextlib.chdir(tmp_path_factory.mktemp("config")):
        targets.check_config_file(case)


@given(text=st.text(alphabet=targets.TOML_CHARS, max_size=200))
def test_toml_text(text) -> None:
    targets.check_toml_text(text)


@given(payload=st.binary(max_size=64))
def test_aodv_codec(payload) -> None:
    targets.check_aodv_bytes(payload)
