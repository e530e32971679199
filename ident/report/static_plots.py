"""Figures of the static and plant fits (matplotlib, imported lazily, Agg backend).

* :func:`plot_static_fit`: the friction-velocity map on log velocity axes, one panel per
  direction (magnitudes for ``v < 0``), plateaus with error bars (or binned inverse-
  dynamics samples), the fitted curve, and the residuals below.
* :func:`plot_bode`: the FRF estimate with the fitted plant, and the coherence.
* :func:`save_figure`: write a figure atomically (format from the file's ending).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ident.report.figures import new_figure



def _binned(v: np.ndarray, F: np.ndarray, n_bins: int = 30) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and standard error of ``F`` in log-spaced bins of ``|v|`` (one direction, ``F`` signed
    so that friction opposing the motion is positive)."""
    av = np.abs(v)
    lo, hi = np.percentile(av, 0.5), av.max()
    if not hi > lo > 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    edges = np.geomspace(lo, hi, n_bins + 1)
    idx = np.digitize(av, edges) - 1
    vc, fm, fe = [], [], []
    for b in range(n_bins):
        sel = idx == b
        if sel.sum() >= 3:
            vc.append(float(np.mean(av[sel])))
            fm.append(float(np.mean(F[sel])))
            fe.append(float(np.std(F[sel], ddof=1) / np.sqrt(sel.sum())))
    return np.array(vc), np.array(fm), np.array(fe)


def plot_static_fit(result: Any, ax: Any = None) -> Any:
    """Figure of a :class:`~ident.fitting.static.StaticFitResult`.

    Parameters
    ----------
    result : StaticFitResult
        The fit.
    ax : matplotlib Axes, optional
        Draw only the signed map (symmetric-log velocity axis) on this Axes.

    Returns
    -------
    matplotlib.figure.Figure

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
    v = np.asarray(result.points_velocity, dtype=float)
    F = np.asarray(result.points_force, dtype=float)
    err = result.points_stderr
    plateau = result.route == "plateaus"
    speeds = np.abs(v[v != 0])
    lo = max(float(speeds.min()) / 2 if len(speeds) else 1e-5, 1e-7)
    hi = float(speeds.max()) * 1.5 if len(speeds) else 1.0
    grid = np.geomspace(lo, hi, 400)
    title = f"{result.model_name}{' (direction-dependent)' if result.asymmetric else ''}, {result.route} route"
    if ax is not None:
        vv = np.r_[-grid[::-1], grid]
        ax.plot(v, F, "o" if plateau else ".", ms=4 if plateau else 1, alpha=1 if plateau else 0.3,
                label="plateaus" if plateau else "F - mass a - offset")
        ax.plot(vv, result.friction(vv), "-", color="C3", label="fit")
        ax.set_xscale("symlog", linthresh=lo)
        ax.set_xlabel("velocity [m/s]")
        ax.set_ylabel("friction [N]")
        ax.set_title(title)
        ax.legend()
        return ax.figure
    fig, axes = new_figure(2, 2, size=(10, 7), sharex="col", height_ratios=[3, 1.3])
    for col, (sign, name) in enumerate(((1, "v > 0"), (-1, "v < 0 (magnitudes)"))):
        top, bottom = axes[0, col], axes[1, col]
        sel = np.sign(v) == sign
        curve = sign * np.asarray(result.friction(sign * grid))
        top.plot(grid, curve, "-", color="C3", lw=1.5, label="fitted F_ss")
        if plateau:
            e = None if err is None else np.asarray(err)[sel]
            top.errorbar(np.abs(v[sel]), sign * F[sel], yerr=e, fmt="o", ms=4, capsize=2, color="C0",
                         label="plateaus (+/- stderr)")
            resid = sign * (F[sel] - result.friction(v[sel]))
            bottom.errorbar(np.abs(v[sel]), resid, yerr=e, fmt="o", ms=3, capsize=2, color="C0")
        else:
            top.plot(np.abs(v[sel]), sign * F[sel], ".", ms=1, alpha=0.25, color="0.5", label="F - mass a - offset")
            vc, fm, fe = _binned(v[sel], sign * F[sel])
            if len(vc):
                top.errorbar(vc, fm, yerr=fe, fmt="o", ms=3, capsize=2, color="C0", label="binned means")
                bottom.errorbar(vc, fm - sign * result.friction(sign * vc), yerr=fe, fmt="o", ms=3, capsize=2,
                                color="C0")
        bottom.axhline(0.0, color="k", lw=0.8)
        for a in (top, bottom):
            a.set_xscale("log")
            a.grid(True, which="both", alpha=0.3)
        top.set_title(name)
        top.set_ylabel("|friction| [N]")
        bottom.set_ylabel("residual [N]")
        bottom.set_xlabel("|velocity| [m/s]")
        top.legend(fontsize=8)
    fig.suptitle(title)
    return fig


def plot_bode(result: Any, ax: Any = None) -> Any:
    """Bode plot of a :class:`~ident.fitting.plant.PlantFitResult`: estimate, fit, coherence.

    Parameters
    ----------
    result : PlantFitResult
        The fit.
    ax : sequence of three matplotlib Axes, optional
        Magnitude, phase and coherence axes to draw on.

    Returns
    -------
    matplotlib.figure.Figure
    """
    frf = result.frf
    if ax is None:
        fig, axes = new_figure(3, 1, size=(8, 8), sharex=True, height_ratios=[3, 2, 1])
        axes = axes[:, 0]
    else:
        axes = list(ax)
        fig = axes[0].figure
    f = frf.frequency
    used = result.fitted
    model = result.model_response(f)
    shown = f <= 0.45 / frf.sample_time
    axes[0].loglog(f, np.abs(frf.response), ".", ms=2, color="0.6", label="H1 estimate")
    axes[0].loglog(f[used], np.abs(frf.response[used]), "o", ms=3, color="C0", label="fitted points")
    axes[0].loglog(f[shown], np.abs(model[shown]), "-", color="C3",
                   label=f"fit: mass {result.mass:.4g} kg, damping {result.apparent_damping.value:.3g} N s/m")
    axes[0].set_ylabel("|H| [m/N]")
    axes[0].legend(fontsize=8)
    def phase(h: np.ndarray) -> np.ndarray:
        return np.mod(np.degrees(np.angle(h)), 360.0) - 360.0  # in [-360, 0): a mass sits at -180

    axes[1].semilogx(f, phase(frf.response), ".", ms=2, color="0.6")
    axes[1].semilogx(f[used], phase(frf.response[used]), "o", ms=3, color="C0")
    axes[1].semilogx(f[shown], phase(model[shown]), "-", color="C3")
    axes[1].set_ylabel("phase [deg]")
    axes[1].set_ylim(-360, 0)
    axes[2].semilogx(f, frf.coherence, "-", color="C2")
    axes[2].set_ylim(0, 1.05)
    axes[2].set_ylabel("coherence")
    axes[2].set_xlabel("frequency [Hz]")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle("plant FRF: force to position")
    return fig
