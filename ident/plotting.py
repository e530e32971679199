"""Bare figure helpers for every result's ``plot()`` (a leaf module: it imports no ident package).

matplotlib is imported when a figure is made; figures live on the non-interactive Agg
canvas, without pyplot, so nothing global is touched and no display is needed. Saving
figures to files and the composite figures of a report are in :mod:`ident.report`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    size: tuple[float, float] = (9.0, 5.0),
    sharex: bool | Literal["none", "all", "row", "col"] = False,
    height_ratios: Sequence[float] | None = None,
) -> tuple[Figure, Any]:
    """A figure and its 2-D array of axes on the Agg canvas (constrained layout).

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    size : tuple of float
        Figure size (width, height) [inch].
    sharex : bool or {"col", "row", "all", "none"}
        Shared x axes (matplotlib's ``subplots``).
    height_ratios : sequence of float, optional
        Relative heights of the rows.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : ndarray of Axes, shape (nrows, ncols)

    Examples
    --------
    >>> fig, axes = new_figure(2, 1, sharex=True, height_ratios=[3, 1])
    >>> axes.shape, type(fig.canvas).__name__
    ((2, 1), 'FigureCanvasAgg')
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=sharex,
                        gridspec_kw=None if height_ratios is None else {"height_ratios": list(height_ratios)})
    return fig, axes


def axes_figure(ax: Any, nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (9.0, 5.0)) -> tuple[Figure, Any]:
    """``(figure, axes array)`` of a given Axes (or sequence of Axes), or of a new figure when ``ax`` is None.

    Examples
    --------
    >>> fig, axes = axes_figure(None, 3, 1)
    >>> axes.shape, axes_figure(axes[0, 0])[1].shape, axes_figure(list(axes[:, 0]))[0] is fig
    ((3, 1), (1, 1), True)
    """
    import numpy as np

    if ax is None:
        return new_figure(nrows, ncols, size)
    axes = np.array(ax if isinstance(ax, (list, tuple, np.ndarray)) else [ax], dtype=object)
    axes = axes.reshape(-1, 1) if axes.ndim == 1 else axes
    return axes.flat[0].figure, axes
