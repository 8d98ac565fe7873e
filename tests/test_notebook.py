"""The notebook of the docs (docs/notebook.ipynb) runs as it is: every cell executed in a
fresh kernel (nbclient), in a scratch folder, without an error, each making the kinds of
output the page shows (the run's line, the figure, the view written).

After changing it, store its outputs for the site with
``jupyter nbconvert --to notebook --execute --inplace docs/notebook.ipynb`` (run from a
scratch folder: it writes its run there), then remove the run's folder."""

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="the test extra (pip install -e '.[test]')")
nbclient = pytest.importorskip("nbclient", reason="the test extra (pip install -e '.[test]')")
pytest.importorskip("plotly", reason="the view extra (pip install -e '.[view]')")

NOTEBOOK = Path(__file__).resolve().parent.parent / "docs" / "notebook.ipynb"


def _kinds(cell):
    return [(o["output_type"], sorted(o.get("data", {}))) for o in cell.get("outputs", [])]


@pytest.mark.slow
def test_the_notebook_runs_and_makes_the_outputs_the_page_shows(tmp_path):
    stored = nbformat.read(NOTEBOOK, as_version=4)
    fresh = nbformat.read(NOTEBOOK, as_version=4)
    # the kernel draws inline, as Jupyter's does (the tests' MPLBACKEND=Agg would draw nothing)
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    nbclient.NotebookClient(fresh, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute(env=env)
    code = [(a, b) for a, b in zip(stored.cells, fresh.cells) if a.cell_type == "code"]
    assert [_kinds(b) for _, b in code] == [_kinds(a) for a, _ in code]
    text = "".join(o.get("text", "") for _, cell in code for o in cell.outputs)
    assert "rms density error" in text and "41 snapshots, t = 0 to 10" in text
    assert (tmp_path / "notebook-output" / "view.html").stat().st_size > 1e6
    assert "wrote notebook-output/view.html" in text
