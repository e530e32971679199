"""LuGre and Dahl fits on the same record as the GMS, and the model comparison table.

Both models have two dynamic parameters on top of a static part that is taken from the
static model (LuGre: ``sigma_0``, ``sigma_1``, with ``s(v)`` and ``sigma_2``; Dahl:
``sigma_0``, ``delta_d``, with ``F_c`` and ``sigma_2``). They are fitted by bounded
least squares on the log-parameters over the exact kernels driven by the measured
displacement (scipy ``trf`` with finite-difference Jacobians: two parameters and a
smooth response make casadi unnecessary here), started from a small deterministic set
of values around the initial slope of the virgin curve (``sigma_0``) and the best kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import FitError
from ident.fitting.gms.prediction import Validation, predict_friction, validate_model
from ident.fitting.gms.record import FrictionRecord
from ident.fitting.results import ParameterEstimate, estimates
from ident.models.dynamic import DAHL_PARAMETERS, LUGRE_PARAMETERS, Dahl, LuGre
from ident.models.parameters import stderr_exceeds_value
from ident.units import UnitSystem, unit_system


@dataclass(frozen=True)
class DynamicFit:
    """A LuGre or Dahl fit.

    Attributes
    ----------
    model : LuGre or Dahl
        The fitted model.
    parameters : tuple of ParameterEstimate
        The two dynamic parameters with standard errors.
    rmse : float
        RMS residual on the fit record [N].
    axis : {"linear", "rotary"}
        Axis kind of the fit record (:mod:`ident.units`): the report, the dictionary and the
        figure name N, N/m, N s/m, or N m, N m/rad, N m s/rad; the numbers are SI either way.
    """

    model: Any
    parameters: tuple[ParameterEstimate, ...]
    rmse: float
    axis: str = "linear"

    def _units(self, units: UnitSystem | None) -> UnitSystem:
        return unit_system(self.axis) if units is None else units

    def report(self, units: UnitSystem | None = None) -> str:
        """Parameter lines, in the units of the axis kind (``units``, default those of :attr:`axis`)."""
        from ident.fitting.results import on_axis, parameter_table

        units = self._units(units)
        return (f"[[{self.model.MODEL}]] RMSE {self.rmse:.4g} {units.force}\n"
                + parameter_table(on_axis(self.parameters, units.axis)))

    def to_dict(self, units: UnitSystem | None = None) -> dict[str, Any]:
        """Plain dictionary (JSON-ready), the parameters' units those of the axis kind (``units``,
        default those of :attr:`axis`)."""
        from ident.fitting.results import on_axis

        units = self._units(units)
        return {"model": self.model.MODEL, "rmse": self.rmse,
                "parameters": {p.name: p.to_dict() for p in on_axis(self.parameters, units.axis)}}

    def plot(self, ax: Any = None, units: UnitSystem | None = None) -> Any:
        """The fitted model's quasi-static hysteresis loop: friction against displacement from rest.

        The fit holds its model, not its record: the loop is the model driven slowly along
        ``0 -> A -> -A -> A`` (``A`` five pre-sliding displacements, the steady sliding level
        over ``sigma_0``), with the initial slope and the sliding levels; the title gives the
        parameters with their standard errors and the RMSE on the fit record
        (:func:`~ident.fitting.plots.plot_dynamic_fit`). The measured loops against the
        fitted ones are in the GMS fit's figure (:meth:`~ident.fitting.gms.GMSFit.plot`).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into this Axes (or a sequence of one); default a new figure.
        units : UnitSystem, optional
            Units of the axis kind: displacement [um] and friction [N]
            (:data:`~ident.units.LINEAR`), or [urad] and [N m] (rotary); default those of
            :attr:`axis`.

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.

        Raises
        ------
        InputError
            ``ax`` is not one Axes (a grid of them, say).
        """
        from ident.fitting.plots import plot_dynamic_fit

        return plot_dynamic_fit(self, ax, self._units(units))


def _fit_two(make: Any, names: tuple[str, str], specs: Sequence[Any], starts: Sequence[tuple[float, float]],
             log_second: bool, record: FrictionRecord, weights: NDArray[np.float64]) -> DynamicFit:
    from ident.fitting.lsq import fit_least_squares

    sw = np.sqrt(weights)

    def unpack(p: NDArray[np.float64]) -> tuple[float, float]:
        return float(10.0 ** p[0]), float(10.0 ** p[1] if log_second else p[1])

    def fun(p: NDArray[np.float64]) -> NDArray[np.float64]:
        a, b = unpack(p)
        return sw * (predict_friction(make(a, b), record) - record.friction)

    # Solved in log10 of the parameters (the second one linear for Dahl's exponent).
    lo = [math.log10(specs[0].lower), math.log10(max(specs[1].lower, 1e-3)) if log_second else specs[1].lower]
    hi = [math.log10(specs[0].upper), math.log10(specs[1].upper) if log_second else specs[1].upper]
    p0 = [[math.log10(a0), math.log10(max(b0, 1e-3)) if log_second else b0] for a0, b0 in starts]
    try:
        best = fit_least_squares(fun, p0, lower=lo, upper=hi, names=names, x_scale=None, tr_solver=None,
                                 diff_step=1e-4, max_nfev=60, xtol=1e-8, ftol=1e-10, gtol=1e-8)
    except FitError:
        raise FitError(f"the {names[0]}/{names[1]} fit failed from every start") from None
    a, b = unpack(best.values)
    model = make(a, b)
    # Covariance in the physical parameters: chain rule of the log10 scaling.
    scale = np.array([a * math.log(10), b * math.log(10) if log_second else 1.0])
    cov = None if best.covariance is None else best.covariance * np.outer(scale, scale)
    keep = weights > 0
    rmse = float(np.sqrt(np.mean((best.residual[keep] / sw[keep]) ** 2)))
    notes = {name: "at its bound" for name in best.at_bound}
    rows = estimates(names, [a, b], cov, specs, notes=notes, unidentifiable=notes.keys())
    # A standard error above the value: the record does not determine it (printed as such).
    rows = tuple(replace(p, identifiable=False, note="not determined by the record")
                 if stderr_exceeds_value(p.value, p.stderr) else p for p in rows)
    return DynamicFit(model, rows, rmse, record.axis)


def fit_lugre(
    record: FrictionRecord, static: Any, sigma_0_start: float, weights: ArrayLike | None = None
) -> DynamicFit:
    """Fit LuGre's ``sigma_0`` [N/m] and ``sigma_1`` [N s/m] with the static part fixed.

    Parameters
    ----------
    record : FrictionRecord
        Measured friction and displacement.
    static : static map
        Supplies ``s(v)`` and ``sigma_2``.
    sigma_0_start : float
        Start of ``sigma_0`` (the initial slope of the virgin curve) [N/m].
    weights : array_like, optional
        Per-sample weights.

    Returns
    -------
    DynamicFit

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> t = np.arange(0, 2, 1e-3); x = 2e-5 * np.sin(np.pi * t)
    >>> true = LuGre(sigma_0=2e6, sigma_1=1000.0, static=Stribeck())
    >>> F = true.simulate_displacement(t, x).force
    >>> rec = FrictionRecord(t, x, F, np.gradient(x, t), 0.0, 0.0, 100.0)
    >>> fit = fit_lugre(rec, Stribeck(), sigma_0_start=5e6)
    >>> round(fit.model.sigma_0 / 1e6, 3)
    2.0
    """
    w = np.ones(record.n_samples) if weights is None else np.asarray(weights, dtype=float)
    starts = [(sigma_0_start * f, math.sqrt(sigma_0_start * f) * 0.1) for f in (0.1, 0.3, 1.0)]
    return _fit_two(lambda a, b: LuGre(sigma_0=a, sigma_1=b, static=static), ("sigma_0", "sigma_1"),
                    LUGRE_PARAMETERS, starts, True, record, w)


def fit_dahl(record: FrictionRecord, static: Any, sigma_0_start: float, weights: ArrayLike | None = None) -> DynamicFit:
    """Fit Dahl's ``sigma_0`` [N/m] and ``delta_d`` [-] with ``F_c`` and ``sigma_2`` from the static model.

    Examples
    --------
    >>> from ident.models import CoulombViscous
    >>> t = np.arange(0, 2, 1e-3); x = 2e-5 * np.sin(np.pi * t)
    >>> true = Dahl(sigma_0=3e6, delta_d=1.5, static=CoulombViscous(20.0, 0.0))
    >>> rec = FrictionRecord(t, x, true.simulate_displacement(t, x).force, np.gradient(x, t), 0.0, 0.0, 100.0)
    >>> fit = fit_dahl(rec, CoulombViscous(20.0, 0.0), sigma_0_start=1e7)
    >>> round(fit.model.sigma_0 / 1e6, 3), round(fit.model.delta_d, 3)
    (3.0, 1.5)
    """
    w = np.ones(record.n_samples) if weights is None else np.asarray(weights, dtype=float)
    starts = [(sigma_0_start * f, d) for f in (0.1, 0.5) for d in (1.0, 2.0)]
    return _fit_two(lambda a, b: Dahl(sigma_0=a, delta_d=b, static=static), ("sigma_0", "delta_d"),
                    DAHL_PARAMETERS, starts, False, record, w)


@dataclass(frozen=True)
class ComparisonRow:
    """One model of the comparison table.

    Attributes
    ----------
    model : str
        ``gms``, ``lugre``, ``dahl``, ``static``.
    n_parameters : int
        Dynamic parameters fitted on top of the static part.
    validations : tuple of Validation
        Fit record first, then held-out records.
    """

    model: str
    n_parameters: int
    validations: tuple[Validation, ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"model": self.model, "n_parameters": self.n_parameters,
                "validation": [v.to_dict() for v in self.validations]}


@dataclass(frozen=True)
class ComparisonTable:
    """GMS, LuGre, Dahl and the static model on the same records.

    Attributes
    ----------
    rows : tuple of ComparisonRow
        One per model.
    fits : dict
        ``{"lugre": DynamicFit, "dahl": DynamicFit}``.
    models : dict
        Every compared model by name (for plots).
    axis : {"linear", "rotary"}
        Axis kind of the records (:mod:`ident.units`): the units the report and the
        dictionary name (N, or N m); the numbers are SI either way.
    """

    rows: tuple[ComparisonRow, ...]
    fits: dict[str, DynamicFit]
    models: dict[str, Any]
    axis: str = "linear"

    def report(self, units: UnitSystem | None = None) -> str:
        """The table as text: NRMSE [%] per model and record (RMSE in the units of the axis kind:
        ``units``, default those of :attr:`axis`), a column per record headed by its label in full."""
        units = unit_system(self.axis) if units is None else units
        labels = [v.label for v in self.rows[0].validations]
        # Each column as wide as its record's label (a held-out file name in full) or its cells.
        widths = [max(21, len(lab)) for lab in labels]
        head = f"  {'model':<8} {'dyn. par.':>9} " + " ".join(f"{lab:>{w}}" for lab, w in zip(labels, widths))
        lines = [f"[[model comparison]] friction NRMSE [%] (RMSE [{units.force}])", head]
        for r in self.rows:
            cells = " ".join(f"{f'{100 * v.nrmse:.3f} ({v.rmse:7.3g})':>{w}}" for v, w in zip(r.validations, widths))
            lines.append(f"  {r.model:<8} {r.n_parameters:>9} {cells}")
        for fit in self.fits.values():
            lines.append(fit.report(units))
        return "\n".join(lines)

    def to_dict(self, units: UnitSystem | None = None) -> dict[str, Any]:
        """Plain dictionary (JSON-ready), units of the axis kind (``units``, default those of :attr:`axis`)."""
        units = unit_system(self.axis) if units is None else units
        return {"rows": [r.to_dict() for r in self.rows],
                "fits": {k: f.to_dict(units) for k, f in self.fits.items()}}

    def plot(self, ax: Any = None) -> Any:
        """Grouped bars of the friction NRMSE [%] of each model on each record (log scale).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into this Axes (or a sequence of one); default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.

        Raises
        ------
        InputError
            ``ax`` is not one Axes (a grid of them, say).

        Examples
        --------
        >>> rows = (ComparisonRow("gms", 8, (Validation("fit record", 0.002, 0.05, 10),)),
        ...         ComparisonRow("lugre", 2, (Validation("fit record", 0.1, 2.0, 10),)))
        >>> ComparisonTable(rows, {}, {}).plot().axes[0].get_ylabel()
        'friction NRMSE [%]'
        """
        from ident.fitting.plots import one_panel

        fig, ax = one_panel(ax, "the NRMSE of each model")
        labels = [v.label for v in self.rows[0].validations]
        width = 0.8 / max(len(labels), 1)
        for j, lab in enumerate(labels):
            values = [100 * r.validations[j].nrmse for r in self.rows]
            pos = np.arange(len(self.rows)) + (j - (len(labels) - 1) / 2) * width
            bars = ax.bar(pos, values, width, label=lab)
            for b, v in zip(bars, values):
                ax.annotate(f"{v:.2g}", (b.get_x() + b.get_width() / 2, v), ha="center", va="bottom", fontsize=7)
        ax.set_xticks(np.arange(len(self.rows)), [r.model for r in self.rows])
        ax.set_yscale("log")
        ax.set(ylabel="friction NRMSE [%]", title="model comparison")
        ax.legend(fontsize=7)
        return fig


def fit_lugre_dahl(record: FrictionRecord, static: Any, sigma_0_start: float, weights: ArrayLike | None = None
                   ) -> tuple[DynamicFit, DynamicFit]:
    """LuGre and Dahl fitted on ``record`` (:func:`fit_lugre`, :func:`fit_dahl`), for :func:`compare_models`.

    They need no GMS, so :func:`~ident.fitting.gms.fit_gms` runs them beside its refinement.

    Parameters
    ----------
    record : FrictionRecord
        Fit record.
    static : static map
        The static model.
    sigma_0_start : float
        Start of ``sigma_0`` of both fits [N/m].
    weights : array_like, optional
        Time-domain weights of the fit record.

    Returns
    -------
    tuple of DynamicFit
        LuGre, Dahl.
    """
    w = np.ones(record.n_samples) if weights is None else np.asarray(weights, dtype=float)
    return fit_lugre(record, static, sigma_0_start, w), fit_dahl(record, static, sigma_0_start, w)


def compare_models(
    gms: Any,
    static: Any,
    record: FrictionRecord,
    weights: ArrayLike | None = None,
    held_out: Sequence[tuple[str, FrictionRecord]] = (),
    sigma_0_start: float = 1e7,
    progress: Callable[[str], None] | None = None,
    fitted: tuple[DynamicFit, DynamicFit] | None = None,
) -> ComparisonTable:
    """Fit LuGre and Dahl on ``record`` and compare them with the GMS and the static model.

    Parameters
    ----------
    gms : GMS
        The identified GMS.
    static : static map
        The static model (also the static row of the table).
    record : FrictionRecord
        Fit record.
    weights : array_like, optional
        Time-domain weights of the fit record.
    held_out : sequence of (label, FrictionRecord)
        Validation records.
    sigma_0_start : float
        Start of ``sigma_0`` of both fits [N/m].
    progress : callable, optional
        Called with one line of text per fit.
    fitted : tuple of DynamicFit, optional
        LuGre and Dahl fitted beforehand (:func:`fit_lugre_dahl` with the same record,
        static model, weights and ``sigma_0_start``); fitted here when None.

    Returns
    -------
    ComparisonTable

    Examples
    --------
    >>> from ident.models import GMS
    >>> t = np.arange(0, 3, 1e-3); x = 2e-5 * np.sin(np.pi * t)
    >>> g = GMS()
    >>> rec = FrictionRecord(t, x, g.simulate_displacement(t, x).force, np.gradient(x, t), 0.0, 0.0, 100.0)
    >>> table = compare_models(g, g.static, rec, sigma_0_start=1.3e7)
    >>> [r.model for r in table.rows], table.rows[0].validations[0].nrmse
    (['gms', 'lugre', 'dahl', 'static'], 0.0)
    """
    w = np.ones(record.n_samples) if weights is None else np.asarray(weights, dtype=float)
    u = unit_system(record.axis)
    lugre = fit_lugre(record, static, sigma_0_start, w) if fitted is None else fitted[0]
    if progress is not None:
        progress(f"  LuGre: sigma_0 {lugre.model.sigma_0:.4g} {u.render('N/m')}, sigma_1 {lugre.model.sigma_1:.4g} "
                 f"{u.render('N s/m')}")
    dahl = fit_dahl(record, static, sigma_0_start, w) if fitted is None else fitted[1]
    if progress is not None:
        progress(f"  Dahl: sigma_0 {dahl.model.sigma_0:.4g} {u.render('N/m')}, delta_d {dahl.model.delta_d:.4g}")
    models = {"gms": gms, "lugre": lugre.model, "dahl": dahl.model, "static": static}
    n_par = {"gms": 2 * gms.n_elements, "lugre": 2, "dahl": 2, "static": 0}
    rows = []
    for name, m in models.items():
        vals = [validate_model(m, record, "fit record", w)] + [validate_model(m, rec, label) for label, rec in held_out]
        rows.append(ComparisonRow(name, n_par[name], tuple(vals)))
    return ComparisonTable(tuple(rows), {"lugre": lugre, "dahl": dahl}, models, record.axis)
