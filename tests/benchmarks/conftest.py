"""``v``: the script ``benchmarks/validate_ns3.py`` imported as a module (it is not part of
the package)."""

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "validate_ns3.py"


@pytest.fixture(scope="session")
def v():
    spec = importlib.util.spec_from_file_location("validate_ns3_under_test", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module
