"""Drawing of validation results (matplotlib imported lazily; no pyplot state).

The functions draw only what a result carries: responses, metrics and the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ident.plotting import (
    SCREEN_DPI,
    Values,
    coarser_extremes,
    column_extremes,
    drawn_indices,
    inch_margins,
    minmax_indices,
    minmax_run,
    new_figure,
    pixel_columns,
    plain_ticks,
)
from ident.units import unit_system
from ident.validation.metrics import contour_error
from ident.validation.scenario import reversal_axes
from ident.validation.sweep import LOST_TRACK_FRACTION, lost_track

__all__ = ["SCREEN_DPI", "ErrorColumns", "drawn_error", "error_columns", "error_name", "glitch_bars",
           "legend_below", "magnified_contour", "minmax_indices", "pixel_columns", "plain_log_labels",
           "plot_contour", "plot_monte_carlo", "plot_revolution_glitches", "plot_sweep", "plot_validation"]

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ident.validation.monte_carlo import MonteCarloResult
    from ident.validation.run import RevolutionGlitches
    from ident.validation.scenario import ValidationResult
    from ident.validation.sweep import SweepResult


def magnified_contour(x: NDArray[np.float64], y: NDArray[np.float64], radius: float,
                      gain: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points of the path with the radial error multiplied by ``gain`` (for plotting).

    Parameters
    ----------
    x, y : ndarray
        Path [m].
    radius : float
        Circle radius [m].
    gain : float
        Magnification of the radial error [-].

    Examples
    --------
    >>> xm, ym = magnified_contour(np.array([0.0301]), np.array([0.0]), 0.03, 100.0)
    >>> round(float(xm[0]), 4)
    0.04
    """
    angle = np.arctan2(y, x)
    rho = radius + gain * contour_error(x, y, radius)
    return rho * np.cos(angle), rho * np.sin(angle)


def plain_log_labels(axis: Any) -> None:
    """Label a log axis with plain numbers (``%g``: 0.01, 1, 100, 2e+05), not math text.

    The ticks labelled are those of matplotlib's own log labels (minor ticks only when the
    axis spans about a decade or less); only the text differs.
    """
    from matplotlib.ticker import LogFormatter

    class PlainLogFormatter(LogFormatter):
        def __call__(self, x: float, pos: int | None = None) -> str:
            return f"{x:g}" if super().__call__(x, pos) else ""

    axis.set_major_formatter(PlainLogFormatter())
    axis.set_minor_formatter(PlainLogFormatter())


def _log_scale_possible(values: NDArray[np.float64]) -> bool:
    """A log axis needs positive finite values."""
    return bool(values.size) and bool(np.all(np.isfinite(values))) and bool(np.all(values > 0))


def drawn_error(result: ValidationResult, label: str) -> Values:
    """The drawn error of a run over the evaluation window [m], at a slice or an index array of it.

    The contour error of a circle (:func:`~ident.validation.metrics.contour_error`, the
    metrics' numbers), else the x axis' tracking error. Each call computes the samples it is
    given: the same numbers for a sample whichever slice it comes in.
    """
    ref = result.scenario.reference
    first = int(np.searchsorted(ref.t, ref.evaluate_from))
    run = result.runs[label]
    if ref.kind == "circle":
        x, y, radius = run.x.position[first:], run.y.position[first:], ref.radius

        return lambda k: contour_error(x[k], y[k], radius)
    reference, position = run.x.reference[first:], run.x.position[first:]
    return lambda k: reference[k] - position[k]


@dataclass(frozen=True)
class ErrorColumns:
    """The samples of a run's drawn error that a decimated line goes through, at two widths.

    Attributes
    ----------
    fine, coarse : ndarray of int
        Increasing indices into the evaluation window: the first and last sample and the
        smallest and largest error of each run of ``run`` samples (``fine``) and of
        ``factor * run`` samples (``coarse``).
    error : callable
        :func:`drawn_error` of the run (the values at those indices).
    """

    fine: NDArray[np.intp]
    coarse: NDArray[np.intp]
    error: Values


def error_columns(result: ValidationResult, columns: int, factor: int) -> dict[str, ErrorColumns]:
    """Each run's drawn error decimated to ``columns`` runs of samples and to runs ``factor`` times
    as long (the contour's pixel columns and the error panel's), in one pass over the record.

    Every run of samples keeps its extremes (:func:`~ident.plotting.column_extremes`); the
    coarse ones come from the fine ones (:func:`~ident.plotting.coarser_extremes`), so the
    error is computed once a sample, in cache-sized chunks, never as an array of the record.
    """
    ref = result.scenario.reference
    n = len(ref.t) - int(np.searchsorted(ref.t, ref.evaluate_from))
    out = {}
    for label in result.runs:
        error = drawn_error(result, label)
        if n <= 2 * columns + 2:
            whole = np.arange(n)
            out[label] = ErrorColumns(whole, minmax_indices(error(whole), max(1, columns // factor)), error)
            continue
        fine = column_extremes(n, minmax_run(n, columns), error)
        out[label] = ErrorColumns(drawn_indices(n, *fine), drawn_indices(n, *coarser_extremes(*fine, factor, error)),
                                  error)
    return out


def error_name(result: ValidationResult) -> str:
    """What the drawn error of a result is: ``contour error`` of a circle, else ``x tracking error``."""
    return "contour error" if result.scenario.reference.kind == "circle" else "x tracking error"


def plot_contour(result: ValidationResult, ax: Any, columns: dict[str, ErrorColumns] | None = None,
                 legend: bool = True) -> None:
    """The contour (radial error magnified) of every run; for another reference, the x
    tracking error against the x reference position (where along the stroke it errs).

    ``columns`` are the runs' :func:`error_columns` when the caller has them already (their
    ``fine`` level at four points per pixel column of ``ax``). ``legend``: label the runs in
    ``ax`` (a figure with a legend of its own leaves it out).
    """
    ref = result.scenario.reference
    first = int(np.searchsorted(ref.t, ref.evaluate_from))
    peaks = [run.metrics.contour_max for run in result.runs.values()]
    peak = max((p for p in peaks if np.isfinite(p)), default=0.0) or 1e-9
    gain = 0.2 * ref.radius / peak if ref.kind == "circle" else 1.0
    # Along the path, the extremes of the error in runs of samples: a few per pixel of the
    # circumference (of the time axis otherwise), every glitch peak kept.
    u = result.display_units
    fine = 4 * pixel_columns(ax)
    columns = columns if columns is not None else error_columns(result, fine, 1)
    for label, run in result.runs.items():
        keep = columns[label].fine
        if ref.kind == "circle":
            x, y = run.x.position[first:], run.y.position[first:]
            xm, ym = magnified_contour(x[keep], y[keep], ref.radius, gain)
            ax.plot(xm * 1e3, ym * 1e3, lw=0.9, label=label)
        else:
            ax.plot(run.x.reference[first:][keep] * 1e3, columns[label].error(keep) * 1e6, lw=0.9, label=label)
    if ref.kind == "circle":
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(ref.radius * 1e3 * np.cos(th), ref.radius * 1e3 * np.sin(th), "k:", lw=0.8, label="reference")
        ax.set(aspect="equal", xlabel=f"x [{u['large']}]", ylabel=f"y [{u['large']}]",
               title=f"contour, radial error x{gain:,.0f} (peak {peak * 1e6:.2f} {u['small']})")
    else:
        ax.set(xlabel=f"x reference [{u['large']}]", ylabel=f"x tracking error [{u['small']}]",
               title="x tracking error against position")
    if legend:
        ax.legend(fontsize=7, loc="best")


def glitch_bars(ax: Any, x: NDArray[np.floating], heights: NDArray[np.floating], width: float, color: str,
                label: str) -> Any:
    """Bars of ``heights`` centred on ``x`` (``width`` wide) as one collection, drawn in one call.

    What ``Axes.bar`` shows (bars from zero, the y axis sticky at zero, no edges), without an
    artist per bar: drawing, the limits and the legend's placement cost about the same for
    four bars or four hundred. Bars of a non-finite height are left out.

    Parameters
    ----------
    ax : matplotlib Axes
    x, heights : ndarray, shape (n,)
        Bar centres and heights (data units).
    width : float
        Bar width (data units).
    color : str
        Face colour (e.g. ``"C0"``).
    label : str
        Legend label.

    Returns
    -------
    matplotlib.collections.PolyCollection

    Examples
    --------
    >>> from ident.plotting import new_figure
    >>> fig, axes = new_figure()
    >>> bars = glitch_bars(axes[0, 0], np.arange(3.0), np.array([1.0, np.nan, 2.0]), 0.8, "C0", "pid")
    >>> len(bars.get_paths()), float(axes[0, 0].get_ylim()[0])
    (2, 0.0)
    """
    from matplotlib.collections import PolyCollection

    ok = np.isfinite(heights)
    left, right, top = x[ok] - width / 2, x[ok] + width / 2, heights[ok]
    zero = np.zeros_like(top)
    # Each bar's outline: straight sides on a linear and on a log axis (zero lies below a log axis).
    verts = np.stack([np.stack([left, zero], -1), np.stack([left, top], -1), np.stack([right, top], -1),
                      np.stack([right, zero], -1)], axis=1)
    bars = PolyCollection(list(verts), facecolors=color, edgecolors="none", linewidths=0.0, label=label)
    bars.sticky_edges.y.append(0.0)
    return ax.add_collection(bars)


OVERVIEW_MARGINS = {"left": 0.065, "right": 0.985, "bottom": 0.06, "top": 0.965, "wspace": 0.2, "hspace": 0.2}
"""Subplot margins of the overview figure (fractions of its 12 x 9 inch), before the room of its legend."""

LEGEND_COLUMNS = 8
"""Most entries in one row of a legend below the axes (:func:`legend_below`)."""

LEGEND_ROW = 0.22
"""Height of one row of a legend below the axes at font size 8 [inch]."""


def legend_below(fig: Figure, handles: list[Any], labels: list[str], bottom: float,
                 columns: int = LEGEND_COLUMNS) -> float:
    """One legend for the whole figure in rows under its axes, clear of every bar and line.

    Parameters
    ----------
    fig : Figure
    handles, labels : list
        The entries (e.g. ``ax.get_legend_handles_labels()`` of one panel).
    bottom : float
        Room below the axes without the legend [inch] (tick labels and the x label).
    columns : int
        Most entries a row [-].

    Returns
    -------
    float
        The room below the axes with the legend [inch]: pass it to the figure's margins.
    """
    rows = -(-len(labels) // columns)
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), columns),
               fontsize=8, frameon=False, handlelength=1.6, columnspacing=1.2, borderaxespad=0.2)
    return bottom + rows * LEGEND_ROW + 0.05


def plot_validation(result: ValidationResult) -> Figure:
    """Four panels: contour (error magnified), contour error against time with the reversals,
    motor force of the x axis at its first reversal (of the y axis at its reversal when the x
    axis has none, :func:`~ident.validation.scenario.reversal_axes`), glitch height of each run
    at each reversal; the runs named in one legend below them. For a reference other than a
    circle the error is the x tracking error, and the first panel shows it against the x
    reference position."""
    ref = result.scenario.reference
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # Fixed margins instead of the constrained layout: that layout measures every text of the
    # figure twice, most of the cost of saving it; the panels' texts are short and fit.
    size = (12.0, 9.0)
    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    # One legend below the panels for every run (the same colours in each panel), so none
    # covers a bar or a line however many runs there are; its rows are known before drawing.
    entries = len(result.runs) + (ref.kind == "circle")
    rows = -(-entries // LEGEND_COLUMNS)
    margins = {**OVERVIEW_MARGINS, "bottom": OVERVIEW_MARGINS["bottom"] + (rows * LEGEND_ROW + 0.05) / size[1]}
    axes = fig.subplots(2, 2, squeeze=False, gridspec_kw=margins)
    ax_c, ax_e, ax_u, ax_g = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    # The error in one pass: four points per pixel column of the contour, one of the error panel.
    fine = 4 * pixel_columns(ax_c)
    columns = error_columns(result, fine, max(1, fine // pixel_columns(ax_e)))
    plot_contour(result, ax_c, columns, legend=False)
    # Lines drawn through the extremes of each pixel column (min/max decimation): the look
    # of every sample, every glitch peak kept, a few thousand points a line.
    first = int(np.searchsorted(ref.t, ref.evaluate_from))
    # The control panel zooms on the x axis' first reversal; on the reversal of the y axis, and on
    # its force, when the x axis has none in the run (a circle of one quarter revolution).
    owners = reversal_axes(ref)
    zoom = owners.index("x") if "x" in owners else 0
    t_zoom, zoom_axis = ref.reversals[zoom], owners[zoom]
    lo, hi = np.searchsorted(ref.t, t_zoom - 0.2, side="right"), np.searchsorted(ref.t, t_zoom + 0.3)
    columns_u = pixel_columns(ax_u)
    for label, run in result.runs.items():
        keep = columns[label].coarse
        ax_e.plot(ref.t[first:][keep], columns[label].error(keep) * 1e6, lw=0.8, label=label)
        # Chattering runs go to the back, translucent, so the smooth ones stay visible.
        loud = run.metrics.chattering > 1.0
        force = (run.x if zoom_axis == "x" else run.y).motor_force[lo:hi]
        keep = minmax_indices(force, columns_u)
        ax_u.plot(ref.t[lo:hi][keep], force[keep], lw=0.6, label=label, alpha=0.3 if loud else 0.9,
                  zorder=1 if loud else 2)
    # One collection for all reversal lines (full height), so the legend's placement stays cheap.
    ax_e.vlines(ref.reversals, 0.0, 1.0, transform=ax_e.get_xaxis_transform(), colors="0.6", lw=0.6, ls="--")
    u = result.display_units
    effort = f"motor {unit_system(result.axis).force_name}"
    name = error_name(result)
    ax_e.set(xlabel="time [s]", ylabel=f"{name} [{u['small']}]", title=f"{name} (reversals dashed)")
    ax_u.set(xlabel="time [s]", ylabel=f"{effort} {zoom_axis} [{u['force']}]",
             title=f"control signal, {zoom_axis} axis, at its reversal ({t_zoom:.1f} s)")
    labels = list(result.runs)
    n = len(ref.reversals)
    width = 0.8 / max(len(labels), 1)
    heights = np.array([result.runs[label].metrics.glitches for label in labels], dtype=float) * 1e6
    for j, label in enumerate(labels):
        glitch_bars(ax_g, np.arange(n) + j * width, heights[j], width, f"C{j}", label)
    # At most eight labelled reversals: more would overlap and cost the drawing its time.
    every = max(1, -(-n // 8))
    ax_g.set_xticks(np.arange(0, n, every) + 0.4 - width / 2, [f"{t:.1f} s" for t in ref.reversals[::every]])
    ax_g.set(ylabel=f"glitch height [{u['small']}]", title="glitch height at each reversal")
    # Bars from 0 on a linear axis, so that their lengths compare; a log axis only where the runs
    # differ tenfold or more, from the decade below half the smallest (no bar shorter than a third
    # of a decade).
    if _log_scale_possible(heights) and heights.max() >= 10.0 * heights.min():
        ax_g.set_yscale("log")
        ax_g.set_ylim(10.0 ** math.floor(math.log10(0.5 * float(heights.min()))), None)
        ax_g.set_title("glitch height at each reversal (log scale)")
        # Plain numbers (0.1, 1, 10): the default labels are math text, whose first use costs
        # the drawing a parser.
        plain_log_labels(ax_g.yaxis)
    else:
        ax_g.set_ylim(0.0, None)
    handles, names = ax_c.get_legend_handles_labels()
    legend_below(fig, handles, names, OVERVIEW_MARGINS["bottom"] * size[1])
    return fig


SWEEP_PANELS = (("glitch_mean", 1e6, "glitch mean [{small}]"), ("rms_error", 1e6, "RMS error [{small}]"),
                ("chattering", 1.0, "chattering [{force}]"))
"""Panels of the sweep figure: metric, scale to the display unit, label (units from ``display_units``)."""

LOG_SPAN = 20.0
"""Ratio of the largest to the smallest positive value above which a sweep axis is logarithmic [-]."""


def plot_sweep(result: SweepResult) -> Figure:
    """Glitch mean, RMS error and chattering against the swept gain.

    An axis whose values span more than :data:`LOG_SPAN` is logarithmic, so the useful runs
    do not sit on the zero line under a failed one. Runs that lost the track
    (:func:`lost_track`) are drawn as red crosses; a diverged run (no finite value) as a
    red dashed line at its gain.
    """
    from ident.plotting import log_scale

    values = np.asarray(result.values, dtype=float)
    lost = lost_track(result)
    diverged = any(not np.all(np.isfinite(result.metric(name))) for name, _, _ in SWEEP_PANELS)
    # Fixed margins (no layout engine): three axis labels, short tick labels; a legend, when there is
    # one, in a row below the panels, where it covers no point and no tick label.
    bottom = 0.55 + (LEGEND_ROW + 0.05 if lost.any() or diverged else 0.0)
    size = (13.0, 4.0 + bottom - 0.55)
    fig, axes = new_figure(1, 3, size=size,
                           margins=inch_margins(size, 1, 3, left=0.8, right=0.2, top=0.45, wgap=0.9, bottom=bottom))
    units = result.result.display_units
    for ax, (name, scale, ylabel) in zip(axes[0], SWEEP_PANELS):
        y = result.metric(name) * scale
        finite = np.isfinite(y)
        ax.plot(values[finite], y[finite], "o-", color="C0", label="run")
        bad = lost & finite
        if bad.any():
            ax.plot(values[bad], y[bad], "x", color="C3", ms=9, mew=2,
                    label=f"lost the track (peak error > {100 * LOST_TRACK_FRACTION:.0f} % of the move's half span)")
        if (~finite).any():
            ax.vlines(values[~finite], 0.0, 1.0, transform=ax.get_xaxis_transform(), colors="C3", lw=1.0,
                      ls="--", label="diverged")
        ax.set(xlabel=f"{result.parameter} [{result.unit}]", ylabel=ylabel.format(**units))
        if _log_scale_possible(values) and values.max() / values.min() > LOG_SPAN:
            log_scale(ax, "x")
        shown = y[finite]
        if _log_scale_possible(shown) and shown.max() / shown.min() > LOG_SPAN:
            log_scale(ax, "y")
            plain_log_labels(ax.yaxis)
    if lost.any() or diverged:
        entries: dict[str, Any] = {}
        for ax in axes[0]:
            for handle, label in zip(*ax.get_legend_handles_labels()):
                entries.setdefault(label, handle)
        legend_below(fig, list(entries.values()), list(entries), 0.55)
    fig.suptitle(f"sweep of {result.parameter}: {len(values)} runs"
                 + (f", {int(lost.sum())} lost the track" if lost.any() else ""))
    return fig


def plot_monte_carlo(result: MonteCarloResult, ax: Any = None) -> Any:
    """Distributions of the metrics over the drawn plants.

    Parameters
    ----------
    result : MonteCarloResult
    ax : matplotlib Axes, optional
        Draw the mean glitch of every run relative to its median [%] (one box per run)
        into these axes. Without it, a new figure: one row per run, one histogram per
        metric, with its p50 (solid) and p95 (dashed); each x axis has three or four ticks
        labelled in the metric's unit (a spread of parts per million stays readable), each y
        axis (counts of plants) whole-number ticks.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.ticker import MaxNLocator

    from ident.units import render_unit
    from ident.validation.monte_carlo import METRICS

    if ax is not None:
        labels = list(result.values)
        rel = [100.0 * (v / np.median(v) - 1.0) for v in
               (result.values[label]["glitch_mean"][np.isfinite(result.values[label]["glitch_mean"])]
                for label in labels)]
        ax.boxplot(rel, whis=(5, 95))
        ax.set_xticks(range(1, len(labels) + 1), labels)
        ax.set_ylabel("mean glitch / its median - 1 [%]")
        ax.set_title(f"Monte Carlo over {result.n} plants (whiskers: p5, p95)")
        return ax.figure
    rows = max(1, len(result.values))
    size = (12.0, 2.6 * rows + 0.6)
    # Fixed margins (no layout engine measuring every text twice): the tick labels are
    # plain and few, the row labels on the left.
    fig, axes = new_figure(rows, len(METRICS), size=size,
                           margins=inch_margins(size, rows, len(METRICS), left=0.8, right=0.35, top=0.45, wgap=0.9,
                                                  hgap=0.65))
    # The sweep figure's words and units (um and N; urad and N m on a rotary axis).
    units = {"small": render_unit("um", result.axis), "force": render_unit("N", result.axis)}
    words = {name: (scale, text.format(**units)) for name, scale, text in SWEEP_PANELS}
    for i, (label, metrics) in enumerate(result.values.items()):
        for axis, name in zip(axes[i], METRICS):
            scale, xlabel = words[name]
            v = metrics[name][np.isfinite(metrics[name])] * scale
            if len(v):
                axis.hist(v, bins=min(40, max(5, len(v) // 5)), color=f"C{i}", alpha=0.7)
                axis.axvline(float(np.percentile(v, 50)), color="k", linewidth=1)
                axis.axvline(float(np.percentile(v, 95)), color="k", linestyle="--", linewidth=1)
            plain_ticks(axis.xaxis)
            axis.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts of plants: whole numbers
            axis.set_xlabel(xlabel)
            axis.set_ylabel(f"{label}: plants")
    fig.suptitle(f"Monte Carlo over {result.n} plants ({result.rejected} draws rejected; solid p50, dashed p95)")
    return fig


LABELLED_REVOLUTIONS = 12
"""Most revolutions of the glitch-per-revolution figure that get a tick each."""


def plot_revolution_glitches(glitches: RevolutionGlitches, ax: Any = None) -> Any:
    """The mean glitch of each run against the revolution (into ``ax``, or a new figure).

    On a new figure the runs are named in a legend below the axes (:func:`legend_below`),
    where it covers no line however many runs there are.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ident.plotting import axes_figure

    width, height, bottom = 6.0, 4.0, 0.5
    rows = -(-len(glitches.runs) // 4) if ax is None else 0
    size = (width, height + rows * LEGEND_ROW)
    # Fixed margins on a new figure: the constrained layout would measure every text twice,
    # most of the cost of saving a figure this small.
    fig, axes = axes_figure(ax) if ax is not None else new_figure(
        size=size, margins=inch_margins(size, 1, 1, bottom=bottom + (rows * LEGEND_ROW + 0.05 if rows else 0.0),
                                        top=0.15, right=0.2))
    target = axes[0, 0]
    for label, values in glitches.runs.items():
        target.plot(range(1, len(values) + 1), [v * 1e6 for v in values], "o-", label=label)
    target.set(xlabel="revolution", ylabel=f"mean glitch [{glitches.unit}]", ylim=(0.0, None))
    if glitches.revolutions <= LABELLED_REVOLUTIONS:
        target.set_xticks(range(1, glitches.revolutions + 1))
    else:  # whole revolutions, a few labels (each costs the drawing a tick)
        from matplotlib.ticker import MaxNLocator

        target.xaxis.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))
    if glitches.runs:
        if ax is None:
            handles, names = target.get_legend_handles_labels()
            legend_below(fig, handles, names, bottom, columns=4)
        else:
            target.legend()
    return fig
