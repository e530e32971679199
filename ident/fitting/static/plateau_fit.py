"""The plateau route: a static friction map fitted to constant-velocity plateaus.

The plateaus of a record (:func:`~ident.fitting.plateaus.find_plateaus`) give points
``(v_j, F_j)`` with standard errors; ``F_j = F_ss(v_j) [+ offset]`` is fitted by bounded,
weighted nonlinear least squares. The weights are the effective variances
``sigma_F^2 + (dF_ss/dv sigma_v)^2`` (errors in both coordinates).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ident.errors import FitError, InputError
from ident.fitting.plateaus import Plateau, plateau_arrays
from ident.fitting.results import FitSummary, ModelComparison, information_criteria
from ident.fitting.static.identifiability import (
    MIN_STRIBECK_PLATEAUS,
    flag_and_estimate,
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
from ident.fitting.static.solve import solve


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
    narrow = speed_span_warning(asymmetric, plateau_arrays(plateaus)["velocity"], "plateaus")
    best = _fit_plateaus(plateaus, "coulomb" if narrow else model, asymmetric, offset, source, narrow)
    rows = [best[1]]
    if compare and not narrow:
        other = "coulomb-viscous" if model == "stribeck" else "stribeck"
        try:
            rows.append(_fit_plateaus(plateaus, other, asymmetric, offset, source)[1])
        except (InputError, FitError):
            pass
    result = best[0]
    return replace(result, comparison=tuple(sorted(rows, key=lambda r: MODELS.index(r.model))),
                   curves=map_curves(result))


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
                             f"needs at least {need + 1}; record more speeds or use the coulomb-viscous model")
    if offset and not (np.any(v > 0) and np.any(v < 0)):
        raise InputError(f"{source or 'record'}: the 'offset' parameter needs plateaus in both directions")

    starts = _grid_starts(layout, v, F, 1.0 / sF, None, None)
    sigma = sF.copy()

    def residual_fn(p: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        f, J, _ = _friction(layout, p, v)
        pred = f + (p[-1] if offset else 0.0)
        r = F - pred
        assert J is not None
        dpred = np.column_stack([J, np.ones_like(v)]) if offset else J
        return r / sigma, -dpred / sigma[:, None]

    for _ in range(3):  # effective variance: errors in velocity through the local slope
        sol = solve(layout, residual_fn, starts)
        _, _, dfdv = _friction(layout, sol.values, v, jac=False)
        sigma = np.sqrt(sF**2 + (dfdv * sv) ** 2)
        starts = [sol.values]
    sol = solve(layout, residual_fn, starts)
    values = dict(zip(layout.names, sol.values))
    sol, params, names, corr, warnings = flag_and_estimate(layout, sol, values, v, MIN_STRIBECK_PLATEAUS, "plateaus",
                                                           None, level_only)
    if level_only:
        model = "coulomb-viscous"
    rss_w = sol.rss
    rmse = float(np.sqrt(np.mean((sol.residual * sigma) ** 2)))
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


