"""The one return type of every ``*_plot()`` function: :class:`PlotResult`."""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["PlotResult"]


@dataclass(eq=False)
class PlotResult:
    """What a plot function drew (after python-control's ``ControlPlot``).

    Attributes
    ----------
    figure : matplotlib.figure.Figure
        The figure drawn on.
    axes : tuple of matplotlib.axes.Axes
        Every axes drawn on; ``axes[0]`` is the main one (twins, insets and colour bars
        follow).
    artists : dict of str -> Artist, list of Artist or None
        The artists by name (which names, the plot function's docstring says).
    info : dict
        Values the plot chose that are not artists (e.g. ``linthresh``).
    """

    figure: object
    axes: tuple
    artists: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def __repr__(self):
        return (f"PlotResult(figure={self.figure!r}, axes={len(self.axes)}, "
                f"artists={list(self.artists)}, info={self.info!r})")

    @property
    def ax(self):
        """The main axes, ``axes[0]``."""
        return self.axes[0]

    @property
    def lines(self) -> list:
        """Every ``Line2D`` among :attr:`artists`, in order."""
        from matplotlib.lines import Line2D

        out = []
        for a in self.artists.values():
            for x in (a if isinstance(a, (list, tuple)) else [a]):
                if isinstance(x, Line2D):
                    out.append(x)
        return out
