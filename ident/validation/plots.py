"""Drawing of validation results (matplotlib imported lazily; no pyplot state).

The functions draw only what a result carries: responses, metrics and the reference.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ident.plotting import SCREEN_DPI, minmax_indices, new_figure, pixel_columns

__all__ = ["SCREEN_DPI", "drawn_errors", "magnified_contour", "minmax_indices", "pixel_columns", "plain_log_labels",
           "plot_contour", "plot_sweep", "plot_validation"]

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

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
    rho = radius + gain * (np.hypot(x, y) - radius)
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


def drawn_errors(result: ValidationResult) -> dict[str, NDArray[np.float64]]:
    """Contour error (circle) or x tracking error of each run over the evaluation window [m], for drawing.

    The radius is ``sqrt(x^2 + y^2)`` (a few products a sample; the metrics use the
    overflow-safe ``hypot``, the two differ by rounding, far below a pixel).
    """
    ref = result.scenario.reference
    first = int(np.searchsorted(ref.t, ref.evaluate_from))
    errors = {}
    for label, run in result.runs.items():
        if ref.kind == "circle":
            x, y = run.x.position[first:], run.y.position[first:]
            err = x * x
            err += y * y
            np.sqrt(err, out=err)
            err -= ref.radius
        else:
            err = run.x.error[first:]
        errors[label] = err
    return errors


def plot_contour(result: ValidationResult, ax: Any, errors: dict[str, NDArray[np.float64]] | None = None) -> None:
    """The contour (radial error magnified) of every run, or the position of a non-circle reference.

    ``errors`` are the runs' :func:`drawn_errors` when the caller has them already.
    """
    ref = result.scenario.reference
    first = int(np.searchsorted(ref.t, ref.evaluate_from))
    peaks = [run.metrics.contour_max for run in result.runs.values()]
    peak = max((p for p in peaks if np.isfinite(p)), default=0.0) or 1e-9
    gain = 0.2 * ref.radius / peak if ref.kind == "circle" else 1.0
    # Along the path, the extremes of the radial error (of the position otherwise) in runs
    # of samples: a few per pixel of the circumference, every glitch peak kept.
    u = result.display_units
    columns = 4 * pixel_columns(ax)
    radial = (errors if errors is not None else drawn_errors(result)) if ref.kind == "circle" else {}
    for label, run in result.runs.items():
        x, y = run.x.position[first:], run.y.position[first:]
        if ref.kind == "circle":
            keep = minmax_indices(radial[label], columns)
            xm, ym = magnified_contour(x[keep], y[keep], ref.radius, gain)
            ax.plot(xm * 1e3, ym * 1e3, lw=0.9, label=label)
        else:
            keep = minmax_indices(x, columns)
            ax.plot(ref.t[first:][keep], x[keep] * 1e3, lw=0.9, label=label)
    if ref.kind == "circle":
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(ref.radius * 1e3 * np.cos(th), ref.radius * 1e3 * np.sin(th), "k:", lw=0.8, label="reference")
        ax.set(aspect="equal", xlabel=f"x [{u['large']}]", ylabel=f"y [{u['large']}]",
               title=f"contour, radial error x{gain:,.0f} (peak {peak * 1e6:.2f} {u['small']})")
    else:
        ax.set(xlabel="time [s]", ylabel=f"position [{u['large']}]", title="position")
    ax.legend(fontsize=7, loc="best")


OVERVIEW_MARGINS = {"left": 0.065, "right": 0.985, "bottom": 0.06, "top": 0.965, "wspace": 0.2, "hspace": 0.2}
"""Subplot margins of the overview figure (fractions of its 12 x 9 inch)."""


def plot_validation(result: ValidationResult) -> Figure:
    """Four panels: contour (error magnified), contour error against time with the reversals,
    motor force of the x axis at its reversal, glitch height of each run at each reversal."""
    ref = result.scenario.reference
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # Fixed margins instead of the constrained layout: that layout measures every text of the
    # figure twice, most of the cost of saving it; the panels' texts are short and fit.
    fig = Figure(figsize=(12.0, 9.0))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2, squeeze=False, gridspec_kw=OVERVIEW_MARGINS)
    ax_c, ax_e, ax_u, ax_g = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    errors = drawn_errors(result)
    plot_contour(result, ax_c, errors)
    # Lines drawn through the extremes of each pixel column (min/max decimation): the look
    # of every sample, every glitch peak kept, a few thousand points a line.
    first = int(np.searchsorted(ref.t, ref.evaluate_from))
    # The control panel zooms on the x axis' reversal (odd crossings of the circle: theta = pi).
    t_zoom = ref.reversals[1] if ref.kind == "circle" and len(ref.reversals) > 1 else ref.reversals[0]
    lo, hi = np.searchsorted(ref.t, t_zoom - 0.2, side="right"), np.searchsorted(ref.t, t_zoom + 0.3)
    columns_e, columns_u = pixel_columns(ax_e), pixel_columns(ax_u)
    for label, run in result.runs.items():
        err = errors[label]
        keep = minmax_indices(err, columns_e)
        ax_e.plot(ref.t[first:][keep], err[keep] * 1e6, lw=0.8, label=label)
        # Chattering runs go to the back, translucent, so the smooth ones stay visible.
        loud = run.metrics.chattering > 1.0
        force = run.x.motor_force[lo:hi]
        keep = minmax_indices(force, columns_u)
        ax_u.plot(ref.t[lo:hi][keep], force[keep], lw=0.6, label=label, alpha=0.3 if loud else 0.9,
                  zorder=1 if loud else 2)
    # One collection for all reversal lines (full height), so the legend's placement stays cheap.
    ax_e.vlines(ref.reversals, 0.0, 1.0, transform=ax_e.get_xaxis_transform(), colors="0.6", lw=0.6, ls="--")
    u = result.display_units
    effort = "motor torque" if result.axis == "rotary" else "motor force"
    ax_e.set(xlabel="time [s]", ylabel=f"contour error [{u['small']}]", title="contour error (reversals dashed)")
    ax_u.set(xlabel="time [s]", ylabel=f"{effort} x [{u['force']}]",
             title=f"control signal, x axis, at its reversal ({t_zoom:.1f} s)")
    labels = list(result.runs)
    n = len(ref.reversals)
    width = 0.8 / max(len(labels), 1)
    heights = np.array([result.runs[label].metrics.glitches for label in labels], dtype=float) * 1e6
    for j, label in enumerate(labels):
        ax_g.bar(np.arange(n) + j * width, heights[j], width, label=label)
    # At most eight labelled reversals: more would overlap and cost the drawing its time.
    every = max(1, -(-n // 8))
    ax_g.set_xticks(np.arange(0, n, every) + 0.4 - width / 2, [f"{t:.1f} s" for t in ref.reversals[::every]])
    ax_g.set(ylabel=f"glitch height [{u['small']}]", title="glitch height at each reversal")
    if _log_scale_possible(heights):
        ax_g.set_yscale("log")
        # Plain numbers (0.1, 1, 10): the default labels are math text, whose first use costs
        # the drawing a parser.
        plain_log_labels(ax_g.yaxis)
    for ax in (ax_e, ax_u, ax_g):
        ax.legend(fontsize=7, loc="best")
    return fig


SWEEP_PANELS = (("glitch_mean", 1e6, "glitch mean [{small}]"), ("rms_error", 1e6, "RMS error [{small}]"),
                ("chattering", 1.0, "chattering [{force}]"))
"""Panels of the sweep figure: metric, scale to the display unit, label (units from ``display_units``)."""


def plot_sweep(result: SweepResult) -> Figure:
    """Glitch mean, RMS error and chattering against the swept gain."""
    fig, axes = new_figure(1, 3, size=(13.0, 4.0))
    values = np.asarray(result.values, dtype=float)
    for ax, (name, scale, ylabel) in zip(axes[0], SWEEP_PANELS):
        ax.plot(values, result.metric(name) * scale, "o-")
        ax.set(xlabel=f"{result.parameter} [{result.unit}]", ylabel=ylabel.format(**result.result.display_units))
        if _log_scale_possible(values) and values.max() / values.min() > 20:
            ax.set_xscale("log")
    return fig
