"""Plotting on top of the computation modules (matplotlib).

Computation never imports this package at module level; result objects' ``.plot()``
methods import the matching ``*_plot`` function lazily.  Every plot function returns a
:class:`PlotResult` ``(figure, axes, artists)``.  Nothing here calls ``plt.show()``.
"""
from ._result import PlotResult

__all__: list = ["PlotResult"]
