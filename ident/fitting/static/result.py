"""The result of a static fit (:class:`StaticFitResult`), its validation on another record,
and what its figure draws (:class:`MapCurves`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.dataset import Dataset
from ident.fitting.plateaus import LostSegment, Plateau, lost_line
from ident.fitting.results import (
    FitSummary,
    ModelComparison,
    ParameterEstimate,
    comparison_lines,
    correlation_lines,
    on_axis,
    parameter_table,
)
from ident.fitting.static.direction import DirectionTest
from ident.fitting.static.layout import STRIBECK_ONLY, static_model
from ident.models.static import StaticMap
from ident.units import axis_line, render_unit, unit_system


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
    axis : {"linear", "rotary"}
        Axis kind, whose force unit :meth:`line` names (N, or N m).

    Examples
    --------
    >>> StaticValidation(5.98, 3.4, 2480, "inverse dynamics", "pulses.mat").line()
    'validation on pulses.mat: relative force error 5.98 % (rmse 3.4 N, 2480 samples, inverse dynamics)'
    >>> StaticValidation(4.68, 1.08, 28, "28 plateau means", "cv.csv", "rotary").line()
    'validation on cv.csv: relative torque error 4.68 % (rmse 1.08 N m, 28 samples, 28 plateau means)'
    """

    relative_error_pct: float
    rmse: float
    n_samples: int
    method: str
    source: str = ""
    axis: str = "linear"

    def line(self) -> str:
        """One report line."""
        units = unit_system(self.axis)
        return (f"validation on {self.source or 'record'}: relative {units.force_name} error "
                f"{self.relative_error_pct:.3g} % (rmse {self.rmse:.3g} {units.force}, {self.n_samples} samples, "
                f"{self.method})")

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"relative_error_pct": self.relative_error_pct, "rmse": self.rmse, "n_samples": self.n_samples,
                "method": self.method, "source": self.source}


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
        What was fitted, for plots: velocity [m/s], force [N] and its standard error [N] of
        each plateau mean, or for inverse dynamics the decimated velocity and ``F - mass a -
        offset`` (the friction seen in the record) [rad/s, N m on a rotary axis].
    processing : dict
        Filter and decimation settings (inverse dynamics).
    validation : StaticValidation or None
        Result of :meth:`validate` when requested.
    curves : MapCurves or None
        The fitted map on a velocity grid and the residuals, for :meth:`plot`.
    direction_test : DirectionTest or None
        The symmetric map tested against the direction-dependent one (fits asked
        symmetric or ``auto``; None for a fit asked direction-dependent).
    lost : tuple of LostSegment
        Constant-speed segments of the record that gave no plateau (plateau route,
        :func:`~ident.fitting.plateaus.lost_plateaus`), named in the report's second line.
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
    curves: MapCurves | None = None
    direction_test: DirectionTest | None = None
    axis: str = "linear"
    lost: tuple[LostSegment, ...] = ()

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

    def validate(self, dataset: Dataset) -> StaticFitResult:
        """This result with :attr:`validation` on another record (see :func:`validate_static`)."""
        from dataclasses import replace

        from ident.fitting.static.front import validate_static

        return replace(self, validation=validate_static(self, dataset))

    def on_axis(self, axis: str) -> StaticFitResult:
        """This result on an axis kind: the parameters' units (and the model file's) named for it.

        The numbers stay as fitted (the fit is unit-agnostic); a rotary axis' result names rad,
        N m, N m s/rad and kg m^2 (:mod:`ident.units`). The fits call it last, with the axis
        kind they were given, for which they built their texts (warnings, notes, the
        uncertainty, the direction test): a result is put on its axis once.
        """
        from dataclasses import replace

        if axis == self.axis:
            return self
        return replace(self, parameters=on_axis(self.parameters, axis), axis=axis)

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
        lost = lost_line(self.lost, self.axis) if self.route == "plateaus" else None
        if lost is not None:
            lines.append(lost)
        if s.source:
            lines.append(f"data: {s.source}")
        axis = axis_line(self.axis)
        if axis is not None:
            lines.append(axis)
        lines.append("parameters (value +/- standard error):")
        lines += ["  " + line for line in parameter_table(self.parameters).splitlines()]
        lines.append(f"fit: {s.method}; rmse {s.rmse:.4g} {render_unit('N', self.axis)} over {s.n_samples} "
                     f"{'plateaus' if self.route == 'plateaus' else 'samples'}; "
                     f"condition number {s.condition:.3g}")
        corr = correlation_lines(self.fitted_names, self.correlation)
        if corr:
            lines.append("correlations |r| >= 0.9: " + "; ".join(corr))
        if self.comparison:
            lines.append(COMPARISON_HEADS["plateaus" if self.route == "plateaus" else "inverse-dynamics"])
            lines += comparison_lines(self.comparison, self.model_name)
        if self.direction_test is not None:
            lines.append(self.direction_test.line())
        if s.uncertainty:
            lines.append(f"standard errors: {s.uncertainty}")
        if self.validation is not None:
            lines.append(self.validation.line())
        for w in s.warnings:
            lines.append(f"warning: {w}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The model-file document (see docs/model-file.md)."""
        from ident.modelfile import model_to_dict

        values = self.values()
        plant: dict[str, float] = {k: values[k] for k in ("mass", "offset") if k in values}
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
            fit["lost_plateaus"] = [g.to_dict() for g in self.lost]
        if self.processing:
            fit["processing"] = dict(self.processing)
        if self.validation is not None:
            fit["validation"] = self.validation.to_dict()
        if self.direction_test is not None:
            fit["direction_test"] = self.direction_test.to_dict()
        doc = model_to_dict(self.model, plant=plant, stderr=self.stderr(), fit=fit, name=self.model_name,
                            axis=self.axis)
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
        Draws what :attr:`curves` holds (see :mod:`ident.fitting.static.plots`).
        """
        from ident.fitting.static.plots import plot_static_fit

        return plot_static_fit(self, ax=ax)


#: The head of the model comparison of each route: what its rows are.
COMPARISON_HEADS = {
    "plateaus": ("model comparison (the same plateaus on common weights: each plateau's error widened by the "
                 "smallest scatter of the compared fits; a fit made with another scatter refit for its row):"),
    "inverse-dynamics": "model comparison (the same decimated samples, unweighted):",
}

#: Points of the fitted curve drawn by :meth:`StaticFitResult.plot`.
CURVE_POINTS = 400
#: Log-spaced speed bins of the inverse-dynamics samples in the figure.
CURVE_BINS = 30


@dataclass(frozen=True, eq=False)
class DirectionCurve:
    """The fitted map and the data of one direction, as magnitudes (friction opposing the motion > 0).

    Parameters
    ----------
    sign : int
        +1 for ``v > 0``, -1 for ``v < 0``.
    force : ndarray
        ``sign F_ss(sign speed)`` on :attr:`MapCurves.speed` [N].
    residual : ndarray
        ``sign (F - F_ss(v))`` of the points moving this way [N] (plateau route).
    bin_speed, bin_force, bin_stderr, bin_residual : ndarray
        Inverse-dynamics route: mean ``|v|`` [m/s], mean ``sign F`` with its standard
        error [N], and the mean's residual to the map [N] in log-spaced speed bins of at
        least 3 samples (empty on the plateau route).
    """

    sign: int
    force: NDArray[np.float64]
    residual: NDArray[np.float64]
    bin_speed: NDArray[np.float64]
    bin_force: NDArray[np.float64]
    bin_stderr: NDArray[np.float64]
    bin_residual: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class MapCurves:
    """What the figure of a static fit draws besides the fitted points.

    Parameters
    ----------
    speed : ndarray
        Log-spaced speed grid [m/s], from half the slowest to 1.5 times the fastest point.
    positive, negative : DirectionCurve
        Each direction's curve, residuals and bins.
    """

    speed: NDArray[np.float64]
    positive: DirectionCurve
    negative: DirectionCurve

    @property
    def signed(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The map over both directions: velocity [m/s] and ``F_ss`` [N], increasing velocity."""
        g = self.speed
        return np.r_[-g[::-1], g], np.r_[-self.negative.force[::-1], self.positive.force]


def _binned(
    av: NDArray[np.float64], F: NDArray[np.float64], n_bins: int = CURVE_BINS
) -> tuple[NDArray[np.float64], ...]:
    """Mean and standard error of ``F`` in log-spaced bins of the speeds ``av`` (bins of >= 3 samples)."""
    if len(av) == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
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


def map_curves(result: StaticFitResult) -> MapCurves:
    """The fitted map on a grid, the residuals of the points and (inverse dynamics) binned means.

    Examples
    --------
    >>> from ident.fitting.static import fit_stribeck
    >>> from ident.fitting.plateaus import Plateau
    >>> ps = [Plateau(0, 1, 100, x, 0.0, 20.0 * np.sign(x) + 50.0 * x, 0.01) for x in (-0.1, -0.01, 0.01, 0.1)]
    >>> c = fit_stribeck(ps, model="coulomb-viscous", compare=False).curves
    >>> c.speed.size, round(float(c.positive.force[0]), 2), bool(np.allclose(c.negative.residual, 0.0, atol=1e-6))
    (400, 20.25, True)
    """
    v = np.asarray(result.points_velocity, dtype=float)
    F = np.asarray(result.points_force, dtype=float)
    speeds = np.abs(v[v != 0])
    lo = max(float(speeds.min()) / 2 if len(speeds) else 1e-5, 1e-7)
    hi = float(speeds.max()) * 1.5 if len(speeds) else 1.0
    grid = np.geomspace(lo, hi, CURVE_POINTS)
    plateau = result.route == "plateaus"
    sides = []
    for sign in (1, -1):
        sel = np.sign(v) == sign
        curve = sign * result.friction(sign * grid)
        if plateau:
            residual = sign * (F[sel] - result.friction(v[sel]))
            bins = (np.zeros(0),) * 4
        else:
            residual = np.zeros(0)
            vc, fm, fe = _binned(np.abs(v[sel]), sign * F[sel])
            bins = (vc, fm, fe, fm - sign * result.friction(sign * vc) if len(vc) else np.zeros(0))
        sides.append(DirectionCurve(sign, curve, residual, *bins))
    return MapCurves(grid, sides[0], sides[1])
