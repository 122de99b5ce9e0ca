"""The interactive locus explorer: move a parameter, watch the locus, the cycles and the
motion follow (``castor-tsypkin explore``, :func:`explore`).

Built on Panel (HoloViz), served through Bokeh; Panel is the optional ``explore`` extra
(``pip install "castor_tsypkin[explore]"``).  The page sits on top of the computation
layers and computes nothing itself: every number comes from
:func:`~castor_tsypkin.analysis.prediction.predict`,
:func:`~castor_tsypkin.relay.locus.tsypkin_locus`,
:func:`~castor_tsypkin.relay.crossings.locus_crossings`,
:func:`~castor_tsypkin.relay.simulation.simulate` and the waveforms of the cycles and
orbits found.

* :mod:`~castor_tsypkin.explorer.parameters`: the fields as data (name, value, unit,
  slider range) and the loop a set of values builds;
* :mod:`~castor_tsypkin.explorer.model`: what the page shows, without Panel (the fast
  view of a change, the slow jobs and their generations);
* :mod:`~castor_tsypkin.explorer.app`: the Panel page;
* :mod:`~castor_tsypkin.explorer.server`: serving it on 127.0.0.1.

Only :mod:`~castor_tsypkin.explorer.app` and :mod:`~castor_tsypkin.explorer.server`
import Panel, and only when called.
"""
from __future__ import annotations

__all__ = ["explore", "PANEL_MISSING", "require_panel"]

#: the one line said when Panel is not installed
PANEL_MISSING = ("the explorer needs Panel, the optional 'explore' extra: "
                 "pip install \"castor_tsypkin[explore]\"")


def require_panel():
    """Check that Panel can be imported.

    Raises
    ------
    ImportError
        With the one line :data:`PANEL_MISSING`.
    """
    try:
        import panel  # noqa: F401
    except ImportError as exc:
        raise ImportError(PANEL_MISSING) from exc


def explore(system, band_hz=None):
    """The interactive locus explorer of ``system``, as a Panel object.

    In a notebook (after ``import panel as pn; pn.extension()``) the returned object
    displays the page; ``.servable()`` or :func:`castor_tsypkin.explorer.server.serve`
    serves it.  ``castor-tsypkin explore`` serves the same page.

    Parameters
    ----------
    system : CastorParameters, RelaySystem or strictly proper SISO python-control LTI
        The loop, as :func:`~castor_tsypkin.analysis.prediction.predict` takes it.
    band_hz : (float, float), optional
        Band searched [Hz]; default 1-40 Hz for a castor, else the loop's default band.

    Returns
    -------
    castor_tsypkin.explorer.app.ExplorerApp
        A ``panel.viewable.Viewer``; its ``session`` holds the parameters and the
        results shown.

    Raises
    ------
    ImportError
        Without Panel (:data:`PANEL_MISSING`).
    ValueError
        For a loop the analysis refuses (the message of ``predict``).

    Examples
    --------
    >>> import castor_tsypkin as ct
    >>> app = ct.explore(ct.paper_case(5))
    >>> "8.7475 Hz" in app.crossings.object
    True
    >>> app.set_value("k", 2e5)
    >>> app.session.values["k"], app.session.generation
    (200000.0, 1)
    >>> app.close()
    """
    require_panel()
    from .app import ExplorerApp

    return ExplorerApp(system, band_hz=band_hz)
