"""docs/notebooks/quickstart.ipynb runs top to bottom in a fresh kernel without errors."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed (ugvnet[test])")
nbclient = pytest.importorskip("nbclient", reason="nbclient is not installed (ugvnet[test])")
pytest.importorskip("pandas", reason="pandas is not installed (ugvnet[notebook])")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "docs" / "notebooks" / "quickstart.ipynb"


def test_quickstart_notebook_executes(tmp_path, monkeypatch) -> None:
    from jupyter_client.kernelspec import NoSuchKernel

    nb = nbformat.read(NOTEBOOK, as_version=4)
    # The kernel is a fresh process: it must import this tree's ugvnet.
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])
    )
    # Jupyter's own inline backend, which is what displays a returned Figure.
    monkeypatch.delenv("MPLBACKEND", raising=False)
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    try:
        client.execute()
    except (NoSuchKernel, RuntimeError) as exc:
        if isinstance(exc, RuntimeError) and "Kernel died" not in str(exc):
            raise
        pytest.skip(f"no Jupyter kernel could be started: {exc}")
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 3  # the simulation, tracking and campaign figures
    assert (tmp_path / "quickstart-campaign" / "results.sqlite").is_file()
