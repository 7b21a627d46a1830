"""The notebooks in notebooks/ run top to bottom on a fresh python3 kernel (CPU) without an error.

Each notebook is executed with nbclient in a temporary working directory (so nothing it writes lands
in the repository).  The committed notebooks carry no outputs: they are executed fresh here.
"""

from __future__ import annotations

import pathlib

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK_DIR = pathlib.Path(__file__).resolve().parent.parent / "notebooks"
EXPECTED = ("01_state_point.ipynb", "02_friction_ratio_instability.ipynb", "03_analysis.ipynb")
CELL_TIMEOUT_S = 300


def test_the_three_notebooks_are_present():
    found = sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb"))
    assert found == sorted(EXPECTED)


@pytest.mark.parametrize("name", EXPECTED)
def test_notebook_is_committed_without_outputs(name):
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    nbformat.validate(nb)
    dirty = [i for i, c in enumerate(nb.cells)
             if c.cell_type == "code" and (c.get("outputs") or c.get("execution_count") is not None)]
    assert not dirty, f"{name}: code cells {dirty} carry outputs; clear them before committing"


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPECTED)
def test_notebook_runs_top_to_bottom(name, tmp_path):
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()    # raises CellExecutionError (with the cell's traceback) when a cell fails
    ran = [c for c in nb.cells if c.cell_type == "code" and c.get("execution_count") is not None]
    assert len(ran) == sum(c.cell_type == "code" for c in nb.cells)
