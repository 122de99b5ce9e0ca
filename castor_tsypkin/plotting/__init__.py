"""Plotting on top of the computation modules (matplotlib).

Computation never imports this package at module level; result objects' ``.plot()``
methods import the matching ``*_plot`` function lazily.  Nothing here calls
``plt.show()``.
"""
__all__: list = []
