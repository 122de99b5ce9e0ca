"""Draw the README's figure: the exact Tsypkin locus of paper case 5 with its
classified crossings.

Run from anywhere: ``python docs/scripts/readme_figure.py [OUT.png]``.  The default
output is ``docs/_static/case5_locus.png``, the file the README shows.  The test
``tests/test_docs.py`` reruns this script into a temporary folder, so it stays runnable.
"""
from __future__ import annotations

import sys
from pathlib import Path

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "_static" / "case5_locus.png"


def make_figure(out=DEFAULT_OUT, dpi=110):
    """Write the figure to ``out`` and return the :class:`~castor_tsypkin.analysis.Prediction`
    it shows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from castor_tsypkin import paper_case, predict

    pred = predict(paper_case(5))
    fig, ax = plt.subplots(figsize=(8.0, 5.6))
    pred.plot(ax=ax)
    ax.set_title("Paper case 5: exact Tsypkin locus (N \u2192 \u221e), 1-40 Hz, "
                 "every crossing classified")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # metadata without a date or software version, so that a rerun gives the same file
    fig.savefig(out, dpi=dpi, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return pred


if __name__ == "__main__":
    make_figure(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_OUT)
