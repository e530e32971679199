"""Figures of the GMS identification: reversals, virgin curve with knots, hysteresis, comparison.

matplotlib is imported lazily through :func:`ident.report.figures.new_figure`; every
function draws on a given axes (or makes a figure) and returns the axes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ident.fitting.dynamic import ComparisonTable
    from ident.fitting.gms import FrictionRecord, GMSFit
    from ident.fitting.reversals import Reversals
    from ident.fitting.virgin import KnotsFit, PooledVirginCurve

UM = 1e6


def _axes(ax: Any) -> Any:
    if ax is not None:
        return ax
    from ident.report.figures import new_figure

    return new_figure(1, 1, size=(7.0, 4.5))[1][0, 0]


def plot_reversals(rv: "Reversals", t: NDArray[np.float64], x: NDArray[np.float64], ax: Any = None) -> Any:
    """Position [um] against time with the confirmed reversals marked.

    Examples
    --------
    >>> from ident.fitting.reversals import find_reversals
    >>> t = np.linspace(0, 2, 2001); x = 1e-5 * np.sin(np.pi * t)
    >>> ax = plot_reversals(find_reversals(t, x), t, x)
    >>> ax.get_ylabel()
    'position [um]'
    """
    ax = _axes(ax)
    ax.plot(t, x * UM, lw=0.8, color="0.3")
    idx = [r.index for r in rv.reversals]
    ax.plot(t[idx], x[idx] * UM, "o", ms=3, color="C3", label=f"{len(idx)} reversals")
    ax.set(xlabel="time [s]", ylabel="position [um]")
    ax.legend(fontsize=8)
    return ax


def plot_virgin_curve(
    pooled: "PooledVirginCurve",
    knots: "KnotsFit | None" = None,
    ax: Any = None,
    model: Any = None,
    truth: Any = None,
    raw: Any = None,
) -> Any:
    """Branch estimates (thin), the pooled curve with its spread, the knots fit with its knots.

    Parameters
    ----------
    pooled : PooledVirginCurve
        Pooled curve; its ``estimates`` are drawn thin.
    knots : KnotsFit, optional
        Piecewise-linear fit (line and knot markers).
    ax : matplotlib axes, optional
    model : GMS, optional
        The refined model's virgin curve (dashed).
    truth : GMS, optional
        True model of generated data (dotted).
    raw : sequence of VirginEstimate, optional
        Uncorrected Masing estimates (drawn in orange, thin).

    Examples
    --------
    >>> import math
    >>> from ident.fitting.reversals import Branch
    >>> from ident.fitting.virgin import VirginEstimate, pool_virgin_curves, fit_knots
    >>> u = np.linspace(0, 6e-5, 601)
    >>> e = VirginEstimate(Branch(0, 600, 1, 0.0, True, 6e-5, math.inf, True), u, np.minimum(1e7 * u, 10.0))
    >>> p = pool_virgin_curves([e], 5e-9)
    >>> plot_virgin_curve(p, fit_knots(p, 1)).get_xlabel()
    'u = displacement from the reversal / 2 [um]'
    """
    ax = _axes(ax)
    end = pooled.u[-1]
    for j, e in enumerate(raw or ()):
        keep = e.u <= end
        ax.plot(e.u[keep] * UM, e.force[keep], lw=0.5, color="C1", alpha=0.5,
                label="naive Masing (no Stribeck correction)" if j == 0 else None)
    for j, e in enumerate(pooled.estimates):
        keep = e.u <= end
        ax.plot(e.u[keep] * UM, e.force[keep], lw=0.5, color="0.6",
                label=f"{len(pooled.estimates)} branch estimates" if j == 0 else None)
    ax.fill_between(pooled.u * UM, pooled.mean - pooled.spread, pooled.mean + pooled.spread, color="C0", alpha=0.2,
                    label="pooled +/- spread")
    ax.plot(pooled.u * UM, pooled.mean, color="C0", lw=1.2, label="pooled (median)")
    if knots is not None:
        ax.plot(pooled.u * UM, knots.virgin_curve(pooled.u), color="C3", lw=1.0, label=f"knots fit, N = {knots.n_elements}")
        kn = np.asarray(knots.knots)
        ax.plot(kn * UM, knots.virgin_curve(kn), "s", color="C3", ms=4)
    if model is not None:
        ax.plot(pooled.u * UM, model.virgin_curve(pooled.u), "--", color="k", lw=1.0, label="refined GMS")
    if truth is not None:
        ax.plot(pooled.u * UM, truth.virgin_curve(pooled.u), ":", color="C2", lw=1.5, label="truth")
    ax.set(xlabel="u = displacement from the reversal / 2 [um]", ylabel="virgin curve F_vc [N]")
    ax.legend(fontsize=7, loc="lower right")
    return ax


def presliding_window(record: "FrictionRecord", span: float) -> NDArray[np.bool_]:
    """The samples up to the first excursion beyond ``span`` [m] from the starting position:
    the nested pre-sliding loops, without the gross-sliding part that follows them.

    Examples
    --------
    >>> from ident.fitting.gms import FrictionRecord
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
    record: "FrictionRecord", models: Mapping[str, Any], ax: Any = None, span: float | None = None,
    title: str = "",
) -> Any:
    """Measured friction against displacement with the simulated loops of ``models``.

    The models are driven by the whole record (memory included); the plot shows the
    samples within ``span`` of the centre (default: all).

    Examples
    --------
    >>> from ident.fitting.gms import FrictionRecord
    >>> from ident.models import GMS
    >>> t = np.linspace(0, 2, 2001); x = 2e-5 * np.sin(np.pi * t)
    >>> g = GMS(); F = g.simulate_displacement(t, x).force
    >>> plot_hysteresis(FrictionRecord(t, x, F, np.gradient(x, t), 0.0, 0.0, 100.0), {"gms": g}).get_ylabel()
    'friction [N]'
    """
    from ident.fitting.gms import nrmse, predict_friction

    ax = _axes(ax)
    keep = np.ones(record.n_samples, bool) if span is None else presliding_window(record, span)
    x0 = float(record.position[0])
    xs = (record.position - x0) * UM
    xm = np.where(keep, xs, np.nan)
    ax.plot(xm, np.where(keep, record.friction, np.nan), color="0.5", lw=2.0, label="measured")
    for j, (label, m) in enumerate(models.items()):
        F = predict_friction(m, record)
        ax.plot(xm, np.where(keep, F, np.nan), lw=0.8, color=f"C{(j + 3) % 10}",
                label=f"{label} (NRMSE of the samples shown {100 * nrmse(F, record.friction, keep):.2f} %)")
    ax.set(xlabel="displacement [um]", ylabel="friction [N]", title=title)
    ax.legend(fontsize=7, loc="upper left")
    return ax


def plot_residuals(record: "FrictionRecord", models: Mapping[str, Any], ax: Any = None) -> Any:
    """Simulated minus measured friction against time for each model.

    Examples
    --------
    >>> from ident.fitting.gms import FrictionRecord
    >>> from ident.models import GMS
    >>> t = np.linspace(0, 2, 201); x = 2e-5 * np.sin(np.pi * t)
    >>> g = GMS(); F = g.simulate_displacement(t, x).force
    >>> plot_residuals(FrictionRecord(t, x, F, np.gradient(x, t), 0.0, 0.0, 100.0), {"gms": g}).get_xlabel()
    'time [s]'
    """
    from ident.fitting.gms import predict_friction

    ax = _axes(ax)
    for label, m in models.items():
        ax.plot(record.time, predict_friction(m, record) - record.friction, lw=0.6, label=label)
    ax.set(xlabel="time [s]", ylabel="simulated - measured [N]")
    ax.legend(fontsize=7)
    return ax


def plot_comparison(table: "ComparisonTable", ax: Any = None) -> Any:
    """Grouped bars of the friction NRMSE [%] of each model on each record (log scale).

    Examples
    --------
    >>> from ident.fitting.dynamic import ComparisonRow, ComparisonTable
    >>> from ident.fitting.gms import Validation
    >>> rows = (ComparisonRow("gms", 8, (Validation("fit record", 0.002, 0.05, 10),)),
    ...         ComparisonRow("lugre", 2, (Validation("fit record", 0.1, 2.0, 10),)))
    >>> plot_comparison(ComparisonTable(rows, {}, {})).get_ylabel()
    'friction NRMSE [%]'
    """
    ax = _axes(ax)
    labels = [v.label for v in table.rows[0].validations]
    width = 0.8 / max(len(labels), 1)
    for j, lab in enumerate(labels):
        values = [100 * r.validations[j].nrmse for r in table.rows]
        pos = np.arange(len(table.rows)) + (j - (len(labels) - 1) / 2) * width
        bars = ax.bar(pos, values, width, label=lab)
        for b, v in zip(bars, values):
            ax.annotate(f"{v:.2g}", (b.get_x() + b.get_width() / 2, v), ha="center", va="bottom", fontsize=7)
    ax.set_xticks(np.arange(len(table.rows)), [r.model for r in table.rows])
    ax.set_yscale("log")
    ax.set(ylabel="friction NRMSE [%]", title="model comparison")
    ax.legend(fontsize=7)
    return ax


def plot_gms_fit(fit: "GMSFit", truth: Any = None) -> "Figure":
    """The fit-gms figure: virgin curve with knots (both stages), hysteresis of each stage,
    residuals, model comparison, held-out hysteresis.

    Examples
    --------
    >>> callable(plot_gms_fit)
    True
    """
    from ident.report.figures import new_figure

    fig, axes = new_figure(2, 3, size=(17.0, 9.5))
    plot_virgin_curve(fit.pooled, fit.knots, ax=axes[0, 0], model=fit.refinement.model if fit.refinement else None,
                      truth=truth, raw=fit.raw_estimates)
    axes[0, 0].set_title("virgin curve: Masing estimates, knots fit, refined")
    span = 4.0 * fit.pooled.u_saturation
    plot_hysteresis(fit.record, {"stage 1: knots fit + C": fit.knots_model}, ax=axes[0, 1], span=span,
                    title="fit record, stage 1 (knots)")
    stage2 = {"stage 2: refined": fit.model} if fit.refinement is not None else {}
    plot_hysteresis(fit.record, stage2 or {"stage 1": fit.knots_model}, ax=axes[0, 2], span=span,
                    title="fit record, stage 2 (time-domain refinement)")
    models = {"stage 1 (knots)": fit.knots_model}
    models.update({"stage 2 (refined)": fit.model} if fit.refinement is not None else {})
    plot_residuals(fit.record, models, ax=axes[1, 0])
    axes[1, 0].set_title("friction residual on the fit record")
    if fit.comparison is not None:
        plot_comparison(fit.comparison, ax=axes[1, 1])
        target = fit.held_out[0] if fit.held_out else fit.record
        plot_hysteresis(target, {k: v for k, v in fit.comparison.models.items() if k != "static"}, ax=axes[1, 2],
                        title="held-out record: GMS, LuGre, Dahl" if fit.held_out else "fit record: GMS, LuGre, Dahl")
    else:
        axes[1, 1].set_axis_off()
        axes[1, 2].set_axis_off()
    return fig
