"""Static friction fits: the friction-velocity map, and mass and offset by inverse dynamics.

Two routes, one result type (:class:`StaticFitResult`):

* **Plateaus** (:func:`fit_stribeck`): the constant-velocity plateaus of a record
  (:func:`~ident.fitting.plateaus.find_plateaus`) give points ``(v_j, F_j)`` with
  standard errors; ``F_j = F_ss(v_j) [+ offset]`` is fitted by bounded, weighted
  nonlinear least squares. The weights are the effective variances
  ``sigma_F^2 + (dF_ss/dv sigma_v)^2`` (errors in both coordinates).
* **Inverse dynamics** (:func:`fit_inverse_dynamics`), for any trajectory, as IDIM-LS
  does it (Gautier; the EMPS benchmark): the position is low-pass filtered forwards and
  backwards (4th-order Butterworth, ``filtfilt``), differentiated twice by central
  differences, and every column of ``F_motor = mass a + F_ss(v) + offset`` is decimated
  (parallel filtering with an order-8 Chebyshev filter run both ways, then one sample in
  ``decimation`` kept). Linear models (Coulomb-viscous) are solved by least squares in
  one step, exactly IDIM-LS; the Stribeck map by nonlinear least squares on the same
  decimated columns.

Starting values need no user guess: for a grid of ``(v_s, delta)`` the model is linear in
the other parameters (``F_c``, ``F_s``, ``sigma_2``, mass, offset), so each grid point is a
linear least-squares problem; the best one starts the nonlinear fit.

Uncertainties are ``s^2 (J^T J)^-1`` (lmfit's scaled covariance); a parameter at a bound
has none, and ``F_s``, ``v_s``, ``delta`` are flagged as not identifiable when no data lie
in the Stribeck region or their standard errors exceed their values.

A record at one sliding speed (plateau speeds, or quasi-steady sliding samples, spanning
less than ``MIN_SPEED_SPAN``: a reciprocating tribometer) cannot tell viscous from Coulomb
friction (``sgn v`` and ``v`` are the same regressor up to a constant) nor show the
Stribeck curve. Fitting them anyway turns drifts between strokes into a huge ``sigma_2``
and a meaningless ``F_c``. Such a record gets the friction level alone, ``F_c`` at the
recorded speed, written as a coulomb-viscous model with ``sigma_2`` held at 0 (fixed,
flagged not identifiable), and a warning that says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.dataset import Dataset
from ident.errors import FitError, InputError
from ident.fitting.plateaus import Plateau, find_plateaus, plateau_arrays
from ident.modelfile import OFFSET_PARAMETER
from ident.fitting.results import (
    MAX_RELATIVE_STDERR,
    FitSummary,
    ModelComparison,
    ParameterEstimate,
    comparison_lines,
    correlation_lines,
    correlation_matrix,
    covariance_from_jacobian,
    information_criteria,
    linear_least_squares,
    parameter_table,
)
from ident.models.parameters import ParameterSpec, spec_by_name
from ident.models.plant import PLANT_PARAMETERS
from ident.models.static import STRIBECK_PARAMETERS, AsymmetricStribeck, CoulombViscous, StaticMap, Stribeck

MODELS = ("stribeck", "coulomb-viscous")
ROUTES = ("auto", "plateaus", "inverse-dynamics")
SIDE_PARAMETERS = {"stribeck": ("F_c", "F_s", "v_s", "delta", "sigma_2"), "coulomb-viscous": ("F_c", "sigma_2"),
                   # internal: the friction level alone, for records at one speed (written as
                   # coulomb-viscous with sigma_2 held at 0, see _speed_span_warning)
                   "coulomb": ("F_c",)}
STRIBECK_ONLY = ("F_s", "v_s", "delta")
MASS_SPEC = spec_by_name(PLANT_PARAMETERS, "mass")
OFFSET_SPEC = OFFSET_PARAMETER
#: Fewest plateaus per direction below the Stribeck velocity for F_s, v_s, delta.
MIN_STRIBECK_PLATEAUS = 2
#: Fewest decimated samples per direction below the Stribeck velocity (inverse dynamics).
MIN_STRIBECK_SAMPLES = 20
#: Inverse dynamics: a sample is quasi-steady when its speed changes by less than v_s / 2 in this time [s].
STEADY_TIME = 0.1
#: The sliding speeds of a record must span at least this factor (fastest / slowest, per
#: direction) for viscous friction to be told from Coulomb friction (and F_s, v_s, delta
#: from both); a record at one speed gives the friction level only.
MIN_SPEED_SPAN = 2.0
_DELTA_GRID = (0.5, 1.0, 1.5, 2.0, 3.0)
_N_VS_GRID = 25


# --------------------------------------------------------------------------- parameter layout


@dataclass(frozen=True)
class _Layout:
    """Which parameters a fit has, in which order; ``v_s`` is fitted as ``ln v_s``."""

    model: str
    asymmetric: bool
    mass: bool
    offset: bool

    @property
    def sides(self) -> tuple[str, ...]:
        return ("_pos", "_neg") if self.asymmetric else ("",)

    @property
    def side_names(self) -> tuple[str, ...]:
        return SIDE_PARAMETERS[self.model]

    @property
    def names(self) -> tuple[str, ...]:
        out = [n + s for s in self.sides for n in self.side_names]
        if self.mass:
            out.append("mass")
        if self.offset:
            out.append("offset")
        return tuple(out)

    @property
    def n_friction(self) -> int:
        return len(self.sides) * len(self.side_names)

    def spec(self, name: str) -> ParameterSpec:
        if name == "mass":
            return MASS_SPEC
        if name == "offset":
            return OFFSET_SPEC
        return spec_by_name(STRIBECK_PARAMETERS, name)

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        lo, hi = [], []
        for name in self.names:
            spec = self.spec(name)
            a, b = spec.lower, spec.upper
            if name.startswith("v_s"):
                a, b = math.log(a), math.log(b)
            lo.append(a)
            hi.append(b)
        return np.array(lo), np.array(hi)

    def external(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Internal vector (``ln v_s``) -> parameter values."""
        out = np.array(z, dtype=float)
        for i, name in enumerate(self.names):
            if name.startswith("v_s"):
                out[i] = math.exp(z[i])
        return out

    def internal(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.array(values, dtype=float)
        for i, name in enumerate(self.names):
            if name.startswith("v_s"):
                out[i] = math.log(values[i])
        return out

    def side_masks(self, v: NDArray[np.float64]) -> list[NDArray[np.bool_]]:
        if not self.asymmetric:
            return [np.ones(v.shape, dtype=bool)]
        return [v >= 0, v < 0]


def _side_friction(
    model: str, p: Sequence[float], v: NDArray[np.float64], jac: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64]]:
    """``F_ss(v)``, its Jacobian with respect to the internal side parameters, and dF/dv.

    Stribeck internal parameters: ``F_c, F_s, ln v_s, delta, sigma_2``.
    """
    sgn = np.sign(v)
    av = np.abs(v)
    if model == "coulomb":
        return p[0] * sgn, (sgn[:, None] if jac else None), np.zeros(v.shape)
    if model == "coulomb-viscous":
        F_c, sigma_2 = p
        force = F_c * sgn + sigma_2 * v
        J = np.column_stack([sgn, v]) if jac else None
        return force, J, np.full(v.shape, sigma_2)
    F_c, F_s, ln_vs, delta, sigma_2 = p
    v_s = math.exp(ln_vs)
    u = av / v_s
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ud = np.where(u > 0, u ** delta, 0.0)
        E = np.exp(-ud)
        lnu = np.where(u > 0, np.log(np.where(u > 0, u, 1.0)), 0.0)
        dFdv = np.where(av > 0, -(F_s - F_c) * E * delta * ud / np.where(av > 0, av, 1.0), 0.0) + sigma_2
    force = sgn * (F_c + (F_s - F_c) * E) + sigma_2 * v
    J = None
    if jac:
        J = np.column_stack([
            sgn * (1.0 - E),
            sgn * E,
            sgn * (F_s - F_c) * E * delta * ud,
            -sgn * (F_s - F_c) * E * ud * lnu,
            v,
        ])
    return force, J, dFdv


def _friction(
    layout: _Layout, z: NDArray[np.float64], v: NDArray[np.float64], jac: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64]]:
    """Friction of the layout's sides at ``v`` with Jacobian (friction columns only)."""
    k = len(layout.side_names)
    force = np.zeros(v.shape)
    dfdv = np.zeros(v.shape)
    J = np.zeros((len(v), layout.n_friction)) if jac else None
    for s, mask in enumerate(layout.side_masks(v)):
        if not np.any(mask):
            continue
        f, j, d = _side_friction(layout.model, z[s * k:(s + 1) * k], v[mask], jac)
        force[mask] = f
        dfdv[mask] = d
        if J is not None and j is not None:
            J[np.ix_(mask, np.arange(s * k, (s + 1) * k))] = j
    return force, J, dfdv


def static_model(layout_model: str, values: dict[str, float], asymmetric: bool) -> StaticMap:
    """The static map object of fitted values.

    Examples
    --------
    >>> static_model("coulomb-viscous", {"F_c": 20.0, "sigma_2": 200.0}, False)
    CoulombViscous(F_c=20.0, sigma_2=200.0)
    """
    def side(suffix: str) -> Stribeck:
        F_c = values["F_c" + suffix]
        if layout_model in ("coulomb-viscous", "coulomb"):
            return Stribeck(F_c=F_c, F_s=F_c, v_s=1.0, delta=1.0, sigma_2=values.get("sigma_2" + suffix, 0.0))
        return Stribeck(F_c=F_c, F_s=values["F_s" + suffix], v_s=values["v_s" + suffix],
                        delta=values["delta" + suffix], sigma_2=values["sigma_2" + suffix])

    if asymmetric:
        return AsymmetricStribeck(side("_pos"), side("_neg"))
    if layout_model in ("coulomb-viscous", "coulomb"):
        return CoulombViscous(F_c=values["F_c"], sigma_2=values.get("sigma_2", 0.0))
    return side("")


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class StaticValidation:
    """The fitted model on another record.

    Parameters
    ----------
    relative_error_pct : float
        ``100 norm(F - F_hat) / norm(F)`` [%] (the EMPS benchmark's relative error).
    rmse : float
        Root-mean-square force error [N].
    n_samples : int
        Number of compared values (decimated samples or plateaus).
    method : str
        What was compared.
    source : str
        The validation record.

    Examples
    --------
    >>> StaticValidation(5.98, 3.4, 2480, "inverse dynamics", "pulses.mat").line()
    'validation on pulses.mat: relative force error 5.98 % (rmse 3.4 N, 2480 samples, inverse dynamics)'
    """

    relative_error_pct: float
    rmse: float
    n_samples: int
    method: str
    source: str = ""

    def line(self) -> str:
        """One report line."""
        return (f"validation on {self.source or 'record'}: relative force error {self.relative_error_pct:.3g} % "
                f"(rmse {self.rmse:.3g} N, {self.n_samples} samples, {self.method})")

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"relative_error_pct": self.relative_error_pct, "rmse": self.rmse, "n_samples": self.n_samples,
                "method": self.method, "source": self.source}


@dataclass(frozen=True, eq=False)
class InverseDynamicsData:
    """A trajectory prepared the IDIM-LS way (filtered, differentiated, decimated).

    Parameters
    ----------
    velocity : ndarray
        Filtered velocity at the full rate, border samples removed [m/s].
    acceleration : ndarray
        Filtered acceleration at the full rate, border samples removed [m/s^2].
    force : ndarray
        Decimated motor force [N].
    acceleration_d, velocity_d : ndarray
        Decimated acceleration [m/s^2] and velocity [m/s] (observation columns).
    time_d : ndarray
        Time of the decimated samples [s].
    cutoff_hz : float
        Cut-off of the position filter [Hz].
    decimation : int
        Decimation factor.
    border : int
        Samples dropped at each end (edge effects of filter and differences).
    """

    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    force: NDArray[np.float64]
    acceleration_d: NDArray[np.float64]
    velocity_d: NDArray[np.float64]
    time_d: NDArray[np.float64]
    cutoff_hz: float
    decimation: int
    border: int

    def decimate(self, columns: NDArray[np.float64]) -> NDArray[np.float64]:
        """Parallel filtering and decimation of full-rate columns (axis 0)."""
        return _decimate(columns, self.decimation)

    def processing(self) -> dict[str, Any]:
        """Settings as a plain dictionary."""
        return {"filter": "butterworth order 4, filtfilt", "cutoff_hz": self.cutoff_hz,
                "derivatives": "central differences", "decimation": self.decimation,
                "decimation_filter": "chebyshev I order 8, zero phase", "border_samples": self.border}


@dataclass(frozen=True, eq=False)
class StaticFitResult:
    """Result of a static friction fit.

    Attributes
    ----------
    model_name : str
        ``stribeck`` or ``coulomb-viscous``.
    asymmetric : bool
        Direction-dependent parameters (``_pos``, ``_neg``).
    route : str
        ``plateaus`` or ``inverse-dynamics``.
    parameters : tuple of ParameterEstimate
        Friction parameters, then ``mass`` and ``offset`` when fitted or given.
    fitted_names : tuple of str
        Names of the fitted parameters, in the order of ``correlation``.
    correlation : ndarray or None
        Correlation matrix of the fitted parameters.
    summary : FitSummary
        Residual statistics, criteria and warnings.
    comparison : tuple of ModelComparison
        Both models fitted on the same data.
    plateaus : tuple of Plateau
        Plateaus used (plateau route).
    points_velocity, points_force, points_stderr : ndarray
        What was fitted, for plots: plateau means, or for inverse dynamics the decimated
        velocity and ``F - mass a - offset`` (the friction seen in the record).
    processing : dict
        Filter and decimation settings (inverse dynamics).
    validation : StaticValidation or None
        Result of :meth:`validate` when requested.
    """

    model_name: str
    asymmetric: bool
    route: str
    parameters: tuple[ParameterEstimate, ...]
    fitted_names: tuple[str, ...]
    correlation: NDArray[np.float64] | None
    summary: FitSummary
    comparison: tuple[ModelComparison, ...] = ()
    plateaus: tuple[Plateau, ...] = ()
    points_velocity: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    points_force: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    points_stderr: NDArray[np.float64] | None = None
    processing: dict[str, Any] = field(default_factory=dict)
    validation: StaticValidation | None = None

    # ---- values

    def values(self) -> dict[str, float]:
        """Parameter values by name."""
        return {p.name: p.value for p in self.parameters}

    def stderr(self) -> dict[str, float | None]:
        """Standard errors by name (None where unavailable)."""
        return {p.name: p.stderr for p in self.parameters}

    def __getitem__(self, name: str) -> ParameterEstimate:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def model(self) -> StaticMap:
        """The fitted static map."""
        return static_model(self.model_name, self.values(), self.asymmetric)

    @property
    def mass(self) -> float | None:
        """Mass [kg] if estimated or given."""
        return self.values().get("mass")

    @property
    def offset(self) -> float:
        """Offset [N] (0 when not fitted)."""
        return self.values().get("offset", 0.0)

    def friction(self, v: ArrayLike) -> NDArray[np.float64]:
        """Fitted steady-state friction ``F_ss(v)`` [N] (no offset)."""
        return np.asarray(self.model.force(np.asarray(v, dtype=float)), dtype=float)

    @property
    def identifiable(self) -> bool:
        """True when every fitted parameter is determined by the data."""
        return all(p.identifiable for p in self.parameters)

    # ---- validation

    def validate(self, dataset: Dataset) -> "StaticFitResult":
        """This result with :attr:`validation` on another record (see :func:`validate_static`)."""
        from dataclasses import replace

        return replace(self, validation=validate_static(self, dataset))

    # ---- output

    def report(self) -> str:
        """Human-readable fit report (lmfit style)."""
        s = self.summary
        kind = self.model_name + (" (direction-dependent)" if self.asymmetric else "")
        head = f"static friction fit: {kind}, {self.route} route"
        if self.route == "plateaus":
            n_pos = sum(p.velocity > 0 for p in self.plateaus)
            head += f" ({len(self.plateaus)} plateaus: {n_pos} positive, {len(self.plateaus) - n_pos} negative)"
        else:
            pr = self.processing
            head += (f" (IDIM-LS: Butterworth {pr.get('cutoff_hz', 0):.4g} Hz filtfilt, central differences, "
                     f"decimation {pr.get('decimation')}, {s.n_samples} samples)")
        lines = [head]
        if s.source:
            lines.append(f"data: {s.source}")
        lines.append("parameters (value +/- standard error):")
        lines += ["  " + line for line in parameter_table(self.parameters).splitlines()]
        lines.append(f"fit: {s.method}; rmse {s.rmse:.4g} N over {s.n_samples} "
                     f"{'plateaus' if self.route == 'plateaus' else 'samples'}; "
                     f"condition number {s.condition:.3g}")
        corr = correlation_lines(self.fitted_names, self.correlation)
        if corr:
            lines.append("correlations |r| >= 0.9: " + "; ".join(corr))
        if self.comparison:
            lines.append("model comparison (same data):")
            lines += comparison_lines(self.comparison, self.model_name)
        if self.validation is not None:
            lines.append(self.validation.line())
        for w in s.warnings:
            lines.append(f"warning: {w}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The model-file document (DESIGN.md section 3)."""
        from ident.modelfile import model_to_dict

        values = self.values()
        plant = {k: values[k] for k in ("mass", "offset") if k in values}
        fit: dict[str, Any] = self.summary.to_dict()
        fit.update({
            "route": self.route,
            "asymmetric": self.asymmetric,
            "comparison": [row.to_dict() for row in self.comparison],
            "correlation": None if self.correlation is None else {
                "names": list(self.fitted_names),
                "matrix": np.round(self.correlation, 6).tolist()},
        })
        if self.route == "plateaus":
            fit["plateaus"] = [p.to_dict() for p in self.plateaus]
        if self.processing:
            fit["processing"] = dict(self.processing)
        if self.validation is not None:
            fit["validation"] = self.validation.to_dict()
        doc = model_to_dict(self.model, plant=plant, stderr=self.stderr(), fit=fit, name=self.model_name)
        if self.model_name == "coulomb-viscous":
            for key in list(doc["parameters"]):
                if key.removesuffix("_pos").removesuffix("_neg") in STRIBECK_ONLY:
                    del doc["parameters"][key]
        for p in self.parameters:
            entry = doc["parameters"].get(p.name)
            if entry is None:
                continue
            # The estimate's own flags (fixed, identifiable, note), as ParameterEstimate writes them.
            entry.update({k: v for k, v in p.to_dict().items() if k in ("fixed", "identifiable", "note")})
        return doc

    def plot(self, ax: Any = None) -> Any:
        """Friction-velocity map with the data, the fitted curve and residuals.

        Without ``ax`` a new figure with both directions on log velocity axes and the
        residuals is returned; with one matplotlib Axes the signed map is drawn on it.
        """
        from ident.report.static_plots import plot_static_fit

        return plot_static_fit(self, ax=ax)


# --------------------------------------------------------------------------- linear starts


def _grid_basis(layout: _Layout, v: NDArray[np.float64], v_s: float, delta: float) -> NDArray[np.float64]:
    """Friction columns of the layout for fixed ``v_s`` and ``delta`` (linear parameters)."""
    cols = []
    for mask in layout.side_masks(v):
        vv = np.where(mask, v, 0.0)
        sgn = np.sign(vv)
        if layout.model == "coulomb":
            cols += [sgn]
        elif layout.model == "coulomb-viscous":
            cols += [sgn, vv]
        else:
            E = np.exp(-(np.abs(vv) / v_s) ** delta)
            cols += [sgn * (1.0 - E), sgn * E, vv]
    return np.column_stack(cols)


def _values_from_linear(layout: _Layout, coef: NDArray[np.float64], v_s: float, delta: float) -> NDArray[np.float64]:
    """Full parameter vector (external values) from the linear coefficients of a grid point."""
    out = []
    n_lin = {"coulomb": 1, "coulomb-viscous": 2}.get(layout.model, 3)
    for s in range(len(layout.sides)):
        c = coef[s * n_lin:(s + 1) * n_lin]
        if layout.model == "coulomb":
            out += [c[0]]
        elif layout.model == "coulomb-viscous":
            out += [c[0], c[1]]
        else:
            out += [c[0], c[1], v_s, delta, c[2]]
    out += list(coef[len(layout.sides) * n_lin:])
    return np.array(out, dtype=float)


def _clip_to_bounds(layout: _Layout, values: NDArray[np.float64]) -> NDArray[np.float64]:
    lo, hi = layout.bounds()
    z = layout.internal(np.where(np.array([n.startswith("v_s") for n in layout.names]),
                                 np.maximum(values, 1e-300), values))
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    return np.clip(z, lo + 1e-9 * span, hi - 1e-9 * span)


# --------------------------------------------------------------------------- identifiability


def _flag_and_estimate(
    layout: _Layout, sol: "_Solution", values: dict[str, float], v: NDArray[np.float64], min_count: int,
    what: str, mass: float | None, level_only: str | None, a: NDArray[np.float64] | None = None,
):
    """Shared end of both routes: flag what the data cannot identify, refit without it, and
    build the parameter rows and warnings. Returns ``(sol, params, names, corr, warnings)``."""
    stderr0 = {n: (math.sqrt(sol.cov[i, i]) if sol.cov is not None and math.isfinite(sol.cov[i, i]) else None)
               for i, n in enumerate(layout.names)}
    bad, warnings, notes = _stribeck_flags(layout, values, stderr0, v, min_count, what, a=a)
    if bad:
        sol = sol.without(bad)
    params, names, corr = _estimates(sol, bad, notes, mass)
    if level_only:
        params = _level_only_rows(params, layout)
        warnings.insert(0, level_only)
    warnings += [f"{n} ended at a bound of its range" for n in sol.at_bound]
    return sol, params, names, corr, warnings


def _stribeck_flags(
    layout: _Layout, values: dict[str, float], stderr: dict[str, float | None], v: NDArray[np.float64],
    min_count: int, what: str, a: NDArray[np.float64] | None = None,
) -> tuple[set[str], list[str], dict[str, str]]:
    """Names the data cannot determine, warnings, and notes (Stribeck parameters only).

    ``a`` (inverse dynamics): accelerations of the samples; only quasi-steady samples
    count as Stribeck data, those whose speed changes by less than half of ``v_s`` in
    ``STEADY_TIME`` (a reversal sweeps through low speeds without showing the steady map).
    """
    bad: set[str] = set()
    warnings: list[str] = []
    notes: dict[str, str] = {}
    if layout.model != "stribeck":
        return bad, warnings, notes
    for suffix, mask in zip(layout.sides, layout.side_masks(v)):
        names = [n + suffix for n in STRIBECK_ONLY]
        side = {"_pos": "positive direction: ", "_neg": "negative direction: "}.get(suffix, "")
        speeds = np.abs(v[mask])
        v_s = values["v_s" + suffix]
        low = speeds < v_s
        if a is not None:
            low &= np.abs(a[mask]) * STEADY_TIME < 0.5 * v_s
            what_low = f"quasi-steady {what}"
        else:
            what_low = what
        n_low = int(np.sum(low))
        reasons = []
        if n_low < min_count:
            slowest = float(speeds.min()) if len(speeds) else math.nan
            detail = f"slowest |v| = {slowest:.3g} m/s, " if a is None else ""
            reasons.append(f"{side}only {n_low} {what_low} below the fitted v_s = {v_s:.3g} m/s "
                           f"({detail}need {min_count})")
        drop = values["F_s" + suffix] - values["F_c" + suffix]
        big = [n for n in names if stderr.get(n) is None
               or abs(stderr[n]) > MAX_RELATIVE_STDERR * abs(values[n])]
        if big and not reasons:
            reasons.append(f"{side}relative standard error above {100 * MAX_RELATIVE_STDERR:.0f} % for "
                           f"{', '.join(big)} (F_s - F_c = {drop:.3g} N)")
        if reasons:
            bad.update(names)
            for n in names:
                notes[n] = "not identifiable: no data in the Stribeck region" if n_low < min_count \
                    else "not identifiable: standard error exceeds the value"
            warnings.append(f"F_s, v_s, delta are not identifiable from these data ({'; '.join(reasons)}); "
                            "use --model coulomb-viscous, or add plateaus below the Stribeck velocity "
                            "(the other standard errors hold these three fixed)")
    return bad, warnings, notes


# --------------------------------------------------------------------------- one-speed records


def _speed_span_warning(asymmetric: bool, speeds: NDArray[np.float64], what: str) -> str | None:
    """Why the friction level is all these data give, or None when the speeds span enough.

    ``speeds``: signed sliding velocities (plateau means, or quasi-steady samples); their
    span is ``max |v| / min |v|`` per direction (both directions pooled for a symmetric
    map), robustly (5th to 95th percentile) for more than 20 values.

    Examples
    --------
    >>> print(_speed_span_warning(False, np.array([2.5e-4, -2.48e-4, 2.52e-4]), "plateaus"))  # doctest: +ELLIPSIS
    the plateaus span only |v| = 0.000248..0.000252 m/s (a factor 1.02; ...
    >>> _speed_span_warning(False, np.array([1e-3, -4e-3, 1e-2]), "plateaus") is None
    True
    """
    groups = [("", np.abs(speeds))] if not asymmetric else [(" (positive direction)", speeds[speeds > 0]),
                                                              (" (negative direction)", -speeds[speeds < 0])]
    narrow = []
    for label, s in groups:
        s = s[s > 0]
        if len(s) == 0:
            continue
        lo, hi = (float(np.percentile(s, 5)), float(np.percentile(s, 95))) if len(s) > 20 else \
            (float(s.min()), float(s.max()))
        if hi < MIN_SPEED_SPAN * lo:
            narrow.append(f"|v| = {lo:.3g}..{hi:.3g} m/s{label} (a factor {hi / lo:.3g}")
    if not narrow:
        return None
    return (f"the {what} span only {'; '.join(narrow)}; at least {MIN_SPEED_SPAN:g} is needed): viscous and "
            f"Coulomb friction cannot be told apart, nor F_s, v_s, delta found; fitted the friction level F_c with "
            f"sigma_2 held at 0 (model coulomb-viscous): F_c is the friction at the recorded speed, any viscous "
            f"part included; record several speeds (a factor {MIN_SPEED_SPAN:g} or more apart) for the full map")


def _level_only_rows(params: Sequence[ParameterEstimate], layout: _Layout) -> tuple[ParameterEstimate, ...]:
    """The rows of a ``coulomb`` (level-only) fit as a coulomb-viscous model: sigma_2 held at 0."""
    spec = spec_by_name(STRIBECK_PARAMETERS, "sigma_2")
    rows = []
    for p in params:
        if p.name.startswith("F_c"):
            p = ParameterEstimate(p.name, p.value, p.stderr, p.unit, p.description, p.fixed, p.identifiable,
                                  p.note or "the friction level at the recorded speed (viscous part included)")
        rows.append(p)
        if p.name.startswith("F_c"):
            rows.append(ParameterEstimate("sigma_2" + p.name[3:], 0.0, None, spec.unit, spec.description, fixed=True,
                                          identifiable=False, note="not identifiable: one sliding speed; held at 0"))
    return tuple(rows)


# --------------------------------------------------------------------------- generic solver


@dataclass(frozen=True, eq=False)
class _Solution:
    layout: _Layout
    values: NDArray[np.float64]
    cov: NDArray[np.float64] | None  # external coordinates, fitted parameters
    at_bound: tuple[str, ...]
    residual_w: NDArray[np.float64]  # weighted residuals
    residual: NDArray[np.float64]  # force residuals [N]
    condition: float
    jac: NDArray[np.float64]  # Jacobian of the weighted residuals, internal coordinates
    scale_cov: bool = True

    def without(self, names: set[str]) -> "_Solution":
        """The same solution with the covariance of the other parameters, ``names`` held fixed."""
        from dataclasses import replace

        names = set(names) | set(self.at_bound)
        keep = np.array([n not in names for n in self.layout.names])
        cov = None
        cond = math.inf
        if keep.any():
            cov_k, cond = covariance_from_jacobian(self.jac[:, keep], self.residual_w, scale=self.scale_cov)
            if cov_k is not None:
                d = np.array([self.values[i] if n.startswith("v_s") else 1.0
                              for i, n in enumerate(self.layout.names)])[keep]
                cov = np.full((len(keep), len(keep)), np.nan)
                cov[np.ix_(keep, keep)] = cov_k * np.outer(d, d)
        return replace(self, cov=cov, condition=cond)


def _solve(
    layout: _Layout,
    residual_fn: Any,
    z0_list: list[NDArray[np.float64]],
    scale_cov: bool,
    max_nfev: int = 400,
) -> _Solution:
    """Bounded nonlinear least squares from several starts; covariance at the best."""
    from scipy.optimize import least_squares

    lo, hi = layout.bounds()
    cache: dict[bytes, Any] = {}

    def evaluate(z: NDArray[np.float64]) -> Any:
        key = np.asarray(z, dtype=float).tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = residual_fn(z)
        return cache[key]

    best = None
    for z0 in z0_list:
        try:
            sol = least_squares(lambda z: evaluate(z)[0], z0, jac=lambda z: evaluate(z)[1],
                                bounds=(lo, hi), method="trf", x_scale="jac", tr_solver="lsmr", xtol=1e-10, ftol=1e-12,
                                gtol=1e-10, max_nfev=max_nfev)
        except (ValueError, np.linalg.LinAlgError) as exc:  # pragma: no cover - defensive
            raise FitError(f"least squares failed: {exc}") from None
        if not np.all(np.isfinite(sol.fun)):
            continue
        if best is None or sol.cost < best.cost:
            best = sol
    if best is None:
        raise FitError("the least-squares fit produced no finite residuals from any starting point")
    z = best.x
    rw, J, r = residual_fn(z)
    span = np.where(np.isfinite(hi - lo), hi - lo, np.abs(z) + 1.0)
    active = (np.abs(z - lo) < 1e-6 * span) | (np.abs(hi - z) < 1e-6 * span)
    free = ~active
    cov_free, cond = covariance_from_jacobian(J[:, free], rw, scale=scale_cov)
    values = layout.external(z)
    cov = None
    if cov_free is not None:
        # d(external)/d(internal): v_s = exp(ln v_s)
        d = np.array([values[i] if n.startswith("v_s") else 1.0 for i, n in enumerate(layout.names)])[free]
        cov = np.full((len(z), len(z)), np.nan)
        cov[np.ix_(free, free)] = cov_free * np.outer(d, d)
    at_bound = tuple(n for n, a in zip(layout.names, active) if a)
    return _Solution(layout, values, cov, at_bound, rw, r, cond, J, scale_cov)


def _estimates(
    sol: _Solution, unidentifiable: set[str], notes: dict[str, str], fixed_mass: float | None
) -> tuple[tuple[ParameterEstimate, ...], tuple[str, ...], NDArray[np.float64] | None]:
    layout = sol.layout
    rows = []
    for i, name in enumerate(layout.names):
        spec = layout.spec(name)
        stderr = None
        note = notes.get(name, "")
        if name in sol.at_bound:
            bound = spec.lower if abs(sol.values[i] - spec.lower) <= abs(sol.values[i] - spec.upper) else spec.upper
            note = note or f"at the bound {bound:g} {spec.unit}: no standard error"
        elif sol.cov is not None and math.isfinite(sol.cov[i, i]) and name not in unidentifiable:
            stderr = math.sqrt(max(sol.cov[i, i], 0.0))
        elif not note:
            note = "covariance not available (singular Jacobian)"
        rows.append(ParameterEstimate(name, float(sol.values[i]), stderr, spec.unit, spec.description,
                                      identifiable=name not in unidentifiable, note=note))
    if fixed_mass is not None:
        rows.append(ParameterEstimate("mass", float(fixed_mass), None, MASS_SPEC.unit, MASS_SPEC.description,
                                      fixed=True, note="given (--mass)"))
    names = tuple(n for n in layout.names if n not in sol.at_bound and n not in unidentifiable)
    corr = None
    if sol.cov is not None:
        idx = [layout.names.index(n) for n in names]
        sub = sol.cov[np.ix_(idx, idx)]
        if np.all(np.isfinite(sub)) and np.all(np.diag(sub) > 0):
            corr = correlation_matrix(sub)
    return tuple(rows), names, corr


def _check_model(model: str, route: str | None = None) -> None:
    if model not in MODELS:
        raise InputError(f"The 'model' parameter must be one of {', '.join(MODELS)}. Got {model!r} instead.")
    if route is not None and route not in ROUTES:
        raise InputError(f"The 'route' parameter must be one of {', '.join(ROUTES)}. Got {route!r} instead.")


def _offset_check(asymmetric: bool, offset: bool) -> None:
    if asymmetric and offset:
        raise InputError("--offset cannot be estimated with --asymmetric: a constant offset is indistinguishable "
                         "from the difference of F_c_pos and F_c_neg; drop one of the two options")


# --------------------------------------------------------------------------- plateau route


def fit_stribeck(
    plateaus: Sequence[Plateau],
    *,
    model: str = "stribeck",
    asymmetric: bool = False,
    offset: bool = False,
    source: str = "",
    compare: bool = True,
) -> StaticFitResult:
    """Fit a static friction map to constant-velocity plateaus.

    Parameters
    ----------
    plateaus : sequence of Plateau
        Plateau means with standard errors (:func:`~ident.fitting.plateaus.find_plateaus`).
    model : {"stribeck", "coulomb-viscous"}
        Static map: ``F_c, F_s, v_s, delta, sigma_2`` or ``F_c, sigma_2``.
    asymmetric : bool
        One parameter set per direction (suffixes ``_pos``, ``_neg``).
    offset : bool
        Also fit a constant force offset [N] (not with ``asymmetric``).
    source : str
        Data source, for the report.
    compare : bool
        Also fit the other model and compare (rmse, AIC, BIC).

    Returns
    -------
    StaticFitResult

    Raises
    ------
    InputError
        Too few plateaus for the model, or ``offset`` with ``asymmetric``.
    FitError
        The least-squares problem has no finite solution.

    Examples
    --------
    >>> from ident.models.static import stribeck_curve
    >>> v = np.r_[np.geomspace(2e-4, 0.1, 10), -np.geomspace(2e-4, 0.1, 10)]
    >>> F = stribeck_curve(v, 20.0, 25.0, 2e-3, 2.0, 50.0)
    >>> ps = [Plateau(0, 1, 1000, vi, 1e-8, Fi, 0.01) for vi, Fi in zip(v, F)]
    >>> res = fit_stribeck(ps)
    >>> {k: round(x, 4) for k, x in res.values().items()}
    {'F_c': 20.0, 'F_s': 25.0, 'v_s': 0.002, 'delta': 2.0, 'sigma_2': 50.0}
    """
    _check_model(model)
    _offset_check(asymmetric, offset)
    plateaus = tuple(plateaus)
    if not plateaus:
        raise InputError(f"{source or 'record'}: no constant-velocity plateaus to fit")
    narrow = _speed_span_warning(asymmetric, plateau_arrays(plateaus)["velocity"], "plateaus")
    best = _fit_plateaus(plateaus, "coulomb" if narrow else model, asymmetric, offset, source, narrow)
    rows = [best[1]]
    if compare and not narrow:
        other = "coulomb-viscous" if model == "stribeck" else "stribeck"
        try:
            rows.append(_fit_plateaus(plateaus, other, asymmetric, offset, source)[1])
        except (InputError, FitError):
            pass
    result = best[0]
    from dataclasses import replace

    return replace(result, comparison=tuple(sorted(rows, key=lambda r: MODELS.index(r.model))))


def _fit_plateaus(
    plateaus: tuple[Plateau, ...], model: str, asymmetric: bool, offset: bool, source: str,
    level_only: str | None = None,
) -> tuple[StaticFitResult, ModelComparison]:
    """One plateau fit; ``model`` ``coulomb`` with ``level_only`` (the warning) for a one-speed record."""
    layout = _Layout(model, asymmetric, mass=False, offset=offset)
    cols = plateau_arrays(plateaus)
    v, F = cols["velocity"], cols["force"]
    sF = np.nan_to_num(cols["force_stderr"], nan=0.0)
    sv = np.nan_to_num(cols["velocity_stderr"], nan=0.0)
    positive_se = sF[sF > 0]
    floor = 0.1 * float(np.median(positive_se)) if len(positive_se) else 1e-6 * max(float(np.max(np.abs(F))), 1.0)
    sF = np.maximum(sF, max(floor, 1e-12))
    # enough plateaus?
    need = len(layout.side_names)
    for suffix, mask in zip(layout.sides, layout.side_masks(v)):
        n = int(np.sum(mask))
        direction = {"_pos": " in the positive direction", "_neg": " in the negative direction"}.get(suffix, "")
        if n < need + 1:
            what = "a friction level" if model == "coulomb" else f"the {model} model"
            raise InputError(f"{source or 'record'}: {n} constant-velocity plateaus{direction}, {what} "
                             f"needs at least {need + 1}; record more speeds or use --model coulomb-viscous")
    if offset and not (np.any(v > 0) and np.any(v < 0)):
        raise InputError(f"{source or 'record'}: --offset needs plateaus in both directions")

    starts = _grid_starts(layout, v, F, 1.0 / sF, None, None)
    sigma = sF.copy()

    def residual_fn(z: NDArray[np.float64]) -> tuple[Any, Any, Any]:
        f, J, _ = _friction(layout, z, v)
        pred = f + (z[-1] if offset else 0.0)
        r = F - pred
        dpred = np.column_stack([J, np.ones_like(v)]) if offset else J
        return r / sigma, -dpred / sigma[:, None], r

    sol = None
    for _ in range(3):  # effective variance: errors in velocity through the local slope
        sol = _solve(layout, residual_fn, starts, scale_cov=True)
        _, _, dfdv = _friction(layout, layout.internal(sol.values), v, jac=False)
        sigma = np.sqrt(sF**2 + (dfdv * sv) ** 2)
        starts = [layout.internal(sol.values)]
    sol = _solve(layout, residual_fn, starts, scale_cov=True)
    values = dict(zip(layout.names, sol.values))
    sol, params, names, corr, warnings = _flag_and_estimate(layout, sol, values, v, MIN_STRIBECK_PLATEAUS, "plateaus",
                                                            None, level_only)
    if level_only:
        model = "coulomb-viscous"
    rss_w = float(np.sum(sol.residual_w**2))
    rmse = float(np.sqrt(np.mean(sol.residual**2)))
    k = len(layout.names) - len(sol.at_bound)
    aic, bic = information_criteria(rss_w, len(v), k)
    chi2_red = rss_w / max(len(v) - k, 1)
    summary = FitSummary(
        method=f"weighted bounded nonlinear least squares on plateau means (reduced chi-square {chi2_red:.3g})",
        n_samples=len(v), rmse=rmse, rss=rss_w, aic=aic, bic=bic, condition=sol.condition, source=source,
        warnings=tuple(warnings))
    result = StaticFitResult(
        model_name=model, asymmetric=asymmetric, route="plateaus", parameters=params, fitted_names=names,
        correlation=corr, summary=summary, plateaus=plateaus, points_velocity=v,
        points_force=F - (values.get("offset", 0.0)), points_stderr=sigma)
    return result, ModelComparison.from_rss(model, len(v), k, rss_w, rmse)


def _grid_starts(
    layout: _Layout,
    v: NDArray[np.float64],
    y: NDArray[np.float64],
    w: NDArray[np.float64],
    extra: NDArray[np.float64] | None,
    decimate: Any,
    n_keep: int = 3,
) -> list[NDArray[np.float64]]:
    """Starting points: linear least squares over a ``(v_s, delta)`` grid, best ``n_keep``.

    ``extra`` holds the linear non-friction columns (mass, offset) already decimated;
    ``decimate`` maps full-rate columns to the residual space (None: identity).
    Without ``extra`` the offset column is added here when the layout has one.
    """
    speeds = np.abs(v[v != 0])
    if layout.model in ("coulomb-viscous", "coulomb"):
        grid = [(1.0, 1.0)]
    else:
        lo = max(float(np.percentile(speeds, 1)) / 3.0, 1e-7)
        hi = min(float(np.percentile(speeds, 95)), 10.0)
        if not hi > lo:
            hi = lo * 10.0
        grid = [(vs, d) for vs in np.geomspace(lo, hi, _N_VS_GRID) for d in _DELTA_GRID]
    other = extra
    if other is None and layout.offset:
        other = np.ones((len(y), 1))
    scored = []
    for vs, d in grid:
        B = _grid_basis(layout, v, vs, d)
        if decimate is not None:
            B = decimate(B)
        if other is not None:
            B = np.column_stack([B, other])
        coef = linear_least_squares(B * w[:, None], y * w)
        rss = float(np.sum(((y - B @ coef) * w) ** 2))
        scored.append((rss, vs, d, coef))
    scored.sort(key=lambda item: item[0])
    starts = []
    for rss, vs, d, coef in scored[:n_keep]:
        starts.append(_clip_to_bounds(layout, _values_from_linear(layout, coef, vs, d)))
    return starts


# --------------------------------------------------------------------------- inverse dynamics


def _decimate(columns: NDArray[np.float64], q: int) -> NDArray[np.float64]:
    from scipy.signal import decimate

    if q <= 1:
        return np.asarray(columns, dtype=float)
    return decimate(np.asarray(columns, dtype=float), q, ftype="iir", zero_phase=True, axis=0)


def prepare_inverse_dynamics(
    dataset: Dataset,
    cutoff_hz: float | None = None,
    decimation: int | None = None,
    border: int | None = None,
) -> InverseDynamicsData:
    """Filter, differentiate and decimate a record the IDIM-LS way.

    Parameters
    ----------
    dataset : Dataset
        Record with time [s], position [m], force [N].
    cutoff_hz : float, optional
        Cut-off of the 4th-order Butterworth filter on the position, run forwards and
        backwards [Hz]. Default: a tenth of the sampling rate (100 Hz at 1 kHz), i.e.
        five times a 20 Hz closed-loop bandwidth (the EMPS setting ``5 * 20`` Hz).
    decimation : int, optional
        Decimation factor of the parallel filtering. Default ``round(fs / cutoff_hz)``
        (10 at 1 kHz): the decimation filter's cut-off is then ``0.4 cutoff_hz``, twice
        the closed-loop bandwidth (the EMPS script's ``0.8 fnyq / (2 * 20 Hz)``).
    border : int, optional
        Samples dropped at each end after differentiation (edge effects). Default
        ``5 * fs / cutoff_hz`` (50 at 1 kHz, as in the EMPS script).

    Returns
    -------
    InverseDynamicsData

    Raises
    ------
    InputError
        A cut-off at or above the Nyquist frequency, a decimation below 1, or a record
        too short for the border and decimation.

    Examples
    --------
    >>> t = np.arange(0.0, 2.0, 1e-3)
    >>> d = Dataset(time=t, position=0.01 * np.sin(2 * np.pi * t), force=np.zeros_like(t))
    >>> prep = prepare_inverse_dynamics(d)
    >>> prep.decimation, prep.border, len(prep.force)
    (10, 50, 190)
    >>> v_true = 0.02 * np.pi * np.cos(2 * np.pi * prep.time_d)
    >>> bool(np.max(np.abs(prep.velocity_d - v_true)) < 0.015 * 0.02 * np.pi)  # Chebyshev passband ripple
    True
    """
    from scipy.signal import butter, filtfilt

    t = np.asarray(dataset.time, dtype=float)
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    fc = fs / 10.0 if cutoff_hz is None else float(cutoff_hz)
    where = dataset.source or "record"
    if not (0.0 < fc < 0.5 * fs):
        raise InputError(f"The cut-off frequency must be in (0, {0.5 * fs:g}) Hz (below Nyquist of {where}). "
                         f"Got {fc!r} instead.")
    q = max(1, int(round(fs / fc))) if decimation is None else int(decimation)
    if q < 1:
        raise InputError(f"The 'decimation' parameter must be an int >= 1. Got {decimation!r} instead.")
    nb = int(round(5.0 * fs / fc)) if border is None else int(border)
    n = len(t)
    if n - 2 * nb < max(30 * q, 60):
        raise InputError(f"{where}: {n} samples are too few for inverse dynamics with a {fc:g} Hz filter "
                         f"(border {nb} samples each end, decimation {q}); need at least {2 * nb + max(30 * q, 60)}")
    b, a = butter(4, fc / (0.5 * fs))
    xf = filtfilt(b, a, np.asarray(dataset.position, dtype=float))
    vel = np.gradient(xf, t)
    acc = np.gradient(vel, t)
    keep = slice(nb, n - nb)
    vel, acc = vel[keep], acc[keep]
    force = np.asarray(dataset.force, dtype=float)[keep]
    cols = _decimate(np.column_stack([force, acc, vel]), q)
    return InverseDynamicsData(
        velocity=vel, acceleration=acc, force=cols[:, 0], acceleration_d=cols[:, 1], velocity_d=cols[:, 2],
        time_d=t[keep][::q], cutoff_hz=fc, decimation=q, border=nb)


def fit_inverse_dynamics(
    dataset: Dataset | InverseDynamicsData,
    *,
    model: str = "coulomb-viscous",
    asymmetric: bool = False,
    mass: float | None = None,
    estimate_mass: bool = True,
    offset: bool = True,
    cutoff_hz: float | None = None,
    decimation: int | None = None,
    source: str = "",
    compare: bool = True,
) -> StaticFitResult:
    """Fit ``F_motor = mass a + F_ss(v) + offset`` on a trajectory (IDIM-LS).

    Parameters
    ----------
    dataset : Dataset or InverseDynamicsData
        The record, or one already prepared by :func:`prepare_inverse_dynamics`.
    model : {"coulomb-viscous", "stribeck"}
        Static map ``F_ss``.
    asymmetric : bool
        One parameter set per direction.
    mass : float, optional
        Known mass [kg] (then not estimated).
    estimate_mass : bool
        Estimate the mass (ignored when ``mass`` is given).
    offset : bool
        Estimate a constant force offset [N] (not with ``asymmetric``).
    cutoff_hz, decimation : optional
        Processing (see :func:`prepare_inverse_dynamics`).
    source : str
        Data source, for the report.
    compare : bool
        Also fit the other model and compare.

    Returns
    -------
    StaticFitResult

    Raises
    ------
    InputError
        Neither ``mass`` nor ``estimate_mass``, ``offset`` with ``asymmetric``, a bad mass,
        or a record without motion.
    FitError
        The least-squares problem has no finite solution.

    Examples
    --------
    >>> t = np.arange(0.0, 10.0, 1e-3)
    >>> x = 0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 3.1 * t)
    >>> v = np.gradient(x, t); a = np.gradient(v, t)
    >>> F = 95.0 * a + 200.0 * v + 20.0 * np.sign(v) - 3.0
    >>> res = fit_inverse_dynamics(Dataset(time=t, position=x, force=F))
    >>> {k: round(x, 1) for k, x in res.values().items()}
    {'F_c': 20.0, 'sigma_2': 200.0, 'mass': 95.0, 'offset': -3.0}
    """
    _check_model(model)
    _offset_check(asymmetric, offset)
    if mass is not None:
        if not (isinstance(mass, (int, float)) and math.isfinite(mass) and mass > 0):
            raise InputError(f"The 'mass' parameter must be a positive number in kg. Got {mass!r} instead.")
        estimate_mass = False
    elif not estimate_mass:
        raise InputError("the inverse-dynamics route needs the mass: give --mass KG or --estimate-mass")
    if isinstance(dataset, InverseDynamicsData):
        prep = dataset
    else:
        source = source or dataset.source
        _check_motion(dataset)
        prep = prepare_inverse_dynamics(dataset, cutoff_hz, decimation)
    v, a = prep.velocity_d, prep.acceleration_d
    sliding = (np.abs(v) > 0.05 * np.max(np.abs(v))) & (np.abs(a) * STEADY_TIME < 0.5 * np.abs(v))
    narrow = _speed_span_warning(asymmetric, v[sliding], "quasi-steady sliding samples")
    first = _fit_id(prep, "coulomb" if narrow else model, asymmetric, mass, estimate_mass, offset, source, narrow)
    rows = [first[1]]
    if compare and not narrow:
        other = "coulomb-viscous" if model == "stribeck" else "stribeck"
        try:
            rows.append(_fit_id(prep, other, asymmetric, mass, estimate_mass, offset, source)[1])
        except (InputError, FitError):
            pass
    from dataclasses import replace

    return replace(first[0], comparison=tuple(sorted(rows, key=lambda r: MODELS.index(r.model))))


def _fit_id(
    prep: InverseDynamicsData, model: str, asymmetric: bool, mass: float | None, estimate_mass: bool,
    offset: bool, source: str, level_only: str | None = None,
) -> tuple[StaticFitResult, ModelComparison]:
    layout = _Layout(model, asymmetric, mass=estimate_mass, offset=offset)
    v_full = prep.velocity
    y = prep.force - (mass * prep.acceleration_d if mass is not None else 0.0)
    other_cols = []
    if estimate_mass:
        other_cols.append(prep.acceleration_d)
    if offset:
        other_cols.append(np.ones_like(y))
    extra = np.column_stack(other_cols) if other_cols else None
    for suffix, mask in zip(layout.sides, layout.side_masks(prep.velocity_d)):
        if int(np.sum(mask)) < 3 * len(layout.names):
            direction = {"_pos": "positive", "_neg": "negative"}.get(suffix, "any")
            raise InputError(f"{source or 'record'}: too few samples moving in the {direction} direction for a "
                             f"direction-dependent fit")
    ones = np.ones(len(y))
    starts = _grid_starts(layout, v_full, y, ones, extra, prep.decimate, n_keep=1)

    def residual_fn(z: NDArray[np.float64]) -> tuple[Any, Any, Any]:
        f, J, _ = _friction(layout, z, v_full)
        cols = prep.decimate(np.column_stack([f, J]))
        pred = cols[:, 0]
        Jd = cols[:, 1:]
        i = layout.n_friction
        if estimate_mass:
            pred = pred + z[i] * prep.acceleration_d
            Jd = np.column_stack([Jd, prep.acceleration_d])
            i += 1
        if offset:
            pred = pred + z[i]
            Jd = np.column_stack([Jd, ones])
        r = y - pred
        return r, -Jd, r

    sol = _solve(layout, residual_fn, starts, scale_cov=True, max_nfev=100)
    values = dict(zip(layout.names, sol.values))
    sol, params, names, corr, warnings = _flag_and_estimate(layout, sol, values, prep.velocity_d, MIN_STRIBECK_SAMPLES,
                                                            "decimated samples", mass, level_only,
                                                            a=prep.acceleration_d)
    if level_only:
        model = "coulomb-viscous"
    rss = float(np.sum(sol.residual**2))
    rmse = float(np.sqrt(np.mean(sol.residual**2)))
    k = len(layout.names) - len(sol.at_bound)
    n = len(y)
    aic, bic = information_criteria(rss, n, k)
    rel = 100.0 * float(np.linalg.norm(sol.residual) / np.linalg.norm(prep.force))
    linear = model == "coulomb-viscous"
    method = ("IDIM-LS: linear least squares on the decimated observation matrix" if linear else
              "IDIM with nonlinear least squares on the decimated columns")
    summary = FitSummary(method=f"{method} (relative force error {rel:.3g} %)", n_samples=n, rmse=rmse, rss=rss,
                         aic=aic, bic=bic, condition=sol.condition, source=source, warnings=tuple(warnings))
    friction_seen = prep.force - values.get("mass", mass or 0.0) * prep.acceleration_d - values.get("offset", 0.0)
    result = StaticFitResult(
        model_name=model, asymmetric=asymmetric, route="inverse-dynamics", parameters=params, fitted_names=names,
        correlation=corr, summary=summary, points_velocity=prep.velocity_d, points_force=friction_seen,
        points_stderr=None, processing=prep.processing())
    return result, ModelComparison.from_rss(model, n, k, rss, rmse)


# --------------------------------------------------------------------------- dispatch and validation


def _check_motion(dataset: Dataset) -> None:
    x = np.asarray(dataset.position, dtype=float)
    if len(x) == 0 or float(np.ptp(x)) == 0.0:
        value = float(x[0]) if len(x) else math.nan
        raise InputError(f"{dataset.source or 'record'}: column 'position' is constant ({value:g} m): the axis "
                         "never moves, so the record holds no friction-velocity information")


def fit_static(
    dataset: Dataset,
    *,
    model: str = "stribeck",
    asymmetric: bool = False,
    mass: float | None = None,
    estimate_mass: bool = False,
    offset: bool = False,
    route: str = "auto",
    cutoff_hz: float | None = None,
    decimation: int | None = None,
    compare: bool = True,
) -> StaticFitResult:
    """Fit the static friction map of a record by the route that suits it.

    Parameters
    ----------
    dataset : Dataset
        The record.
    model : {"stribeck", "coulomb-viscous"}
        Static map.
    asymmetric : bool
        Direction-dependent parameters.
    mass : float, optional
        Known mass [kg] (inverse-dynamics route).
    estimate_mass : bool
        Estimate the mass (inverse-dynamics route).
    offset : bool
        Fit a constant force offset [N].
    route : {"auto", "plateaus", "inverse-dynamics"}
        ``auto``: inverse dynamics when a mass is given or asked for, else the plateaus
        (an error if the record has none).
    cutoff_hz, decimation : optional
        Processing of the inverse-dynamics route (see :func:`prepare_inverse_dynamics`).
    compare : bool
        Also fit the other model and compare.

    Returns
    -------
    StaticFitResult

    Raises
    ------
    InputError
        Constant position, no plateaus where they are needed, inconsistent options.

    Examples
    --------
    >>> t = np.arange(0.0, 4.0, 1e-3)
    >>> d = Dataset(time=t, position=np.zeros_like(t), force=np.zeros_like(t), source="still.csv")
    >>> fit_static(d)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: still.csv: column 'position' is constant (0 m): the axis never moves, so the record holds no friction-velocity information
    """
    _check_model(model, route)
    _offset_check(asymmetric, offset)
    _check_motion(dataset)
    source = dataset.source
    if mass is not None and estimate_mass:
        raise InputError("give either --mass KG or --estimate-mass, not both")
    wants_id = route == "inverse-dynamics" or (route == "auto" and (mass is not None or estimate_mass))
    if route == "plateaus" and (mass is not None or estimate_mass):
        raise InputError("the plateau route does not use a mass (accelerations vanish on plateaus); drop --mass / "
                         "--estimate-mass or use the inverse-dynamics route")
    if wants_id:
        return fit_inverse_dynamics(dataset, model=model, asymmetric=asymmetric, mass=mass,
                                    estimate_mass=estimate_mass, offset=offset, cutoff_hz=cutoff_hz,
                                    decimation=decimation, source=source, compare=compare)
    plateaus = find_plateaus(dataset)
    if not plateaus:
        raise InputError(f"{source or 'record'}: no constant-velocity plateaus found (segments of at least 0.2 s at a "
                         "steady non-zero speed); for a general trajectory use the inverse-dynamics route: "
                         "give --estimate-mass or --mass KG")
    return fit_stribeck(plateaus, model=model, asymmetric=asymmetric, offset=offset, source=source, compare=compare)


def validate_static(result: StaticFitResult, dataset: Dataset) -> StaticValidation:
    """Relative force error of a fitted model on another record, ``100 norm(F - F_hat) / norm(F)``.

    A model with a mass (inverse-dynamics route, or a given mass) is compared sample by
    sample on the record processed exactly as for its fit (filter, differences,
    decimation), as the EMPS benchmark's cross-validation does. A plateau fit without a
    mass is compared on the plateaus of the record.

    Parameters
    ----------
    result : StaticFitResult
        The fit.
    dataset : Dataset
        Another record.

    Returns
    -------
    StaticValidation

    Raises
    ------
    InputError
        A plateau model on a record without plateaus, or a record without motion.

    Examples
    --------
    >>> from ident.models.static import stribeck_curve
    >>> v = np.r_[np.geomspace(1e-3, 0.1, 5), -np.geomspace(1e-3, 0.1, 5)]
    >>> ps = [Plateau(0, 1, 100, x, 0.0, float(stribeck_curve(x, 20, 20, 1, 1, 50)), 0.01) for x in v]
    >>> res = fit_stribeck(ps, model="coulomb-viscous", compare=False)
    >>> t = np.arange(0.0, 4.0, 1e-3); x = np.where(t < 2, 0.01 * t, 0.04 - 0.01 * t)
    >>> F = np.where(t < 2, 20.5, -20.5)
    >>> round(validate_static(res, Dataset(time=t, position=x, force=F)).relative_error_pct, 3)
    0.0
    """
    _check_motion(dataset)
    source = dataset.source
    values = result.values()
    model = result.model
    if "mass" in values:
        pr = result.processing
        prep = prepare_inverse_dynamics(dataset, pr.get("cutoff_hz"), pr.get("decimation"), pr.get("border_samples"))
        friction = prep.decimate(np.asarray(model.force(prep.velocity), dtype=float))
        pred = values["mass"] * prep.acceleration_d + friction + values.get("offset", 0.0)
        y = prep.force
        method = f"inverse dynamics, {prep.cutoff_hz:.4g} Hz filter, decimation {prep.decimation}"
    else:
        plateaus = find_plateaus(dataset)
        if not plateaus:
            raise InputError(f"{source or 'record'}: no constant-velocity plateaus to validate a plateau fit on; the "
                             "model has no mass for a trajectory: refit with --estimate-mass or --mass KG")
        cols = plateau_arrays(plateaus)
        y = cols["force"]
        pred = np.asarray(model.force(cols["velocity"]), dtype=float) + values.get("offset", 0.0)
        method = f"{len(plateaus)} plateau means"
    err = y - pred
    rel = 100.0 * float(np.linalg.norm(err) / np.linalg.norm(y))
    return StaticValidation(rel, float(np.sqrt(np.mean(err**2))), int(len(y)), method, source)
