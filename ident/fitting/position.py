"""Fit a position-dependent force ``g(x)`` from the constant-velocity passes of a record.

In a constant-velocity pass the motor force is the friction at that speed plus the
position force, ``F_i = c_p + g(x_i) + e_i`` (``c_p`` the friction level of pass ``p``).
With one free level per pass (fixed effects, so the friction map is free) ``g`` is
linear in its coefficients:

* periodic: ``g = sum_j a_j sin(w_j x) + b_j cos(w_j x)``, ``w_j = 2 pi n_j / pitch``;
  the pitch is found from the data: a periodogram of the pass-demeaned force against
  position (the reduction of the residual sum of squares by one sine pair, scanned over
  wavenumbers between one longest pass and four samples of the fastest pass), the
  strongest line tested against the noise with a false-alarm probability over the
  frequencies searched (the noise level that of the residual, or that of the force once a
  table over the stroke is removed when it is lower: a slow position force would otherwise
  count as noise, and its smoothness as a correlation inflating that noise), the pitch
  taken as the longest period of which that line is a harmonic and which itself carries a
  significant line, then refined (with its standard error) by Gauss-Newton on the full
  model. Harmonics ``n = 1 .. max_harmonics`` are fitted by linear least squares and kept
  when significant (amplitude over its standard error beyond the Bonferroni threshold), so
  a record without a position force reports none.
* tabulated: a natural cubic spline over the stroke, its knot values by linear least
  squares with zero mean (a constant belongs to the friction levels).

When the periodic search finds no force, the table is tested: its knot values against zero
(Wald chi-square with ``knots - 1`` degrees of freedom, the same false-alarm probability).
Beyond the threshold a position force is there that the periodic form misses (a period
longer than the passes, a force that is not periodic): ``auto`` and ``periodic`` then fit none
and warn that the friction levels may hold it, suggesting ``table``.

Standard errors use the residual variance inflated for the residuals' lag-1
autocorrelation (``n / n_eff``, ``n_eff = n (1 - rho) / (1 + rho)``), their covariance raised
to the leave-one-pass-out jackknife's in every direction (what differs from pass to pass,
such as speed-dependent effects the model lacks, shows there).

:func:`fit_position_force` returns a :class:`PositionForceFit`; a static fit with it
(``fit_static(..., position_force=...)``) takes the plateau means with ``g`` removed
(:func:`ident.fitting.plateaus.find_plateaus` with ``position_force``) and adds ``g``'s
uncertainty to their covariance (:func:`plateau_covariance`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import Dataset
from ident.data.delay import widened
from ident.errors import InputError
from ident.fitting.lsq import chi_square_isf
from ident.fitting.plateaus import Plateau, find_plateaus
from ident.fitting.results import format_value
from ident.fitting.static.result import StaticFitResult
from ident.models.position import PeriodicForce, TabulatedForce
from ident.units import unit_system

KINDS = ("auto", "none", "periodic", "table")
"""Values of the ``kind`` parameter: ``auto`` fits a periodic force when one is found, else none
(with a warning when a table's knot values are significant)."""

FALSE_ALARM = 1e-6
"""False-alarm probability of the periodogram's line and of each harmonic's test."""
MIN_TRAVEL = 2e-3
"""Shortest pass travel [m] in which a pitch is searched."""
STDERR_METHOD = ("residual variance with lag-1 autocorrelation inflation, the covariance raised to the "
                 "leave-one-pass-out jackknife's in every direction")
"""How the standard errors of a periodic force are made (written to the model file)."""
MIN_PERIOD = 1e-3
"""Shortest period [m] searched (cogging and screw pitches are longer)."""
MAJOR_LINE = 0.1
"""Amplitude ratio to the strongest line above which a line decides the pitch."""
MAX_SAMPLES = 4000
"""Samples of the passes used by the periodogram scan (evenly thinned beyond)."""
OVERSAMPLE = 4
"""Periodogram grid points per resolution step ``1 / stroke``."""


@dataclass(frozen=True)
class Harmonic:
    """One fitted harmonic ``A sin(2 pi n x / pitch + phi)`` of a periodic position force.

    Parameters
    ----------
    n : int
        Harmonic number.
    amplitude, amplitude_stderr : float
        ``A`` and its standard error [N].
    phase, phase_stderr : float
        ``phi`` and its standard error [rad].
    period : float
        ``pitch / n`` [m].
    significance : float
        ``A / stderr(A)``.
    """

    n: int
    amplitude: float
    amplitude_stderr: float
    phase: float
    phase_stderr: float
    period: float
    significance: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"n": self.n, "amplitude": self.amplitude, "amplitude_stderr": self.amplitude_stderr,
                "phase": self.phase, "phase_stderr": self.phase_stderr, "period": self.period,
                "significance": self.significance}


@dataclass(frozen=True, eq=False)
class PositionForceFit:
    """Result of :func:`fit_position_force`.

    Attributes
    ----------
    kind : str
        ``periodic``, ``table`` or ``none`` (nothing found, or not asked for).
    force : PeriodicForce or TabulatedForce or None
        The fitted ``g(x)``.
    pitch, pitch_stderr : float or None
        Pitch of a periodic force [m] and its standard error.
    harmonics : tuple of Harmonic
        The significant harmonics (periodic).
    knots, values, values_stderr : ndarray
        Knots [m], values [N] and their standard errors [N] (table).
    n_passes, n_samples : int
        Passes and samples fitted.
    residual_rms : float
        RMS of the pass-demeaned force after removing ``g`` [N].
    inflation : float
        Variance inflation for correlated residuals ``n / n_eff`` [-].
    wavenumber, power : ndarray
        The periodogram: wavenumbers [1/m] and the normalised power (residual-sum-of-squares
        reduction over twice the noise variance) [-].
    threshold : float
        Power of the false-alarm threshold [-].
    passes : tuple of Plateau
        The constant-velocity passes.
    x, residual : ndarray
        Positions [m] and pass-demeaned force without ``g`` [N] of the fitted samples
        (thinned), for the figure.
    warnings : tuple of str
        What the fit could not do.
    rejected : tuple of float
        When a periodogram line beyond the threshold gave no significant harmonic (``kind``
        ``none``): the pitch tried [m], the largest significance of its harmonics'
        amplitudes (amplitude over standard error) [-] and the significance they needed [-];
        else empty.
    table_test : tuple of float
        When the periodic search found no force: the chi-square of the tables of the two
        directions (:func:`_table_test`) [-], its threshold at the false-alarm probability
        [-] and the scale of their disagreement [-]; beyond the threshold the fit warns (a
        force of position that the periodic form misses). Else empty.
    axis : {"linear", "rotary"}
        Axis kind of the record (:mod:`ident.units`): the report and the figure name mm and N,
        or mrad and N m; the numbers are SI either way (m, N, or rad, N m).
    """

    kind: str
    force: PeriodicForce | TabulatedForce | None
    pitch: float | None = None
    pitch_stderr: float | None = None
    harmonics: tuple[Harmonic, ...] = ()
    knots: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    values: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    values_stderr: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    n_passes: int = 0
    n_samples: int = 0
    residual_rms: float = math.nan
    inflation: float = 1.0
    wavenumber: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    power: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    threshold: float = math.nan
    passes: tuple[Plateau, ...] = ()
    x: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    residual: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    warnings: tuple[str, ...] = ()
    rejected: tuple[float, ...] = ()
    table_test: tuple[float, ...] = ()
    axis: str = "linear"

    @property
    def found(self) -> bool:
        """True when a position force was fitted."""
        return self.force is not None

    def force_function(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``g(x)`` [N] (zeros when none was found)."""
        x = np.asarray(x, dtype=float)
        return np.zeros_like(x) if self.force is None else np.asarray(self.force.force(x), dtype=float)

    def stderr(self) -> dict[str, Any]:
        """Standard errors by model-file name."""
        if self.kind == "periodic":
            return {"position_pitch": self.pitch_stderr, "position_harmonic": None,
                    "position_amplitude": [h.amplitude_stderr for h in self.harmonics],
                    "position_phase": [h.phase_stderr for h in self.harmonics]}
        if self.kind == "table":
            return {"position_knots": None, "position_table": [float(s) for s in self.values_stderr]}
        return {}

    def report(self) -> str:
        """Report lines (in mm and N, or mrad and N m on a rotary axis)."""
        units = unit_system(self.axis)
        mm, N = units.render("mm"), units.force
        if self.kind == "none":
            head = "position force: none found" if self.n_passes else "position force: not fitted"
            if self.n_passes:
                peak = float(np.max(self.power)) if self.power.size else 0.0
                line = f"strongest periodogram line {peak:.3g} against the false-alarm threshold {self.threshold:.3g}"
                if peak <= self.threshold:
                    why = f"no periodogram line beyond the threshold: {line}"
                elif self.rejected:
                    tried, best, needed = self.rejected
                    why = (f"{line}, not taken: the fit of the harmonics of pitch {1e3 * tried:.4g} {mm} to every "
                           f"sample of the passes finds no harmonic amplitude significant, the largest at {best:.2g} "
                           f"standard errors where {needed:.2g} are needed")
                else:
                    why = f"no harmonic significant at its threshold; {line}"
                if self.table_test and self.table_test[0] <= self.table_test[1]:
                    why += (f"; nor do tables of the two directions agree on a force of position: chi-square "
                            f"{self.table_test[0]:.3g} against {self.table_test[1]:.3g}")
                head += f" ({self.n_passes} constant-velocity passes, {self.n_samples} samples; {why})"
            lines = [head]
        elif self.kind == "periodic":
            assert self.pitch is not None
            lines = [f"position force: periodic, pitch {format_value(1e3 * self.pitch, _scaled(self.pitch_stderr))} "
                     f"+/- {_fmt(_scaled(self.pitch_stderr))} {mm}, {len(self.harmonics)} harmonic(s) "
                     f"({self.n_passes} constant-velocity passes, {self.n_samples} samples, residual rms "
                     f"{self.residual_rms:.3g} {N})"]
            for h in self.harmonics:
                lines.append(f"  n = {h.n} (period {1e3 * h.period:.4g} {mm}): amplitude "
                             f"{format_value(h.amplitude, h.amplitude_stderr)} +/- {h.amplitude_stderr:.2g} {N}, "
                             f"phase {format_value(h.phase, h.phase_stderr)} +/- {h.phase_stderr:.2g} rad "
                             f"({h.significance:.1f} standard errors)")
        else:
            peak = float(np.max(np.abs(self.values))) if self.values.size else 0.0
            lines = [f"position force: table of {len(self.knots)} knots over {1e3 * self.knots[0]:.4g} .. "
                     f"{1e3 * self.knots[-1]:.4g} {mm}, peak |g| {peak:.3g} {N}, knot stderr up to "
                     f"{float(np.max(self.values_stderr)):.2g} {N} ({self.n_passes} passes, residual rms "
                     f"{self.residual_rms:.3g} {N})"]
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Summary (JSON-ready; the fit section of a model file).

        A table asked for has no periodogram: its ``threshold`` and ``peak_power`` are None,
        as is the ``residual_rms`` of a force not fitted. ``table_chi_square``,
        ``table_threshold`` and ``table_scale`` are the two directions' table test when the
        periodic search found none (else None).

        Examples
        --------
        >>> PositionForceFit("none", None).to_dict()["threshold"] is None
        True
        """
        return {"kind": self.kind, "pitch": self.pitch, "pitch_stderr": self.pitch_stderr,
                "harmonics": [h.to_dict() for h in self.harmonics], "n_passes": self.n_passes,
                "n_samples": self.n_samples, "residual_rms": _finite(self.residual_rms),
                "variance_inflation": self.inflation, "stderr_method": STDERR_METHOD, "false_alarm": FALSE_ALARM,
                "threshold": _finite(self.threshold),
                "peak_power": float(np.max(self.power)) if self.power.size else None,
                "n_knots": int(self.knots.size),
                "table_chi_square": self.table_test[0] if self.table_test else None,
                "table_threshold": self.table_test[1] if self.table_test else None,
                "table_scale": self.table_test[2] if self.table_test else None,
                "warnings": list(self.warnings)}

    def plot(self, ax: Any = None) -> Any:
        """``g`` against position with the pass-demeaned force, and the periodogram.

        Parameters
        ----------
        ax : sequence of two matplotlib Axes, optional
            Default: a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ident.fitting.static.plots import plot_position_force
        from ident.plotting import axes_figure
        units = unit_system(self.axis)
        fig, grid = axes_figure(ax, 2, 1, size=(9, 7), need=2, panels="g(x) against position, periodogram")
        axes = list(grid[:, 0])
        plot_position_force(self, axes[0], units)
        if self.wavenumber.size:
            axes[1].semilogx(1e3 / self.wavenumber, self.power, color="C0", lw=0.8)
            axes[1].axhline(self.threshold, color="C3", ls="--", lw=0.8, label="false-alarm threshold")
            axes[1].legend(fontsize=8)
            axes[1].set_xlabel(f"period [{units.render('mm')}]")
            axes[1].set_ylabel("periodogram power [-]")
        else:  # a table (or a force not fitted) is found by no periodogram: say so, draw no empty axes
            axes[1].set_axis_off()
            why = ("a table of knot values over the stroke: no periodogram (no pitch searched)" if self.kind == "table"
                   else "no periodogram: not fitted")
            axes[1].text(0.5, 0.5, why, ha="center", va="center", transform=axes[1].transAxes, fontsize=10)
        return fig


def _finite(value: float) -> float | None:
    """``value``, or None where it is not a finite number (nothing computed)."""
    return float(value) if math.isfinite(value) else None


def _scaled(value: float | None) -> float | None:
    return None if value is None else 1e3 * value


def _fmt(value: float | None) -> str:
    return "?" if value is None or not math.isfinite(value) else f"{value:.2g}"


@dataclass(frozen=True)
class _Passes:
    """Samples of the passes: position [m], force [N], pass index."""

    x: NDArray[np.float64]
    force: NDArray[np.float64]
    group: NDArray[np.intp]
    n_groups: int
    travel: NDArray[np.float64]
    spacing: float

    def demean(self, a: NDArray[np.float64]) -> NDArray[np.float64]:
        """``a`` (rows: samples, in pass order) minus its mean over each pass."""
        a2 = a.reshape(len(self.x), -1)
        starts = np.flatnonzero(np.r_[True, self.group[1:] != self.group[:-1]])
        counts = np.diff(np.r_[starts, len(self.x)])[:, None]
        means = np.add.reduceat(a2, starts, axis=0) / counts
        return (a2 - np.repeat(means, counts[:, 0], axis=0)).reshape(a.shape)


def _passes(dataset: Dataset, passes: tuple[Plateau, ...]) -> _Passes:
    t = np.asarray(dataset.time, dtype=float)
    xs, fs, gs, travel, spacing = [], [], [], [], 0.0
    for index, p in enumerate(passes):
        i0, i1 = np.searchsorted(t, [p.t_start, p.t_stop], side="left")
        x = np.asarray(dataset.position[i0:i1 + 1], dtype=float)
        xs.append(x)
        fs.append(np.asarray(dataset.force[i0:i1 + 1], dtype=float))
        gs.append(np.full(len(x), index))
        travel.append(float(np.ptp(x)))
        spacing = max(spacing, abs(p.velocity) * dataset.sample_time)
    return _Passes(np.concatenate(xs), np.concatenate(fs), np.concatenate(gs).astype(np.intp), len(passes),
                   np.array(travel), spacing)


def _inflation(residual: NDArray[np.float64], group: NDArray[np.intp]) -> float:
    """``n / n_eff`` from the lag-1 autocorrelation of the residuals within passes (at least 1)."""
    same = group[1:] == group[:-1]
    a, b = residual[1:][same], residual[:-1][same]
    den = float(np.dot(residual, residual))
    if den <= 0 or a.size < 3:
        return 1.0
    rho = float(np.clip(np.dot(a, b) / den * len(residual) / a.size, 0.0, 0.99))
    return (1.0 + rho) / (1.0 - rho)


def _periodic_design(x: NDArray[np.float64], pitch: float, harmonics: tuple[int, ...]) -> NDArray[np.float64]:
    w = 2.0 * math.pi * np.asarray(harmonics, dtype=float) / pitch
    phase = np.outer(x, w)
    return np.concatenate([np.sin(phase), np.cos(phase)], axis=1)


def _harmonic_fit(data: _Passes, pitch: float, harmonics: tuple[int, ...]) -> tuple[NDArray[np.float64], float]:
    """Coefficients ``(a_1..a_H, b_1..b_H)`` and the residual sum of squares."""
    a = data.demean(_periodic_design(data.x, pitch, harmonics))
    y = data.demean(data.force)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ coef
    return np.asarray(coef, dtype=np.float64), float(np.dot(r, r))


def _periodogram(data: _Passes, residual: NDArray[np.float64], k: NDArray[np.float64],
                 sigma2: float) -> NDArray[np.float64]:
    """Normalised power of one sine pair in ``residual`` at each wavenumber ``k`` [1/m] (thinned samples)."""
    step = max(1, len(data.x) // MAX_SAMPLES)
    sub = _Passes(data.x[::step], residual[::step], data.group[::step], data.n_groups, data.travel, data.spacing)
    y = sub.demean(sub.force)
    power = np.empty(len(k))
    for chunk in np.array_split(np.arange(len(k)), max(1, len(k) // 64)):
        phase = 2.0 * math.pi * np.outer(sub.x, k[chunk])
        s, c = sub.demean(np.sin(phase)), sub.demean(np.cos(phase))
        ss, cc, sc = np.sum(s * s, 0), np.sum(c * c, 0), np.sum(s * c, 0)
        ys, yc = y @ s, y @ c
        det = ss * cc - sc * sc
        ok = det > 1e-12 * np.maximum(ss * cc, 1e-300)
        red = np.where(ok, (cc * ys**2 - 2 * sc * ys * yc + ss * yc**2) / np.where(ok, det, 1.0), 0.0)
        power[chunk] = red * step / (2.0 * sigma2)
    return power


def _threshold(m: int) -> float:
    """Normalised power (chi-square with 2 dof over 2) of false-alarm probability FALSE_ALARM over ``m`` trials."""
    return float(-math.log(-math.expm1(math.log1p(-FALSE_ALARM) / max(m, 1))))


def check_kind(kind: str) -> None:
    """Refuse an unknown ``kind`` (InputError)."""
    if kind not in KINDS:
        raise InputError(f"The 'position_force' parameter must be one of {', '.join(KINDS)}. Got {kind!r} instead.")


def fit_position_force(
    dataset: Dataset,
    *,
    kind: str = "auto",
    pitch: float | None = None,
    max_harmonics: int = 4,
    knots: int = 40,
    passes: tuple[Plateau, ...] | None = None,
) -> PositionForceFit:
    """Fit ``g(x)`` from the constant-velocity passes of a record (see the module text).

    Parameters
    ----------
    dataset : Dataset
        A constant-velocity record (time, position, force; the reference when present).
    kind : {"auto", "none", "periodic", "table"}
        ``auto``: a periodic force when the periodogram finds one, else none, with a warning
        when the two directions' tables agree on a force of position (see the module text).
    pitch : float, optional
        A known pitch [m] (a motor's magnet pitch); default: found from the data.
    max_harmonics : int
        Harmonics of the pitch tried (1 .. 10).
    knots : int
        Knots of a table over the stroke (4 .. 400).
    passes : tuple of Plateau, optional
        The passes (default: :func:`find_plateaus` with ``check_force=False``).

    Returns
    -------
    PositionForceFit

    Raises
    ------
    InputError
        Bad options; no constant-velocity pass; passes shorter than one given pitch, or
        too short to search one.

    Examples
    --------
    >>> t = np.arange(0.0, 12.0, 1e-3)
    >>> v = np.where((t // 3) % 2 == 0, 0.02, -0.02)
    >>> x = np.concatenate([[0.0], np.cumsum(v[:-1]) * 1e-3])
    >>> g = 1.5 * np.sin(2 * np.pi * x / 0.012 + 0.4)
    >>> noise = np.random.default_rng(0).normal(0.0, 0.05, t.size)
    >>> fit = fit_position_force(Dataset(time=t, position=x, force=np.sign(v) * 21.0 + g + noise))
    >>> round(fit.pitch * 1e3, 2), [(h.n, round(h.amplitude, 2)) for h in fit.harmonics]
    (12.0, [(1, 1.5)])
    """
    check_kind(kind)
    mm = unit_system(dataset.axis).render("mm")
    if not (isinstance(max_harmonics, int) and 1 <= max_harmonics <= 10):
        raise InputError(f"The 'max_harmonics' parameter must be an int in [1, 10]. Got {max_harmonics!r} instead.")
    if not (isinstance(knots, int) and 4 <= knots <= 400):
        raise InputError(f"The 'knots' parameter must be an int in [4, 400]. Got {knots!r} instead.")
    if pitch is not None and not (math.isfinite(pitch) and pitch > 0):
        raise InputError(f"The 'pitch' parameter must be a positive number in m. Got {pitch!r} instead.")
    if kind == "none":
        return PositionForceFit("none", None, axis=dataset.axis)
    if passes is None:
        passes = find_plateaus(dataset, check_force=False)
    if not passes:
        raise InputError(f"{dataset.source or 'record'}: no constant-velocity passes to fit a position force on")
    data = _passes(dataset, passes)
    stroke = float(np.ptp(data.x))
    if pitch is not None and stroke < pitch:
        raise InputError(f"{dataset.source or 'record'}: the constant-velocity passes cover {1e3 * stroke:.3g} {mm}, "
                         f"less than one pitch ({1e3 * pitch:.3g} {mm}) of the position force; a position map needs "
                         "passes over at least one pitch")
    if kind == "table":
        return replace(_fit_table(data, passes, knots), axis=dataset.axis)
    longest = float(np.max(data.travel))
    if pitch is None and longest < MIN_TRAVEL:
        raise InputError(f"{dataset.source or 'record'}: the longest constant-velocity pass covers "
                         f"{1e3 * longest:.3g} {mm}, less than {1e3 * MIN_TRAVEL:.3g} {mm}: too short to find the "
                         "pitch of a position force; record passes over at least one pitch")
    table = _solve_table(data, knots)
    fit = _fit_periodic(data, passes, kind, pitch, max_harmonics, mm, table.sigma2)
    if fit.found:
        return replace(fit, axis=dataset.axis)
    # No periodic force: a table over the stroke whose knot values are jointly significant
    # shows a position force the periodic form missed (too long a period, not periodic,
    # or too weak a line), which would stay in the plateau means.
    test = _table_test(data, passes, knots)
    if test is None or test[0] <= test[1]:
        return replace(fit, table_test=() if test is None else test, axis=dataset.axis)
    return replace(fit, table_test=test, axis=dataset.axis, warnings=(*fit.warnings, table_warning(test, knots)))


def _fit_periodic(data: _Passes, passes: tuple[Plateau, ...], kind: str, pitch: float | None,
                  max_harmonics: int, mm: str = "mm", smooth: float = math.inf) -> PositionForceFit:
    """The periodic search; ``smooth`` [N^2] is the inflated noise variance of the force once
    a table over the stroke is removed (:func:`_solve_table`), a floor of the noise level."""
    y = data.demean(data.force)
    stroke = float(np.ptp(data.x))
    longest = float(np.max(data.travel))
    lam_min = max(4.0 * data.spacing, MIN_PERIOD)
    lam_max = longest if pitch is None else pitch
    dk = 1.0 / (OVERSAMPLE * max(stroke, lam_max))
    k = np.arange(1.0 / lam_max, 1.0 / lam_min + dk, dk)
    threshold = _threshold(max(1, int(len(k) / OVERSAMPLE)))
    # Lines one at a time (each removed before the next is looked for), with the noise
    # level of the residual at that stage, or that of the force once a smooth function of
    # position (the table) is removed when it is lower: a slow position force left in the
    # residual would count as noise, and its smoothness as a correlation inflating it.
    lines: list[float] = []
    heights: list[float] = []
    power = np.zeros(len(k))
    first = power
    residual = y
    for _ in range(max_harmonics + 2):
        sigma2 = float(np.dot(residual, residual)) / max(len(y) - data.n_groups - 2 * len(lines), 1) \
            * _inflation(residual, data.group)
        sigma2 = min(sigma2, smooth)
        power = _periodogram(data, residual, k, sigma2)
        first = power if not lines else first
        best = int(np.argmax(power))
        if power[best] <= threshold or (heights and power[best] * sigma2 < MAJOR_LINE**2 * max(heights)):
            break
        lines.append(_refine_line(data, residual, float(k[best]), dk))
        heights.append(float(power[best] * sigma2))
        residual = _residual(data, lines)
    power = first
    # The pitch rests on the major lines (at least a tenth of the strongest in amplitude);
    # weaker lines (sidebands of model error) only count as harmonics of it.
    major = [line for line, h in zip(lines, heights) if h >= MAJOR_LINE**2 * max(heights)]
    base = dict(n_passes=len(passes), n_samples=len(data.x), wavenumber=k, power=power, threshold=threshold,
                passes=passes)
    warnings: list[str] = []
    if pitch is None:
        if not lines:
            return PositionForceFit("none", None, residual_rms=float(np.sqrt(np.mean(y**2))), x=data.x[::10],
                                    residual=y[::10], **base)  # type: ignore[arg-type]
        pitch = _common_pitch(major, max_harmonics, lam_max, 2.0 * dk)
        if pitch is None:
            pitch = 1.0 / lines[0]
            warnings.append("the strong lines of the periodogram are not harmonics of one pitch: the strongest "
                            "one's period is taken")
        pitch = _refine_pitch(data, pitch, _harmonic_set(pitch, max_harmonics, lam_min), dk)
    harmonics = _harmonic_set(pitch, max_harmonics, lam_min)
    t_limit = math.sqrt(2.0 * _threshold(len(harmonics)))
    kept = harmonics
    for _ in range(3):
        est = _periodic_estimate(data, pitch, kept)
        significant = tuple(h.n for h in est[2] if h.significance > t_limit)
        if significant == kept or not significant:
            kept = significant
            break
        kept = significant
        pitch = _refine_pitch(data, pitch, kept, dk / 4)
    if not kept:
        # nothing is taken: a warning on which line's period was tried would say the opposite
        warnings = [w for w in warnings if not w.startswith("the strong lines of the periodogram")]
        if kind == "periodic":
            warnings.append("no harmonic of the pitch is significant: no position force fitted")
        largest = float(max((h.significance for h in est[2]), default=0.0))
        return PositionForceFit("none", None, residual_rms=float(np.sqrt(np.mean(y**2))), x=data.x[::10],
                                residual=y[::10], warnings=tuple(warnings), rejected=(float(pitch), largest, t_limit),
                                **base)  # type: ignore[arg-type]
    pitch, pitch_se, found, residual, inflation = _periodic_estimate(data, pitch, kept)
    if longest < pitch:
        warnings.append(f"no pass covers a whole pitch ({1e3 * pitch:.3g} {mm}): the pitch rests on the joined "
                        "passes only")
    force = PeriodicForce(pitch, tuple(h.n for h in found), tuple(h.amplitude for h in found),
                          tuple(h.phase for h in found))
    return PositionForceFit("periodic", force, pitch=pitch, pitch_stderr=pitch_se, harmonics=found,
                            residual_rms=float(np.sqrt(np.mean(residual**2))), inflation=inflation,
                            x=data.x[::10], residual=residual[::10], warnings=tuple(warnings),
                            **base)  # type: ignore[arg-type]


#: What the warning of a fit that leaves a found position force in its plateaus suggests;
#: the command line puts its flag in its place.
POSITION_HINT = "fit it with the map (position_force=\"auto\")"
#: What the warning of a periodic fit that misses a position force a table finds suggests.
TABLE_HINT = "fit it as a table ('position_force' table) or record longer passes"


def table_warning(test: tuple[float, ...], knots: int) -> str:
    """The warning of a periodic search that finds nothing where the two directions' tables
    agree on a force of position (``test`` from :func:`_table_test`)."""
    return (f"a position force the periodic form does not find is in the passes: tables of {knots} knots fitted to "
            f"each direction's passes over the positions both cover agree on one (chi-square {test[0]:.3g} with "
            f"{knots - 1} degrees of freedom against {test[1]:.3g} at the false-alarm probability {FALSE_ALARM:g}, "
            f"their difference scaling the errors by {test[2]:.2g}); the friction levels may hold it and their "
            f"standard errors do not include it; {TABLE_HINT}")


def position_force_warning(dataset: Dataset) -> str | None:
    """The warning of a plateau fit that leaves a significant position force in its plateau means.

    :func:`fit_position_force` (``kind="auto"``, its own significance test) is run on the
    record's constant-velocity passes; None when it finds none (or the passes are too short
    to search one). When it finds no periodic force but the two directions' tables agree on
    one, the warning is that of :func:`table_warning`. A position force the plateau means keep moves each of
    them by the part of ``g`` its plateau covers, an error their scatter need not show,
    so the map's standard errors miss it.

    Examples
    --------
    >>> t = np.arange(0.0, 12.0, 1e-3)
    >>> v = np.where((t // 3) % 2 == 0, 0.02, -0.02)
    >>> x = np.concatenate([[0.0], np.cumsum(v[:-1]) * 1e-3])
    >>> noise = np.random.default_rng(0).normal(0.0, 0.05, t.size)
    >>> print(position_force_warning(Dataset(time=t, position=x, force=np.sign(v) * 21.0 + noise)))
    None
    >>> g = 1.5 * np.sin(2 * np.pi * x / 0.012)
    >>> position_force_warning(Dataset(time=t, position=x, force=np.sign(v) * 21.0 + g + noise))[:75]
    'the plateau forces hold a position-periodic force (pitch 12 mm, harmonic 1 '
    """
    try:
        found = fit_position_force(dataset, kind="auto")
    except InputError:  # passes too short to search a pitch: nothing to say
        return None
    if found.pitch is None:  # the periodic search found none; the two directions' tables may still agree on one
        return next((w for w in found.warnings if w.endswith(TABLE_HINT)), None)
    units = unit_system(dataset.axis)
    top = max(found.harmonics, key=lambda h: h.significance)
    return (f"the plateau forces hold a position-periodic force (pitch {1e3 * found.pitch:.4g} {units.render('mm')}, "
            f"harmonic {top.n} of amplitude {top.amplitude:.2g} {units.force} at {top.significance:.0f} standard "
            f"errors, false-alarm probability {FALSE_ALARM:g}) which this fit leaves in the plateau means, where "
            f"the standard errors do not cover it; {POSITION_HINT}")


def _residual(data: _Passes, lines: list[float]) -> NDArray[np.float64]:
    """Pass-demeaned force minus the joint fit of one sine pair per line (wavenumbers [1/m])."""
    phase = 2.0 * math.pi * np.outer(data.x, lines)
    a = data.demean(np.concatenate([np.sin(phase), np.cos(phase)], axis=1))
    y = data.demean(data.force)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    return np.asarray(y - a @ coef, dtype=float)


def _refine_line(data: _Passes, residual: NDArray[np.float64], k0: float, dk: float) -> float:
    """The wavenumber [1/m] within a grid step of ``k0`` where the periodogram of ``residual`` peaks."""
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(lambda kk: -float(_periodogram(data, residual, np.array([kk]), 1.0)[0]),
                          bounds=(k0 - dk, k0 + dk), method="bounded", options={"xatol": dk * 1e-4})
    return float(res.x)


def _common_pitch(lines: list[float], max_harmonics: int, lam_max: float, tol: float) -> float | None:
    """The shortest period (at most ``lam_max``) of which every line is a harmonic up to ``max_harmonics``."""
    k1 = min(lines)
    for m in range(1, max_harmonics + 1):
        k0 = k1 / m
        if 1.0 / k0 > lam_max * (1.0 + 1e-9):
            continue
        n = [round(k / k0) for k in lines]
        if all(1 <= ni <= max_harmonics and abs(k - ni * k0) <= tol * ni for k, ni in zip(lines, n)):
            return 1.0 / k0
    return None


def _harmonic_set(pitch: float, max_harmonics: int, lam_min: float) -> tuple[int, ...]:
    return tuple(n for n in range(1, max_harmonics + 1) if pitch / n >= lam_min) or (1,)


def _refine_pitch(data: _Passes, pitch: float, harmonics: tuple[int, ...], dk: float) -> float:
    """The pitch minimising the residual sum of squares within a grid step of ``pitch``."""
    from scipy.optimize import minimize_scalar

    k0 = 1.0 / pitch
    res = minimize_scalar(lambda k: _harmonic_fit(data, 1.0 / k, harmonics)[1], bounds=(k0 - dk, k0 + dk),
                          method="bounded", options={"xatol": dk * 1e-4})
    return float(1.0 / res.x)


def _periodic_estimate(data: _Passes, pitch: float, harmonics: tuple[int, ...], fit_pitch: bool = True
                       ) -> tuple[float, float | None, tuple[Harmonic, ...], NDArray[np.float64], float]:
    """Coefficients, their covariance (with the pitch as a parameter) and the harmonics."""
    coef, _ = _harmonic_fit(data, pitch, harmonics)
    h = len(harmonics)
    a = data.demean(_periodic_design(data.x, pitch, harmonics))
    y = data.demean(data.force)
    residual = y - a @ coef
    columns = [a]
    if fit_pitch:
        # d g / d pitch = sum_j -(w_j x / pitch) (a_j cos(w_j x) - b_j sin(w_j x))
        w = 2.0 * math.pi * np.asarray(harmonics, dtype=float) / pitch
        phase = np.outer(data.x, w)
        dg = -(phase / pitch) * (coef[:h] * np.cos(phase) - coef[h:] * np.sin(phase))
        columns.append(data.demean(dg.sum(axis=1))[:, None])
    jac = np.concatenate(columns, axis=1)
    cov, inflation = _parameter_covariance(jac, residual, data)
    out = []
    for j, n in enumerate(harmonics):
        aj, bj = float(coef[j]), float(coef[h + j])
        amp = math.hypot(aj, bj)
        grad_a = np.array([aj, bj]) / amp if amp > 0 else np.zeros(2)
        grad_p = np.array([-bj, aj]) / amp**2 if amp > 0 else np.zeros(2)
        sub = cov[np.ix_([j, h + j], [j, h + j])]
        amp_se = float(math.sqrt(max(float(grad_a @ sub @ grad_a), 0.0)))
        phase_se = float(math.sqrt(max(float(grad_p @ sub @ grad_p), 0.0)))
        out.append(Harmonic(int(n), amp, amp_se, float(math.atan2(bj, aj)), phase_se, pitch / n,
                            amp / amp_se if amp_se > 0 else math.inf))
    pitch_se = float(math.sqrt(max(cov[-1, -1], 0.0))) if fit_pitch else None
    return pitch, pitch_se, tuple(out), residual, inflation


def _parameter_covariance(jac: NDArray[np.float64], residual: NDArray[np.float64], data: _Passes
                          ) -> tuple[NDArray[np.float64], float]:
    """Covariance of the parameters of ``g`` (Jacobian ``jac`` of the pass-demeaned force) and the
    residuals' correlation inflation: ``s^2 (J^T J)^-1``, inflated, raised to the jackknife's."""
    inflation = _inflation(residual, data.group)
    dof = max(len(residual) - data.n_groups - jac.shape[1], 1)
    sigma2 = float(np.dot(residual, residual)) / dof * inflation
    return _honest_covariance(sigma2 * np.linalg.pinv(jac.T @ jac), jac, residual, data), inflation


def _honest_covariance(cov: NDArray[np.float64], jac: NDArray[np.float64], residual: NDArray[np.float64],
                       data: _Passes) -> NDArray[np.float64]:
    """``cov`` raised to the leave-one-pass-out jackknife's covariance in every direction
    (:func:`~ident.data.delay.widened`), so that an amplitude or a phase, which combine two
    coefficients, is at least as uncertain as either says.

    The jackknife sees what differs from pass to pass (speed-dependent effects the model
    lacks); each leave-out solution is the linearised step from the full fit.
    """
    if data.n_groups < 3:
        return cov
    full = jac.T @ jac
    steps = []
    for g in range(data.n_groups):
        inside = data.group == g
        jg, rg = jac[inside], residual[inside]
        steps.append(np.linalg.lstsq(full - jg.T @ jg, -(jg.T @ rg), rcond=None)[0])
    d = np.array(steps)
    d = d - d.mean(axis=0)
    jack = (data.n_groups - 1) / data.n_groups * (d.T @ d)
    return np.asarray(widened(cov, jack), dtype=np.float64)


@dataclass(frozen=True)
class _TableSolution:
    """The least-squares table over the stroke: knots [m], zero-mean values [N], their
    covariance [N^2], the pass-demeaned residual [N], its correlation inflation [-], the
    inflated noise variance [N^2], and the values' coordinates ``z`` in the zero-mean basis
    with their covariance raised to the leave-one-pass-out jackknife's [N, N^2]."""

    grid: NDArray[np.float64]
    values: NDArray[np.float64]
    cov: NDArray[np.float64]
    residual: NDArray[np.float64]
    inflation: float
    sigma2: float
    z: NDArray[np.float64]
    cov_z: NDArray[np.float64]


def _solve_table(data: _Passes, knots: int, grid: NDArray[np.float64] | None = None,
                 jackknife: bool = False) -> _TableSolution:
    if grid is None:
        grid = np.linspace(float(np.min(data.x)), float(np.max(data.x)), knots)
    basis = np.column_stack([TabulatedForce(tuple(grid), tuple(np.eye(knots)[i])).force(data.x)
                             for i in range(knots)])
    a = data.demean(basis)
    y = data.demean(data.force)
    # Zero-mean knot values: the constant belongs to the pass levels (the friction map).
    q = np.linalg.qr(np.concatenate([np.ones((knots, 1)), np.eye(knots)], axis=1))[0][:, 1:]
    aq = a @ q
    z, *_ = np.linalg.lstsq(aq, y, rcond=None)
    values = q @ z
    residual = y - a @ values
    inflation = _inflation(residual, data.group)
    dof = max(len(y) - data.n_groups - (knots - 1), 1)
    sigma2 = float(np.dot(residual, residual)) / dof * inflation
    cov_z = sigma2 * np.linalg.pinv(aq.T @ aq)
    return _TableSolution(grid, values, q @ cov_z @ q.T, residual, inflation, sigma2, np.asarray(z, dtype=float),
                          _honest_covariance(cov_z, aq, residual, data) if jackknife else cov_z)


def _subset(data: _Passes, keep: NDArray[np.bool_]) -> _Passes:
    """The samples ``keep`` of ``data``, its passes numbered anew."""
    _, group = np.unique(data.group[keep], return_inverse=True)
    group = np.asarray(group, dtype=np.intp)
    return _Passes(data.x[keep], data.force[keep], group, int(group.max()) + 1 if group.size else 0,
                   data.travel, data.spacing)


def _table_test(data: _Passes, passes: tuple[Plateau, ...], knots: int) -> tuple[float, float, float] | None:
    """Whether a force of position that the periodic form misses is in the passes.

    Over the positions both directions cover, a table is fitted to the positive passes and
    one to the negative passes. A force of position is the same in both; what a pass adds
    of its own (its start and end transients) is not. Returns the Wald chi-square of their
    mean against zero [-], divided by the scale ``s`` of their disagreement (the chi-square
    of their difference per degree of freedom, at least 1: the share of the stated errors
    by which the directions differ), the threshold at the false-alarm probability [-]
    (``knots - 1`` degrees of freedom) and ``s`` [-]; None when the directions share less
    than two knots' spacings of the stroke or fewer than three passes each.
    """
    sign = np.array([math.copysign(1.0, p.velocity) for p in passes])[data.group]
    cover = [(float(np.min(data.x[sign == d])), float(np.max(data.x[sign == d]))) if np.any(sign == d) else None
             for d in (1.0, -1.0)]
    if cover[0] is None or cover[1] is None:
        return None
    lo, hi = max(cover[0][0], cover[1][0]), min(cover[0][1], cover[1][1])
    grid = np.linspace(lo, hi, knots)
    inside = (data.x >= lo) & (data.x <= hi)
    halves = [_subset(data, inside & (sign == d)) for d in (1.0, -1.0)]
    if hi - lo < 2.0 * float(np.ptp(data.x)) / (knots - 1) or min(h.n_groups for h in halves) < 3:
        return None
    fits = [_solve_table(h, knots, grid, jackknife=True) for h in halves]
    diff, spread = fits[0].z - fits[1].z, fits[0].cov_z + fits[1].cov_z
    scale = max(1.0, float(diff @ np.linalg.pinv(spread) @ diff) / (knots - 1))
    mean = 0.5 * (fits[0].z + fits[1].z)
    chi = float(mean @ np.linalg.pinv(0.25 * spread * scale) @ mean)
    return chi, chi_square_isf(knots - 1, FALSE_ALARM), scale


def _fit_table(data: _Passes, passes: tuple[Plateau, ...], knots: int,
               table: _TableSolution | None = None) -> PositionForceFit:
    table = _solve_table(data, knots) if table is None else table
    force = TabulatedForce(tuple(float(g) for g in table.grid), tuple(float(v) for v in table.values))
    return PositionForceFit("table", force, knots=table.grid, values=table.values,
                            values_stderr=np.sqrt(np.diag(table.cov)), n_passes=len(passes), n_samples=len(data.x),
                            residual_rms=float(np.sqrt(np.mean(table.residual**2))), inflation=table.inflation,
                            passes=passes, x=data.x[::10], residual=table.residual[::10])


@dataclass(frozen=True, eq=False)
class StaticPositionFit(StaticFitResult):
    """A static fit on plateaus with a position force removed, and that position force.

    The plateau means are those of ``F - g(x)``; :meth:`to_dict` writes the position
    part as further ``position_*`` parameters of the same model file.
    """

    position: PositionForceFit = field(default_factory=lambda: PositionForceFit("none", None))

    def report(self) -> str:
        """The static fit's report, then the position force's."""
        return super().report() + "\n" + self.position.report()

    def to_dict(self) -> dict[str, Any]:
        """The model-file document with the position force's parameters and fit summary."""
        from ident.modelfile import model_to_dict

        doc = super().to_dict()
        force = self.position.force
        if force is not None:
            extra = model_to_dict(None, plant=force.parameters(), stderr=self.position.stderr(),
                                  axis=self.axis)["parameters"]
            doc["parameters"].update(extra)
        doc["fit"]["position_force"] = self.position.to_dict()
        return doc

    def plot(self, ax: Any = None) -> Any:
        """The static fit's figure with the position force under it, or ``g(x)`` alone into ``ax``.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw the position force ``g(x)`` [N, N m on a rotary axis] against position [mm,
            mrad] with the pass-demeaned force of the fitted samples into this Axes (or a
            sequence of one). Without it, a new figure: the friction-velocity map of each
            direction [m/s, N] with its residuals and, when a position force was found,
            ``g(x)`` across the bottom (:func:`~ident.fitting.static.plots.plot_static_fit`).
            The signed map alone into one Axes: ``StaticFitResult.plot(fit, ax)``.

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.

        Raises
        ------
        InputError
            ``ax`` is not one Axes (a grid of them, say).
        """
        from ident.fitting.static.plots import plot_position_force, plot_static_fit
        from ident.plotting import single_axes
        if ax is None:
            return plot_static_fit(self)
        target = single_axes(ax, "the position force g(x) against position")
        plot_position_force(self.position, target, unit_system(self.axis))
        return target.figure


def _sensitivity(force: PeriodicForce | TabulatedForce, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``dg/dtheta`` at positions ``x`` [m], one column per parameter [N per unit].

    Periodic: ``theta = (a_1..a_H, b_1..b_H, pitch)`` with ``g = sum a_j sin(w_j x) +
    b_j cos(w_j x)``; table: the knot values in a zero-mean basis (the constant belongs to
    the plateau levels, as in the fit of the table).
    """
    if isinstance(force, PeriodicForce):
        harmonics = tuple(int(h) for h in force.harmonics)
        amp, phase = np.asarray(force.amplitude, dtype=float), np.asarray(force.phase, dtype=float)
        a, b = amp * np.cos(phase), amp * np.sin(phase)
        design = _periodic_design(x, force.pitch, harmonics)
        w = 2.0 * math.pi * np.asarray(harmonics, dtype=float) / force.pitch
        arg = np.outer(x, w)
        dpitch = (-(arg / force.pitch) * (a * np.cos(arg) - b * np.sin(arg))).sum(axis=1)
        return np.concatenate([design, dpitch[:, None]], axis=1)
    knots = len(force.knots)
    basis = np.column_stack([TabulatedForce(tuple(force.knots), tuple(np.eye(knots)[i])).force(x)
                             for i in range(knots)])
    q = np.linalg.qr(np.concatenate([np.ones((knots, 1)), np.eye(knots)], axis=1))[0][:, 1:]
    return np.asarray(basis @ q, dtype=np.float64)


def plateau_covariance(
    dataset: Dataset, position: PositionForceFit, plateaus: Sequence[Plateau],
) -> NDArray[np.float64] | None:
    """Covariance [N^2] of the plateau means of ``F - g(x)`` from the uncertainty of ``g``.

    Parameters
    ----------
    dataset : Dataset
        The record ``g`` was fitted on.
    position : PositionForceFit
        The fitted position force (with its passes).
    plateaus : sequence of Plateau
        The plateaus whose means are fitted, in that order.

    Returns
    -------
    ndarray or None
        ``(n, n)`` covariance ``D C D^T``, ``D_jk = mean over plateau j of dg/dtheta_k``;
        None when no position force was fitted.

    Notes
    -----
    An error ``dtheta`` of ``g``'s parameters moves every plateau mean by
    ``-mean_j(dg/dtheta) dtheta``: a slow plateau covers part of a pitch and keeps the
    error of ``g`` there, and the plateaus of both directions at one speed take nearly the
    same shift. A direction-dependent map cannot tell such a shift from its levels, and
    the plateaus' scatter does not show it, so the static fit adds this covariance to that
    of its plateau means (``fit_stribeck(..., plateau_covariance=...)``). The covariance of
    ``theta`` is that of :func:`fit_position_force`'s standard errors.

    Examples
    --------
    >>> t = np.arange(0.0, 12.0, 1e-3)
    >>> v = np.where((t // 3) % 2 == 0, 0.02, -0.02)
    >>> x = np.concatenate([[0.0], np.cumsum(v[:-1]) * 1e-3])
    >>> noise = np.random.default_rng(0).normal(0.0, 0.05, t.size)
    >>> d = Dataset(time=t, position=x, force=np.sign(v) * 21.0 + 1.5 * np.sin(2 * np.pi * x / 0.012) + noise)
    >>> from ident.fitting.position import fit_position_force
    >>> from ident.fitting.plateaus import find_plateaus
    >>> g = fit_position_force(d)
    >>> ps = find_plateaus(d, position_force=g.force_function)
    >>> c = plateau_covariance(d, g, ps)
    >>> c.shape == (len(ps), len(ps)), bool(np.all(np.diag(c) >= 0))
    (True, True)
    """
    force = position.force
    if force is None or not position.passes:
        return None
    data = _passes(dataset, position.passes)
    jac = data.demean(_sensitivity(force, data.x))
    residual = data.demean(data.force - position.force_function(data.x))
    cov, _ = _parameter_covariance(jac, residual, data)
    t = np.asarray(dataset.time, dtype=float)
    x = np.asarray(dataset.position, dtype=float)
    rows = []
    for p in plateaus:
        i0, i1 = np.searchsorted(t, [p.t_start, p.t_stop], side="left")
        rows.append(_sensitivity(force, x[i0:i1 + 1]).mean(axis=0))
    d = np.array(rows)
    return np.asarray(d @ cov @ d.T, dtype=np.float64)



__all__ = [
    "KINDS",
    "POSITION_HINT",
    "TABLE_HINT",
    "Harmonic",
    "PositionForceFit",
    "StaticPositionFit",
    "check_kind",
    "table_warning",
    "fit_position_force",
    "plateau_covariance",
    "position_force_warning",
]
