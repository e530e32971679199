"""Time-domain stages of the GMS fit: the attraction ``C`` by a 1-D search, then all of
``k_i``, ``W_i``, ``C`` by least squares.

Why the refinement is built as it is. The GMS switch from stick to slip (and the reset
at a reversal) makes the simulated friction a piecewise-smooth function of the
parameters: between switches each element obeys ``F+ = F + k dx`` (stick),
``F+ = alpha s(v)`` (the step where it reaches its slip level) or
``F+ = alpha s + (F - alpha s) exp(-C dt / |s|)`` (slip), all smooth. With the
*switching pattern fixed* (which branch each element takes at each step) the record is a
smooth recursion, linear in the element forces: ``F+ = a F + b``. Its forward
sensitivities obey the same linear recursion, so the friction and its exact Jacobian in
the (log-scaled, order-one) parameters are a few vectorised linear-recurrence passes
(:class:`~ident.fitting.gms.pattern.PatternModel`; the hand-derived sensitivities are tested
against casadi's AD of the same recursion built with ``mapaccum``, a reference in the tests
that is ``O(m N^2)`` and seconds per Jacobian on a 60k-sample record). The pattern is re-read at
every evaluation, as the exact kernel would switch at those parameters (vectorised,
:meth:`~ident.fitting.gms.pattern.PatternModel.update_pattern`), so the least-squares problem *is* the exact
kernel's, only differentiated piece by piece. Those residuals and Jacobians feed a
bounded trust-region least-squares solver (scipy's ``trf``: a Gauss-Newton method is
what a ``2N + 1`` parameter least-squares problem wants; ipopt would have to be given the
same Gauss-Newton Hessian): first on every q-th residual row (the model still runs at the
full rate), then on all rows from there, so the answer is the full problem's. A smoothed
switch would change the model; multiple shooting would add ``N`` states per sample for a
recursion that is not stiff (the kernel integrates exactly). The knots fit is what makes
this start near the truth: its pattern is already almost the final one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.delay import (
    JACKKNIFE_SPARE_BRANCHES,
    autocorrelation_inflation,
    branch_jackknife,
    branch_labels,
    widened,
)
from ident.fitting.gms.pattern import PatternModel
from ident.fitting.gms.record import FrictionRecord
from ident.fitting.lsq import covariance_from_jacobian
from ident.fitting.results import ParameterEstimate
from ident.models.dynamic import GMS, GMS_PARAMETERS
from ident.models.static import AsymmetricStribeck, CoulombViscous
from ident.units import unit_system

#: Bounds of the attraction parameter searched by :func:`fit_attraction` [N/s].
C_BOUNDS = (1.0, 1e7)
#: The refinement may move each k_i and W_i by at most this factor from its start.
REFINE_FACTOR = 20.0
#: Residual rows of the coarse stage of :func:`refine_gms` (every q-th sample).
COARSE_ROWS = 8000
#: Relative cost tolerances and evaluation limits of the coarse and the full stage.
COARSE_FTOL, FULL_FTOL = 1e-8, 1e-10
MAX_NFEV_COARSE, MAX_NFEV_FULL = 30, 30
#: Largest timing shift of the model's friction against the record's refined along with the
#: parameters [samples].
TIMING_BOUND = 1.0


def timing_at_bound(timing: float, time: NDArray[np.float64]) -> bool:
    """Whether a refined timing [s] lies at its bound, :data:`TIMING_BOUND` samples of the record's
    ``time`` [s] (its median step), where its standard error no longer applies.

    Examples
    --------
    >>> timing_at_bound(-1e-3, np.arange(5) * 1e-3), timing_at_bound(2e-4, np.arange(5) * 1e-3)
    (True, False)
    """
    return bool(abs(timing) >= 0.99 * TIMING_BOUND * float(np.median(np.diff(time))))
#: C is called not identifiable when the cost changes by less than this (relative)
#: between C / 10 and C * 10.
C_FLAT = 1e-4


def _cost(model: GMS, record: FrictionRecord, w: NDArray[np.float64], timing: float = 0.0) -> float:
    F = model.simulate_displacement(record.time, record.position).force  # same numbers as simulate_pattern
    if timing != 0.0:
        F = F - timing * np.gradient(F)
    return float(np.sum(w * (F - record.friction) ** 2))



@dataclass(frozen=True)
class AttractionFit:
    """The attraction parameter from a 1-D search with the elements fixed.

    Attributes
    ----------
    C : float
        Estimate [N/s]; when not identifiable, the ``C`` of the model searched from (a
        flat cost chooses none: its minimum on the grid means nothing), which is kept.
    identifiable : bool
        False when the cost hardly changes between C / 10 and 10 C (no Stribeck
        effect in the data: e.g. pre-sliding only, or a Coulomb static model).
    at_bound : bool
        True when the estimate is at a search bound (never when not identifiable).
    grid : tuple of tuple of float
        ``(C, cost)`` of the coarse grid.
    """

    C: float
    identifiable: bool
    at_bound: bool
    grid: tuple[tuple[float, float], ...] = ()


def fit_attraction(
    model: GMS, record: FrictionRecord, weights: ArrayLike | None = None, bounds: tuple[float, float] = C_BOUNDS
) -> AttractionFit:
    """The attraction ``C`` [N/s] minimising the time-domain friction residual, elements fixed.

    A coarse grid of 15 log-spaced values, then a bounded Brent search on ``log10 C``
    around the best grid point (deterministic).

    Parameters
    ----------
    model : GMS
        Elements and static part (its ``C`` is kept when the cost does not change with ``C``).
    record : FrictionRecord
        Measured friction and displacement.
    weights : array_like, optional
        Per-sample weights (default 1).
    bounds : tuple of float
        Search interval [N/s].

    Returns
    -------
    AttractionFit

    Examples
    --------
    >>> from ident.data.dataset import Dataset
    >>> t = np.arange(0, 2, 1e-3); x = 1e-3 * np.sin(np.pi * t)
    >>> true = GMS(C=3000.0)
    >>> F = true.simulate_displacement(t, x).force
    >>> rec = FrictionRecord(t, x, F, np.gradient(x, t), 0.0, 0.0, 100.0)
    >>> fit = fit_attraction(replace(true, C=100.0), rec)
    >>> round(fit.C), fit.identifiable
    (3000, True)
    """
    from scipy.optimize import minimize_scalar

    w = np.ones(record.n_samples) if weights is None else np.asarray(weights, dtype=float)
    lo, hi = math.log10(bounds[0]), math.log10(bounds[1])

    def cost(logc: float) -> float:
        return _cost(replace(model, C=10.0**logc), record, w)

    grid = np.linspace(lo, hi, 15)
    costs = np.array([cost(g) for g in grid])
    i = int(np.argmin(costs))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": 1e-4})
    best = float(res.x) if res.fun <= costs[i] else float(grid[i])
    c_best = cost(best)
    spread = max(abs(cost(min(best + 1, hi)) - c_best), abs(cost(max(best - 1, lo)) - c_best))
    identifiable = spread > C_FLAT * max(c_best, 1e-300)
    at_bound = identifiable and (best <= lo + 1e-3 or best >= hi - 1e-3)
    scan = tuple((float(10.0**g), float(c)) for g, c in zip(grid, costs))
    if not identifiable:  # a flat cost: its grid minimum is noise; the model's C is kept
        return AttractionFit(float(model.C), False, False, scan)
    return AttractionFit(10.0**best, True, bool(at_bound), scan)



#: Largest level shift searched by :func:`fit_level_shift`, as a fraction of the mean static level.
SHIFT_BOUND = 0.02


def shifted_levels(static: Any, shift: float) -> Any:
    """A direction-dependent map with its friction shifted by ``shift`` [N] in both directions.

    The positive side's ``F_c`` and ``F_s`` rise by ``shift``, the negative side's magnitudes
    fall by it: the one combination of the two directions' levels that a constant-velocity
    fit does not separate from its position force (the plateaus of both directions move
    alike) and that the pre-sliding loops show as a shift of every branch.

    Parameters
    ----------
    static : AsymmetricStribeck
        The direction-dependent map.
    shift : float
        Shift of the friction [N] (positive: towards the positive direction's level).

    Returns
    -------
    AsymmetricStribeck
    """
    return AsymmetricStribeck(replace(static.positive, F_c=static.positive.F_c + shift,
                                      F_s=static.positive.F_s + shift),
                              replace(static.negative, F_c=static.negative.F_c - shift,
                                      F_s=static.negative.F_s - shift))


def fit_level_shift(model: GMS, record: FrictionRecord, weights: ArrayLike | None = None, timing: float = 0.0
                    ) -> float:
    """The level shift [N] of a direction-dependent map minimising the time-domain residual.

    Bounded Brent search on ``shift`` within ``SHIFT_BOUND`` of the mean static level,
    the elements and ``C`` fixed (:func:`shifted_levels`); 0 for a symmetric map. The
    constant-velocity fit leaves this one combination of the two directions' levels to
    its position force; the pre-sliding record's branches fix it.

    Parameters
    ----------
    model : GMS
        The knots-stage model (elements, C, the static map to shift).
    record : FrictionRecord
        The fit record.
    weights : array_like, optional
        Per-sample weights (default 1).
    timing : float
        Timing shift of the model's friction [samples] (:attr:`Refinement.timing` over the
        sample time), as the refinement compares it.

    Returns
    -------
    float
        The shift [N] (0 when no shift lowers the cost, or the map is symmetric).
    """
    from scipy.optimize import minimize_scalar

    if not isinstance(model.static, AsymmetricStribeck):
        return 0.0
    w = np.ones(record.n_samples) if weights is None else np.asarray(weights, dtype=float)
    bound = SHIFT_BOUND * 0.5 * (model.static.positive.F_s + model.static.negative.F_s)

    def cost(b: float) -> float:
        return _cost(replace(model, static=shifted_levels(model.static, b)), record, w, timing)

    res = minimize_scalar(cost, bounds=(-bound, bound), method="bounded", options={"xatol": 1e-4 * bound})
    return float(res.x) if res.fun < cost(0.0) else 0.0


@dataclass(frozen=True)
class Refinement:
    """Result of the time-domain refinement.

    Attributes
    ----------
    model : GMS
        Refined model.
    parameters : tuple of ParameterEstimate
        ``k_i``, ``W_i``, ``alpha_i``, ``C`` with standard errors.
    cost_start, cost : float
        Exact weighted residual sum of squares before and after [N^2].
    outer_iterations : int
        Least-squares stages run (coarse rows, all rows).
    pattern_changes : tuple of int
        Element-steps whose branch changed over each stage (the pattern is re-read at
        every evaluation).
    stderr_inflation : float
        Factor applied to the standard errors for the autocorrelation of the residuals.
    evaluations : int
        Model evaluations of the least-squares solver.
    correlation : tuple of tuple of float, optional
        Correlation matrix of the ``parameters`` with a standard error, in their order
        (None without a covariance).
    timing : float
        Shift of the model's friction against the record's [s], fitted along with the
        parameters (positive: the record's friction lags the model's); 0 when not fitted.
    timing_stderr : float or None
        Its standard error [s].
    uncertainty : dict
        What the standard errors are made of (JSON-ready: ``method``,
        ``autocorrelation_factor``, ``timing`` [s], ``timing_stderr`` [s] and per
        parameter ``stderr``, ``timing_held`` and ``timing``, in the parameter's unit).
    values_covariance : ndarray or None
        Covariance of ``k_i, W_i, alpha_i, C`` (:func:`value_names` order), the static map
        held fixed.
    static_sensitivity : (names, ndarray) or None
        Derivatives of those values in each static parameter (:func:`with_static_uncertainty`).
    level_shift_stderr : float or None
        Standard error of the level shift of a direction-dependent map [N]
        (:func:`fit_level_shift`), with the refined parameters free, the residuals' raised to the
        branch jackknife's as the others' (:func:`widened`); None when no shift was fitted.
    level_shift_step : float or None
        The Gauss-Newton step [N] of the shift with the refined parameters free (0 at the
        joint optimum; :func:`~ident.fitting.gms.fit_gms` steps and refines again).
    """

    model: GMS
    parameters: tuple[ParameterEstimate, ...]
    cost_start: float
    cost: float
    outer_iterations: int
    pattern_changes: tuple[int, ...]
    stderr_inflation: float
    evaluations: int = 0
    correlation: tuple[tuple[float, ...], ...] | None = None
    timing: float = 0.0
    timing_stderr: float | None = None
    uncertainty: dict[str, Any] = field(default_factory=dict)
    values_covariance: NDArray[np.float64] | None = field(default=None, repr=False)
    static_sensitivity: tuple[tuple[str, ...], NDArray[np.float64]] | None = field(default=None, repr=False)
    level_shift_stderr: float | None = None
    level_shift_step: float | None = None


def refine_gms(
    model: GMS,
    record: FrictionRecord,
    weights: ArrayLike | None = None,
    fit_sum_W: bool = False,
    fit_C: bool = True,
    coarse_rows: int = COARSE_ROWS,
    progress: Callable[[str], None] | None = None,
    fit_timing: bool = True,
    level_shift: bool = False,
    branches: Sequence[int] | None = None,
) -> Refinement:
    """Refine ``k_i``, ``W_i`` and ``C`` by time-domain least squares (module docstring).

    Two stages of the same bounded Gauss-Newton (scipy ``trf``) on the exact model: first
    on every ``q``-th residual (about ``coarse_rows`` of them; the model is still run at
    the full rate, only the rows of the least-squares problem are thinned), then on all
    residuals from there, so the solution is the full problem's; the coarse stage only
    makes the long way from the start cheap.

    With ``fit_timing`` the model's friction is compared at a shifted time,
    ``F(t - tau) ~ F - tau dF/dt`` with ``|tau|`` at most ``TIMING_BOUND`` samples, ``tau``
    a parameter of the same least squares: a record's force and position are sampled at
    instants that may be a fraction of a sample apart (the drive's own sampling, the
    integration of a simulated record: the project's default axis reads about 0.05 ms, half
    its plant step), and a model fitted with them taken as simultaneous is biased (``k_1``
    and ``C`` by several standard errors there). The standard errors are marginal over
    ``tau`` (``uncertainty`` says how much it adds). A delay of a sample or more is the
    business of :func:`~ident.fitting.gms.estimate_gms_drive`.

    The standard errors do not trust the residuals alone: the covariance of the values (``k_i``,
    ``W_i``, ``alpha_i``, ``C``, the timing) is the residual covariance's (times the residuals'
    autocorrelation factor) raised to that of a delete-one-branch jackknife over the record's
    branches (the runs between its reversals, :func:`branch_jackknife`) in every direction
    where the jackknife's is the larger (:func:`widened`): each value's standard error, and any
    combination's, is at least both. An error that
    the residuals do not show as noise, but that differs from turn to turn, is seen by the
    second: a model driven by an encoder's quantised position (near a turn, where the axis
    creeps and the closed loop hunts on the encoder's counts, the position is known to a count
    only, and the same at every noise seed), drift, a model that is not the truth. An error
    that every branch shares is seen by neither.

    Parameters
    ----------
    model : GMS
        Start (the knots fit with its ``C``).
    record : FrictionRecord
        Measured friction and displacement.
    weights : array_like, optional
        Per-sample weights (0 leaves a sample out); default 1.
    fit_sum_W : bool
        Also refine ``sum W`` (the static level ``F_s`` is then scaled to it); by default
        ``sum W`` stays at the static model's ``F_s``.
    fit_C : bool
        Refine ``C`` (False when it is not identifiable).
    coarse_rows : int
        Residual rows of the coarse stage (no coarse stage for records at most twice as long).
    progress : callable, optional
        Called with one line of text (the cost) at the start and after each stage.
    fit_timing : bool
        Fit the sub-sample timing of the model's friction against the record's along.
    level_shift : bool
        The direction-dependent map's levels were shifted on this record
        (:func:`fit_level_shift`): give the shift's standard error.
    branches : sequence of int, optional
        Sample indices of the record's reversals, where its branches for the jackknife
        begin (:func:`~ident.fitting.gms.fit_gms` gives those of its reversals); default those
        :func:`~ident.fitting.reversals.find_reversals` finds with its default settings.

    Returns
    -------
    Refinement

    Examples
    --------
    >>> t = np.arange(0, 4, 1e-3)
    >>> x = np.where(t < 2, 2e-5 * np.sin(np.pi * t), 1e-3 * np.sin(np.pi * t))
    >>> true = GMS(k=(1e7, 1e6), alpha=(0.5, 0.5))
    >>> rec = FrictionRecord(t, x, true.simulate_displacement(t, x).force, np.gradient(x, t), 0.0, 0.0, 100.0)
    >>> start = GMS(k=(1.2e7, 0.9e6), alpha=(0.45, 0.55), C=1000.0)
    >>> ref = refine_gms(start, rec)
    >>> [round(k / 1e6, 4) for k in ref.model.k], round(ref.model.C)
    ([10.0, 1.0], 2000)
    """
    from ident.fitting.lsq import fit_least_squares

    w = np.ones(record.n_samples) if weights is None else np.asarray(weights, dtype=float)
    sw = np.sqrt(w)
    k0 = np.maximum(np.asarray(model.k, float), 1e-9 * max(model.k))
    W0 = np.maximum(np.asarray(model.W, float), 1e-9 * max(model.W))
    if fit_sum_W and isinstance(model.static, CoulombViscous):
        fit_sum_W = False
    pm = PatternModel(record, model.static, k0, W0, model.C, fit_sum_W, fit_C)
    lim = math.log(REFINE_FACTOR)
    n_free = pm.n_p + (1 if fit_timing else 0)
    lower = np.full(n_free, -lim)
    upper = np.full(n_free, lim)
    if fit_C:
        lower[pm.n_p - 1] = math.log(C_BOUNDS[0] / model.C)
        upper[pm.n_p - 1] = math.log(C_BOUNDS[1] / model.C)
    if fit_timing:
        lower[-1], upper[-1] = -TIMING_BOUND, TIMING_BOUND
    th = np.zeros(n_free)
    F, modes = pm.exact_pattern(th[:pm.n_p])
    cost_start = float(np.sum(w * (F - record.friction) ** 2))
    pm.set_pattern(modes)
    force = unit_system(record.axis).force
    force_squared = f"{force}^2" if " " not in force else f"({force})^2"  # N^2, (N m)^2
    if progress is not None:
        progress(f"  refinement start: cost {cost_start:.6g} {force_squared}")
    everything = np.flatnonzero(w > 0)
    q = max(1, len(everything) // max(int(coarse_rows), 1))
    stages = [("coarse", everything[::q], COARSE_FTOL, MAX_NFEV_COARSE)] if q > 1 else []
    stages.append(("full", everything, FULL_FTOL, MAX_NFEV_FULL))
    names = [f"log k_{i + 1}" for i in range(pm.n)] + [f"log W_{i + 1}" for i in range(pm.n_w)] \
        + (["log C"] if fit_C else []) + (["timing"] if fit_timing else [])
    best_th = th
    changes: list[int] = []
    evaluations = 0
    for label, rows, ftol, max_nfev in stages:
        start_modes = pm.pattern.copy()
        fun, jac = _stage_problem(pm, rows, sw[rows], record.friction[rows], fit_timing)
        # The solver's coordinates are the log offsets th themselves (scale 1, no log scale of its own).
        result = fit_least_squares(fun, best_th, jac=jac, lower=lower, upper=upper, names=names, x_scale=1.0,
                                   tr_solver=None, ftol=ftol, xtol=1e-10, gtol=1e-10, max_nfev=max_nfev)
        best_th = result.values.copy()
        evaluations += result.n_evaluations
        pm.update_pattern(best_th[:pm.n_p])
        changes.append(int(np.sum(pm.pattern != start_modes)))
        if progress is not None:
            row_cost = 2 * result.cost * len(everything) / len(rows)
            progress(f"  refinement {label} ({len(rows)} rows): cost {row_cost:.6g} "
                     f"{force_squared}, {result.n_evaluations} evaluations, pattern changes {changes[-1]}")
    tau = float(best_th[-1]) if fit_timing else 0.0
    final = pm.model(best_th[:pm.n_p])
    cost = _cost(final, record, w, tau)  # the exact kernel
    if not cost <= cost_start:  # pragma: no cover - the least-squares solver never increases the cost
        best_th, final, cost, tau = th, pm.model(th[:pm.n_p]), cost_start, 0.0
    # Standard errors from the Jacobian at the solution (all rows).
    pm.update_pattern(best_th[:pm.n_p])
    sim, J = _shifted(pm, best_th, fit_timing)
    keep = w > 0
    r = (sim - record.friction)[keep] * sw[keep]
    Jw = J[keep] * sw[keep, None]
    cov, _cond = covariance_from_jacobian(Jw, r)
    inflation = autocorrelation_inflation(r)
    if cov is not None:
        cov = cov * inflation**2
    if branches is None:
        from ident.fitting.reversals import find_reversals

        branches = [rev.index for rev in find_reversals(record.time, record.position, axis=record.axis).reversals]
    branch_of = branch_labels(record.n_samples, branches)[keep]
    n_branches = len(np.unique(branch_of))
    jack = None if cov is None else branch_jackknife(Jw, r, branch_of)
    ts = float(np.median(np.diff(record.time)))
    wide = widened(cov, jack)
    timing_se = None if wide is None or not fit_timing else float(math.sqrt(wide[-1, -1])) * ts
    # The model's parameters with the timing free: the submatrix of the covariance (marginal), the
    # residuals' and the jackknife's, each value's variance the larger of the two.
    th_model, lo, hi = best_th[:pm.n_p], lower[:pm.n_p], upper[:pm.n_p]
    base, G = _value_jacobian(pm, th_model)
    sub = slice(None, pm.n_p)
    own_res = _propagated(G, None if cov is None else cov[sub, sub])
    own_jack = _propagated(G, None if jack is None else jack[sub, sub])
    own = widened(own_res, own_jack)
    C_at_bound = bool(fit_C and (th_model[-1] <= lo[-1] + 1e-6 or th_model[-1] >= hi[-1] - 1e-6))
    params, corr = _estimates_from(pm.n, base, own, fit_C, C_at_bound)
    found = _static_sensitivity(final, record, keep, sw, tau, Jw, G, pm.n_p)
    sensitivity = None if found is None else found[:2]
    shift_se = shift_step = None
    if level_shift and found is not None and isinstance(final.static, AsymmetricStribeck):
        # The level shift (fitted before, on this record) as one more column of the same problem:
        # its standard error with the elements, C and the timing free.
        names_s, _, Js = found
        sign = np.array([{"F_c_pos": 1.0, "F_s_pos": 1.0, "F_c_neg": -1.0, "F_s_neg": -1.0}.get(n, 0.0)
                         for n in names_s])
        Jj = np.c_[Jw, Js @ sign]
        joint, _ = covariance_from_jacobian(Jj, r)
        # The same rule as the others': the residuals' or the branch jackknife's, the larger.
        joint = widened(None if joint is None else joint * inflation**2, branch_jackknife(Jj, r, branch_of))
        shift_se = None if joint is None else float(math.sqrt(joint[-1, -1]))
        # The Gauss-Newton step of the joint problem in the shift (the others free): the shift
        # was fitted with the knots-stage elements, and it is correlated with them.
        shift_step = float(np.linalg.lstsq(Jj, -r, rcond=None)[0][-1])
    budget: dict[str, Any] = {"method": UNCERTAINTY_METHOD, "autocorrelation_factor": inflation,
                              "jackknife_branches": n_branches if jack is not None else 0}
    if jack is None:
        budget["jackknife_note"] = (
            "no jackknife: no residual covariance (J^T J singular)" if cov is None else
            f"no jackknife: {n_branches} branches for {Jw.shape[1]} free parameters"
            if n_branches < Jw.shape[1] + JACKKNIFE_SPARE_BRANCHES else
            "no jackknife: a branch holds all the record says of a parameter")
    res_rows, _ = _estimates_from(pm.n, base, own_res, fit_C, C_at_bound)
    jack_rows, _ = _estimates_from(pm.n, base, own_jack, fit_C, C_at_bound)
    parts: dict[str, dict[str, Any]] = {
        p.name: {"stderr": p.stderr, "residual": res.stderr, "jackknife": None if jack is None else jk.stderr}
        for p, res, jk in zip(params, res_rows, jack_rows)}
    if fit_timing:
        # The same with the timing held at its estimate: the covariances conditional on it.
        def held_at(c: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
            return None if c is None else _propagated(G, c[sub, sub] - np.outer(c[sub, -1], c[-1, sub]) / c[-1, -1])

        alone, _ = _estimates_from(pm.n, base, widened(held_at(cov), held_at(jack)), fit_C, C_at_bound)
        for p, kept in zip(params, alone):
            parts[p.name].update(timing_held=kept.stderr, timing=None if p.stderr is None or kept.stderr is None
                                 else math.sqrt(max(p.stderr**2 - kept.stderr**2, 0.0)))
        budget.update(timing=tau * ts, timing_stderr=timing_se)
    budget["parameters"] = parts
    return Refinement(final, params, cost_start, cost, len(stages), tuple(changes), inflation, evaluations, corr,
                      tau * ts, timing_se, budget, own, sensitivity, shift_se, shift_step)


def _static_sensitivity(model: GMS, record: FrictionRecord, keep: NDArray[np.bool_], sw: NDArray[np.float64],
                        tau: float, Jw: NDArray[np.float64], G: NDArray[np.float64], n_p: int
                        ) -> tuple[tuple[str, ...], NDArray[np.float64], NDArray[np.float64]] | None:
    """How the refined ``k_i, W_i, alpha_i, C`` move with each parameter of the static map held fixed.

    A static map off by ``ds`` moves the least-squares solution by ``-(J^T J)^-1 J^T J_s ds``
    (``J_s`` the friction's derivatives in the static parameters, central differences of the
    exact kernel), and ``W_i = alpha_i F_s`` moves with the reference level directly.
    Returns the names, the derivatives, shape (values, names), and ``J_s`` (weighted, the
    kept rows); None when ``J`` is singular.
    """
    static = model.static
    base = static.parameters()
    names = tuple(base)
    cols, level = [], []
    def at(values: dict[str, float]) -> tuple[NDArray[np.float64], float] | None:
        try:
            moved = type(static).from_parameters(values)
        except ValueError:  # a step out of the parameter's bounds (sigma_2 = 0, say)
            return None
        F = replace(model, static=moved).simulate_displacement(record.time, record.position).force
        return (F - tau * np.gradient(F) if tau != 0.0 else F), float(moved.kernel_params()[1])

    middle = at(dict(base))
    assert middle is not None
    for name in names:
        h = 1e-6 * max(abs(float(base[name])), 1e-6)
        # Central differences; one-sided at a bound.
        up = at({**base, name: float(base[name]) + h}) or middle
        down = at({**base, name: float(base[name]) - h}) or middle
        span = h * ((up is not middle) + (down is not middle))
        cols.append((up[0] - down[0]) / span if span else np.zeros_like(middle[0]))
        level.append((up[1] - down[1]) / span if span else 0.0)
    Js = np.column_stack(cols)[keep] * sw[keep, None]
    try:
        delta = np.linalg.lstsq(Jw, Js, rcond=None)[0]
    except np.linalg.LinAlgError:  # pragma: no cover - lstsq solves any shape
        return None
    D = -G @ delta[:n_p]
    n = (G.shape[0] - 1) // 3
    alpha = np.asarray(model.alpha, dtype=float)
    D[n:2 * n] += alpha[:, None] * np.asarray(level)[None, :]
    return names, D, Js


def with_static_uncertainty(refinement: Refinement, names: Sequence[str], covariance: ArrayLike
                            ) -> tuple[tuple[ParameterEstimate, ...], tuple[tuple[float, ...], ...] | None,
                                       dict[str, Any]]:
    """The refined parameters' standard errors and correlations with the static map's uncertainty.

    The GMS fit holds the static map fixed; an error of the map moves the refined values
    (:func:`_static_sensitivity`). With the map's covariance ``covariance`` over ``names``
    (model-file names of its parameters, those without a standard error left out), the
    values' covariance becomes ``V + D S D^T``, and their covariance with the static
    parameters ``D S``.

    Parameters
    ----------
    refinement : Refinement
        From :func:`refine_gms`.
    names : sequence of str
        Static parameters with a standard error (``F_c``, ``F_s``, ..., or their
        ``_pos``/``_neg`` forms).
    covariance : array_like
        Their covariance, in squared units.

    Returns
    -------
    parameters : tuple of ParameterEstimate
        As :attr:`Refinement.parameters`, the standard errors widened.
    correlation : tuple of tuple of float or None
        Over the rows with a standard error, in their order.
    budget : dict
        ``static`` per parameter [its unit] (the part the map adds, in quadrature) and
        ``cross``: ``{"names": static names, "covariance": {value name: [covariance with each]}}``.
    """
    rows = refinement.parameters
    if refinement.values_covariance is None or refinement.static_sensitivity is None:
        return rows, refinement.correlation, {}
    own_names, D = refinement.static_sensitivity
    pick = [i for i, name in enumerate(names) if name in own_names]
    if not pick:
        return rows, refinement.correlation, {}
    S = np.asarray(covariance, dtype=float)[np.ix_(pick, pick)]
    used = [names[i] for i in pick]
    D = D[:, [own_names.index(name) for name in used]]
    extra = D @ S @ D.T
    n = (D.shape[0] - 1) // 3
    base = np.array([row.value for row in rows])
    C_at_bound = rows[-1].note == "at its bound"
    fit_C = not rows[-1].fixed
    params, corr = _estimates_from(n, base, refinement.values_covariance + extra, fit_C, C_at_bound)
    # Rows without a standard error of their own keep it so (fixed, at a bound, no covariance);
    # a row the constraints held (sum W = F_s) takes what the map's error moves it by.
    params = tuple(new if old.stderr is not None or old.note.startswith(HELD) else old
                   for new, old in zip(params, rows))
    cross = D @ S
    budget = {"static": {row.name: float(math.sqrt(max(extra[i, i], 0.0))) for i, row in enumerate(rows)},
              "cross": {"names": used, "covariance": {row.name: [float(v) for v in cross[i]]
                                                      for i, row in enumerate(rows)}}}
    return params, corr, budget


#: How :func:`refine_gms` obtains its standard errors, in words (the model file's ``fit.uncertainty.method``).
UNCERTAINTY_METHOD = (
    "Gauss-Newton covariance s^2 (J^T J)^-1 of the time-domain residuals at the solution, scaled by the "
    "residuals' autocorrelation factor sqrt(1 + 2 sum rho_k) ('residual'), raised to that of a delete-one-"
    "branch jackknife over the runs between the record's reversals in every direction where that is larger "
    "(cov + the positive part of jack - cov: each value's and each combination's variance at least both; "
    "'jackknife': it carries an error that differs from turn to turn, such as that of a "
    "model driven by an encoder's quantised position, which the residuals do not show as noise; an error every "
    "branch shares is not seen); the timing of the model's friction against the "
    "record's (a sub-sample shift: the drive's and the record's sampling of force and position) is a free "
    "parameter of the fit, and the elements' and C's standard errors are marginal over it ('timing_held': "
    "with it fixed; 'timing': the part it adds, in quadrature)")


def _shifted(pm: PatternModel, p: NDArray[np.float64], fit_timing: bool
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Friction and Jacobian at every sample with the timing shift ``p[-1]`` [samples] applied
    (``F(t - tau T) ~ F - tau dF/dk``); the shift's own column last."""
    if not fit_timing:
        return pm.jacobian(p)
    tau = float(p[-1])
    y, J = pm.jacobian(p[:pm.n_p])
    dy = np.gradient(y)
    return y - tau * dy, np.c_[J - tau * np.gradient(J, axis=0), -dy]


def _stage_problem(pm: PatternModel, rows: NDArray[np.intp], sw: NDArray[np.float64], target: NDArray[np.float64],
                   fit_timing: bool = False) -> tuple[Callable[[NDArray[np.float64]], NDArray[np.float64]],
                                                      Callable[[NDArray[np.float64]], NDArray[np.float64]]]:
    """Weighted residual and Jacobian on ``rows``, the pattern re-read at every evaluation."""

    def fun(p: NDArray[np.float64]) -> NDArray[np.float64]:
        pm.update_pattern(p[:pm.n_p])
        if fit_timing:
            y = pm.simulate(p[:pm.n_p])
            return sw * ((y - float(p[-1]) * np.gradient(y))[rows] - target)
        return sw * (pm.simulate(p, rows) - target)

    def jac(p: NDArray[np.float64]) -> NDArray[np.float64]:
        pm.update_pattern(p[:pm.n_p])
        if fit_timing:
            return sw[:, None] * _shifted(pm, p, True)[1][rows]
        return sw[:, None] * pm.jacobian(p, rows)[1]

    return fun, jac


def _value_jacobian(pm: PatternModel, th: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``k_i, W_i, alpha_i, C`` at ``th`` and their derivatives in ``th`` (central differences)."""

    def values(p: NDArray[np.float64]) -> NDArray[np.float64]:
        k, W, C = pm._physical(p)
        W = np.asarray(W, float)
        return np.r_[np.asarray(k, float), W, W / W.sum(), float(C)]

    base = values(th)
    G = np.zeros((len(base), len(th)))
    for j in range(len(th)):
        h = 1e-6
        e = np.zeros(len(th))
        e[j] = h
        G[:, j] = (values(th + e) - values(th - e)) / (2 * h)
    return base, G


def _propagated(G: NDArray[np.float64], cov: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
    """The covariance ``G cov G^T`` of the refined values ``k_i, W_i, alpha_i, C`` by the delta
    method (``G``: :func:`_value_jacobian`), or None without ``cov``."""
    with np.errstate(over="ignore", invalid="ignore"):  # a parameter the data leave free: inf, not a warning
        return None if cov is None else G @ cov @ G.T


def _estimates_from(n: int, base: NDArray[np.float64], V: NDArray[np.float64] | None, fit_C: bool, C_at_bound: bool
                    ) -> tuple[tuple[ParameterEstimate, ...], tuple[tuple[float, ...], ...] | None]:
    """``k_i, W_i, alpha_i, C`` with standard errors by the delta method, and the correlation matrix
    of those with one (in their order), from their values ``base`` and covariance ``V``."""
    var = None if V is None else np.diag(V)
    specs = {s.name: s for s in GMS_PARAMETERS}
    names = value_names(n)
    out = []
    for i, name in enumerate(names):
        spec = specs[name.split("_")[0] if name != "C" else "C"]
        note = ""
        stderr = None if var is None or not (0 <= var[i] < math.inf) else float(math.sqrt(var[i]))
        if name == "C" and not fit_C:
            stderr, note = None, "fixed: not identifiable from these data (the fit does not change with it)"
        elif name == "C" and C_at_bound:
            stderr, note = None, "at its bound"
        elif stderr is not None and stderr <= HELD_TOLERANCE * abs(float(base[i])):
            # No variance at all: a value the fit's constraints hold (one element's weight is 1;
            # its W is sum W = F_s), not one known exactly.
            stderr, note = None, _held_note(name, n)
        if var is None and not note:
            note = "covariance not available"
        elif stderr is None and not note:
            note = "not determined by these data (no finite standard error)"
        out.append(ParameterEstimate(name, float(base[i]), stderr, spec.unit, spec.description,
                                     fixed=(name == "C" and not fit_C) or note.startswith(HELD), note=note))
    keep = [i for i, row in enumerate(out) if row.stderr is not None and row.stderr > 0]
    corr = None
    if V is not None and keep:
        sub = V[np.ix_(keep, keep)]
        scale = np.sqrt(np.diag(sub))
        with np.errstate(over="ignore", invalid="ignore"):
            corr = tuple(tuple(round(float(v), 6) for v in row)
                         for row in np.clip(np.nan_to_num(sub / np.outer(scale, scale)), -1, 1))
    return tuple(out), corr


#: A refined value whose standard error is below this fraction of it has none: it is held.
HELD_TOLERANCE = 1e-12
#: How the note of a held value begins (:func:`with_static_uncertainty` widens such a row).
HELD = "held: "


def _held_note(name: str, n: int) -> str:
    """The note of a refined value the constraints hold (no variance of its own).

    Examples
    --------
    >>> _held_note("alpha_1", 1)
    'held: the weight of the only element is 1'
    """
    if name.startswith("alpha") and n == 1:
        return f"{HELD}the weight of the only element is 1"
    if name.startswith("W") and n == 1:
        return (f"{HELD}sum W = F_s of the static map, which the fit holds (taken as exact: no static covariance "
                "given)")
    return f"{HELD}the fit's constraints fix it (sum W = F_s of the static map, taken as exact)"


def value_names(n: int) -> list[str]:
    """Names of the refined values in their order: ``k_1..k_n, W_1..W_n, alpha_1..alpha_n, C``."""
    return [f"k_{i + 1}" for i in range(n)] + [f"W_{i + 1}" for i in range(n)] + \
        [f"alpha_{i + 1}" for i in range(n)] + ["C"]
