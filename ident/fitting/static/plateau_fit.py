"""The plateau route: a static friction map fitted to constant-velocity plateaus.

The plateaus of a record (:func:`~ident.fitting.plateaus.find_plateaus`) give points
``(v_j, F_j)`` with standard errors; ``F_j = F_ss(v_j) [+ offset]`` is fitted by bounded,
weighted nonlinear least squares. The weights are the effective variances
``sigma_F^2 + (dF_ss/dv sigma_v)^2`` (errors in both coordinates).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ident.errors import FitError, InputError
from ident.fitting.lsq import LeastSquaresResult, chi_square_isf, correlation_inflation, excess_scatter
from ident.fitting.plateaus import Plateau, plateau_arrays
from ident.fitting.results import FitSummary, ModelComparison, information_criteria
from ident.fitting.static.direction import OFFSET_ABSORBED, check_asymmetric, direction_test
from ident.fitting.static.identifiability import (
    MIN_STRIBECK_PLATEAUS,
    conditional_on,
    flag_and_estimate,
    note_linear_coefficients,
    speed_span_warning,
)
from ident.fitting.static.layout import (
    MODELS,
    _check_model,
    _friction,
    _grid_starts,
    _Layout,
    _offset_check,
)
from ident.fitting.static.result import StaticFitResult, map_curves
from ident.fitting.static.solve import add_data_covariance, solve
from ident.units import LINEAR, UnitSystem, unit_system

#: Quantile of the chi-square test beyond which the plateaus scatter more than their own errors.
SCATTER_TEST_LEVEL = 0.99
#: Evaluations of a re-solve from a solution with other weights (scatter iterations, comparisons).
RESOLVE_NFEV = 100


def fit_stribeck(
    plateaus: Sequence[Plateau],
    *,
    model: str = "stribeck",
    asymmetric: bool | str = False,
    offset: bool = False,
    source: str = "",
    compare: bool = True,
    plateau_covariance: NDArray[np.float64] | None = None,
    axis: str = "linear",
) -> StaticFitResult:
    """Fit a static friction map to constant-velocity plateaus.

    Parameters
    ----------
    plateaus : sequence of Plateau
        Plateau means with standard errors (:func:`~ident.fitting.plateaus.find_plateaus`).
    model : {"stribeck", "coulomb-viscous"}
        Static map: ``F_c, F_s, v_s, delta, sigma_2`` or ``F_c, sigma_2``.
    asymmetric : bool or "auto"
        One parameter set per direction (suffixes ``_pos``, ``_neg``); ``auto``: the
        symmetric or the direction-dependent map, whichever has the lower BIC. A
        symmetric (or ``auto``) fit also fits the direction-dependent map and tests the
        directions against each other (:attr:`StaticFitResult.direction_test`); when
        they differ beyond their uncertainty, a symmetric fit warns.
    offset : bool
        Also fit a constant force offset [N] (not with ``asymmetric``; with ``auto``,
        only the symmetric candidate has it).
    source : str
        Data source, for the report.
    compare : bool
        Also fit the other model and compare (rmse, AIC, BIC).
    plateau_covariance : ndarray, optional
        ``(n, n)`` covariance [N^2] of errors the plateau means share beyond their own
        (those of a fitted position force, :func:`ident.fitting.position.plateau_covariance`),
        propagated into the parameters' covariance.
    axis : {"linear", "rotary"}
        Axis kind of the plateaus (:mod:`ident.units`): the result's parameters, warnings,
        notes and uncertainty texts name its units (N m, N m s/rad on a rotary axis; the
        numbers are the same).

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
    check_asymmetric(asymmetric)
    units = unit_system(axis)
    auto = asymmetric == "auto"
    if not auto:
        _offset_check(bool(asymmetric), offset)
    plateaus = tuple(plateaus)
    if not plateaus:
        raise InputError(f"{source or 'record'}: no constant-velocity plateaus to fit")
    both = bool(asymmetric) and not auto
    speeds = plateau_arrays(plateaus)["velocity"]
    narrow = speed_span_warning(both, speeds, "plateaus", units)
    shared = None if plateau_covariance is None else np.asarray(plateau_covariance, dtype=float)
    if shared is not None and shared.shape != (len(plateaus), len(plateaus)):
        raise InputError(f"The 'plateau_covariance' parameter must be a {len(plateaus)} x {len(plateaus)} matrix. "
                         f"Got shape {shared.shape} instead.")
    first = _fit_plateaus(plateaus, "coulomb" if narrow else model, both, offset and not both, source, narrow,
                          shared=shared, units=units)
    test = None
    if not both:
        # One speed: the two directions' friction levels are still compared (a level per direction).
        narrow_sides = (speed_span_warning(True, speeds, "plateaus", units) or narrow) if narrow else None
        try:  # a symmetric fit without scatter leaves none to the direction-dependent one
            other_side = _fit_plateaus(plateaus, "coulomb" if narrow else model, True, False, source, narrow_sides,
                                       tau_fixed=0.0 if first.tau == 0 else None, shared=shared, units=units)
        except (InputError, FitError):
            other_side = None
        if other_side is not None:
            tau = min(first.tau, other_side.tau)
            test = direction_test(first.result, other_side.result, first.row(tau, plateaus).bic,
                                  other_side.row(tau, plateaus).bic, offset, units)
            if auto and test.prefers_asymmetric:
                test = replace(test, chosen="direction-dependent")
                first = other_side
    fits = [first]
    chosen_both = first.result.asymmetric
    if compare and not narrow:
        other = "coulomb-viscous" if model == "stribeck" else "stribeck"
        try:
            fits.append(_fit_plateaus(plateaus, other, chosen_both, offset and not chosen_both, source,
                                      tau_fixed=0.0 if first.tau == 0 else None, shared=shared, units=units))
        except (InputError, FitError):
            pass
    tau = min(f.tau for f in fits)
    rows = [f.row(tau, plateaus) for f in fits]
    result = first.result
    warnings = list(result.summary.warnings)
    if model == "stribeck" and not narrow and not result.identifiable:
        result, note = _shape_held_widened(result, fits, plateaus, chosen_both, offset, source, shared, units)
        if note:
            warnings.append(note)
    if test is not None and test.differs and not chosen_both:
        warnings.insert(0, test.warning())
    if chosen_both and offset:
        warnings.insert(0, OFFSET_ABSORBED)
    return replace(result, comparison=tuple(sorted(rows, key=lambda r: MODELS.index(r.model))),
                   curves=map_curves(result), direction_test=test,
                   parameters=note_linear_coefficients(result.parameters),
                   summary=replace(result.summary, warnings=tuple(warnings))).on_axis(axis)


def _shape_held_widened(result: StaticFitResult, fits: list[_PlateauFit], plateaus: tuple[Plateau, ...],
                        asymmetric: bool, offset: bool, source: str, shared: NDArray[np.float64] | None,
                        units: UnitSystem = LINEAR) -> tuple[StaticFitResult, str]:
    """A Stribeck fit whose shape (F_s, v_s, delta) the plateaus do not determine: its levels and
    viscous slopes carry, in quadrature, their disagreement with the coulomb-viscous fit of the
    same plateaus.

    The held shape is one of many that fit; the standard errors conditional on it leave that out,
    and a shape that bends at the slowest plateau moves F_c and sigma_2 far beyond them. The
    coulomb-viscous map is the other end of what the data allow. Returns the result and the
    warning ('' when the two agree or the coulomb-viscous fit fails).
    """
    other = next((f.result for f in fits[1:] if f.result.model.MODEL == "coulomb-viscous"), None)
    if other is None:
        try:
            other = _fit_plateaus(plateaus, "coulomb-viscous", asymmetric, offset and not asymmetric, source,
                                  shared=shared).result
        except (InputError, FitError):
            return result, ""
    by_name = {q.name: q for q in other.parameters}
    widened, moved = [], []
    for p in result.parameters:
        q = by_name.get(p.name)
        if p.stderr is not None and q is not None and p.name.split("_pos")[0].split("_neg")[0] in ("F_c", "sigma_2"):
            gap, unit = abs(p.value - q.value), units.render(p.unit)
            if gap > p.stderr:
                moved.append(f"{p.name} {gap:.3g} {unit}")
            note = (f"{p.note}; " if p.note else "") + (f"with {gap:.3g} {unit}, its disagreement with the "
                                                           "coulomb-viscous fit (the Stribeck shape held)")
            p = replace(p, stderr=math.hypot(p.stderr, gap), note=note)
        widened.append(p)
    warning = ("the Stribeck shape is held, so the levels and slopes' standard errors add their disagreement with "
               f"the coulomb-viscous fit of the same plateaus ({', '.join(moved)}); fit the coulomb-viscous model, or "
               "record plateaus below the Stribeck velocity" if moved else "")
    return replace(result, parameters=tuple(widened)), warning


#: Correlation time of the drift covariance, as a fraction of the time the plateaus span [-].
DRIFT_TIME = 0.5
#: Residual degrees of freedom at or below which the fit warns that its error scale rests on few points.
FEW_DOF = 4
#: Two-sided probability at which the Student-t widening matches the normal quantile.
T_LEVEL = 0.95


def student_factor(dof: int) -> float:
    """``t_dof / z`` at the two-sided ``T_LEVEL``: how much wider an interval is when the scale is estimated.

    Examples
    --------
    >>> round(student_factor(2), 2), round(student_factor(10), 2), round(student_factor(1000), 3)
    (2.2, 1.14, 1.001)
    """
    from scipy.special import ndtri, stdtrit

    q = 0.5 + T_LEVEL / 2.0
    return float(stdtrit(max(dof, 1), q) / ndtri(q))


def drift_covariance(
    sol: LeastSquaresResult, times: NDArray[np.float64], own: NDArray[np.float64], weights: NDArray[np.float64],
) -> tuple[NDArray[np.float64], float]:
    """A slow drift of the force that explains the plateaus' scatter: its correlation and rms [N, N m].

    The drift ``d(t)`` has the correlation ``K_ij = exp(-|t_i - t_j| / T)``, ``T`` the
    fraction ``DRIFT_TIME`` of the time the plateaus span (``times`` [s]). Its variance is
    found by moments of the quadratic form the drift shows in, ``r^T K_w r`` of the weighted
    residuals ``r`` of the free parameters: ``E[r^T K_w r] = tr(P D P K_w) + s_d^2 tr(P K_w P
    K_w)``, ``P = I - J (J^T J)^-1 J^T``, ``D`` the plateaus' own variances ``own^2`` [N^2]
    and ``K_w`` the kernel, both weighted by ``weights`` [1/N]. ``P`` counts the part of the
    drift the map takes into its parameters (which no residual shows), and the form leaves
    out what a drift cannot be: residuals of opposite sign in the two directions at one speed
    (a map that does not quite fit), whose neighbours cancel in ``r^T K_w r``.

    Examples
    --------
    >>> from ident.fitting.lsq import fit_least_squares
    >>> t = np.arange(12.0); y = 0.1 * np.sin(2 * np.pi * t / 30.0) + 0.01 * np.cos(3.0 * t)
    >>> w = np.full(12, 100.0)
    >>> sol = fit_least_squares(lambda p: w * (y - p[0]), [0.0], lower=[-1.0], upper=[1.0], names=("c",),
    ...                         tr_solver="exact")
    >>> kernel, rms = drift_covariance(sol, t, np.full(12, 0.001), w)
    >>> kernel.shape, round(rms, 2)
    ((12, 12), 0.05)
    """
    span = float(np.ptp(times))
    kernel = np.exp(-np.abs(times[:, None] - times[None, :]) / max(DRIFT_TIME * span, 1e-12))
    keep = np.array([n in set(sol.free()) for n in sol.names])
    jac = sol.jacobian[:, keep]
    p = np.eye(len(times)) - jac @ np.linalg.pinv(jac.T @ jac) @ jac.T
    kw = kernel * np.outer(weights, weights)
    pkp = p @ kw @ p
    r = sol.residual
    seen = float(np.sum(pkp * kw))
    noise = float(np.sum(p @ np.diag((own * weights) ** 2) @ p * kw))
    variance = max(0.0, (float(r @ kw @ r) - noise) / seen) if seen > 0 else 0.0
    return kernel, math.sqrt(variance)


def few_dof_warning(n: int, dof: int) -> str:
    """The warning of a plateau fit with ``dof`` residual degrees of freedom from ``n`` plateaus."""
    return (f"only {dof} residual degree(s) of freedom ({n} plateaus): the scatter test and the errors' scale rest "
            "on few points, so the standard errors are rough (not shrunk by a small reduced chi-square, widened by "
            "the Student-t factor where a scatter is estimated); record more speeds (ident plan --speeds) or fit a "
            "map of fewer parameters")


class _HonestScale:
    """What the plateaus' residuals cannot vouch for, added to the covariance of a plateau fit.

    * no scatter beyond the plateaus' errors (``tau`` 0): the errors' scale is that of the
      plateaus' own errors; a reduced chi-square below 1 (chance, with few degrees of
      freedom) does not shrink them.
    * a scatter ``tau`` estimated from the residuals: widened by the Student-t factor of
      the residual degrees of freedom, and the scatter taken as a slow drift of the force
      (:func:`drift_covariance`): neighbouring plateaus share it, and the part a map takes
      into its parameters (the levels of a direction-dependent map, when the speeds are
      visited in order) shows in no residual, so it is propagated into the covariance.
    * ``shared``: the covariance [N^2] of errors the plateau means share (a fitted position force).

    ``times``: the plateaus' mid-times [s]; ``own``: their own standard errors [N];
    ``units``: those :meth:`describe` names.
    """

    def __init__(self, tau: float, shared: NDArray[np.float64] | None, times: NDArray[np.float64],
                 own: NDArray[np.float64], units: UnitSystem = LINEAR) -> None:
        self.tau = tau
        self.units = units
        self.shared = shared
        self.times = times
        self.own = own
        self.dof = 0
        self.chi2 = 1.0
        self.factor = 1.0
        self.floored = False
        self.drift = 0.0

    def widen(self, sol: LeastSquaresResult, weights: NDArray[np.float64]) -> LeastSquaresResult:
        """``sol`` (held parameters already out) with the covariance widened as the class says."""
        self.dof = max(sol.n_residuals - len(sol.free()), 0)
        self.chi2 = sol.rss / max(self.dof, 1)
        if self.tau == 0.0 and self.chi2 < 1.0:
            self.floored = True  # the covariance of the plateaus' own errors, unscaled
            sol = replace(sol, scaled=False).hold(())
        elif self.tau > 0.0:
            self.factor = student_factor(self.dof) ** 2
            sol = sol.inflate(self.factor)
        data = np.zeros((len(weights), len(weights))) if self.shared is None else self.shared.copy()
        if self.tau > 0.0:
            kernel, self.drift = drift_covariance(sol, self.times, self.own, weights)
            data += self.drift**2 * kernel
        if np.any(data):
            sol = add_data_covariance(sol, data * np.outer(weights, weights))
        return sol

    def describe(self) -> str:
        """The ``fit.uncertainty`` clause for what :meth:`widen` did ("" when nothing)."""
        out = ""
        if self.floored:
            out += (f"; the reduced chi-square {self.chi2:.3g} < 1 does not shrink them (the plateaus' own errors "
                    "set the scale)")
        elif self.tau > 0.0:
            out += (f"; widened {math.sqrt(self.factor):.3g}x, the Student-t factor of {self.dof} residual degrees "
                    f"of freedom at {100 * T_LEVEL:g} % (the scatter is estimated from the residuals); plus a slow "
                    f"drift of the {self.units.force_name} of rms {self.drift:.3g} {self.units.force} (correlation "
                    f"time {DRIFT_TIME:g} of the plateaus' time span K, its size from the moments of the residuals' "
                    "r^T K r, the part the map absorbs included) "
                    "propagated through the fit: A K A^T, A = (J^T W J)^-1 J^T W")
        return out


@dataclass(frozen=True, eq=False)
class _PlateauFit:
    """One plateau fit and what a comparison on common weights needs."""

    result: StaticFitResult
    model: str
    offset: bool
    residual: NDArray[np.float64]
    own: NDArray[np.float64]
    tau: float
    k: int
    at_bound: tuple[str, ...] = ()

    def row(self, tau: float, plateaus: tuple[Plateau, ...]) -> ModelComparison:
        """The comparison row of this model fitted with the plateau errors widened by the scatter ``tau`` [N].

        Models are compared on common weights (the smallest scatter of the compared fits:
        a misfit is not scatter); a fit made with another scatter is refitted for its row.
        """
        fit = self
        if tau != self.tau:
            start = np.array([self.result.values()[n] for n in _Layout(self.model, self.result.asymmetric, False,
                                                                           self.offset).names])
            fit = _fit_plateaus(plateaus, self.model, self.result.asymmetric, self.offset, "", tau_fixed=tau,
                                start=start, own_fixed=self.own)
        sigma = np.sqrt(fit.own**2 + tau**2)
        rss = float(np.sum((fit.residual / sigma) ** 2))
        rmse = float(np.sqrt(np.mean(fit.residual**2)))
        return ModelComparison.from_rss(fit.result.model_name, len(fit.residual), fit.k, rss, rmse, fit.at_bound,
                                        refit=fit is not self)


def _fit_plateaus(
    plateaus: tuple[Plateau, ...], model: str, asymmetric: bool, offset: bool, source: str,
    level_only: str | None = None, tau_fixed: float | None = None, start: NDArray[np.float64] | None = None,
    own_fixed: NDArray[np.float64] | None = None, shared: NDArray[np.float64] | None = None,
    units: UnitSystem = LINEAR,
) -> _PlateauFit:
    """One plateau fit; ``model`` ``coulomb`` with ``level_only`` (the warning) for a one-speed record.

    ``tau_fixed``: the plateau-to-plateau scatter [N] to use instead of estimating it;
    ``start`` and ``own_fixed`` (the plateaus' errors [N]): a refit with other weights, one
    solve from ``start``; ``shared``: covariance [N^2] of errors shared by the plateau
    means, added to the parameters' covariance; ``units``: those the texts name.
    """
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
            # a simpler model only helps where there is one
            advice = ("record plateaus at more speeds (a constant-velocity record; see ident plan)"
                      if model in ("coulomb", "coulomb-viscous") else
                      "record more speeds or use the coulomb-viscous model")
            raise InputError(f"{source or 'record'}: {n} constant-velocity plateaus{direction}, {what} "
                             f"needs at least {need + 1}; {advice}")
    if offset and not (np.any(v > 0) and np.any(v < 0)):
        raise InputError(f"{source or 'record'}: the 'offset' parameter needs plateaus in both directions")

    starts = _grid_starts(layout, v, F, 1.0 / sF, None, None) if start is None else [start]
    sigma = sF.copy() if own_fixed is None else np.sqrt(own_fixed**2 + (tau_fixed or 0.0) ** 2)

    def residual_fn(p: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        f, J, _ = _friction(layout, p, v)
        pred = f + (p[-1] if offset else 0.0)
        r = F - pred
        assert J is not None
        dpred = np.column_stack([J, np.ones_like(v)]) if offset else J
        return r / sigma, -dpred / sigma[:, None]

    for _ in range(3 if own_fixed is None else 0):  # effective variance: errors in velocity through the slope
        sol = solve(layout, residual_fn, starts, dense=True)
        _, _, dfdv = _friction(layout, sol.values, v, jac=False)
        sigma = np.sqrt(sF**2 + (dfdv * sv) ** 2)
        starts = [sol.values]
    sol = solve(layout, residual_fn, starts, max_nfev=400 if own_fixed is None else RESOLVE_NFEV, dense=True)
    # Plateau-to-plateau scatter beyond the plateaus' own errors (a drift, a position
    # force, a model that does not quite fit): when the chi-square test rejects the
    # plateaus' errors, a common scatter tau is added to each (random-effects weights).
    own = sigma.copy() if own_fixed is None else own_fixed
    chi2_first = sol.rss / max(sol.dof, 1)
    tau = 0.0
    if tau_fixed is not None:
        tau = float(tau_fixed)
        if tau > 0 and own_fixed is None:
            sigma = np.sqrt(own**2 + tau**2)
            sol = solve(layout, residual_fn, [sol.values], max_nfev=RESOLVE_NFEV, dense=True)
    elif sol.dof >= 1 and sol.rss > chi_square_isf(sol.dof, 1.0 - SCATTER_TEST_LEVEL):
        for _ in range(3):
            previous, tau = tau, excess_scatter(sol.residual * sigma, own, sol.dof)
            sigma = np.sqrt(own**2 + tau**2)
            sol = solve(layout, residual_fn, [sol.values], max_nfev=RESOLVE_NFEV, dense=True)
            if abs(tau - previous) <= 0.02 * tau:
                break
    # Residuals that follow each other in time (a drift shared by neighbouring plateaus)
    # are fewer independent points than they look: inflate by the effective number.
    # (With a scatter estimated, the drift covariance of _HonestScale carries it instead.)
    order = np.argsort([p.t_start for p in plateaus])
    inflation, rho = correlation_inflation(sol.residual[order]) if tau == 0.0 else (1.0, 0.0)
    if inflation > 1.0:
        sol = sol.inflate(inflation)
    values = dict(zip(layout.names, sol.values))
    weights = 1.0 / sigma
    honest = _HonestScale(tau, shared, np.array([0.5 * (p.t_start + p.t_stop) for p in plateaus]), own, units)
    sol, params, names, corr, warnings = flag_and_estimate(layout, sol, values, v, MIN_STRIBECK_PLATEAUS, "plateaus",
                                                           None, level_only,
                                                           widen=lambda s: honest.widen(s, weights), units=units)
    if honest.dof <= FEW_DOF:
        warnings.append(few_dof_warning(len(v), honest.dof))
    if level_only:
        model = "coulomb-viscous"
    rss_w = sol.rss
    rmse = float(np.sqrt(np.mean((sol.residual * sigma) ** 2)))
    k = len(layout.names) - len(sol.at_bound)
    aic, bic = information_criteria(rss_w, len(v), k)
    chi2_red = rss_w / max(len(v) - k, 1)
    if tau > 0:
        uncertainty = (f"s^2 (J^T J)^-1 with each plateau's standard error widened by a plateau-to-plateau scatter "
                       f"of {tau:.3g} {units.force} (the plateaus scatter beyond their own errors: reduced chi-square "
                       f"{chi2_first:.3g} before, chi-square test at {100 * (1 - SCATTER_TEST_LEVEL):g} %)")
    else:
        uncertainty = ("s^2 (J^T J)^-1 from the plateaus' standard errors (batch means), scaled by the reduced "
                       "chi-square (no scatter beyond the plateaus' errors, chi-square test at "
                       f"{100 * (1 - SCATTER_TEST_LEVEL):g} %)")
    uncertainty += honest.describe()
    if inflation > 1.0:
        uncertainty += (f"; covariance inflated {inflation:.3g}x for residuals correlated in time order (lag-one "
                        f"correlation {rho:.2f}: effective plateaus n (1 - rho) / (1 + rho))")
    if shared is not None:
        spread = float(np.sqrt(np.mean(np.diag(shared))))
        uncertainty += (f"; plus the position force's uncertainty carried into the plateau means (rms "
                        f"{spread:.2g} {units.force}, shared by neighbouring plateaus) and through the fit: "
                        "A D C_g D^T A^T, "
                        "D the plateau means' sensitivity to the position force's parameters, C_g their "
                        "covariance, A = (J^T W J)^-1 J^T W")
    uncertainty += conditional_on(params)
    summary = FitSummary(
        # Both chi-squares named where there are two: with the scatter term, and on the plateaus' own errors.
        method=("weighted bounded nonlinear least squares on plateau means (reduced chi-square "
                + (f"{chi2_red:.3g} with the plateau-to-plateau scatter, {chi2_first:.3g} on the plateaus' own "
                   "errors)" if tau > 0 else f"{chi2_red:.3g})")),
        n_samples=len(v), rmse=rmse, rss=rss_w, aic=aic, bic=bic, condition=sol.condition, source=source,
        warnings=tuple(warnings), uncertainty=uncertainty, scatter=tau)
    result = StaticFitResult(
        model_name=model, asymmetric=asymmetric, route="plateaus", parameters=params, fitted_names=names,
        correlation=corr, summary=summary, plateaus=plateaus, points_velocity=v,
        points_force=F - (values.get("offset", 0.0)), points_stderr=sigma)
    return _PlateauFit(result, layout.model, offset, sol.residual * sigma, own, tau, k, tuple(sol.at_bound))


