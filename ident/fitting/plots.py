"""Figures of the fits outside the static and GMS packages: the element count of the
virgin-curve fit (:class:`~ident.fitting.virgin.ElementSelection`) and a LuGre or Dahl fit
(:class:`~ident.fitting.dynamic.DynamicFit`).

Each function draws into one given Axes, or into a new figure's (Agg canvas, no pyplot),
and returns the figure. matplotlib is imported when a figure is made.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ident.plotting import log_scale, new_figure, single_axes
from ident.units import LINEAR, UnitSystem

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ident.fitting.dynamic import DynamicFit
    from ident.fitting.virgin import ElementSelection

ONE_PANEL = (7.0, 4.5)
"""Size of a new one-panel figure [inch]."""

LOG_SPAN = 10.0
"""Largest over smallest RMS residual beyond which the residual axis is logarithmic [-]."""


def one_panel(ax: Any, panel: str) -> tuple[Figure, Any]:
    """The figure and Axes a one-panel drawing goes into: a new figure's (:data:`ONE_PANEL`) when
    ``ax`` is None, else the one Axes ``ax`` is (or holds; anything else is refused in one line).

    Examples
    --------
    >>> fig, ax = one_panel(None, "the loop")
    >>> one_panel([ax], "the loop") == (fig, ax), fig.get_size_inches().tolist()
    (True, [7.0, 4.5])
    """
    if ax is None:
        fig, axes = new_figure(size=ONE_PANEL)
        return fig, axes[0, 0]
    target = single_axes(ax, panel)
    return target.figure, target


def plot_element_selection(selection: ElementSelection, ax: Any = None, units: UnitSystem = LINEAR) -> Figure:
    """The weighted RMS residual of each knots fit against its element count N, the chosen N marked.

    Parameters
    ----------
    selection : ElementSelection
        The knots fits and the choice.
    ax : matplotlib Axes, optional
        Draw into this Axes (or a sequence of one); default a new figure.
    units : UnitSystem
        Units of the axis kind (:data:`ident.units.LINEAR`: the residual in N; rotary: N m).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from ident.fitting.virgin import ElementSelection, KnotsFit
    >>> fits = tuple(KnotsFit((1e-6,) * n, (1e6,) * n, 10.0 ** -n, True) for n in (1, 2, 3))
    >>> ax = plot_element_selection(ElementSelection(fits, 2, "knee")).axes[0]
    >>> ax.get_ylabel(), ax.get_yscale()
    ('RMS residual [N]', 'log')
    """
    fig, ax = one_panel(ax, "the RMS residual against the element count")
    n = np.array([f.n_elements for f in selection.fits])
    rms = np.array([f.rms for f in selection.fits])
    ax.plot(n, rms, "o-", color="C0", ms=4, lw=1.0, label="knots fit")
    best = selection.best
    ax.plot([best.n_elements], [best.rms], "*", color="C3", ms=14,
            label=f"chosen: N = {best.n_elements} (RMS {best.rms:.3g} {units.force})")
    if np.isfinite(selection.limit):
        ax.axhline(selection.limit, color="0.5", ls="--", lw=0.8,
                   label=f"knee limit {selection.limit:.3g} {units.force}")
    positive = rms[rms > 0]
    if len(positive) and positive.max() > LOG_SPAN * positive.min():
        log_scale(ax, "y")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set(xlabel="elements N [-]", ylabel=f"RMS residual [{units.force}]")
    # The rule's head (its whole text, with the limit's formula, is in the report).
    ax.set_title(f"element count: {selection.rule.split(':')[0]}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


QUASI_STATIC_SPEED = 1e-9
"""Speed of the excursion a dynamic fit's figure drives its model along [m/s or rad/s]: slow
enough that the damping, the viscous term and the Stribeck drop leave the loop unchanged."""

LOOP_SPAN = 5.0
"""Half-width of that excursion in pre-sliding displacements (the level over ``sigma_0``) [-]."""

LOOP_SAMPLES = 600
"""Samples of each leg of the excursion [-]."""


def plot_dynamic_fit(fit: DynamicFit, ax: Any = None, units: UnitSystem = LINEAR) -> Figure:
    """The fitted model's quasi-static hysteresis loop: friction against displacement.

    The fit keeps its model, not its record, so the figure drives the model from rest along
    ``0 -> A -> -A -> A`` at :data:`QUASI_STATIC_SPEED` (``A`` = :data:`LOOP_SPAN` times the
    steady sliding level over ``sigma_0``), with the initial slope ``sigma_0`` and the
    steady sliding levels; the parameters with their standard errors and the RMSE on the
    fit record are in the title. The measured loops against the fitted ones are drawn by
    the GMS fit's figure (:func:`~ident.fitting.gms.plots.plot_hysteresis`).

    Parameters
    ----------
    fit : DynamicFit
        A LuGre or Dahl fit.
    ax : matplotlib Axes, optional
        Draw into this Axes (or a sequence of one); default a new figure.
    units : UnitSystem
        Units of the axis kind: displacement in u{position} (um, urad), friction in N or N m.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from ident.fitting.dynamic import DynamicFit
    >>> from ident.models import Dahl, Stribeck
    >>> ax = plot_dynamic_fit(DynamicFit(Dahl(sigma_0=2e6, static=Stribeck()), (), 0.2)).axes[0]
    >>> ax.get_xlabel(), ax.get_ylabel()
    ('displacement [um]', 'friction [N]')
    """
    from ident.fitting.results import format_value
    from ident.plotting import LEGEND_ABOVE, LEGEND_PAD, legend_above

    fig, ax = one_panel(ax, "the fitted model's loop against displacement")
    model = fit.model
    up = float(model.steady_state(QUASI_STATIC_SPEED))
    down = float(model.steady_state(-QUASI_STATIC_SPEED))
    sigma_0 = float(model.sigma_0)
    amplitude = LOOP_SPAN * max(up, -down) / sigma_0
    s = np.linspace(0.0, 1.0, LOOP_SAMPLES)[1:]
    x = np.concatenate([[0.0], amplitude * s, amplitude * (1.0 - 2.0 * s), amplitude * (2.0 * s - 1.0)])
    t = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(x)))]) / QUASI_STATIC_SPEED
    force = model.simulate_displacement(t, x).force
    um = 1e6
    name = type(model).__name__
    ax.plot(x * um, force, color="C3", lw=1.2, label=f"{name} from rest")
    ramp = np.array([0.0, up / sigma_0])
    ax.plot(ramp * um, sigma_0 * ramp, "--", color="k", lw=0.8, label="initial slope sigma_0")
    for level in (up, down):
        ax.axhline(level, color="0.5", ls=":", lw=0.8, label="sliding levels" if level == up else None)
    ax.set(xlabel=f"displacement [{units.render('um')}]", ylabel=f"friction [{units.force}]")
    # One line a parameter (short lines: the title fits a narrow given Axes), its note
    # ("at its bound") as the report gives it.
    lines = [f"{name} fit: RMSE {fit.rmse:.3g} {units.force} on the fit record"]
    for p in fit.parameters:
        unit = f" {units.render(p.unit)}" if p.unit and p.unit != "-" else ""
        spread = f" +/- {p.stderr:.2g}" if p.stderr is not None else " (no stderr)"
        lines.append(f"{p.name} = {format_value(p.value, p.stderr)}{spread}{unit}" + (f" [{p.note}]" if p.note else ""))
    # Above the Axes: the legend in rows of two (narrow enough for a given Axes), the title over it.
    rows = 2
    ax.set_title("\n".join(lines), fontsize=8, pad=LEGEND_PAD + (rows - 1) * 72.0 * LEGEND_ABOVE)
    ax.grid(True, alpha=0.3)
    legend_above(ax, ncol=2)
    return fig
