"""One bounded least-squares helper with the bookkeeping every fit needs.

:func:`fit_least_squares` minimises ``sum r(x)^2`` over bounded parameters ``x`` with
:func:`scipy.optimize.least_squares` (trust-region reflective), from one or several
starting points, and returns a :class:`LeastSquaresResult`: the values, the covariance
``s^2 (J^T J)^-1`` from the Jacobian at the solution (``s^2 = rss / (n - k)``, the
residual variance, unless the residuals are already exact inverse-sigma weighted and
``scale_covariance=False``), standard errors, the parameters that ended at a bound (they
get no standard error), and the condition number of the column-scaled Jacobian.

Parameters listed in ``log_scale`` are solved for as ``ln x`` (positive, spanning decades);
the others as ``x / scale``. The residual function always receives and the result always
reports the parameters themselves; the covariance is carried to them by the chain rule,
``cov_x = D cov_z D`` with ``D = diag(dx/dz)`` (``x`` for a log-scale parameter, ``scale``
otherwise).

:func:`covariance_from_jacobian` and :func:`linear_least_squares` are the two building
blocks (also used on their own for linear problems).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import FitError, InputError

#: A column-scaled Jacobian with a condition number above this gives no covariance.
MAX_CONDITION = 1e7


def linear_least_squares(A: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Least-squares solution of ``A x = b`` for a tall, well-conditioned ``A``.

    Solved through the column-scaled normal equations (fast for the few columns of an
    observation matrix); falls back to :func:`numpy.linalg.lstsq` when the scaled
    Gram matrix is ill-conditioned.

    Examples
    --------
    >>> A = np.c_[np.ones(5), np.arange(5.0)]
    >>> linear_least_squares(A, 1.0 + 2.0 * np.arange(5.0)).round(6)
    array([1., 2.])
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    norms = np.sqrt(np.einsum("ij,ij->j", A, A))
    norms = np.where(norms > 0, norms, 1.0)
    As = A / norms
    G = As.T @ As
    lam = np.linalg.eigvalsh(G)
    if lam[0] > 1e-10 * lam[-1]:
        return np.asarray(np.linalg.solve(G, As.T @ b) / norms, dtype=float)
    return np.asarray(np.linalg.lstsq(A, b, rcond=None)[0], dtype=float)


def covariance_from_jacobian(
    jac: NDArray[np.float64], residuals: NDArray[np.float64], scale: bool = True
) -> tuple[NDArray[np.float64] | None, float]:
    """Parameter covariance ``s^2 (J^T J)^-1`` of a least-squares fit.

    Parameters
    ----------
    jac : ndarray, shape (n, k)
        Jacobian of the (weighted) residuals with respect to the parameters.
    residuals : ndarray, shape (n,)
        (Weighted) residuals at the solution.
    scale : bool
        Multiply by the reduced chi-square ``s^2 = rss / (n - k)`` (lmfit's
        ``scale_covar``); False when the weights are exact inverse standard deviations.

    Returns
    -------
    covariance : ndarray or None
        ``(k, k)`` covariance, None when ``J^T J`` is singular, ``n <= k`` or the
        condition number exceeds :data:`MAX_CONDITION`.
    condition : float
        Condition number of the column-scaled Jacobian (inf when singular).

    Examples
    --------
    >>> J = np.c_[np.ones(4), np.arange(4.0)]
    >>> cov, cond = covariance_from_jacobian(J, np.array([0.1, -0.1, 0.1, -0.1]))
    >>> cov.shape, bool(cond < 10)
    ((2, 2), True)
    """
    jac = np.asarray(jac, dtype=float)
    n, k = jac.shape
    if n <= k or k == 0:
        return None, math.inf
    norms = np.sqrt(np.einsum("ij,ij->j", jac, jac))
    if np.any(norms == 0) or not np.all(np.isfinite(jac)):
        return None, math.inf
    js = jac / norms
    # eigen-decomposition of the small Gram matrix instead of an SVD of the tall Jacobian
    # (same result; LAPACK on tall matrices is slow with oversubscribed BLAS threads)
    lam, vec = np.linalg.eigh(js.T @ js)
    if lam[0] <= 0 or lam[-1] <= 0:
        return None, math.inf
    cond = float(math.sqrt(lam[-1] / lam[0]))
    if not math.isfinite(cond) or cond > MAX_CONDITION:
        return None, cond
    inv_scaled = (vec / lam) @ vec.T
    cov = inv_scaled / np.outer(norms, norms)
    if scale:
        rss = float(np.sum(np.asarray(residuals, dtype=float) ** 2))
        cov = cov * rss / (n - k)
    return cov, cond


@dataclass(frozen=True, eq=False)
class LeastSquaresResult:
    """Solution of :func:`fit_least_squares`.

    Attributes
    ----------
    names : tuple of str
        Parameter names, in the order of every vector and matrix below.
    values : ndarray
        Parameter values at the solution (in the parameters' own units).
    covariance : ndarray or None
        ``(k, k)`` covariance of ``values``; rows and columns of the parameters at a
        bound or held fixed are NaN. None when the Jacobian of the free parameters is
        singular or too ill-conditioned.
    condition : float
        Condition number of the column-scaled Jacobian of the free parameters.
    at_bound : tuple of str
        Parameters that ended at (within ``bound_tolerance`` of) a bound.
    held : tuple of str
        Parameters held fixed for the covariance (see :meth:`hold`).
    residual : ndarray
        Residuals at the solution, as the residual function returns them.
    jacobian : ndarray
        ``(n, k)`` Jacobian of the residuals with respect to the solver's coordinates
        (``ln x`` or ``x / scale``) at the solution.
    derivative : ndarray
        ``dx/dz`` of each parameter at the solution (the chain-rule factors).
    scaled : bool
        Whether the covariance is scaled by the residual variance ``rss / (n - k)``.
    cost : float
        ``0.5 sum residual^2``.
    n_evaluations : int
        Residual evaluations of the solver, over all starts.
    message : str
        The solver's message for the best start.
    status : int
        The solver's status for the best start (``> 0``: converged; see
        :func:`scipy.optimize.least_squares`).
    inflation : float
        Factor the covariance carries on top of ``s^2 (J^T J)^-1`` (see :meth:`inflate`).

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 50)
    >>> y = 3.0 * np.exp(-t / 0.2) + 0.5
    >>> res = fit_least_squares(lambda x: x[0] * np.exp(-t / x[1]) + x[2] - y, [1.0, 1.0, 0.0],
    ...                         lower=[0, 1e-3, -10], upper=[10, 10, 10], log_scale=("tau",),
    ...                         names=("a", "tau", "c"))
    >>> {k: round(v, 6) for k, v in res.as_dict().items()}
    {'a': 3.0, 'tau': 0.2, 'c': 0.5}
    >>> res.at_bound, res.n_residuals, res.dof
    ((), 50, 47)
    """

    names: tuple[str, ...]
    values: NDArray[np.float64]
    covariance: NDArray[np.float64] | None
    condition: float
    at_bound: tuple[str, ...]
    held: tuple[str, ...]
    residual: NDArray[np.float64]
    jacobian: NDArray[np.float64]
    derivative: NDArray[np.float64]
    scaled: bool
    cost: float
    n_evaluations: int
    message: str = ""
    status: int = 1
    inflation: float = 1.0

    @property
    def n_residuals(self) -> int:
        """Number of residuals ``n``."""
        return len(self.residual)

    @property
    def n_free(self) -> int:
        """Number of parameters neither at a bound nor held."""
        return len(self.names) - len(set(self.at_bound) | set(self.held))

    @property
    def dof(self) -> int:
        """Degrees of freedom ``n - k`` (``k``: parameters not at a bound)."""
        return self.n_residuals - (len(self.names) - len(self.at_bound))

    @property
    def rss(self) -> float:
        """Residual sum of squares."""
        return float(np.sum(self.residual**2))

    @property
    def stderr(self) -> NDArray[np.float64]:
        """Standard errors of ``values`` (NaN where there is none)."""
        if self.covariance is None:
            return np.full(len(self.names), np.nan)
        d = np.diag(self.covariance)
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(d) & (d >= 0), np.sqrt(np.abs(d)), np.nan)

    def as_dict(self) -> dict[str, float]:
        """Values by name."""
        return {n: float(v) for n, v in zip(self.names, self.values)}

    def stderr_of(self, name: str) -> float | None:
        """Standard error of one parameter, None where there is none."""
        value = float(self.stderr[self.names.index(name)])
        return value if math.isfinite(value) else None

    def free(self) -> tuple[str, ...]:
        """Names of the parameters that have a covariance (not at a bound, not held)."""
        out = set(self.at_bound) | set(self.held)
        return tuple(n for n in self.names if n not in out)

    def correlation(self) -> NDArray[np.float64] | None:
        """Correlation matrix of the :meth:`free` parameters (None without covariance)."""
        if self.covariance is None:
            return None
        idx = [self.names.index(n) for n in self.free()]
        sub = self.covariance[np.ix_(idx, idx)]
        if not (np.all(np.isfinite(sub)) and np.all(np.diag(sub) > 0)):
            return None
        sd = np.sqrt(np.diag(sub))
        return sub / np.outer(sd, sd)

    def hold(self, names: Iterable[str]) -> LeastSquaresResult:
        """The same solution with the covariance of the other parameters, ``names`` held fixed.

        Used when the data cannot determine some parameters: the others' standard
        errors are then those with these held at their values.
        """
        held = tuple(n for n in self.names if n in set(names) | set(self.held))
        keep = np.array([n not in set(held) | set(self.at_bound) for n in self.names])
        out = _covariance(self.jacobian, self.residual, keep, self.derivative, self.scaled)
        if out["covariance"] is not None:
            out["covariance"] = out["covariance"] * self.inflation
        return replace(self, held=held, **out)

    def inflate(self, factor: float) -> LeastSquaresResult:
        """The same solution with the covariance multiplied by ``factor`` (>= 1).

        For residuals that are not independent (correlated in time, say), whose
        ``s^2 (J^T J)^-1`` understates the uncertainty; :meth:`hold` keeps the factor.
        """
        cov = None if self.covariance is None else self.covariance * factor
        return replace(self, covariance=cov, inflation=self.inflation * factor)


def _covariance(
    jac: NDArray[np.float64], residual: NDArray[np.float64], keep: NDArray[np.bool_],
    derivative: NDArray[np.float64], scaled: bool,
) -> dict[str, Any]:
    """Covariance (parameter coordinates) and condition of the ``keep`` columns."""
    k = len(keep)
    if not keep.any():
        return {"covariance": None, "condition": math.inf}
    cov_z, cond = covariance_from_jacobian(jac[:, keep], residual, scale=scaled)
    if cov_z is None:
        return {"covariance": None, "condition": cond}
    d = derivative[keep]
    cov = np.full((k, k), np.nan)
    cov[np.ix_(keep, keep)] = cov_z * np.outer(d, d)
    return {"covariance": cov, "condition": cond}


def fit_least_squares(
    residual: Callable[[NDArray[np.float64]], Any],
    x0: ArrayLike,
    *,
    lower: ArrayLike,
    upper: ArrayLike,
    names: Sequence[str],
    log_scale: Iterable[str] = (),
    scale: ArrayLike | None = None,
    jac: Callable[[NDArray[np.float64]], NDArray[np.float64]] | bool | None = None,
    scale_covariance: bool = True,
    bound_tolerance: float = 1e-6,
    x_scale: Any = "jac",
    tr_solver: str | None = "lsmr",
    xtol: float = 1e-10,
    ftol: float = 1e-12,
    gtol: float = 1e-10,
    max_nfev: int | None = 400,
    diff_step: float | None = None,
) -> LeastSquaresResult:
    """Bounded nonlinear least squares from one or several starts, with covariance.

    Parameters
    ----------
    residual : callable
        ``residual(x) -> r`` (shape ``(n,)``), ``x`` the parameter values; with
        ``jac=True`` it returns ``(r, J)``, ``J = dr/dx`` of shape ``(n, k)``.
    x0 : array_like, shape (k,) or (m, k)
        Starting point, or ``m`` starting points (the lowest cost wins). A start
        outside the bounds is clipped into them (a margin of ``1e-9`` of the span in the
        solver's coordinates); one on a bound is moved inside by the solver.
    lower, upper : array_like, shape (k,)
        Bounds of the parameters (``-inf``/``inf`` for none; ``lower > 0`` for a
        log-scale parameter, or 0 for none).
    names : sequence of str
        Parameter names (length ``k``).
    log_scale : iterable of str
        Parameters solved for as ``ln x``.
    scale : array_like, optional
        Typical magnitude of each parameter: the others are solved for as ``x / scale``
        (default 1).
    jac : callable or bool, optional
        ``jac(x) -> dr/dx``; True when ``residual`` returns ``(r, J)``; None for
        2-point finite differences in the solver's coordinates.
    scale_covariance : bool
        Scale the covariance by the residual variance ``rss / (n - k)`` (False when the
        residuals are weighted by exact inverse standard deviations).
    bound_tolerance : float
        A parameter within this fraction of its bound span (``|z| + 1`` for a one-sided
        bound) of a bound is reported as at the bound and gets no standard error.
    x_scale, tr_solver, xtol, ftol, gtol, max_nfev, diff_step
        Passed to :func:`scipy.optimize.least_squares` (method ``trf``).

    Returns
    -------
    LeastSquaresResult

    Raises
    ------
    InputError
        Inconsistent lengths, or a bound of a log-scale parameter below 0.
    FitError
        No start gives finite residuals.

    Examples
    --------
    A line through four points; the standard errors are the textbook ones,
    ``s sqrt(1/n + mean(x)^2 / Sxx)`` and ``s / sqrt(Sxx)`` with ``s^2 = rss / (n - 2)``:

    >>> x = np.arange(4.0); y = np.array([1.1, 2.9, 5.1, 6.9])
    >>> res = fit_least_squares(lambda p: p[0] + p[1] * x - y, [0.0, 0.0], lower=[-10, -10], upper=[10, 10],
    ...                         names=("a", "b"))
    >>> s = np.sqrt(res.rss / 2); Sxx = 5.0
    >>> res.values.round(3), bool(np.allclose(res.stderr, [s * np.sqrt(0.25 + 1.5**2 / Sxx), s / np.sqrt(Sxx)]))
    (array([1.06, 1.96]), True)
    """
    from scipy.optimize import least_squares

    names = tuple(names)
    k = len(names)
    starts = np.atleast_2d(np.asarray(x0, dtype=float))
    lo_x = np.broadcast_to(np.asarray(lower, dtype=float), (k,)).copy()
    hi_x = np.broadcast_to(np.asarray(upper, dtype=float), (k,)).copy()
    if starts.shape[1] != k:
        raise InputError(f"The 'x0' parameter must have {k} values per start (one per name). "
                         f"Got {starts.shape[1]} instead.")
    logs = set(log_scale)
    unknown = logs - set(names)
    if unknown:
        raise InputError(f"The 'log_scale' parameter must name parameters of {names}. Got {sorted(unknown)} instead.")
    is_log = np.array([n in logs for n in names], dtype=bool)
    if np.any(lo_x[is_log] < 0):
        raise InputError(f"A log-scale parameter must have a lower bound >= 0. Got {lo_x[is_log].tolist()} instead.")
    sc = np.ones(k) if scale is None else np.broadcast_to(np.asarray(scale, dtype=float), (k,)).copy()
    sc[is_log] = 1.0

    def to_x(z: NDArray[np.float64]) -> NDArray[np.float64]:
        # math.exp, not np.exp: the same last bit on every platform for the few parameters
        return np.array([math.exp(zi) if lg else zi * si for zi, lg, si in zip(z, is_log, sc)], dtype=float)

    def to_z(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([math.log(max(xi, 1e-300)) if lg else xi / si for xi, lg, si in zip(x, is_log, sc)],
                        dtype=float)

    with np.errstate(divide="ignore"):
        lo = np.where(is_log, np.log(np.where(is_log, lo_x, 1.0)), lo_x / sc)
        hi = np.where(is_log, np.log(np.where(is_log, np.maximum(hi_x, 1e-300), 1.0)), hi_x / sc)

    def chain(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.where(is_log, x, sc)

    cache: dict[bytes, tuple[NDArray[np.float64], NDArray[np.float64] | None]] = {}

    def evaluate(z: NDArray[np.float64], need_jac: bool) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        key = np.asarray(z, dtype=float).tobytes()
        hit = cache.get(key)
        if hit is not None and (hit[1] is not None or not need_jac):
            return hit
        x = to_x(np.asarray(z, dtype=float))
        if jac is True:
            r, J = residual(x)
        elif hit is not None:  # the residuals are known: only the Jacobian is wanted
            r, J = hit[0], jac(x) if callable(jac) else None
        else:
            r = residual(x)
            J = jac(x) if (callable(jac) and need_jac) else None
        r = np.asarray(r, dtype=float)
        Jz = None if J is None else np.asarray(J, dtype=float) * chain(x)
        cache.clear()
        cache[key] = (r, Jz)
        return r, Jz

    def fun(z: NDArray[np.float64]) -> NDArray[np.float64]:
        return evaluate(z, False)[0]

    def jac_z(z: NDArray[np.float64]) -> NDArray[np.float64]:
        J = evaluate(z, True)[1]
        assert J is not None
        return J

    span_fixed = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    options: dict[str, Any] = {"bounds": (lo, hi), "method": "trf", "x_scale": x_scale, "xtol": xtol, "ftol": ftol,
                               "gtol": gtol, "max_nfev": max_nfev}
    if tr_solver is not None:
        options["tr_solver"] = tr_solver
    if diff_step is not None:
        options["diff_step"] = diff_step
    best = None
    evaluations = 0
    failure = ""
    for start in starts:
        z0 = to_z(start)
        outside = ~((z0 >= lo) & (z0 <= hi))
        z0 = np.where(outside, np.clip(z0, lo + 1e-9 * span_fixed, hi - 1e-9 * span_fixed), z0)
        try:
            sol = least_squares(fun, z0, jac=jac_z if jac else "2-point", **options)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            failure = f": {exc}"
            continue
        evaluations += int(sol.nfev)
        if not np.all(np.isfinite(sol.fun)):
            continue
        if best is None or sol.cost < best.cost:
            best = sol
    if best is None:
        raise FitError(f"the least-squares fit produced no finite residuals from any starting point{failure}")
    z = np.asarray(best.x, dtype=float)
    x = to_x(z)
    if jac:
        r, J = evaluate(z, True)
        assert J is not None
    else:
        r = np.asarray(best.fun, dtype=float)
        J = best.jac.toarray() if hasattr(best.jac, "toarray") else np.asarray(best.jac, dtype=float)
    span = np.where(np.isfinite(hi - lo), hi - lo, np.abs(z) + 1.0)
    active = (np.abs(z - lo) < bound_tolerance * span) | (np.abs(hi - z) < bound_tolerance * span)
    d = chain(x)
    return LeastSquaresResult(
        names=names, values=x, at_bound=tuple(n for n, a in zip(names, active) if a), held=(), residual=r,
        jacobian=J, derivative=d, scaled=scale_covariance, cost=float(best.cost), n_evaluations=evaluations,
        message=str(best.message), status=int(best.status), **_covariance(J, r, ~active, d, scale_covariance))


def chi_square_isf(dof: float, alpha: float) -> float:
    """The chi-square value with ``dof`` degrees of freedom exceeded with probability ``alpha`` [-].

    ``2 Q^-1(dof / 2, alpha)`` with the regularised upper incomplete gamma function (what
    ``scipy.stats.chi2.isf`` gives, without that module's import time).

    Examples
    --------
    >>> round(chi_square_isf(1, 0.05), 4), round(chi_square_isf(10, 0.01), 3)
    (3.8415, 23.209)
    """
    from scipy.special import gammainccinv

    return 2.0 * float(gammainccinv(dof / 2.0, alpha))


def excess_scatter(residuals: ArrayLike, stderr: ArrayLike, dof: int) -> float:
    """Scatter ``tau`` the points show beyond their own standard errors (Paule-Mandel).

    The extra standard deviation, common to every point, for which the weighted residuals
    give a reduced chi-square of one: ``sum r_j^2 / (s_j^2 + tau^2) = dof``; 0 when the
    points scatter no more than their errors say. Weighting by ``1 / (s_j^2 + tau^2)``
    is the random-effects weighting of points that each carry an error of their own (a
    drift, a position-dependent force) on top of their noise.

    Parameters
    ----------
    residuals : array_like
        Unweighted residuals ``r_j`` of the points.
    stderr : array_like
        The points' own standard errors ``s_j``.
    dof : int
        Degrees of freedom, points minus fitted parameters (>= 1).

    Returns
    -------
    float
        ``tau``, in the unit of the residuals.

    Examples
    --------
    >>> r = np.array([1.0, -1.0, 1.0, -1.0])
    >>> round(excess_scatter(r, np.zeros(4), 4), 6), excess_scatter(r, np.full(4, 2.0), 4)
    (1.0, 0.0)
    """
    r2 = np.asarray(residuals, dtype=float) ** 2
    s2 = np.asarray(stderr, dtype=float) ** 2
    dof = max(int(dof), 1)
    if float(np.sum(r2 / np.maximum(s2, 1e-300))) <= dof:
        return 0.0
    lo, hi = 0.0, float(np.sum(r2)) / dof
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if float(np.sum(r2 / (s2 + mid))) > dof:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return math.sqrt(0.5 * (lo + hi))


def correlation_inflation(residuals: ArrayLike, min_points: int = 8) -> tuple[float, float]:
    """Variance inflation ``(1 + rho) / (1 - rho)`` of residuals with lag-one correlation ``rho``.

    Residuals in the order they were taken (time) that follow each other (a slow drift
    common to neighbouring points) carry less information than independent ones: the
    effective number of points is ``n (1 - rho) / (1 + rho)``. Only a correlation beyond
    chance counts, ``rho > 2 / sqrt(n)`` (about two standard errors of ``rho`` for
    independent residuals); otherwise, and for fewer than ``min_points``, the factor is 1.

    Returns
    -------
    factor, rho : float
        The variance factor (>= 1) and the lag-one autocorrelation.

    Examples
    --------
    >>> drift = np.sin(np.linspace(0, 3, 40))
    >>> factor, rho = correlation_inflation(drift - drift.mean())
    >>> bool(factor > 10), bool(rho > 0.8)
    (True, True)
    >>> correlation_inflation(np.random.default_rng(0).standard_normal(40))[0]
    1.0
    """
    r = np.asarray(residuals, dtype=float)
    n = len(r)
    if n < min_points:
        return 1.0, 0.0
    c = r - r.mean()
    denom = float(np.dot(c, c))
    if denom <= 0:
        return 1.0, 0.0
    rho = float(np.dot(c[1:], c[:-1]) / denom)
    if rho <= 2.0 / math.sqrt(n):
        return 1.0, rho
    rho = min(rho, 0.95)
    return (1.0 + rho) / (1.0 - rho), rho
