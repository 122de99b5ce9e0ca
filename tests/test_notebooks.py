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
    # the per-cell timeout guards against a hang, it is not a speed test: a cell can pay
    # numba's first compile of the kernels it uses (about 80 s on an idle 2-core machine,
    # several minutes on a loaded one, where 120 s failed CI); speed is benchmarked
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name=_kernel_name(),
                                     resources={"metadata": {"path": str(NB_DIR)}})
    client.execute()
