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
    # relative output paths a case names (and absolute ones, made relative) land here
    with contextlib.chdir(targets.case_folder(tmp_path_factory.mktemp("cli"))):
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
    with contextlib.chdir(targets.case_folder(tmp_path_factory.mktemp("config"))):
        targets.check_config_file(case)


@given(text=st.text(alphabet=targets.TOML_CHARS, max_size=200))
def test_toml_text(text) -> None:
    targets.check_toml_text(text)


@given(payload=st.binary(max_size=64))
def test_aodv_codec(payload) -> None:
    targets.check_aodv_bytes(payload)


@given(argv=targets.cli_args())
def test_generated_output_paths_stay_in_the_case_folder(argv, tmp_path_factory) -> None:
    """Run as root, a generated ``--out /etc/passwd`` overwrote it: every output path a
    case names must resolve inside its case folder, or be /dev/null or under /proc/."""
    import os

    base = tmp_path_factory.mktemp("paths")
    folder = targets.case_folder(base)
    for option, value in zip(argv, argv[1:], strict=False):
        if option in targets.OUTPUT_OPTIONS:
            if value == "/dev/null" or value.startswith("/proc/"):
                continue
            resolved = os.path.realpath(os.path.join(folder, value))
            assert resolved.startswith(str(base.resolve())), (option, value)


def test_absolute_output_paths_become_relative() -> None:
    assert targets.contained_output("/etc/passwd") == "etc/passwd"
    assert targets.contained_output("//q") == "q"
    assert targets.contained_output("/") == "."
    assert targets.contained_output("/dev/null") == "/dev/null"
    assert targets.contained_output("/proc/x") == "/proc/x"
    assert targets.contained_output("../x") == "../x"  # the case folder is deep enough
