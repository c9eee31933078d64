"""examples/course.ipynb, executed as a student would run it (nbclient, a real Jupyter kernel), so it cannot rot."""
import nbformat
import pytest
from conftest import ROOT


@pytest.mark.slow
def test_course_notebook_runs_end_to_end(tmp_path, monkeypatch):
    from nbclient import NotebookClient

    monkeypatch.setenv("HARNESS_RESULTS", str(tmp_path / "results"))  # the kernel inherits it: runs go there
    nb = nbformat.read(ROOT / "examples" / "course.ipynb", as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code")  # committed without outputs
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()  # raises on any cell's error

    def text(cell) -> str:
        return "".join(o.get("text", "") + o.get("data", {}).get("text/plain", "") for o in cell.get("outputs", []))

    outputs = "\n".join(text(c) for c in nb.cells if c.cell_type == "code")
    assert "V*(start) = 0.7053" in outputs
    assert "QLEARNING > RANDOM on course/Rooms-v0" in outputs
    assert "scored the same, 100.0 on every seed: nothing to tell apart" in outputs  # api.tune's verdict
    assert (tmp_path / "results" / "studies" / "rooms_qlearning" / "best.toml").is_file()
    assert any("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))  # the curves
    runs = sorted((tmp_path / "results" / "runs").glob("*/*/seed_*/complete"))
    assert len(runs) == 15  # 5 seeds each of rooms_qlearning, rooms_random and the short rooms_qlearning
    assert not (tmp_path / "notebook-results").exists()
