"""The virgin curve of pre-sliding friction: Masing estimates, pooling, knots-and-slopes fit.

Every branch of a record gives an estimate of the virgin curve ``F_vc`` (the Masing rule):
the loading from rest directly, ``F_vc(u) = s (F - F_0)`` at ``u = s (x - x_0)``, and
each branch after a reversal at ``(x_r, F_r)`` by the Masing rule,
``F_vc(u) = s (F - F_r) / 2`` at ``u = s (x - x_r) / 2`` (``s`` the branch direction),
inside the extent where the rule holds (:class:`~ident.fitting.reversals.Branch`).

Stribeck correction. A branch that runs into gross sliding is pulled down by the drop of
``s(v)`` along it (slipping elements sit at ``alpha_i s(v)``, not ``alpha_i F_s``), and
the viscous term adds ``sigma_2 v``. With the static model known, each friction sample
is mapped back to zero speed before the Masing rule:
``F' = (F - sigma_2 v) F_s / |s(v)|``. This is exact for slipping elements in steady
sliding and changes nothing in pre-sliding (``v -> 0``); only the lag of the attraction
``C`` is left, which the time-domain refinement (:mod:`ident.fitting.gms`) takes up.

The pooled curve is the median of the branch estimates on a common grid of ``u`` (dense
near zero, where the stiff elements break) with their spread (standard deviation across
branches) and the number of branches at each point. Its plateau (``top``) and the end of
the pre-sliding range (``u_saturation``) are read only where several branches cover the
grid (:func:`covered_extent`): beyond the Masing branches' reach the median would be one
branch's tail (the loading from rest runs twice as far in ``u``). A curve already at half
its plateau at the first grid point resolves no pre-sliding
(:attr:`PooledVirginCurve.presliding_resolved`: a record of gross-sliding strokes only).

The knots-and-slopes fit (:func:`fit_knots`) is a bounded NLP solved by ipopt through
casadi: knots ``Delta_1 < ... < Delta_N`` and element stiffnesses ``k_j >= 0`` (slopes
``S_j = sum_{i >= j} k_i``, decreasing by construction) of
``F_vc(u) = sum_j k_j min(u, Delta_j)``, with ``sum_j k_j Delta_j = sum W`` fixed to the
static model's ``F_s`` when given. ``min`` is smoothed,
``min(a, b) ~ (a + b - sqrt((a - b)^2 + eps^2)) / 2``, with ``eps`` reduced in three
solves (continuation). Knots are scaled by ``u_unit`` (a tenth of the saturation
displacement) and stiffnesses by ``F_top / u_unit``, so every decision variable is of
order one. The fit is started from three deterministic guesses (knots at the quantiles
of the measured slope drop, log-spaced, linearly spaced; slopes by non-negative least
squares for those knots) and the best solution is kept, so it does not hang on a lucky
start. :func:`select_elements` picks ``N`` at the knee of the residual curve.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from types import FrameType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import FitError, InputError
from ident.fitting.reversals import Branch, Reversals
from ident.models.static import side_parameters
from ident.units import UnitSystem, unit_system

if TYPE_CHECKING:
    from casadi import MX

#: Largest number of elements a fit accepts.
MAX_ELEMENTS = 20
#: Elements tried by ``select_elements`` by default (1..this).
AUTO_MAX_ELEMENTS = 16
#: Knee rule: the smallest N whose RMS residual is within this factor of the best one...
KNEE_FACTOR = 1.15
#: ... or within this fraction of the curve's top level.
KNEE_FLOOR = 2e-4
#: ``auto`` stops adding elements after this many in a row that each lower the best RMS by
#: less than ``AUTO_MIN_GAIN`` (relative): the curve is resolved, more knots only sit on it.
AUTO_PATIENCE = 2
AUTO_MIN_GAIN = 0.01
#: Pooled grid points per element needed in the pre-sliding range.
POINTS_PER_ELEMENT = 4
#: The pre-sliding range ends where the pooled curve reaches this fraction of its top.
SATURATION_LEVEL = 0.995
#: The plateau and the saturation are read where at least this many branches cover the grid...
MIN_BRANCHES = 2
#: ... and at least this fraction of them (:func:`covered_extent`).
MIN_BRANCH_FRACTION = 0.1
#: A pooled curve already at this fraction of its top at its first grid point resolves no
#: pre-sliding (:attr:`PooledVirginCurve.presliding_resolved`).
UNRESOLVED_RISE = 0.5
#: ipopt settings of the knots fit (scaled problem: curve and knots of order one).
#: Largest relative miss of ``sum W = F_s`` by the knots fit's solver that is scaled away.
SUM_W_RESIDUAL = 1e-3
IPOPT_OPTIONS = {"print_level": 0, "max_iter": 500, "tol": 1e-12, "acceptable_tol": 1e-9}


def _static_levels(static: Any) -> NDArray[np.float64]:
    """The 10-value static block (F_c, F_s, v_s, delta, sigma_2 of each side)."""
    return np.asarray(static.kernel_params(), dtype=float)


def stribeck_correction(static: Any, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Factor ``F_s / |s(v)|`` and viscous force ``sigma_2 v`` of a static model.

    ``F_s`` is the positive side's static level (the reference of ``W_i``).

    Parameters
    ----------
    static : static map
        :class:`~ident.models.static.Stribeck` (or asymmetric, or Coulomb-viscous).
    v : array_like
        Velocity [m/s].

    Returns
    -------
    factor : ndarray
        ``F_s / |s(v)|`` [-] (1 at zero speed).
    viscous : ndarray
        ``sigma_2 v`` [N].

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> f, visc = stribeck_correction(Stribeck(), [0.0, 2e-3, 1.0])
    >>> f.round(4).tolist(), visc.tolist()
    ([1.0, 1.1447, 1.25], [0.0, 0.1, 50.0])
    """
    v = np.asarray(v, dtype=float)
    F_c, F_s, v_s, delta, sigma_2 = side_parameters(static, v)
    level = F_c + (F_s - F_c) * np.exp(-np.abs(v / v_s) ** delta)
    return _static_levels(static)[1] / level, sigma_2 * v


def direction_ratio(static: Any, direction: float) -> float:
    """``F_s / F_s,d``: the reference static level over the level of direction ``d`` [-].

    1 for a symmetric map. A GMS element breaks at ``alpha_i F_s,d / k_i`` in direction
    ``d``, so a branch of that direction is the reference virgin curve scaled by this
    ratio in force and in displacement.

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> from ident.models.static import AsymmetricStribeck
    >>> direction_ratio(Stribeck(), -1.0)
    1.0
    >>> m = AsymmetricStribeck(Stribeck(F_s=30.0), Stribeck(F_s=25.0))
    >>> direction_ratio(m, 1.0), direction_ratio(m, -1.0)
    (1.0, 1.2)
    """
    F_s_d = float(side_parameters(static, np.array([1.0 if direction > 0 else -1.0]))[1][0])
    return float(_static_levels(static)[1]) / F_s_d if F_s_d > 0 else 1.0


@dataclass(frozen=True)
class VirginEstimate:
    """The virgin-curve estimate of one branch.

    Attributes
    ----------
    branch : Branch
        The branch it comes from.
    u : ndarray
        Displacement of the virgin curve [m] (increasing, unique).
    force : ndarray
        ``F_vc(u)`` [N].
    """

    branch: Branch
    u: NDArray[np.float64]
    force: NDArray[np.float64]

    @property
    def label(self) -> str:
        """``rest`` or ``reversal at t = ...``."""
        return "from rest" if self.branch.from_rest else f"reversal {self.branch.start}"


def _unique_mean(u: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    order = np.argsort(u, kind="stable")
    u, y = u[order], y[order]
    uu, inverse, counts = np.unique(u, return_inverse=True, return_counts=True)
    sums = np.bincount(inverse, weights=y)
    return uu, sums / counts


def virgin_curve_estimates(
    x: ArrayLike,
    friction: ArrayLike,
    reversals: Reversals,
    static: Any = None,
    velocity: ArrayLike | None = None,
) -> tuple[VirginEstimate, ...]:
    """Virgin-curve estimates of every usable branch (Masing rule; loading from rest directly).

    Parameters
    ----------
    x : array_like
        Position [m], the one the reversals were found on.
    friction : array_like
        Measured friction [N], same length.
    reversals : Reversals
        From :func:`~ident.fitting.reversals.find_reversals`.
    static : static map, optional
        With ``velocity``: apply the Stribeck correction (module docstring).
    velocity : array_like, optional
        Velocity [m/s] for the correction.

    Returns
    -------
    tuple of VirginEstimate
        One per usable branch, in time order.

    Examples
    --------
    >>> from ident.fitting.reversals import find_reversals
    >>> from ident.models import MaxwellSlip
    >>> t = np.linspace(0.0, 3.0, 3001)
    >>> x = 2e-5 * np.sin(np.pi * np.clip(t - 0.5, 0, None))
    >>> m = MaxwellSlip(k=(1e7, 1e6), W=(5.0, 5.0))
    >>> F = m.simulate_displacement(t, x).force
    >>> est = virgin_curve_estimates(x, F, find_reversals(t, x))
    >>> [e.label for e in est]
    ['from rest', 'reversal 1000', 'reversal 2000']
    >>> u = np.array([1e-7, 2e-6, 1e-5])  # min(k_i u, W_i) summed: 1.1, 5 + 2, 5 + 5
    >>> [np.interp(u, e.u, e.force).round(2).tolist() for e in est[:2]]
    [[1.1, 7.0, 10.0], [1.1, 7.0, 10.0]]
    """
    x = np.asarray(x, dtype=float)
    F = np.asarray(friction, dtype=float)
    corrected = static is not None and velocity is not None
    if static is not None and velocity is not None:
        vel = np.asarray(velocity, dtype=float)
        factor, visc = stribeck_correction(static, vel)
        # Each sample to its own direction's zero-speed level; the branch's ratio below takes
        # it to the reference level (the same as factor for a symmetric map).
        own = side_parameters(static, vel)[1] / _static_levels(static)[1]
        F = (F - visc) * factor * own
    out = []
    for b in reversals.usable_branches:
        stop = b.valid_stop(x)
        if stop <= b.start + 1:
            continue
        seg = slice(b.start, stop + 1)
        # Direction-dependent levels: an element (k_i shared) breaks at alpha_i F_s,d / k_i, so a
        # branch is the reference virgin curve scaled in force and displacement alike,
        # F_vc,ref(u) = r F_branch(u / r): r = F_s / F_s,d from rest, and F_s over the mean of the
        # two directions' levels after a reversal (each element swings from one level to the other).
        ratio = 1.0
        if corrected:
            ratio = direction_ratio(static, b.direction)
            if not b.from_rest:
                ratio = 2.0 / (1.0 / ratio + 1.0 / direction_ratio(static, -b.direction))
        if b.from_rest:
            F0 = float(np.mean(F[:b.start + 1]))  # friction at rest (offset residue)
            u = ratio * b.direction * (x[seg] - b.origin)
            y = ratio * b.direction * (F[seg] - F0)
        else:
            u = 0.5 * ratio * b.direction * (x[seg] - b.origin)
            y = 0.5 * ratio * b.direction * (F[seg] - F[b.start])
        keep = u > 0
        if keep.sum() < 2:
            continue
        uu, yy = _unique_mean(u[keep], y[keep])
        out.append(VirginEstimate(b, np.r_[0.0, uu], np.r_[0.0, yy]))
    return tuple(out)


@dataclass(frozen=True)
class PooledVirginCurve:
    """Virgin-curve estimates pooled on one grid.

    Attributes
    ----------
    u : ndarray
        Grid [m].
    mean : ndarray
        Centre of the branch estimates: their median at each grid point [N].
    spread : ndarray
        Their standard deviation across branches [N] (0 where only one covers).
    count : ndarray
        Number of branches covering each grid point.
    top : float
        Level of the curve at the end of the grid covered by enough branches [N] (its
        plateau; :func:`covered_extent`).
    u_saturation : float
        Where the pooled curve first reaches 99.5 % of ``top`` [m], in the covered part:
        the pre-sliding range.
    resolution : float
        Position resolution of the record [m].
    estimates : tuple of VirginEstimate
        The branch estimates that were pooled.
    axis : {"linear", "rotary"}
        Axis kind of the record (:mod:`ident.units`): the figure names um and N, or urad and
        N m; the numbers are SI either way. The knots fits of this curve take it on.
    """

    u: NDArray[np.float64]
    mean: NDArray[np.float64]
    spread: NDArray[np.float64]
    count: NDArray[np.float64]
    top: float
    u_saturation: float
    resolution: float
    estimates: tuple[VirginEstimate, ...] = field(repr=False, default=())
    axis: str = "linear"

    @property
    def first_level(self) -> float:
        """The pooled curve at its first grid point as a fraction of ``top`` [-]."""
        return float(self.mean[0] / self.top) if self.top > 0 else math.nan

    @property
    def presliding_resolved(self) -> bool:
        """False when the curve is at :data:`UNRESOLVED_RISE` of its top at its first grid
        point: the rise from a reversal is not resolved (a record of gross-sliding strokes
        only), so the knots and ``u_saturation`` are not pre-sliding figures."""
        return bool(self.first_level < UNRESOLVED_RISE)

    @property
    def n_presliding_points(self) -> int:
        """Measured points in the pre-sliding range: the most distinct displacements below
        ``u_saturation`` that any one branch estimate has (the grid is finer than the data)."""
        return int(max((np.sum((e.u > 0) & (e.u < self.u_saturation)) for e in self.estimates), default=0))

    @property
    def max_elements(self) -> int:
        """Most elements these data support: measured pre-sliding points / 4 (two per parameter)."""
        return int(min(MAX_ELEMENTS, self.n_presliding_points // POINTS_PER_ELEMENT))

    def report(self, units: UnitSystem | None = None) -> str:
        """One line: the branches pooled, the top, the pre-sliding range (or that it is not resolved)
        and the largest spread, in the units of :attr:`axis` (or ``units``).

        Examples
        --------
        >>> u = np.r_[0.0, np.geomspace(1e-7, 1e-4, 400)]
        >>> b = Branch(0, 400, 1, 0.0, True, 1e-4, float("inf"), True)
        >>> print(pool_virgin_curves([VirginEstimate(b, u, np.minimum(1e6 * u, 10.0))], 5e-8).report())
        virgin curve: 1 branch estimates (Stribeck-corrected), top 10 N, pre-sliding range 9.98 um, max spread 0 N
        """
        from ident.units import unit_system

        u = units or unit_system(self.axis)
        N, micro = u.force, u.render("um")
        extent = (f"pre-sliding range {self.u_saturation * 1e6:.3g} {micro}" if self.presliding_resolved
                  else f"pre-sliding not resolved (at {100 * self.first_level:.0f} % of the top at "
                       f"u = {self.u[0] * 1e6:.3g} {micro}, the first point)")
        return (f"virgin curve: {len(self.estimates)} branch estimates (Stribeck-corrected), top {self.top:.4g} {N}, "
                f"{extent}, max spread {self.spread.max():.3g} {N}")

    def to_dict(self) -> dict[str, Any]:
        """Summary (JSON-ready; the arrays are left out)."""
        return {"n_branches": len(self.estimates), "n_grid": len(self.u), "top": self.top,
                "u_saturation": self.u_saturation, "max_spread": float(self.spread.max()),
                "max_elements": self.max_elements, "presliding_resolved": self.presliding_resolved,
                "first_level": self.first_level}

    def plot(self, ax: Any = None, knots: KnotsFit | None = None) -> Any:
        """All branch estimates, the pooled mean with its spread (and a knots fit), in the units of
        :attr:`axis` (:func:`plot_virgin_curve`).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into this Axes (or a sequence of one); default a new figure.
        knots : KnotsFit, optional
            A knots fit of this curve, drawn with its knots.

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.
        """
        return plot_virgin_curve(self, knots=knots, ax=ax)


def covered_extent(estimates: Sequence[VirginEstimate]) -> float:
    """The displacement up to which enough branch estimates reach to pool them [m].

    At least :data:`MIN_BRANCHES` estimates and at least :data:`MIN_BRANCH_FRACTION` of them
    (all of them when there are fewer): every estimate covers ``0..u_end``, so the number
    of branches at a grid point falls with ``u``, and this is where it falls below that.

    Parameters
    ----------
    estimates : sequence of VirginEstimate
        From :func:`virgin_curve_estimates` (at least one).

    Returns
    -------
    float
        The end of the covered part [m].

    Examples
    --------
    >>> from ident.fitting.reversals import Branch
    >>> b = Branch(0, 10, 1, 0.0, True, 1e-4, math.inf, True)
    >>> est = [VirginEstimate(b, np.array([0.0, end]), np.array([0.0, 1.0])) for end in (2e-4, 1e-4, 1e-4, 9e-5)]
    >>> round(covered_extent(est) * 1e6, 1), round(covered_extent(est[:1]) * 1e6, 1)
    (100.0, 200.0)
    """
    ends = np.sort([float(e.u[-1]) for e in estimates])[::-1]
    need = min(len(ends), max(MIN_BRANCHES, math.ceil(MIN_BRANCH_FRACTION * len(ends))))
    return float(ends[need - 1])


def pool_virgin_curves(
    estimates: Sequence[VirginEstimate], resolution: float, n_grid: int = 150, u_max: float | None = None
) -> PooledVirginCurve:
    """Pool branch estimates into one virgin curve with its spread.

    Parameters
    ----------
    estimates : sequence of VirginEstimate
        From :func:`virgin_curve_estimates`.
    resolution : float
        Position resolution [m] (lower end of the grid).
    n_grid : int
        Points of each of the two grids (geometric and linear) that make the pooled grid.
    u_max : float, optional
        End of the grid [m]; default three times the saturation displacement, at most
        the end of the part covered by enough branches (:func:`covered_extent`).

    Returns
    -------
    PooledVirginCurve

    Raises
    ------
    InputError
        No estimates (no usable branch), or no pre-sliding range resolved: the curve
        reaches its plateau within a few resolution steps.

    Examples
    --------
    >>> u = np.linspace(0, 4e-5, 401)
    >>> from ident.fitting.reversals import Branch
    >>> b = Branch(0, 400, 1, 0.0, True, 4e-5, math.inf, True)
    >>> e = VirginEstimate(b, u, np.minimum(1e7 * u, 5) + np.minimum(1e6 * u, 5))
    >>> pooled = pool_virgin_curves([e], resolution=5e-9)
    >>> round(pooled.top, 3), round(pooled.u_saturation * 1e6, 1)
    (10.0, 5.0)
    """
    if not estimates:
        raise InputError("no branch long enough for a virgin-curve estimate (no reversals after a pre-sliding "
                         "excursion); expected a record with velocity reversals")
    u_data = max(float(e.u[-1]) for e in estimates)
    lo = max(2.0 * resolution, u_data * 1e-4)
    if u_data <= lo:
        raise InputError("the branches are shorter than the position resolution: no pre-sliding range to fit")

    def pool(grid: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        values = np.full((len(estimates), len(grid)), np.nan)
        for j, e in enumerate(estimates):
            inside = grid <= e.u[-1]
            values[j, inside] = np.interp(grid[inside], e.u, e.force)
        finite = np.isfinite(values)
        count = np.sum(finite, axis=0).astype(float)
        filled = np.where(finite, values, 0.0)
        mean = filled.sum(axis=0) / np.maximum(count, 1)
        spread = np.sqrt(np.where(finite, (filled - mean) ** 2, 0.0).sum(axis=0) / np.maximum(count - 1, 1))
        # The centre is the median across branches: a branch spoilt by a transient (a velocity
        # jump, the inertia of a stop) does not pull it; the spread is the standard deviation.
        ordered = np.sort(np.where(finite, values, np.inf), axis=0)
        lo_i = ((count - 1) // 2).astype(int)
        hi_i = (count // 2).astype(int)
        cols = np.arange(len(grid))
        median = 0.5 * (ordered[lo_i, cols] + ordered[hi_i, cols])
        return np.where(count > 0, median, 0.0), spread, count

    # The plateau and the saturation are read only where enough branches cover the grid (the
    # count falls with u: every estimate covers 0..its end): past that, the median is one
    # branch's tail (the loading from rest runs twice as far as the Masing branches).
    u_cover = covered_extent(estimates)

    def saturation(grid: NDArray[np.float64], mean: NDArray[np.float64]) -> tuple[float, float]:
        inside = grid <= u_cover
        if not inside.any():  # no grid point is covered by enough branches: the longest alone
            inside = np.ones(len(grid), dtype=bool)
        g, m = grid[inside], mean[inside]
        top = float(np.median(m[g >= 0.8 * g[-1]]))
        above = np.flatnonzero(m >= SATURATION_LEVEL * top)
        return top, float(g[above[0]]) if len(above) else float(g[-1])

    coarse = np.geomspace(lo, u_data, 200)
    cmean, _, _ = pool(coarse)
    top, u_sat = saturation(coarse, cmean)
    if not (top > 0):
        raise InputError("the friction does not rise along the branches (top of the virgin curve <= 0): check the "
                         "force sign and the column mapping")
    end = u_data if u_max is None else min(float(u_max), u_data)
    if u_max is None:
        end = min(max(u_cover, lo * 1.01), 3.0 * u_sat, u_data)
    grid = np.unique(np.r_[np.geomspace(lo, end, n_grid), np.linspace(0, end, n_grid + 1)[1:]])
    mean, spread, count = pool(grid)
    top, u_sat = saturation(grid, mean) if u_max is None else (top, u_sat)
    pooled = PooledVirginCurve(grid, mean, spread, count, top, u_sat, float(resolution), tuple(estimates))
    if pooled.n_presliding_points < 2 * POINTS_PER_ELEMENT or u_sat <= 5 * lo:
        raise InputError(
            f"no pre-sliding range in the data: the friction reaches its plateau ({top:.3g} N) within "
            f"{u_sat * 1e6:.3g} um and {pooled.n_presliding_points} sample(s) of every reversal (resolution "
            f"{resolution * 1e6:.3g} um); expected slow "
            f"reversals inside the pre-sliding range (e.g. `ident generate presliding`)")
    return pooled


@dataclass(frozen=True)
class KnotsFit:
    """Piecewise-linear virgin curve: knots and slopes, and the elements they give.

    Attributes
    ----------
    knots : tuple of float
        Break displacements ``Delta_1 < ... < Delta_N`` [m].
    k : tuple of float
        Element stiffnesses ``k_j = S_j - S_{j+1}`` [N/m].
    rms : float
        Weighted RMS residual against the pooled curve [N].
    sum_W_fixed : bool
        True when ``sum W`` was fixed to the static model's ``F_s``.
    starts : tuple of float
        Objective of each start (best first is kept) [-].
    sum_W_residual : float
        ``sum W - F_s`` of the solver's solution [N], removed by scaling the ``k_j``
        (the solver meets the constraint only to its tolerance); 0 when ``sum W`` is free.
    axis : {"linear", "rotary"}
        Axis kind of the record (:mod:`ident.units`): the report and the figure name um, N/m
        and N, or urad, N m/rad and N m; the numbers are SI either way.
    pooled : PooledVirginCurve or None
        The pooled curve the fit was made on (:func:`fit_knots`), drawn under it by :meth:`plot`.
    """

    knots: tuple[float, ...]
    k: tuple[float, ...]
    rms: float
    sum_W_fixed: bool
    starts: tuple[float, ...] = ()
    sum_W_residual: float = 0.0
    axis: str = "linear"
    pooled: PooledVirginCurve | None = field(default=None, repr=False, compare=False)

    @property
    def n_elements(self) -> int:
        """Number of elements N."""
        return len(self.k)

    @property
    def slopes(self) -> tuple[float, ...]:
        """Segment slopes ``S_j = sum_{i >= j} k_i`` [N/m]."""
        return tuple(float(s) for s in np.cumsum(self.k[::-1])[::-1])

    @property
    def W(self) -> tuple[float, ...]:
        """Element break-away forces ``W_j = k_j Delta_j`` [N]."""
        return tuple(float(k * d) for k, d in zip(self.k, self.knots))

    @property
    def alpha(self) -> tuple[float, ...]:
        """Weights ``W_j / sum W`` [-]."""
        total = sum(self.W)
        return tuple(w / total for w in self.W)

    def virgin_curve(self, u: ArrayLike) -> NDArray[np.float64]:
        """``sum_j min(k_j u, W_j)`` [N] at ``u >= 0`` [m]."""
        from ident.models.dynamic import virgin_curve

        return virgin_curve(u, self.k, self.W)

    def report(self, units: UnitSystem | None = None) -> str:
        """Text block: one line per element, in the units of the axis kind (``units``, default
        those of :attr:`axis`)."""
        units = unit_system(self.axis) if units is None else units
        N, S = units.force, units.stiffness
        lines = [f"knots-and-slopes fit, N = {self.n_elements} (weighted RMS {self.rms:.3g} {N}"
                 + (", sum W fixed to F_s" if self.sum_W_fixed else "")
                 + (f"; solver residual {self.sum_W_residual:.2g} {N} scaled away" if self.sum_W_residual else "")
                 + ")"]
        for j, (d, k, w, s) in enumerate(zip(self.knots, self.k, self.W, self.slopes), 1):
            lines.append(f"  {j:>2}: Delta = {d * 1e6:8.4g} u{units.position}  S = {s:10.4g} {S}  "
                         f"k = {k:10.4g} {S}  W = {w:8.4g} {N}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"n_elements": self.n_elements, "knots": list(self.knots), "slopes": list(self.slopes),
                "k": list(self.k), "W": list(self.W), "alpha": list(self.alpha), "rms": self.rms,
                "sum_W_fixed": self.sum_W_fixed, "sum_W_residual": self.sum_W_residual}

    def plot(self, ax: Any = None, pooled: PooledVirginCurve | None = None) -> Any:
        """This fit's virgin curve and its knots over the pooled curve it was fitted to.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into this Axes (or a sequence of one); default a new figure.
        pooled : PooledVirginCurve, optional
            The pooled curve drawn under the fit (:func:`plot_virgin_curve`); default
            :attr:`pooled`. Without either, the fitted curve alone up to 1.5 times the last knot.

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.

        Examples
        --------
        >>> fit = KnotsFit((1e-6, 1e-5), (1e7, 1e6), 0.01, True, axis="rotary")
        >>> ax = fit.plot().axes[0]
        >>> ax.get_xlabel(), ax.get_ylabel()
        ('u = displacement from the reversal / 2 [urad]', 'virgin curve F_vc [N m]')
        """
        pooled = self.pooled if pooled is None else pooled
        if pooled is not None:
            return plot_virgin_curve(pooled, knots=self, ax=ax, units=unit_system(self.axis))
        from ident.fitting.plots import one_panel

        fig, ax = one_panel(ax, "the knots fit's virgin curve")
        u = np.linspace(0.0, 1.5 * max(self.knots, default=0.0), 301)
        kn = np.asarray(self.knots)
        ax.plot(u * 1e6, self.virgin_curve(u), color="C3", lw=1.0, label=f"knots fit, N = {self.n_elements}")
        ax.plot(kn * 1e6, self.virgin_curve(kn), "s", color="C3", ms=4)
        _virgin_labels(ax, unit_system(self.axis))
        return fig


@contextlib.contextmanager
def _interrupts_pass_ipopt() -> Iterator[None]:
    """Let Ctrl-C (and a SIGTERM handled by Python code) end an ipopt solve, not just the solve.

    casadi turns the interrupt into a failed solve (it prints ``KeyboardInterruptException``
    and ``opti.solve`` raises RuntimeError, which the caller would treat as a non-converged
    start). The handlers installed here note the signal; it is re-raised after the solve.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous: dict[int, Callable[[int, FrameType | None], Any]] = {}

    def note(signum: int, frame: Any) -> None:
        caught.append(signum)
        raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if callable(handler):  # only signals that Python code handles (SIG_DFL kills at once anyway)
            previous[sig] = handler
            signal.signal(sig, note)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if caught:
            previous[caught[0]](caught[0], None)  # the caller's handler raises (KeyboardInterrupt by default)
            raise KeyboardInterrupt


def _smin(a: Any, b: Any, eps: float | MX) -> Any:
    import casadi as ca

    return 0.5 * (a + b - ca.sqrt((a - b) ** 2 + eps**2))


def _nnls_slopes(u: NDArray[np.float64], y: NDArray[np.float64], w: NDArray[np.float64],
                 knots: NDArray[np.float64], sum_W: float | None) -> NDArray[np.float64]:
    """Non-negative stiffnesses for fixed knots (scaled units), sum-W row as a heavy penalty."""
    from scipy.optimize import nnls

    A = np.minimum(u[:, None], knots[None, :]) * np.sqrt(w)[:, None]
    b = y * np.sqrt(w)
    if sum_W is not None:
        big = 10.0 * math.sqrt(float(np.sum(w)))
        A = np.vstack([A, big * knots])
        b = np.r_[b, big * sum_W]
    k, _ = nnls(A, b)
    return np.maximum(k, 1e-6)


def _initial_knots(u: NDArray[np.float64], y: NDArray[np.float64], n: int, u_sat: float) -> list[NDArray[np.float64]]:
    """Deterministic starts: slope-drop quantiles, log-spaced, linearly spaced (scaled units)."""
    lo = max(float(u[1]) if len(u) > 1 else u_sat * 1e-2, u_sat * 1e-2)
    starts = []
    # Slope of the pooled curve on a geometric grid, its drop as a distribution of knots.
    g = np.geomspace(lo, u_sat * 1.2, 60)
    yg = np.interp(g, u, y)
    slope = np.gradient(yg, g)
    drop = np.maximum.accumulate(np.clip(slope[0] - slope, 0, None))
    if drop[-1] > 0:
        cdf = drop / drop[-1]
        q = (np.arange(n) + 0.5) / n
        starts.append(np.interp(q, cdf, g))
    starts.append(np.geomspace(lo * 2, u_sat, n) if n > 1 else np.array([0.5 * u_sat]))
    starts.append(np.linspace(u_sat / n, u_sat, n))
    out = []
    for s in starts:
        s = np.sort(np.clip(s, lo, u_sat * 1.5))
        for j in range(1, n):  # strictly increasing
            s[j] = max(s[j], s[j - 1] * 1.05)
        out.append(s)
    return out


def casadi_thread_safe() -> bool:
    """Whether the installed casadi builds and solves problems safely in several threads at once.

    One start builds its problem while another one's ipopt runs without the GIL: that needs
    casadi's thread-safe symbolics (a build flag of its binaries, on in recent releases).

    Examples
    --------
    >>> isinstance(casadi_thread_safe(), bool)
    True
    """
    import casadi as ca

    return "CASADI_WITH_THREADSAFE_SYMBOLICS" in ca.CasadiMeta.compiler_flags()


def _solve_start(ut: NDArray[np.float64], yt: NDArray[np.float64], w: NDArray[np.float64],
                 start: NDArray[np.float64], sW: float | None, gap: float
                 ) -> tuple[float, NDArray[np.float64], NDArray[np.float64]] | None:
    """One start of :func:`fit_knots` (scaled units): ``(objective, knots, slopes)``, None if ipopt failed."""
    import casadi as ca

    n = len(start)
    u_hi = float(ut[-1])
    kap0 = _nnls_slopes(ut, yt, w, start, sW)
    opti = ca.Opti()
    d = opti.variable(n)
    kap = opti.variable(n)
    eps = opti.parameter()
    model = 0
    for j in range(n):
        model = model + kap[j] * _smin(ca.DM(ut), d[j], eps)
    r = ca.DM(yt) - model
    opti.minimize(ca.sum1(ca.DM(w) * r**2))
    opti.subject_to(opti.bounded(gap, d, u_hi))
    for j in range(n - 1):
        opti.subject_to(d[j + 1] - d[j] >= gap)
    opti.subject_to(opti.bounded(0.0, kap, 1e4))
    if sW is not None:
        opti.subject_to(ca.dot(kap, d) == sW)
    opti.solver("ipopt", {"print_time": False, "ipopt.sb": "yes"}, dict(IPOPT_OPTIONS))
    opti.set_initial(d, start)
    opti.set_initial(kap, kap0)
    ok = False
    dv, kv = start, kap0
    for e in (0.2, 0.05, 0.01):
        opti.set_value(eps, e * max(float(start[0]), 0.05))
        try:
            with _interrupts_pass_ipopt():
                sol = opti.solve()
            dv, kv = np.array(sol.value(d)).ravel(), np.array(sol.value(kap)).ravel()
            ok = True
        except RuntimeError:
            dv, kv = np.array(opti.debug.value(d)).ravel(), np.array(opti.debug.value(kap)).ravel()
        opti.set_initial(d, dv)
        opti.set_initial(kap, kv)
    if not ok:
        return None
    pred = np.minimum(ut[:, None], dv[None, :]) @ kv
    return float(np.sum(w * (yt - pred) ** 2)), dv, kv


def fit_knots(
    pooled: PooledVirginCurve,
    n_elements: int,
    sum_W: float | None = None,
    executor: Executor | None = None,
) -> KnotsFit:
    """Knots-and-slopes fit of the pooled virgin curve (bounded, scaled NLP; ipopt via casadi).

    Parameters
    ----------
    pooled : PooledVirginCurve
        The pooled curve (weights: number of branches at each grid point).
    n_elements : int
        Number of elements N, in [1, 20] and at most ``pooled.max_elements``.
    sum_W : float, optional
        Fix ``sum_j W_j`` [N] (the static model's ``F_s``); free when None.
    executor : concurrent.futures.Executor, optional
        Runs the starts side by side (ipopt releases the GIL, so threads do) where casadi
        was built with thread-safe symbolics (:func:`casadi_thread_safe`; else in the
        calling thread); the result is the same as from the calling thread alone (the default).

    Returns
    -------
    KnotsFit

    Raises
    ------
    InputError
        ``n_elements`` out of range or more than the data support.
    FitError
        ipopt failed from every start.

    Examples
    --------
    >>> from ident.fitting.reversals import Branch
    >>> u = np.linspace(0, 6e-5, 601)
    >>> b = Branch(0, 600, 1, 0.0, True, 6e-5, math.inf, True)
    >>> e = VirginEstimate(b, u, np.minimum(1e7 * u, 10.0) + np.minimum(1e6 * u, 10.0))
    >>> fit = fit_knots(pool_virgin_curves([e], resolution=5e-9), 2)
    >>> [round(d * 1e6, 3) for d in fit.knots], [round(w, 3) for w in fit.W]
    ([1.0, 10.0], [10.0, 10.0])
    """
    if isinstance(n_elements, bool) or not isinstance(n_elements, (int, np.integer)) \
            or not 1 <= int(n_elements) <= MAX_ELEMENTS:
        raise InputError(f"The 'elements' parameter must be an int in [1, {MAX_ELEMENTS}]. Got {n_elements!r} instead.")
    n = int(n_elements)
    if n > pooled.max_elements:
        raise InputError(
            f"The 'elements' parameter {n}: the data support at most {pooled.max_elements} element(s) "
            f"({pooled.n_presliding_points} measured points in the pre-sliding range "
            f"0..{pooled.u_saturation * 1e6:.3g} um, {POINTS_PER_ELEMENT} needed per element); use fewer elements "
            "or 'auto'")
    u_unit = pooled.u_saturation / 10.0
    F_unit = pooled.top
    ut = pooled.u / u_unit
    yt = pooled.mean / F_unit
    w = pooled.count / pooled.count.sum()
    sW = None if sum_W is None else float(sum_W) / F_unit
    gap = max(float(pooled.resolution / u_unit), 1e-3)
    starts = _initial_knots(ut, yt, n, pooled.u_saturation / u_unit)
    if executor is None or not casadi_thread_safe():
        solved = [_solve_start(ut, yt, w, start, sW, gap) for start in starts]
    else:
        futures = [executor.submit(_solve_start, ut, yt, w, start, sW, gap) for start in starts]
        try:
            solved = [future.result() for future in futures]
        finally:
            for future in futures:
                future.cancel()
    results = [item for item in solved if item is not None]
    if not results:
        raise FitError(f"the knots-and-slopes fit with {n} element(s) did not converge from any start")
    results.sort(key=lambda item: item[0])
    obj, dv, kv = results[0]
    order = np.argsort(dv)
    # ipopt honours bounds to its tolerance: clip the last 1e-9 so that no k_j or W_j is negative.
    dv, kv = np.maximum(dv[order], gap), np.maximum(kv[order], 0.0)
    knots_m = dv * u_unit
    k_si = kv * F_unit / u_unit
    residual = 0.0
    if sum_W is not None:
        # sum W = F_s by construction: scale the k_j (the knots stay) by the solver's small miss.
        total = float(np.dot(k_si, knots_m))
        residual = total - float(sum_W)
        if not abs(residual) <= SUM_W_RESIDUAL * float(sum_W):
            raise FitError(f"the knots-and-slopes fit with {n} element(s) missed sum W = {float(sum_W):.6g} N by "
                           f"{residual:.3g} N (more than {100 * SUM_W_RESIDUAL:g} %)")
        k_si = k_si * (float(sum_W) / total)
    knots = tuple(float(v) for v in knots_m)
    k = tuple(float(v) for v in k_si)
    rms = math.sqrt(obj) * F_unit
    return KnotsFit(knots, k, rms, sum_W is not None, tuple(float(r[0]) for r in results), residual, pooled.axis,
                    pooled)


@dataclass(frozen=True)
class ElementSelection:
    """Knots fits for N = 1, 2, ... and the N chosen at the knee of the residual curve.

    Attributes
    ----------
    fits : tuple of KnotsFit
        One fit per N tried, in increasing N.
    chosen : int
        The selected N.
    rule : str
        How it was chosen (the knee rule in words).
    limit : float
        The knee rule's RMS limit [N] (nan when not known).
    axis : {"linear", "rotary"}
        Axis kind of the record (:mod:`ident.units`): the report and the figure name N, or N m.
    """

    fits: tuple[KnotsFit, ...]
    chosen: int
    rule: str
    limit: float = math.nan
    axis: str = "linear"

    @property
    def best(self) -> KnotsFit:
        """The fit with the chosen N."""
        return next(f for f in self.fits if f.n_elements == self.chosen)

    def report(self, units: UnitSystem | None = None) -> str:
        """Residual per N with the choice marked (force in the units of the axis kind: ``units``,
        default those of :attr:`axis`)."""
        units = unit_system(self.axis) if units is None else units
        lines = [f"element count: {self.rule}"]
        for f in self.fits:
            mark = "  <- chosen" if f.n_elements == self.chosen else ""
            lines.append(f"  N = {f.n_elements:>2}: RMS {f.rms:.4g} {units.force}{mark}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"chosen": self.chosen, "rule": self.rule,
                "rms": {str(f.n_elements): f.rms for f in self.fits}}

    def plot(self, ax: Any = None, units: UnitSystem | None = None) -> Any:
        """The RMS residual of each knots fit against N, the chosen N and the knee rule's limit marked.

        The residual axis is logarithmic when the residuals span more than a decade
        (:func:`~ident.fitting.plots.plot_element_selection`).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into this Axes (or a sequence of one); default a new figure.
        units : UnitSystem, optional
            Units of the axis kind: the residual [N] (:data:`~ident.units.LINEAR`) or [N m]
            (rotary); default those of :attr:`axis`.

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.

        Raises
        ------
        InputError
            ``ax`` is not one Axes (a grid of them, say).
        """
        from ident.fitting.plots import plot_element_selection

        return plot_element_selection(self, ax, unit_system(self.axis) if units is None else units)


def select_elements(
    pooled: PooledVirginCurve,
    max_elements: int = AUTO_MAX_ELEMENTS,
    sum_W: float | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    units: UnitSystem | None = None,
) -> ElementSelection:
    """Choose N at the knee of the residual curve of the knots fits N = 1..max_elements.

    The knee is the smallest N whose weighted RMS residual is within 15 % of the best
    RMS over all N tried, or below 0.02 % of the curve's top (a noise floor). N is
    increased until ``max_elements`` or until two elements in a row lower the best RMS
    by less than 1 % each (beyond the resolved curve the fits are degenerate, slow and
    cannot move the knee). An
    information criterion is not used: the pooled points are strongly correlated (the
    same branches at neighbouring grid points), so BIC keeps adding elements.

    Parameters
    ----------
    pooled : PooledVirginCurve
        Pooled curve.
    max_elements : int
        Largest N tried (capped by what the data support).
    sum_W : float, optional
        As in :func:`fit_knots`.
    progress : callable, optional
        Called with one line of text per N.
    executor : concurrent.futures.Executor, optional
        Runs each fit's starts side by side (:func:`fit_knots`).
    units : UnitSystem, optional
        Units of the axis kind, for the progress lines and the rule's text (the fits are SI);
        default those of ``pooled.axis``.

    Returns
    -------
    ElementSelection

    Examples
    --------
    >>> from ident.fitting.reversals import Branch
    >>> u = np.linspace(0, 6e-5, 601)
    >>> b = Branch(0, 600, 1, 0.0, True, 6e-5, math.inf, True)
    >>> y = np.minimum(1e7 * u, 10.0) + np.minimum(1e6 * u, 10.0) + np.minimum(2e5 * u, 5.0)
    >>> select_elements(pool_virgin_curves([VirginEstimate(b, u, y)], 5e-9), max_elements=5).chosen
    3
    """
    units = unit_system(pooled.axis) if units is None else units
    top = min(int(max_elements), pooled.max_elements)
    if top < 1:
        raise InputError(f"the data support no element ({pooled.n_presliding_points} measured points in the "
                         f"pre-sliding range)")
    fits: list[KnotsFit] = []
    stale = 0
    for n in range(1, top + 1):
        best_so_far = min((f.rms for f in fits), default=math.inf)
        fits.append(fit_knots(pooled, n, sum_W=sum_W, executor=executor))
        if progress is not None:
            progress(f"  knots fit N = {n}: RMS {fits[-1].rms:.4g} {units.force}")
        stale = stale + 1 if fits[-1].rms > (1.0 - AUTO_MIN_GAIN) * best_so_far else 0
        if stale >= AUTO_PATIENCE:
            break
    best = min(f.rms for f in fits)
    limit = max(KNEE_FACTOR * best, KNEE_FLOOR * pooled.top)
    chosen = next(f.n_elements for f in fits if f.rms <= limit)
    tried = len(fits)
    stop = (f"; stopped at N = {tried}: {AUTO_PATIENCE} more elements gained less than "
            f"{100 * AUTO_MIN_GAIN:g} % each" if tried < top else "")
    rule = (f"knee of the residual curve: smallest N with RMS <= max({KNEE_FACTOR:g} x best, "
            f"{KNEE_FLOOR:g} x top) = {limit:.3g} {units.force} over N = 1..{tried}{stop}")
    return ElementSelection(tuple(fits), chosen, rule, limit, pooled.axis)


def _virgin_labels(ax: Any, units: UnitSystem) -> None:
    """The axis labels and the legend of a virgin-curve figure."""
    ax.set(xlabel=f"u = displacement from the reversal / 2 [{units.render('um')}]",
           ylabel=f"virgin curve F_vc [{units.force}]")
    ax.legend(fontsize=7, loc="lower right")


def plot_virgin_curve(
    pooled: PooledVirginCurve,
    knots: KnotsFit | None = None,
    ax: Any = None,
    model: Any = None,
    raw: Sequence[VirginEstimate] | None = None,
    units: UnitSystem | None = None,
) -> Any:
    """Branch estimates (thin), the pooled curve with its spread, the knots fit with its knots.

    Parameters
    ----------
    pooled : PooledVirginCurve
        Pooled curve; its ``estimates`` are drawn thin.
    knots : KnotsFit, optional
        Piecewise-linear fit (line and knot markers).
    ax : matplotlib Axes, optional
        Draw into this Axes (or a sequence of one); default a new figure (Agg canvas).
    model : GMS, optional
        The identified model: its virgin curve ``sum_i min(k_i u, W_i)`` (dashed).
    raw : sequence of VirginEstimate, optional
        Uncorrected Masing estimates (drawn in orange, thin).
    units : UnitSystem, optional
        Units of the axis kind the labels name (default those of ``pooled.axis``).

    Returns
    -------
    matplotlib.figure.Figure
        The new figure, or that of ``ax``.

    Examples
    --------
    >>> from ident.fitting.reversals import Branch
    >>> u = np.linspace(0, 6e-5, 601)
    >>> e = VirginEstimate(Branch(0, 600, 1, 0.0, True, 6e-5, math.inf, True), u, np.minimum(1e7 * u, 10.0))
    >>> p = pool_virgin_curves([e], 5e-9)
    >>> plot_virgin_curve(p, fit_knots(p, 1)).axes[0].get_xlabel()
    'u = displacement from the reversal / 2 [um]'
    """
    from ident.fitting.plots import one_panel

    units = unit_system(pooled.axis) if units is None else units
    um = 1e6
    fig, ax = one_panel(ax, "the virgin curve")
    end = pooled.u[-1]
    for j, e in enumerate(raw or ()):
        keep = e.u <= end
        ax.plot(e.u[keep] * um, e.force[keep], lw=0.5, color="C1", alpha=0.5,
                label="naive Masing (no Stribeck correction)" if j == 0 else None)
    for j, e in enumerate(pooled.estimates):
        keep = e.u <= end
        ax.plot(e.u[keep] * um, e.force[keep], lw=0.5, color="0.6",
                label=f"{len(pooled.estimates)} branch estimates" if j == 0 else None)
    ax.fill_between(pooled.u * um, pooled.mean - pooled.spread, pooled.mean + pooled.spread, color="C0", alpha=0.2,
                    label="pooled +/- spread")
    ax.plot(pooled.u * um, pooled.mean, color="C0", lw=1.2, label="pooled (median)")
    if knots is not None:
        ax.plot(pooled.u * um, knots.virgin_curve(pooled.u), color="C3", lw=1.0,
                label=f"knots fit, N = {knots.n_elements}")
        kn = np.asarray(knots.knots)
        ax.plot(kn * um, knots.virgin_curve(kn), "s", color="C3", ms=4)
    if model is not None:
        ax.plot(pooled.u * um, model.virgin_curve(pooled.u), "--", color="k", lw=1.0, label="refined GMS")
    _virgin_labels(ax, units)
    return fig
