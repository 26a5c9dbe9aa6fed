"""The example notebooks (docs/notebooks/) run from top to bottom on a fresh kernel, and say what
they should: the map and the theory's transition speeds, the verdict of the rig file."""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "docs" / "notebooks"


def run(name: str):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()
    text = []
    for c in nb.cells:
        for o in c.get("outputs", []):
            text.append(o.get("text", "") + str(o.get("data", {}).get("text/plain", "")))
            text.append(str(o.get("data", {}).get("text/html", "")))
    return nb, "\n".join(text)


@pytest.mark.slow  # a notebook's kernel and a map (7 s)
def test_the_paper_map_notebook():
    nb, out = run("paper_map.ipynb")
    assert "RegimeMap(" in out and "hopf" in out and "fold" in out
    assert any("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))


@pytest.mark.slow  # a diagnosis of a rig file in a notebook's kernel (12 s)
def test_the_rig_file_notebook_names_the_side_load():
    nb, out = run("rig_file_diagnosis.ipynb")
    assert "('side_load'" in out and "force_N" in out
    assert "<iframe srcdoc=" in out  # the report, inline
    assert "[effects]" in out and "side_load" in out  # the corrected config
