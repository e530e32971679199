"""The figure of a static fit, drawn from what the result carries (:class:`~ident.fitting.static.result.MapCurves`).

The friction-velocity map on log velocity axes, one panel per direction (magnitudes for
``v < 0``), plateaus with error bars (or binned inverse-dynamics samples), the fitted
curve, and the residuals below; with a fitted position force, ``g(x)`` under them.
matplotlib is imported when a figure is made.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import FitError
from ident.plotting import inch_margins, log_scale, new_figure, pin_titles, plain_ticks, plot_columns, single_axes
from ident.units import LINEAR, UnitSystem, unit_system

if TYPE_CHECKING:  # pragma: no cover
    from ident.fitting.closed_loop import ClosedLoopFit
    from ident.fitting.position import PositionForceFit
    from ident.fitting.static.result import StaticFitResult


POSITION_PANEL = 2.0
"""Height of the position-force panel of a static fit with one [inch]."""

POSITION_GAP = 0.75
"""Room between the residual panels and the position-force panel (their x label, its title) [inch]."""


def plot_position_force(position: PositionForceFit, ax: Any, units: UnitSystem = LINEAR) -> None:
    """The fitted position force ``g(x)`` on ``ax``: the pass-demeaned force of the fitted
    samples (grey) and ``g`` (red) against position [mm, or mrad on a rotary axis].

    Parameters
    ----------
    position : PositionForceFit
        The fitted ``g`` with the samples it was fitted on.
    ax : matplotlib Axes
    units : UnitSystem
        Units of the axis kind: ``g`` in N (:data:`~ident.units.LINEAR`) or N m (rotary).

    Examples
    --------
    >>> from ident.fitting.position import PositionForceFit
    >>> from ident.models import PeriodicForce
    >>> x = np.linspace(0.0, 0.024, 200)
    >>> g = PeriodicForce(0.012, (1,), (1.0,), (0.0,))
    >>> fig, axes = new_figure()
    >>> plot_position_force(PositionForceFit("periodic", g, pitch=0.012, x=x, residual=0 * x), axes[0, 0])
    >>> axes[0, 0].get_ylabel(), round(float(axes[0, 0].get_lines()[1].get_ydata().max()), 3)
    ('g(x) [N]', 1.0)
    """
    mm = units.render("mm")
    x = np.asarray(position.x, dtype=float)
    shown = np.asarray(position.residual, dtype=float) + position.force_function(x)
    ax.plot(x * 1e3, shown, ".", ms=1, alpha=0.3, color="0.5", label="F - friction level of each pass")
    lo, hi = (float(x.min()), float(x.max())) if len(x) else (0.0, 1.0)
    grid = np.linspace(lo, hi, 1000)
    ax.plot(grid * 1e3, position.force_function(grid), "-", color="C3", lw=1.2, label=f"fitted g(x) ({position.kind})")
    if position.kind == "periodic" and position.pitch is not None:
        what = f"periodic, pitch {position.pitch * 1e3:.4g} {mm}, {len(position.harmonics)} harmonics"
    elif position.kind == "table":
        what = f"table, {len(position.knots)} knots"
    else:
        what = "none found" if position.n_passes else "not fitted"
    ax.set(xlabel=f"position [{mm}]", ylabel=f"g(x) [{units.force}]", title=f"position force: {what}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")  # the samples can fill any corner (a table's swing, a stroke's end)


def plot_static_fit(result: StaticFitResult, ax: Any = None) -> Any:
    """Figure of a :class:`~ident.fitting.static.StaticFitResult`.

    Parameters
    ----------
    result : StaticFitResult
        The fit (with its :attr:`~ident.fitting.static.StaticFitResult.curves`).
    ax : matplotlib Axes, optional
        Draw only the signed map (symmetric-log velocity axis) on this Axes.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    FitError
        A result without curves (not made by a fit function).

    Examples
    --------
    >>> from ident.fitting.static import fit_stribeck
    >>> from ident.fitting.plateaus import Plateau
    >>> from ident.models.static import stribeck_curve
    >>> v = np.r_[np.geomspace(2e-4, 0.1, 8), -np.geomspace(2e-4, 0.1, 8)]
    >>> ps = [Plateau(0, 1, 100, x, 0.0, float(stribeck_curve(x, 20, 25, 2e-3, 2, 50)), 0.01) for x in v]
    >>> fig = plot_static_fit(fit_stribeck(ps, compare=False))
    >>> len(fig.axes)
    4
    """
    curves = result.curves
    if curves is None:
        raise FitError("this static fit result carries no curves to draw (make it with fit_static, fit_stribeck "
                       "or fit_inverse_dynamics)")
    v = np.asarray(result.points_velocity, dtype=float)
    F = np.asarray(result.points_force, dtype=float)
    err = result.points_stderr
    plateau = result.route == "plateaus"
    grid = curves.speed
    u = unit_system(result.axis)
    title = f"{result.model_name}{' (direction-dependent)' if result.asymmetric else ''}, {result.route} route"
    position = getattr(result, "position", None)
    if position is not None and not position.found:  # asked for, none found: the title says so
        title += ", position force: " + ("none found" if position.n_passes else "not fitted")
    samples = seen_label(result)
    if ax is not None:
        ax = single_axes(ax, "the fitted map against velocity")
        vv, FF = curves.signed
        ax.plot(v, F, "o" if plateau else ".", ms=4 if plateau else 1, alpha=1 if plateau else 0.3,
                label="plateaus" if plateau else samples)
        # the map jumps at v = 0 (sgn v): no line joins the two directions
        half = len(grid)
        ax.plot(np.r_[vv[:half], np.nan, vv[half:]], np.r_[FF[:half], np.nan, FF[half:]], "-", color="C3",
                label="fit")
        ax.set_xscale("symlog", linthresh=float(grid[0]))
        _symlog_ticks(ax.xaxis, float(grid[0]), float(np.max(np.abs(v))) if v.size else float(grid[-1]))
        ax.set_xlabel(f"velocity [{u.velocity}]")
        ax.set_ylabel(f"friction [{u.force}]")
        ax.set_title(title)
        ax.legend()
        return ax.figure
    cogging = position is not None and position.found
    size = (10.0, 7.0 + (POSITION_PANEL + POSITION_GAP if cogging else 0.0))
    bottom_room = 0.6 + (POSITION_PANEL + POSITION_GAP if cogging else 0.0)
    # Fixed margins (the constrained layout would measure every text twice before drawing):
    # the labels are fixed, tick labels at most about seven characters, the legends inside.
    fig, axes = new_figure(2, 2, size=size, sharex="col", height_ratios=[3, 1.3],
                           margins=inch_margins(size, 2, 2, left=0.9, right=0.2, bottom=bottom_room, top=0.65,
                                                wgap=1.0, hgap=0.25))
    if position is not None and cogging:  # the position force under the maps, across the figure's width
        plot_position_force(position, fig.add_axes((0.9 / size[0], 0.6 / size[1], (size[0] - 1.1) / size[0],
                                                    POSITION_PANEL / size[1])), unit_system(result.axis))
    for col, (side, name) in enumerate(((curves.positive, "v > 0"), (curves.negative, "v < 0 (magnitudes)"))):
        top, bottom = axes[0, col], axes[1, col]
        sign = side.sign
        sel = np.sign(v) == sign
        top.plot(grid, side.force, "-", color="C3", lw=1.5, label="fitted F_ss")
        if plateau:
            e = None if err is None else np.asarray(err)[sel]
            top.errorbar(np.abs(v[sel]), sign * F[sel], yerr=e, fmt="o", ms=4, capsize=2, color="C0",
                         label="plateaus (+/- stderr)")
            bottom.errorbar(np.abs(v[sel]), side.residual, yerr=e, fmt="o", ms=3, capsize=2, color="C0")
        else:
            top.plot(np.abs(v[sel]), sign * F[sel], ".", ms=1, alpha=0.25, color="0.5", label=samples)
            if len(side.bin_speed):
                top.errorbar(side.bin_speed, side.bin_force, yerr=side.bin_stderr, fmt="o", ms=3, capsize=2,
                             color="C0", label="binned means")
                bottom.errorbar(side.bin_speed, side.bin_residual, yerr=side.bin_stderr, fmt="o", ms=3, capsize=2,
                                color="C0")
        bottom.axhline(0.0, color="k", lw=0.8)
        for a in (top, bottom):
            log_scale(a, "x")
            a.grid(True, which="both", alpha=0.3)
        if grid[-1] < 10.0 * grid[0]:  # less than a decade: perhaps no decade tick, so plain round ones
            plain_ticks(bottom.xaxis, nbins=4)
        if col == 1:  # the directions on one friction scale, to be compared at a glance
            top.sharey(axes[0, 0])
            bottom.sharey(axes[1, 0])
        top.set_title(name)
        top.set_ylabel(f"friction opposing the motion [{u.force}]")
        bottom.set_ylabel(f"residual [{u.force}]")
        bottom.set_xlabel(f"|velocity| [{u.velocity}]")
        top.legend(fontsize=8)
    for row in axes:  # the shared friction (and residual) scale covers both directions' data
        row[0].autoscale_view(scalex=False)
    pin_titles(axes)
    fig.suptitle(title)
    return fig


def seen_label(result: StaticFitResult) -> str:
    """The legend of the inverse-dynamics samples: the force less what the fit takes out of it.

    Examples
    --------
    >>> from ident.fitting.static import StaticFitResult
    >>> from ident.fitting.results import FitSummary, ParameterEstimate
    >>> rows = (ParameterEstimate("F_c", 20.0, 0.1), ParameterEstimate("mass", 95.0, 0.1))
    >>> fit = StaticFitResult("coulomb-viscous", False, "inverse-dynamics", rows, (), None,
    ...                       FitSummary("", 0, 0.0, 0.0, 0.0, 0.0, 1.0))
    >>> seen_label(fit)
    'F - mass a'
    """
    names = {p.name for p in result.parameters}
    rotary = result.axis == "rotary"
    text = ("torque" if rotary else "F") + (" - inertia a" if rotary else " - mass a") * ("mass" in names)
    return text + " - offset" * ("offset" in names)


def _symlog_ticks(axis: Any, linthresh: float, top: float) -> None:
    """Ticks of a symmetric-log velocity axis that do not run into each other: 0 and the decades
    beyond the linear zone ``|v| < linthresh`` [m/s] (whose own decade would crowd 0), or, when
    no decade lies within ``top`` (the fastest speed), plus and minus that speed rounded."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    first = int(np.floor(np.log10(linthresh))) + 1
    decades = [10.0**k for k in range(first, int(np.floor(np.log10(top))) + 1) if 10.0**k > 3.0 * linthresh] \
        if top > 0 else []
    if len(decades) > 3:  # every other decade, from the fastest: room for each label
        decades = decades[::-2][::-1]

    def label(x: float, _: Any) -> str:
        if x == 0:
            return "0"
        k = np.log10(abs(x))
        if abs(k - round(k)) < 1e-9:
            return f"${'-' if x < 0 else ''}10^{{{int(round(k))}}}$"
        return f"{x:g}"

    if not decades:
        decades = [float(f"{top:.2g}")] if top > 0 else []
    axis.set_major_locator(FixedLocator(sorted([-d for d in decades] + [0.0] + decades)))
    axis.set_major_formatter(FuncFormatter(label))
    axis.set_minor_locator(NullLocator())


CLOSED_LOOP_SIZE = (12.0, 6.5)
"""Size of the closed-loop fit figure [inch]."""


def plot_closed_loop_fit(result: ClosedLoopFit, ax: Any = None) -> Any:
    """Figure of a closed-loop fit: measured against simulated force.

    Parameters
    ----------
    result : ClosedLoopFit
    ax : matplotlib Axes, optional
        Draw only the measured and simulated force against time on this Axes.

    Returns
    -------
    matplotlib.figure.Figure
        Without ``ax``: the measured and simulated (chosen model) force against time, their
        difference below it (from the first sample the fit uses), and beside them the measured
        force against the simulated one with the line of equality and, when the result keeps
        the loop's velocity, every candidate's friction map over its speeds [m/s, N; rad/s,
        N m on a rotary axis].
    """
    u = unit_system(result.axis)
    t, measured, simulated = result.t, result.measured_force, result.simulated_force
    title = f"closed-loop fit of {result.chosen}: {u.force_name} error {result.best.relative_error_pct:.3g} %"
    if ax is not None:
        ax = single_axes(ax, f"measured and simulated {u.force_name} against time")
        _force_lines(ax, result)
        ax.set(xlabel="time [s]")
        ax.set_title(title, fontsize=9)
        return ax.figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    width, height = CLOSED_LOOP_SIZE
    fig = Figure(figsize=CLOSED_LOOP_SIZE)
    FigureCanvasAgg(fig)

    def box(left: float, bottom: float, w: float, h: float) -> tuple[float, float, float, float]:
        return left / width, bottom / height, w / width, h / height

    # Fixed places in inches (no layout engine): short labels, one legend inside.
    top = fig.add_axes(box(0.85, 2.45, 7.1, 3.6))
    low = fig.add_axes(box(0.85, 0.55, 7.1, 1.6), sharex=top)
    maps = result.velocity is not None and len(result.velocity) > 0
    scatter = fig.add_axes(box(8.85, 3.45, 3.0, 2.6) if maps else box(8.85, 0.55, 3.0, 5.5))
    _force_lines(top, result)
    top.tick_params(labelbottom=False)
    top.set_title(title, fontsize=10)
    first = result.first
    plot_columns(low, t[first:], measured[first:] - simulated[first:], color="C0", lw=0.6)
    low.axhline(0.0, color="k", lw=0.8)
    low.set(xlabel="time [s]", ylabel=f"measured - simulated [{u.force}]")
    keep = slice(first, None, max(1, (len(t) - first) // 5000))  # a few thousand points show the cloud
    scatter.plot(simulated[keep], measured[keep], ".", ms=1.5, alpha=0.3, color="C0")
    both = np.r_[simulated[first:], measured[first:]]
    lo, hi = (float(np.min(both)), float(np.max(both))) if len(both) else (0.0, 1.0)
    scatter.plot([lo, hi], [lo, hi], "-", color="C3", lw=1.0, label="equal")
    scatter.set(xlim=(lo, hi), ylim=(lo, hi), xlabel=f"simulated {u.force_name} [{u.force}]",
                ylabel=f"measured {u.force_name} [{u.force}]",
                title="measured against simulated")
    scatter.legend(fontsize=8, loc="upper left")
    for a in (top, low, scatter):
        a.grid(True, alpha=0.3)
    if maps:
        assert result.velocity is not None
        _candidate_maps(fig.add_axes(box(8.85, 0.55, 3.0, 2.2)), result, result.velocity)
    return fig


def _candidate_maps(ax: Any, result: ClosedLoopFit, velocity: NDArray[np.float64]) -> None:
    """Every candidate's friction map over the speeds of the replayed loop, the chosen one bold."""
    top = float(np.max(np.abs(velocity)))
    grid = np.linspace(-top, top, 801) if top > 0 else np.zeros(1)
    for i, c in enumerate(result.candidates):
        chosen = c.name == result.chosen
        ax.plot(grid, c.model().steady_state(grid), color=f"C{i}", lw=1.6 if chosen else 0.8,
                ls="-" if chosen else "--", label=c.name + (" (chosen)" if chosen else ""))
    ax.axhline(0.0, color="k", lw=0.5)
    u = unit_system(result.axis)
    ax.set(xlabel=f"velocity [{u.velocity}]", ylabel=f"friction [{u.force}]", title="the candidates' friction maps")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(True, alpha=0.3)


def _force_lines(ax: Any, result: ClosedLoopFit) -> None:
    """Measured and simulated force against time, through each pixel column's extremes."""
    plot_columns(ax, result.t, result.measured_force, color="0.5", lw=0.7, label="measured")
    plot_columns(ax, result.t, result.simulated_force, color="C3", lw=0.7, ls="--",
                 label=f"simulated ({result.chosen})")
    u = unit_system(result.axis)
    ax.set_ylabel(f"{u.force_name} [{u.force}]")
    ax.legend(loc="upper right", fontsize=8)
