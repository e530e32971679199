"""The nonlinear step of every static fit and its parameter rows.

:func:`solve` runs :func:`~ident.fitting.lsq.fit_least_squares` on a layout (its bounds,
``v_s`` on a log scale, the residuals weighted or not) from several starts;
:func:`estimates` turns the solution into :class:`~ident.fitting.results.ParameterEstimate`
rows, with the reason where a standard error is missing, and the correlation matrix of
the parameters that have one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.fitting.lsq import LeastSquaresResult, fit_least_squares
from ident.fitting.results import ParameterEstimate, correlation_matrix
from ident.fitting.static.layout import MASS_SPEC, _Layout
from ident.units import LINEAR, UnitSystem


def solve(
    layout: _Layout,
    residual_fn: Callable[[NDArray[np.float64]], Any],
    starts: Sequence[NDArray[np.float64]],
    max_nfev: int = 400,
    jac: Callable[[NDArray[np.float64]], NDArray[np.float64]] | bool = True,
    dense: bool = False,
) -> LeastSquaresResult:
    """Bounded nonlinear least squares of a layout from several starts (the best wins).

    ``residual_fn(values) -> (r, dr/dvalues)`` (``jac=True``), or ``-> r`` with ``jac``
    the Jacobian's function; the covariance is scaled by the residual variance (lmfit's
    ``scale_covar``). ``dense``: few residuals (plateau means), for which the exact
    trust-region step (an SVD of the small Jacobian) costs less than the iterative lsmr
    one (about half the time of a plateau fit) and ends on the same solution.
    """
    lo, hi = layout.bounds()
    # The lsmr solver steps in a two-dimensional subspace, which scipy's bounded trust-region
    # step cannot take with one parameter (an IndexError): a one-parameter layout (the
    # friction level of a one-speed record) takes the exact solver.
    tr_solver = "lsmr" if len(layout.names) > 1 and not dense else "exact"
    return fit_least_squares(residual_fn, np.array(starts), lower=lo, upper=hi, names=layout.names,
                             log_scale=layout.log_scale, jac=jac, scale_covariance=True, x_scale="jac",
                             tr_solver=tr_solver, xtol=1e-10, ftol=1e-12, gtol=1e-10, max_nfev=max_nfev)


def add_data_covariance(sol: LeastSquaresResult, covariance: NDArray[np.float64]) -> LeastSquaresResult:
    """``sol`` with errors of the data it was fitted to, of covariance ``covariance``, propagated and added.

    ``covariance`` is that of the residuals as the residual function returns them
    (weighted, dimensionless), errors the residuals' own scatter does not show (shared by
    many points); the free parameters' covariance grows by ``A C A^T``,
    ``A = (J^T J)^-1 J^T`` (a change of the data moves the solution by ``-A`` times it).
    """
    if sol.covariance is None:
        return sol
    out = set(sol.held) | set(sol.at_bound)
    keep = np.array([n not in out for n in sol.names])
    if not keep.any():
        return sol
    jac = sol.jacobian[:, keep]
    a = np.linalg.pinv(jac.T @ jac) @ jac.T
    d = sol.derivative[keep]
    cov = sol.covariance.copy()
    cov[np.ix_(keep, keep)] += (a @ covariance @ a.T) * np.outer(d, d)
    return replace(sol, covariance=cov)


def block_jackknife(sol: LeastSquaresResult, blocks: int) -> NDArray[np.float64] | None:
    """The delete-one-block jackknife covariance of a least-squares solution, linearised.

    The residuals, in the order they were taken, are cut into ``blocks`` runs of neighbours;
    leaving run ``b`` out moves the free parameters by one Gauss-Newton step,
    ``(J_-b^T J_-b)^-1 J_b^T r_b`` (exact for a model linear in them), and the spread of those
    moves is the jackknife's covariance, ``(B - 1) / B sum (d_b - mean)(d_b - mean)^T``. Residuals
    correlated over a run (a filtered record, a model error that lasts) spread them more than the
    residual variance says. Returned in the parameters' own units, the held and bounded ones 0;
    None without a covariance or with too few residuals a block.

    Examples
    --------
    >>> from ident.fitting.lsq import fit_least_squares
    >>> t = np.linspace(0.0, 1.0, 400)
    >>> y = 2.0 + 3.0 * t + 0.2 * np.sin(40.0 * t)  # a slow error: correlated residuals
    >>> sol = fit_least_squares(lambda p: y - p[0] - p[1] * t, [[0.0, 0.0]], lower=[-9.0, -9.0], upper=[9.0, 9.0],
    ...                         names=("a", "b"))
    >>> jack = block_jackknife(sol, 20)
    >>> bool(jack[1, 1] > 3.0 * sol.covariance[1, 1])
    True
    """
    if sol.covariance is None:
        return None
    out = set(sol.held) | set(sol.at_bound)
    keep = np.array([n not in out for n in sol.names])
    n = len(sol.residual)
    if not keep.any() or n < 4 * blocks:
        return None
    jac, r = sol.jacobian[:, keep], sol.residual
    normal = jac.T @ jac
    moves = []
    for rows in np.array_split(np.arange(n), blocks):
        part = jac[rows]
        moves.append(np.linalg.lstsq(normal - part.T @ part, part.T @ r[rows], rcond=None)[0])
    d = np.array(moves) - np.mean(moves, axis=0)
    scale = sol.derivative[keep]
    jack = np.zeros_like(sol.covariance)
    jack[np.ix_(keep, keep)] = (blocks - 1) / blocks * (d.T @ d) * np.outer(scale, scale)
    return jack


def estimates(
    layout: _Layout, sol: LeastSquaresResult, unidentifiable: set[str], notes: dict[str, str],
    fixed_mass: float | None, units: UnitSystem = LINEAR,
) -> tuple[tuple[ParameterEstimate, ...], tuple[str, ...], NDArray[np.float64] | None]:
    """Parameter rows, the names with a covariance, and their correlation matrix.

    The rows carry their table's (linear SI) units; their notes name ``units`` (the axis kind's).
    """
    rows = []
    cov = sol.covariance
    for i, name in enumerate(layout.names):
        spec = layout.spec(name)
        stderr = None
        note = notes.get(name, "")
        if name in sol.at_bound:
            bound = spec.lower if abs(sol.values[i] - spec.lower) <= abs(sol.values[i] - spec.upper) else spec.upper
            note = note or f"at the bound {bound:g} {units.render(spec.unit)}: no standard error"
        elif cov is not None and math.isfinite(cov[i, i]) and name not in unidentifiable:
            stderr = math.sqrt(max(cov[i, i], 0.0))
        elif not note:
            note = "covariance not available (singular Jacobian)"
        rows.append(ParameterEstimate(name, float(sol.values[i]), stderr, spec.unit, spec.description,
                                      identifiable=name not in unidentifiable, note=note))
    if fixed_mass is not None:
        rows.append(ParameterEstimate("mass", float(fixed_mass), None, MASS_SPEC.unit, MASS_SPEC.description,
                                      fixed=True, note="given (parameter 'mass')"))
    names = tuple(n for n in layout.names if n not in sol.at_bound and n not in unidentifiable)
    corr = None
    if cov is not None:
        idx = [layout.names.index(n) for n in names]
        sub = cov[np.ix_(idx, idx)]
        if np.all(np.isfinite(sub)) and np.all(np.diag(sub) > 0):
            corr = correlation_matrix(sub)
    return tuple(rows), names, corr


__all__ = ["add_data_covariance", "block_jackknife", "estimates", "solve"]
