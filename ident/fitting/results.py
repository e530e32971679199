"""Shared pieces of fit results: parameter estimates with uncertainties, information criteria,
and lmfit-style text reports (the least-squares bookkeeping is :mod:`ident.fitting.lsq`).

Every fit of the package returns a frozen result object whose parameters are
:class:`ParameterEstimate` rows: value, standard error (or the reason it is missing:
fixed, at a bound, not identifiable), unit and one-line meaning, taken from the model's
parameter table.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.fitting.lsq import covariance_from_jacobian, linear_least_squares  # noqa: F401 (re-exported)
from ident.models.parameters import MAX_RELATIVE_STDERR, ParameterSpec  # noqa: F401 (re-exported)

# A nonlinear shape parameter (F_s, v_s, delta of the Stribeck map) whose relative standard error
# exceeds MAX_RELATIVE_STDERR is reported as not identifiable; a coefficient the map is linear in
# (F_c, sigma_2) keeps its standard error and gets a note that it does not tell the value from 0
# (ident.fitting.static.identifiability.flag_and_estimate).
#: Correlations above this (in magnitude) are listed in reports.
REPORT_CORRELATION = 0.9


def format_value(value: float, stderr: float | None = None) -> str:
    """A value with as many decimals as its standard error warrants (two significant digits).

    Examples
    --------
    >>> format_value(20.000076, 0.00074), format_value(95.1089, 0.1085), format_value(2e-3)
    ('20.00008', '95.11', '0.002')
    >>> format_value(-5.6427e-05, 2.76e-06), format_value(1234.5, 120.0)
    ('-5.64e-05', '1230')

    A value smaller than its standard error keeps two significant digits (never rounded to 0):

    >>> format_value(1.68637e7, 2.3e9), format_value(1.00089, 470.0), format_value(0.5, 0.6)
    ('1.7e+07', '1.0', '0.50')
    """
    if stderr is None or not math.isfinite(stderr) or stderr <= 0 or not math.isfinite(value):
        return f"{value:.6g}"
    if value != 0.0 and abs(value) < stderr:
        return f"{value:#.2g}".rstrip(".")  # two digits, a trailing zero kept ("1.0"), no bare point
    decimals = 1 - int(math.floor(math.log10(stderr)))
    if (abs(value) >= 1e-3 or value == 0.0) and decimals <= 9:
        if decimals < 0:
            return f"{round(value, decimals):.0f}"
        return f"{value:.{decimals}f}"
    digits = max(int(math.floor(math.log10(abs(value)))) - int(math.floor(math.log10(stderr))) + 2, 2) \
        if value != 0 else 2
    return f"{value:.{min(digits, 9) - 1}e}"


@dataclass(frozen=True)
class ParameterEstimate:
    """One fitted (or fixed) parameter.

    Parameters
    ----------
    name : str
        Model-file name (``F_c``, ``sigma_2_neg``, ``mass``...).
    value : float
        Estimate, in ``unit``.
    stderr : float or None
        One-sigma standard error, or None when it cannot be given (see ``note``).
    unit : str
        SI unit.
    description : str
        One line saying what the parameter is.
    fixed : bool
        True when the value was given, not fitted.
    identifiable : bool
        False when the data cannot determine the parameter.
    note : str
        Why the standard error is missing or what to make of the value ("" if nothing).

    Examples
    --------
    >>> p = ParameterEstimate("F_c", 20.01, 0.02, "N", "Coulomb friction level")
    >>> p.line()
    'F_c         =       20.010 +/- 0.02      N      (0.1 %)    Coulomb friction level'
    >>> round(p.relative_stderr, 4)
    0.001
    """

    name: str
    value: float
    stderr: float | None
    unit: str = ""
    description: str = ""
    fixed: bool = False
    identifiable: bool = True
    note: str = ""

    @property
    def relative_stderr(self) -> float | None:
        """``stderr / |value|`` (None without a standard error or for a zero value)."""
        if self.stderr is None or self.value == 0.0:
            return None
        return abs(self.stderr / self.value)

    def line(self) -> str:
        """One report line: ``name = value +/- stderr unit (rel %)  meaning [note]``."""
        # A value its data do not determine (flagged so): its standard error, however large, is no
        # rounding for it, and it goes to the note.
        undetermined = not self.identifiable and self.stderr is not None and not self.fixed
        shown = None if undetermined else self.stderr
        value = format_value(self.value, shown)
        if shown is not None:
            rel = self.relative_stderr
            rel_text = f"({100 * rel:.2g} %)" if rel is not None else ""
            body = f"{self.name:<11} = {value:>12} +/- {shown:<9.2g} {self.unit:<6} {rel_text:<10}"
        else:
            why = "(fixed)" if self.fixed else "(no stderr)"
            body = f"{self.name:<11} = {value:>12}     {why:<9} {self.unit:<6} {'':<10}"
        text = f"{body} {self.description}".rstrip()
        note = self.note
        if undetermined:
            note = f"{note}; " if note else ""
            note += f"standard error {self.stderr:.2g} {self.unit}"
        if note:
            text += f"  [{note}]"
        return text

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        out: dict[str, Any] = {"value": self.value, "stderr": self.stderr, "unit": self.unit}
        if self.fixed:
            out["fixed"] = True
        if not self.identifiable:
            out["identifiable"] = False
        if self.note:
            out["note"] = self.note
        return out


@dataclass(frozen=True)
class ModelComparison:
    """One row of a model comparison: how well a model explains the same data.

    Parameters
    ----------
    model : str
        Model label (``stribeck``, ``coulomb-viscous``...).
    n_samples : int
        Number of residuals (plateaus or decimated samples).
    n_parameters : int
        Number of fitted parameters (those that ended at a bound of their range not counted).
    rss : float
        (Weighted) residual sum of squares [-] weighted by the points' standard errors, [N^2]
        unweighted.
    rmse : float
        Root-mean-square force residual [N] (unweighted).
    aic, bic : float
        Akaike and Bayesian information criteria [-], ``n ln(rss/n) + 2k`` and
        ``n ln(rss/n) + k ln n`` (lmfit's convention).
    at_bound : tuple of str
        Parameters that ended at a bound of their range: held there, not counted in
        ``n_parameters``.
    refit : bool
        True when the row is the model refitted on the comparison's common weights, whose
        values can differ from those of the fit it stands for (plateau route).

    Examples
    --------
    >>> row = ModelComparison.from_rss("stribeck", 40, 5, 36.0, 0.1)
    >>> round(row.aic, 2), round(row.bic, 2)
    (5.79, 14.23)
    """

    model: str
    n_samples: int
    n_parameters: int
    rss: float
    rmse: float
    aic: float
    bic: float
    at_bound: tuple[str, ...] = ()
    refit: bool = False

    @classmethod
    def from_rss(cls, model: str, n: int, k: int, rss: float, rmse: float,
                 at_bound: Sequence[str] = (), refit: bool = False) -> ModelComparison:
        """Build a row from the residual sum of squares (``at_bound``: the parameters not counted in ``k``;
        ``refit``: the model refitted on the comparison's weights)."""
        aic, bic = information_criteria(rss, n, k)
        return cls(model, int(n), int(k), float(rss), float(rmse), aic, bic, tuple(at_bound), bool(refit))

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready); ``at_bound`` only where a parameter ended at a bound, ``refit``
        only where the row is a refit."""
        out: dict[str, Any] = {"model": self.model, "n_samples": self.n_samples, "n_parameters": self.n_parameters,
                               "rss": self.rss, "rmse": self.rmse, "aic": self.aic, "bic": self.bic}
        if self.at_bound:
            out["at_bound"] = list(self.at_bound)
        if self.refit:
            out["refit"] = True
        return out


def information_criteria(rss: float, n: int, k: int) -> tuple[float, float]:
    """AIC and BIC of a least-squares fit, ``n ln(rss/n) + 2k`` and ``n ln(rss/n) + k ln n``.

    Parameters
    ----------
    rss : float
        Residual sum of squares (weighted when the fit is weighted).
    n : int
        Number of residuals.
    k : int
        Number of fitted parameters.

    Examples
    --------
    >>> [round(x, 3) for x in information_criteria(10.0, 100, 2)]
    [-226.259, -221.048]
    """
    rss = max(float(rss), np.finfo(float).tiny)
    base = n * math.log(rss / n)
    return base + 2.0 * k, base + k * math.log(n)


def correlation_matrix(cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """Correlation matrix of a covariance matrix.

    Examples
    --------
    >>> correlation_matrix(np.array([[4.0, 1.0], [1.0, 1.0]])).round(2)
    array([[1. , 0.5],
           [0.5, 1. ]])
    """
    sd = np.sqrt(np.diag(cov))
    return cov / np.outer(sd, sd)


def estimates(
    names: Sequence[str],
    values: Sequence[float],
    cov: NDArray[np.float64] | None,
    specs: Sequence[ParameterSpec],
    notes: dict[str, str] | None = None,
    unidentifiable: Iterable[str] = (),
) -> tuple[ParameterEstimate, ...]:
    """Parameter rows from values and covariance, with table units and meanings.

    Parameters
    ----------
    names : sequence of str
        Parameter names, in the order of ``values`` and ``cov``.
    values : sequence of float
        Estimates.
    cov : ndarray or None
        Covariance (None: no standard errors).
    specs : sequence of ParameterSpec
        Table row of each parameter (same order).
    notes : dict, optional
        Note per parameter name.
    unidentifiable : iterable of str
        Names the data cannot determine: their standard error is dropped.

    Examples
    --------
    >>> spec = ParameterSpec("F_c", "N", 0.0, math.inf, 20.0, "Coulomb friction level")
    >>> estimates(["F_c"], [20.0], np.array([[0.0004]]), [spec])[0].stderr
    0.02
    """
    notes = dict(notes or {})
    bad = set(unidentifiable)
    out = []
    for i, (name, value, spec) in enumerate(zip(names, values, specs)):
        stderr: float | None = None
        if cov is not None and name not in bad:
            var = float(cov[i, i])
            stderr = math.sqrt(var) if var >= 0 and math.isfinite(var) else None
        identifiable = name not in bad
        note = notes.get(name, "")
        if stderr is None and not note:
            note = "not identifiable from these data" if not identifiable else "covariance not available"
        out.append(ParameterEstimate(name, float(value), stderr, spec.unit, spec.description,
                                     identifiable=identifiable, note=note))
    return tuple(out)


def on_axis(params: Sequence[ParameterEstimate], axis: str) -> tuple[ParameterEstimate, ...]:
    """The estimates with their units named for an axis kind (:func:`ident.units.render_unit`).

    Estimates carry the linear SI unit of their parameter table row; on a rotary axis the
    same numbers are in rad, N m, kg m^2 (the fits are unit-agnostic).

    Examples
    --------
    >>> rows = on_axis([ParameterEstimate("sigma_2", 0.5, 0.01, "N s/m"),
    ...                 ParameterEstimate("mass", 0.02, None, "kg", "moving mass of the axis")], "rotary")
    >>> [p.unit for p in rows], rows[1].description
    (['N m s/rad', 'kg m^2'], 'moment of inertia of the joint')
    """
    from dataclasses import replace

    from ident.modelfile import describe
    from ident.units import render_unit

    def meaning(p: ParameterEstimate) -> str:
        # The table row's words on this axis kind where they differ (a torque, an inertia).
        for name in (p.name, p.name.rsplit("_", 1)[0]):  # W_3: the row of W
            try:
                spec = describe(name)
            except KeyError:
                continue
            return spec.description_for(axis) if p.description == spec.description else p.description
        return p.description

    return tuple(replace(p, unit=render_unit(p.unit, axis), description=meaning(p)) for p in params)


@dataclass(frozen=True)
class FitSummary:
    """What every fit reports besides its parameters.

    Parameters
    ----------
    method : str
        How the fit was made (``plateaus + weighted NLS``, ``IDIM-LS``...).
    n_samples : int
        Number of residuals.
    rmse : float
        Root-mean-square residual [N] (unweighted).
    rss : float
        Residual sum of squares used by the criteria (weighted when the fit is).
    aic, bic : float
        Information criteria.
    condition : float
        Condition number of the column-scaled Jacobian / observation matrix.
    source : str
        Data source (file name).
    warnings : tuple of str
        What the user should know (identifiability, reversals, bounds).
    uncertainty : str
        How the standard errors were obtained ("" when not stated).
    scatter : float or None
        Scatter of the points beyond their own standard errors, added to every point's
        error before the fit [N] (plateau route; None where not estimated).

    Examples
    --------
    >>> FitSummary("IDIM-LS", 100, 1.5, 225.0, 1.0, 2.0, 26.0).to_dict()["rmse"]
    1.5
    """

    method: str
    n_samples: int
    rmse: float
    rss: float
    aic: float
    bic: float
    condition: float
    source: str = ""
    warnings: tuple[str, ...] = field(default_factory=tuple)
    uncertainty: str = ""
    scatter: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready; an infinite condition number becomes None)."""
        out = {"method": self.method, "n_samples": self.n_samples, "rmse": self.rmse, "rss": self.rss,
               "aic": self.aic, "bic": self.bic,
               "condition_number": self.condition if math.isfinite(self.condition) else None,
               "source": self.source, "warnings": list(self.warnings)}
        if self.uncertainty:
            out["uncertainty"] = {"method": self.uncertainty, "scatter": self.scatter}
        return out


def parameter_table(params: Sequence[ParameterEstimate]) -> str:
    """The parameter block of a report, one line per parameter.

    Examples
    --------
    >>> print(parameter_table([ParameterEstimate("mass", 20.0, None, "kg", "moving mass", fixed=True)]))
    mass        =           20     (fixed)   kg                moving mass
    """
    return "\n".join(p.line() for p in params)


def correlation_lines(
    names: Sequence[str], corr: NDArray[np.float64] | None, threshold: float = REPORT_CORRELATION
) -> list[str]:
    """Report lines for the strongest correlations (``|r| >= threshold``), largest first.

    Examples
    --------
    >>> correlation_lines(["a", "b"], np.array([[1.0, -0.97], [-0.97, 1.0]]))
    ['C(a, b) = -0.970']
    """
    if corr is None:
        return []
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            r = float(corr[i, j])
            if math.isfinite(r) and abs(r) >= threshold:
                pairs.append((abs(r), f"C({names[i]}, {names[j]}) = {r:+.3f}".replace("+", "")))
    return [text for _, text in sorted(pairs, reverse=True)]


def comparison_lines(rows: Sequence[ModelComparison], chosen: str) -> list[str]:
    """Report lines of a model comparison, the preferred model (lowest BIC) marked.

    The row of the model reported above it is marked ``fitted``, or ``fitted (refit on the
    common weights)`` when the row is a refit whose values differ from the reported fit's.

    Examples
    --------
    >>> rows = [ModelComparison.from_rss("stribeck", 40, 5, 36.0, 0.1),
    ...         ModelComparison.from_rss("coulomb-viscous", 40, 2, 400.0, 0.3)]
    >>> print(comparison_lines(rows, "stribeck")[1])
      stribeck           5     40     0.1       5.8      14.2  fitted, lowest BIC
    >>> print(comparison_lines([ModelComparison.from_rss("stribeck", 40, 4, 36.0, 0.1, ("sigma_2",))], "")[1])
      stribeck           4     40     0.1       3.8      10.5  lowest BIC, k without sigma_2 (at a bound)
    >>> print(comparison_lines([ModelComparison.from_rss("stribeck", 40, 5, 36.0, 0.1, refit=True)], "stribeck")[1])
      stribeck           5     40     0.1       5.8      14.2  fitted (refit on the common weights), lowest BIC
    """
    if not rows:
        return []
    best = min(rows, key=lambda r: r.bic).model
    out = [f"  {'model':<16} {'k':>3} {'n':>6} {'rmse':>7} {'AIC':>9} {'BIC':>9}"]
    for r in rows:
        tags = []
        if r.model == chosen:
            tags.append("fitted (refit on the common weights)" if r.refit else "fitted")
        if r.model == best:
            tags.append("lowest BIC")
        if r.at_bound:
            tags.append(f"k without {', '.join(r.at_bound)} (at a bound)")
        out.append(f"  {r.model:<16} {r.n_parameters:>3} {r.n_samples:>6} {r.rmse:>7.3g} {r.aic:>9.1f} {r.bic:>9.1f}"
                   + (f"  {', '.join(tags)}" if tags else ""))
    return out
