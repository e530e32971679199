"""Figures of a GMS fit, drawn from what the fit carries (the predictions it computed).

matplotlib is imported lazily; every function draws on a given axes (or on a new
figure's axes, Agg canvas, no pyplot) and returns the axes, except
:func:`plot_gms_fit`, which returns the figure.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ident.fitting.gms.prediction import nrmse
from ident.fitting.gms.record import FrictionRecord
from ident.plotting import (
    LEGEND_ABOVE,
    LEGEND_PAD,
    axes_figure,
    inch_margins,
    legend_above,
    new_figure,
    pin_titles,
    plot_columns,
)
from ident.units import unit_system

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ident.fitting.gms.result import GMSFit

UM = 1e6


def presliding_window(record: FrictionRecord, span: float) -> NDArray[np.bool_]:
    """The samples up to the first excursion beyond ``span`` [m] from the starting position:
    the nested pre-sliding loops, without the gross-sliding part that follows them.

    Examples
    --------
    >>> t = np.arange(5.0); x = np.array([0, 1e-6, 1e-3, 0, -1e-6])
    >>> presliding_window(FrictionRecord(t, x, 0 * t, 0 * t, 0.0, 0.0, 1.0), 1e-5).tolist()
    [True, True, False, False, False]
    """
    out = np.abs(record.position - record.position[0]) > span
    keep = np.ones(record.n_samples, bool)
    if out.any():
        keep[int(np.argmax(out)):] = False
    return keep


def plot_hysteresis(
    record: FrictionRecord, predictions: Mapping[str, NDArray[np.float64]], ax: Any = None,
    span: float | None = None, title: str = "",
) -> Any:
    """Measured friction against displacement with predicted loops.

    Parameters
    ----------
    record : FrictionRecord
        The record (measured friction and displacement).
    predictions : mapping of str to ndarray
        Label -> friction predicted at every sample of ``record`` [N] (the models were
        driven by the whole record, memory included).
    ax : matplotlib axes, optional
    span : float, optional
        Show only the samples within ``span`` [m] of the start (:func:`presliding_window`).
    title : str
        Title of the panel; a second line says what the legend's percentages are. The
        legend is a row above the Axes (:func:`~ident.plotting.legend_above`), off the loops:
        leave :data:`~ident.plotting.LEGEND_ABOVE` and two title lines of room above it.

    Examples
    --------
    >>> from ident.models import GMS
    >>> t = np.linspace(0, 2, 2001); x = 2e-5 * np.sin(np.pi * t)
    >>> F = GMS().simulate_displacement(t, x).force
    >>> plot_hysteresis(FrictionRecord(t, x, F, np.gradient(x, t), 0.0, 0.0, 100.0), {"gms": F}).get_ylabel()
    'friction [N]'
    """
    ax = axes_figure(ax, size=(7.0, 4.5))[1][0, 0]
    keep = np.ones(record.n_samples, bool) if span is None else presliding_window(record, span)
    x0 = float(record.position[0])
    xs = (record.position - x0) * UM
    xm = np.where(keep, xs, np.nan)
    ax.plot(xm, np.where(keep, record.friction, np.nan), color="0.5", lw=2.0, label="measured")
    for j, (label, F) in enumerate(predictions.items()):
        ax.plot(xm, np.where(keep, F, np.nan), lw=0.8, color=f"C{(j + 3) % 10}",
                label=f"{label} {100 * nrmse(F, record.friction, keep):.2f} %")
    u = unit_system(record.axis)
    ax.set(xlabel=f"displacement [{u.render('um')}]", ylabel=f"friction [{u.force}]")
    # At a fixed place above the legend row (y=1.0: not moved by a layout's measuring).
    ax.set_title("\n".join([*([title] if title else []), "NRMSE of the samples shown"]), fontsize=10, y=1.0,
                 pad=LEGEND_PAD)
    legend_above(ax)
    return ax


def plot_residuals(record: FrictionRecord, predictions: Mapping[str, NDArray[np.float64]], ax: Any = None) -> Any:
    """Predicted minus measured friction against time, one line per prediction.

    Examples
    --------
    >>> t = np.linspace(0, 2, 201); F = np.sin(t)
    >>> plot_residuals(FrictionRecord(t, 0 * t, F, 0 * t, 0.0, 0.0, 10.0), {"model": F + 0.1}).get_xlabel()
    'time [s]'
    """
    ax = axes_figure(ax, size=(7.0, 4.5))[1][0, 0]
    for label, F in predictions.items():
        # Through the extremes of each pixel column: every spike kept, a few thousand points a line.
        plot_columns(ax, record.time, F - record.friction, lw=0.6, label=label)
    ax.set(xlabel="time [s]", ylabel=f"simulated - measured [{unit_system(record.axis).force}]")
    ax.legend(fontsize=7)
    return ax


def plot_gms_fit(fit: GMSFit) -> Figure:
    """The fit-gms figure: virgin curve with knots (both stages), hysteresis of each stage,
    residuals, model comparison, held-out hysteresis.

    Everything drawn is carried by ``fit``: the predictions are the ones its validations
    were computed from.

    Examples
    --------
    >>> callable(plot_gms_fit)
    True
    """
    from ident.fitting.virgin import plot_virgin_curve

    size = (17.0, 9.5)
    # Fixed margins (no constrained layout measuring every text twice): titles and labels
    # are known, tick labels short; the hysteresis panels' legends are rows above them
    # (under two title lines), the others' inside the axes.
    above = LEGEND_ABOVE + 0.2
    fig, axes = new_figure(2, 3, size=size, margins=inch_margins(size, 2, 3, left=0.8, right=0.2, bottom=0.6,
                                                                 top=0.35 + above, wgap=0.9, hgap=0.85 + above))
    plot_virgin_curve(fit.pooled, fit.knots, ax=axes[0, 0], model=fit.refinement.model if fit.refinement else None,
                      raw=fit.raw_estimates, units=unit_system(fit.axis))
    axes[0, 0].set_title("virgin curve: Masing estimates, knots fit" + (", refined" if fit.refinement else ""))
    span = 4.0 * fit.pooled.u_saturation
    knots = fit.prediction("knots")
    plot_hysteresis(fit.record, {"stage 1: knots fit + C": knots}, ax=axes[0, 1], span=span,
                    title="fit record, stage 1 (knots)")
    refined = fit.prediction("refined") if fit.refinement is not None else None
    stage2 = {"stage 2: refined": refined} if refined is not None else {"stage 1": knots}
    plot_hysteresis(fit.record, stage2, ax=axes[0, 2], span=span,
                    title="fit record, stage 2 (time-domain refinement)" if refined is not None
                    else "fit record, stage 1 (no refinement run)")
    stages = {"stage 1 (knots)": knots}
    stages.update({"stage 2 (refined)": refined} if refined is not None else {})
    plot_residuals(fit.record, stages, ax=axes[1, 0])
    axes[1, 0].set_title("friction residual on the fit record")
    if fit.comparison is not None:
        fit.comparison.plot(ax=axes[1, 1])
        target, index = (fit.held_out[0], 1) if fit.held_out else (fit.record, 0)
        loops = {r.model: r.validations[index].prediction for r in fit.comparison.rows if r.model != "static"}
        plot_hysteresis(target, loops, ax=axes[1, 2],
                        title="held-out record: GMS, LuGre, Dahl" if fit.held_out else "fit record: GMS, LuGre, Dahl")
    else:
        axes[1, 1].set_axis_off()
        axes[1, 2].set_axis_off()
    pin_titles([axes[0, 0], axes[1, 0], axes[1, 1]])  # the hysteresis panels' titles are placed already
    return fig
