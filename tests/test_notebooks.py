"""Every notebook in notebooks/ is stored without outputs and executes."""
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))


def _kernel_name():
    """A kernel of the current interpreter: ipykernel's native spec when available."""
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        KernelSpecManager().get_kernel_spec("python3")
    except NoSuchKernel:  # pragma: no cover - fallback for bare environments
        from ipykernel.kernelspec import install

        install(user=True)
    return "python3"


def test_notebooks_present():
    names = {p.stem for p in NOTEBOOKS}
    assert {"01_derivation", "02_tsypkin_locus", "03_paper_fig10_fig11",
            "04_design_study"} <= names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, "stored with outputs"
            assert "plt.show()" not in cell.source
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name=_kernel_name(),
                                     resources={"metadata": {"path": str(NB_DIR)}})
    client.execute()
