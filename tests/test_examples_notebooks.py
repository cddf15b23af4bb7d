"""The notebooks of examples/notebooks/, executed: a cell that raises fails the test (and CI).

Each notebook runs in a fresh kernel (nbclient, the engine nbmake and ``jupyter nbconvert
--execute`` use) with a temporary working folder, so its ``out/`` files land there. The
kernel inherits this process's environment, with the checkout this test belongs to put first
on ``PYTHONPATH``: the notebooks import the ffspace under test, whatever else is installed.
Every notebook also shows the playback inline and asserts its own results (``assert
result.optimal`` and the like), so a wrong answer fails as an exception would.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "examples" / "notebooks").glob("*.ipynb"))
# per cell, s: far above what a cell takes on a loaded 2-core machine; a hung kernel still ends
CELL_TIMEOUT_S = 600


def _execute(path: Path, cwd: Path, monkeypatch: pytest.MonkeyPatch, probe: bool = False) -> nbformat.NotebookNode:
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    notebook = nbformat.read(path, as_version=4)
    if probe:  # a last cell, in memory only: which ffspace the kernel imported
        notebook.cells.append(nbformat.v4.new_code_cell("import ffspace; print('FFSPACE=' + ffspace.__file__)"))
    client = NotebookClient(notebook, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(cwd)}})
    client.execute()
    return notebook


def test_there_are_the_three_notebooks():
    assert [p.name for p in NOTEBOOKS] == ["01_paper_reproduction.ipynb", "02_own_arm.ipynb", "03_sweep.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs(path):
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code, f"{path.name}: no code cell"
    for cell in code:
        assert cell.outputs == [] and cell.execution_count is None, f"{path.name}: cell {cell.id} has outputs"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    start = time.perf_counter()
    notebook = _execute(path, tmp_path, monkeypatch, probe=True)
    print(f"{path.name}: executed in {time.perf_counter() - start:.1f} s")
    outputs = [out for cell in notebook.cells if cell.cell_type == "code" for out in cell.outputs]
    assert not [out for out in outputs if out.output_type == "error"]
    # the figures and the meshcat scene are in the outputs: PNG images and the inline page's iframe
    html = [out["data"]["text/html"] for out in outputs if "text/html" in out.get("data", {})]
    assert any(h.startswith("<iframe srcdoc=") and "MeshCat.Viewer" in h for h in html), path.name
    images = [out for out in outputs if "image/png" in out.get("data", {})]
    assert images, f"{path.name}: no figure"
    # the kernel imported the ffspace of this checkout (PYTHONPATH above)
    probe = notebook.cells[-1].outputs[0]["text"].strip()
    assert probe == f"FFSPACE={ROOT / 'ffspace' / '__init__.py'}"
    # the notebook wrote into its working folder, not into the checkout
    assert (tmp_path / "out").is_dir()


def test_a_notebook_that_raises_fails(tmp_path, monkeypatch):
    # the mechanism the tests above rely on: an exception in a cell is an error of the run
    broken = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1"),
                                             nbformat.v4.new_code_cell("raise RuntimeError('broken cell')")])
    path = tmp_path / "broken.ipynb"
    nbformat.write(broken, path)
    with pytest.raises(CellExecutionError, match="broken cell"):
        _execute(path, tmp_path, monkeypatch)
