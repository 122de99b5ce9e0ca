"""Shared test fixtures.

* one BLAS thread per process, as the CLI runs;
* matplotlib runs headless (Agg) and every figure is closed after each test;
* ``run_cli(argv)`` runs ``castor_tsypkin.cli.main(argv)`` in-process and returns
  ``(status, stdout, stderr)``.
"""
from __future__ import annotations

import pathlib
import sys

# one BLAS thread, as the command line runs (castor_tsypkin.cli.single_threaded_blas):
# the loops' matrices are small, and two OpenBLAS threads on a busy 2-core machine made
# a degree-30 predict take 21 s instead of under 10 (tests/test_faults.py); set before
# numpy is first imported, unless the environment chose a number
if "numpy" not in sys.modules:
    from castor_tsypkin.cli import single_threaded_blas

    single_threaded_blas()

import matplotlib  # noqa: E402

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after selecting the backend)
import pytest  # noqa: E402

DATA = pathlib.Path(__file__).parent / "data"

__all__ = ["DATA"]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture
def data_dir():
    """Folder of the test fixture files (``tests/data``)."""
    return DATA


@pytest.fixture
def run_cli(capsys):
    """Call the CLI in-process: ``status, out, err = run_cli(["derive", "--case", "5"])``."""
    from castor_tsypkin.cli import main

    def run(argv):
        capsys.readouterr()  # drop anything printed before
        status = main([str(a) for a in argv])
        captured = capsys.readouterr()
        return status, captured.out, captured.err

    return run
