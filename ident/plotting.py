"""Bare figure helpers for every result's ``plot()`` (a leaf module: it imports no ident package).

matplotlib is imported when a figure is made; figures live on the non-interactive Agg
canvas, without pyplot, so nothing global is touched and no display is needed. Saving
figures to files and the composite figures of a report are in :mod:`ident.report`.

Long records are drawn as a screen shows them: :func:`plot_columns` draws a line through
the smallest and largest sample of each pixel column (:func:`minmax_indices`), so every
peak stays and a line costs a few thousand points instead of every sample.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    size: tuple[float, float] = (9.0, 5.0),
    sharex: bool | Literal["none", "all", "row", "col"] = False,
    height_ratios: Sequence[float] | None = None,
    margins: Mapping[str, float] | None = None,
) -> tuple[Figure, Any]:
    """A figure and its 2-D array of axes on the Agg canvas (constrained layout, or fixed margins).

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
    margins : mapping, optional
        Fixed subplot margins and spacing (``left``, ``right``, ``bottom``, ``top`` as
        fractions of the figure, ``wspace``, ``hspace`` as fractions of an Axes) instead of
        the constrained layout. That layout measures every text of the figure twice before
        drawing it, about a third of the cost of saving; give margins where the texts are
        known to fit.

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

    fig = Figure(figsize=size, layout="constrained" if margins is None else None)
    FigureCanvasAgg(fig)
    grid: dict[str, Any] = dict(margins or {})
    if height_ratios is not None:
        grid["height_ratios"] = list(height_ratios)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=sharex, gridspec_kw=grid or None)
    return fig, axes


def inch_margins(size: tuple[float, float], nrows: int, ncols: int, left: float = 0.75, right: float = 0.15,
                 bottom: float = 0.55, top: float = 0.35, wgap: float = 0.8, hgap: float = 0.55) -> dict[str, float]:
    """Fixed subplot margins for :func:`new_figure` from distances in inches.

    Parameters
    ----------
    size : tuple of float
        Figure size (width, height) [inch].
    nrows, ncols : int
        Grid of axes.
    left, right, bottom, top : float
        Room between the figure's edges and the grid (tick labels, axis labels, titles) [inch].
    wgap, hgap : float
        Room between neighbouring columns and rows of axes [inch].

    Returns
    -------
    dict
        ``left``, ``right``, ``bottom``, ``top`` (fractions of the figure) and ``wspace``,
        ``hspace`` (fractions of the mean Axes width and height), as ``gridspec_kw``.

    Examples
    --------
    >>> m = inch_margins((10.0, 5.0), 1, 2, left=1.0, right=0.5, wgap=1.0)
    >>> m["left"], m["right"], round(m["wspace"], 6)
    (0.1, 0.95, 0.266667)
    """
    width, height = size
    axes_w = (width - left - right - (ncols - 1) * wgap) / ncols
    axes_h = (height - top - bottom - (nrows - 1) * hgap) / nrows
    return {"left": left / width, "right": 1.0 - right / width, "bottom": bottom / height, "top": 1.0 - top / height,
            "wspace": wgap / axes_w, "hspace": hgap / axes_h}


def tick_label_width(ax: Any, axis: Literal["x", "y"] = "y") -> float:
    """Width of the widest tick label an axis of ``ax`` will draw [inch], measured without drawing.

    The labels are those of the ticks in view once the data are drawn (the view limits as
    they stand): call it after plotting, to size a fixed margin to the labels (e.g. a
    position axis labelled -1000 needs more room than one labelled 50).

    Examples
    --------
    >>> fig, axes = new_figure(size=(4.0, 3.0))
    >>> _ = axes[0, 0].plot([0.0, 1.0], [-1000.0, 1000.0])
    >>> narrow, wide = tick_label_width(axes[0, 0], "x"), tick_label_width(axes[0, 0])
    >>> 0.1 < narrow < wide < 1.0
    True
    """
    target = ax.yaxis if axis == "y" else ax.xaxis
    lo, hi = sorted(target.get_view_interval())
    slack = 1e-9 * (hi - lo)
    locs = [v for v in target.get_majorticklocs() if lo - slack <= v <= hi + slack]
    labels = target.get_major_formatter().format_ticks(locs)
    prop = target.get_major_ticks()[0].label1.get_fontproperties()
    renderer = ax.figure.canvas.get_renderer()
    widths = [renderer.get_text_width_height_descent(text, prop, ismath=False)[0] for text in labels if text]
    return max(widths, default=0.0) / ax.figure.dpi


LEGEND_ABOVE = 0.25
"""Height of one row of legend entries above an Axes at font size 8 (:func:`legend_above`) [inch]."""


def legend_above(ax: Any, ncol: int | None = None) -> Any:
    """The legend of ``ax`` in one row just above the Axes, left-aligned and frameless: it covers no data.

    Leave :data:`LEGEND_ABOVE` of room above the Axes (the title lifted by as much, e.g.
    ``set_title(..., pad=LEGEND_PAD)``); ``ncol`` entries a row (default all in one) make as
    many rows as they need, each :data:`LEGEND_ABOVE` high.

    Examples
    --------
    >>> fig, axes = new_figure(size=(4.0, 3.0))
    >>> _ = axes[0, 0].plot([0.0, 1.0], label="a"); _ = axes[0, 0].plot([1.0, 0.0], label="b")
    >>> [t.get_text() for t in legend_above(axes[0, 0]).get_texts()]
    ['a', 'b']
    """
    labels = ax.get_legend_handles_labels()[1]
    return ax.legend(loc=(0.0, 1.0), ncol=ncol or max(1, len(labels)), fontsize=8, frameon=False, borderaxespad=0.0,
                     handlelength=1.6, columnspacing=1.2)


LEGEND_PAD = 20.0
"""Title pad above an Axes with a :func:`legend_above` [points]: the title clears the legend row."""


LOG_MINOR_SUBS = (2.0, 5.0)
"""Minor ticks (and minor grid lines) of a log axis, per decade [-]: 2 and 5 times each power of ten."""


def log_scale(ax: Any, axis: Literal["x", "y"] = "x") -> None:
    """Put an Axes' ``axis`` on a log scale with minor ticks at 2 and 5 of each decade.

    matplotlib's default minor ticks are 2, 3, ..., 9 of each decade, each a tick object
    with its lines and (empty) label laid out on every draw: most of the cost of drawing
    a small log-axis figure. Two a decade still mark the decade's halves for a minor grid.

    Examples
    --------
    >>> fig, axes = new_figure()
    >>> ax = axes[0, 0]; _ = ax.plot([1e-4, 1e-1], [1.0, 2.0]); log_scale(ax)
    >>> ax.get_xscale(), [round(float(t), 5) for t in ax.xaxis.get_minorticklocs() if 1e-3 < t < 1e-2]
    ('log', [0.002, 0.005])
    """
    from matplotlib.ticker import LogLocator, NullFormatter

    target = ax.xaxis if axis == "x" else ax.yaxis
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    target.set_minor_locator(LogLocator(subs=LOG_MINOR_SUBS))
    target.set_minor_formatter(NullFormatter())


def plain_ticks(axis: Any, nbins: int = 3) -> None:
    """Give an axis at most ``nbins + 1`` round ticks labelled with plain decimals, no offset.

    matplotlib's default on a narrow range (a spread of 1e-5 about 0.9) is many ticks of
    eight digits each, which run into each other, or an offset text (``+1.031``) the reader
    has to add. Here each label is the whole value in the axis' own unit with as many
    decimals as the tick step needs, so neighbouring labels differ.

    Parameters
    ----------
    axis : matplotlib Axis
        E.g. ``ax.xaxis``.
    nbins : int
        Most intervals between ticks [-].

    Examples
    --------
    >>> fig, axes = new_figure()
    >>> ax = axes[0, 0]; _ = ax.plot([0.90557, 0.90570], [0.0, 1.0]); plain_ticks(ax.xaxis)
    >>> fig.canvas.draw(); [t.get_text() for t in ax.get_xticklabels()][:2]
    ['0.90555', '0.90560']
    >>> _ = ax.set_xlim(0.89998e-6, 0.90002e-6); fig.canvas.draw(); [t.get_text() for t in ax.get_xticklabels()][:2]
    ['8.9998e-07', '9.0000e-07']
    """
    from matplotlib.ticker import Formatter, MaxNLocator

    class PlainDecimals(Formatter):
        decimals = 0

        decimals = 0
        significant = 0  # digits of a tiny value's scientific form (0: decimals)

        def set_locs(self, locs: Any) -> None:
            super().set_locs(locs)
            values = np.asarray(locs, dtype=float)
            steps = np.diff(values)
            step = float(np.min(np.abs(steps))) if len(steps) else 0.0
            # the decimals of the step (0.25: two), so that neighbouring ticks read differently
            exact = (d for d in range(16) if abs(step * 10**d - round(step * 10**d)) < 1e-6 * step * 10**d)
            self.decimals = next(exact, 0) if step > 0 and np.isfinite(step) else 0
            largest = float(np.max(np.abs(values))) if len(values) else 0.0
            # values below 1e-3 with many decimals read shorter in scientific form (8.9999e-07)
            self.significant = (self.decimals + int(np.floor(np.log10(largest))) + 1
                                if self.decimals > 5 and 0.0 < largest < 1e-3 else 0)

        def __call__(self, x: float, pos: int | None = None) -> str:
            if self.significant and x != 0.0:
                return f"{x:.{max(self.significant - 1, 0)}e}"
            text = f"{x:.{self.decimals}f}"
            return "0" if float(text) == 0.0 else text

    axis.set_major_locator(MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10]))
    axis.set_major_formatter(PlainDecimals())


def symlog_scale(ax: Any, linthresh: float, largest: float, axis: Literal["x", "y"] = "y",
                 most: int = 5) -> list[float]:
    """A symmetric-log axis with ticks at 0 and at plus and minus whole decades, in plain numbers.

    matplotlib's default puts ticks inside the linear range (``10^-2`` just beside ``0`` and
    ``-10^-2``), whose labels run into each other. Here the decades start at the first one
    above ``linthresh``; with more than ``most`` decades a side, every other one is labelled.

    Parameters
    ----------
    ax : matplotlib Axes
    linthresh : float
        Half-width of the linear range around 0 (data units), > 0.
    largest : float
        Largest magnitude shown (data units).
    axis : {"x", "y"}
    most : int
        Most labelled decades a side [-].

    Returns
    -------
    list of float
        The ticks.

    Examples
    --------
    >>> fig, axes = new_figure()
    >>> symlog_scale(axes[0, 0], 0.05, 120.0)
    [-100.0, -10.0, -1.0, -0.1, 0.0, 0.1, 1.0, 10.0, 100.0]
    """
    (ax.set_xscale if axis == "x" else ax.set_yscale)("symlog", linthresh=linthresh, linscale=1.0)
    first = int(np.floor(np.log10(linthresh))) + 1
    last = max(first, int(np.floor(np.log10(max(largest, linthresh)))))
    every = 1 if last - first + 1 <= most else 2
    decades = [10.0 ** k for k in range(last, first - 1, -every)][::-1]
    ticks = [-d for d in decades[::-1]] + [0.0] + decades
    target = ax.xaxis if axis == "x" else ax.yaxis
    from matplotlib.ticker import FixedLocator, NullLocator

    target.set_major_locator(FixedLocator(ticks))
    target.set_minor_locator(NullLocator())
    target.set_major_formatter(lambda x, pos: f"{x:g}")
    return [round(t, 12) for t in ticks]


def pin_titles(axes: Any) -> None:
    """Keep each Axes' centre title at its default place above the Axes, unmeasured.

    matplotlib otherwise measures every tick label of an Axes on each draw, to lift a title
    above labels on the top side (a third of drawing a grid of small plots); the figures
    here have their tick labels at the bottom, so the title stays where it is drawn anyway.
    Titles set later are measured again. Call it after the titles are set.

    Parameters
    ----------
    axes : Axes or array of Axes

    Examples
    --------
    >>> fig, axes = new_figure(1, 2)
    >>> _ = axes[0, 0].set_title("left"); pin_titles(axes)
    >>> axes[0, 0].get_title(), axes[0, 0].title.get_position()
    ('left', (0.5, 1.0))
    """
    for ax in np.asarray(axes, dtype=object).flat:
        if ax.get_title():
            ax.set_title(ax.get_title(), y=1.0)


def axes_figure(ax: Any, nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (9.0, 5.0), *,
                need: int = 1, panels: str = "") -> tuple[Figure, Any]:
    """``(figure, axes array)`` of a given Axes (or sequence of Axes), or of a new figure when ``ax`` is None.

    ``need``: how many axes the drawing fills; fewer given ones are refused (InputError naming
    ``panels``, what they hold) rather than failing with an IndexError halfway through a drawing.

    Examples
    --------
    >>> fig, axes = axes_figure(None, 3, 1)
    >>> axes.shape, axes_figure(axes[0, 0])[1].shape, axes_figure(list(axes[:, 0]))[0] is fig
    ((3, 1), (1, 1), True)
    >>> axes_figure(axes[0, 0], need=3, panels="magnitude, phase, coherence")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: plot: this figure draws 3 panels (magnitude, phase, coherence); give a sequence of 3 ...
    """
    if ax is None:
        return new_figure(nrows, ncols, size)
    axes = np.array(ax if isinstance(ax, (list, tuple, np.ndarray)) else [ax], dtype=object)
    axes = axes.reshape(-1, 1) if axes.ndim == 1 else axes
    if axes.size < need:
        from ident.errors import InputError

        raise InputError(f"plot: this figure draws {need} panels ({panels}); give a sequence of {need} matplotlib "
                         f"Axes, or no ax for a new figure (got {axes.size})")
    if need > 1 and axes.shape[1] > 1:
        axes = axes.reshape(-1, 1)  # a grid of given axes serves the panels in reading order
    return axes.flat[0].figure, axes


def single_axes(ax: Any, panel: str) -> Any:
    """The one matplotlib Axes a drawing of one panel goes into: ``ax`` itself, or the only Axes
    of a sequence of one; anything else is refused in one line naming the panel.

    Examples
    --------
    >>> fig, axes = new_figure(2, 1)
    >>> single_axes(axes[0, 0], "the map") is axes[0, 0], single_axes([axes[1, 0]], "the map") is axes[1, 0]
    (True, True)
    >>> single_axes(axes, "the map")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: plot(ax): this result draws one panel (the map) into a given Axes; got 2 of them ...
    """
    if hasattr(ax, "plot"):
        return ax
    items = list(np.asarray(ax, dtype=object).flat) if isinstance(ax, (list, tuple, np.ndarray)) else []
    if len(items) == 1 and hasattr(items[0], "plot"):
        return items[0]
    from ident.errors import InputError

    raise InputError(f"plot(ax): this result draws one panel ({panel}) into a given Axes; got "
                     f"{len(items) if items else type(ax).__name__} of them (give one matplotlib Axes, or none "
                     "for the whole figure)")


SCREEN_DPI = 200
"""Resolution [dots per inch] whose pixel columns the decimated lines resolve (above the saving dpi)."""


DECIMATION_CHUNK = 1 << 15
"""Samples of one chunk of :func:`column_extremes` (whole runs; a chunk's values stay in the cache)."""

Values = Callable[[Any], NDArray[np.float64]]
"""The drawn quantity at a slice or at an index array of the samples (e.g. ``lambda k: v[k]``)."""


def column_extremes(n: int, run: int, values: Values) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index of the smallest and of the largest sample of each run of ``run`` samples.

    The values are asked for chunk by chunk (whole runs of about :data:`DECIMATION_CHUNK`
    samples), so a quantity computed from the record (a radial error, a difference) never
    exists at its full length. The last run is shorter when ``run`` does not divide ``n``.
    Ties go to the first sample, as ``argmin`` and ``argmax`` have them.

    Parameters
    ----------
    n : int
        Samples [-].
    run : int
        Samples of a run (one pixel column) [-], at least 1.
    values : callable
        ``values(slice(lo, hi))`` gives samples ``lo`` to ``hi - 1`` of the drawn quantity.

    Returns
    -------
    lowest, highest : ndarray of int, shape (ceil(n / run),)
        The sample of each run's minimum and of its maximum.

    Examples
    --------
    >>> v = np.array([3.0, 1.0, 2.0, 5.0, 4.0, 0.0, 9.0])
    >>> lowest, highest = column_extremes(len(v), 3, lambda k: v[k])
    >>> lowest.tolist(), highest.tolist()
    ([1, 5, 6], [0, 3, 6])
    """
    full = n // run
    count = full + (full * run < n)
    lowest, highest = np.empty(count, dtype=np.intp), np.empty(count, dtype=np.intp)
    per = max(1, DECIMATION_CHUNK // run)
    for first in range(0, full, per):
        last = min(full, first + per)
        block = np.asarray(values(slice(first * run, last * run))).reshape(last - first, run)
        start = np.arange(first, last) * run
        lowest[first:last] = start + block.argmin(axis=1)
        highest[first:last] = start + block.argmax(axis=1)
    if count > full:
        tail = np.asarray(values(slice(full * run, n)))
        lowest[full], highest[full] = full * run + int(tail.argmin()), full * run + int(tail.argmax())
    return lowest, highest


def coarser_extremes(lowest: NDArray[np.intp], highest: NDArray[np.intp], factor: int,
                     values: Values) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The extremes of runs ``factor`` times as long from those of :func:`column_extremes`.

    Each longer run is ``factor`` consecutive runs; its minimum is the smallest of their
    minima (the first of equal ones), so the result is that of :func:`column_extremes` with
    ``factor * run`` samples a run, from ``2 * len(lowest)`` values instead of the record.

    Examples
    --------
    >>> v = np.array([3.0, 1.0, 2.0, 5.0, 4.0, 0.0, 9.0])
    >>> fine = column_extremes(len(v), 2, lambda k: v[k])
    >>> [i.tolist() for i in coarser_extremes(*fine, 2, lambda k: v[k])]
    [[1, 5], [3, 6]]
    >>> [i.tolist() for i in column_extremes(len(v), 4, lambda k: v[k])]
    [[1, 5], [3, 6]]
    """
    picked = []
    for index, pick in ((lowest, np.argmin), (highest, np.argmax)):
        m = len(index)
        full = m // factor
        at = np.asarray(values(index))
        out = np.empty(full + (full * factor < m), dtype=np.intp)
        out[:full] = index[:full * factor].reshape(full, factor)[
            np.arange(full), pick(at[:full * factor].reshape(full, factor), axis=1)]
        if len(out) > full:
            out[full] = index[full * factor + int(pick(at[full * factor:]))]
        picked.append(out)
    return picked[0], picked[1]


def minmax_run(n: int, columns: int) -> int:
    """Samples of one run of :func:`minmax_indices` for ``n`` samples over ``columns`` pixel columns.

    Examples
    --------
    >>> minmax_run(1000, 10), minmax_run(1001, 10)
    (100, 101)
    """
    return -(-n // columns)


def drawn_indices(n: int, lowest: NDArray[np.intp], highest: NDArray[np.intp]) -> NDArray[np.intp]:
    """The samples a decimated line goes through, in time order: the first, the last and every extreme."""
    return np.unique(np.concatenate([[0, n - 1], lowest, highest]))


def minmax_indices(values: NDArray[np.float64], columns: int) -> NDArray[np.intp]:
    """Indices of the smallest and largest value in each of ``columns`` equal runs of samples.

    A line through these points, in time order, covers the same pixels as the full line
    when each run falls in one pixel column: every peak stays, at most ``2 * columns + 2``
    points are drawn. Fewer samples than that come back whole.

    Parameters
    ----------
    values : ndarray, shape (n,)
        The drawn quantity (its extremes are kept).
    columns : int
        Number of runs (pixel columns of the drawing) [-].

    Returns
    -------
    ndarray of int
        Increasing indices into ``values``, the first and last sample included.

    Examples
    --------
    >>> v = np.zeros(1000); v[437] = 5.0; v[438] = -2.0
    >>> idx = minmax_indices(v, 10)
    >>> len(idx) <= 22, 437 in idx, 438 in idx, int(idx[0]), int(idx[-1])
    (True, True, True, 0, 999)
    """
    n = len(values)
    if n <= 2 * columns + 2:
        return np.arange(n)
    # The runs as views of the samples (no copy), a chunk at a time.
    return drawn_indices(n, *column_extremes(n, minmax_run(n, columns), lambda k: values[k]))


def pixel_columns(ax: Any) -> int:
    """Pixel columns of an Axes at :data:`SCREEN_DPI` (its width in the figure, before layout)."""
    return max(1, int(np.ceil(ax.get_position(original=True).width * ax.figure.get_figwidth() * SCREEN_DPI)))


def plot_columns(ax: Any, x: NDArray[np.float64], y: NDArray[np.float64], *args: Any,
                 columns: int | None = None, **kwargs: Any) -> list[Any]:
    """Draw ``y`` against an increasing ``x`` through the extremes of each pixel column.

    The line covers the same pixels as the line through every sample (each glitch peak
    stays), with at most ``2 * columns + 2`` points (:func:`minmax_indices`).

    Parameters
    ----------
    ax : matplotlib Axes
    x, y : ndarray, shape (n,)
        Abscissa (increasing, e.g. time [s]) and the drawn quantity.
    *args, **kwargs
        Format string and line properties, as for ``Axes.plot``.
    columns : int, optional
        Pixel columns the line spans (default: the Axes' width at :data:`SCREEN_DPI`).

    Returns
    -------
    list of Line2D

    Examples
    --------
    >>> fig, axes = new_figure()
    >>> t = np.arange(100_000) * 1e-4; y = np.sin(t); y[54_321] = 9.0
    >>> line, = plot_columns(axes[0, 0], t, y, lw=0.6)
    >>> len(line.get_xdata()) < 5000, float(line.get_ydata().max())
    (True, 9.0)
    """
    keep = minmax_indices(np.asarray(y), columns if columns is not None else pixel_columns(ax))
    return list(ax.plot(np.asarray(x)[keep], np.asarray(y)[keep], *args, **kwargs))
