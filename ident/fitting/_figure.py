"""A bare figure on the Agg canvas for the ``plot`` methods of fitting results (no pyplot)."""

from __future__ import annotations

from typing import Any


def new_figure(nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (7.0, 4.5)) -> tuple[Any, Any]:
    """A figure and its 2-D array of axes (constrained layout, non-interactive Agg canvas).

    Examples
    --------
    >>> fig, axes = new_figure(2, 3)
    >>> axes.shape
    (2, 3)
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def axes_or_new(ax: Any, size: tuple[float, float] = (7.0, 4.5)) -> Any:
    """``ax``, or the single axes of a new figure when ``ax`` is None.

    Examples
    --------
    >>> axes_or_new(None).figure.get_size_inches().tolist()
    [7.0, 4.5]
    """
    return ax if ax is not None else new_figure(1, 1, size)[1][0, 0]
