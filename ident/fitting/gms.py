"""GMS identification: elements from the virgin curve, attraction ``C``, time-domain refinement.

Pipeline of :func:`fit_gms` (each step a function of its own):

1. :func:`measured_friction`: ``F = force - mass a - offset`` with force and position
   low-passed zero-phase at the same cut-off (no lag between them).
2. :func:`~ident.fitting.reversals.find_reversals` and the Masing estimates of every
   branch, pooled (:mod:`ident.fitting.virgin`).
3. :func:`~ident.fitting.virgin.fit_knots` (or ``select_elements`` for ``auto``) and
   ``k_j``, ``W_j``, ``alpha_j`` from the knots (DESIGN.md).
4. :func:`fit_attraction`: ``C`` by a bounded 1-D search (coarse log grid, then Brent)
   of the exact kernel's time-domain residual, elements fixed; then
   :func:`refine_gms`: all of ``k_i``, ``W_i``, ``C`` together in the time domain.
5. NRMSE of the identified model driven by the measured displacement.

Why the refinement is built as it is. The GMS switch from stick to slip (and the reset
at a reversal) makes the simulated friction a piecewise-smooth function of the
parameters: between switches each element obeys ``F+ = F + k dx`` (stick),
``F+ = alpha s(v)`` (the step where it reaches its slip level) or
``F+ = alpha s + (F - alpha s) exp(-C dt / |s|)`` (slip), all smooth. With the
*switching pattern fixed* (which branch each element takes at each step) the record is a
smooth recursion, linear in the element forces: ``F+ = a F + b``. Its forward
sensitivities obey the same linear recursion, so the friction and its exact Jacobian in
the (log-scaled, order-one) parameters are a few vectorised linear-recurrence passes
(:class:`_PatternModel`; the hand-derived sensitivities are tested against casadi's AD of
the same recursion built with ``mapaccum``, :class:`_CasadiPatternModel`, which is
``O(m N^2)`` and seconds per Jacobian on a 60k-sample record). The pattern is re-read at
every evaluation, as the exact kernel would switch at those parameters (vectorised,
:meth:`_PatternModel.update_pattern`), so the least-squares problem *is* the exact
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
import sys
from dataclasses import dataclass, field, replace
from math import exp
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.fitting.results import ParameterEstimate, covariance_from_jacobian
from ident.fitting.reversals import Reversals, find_reversals
from ident.fitting.virgin import (
    AUTO_MAX_ELEMENTS,
    ElementSelection,
    KnotsFit,
    PooledVirginCurve,
    VirginEstimate,
    fit_knots,
    pool_virgin_curves,
    select_elements,
    virgin_curve_estimates,
)
from ident.models.base import is_dynamic
from ident.models.dynamic import GMS, GMS_PARAMETERS
from ident.models.kernels import stribeck_level
from ident.models.static import AsymmetricStribeck, CoulombViscous, Stribeck

#: Bounds of the attraction parameter searched by :func:`fit_attraction` [N/s].
C_BOUNDS = (1.0, 1e7)
#: The refinement may move each k_i and W_i by at most this factor from its start.
REFINE_FACTOR = 20.0
#: Residual rows of the coarse stage of :func:`refine_gms` (every q-th sample).
COARSE_ROWS = 8000
#: Relative cost tolerances and evaluation limits of the coarse and the full stage.
COARSE_FTOL, FULL_FTOL = 1e-8, 1e-10
MAX_NFEV_COARSE, MAX_NFEV_FULL = 100, 30
#: C is called not identifiable when the cost changes by less than this (relative)
#: between C / 10 and C * 10.
C_FLAT = 1e-4
#: A branch with fewer samples than this is a reversal the sampling does not resolve.
MIN_BRANCH_SAMPLES = 5


def _progress(enabled: bool, text: str) -> None:
    if enabled:
        print(text, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class FrictionRecord:
    """Friction of a record, ready for fitting.

    Attributes
    ----------
    time : ndarray
        Time [s].
    position : ndarray
        Measured (raw) position [m]: models are driven by it unfiltered, since the
        contact stiffness turns any position filtering error into force.
    friction : ndarray
        ``force - mass a - offset``, low-passed zero-phase [N].
    velocity : ndarray
        Zero-phase velocity estimate [m/s] (static model, Stribeck correction).
    mass : float
        Mass used [kg].
    offset : float
        Force offset removed [N].
    cutoff_hz : float
        Low-pass cut-off [Hz].
    source : str
        Where the record comes from.
    true_friction : ndarray or None
        Ground-truth friction of generated data [N].
    """

    time: NDArray[np.float64]
    position: NDArray[np.float64]
    friction: NDArray[np.float64]
    velocity: NDArray[np.float64]
    mass: float
    offset: float
    cutoff_hz: float
    source: str = ""
    true_friction: NDArray[np.float64] | None = field(default=None, repr=False)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return len(self.time)


def measured_friction(dataset: Any, mass: float, offset: float = 0.0, cutoff_hz: float | None = None) -> FrictionRecord:
    """Friction from a record: ``force - mass a - offset``, filtered zero-phase.

    Force and position are low-passed by the same 4th-order Butterworth filter run
    forwards and backwards (default cut-off a tenth of the sampling rate), the
    acceleration is the second central difference of the filtered position.

    Parameters
    ----------
    dataset : Dataset
        The record.
    mass : float
        Moving mass [kg] (0 for a rig that measures friction directly).
    offset : float
        Constant force offset [N] (from the static fit).
    cutoff_hz : float, optional
        Cut-off [Hz].

    Returns
    -------
    FrictionRecord

    Raises
    ------
    InputError
        Negative or non-finite mass, or a cut-off above the Nyquist frequency.

    Examples
    --------
    >>> from ident.data.dataset import Dataset
    >>> t = np.arange(0, 2, 1e-3)
    >>> d = Dataset(time=t, position=1e-3 * t**2, force=20.0 * 2e-3 + 5.0 + 0 * t)
    >>> r = measured_friction(d, mass=20.0, offset=1.0)
    >>> round(float(r.friction[1000]), 6), round(r.cutoff_hz, 6)
    (4.0, 100.0)
    """
    from scipy.signal import butter, filtfilt

    from ident.data.dataset import derivatives

    if not (math.isfinite(mass) and mass >= 0):
        raise InputError(f"The 'mass' parameter must be a non-negative number in kg. Got {mass!r} instead.")
    t = np.asarray(dataset.time, dtype=float)
    x = np.asarray(dataset.position, dtype=float)
    fs = 1.0 / float(np.median(np.diff(t)))
    fc = fs / 10.0 if cutoff_hz is None else float(cutoff_hz)
    if not (0 < fc < 0.5 * fs):
        raise InputError(f"the friction filter cut-off must be in (0, {0.5 * fs:g}) Hz (Nyquist). Got {fc!r} instead.")
    v, a = derivatives(t, x, fc)
    force = np.asarray(dataset.force, dtype=float)
    if len(force) > 27:
        b, aa = butter(4, fc / (0.5 * fs))
        force = filtfilt(b, aa, force, padlen=min(30, len(force) - 1))
    friction = force - mass * a - offset
    true = getattr(dataset, "friction", None)
    return FrictionRecord(t, x, friction, v, float(mass), float(offset), float(fc), getattr(dataset, "source", ""),
                          None if true is None else np.asarray(true, dtype=float))


def nrmse(simulated: ArrayLike, measured: ArrayLike, mask: ArrayLike | None = None) -> float:
    """Normalised RMS error ``||F_sim - F_meas|| / ||F_meas - mean(F_meas)||`` [-].

    (MATLAB's ``goodnessOfFit`` NRMSE; 0 is a perfect prediction, 1 predicts no better
    than the mean.)

    Examples
    --------
    >>> round(nrmse([1.0, 2.0, 3.0], [1.0, 2.0, 3.5]), 4)
    0.281
    """
    s = np.asarray(simulated, dtype=float)
    m = np.asarray(measured, dtype=float)
    if mask is not None:
        keep = np.asarray(mask, dtype=bool)
        s, m = s[keep], m[keep]
    den = float(np.sqrt(np.sum((m - m.mean()) ** 2)))
    return float(np.sqrt(np.sum((s - m) ** 2)) / den) if den > 0 else math.inf


def simulate_pattern(model: GMS, t: ArrayLike, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """Exact GMS simulation along ``x(t)`` that also returns each element's branch per step.

    The same arithmetic as :func:`ident.models.kernels.gms_step` (one step per sample
    interval, velocity ``dx / dt``), with the branch taken recorded: 0 hold (``v = 0``),
    1 stick, 2 reaches its slip level in this step, 3 slip.

    Returns
    -------
    force : ndarray
        Friction at ``t`` [N] (``force[0]`` at rest = 0).
    modes : ndarray of int8, shape (len(t) - 1, N)

    Examples
    --------
    >>> m = GMS()
    >>> t = np.linspace(0, 1, 101); x = 3e-6 * t
    >>> F, modes = simulate_pattern(m, t, x)
    >>> bool(np.allclose(F, m.simulate_displacement(t, x).force)), modes[-1].tolist()
    (True, [3, 2, 1, 1])
    """
    kind, p, st = model.kernel()
    n = int(p[11])
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = np.diff(t).tolist()
    v = (np.diff(x) / np.diff(t)).tolist()
    modes = np.zeros((len(v), n), dtype=np.int8)
    out = np.zeros(len(t))
    sig_pos, sig_neg = p[4], p[9]
    total = 0.0
    for j in range(len(v)):
        vj = v[j]
        if vj == 0.0:
            out[j + 1] = total
            continue
        d = 1.0 if vj > 0.0 else -1.0
        if d != st[0]:
            st[0] = d
            for i in range(n):
                st[1 + n + i] = 0.0
        s = stribeck_level(p, vj)
        decay = exp(-p[10] * dt[j] / abs(s))
        total = 0.0
        row = modes[j]
        for i in range(n):
            F = st[1 + i]
            target = p[12 + n + i] * s
            if st[1 + n + i] == 0.0 and d * F < d * target:
                F += p[12 + i] * vj * dt[j]
                if d * F >= d * target:
                    F = target
                    st[1 + n + i] = 1.0
                    row[i] = 2
                else:
                    row[i] = 1
            else:
                st[1 + n + i] = 1.0
                F = target + (F - target) * decay
                row[i] = 3
            st[1 + i] = F
            total += F
        out[j + 1] = total + (sig_pos if vj >= 0 else sig_neg) * vj
    # Hold steps return the sum of element forces without the viscous term (kernel rule).
    return out, modes


def _static_arrays(static: Any, v: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    p = np.asarray(static.kernel_params(), dtype=float)
    pos = v >= 0
    F_c = np.where(pos, p[0], p[5])
    F_s = np.where(pos, p[1], p[6])
    v_s = np.where(pos, p[2], p[7])
    delta = np.where(pos, p[3], p[8])
    sigma_2 = np.where(pos, p[4], p[9])
    return {"F_c": F_c, "F_s": F_s, "E": np.exp(-np.abs(v / v_s) ** delta), "visc": sigma_2 * v, "F_s_ref": p[1]}


def _scaled_static(static: Any, rho: float) -> Any:
    """The static map with its static level(s) F_s scaled by ``rho`` (sum W refined)."""
    if rho == 1.0:
        return static
    if isinstance(static, Stribeck):
        return replace(static, F_s=static.F_s * rho)
    if isinstance(static, AsymmetricStribeck):
        return AsymmetricStribeck(replace(static.positive, F_s=static.positive.F_s * rho),
                                  replace(static.negative, F_s=static.negative.F_s * rho))
    raise InputError("sum W can only be refined with a Stribeck static model (F_s separate from F_c)")


def linear_recurrence(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``x[j + 1] = a[j] x[j] + b[j]`` from ``x[0] = 0``, for many channels at once.

    A blocked scan: the record is cut into about ``sqrt(m)`` blocks of about
    ``sqrt(m)`` steps; the steps inside the blocks are run all blocks at once (one numpy
    operation per step over every block), then the block carries in one short pass,
    so there are ``2 sqrt(m)`` Python iterations instead of ``m``. Only products of the
    ``a`` are formed, never their inverses: with ``0 <= a <= 1`` (the GMS factors) it
    cannot overflow.

    Parameters
    ----------
    a : ndarray, shape (m, n)
        Factor of step ``j`` for each of ``n`` elements.
    b : ndarray, shape (m, n, c)
        Input of step ``j``: ``c`` channels per element share the element's factor.

    Returns
    -------
    ndarray, shape (m, n, c)
        ``x[1:]``: the state after each step.

    Examples
    --------
    >>> a = np.array([[1.0], [0.5], [0.0], [0.5]]); b = np.ones((4, 1, 1))
    >>> linear_recurrence(a, b)[:, 0, 0].tolist()
    [1.0, 1.5, 1.0, 1.5]
    """
    m, n = a.shape
    c = b.shape[2]
    size = max(1, int(math.ceil(math.sqrt(m))))
    nb = -(-m // size)
    pad = nb * size - m
    if pad:
        a = np.concatenate([a, np.ones((pad, n))])
        b = np.concatenate([b, np.zeros((pad, n, c))])
    A = a.reshape(nb, size, n)
    Bb = b.reshape(nb, size, n, c)
    local = np.empty((nb, size, n, c))
    prod = np.empty((nb, size, n))
    x = np.zeros((nb, n, c))
    p = np.ones((nb, n))
    for j in range(size):
        aj = A[:, j]
        x = aj[:, :, None] * x
        x += Bb[:, j]
        local[:, j] = x
        p = p * aj
        prod[:, j] = p
    carry = np.empty((nb, n, c))
    cur = np.zeros((n, c))
    last_p, last_x = prod[:, -1], local[:, -1]
    for blk in range(nb):
        carry[blk] = cur
        cur = last_p[blk][:, None] * cur + last_x[blk]
    local += prod[..., None] * carry[:, None]
    return local.reshape(nb * size, n, c)[:m]


class _PatternModel:
    """Fixed-pattern GMS over a record: residual and exact Jacobian in the log parameters.

    With the branch of every element at every step fixed, element ``i`` obeys the linear
    recursion ``F+ = a F + b`` with ``a = 1`` (stick or hold), ``0`` (reaches its slip
    level: ``F+ = target``) or ``decay = exp(-C dt / level)`` (slip:
    ``F+ = decay F + (1 - decay) target``), ``target = d level alpha_i``,
    ``level = F_c (1 - E) + rho F_s E`` (``E = exp(-|v / v_s|^delta)``, ``rho = sum W / F_s``).
    Its forward sensitivities to ``k_i``, ``alpha_i``, ``rho`` and ``C`` obey recursions
    with the same factor ``a`` (derived by hand from the step; checked against casadi's
    AD of the same recursion in the tests), so the force and all the sensitivities are
    two :func:`linear_recurrence` passes, and the Jacobian in the free parameters follows
    by the chain rule: ``O(m N)`` work where AD of the whole recursion is ``O(m N^2)``.
    Steps at zero velocity change nothing (the kernel holds its state) and are left out
    of the recursions exactly (a third of a slow, finely quantised record).

    :meth:`update_pattern` re-reads the switching pattern that the exact kernel takes at
    given parameters, vectorised: within each kernel branch (a run of steps in one
    direction) an element sticks until the first step where it reaches its slip level
    and slips from then on, so the pattern is a function of the element forces, which
    are a function of the pattern; iterating the two from the previous pattern fixes at
    least the earliest wrong step each time (usually one or two passes), with the plain
    :func:`simulate_pattern` as the fallback.
    """

    #: Passes of the vectorised pattern update before falling back to simulate_pattern.
    MAX_PATTERN_PASSES = 12

    def __init__(self, record: FrictionRecord, static: Any, k0: NDArray[np.float64], W0: NDArray[np.float64],
                 C0: float, fit_sum_W: bool, fit_C: bool) -> None:
        self.n = n = len(k0)
        self.k0, self.W0, self.C0 = np.asarray(k0, float), np.asarray(W0, float), float(C0)
        self.fit_sum_W, self.fit_C = fit_sum_W, fit_C
        self.static = static
        self.record = record
        t, x = record.time, record.position
        dt_all = np.diff(t)
        dx_all = np.diff(x)
        v_all = dx_all / dt_all
        self.m = len(v_all)
        self.moving = moving = v_all != 0.0
        self.idx = np.flatnonzero(moving)
        # Output step j (after step j) holds the state after the last moving step <= j.
        self.last = np.cumsum(moving) - 1
        arr = _static_arrays(static, v_all)
        self.F_s_ref = float(arr["F_s_ref"])
        self.visc = np.where(moving, arr["visc"], 0.0)
        sel = self.idx
        v = v_all[sel]
        self.dt = dt_all[sel]
        self.vdt = v * self.dt                         # the kernel's stick increment is k (v dt)
        self.d = np.sign(v)
        self.A = (arr["F_c"] * (1.0 - arr["E"]))[sel]  # level = A + rho B
        self.B = (arr["F_s"] * arr["E"])[sel]
        # Kernel branches: runs of moving steps in one direction (a reversal resets the slip flags).
        new_branch = np.r_[True, self.d[1:] != self.d[:-1]] if len(v) else np.zeros(0, bool)
        self.branch_start = np.flatnonzero(new_branch)
        self.branch_of = np.cumsum(new_branch) - 1
        # Free parameters: log k (n), log W (n, or n - 1 with sum W fixed), log C (if fitted).
        self.n_w = n if fit_sum_W else n - 1
        self.n_p = n + self.n_w + (1 if fit_C else 0)
        self.modes: NDArray[np.int8] | None = None     # moving steps only
        self.tie_tolerance = 1e-9 * self.F_s_ref
        self.fallbacks = 0
        self._state: dict[str, Any] = {}

    # ---- parameters

    def _physical(self, th: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        th = np.asarray(th, dtype=float)
        n = self.n
        k = self.k0 * np.exp(th[:n])
        if self.fit_sum_W:
            W = self.W0 * np.exp(th[n:2 * n])
        elif n == 1:
            W = np.array([self.F_s_ref])
        else:
            w = np.r_[self.W0[:-1] * np.exp(th[n:2 * n - 1]), self.W0[-1]]
            W = w * (self.F_s_ref / np.sum(w))
        C = self.C0 * math.exp(th[self.n_p - 1]) if self.fit_C else self.C0
        return k, W, float(C)

    def model(self, th: NDArray[np.float64]) -> GMS:
        k, W, C = self._physical(th)
        rho = float(np.sum(W)) / self.F_s_ref
        return GMS.from_elements(k, W, C, _scaled_static(self.static, rho) if self.fit_sum_W else self.static)

    def _coefficients(self, th: NDArray[np.float64]) -> dict[str, Any]:
        key = np.asarray(th, dtype=float).tobytes()
        if self._state.get("key") != key:
            k, W, C = self._physical(th)
            total = float(np.sum(W))
            rho = total / self.F_s_ref if self.fit_sum_W else 1.0
            level = self.A + rho * self.B
            decay = np.exp(-C * self.dt / level)
            dl = self.d * level
            self._state = {"key": key, "k": k, "alpha": W / total, "rho": rho, "C": C, "level": level,
                           "decay": decay, "dl": dl, "target": dl[:, None] * (W / total)[None, :],
                           "kv": k[None, :] * self.vdt[:, None]}
        return self._state

    # ---- pattern

    def set_pattern(self, modes: NDArray[np.int8]) -> None:
        """Fix the pattern: ``modes`` of every step, shape (len(t) - 1, N), as from :func:`simulate_pattern`."""
        self.modes = np.ascontiguousarray(np.asarray(modes)[self.idx], dtype=np.int8)
        for name in ("F", "a", "S", "exact"):
            self._state.pop(name, None)

    def _forces(self, c: dict[str, Any]) -> NDArray[np.float64]:
        """Element forces after each moving step for the current pattern, shape (m_moving, N)."""
        if "F" not in c:
            modes = self.modes
            stick, clamp, slip = modes == 1, modes == 2, modes == 3
            a = np.where(clamp, 0.0, np.where(slip, c["decay"][:, None], 1.0))
            bF = np.where(stick, c["kv"], 0.0) + (1.0 - a) * c["target"]
            c["a"] = a
            c["F"] = linear_recurrence(a, bF[:, :, None])[:, :, 0]
        return c["F"]

    def _pattern_of(self, c: dict[str, Any], F: NDArray[np.float64]) -> NDArray[np.int8]:
        """The kernel's branches given the element forces (module docstring)."""
        F_pre = np.vstack([np.zeros((1, self.n)), F[:-1]])
        d = self.d[:, None]
        target = d * c["target"]
        pre = d * F_pre >= target                      # already at (or past) the slip level: slip
        post = d * (F_pre + c["kv"]) >= target         # reaches it in this step: clamp
        trigger = (pre | post).astype(np.int32)
        before = np.cumsum(trigger, axis=0) - trigger  # triggers before step j ...
        before -= before[self.branch_start][self.branch_of]  # ... within its branch
        return np.where(before > 0, 3, np.where(trigger > 0, np.where(pre, 3, 2), 1)).astype(np.int8)

    def update_pattern(self, th: NDArray[np.float64]) -> int:
        """Make the pattern the exact kernel's at ``th``; returns the element-steps changed."""
        c = self._coefficients(th)
        if c.get("exact"):
            return 0
        old = self.modes
        if old is None:
            raise RuntimeError("set_pattern first")
        F = self._forces(c)
        for _ in range(self.MAX_PATTERN_PASSES):
            new = self._pattern_of(c, F)
            if np.array_equal(new, self.modes):
                break
            self.modes = new
            for name in ("F", "a", "S"):
                c.pop(name, None)
            F_old, F = F, self._forces(c)
            # Ties decided by rounding (a quantised record returns an element exactly to its
            # slip level) flip a step between stick and clamp without changing the forces.
            if np.max(np.abs(F - F_old)) <= self.tie_tolerance:
                break
        else:
            self.fallbacks += 1
            self.modes = np.ascontiguousarray(simulate_pattern(self.model(th), self.record.time,
                                                               self.record.position)[1][self.idx])
            for name in ("F", "a", "S"):
                c.pop(name, None)
        c["exact"] = True
        return int(np.sum(self.modes != old))

    # ---- outputs

    def _expand(self, y: NDArray[np.float64], rows: NDArray[np.intp] | None) -> NDArray[np.float64]:
        """Friction at the record's samples (``rows`` of them) from the per-moving-step values."""
        full = np.r_[0.0, np.where(self.last >= 0, np.r_[y, 0.0][self.last], 0.0) + self.visc]
        return full if rows is None else full[rows]

    def simulate(self, th: NDArray[np.float64], rows: NDArray[np.intp] | None = None) -> NDArray[np.float64]:
        """Friction [N] at every sample (or at ``rows``) for the current pattern."""
        c = self._coefficients(th)
        return self._expand(self._forces(c).sum(axis=1), rows)

    def jacobian(self, th: NDArray[np.float64], rows: NDArray[np.intp] | None = None
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Friction and its Jacobian in the free parameters, at every sample (or at ``rows``)."""
        c = self._coefficients(th)
        F = self._forces(c)
        if "S" not in c:
            slip = self.modes == 3
            a = c["a"]
            one_a = 1.0 - a
            F_pre = np.vstack([np.zeros((1, self.n)), F[:-1]])
            g = np.where(slip, F_pre - c["target"], 0.0) * (c["decay"] * self.dt / c["level"])[:, None]
            b = np.empty(F.shape + (4,))
            b[:, :, 0] = np.where(self.modes == 1, self.vdt[:, None], 0.0)
            b[:, :, 1] = one_a * c["dl"][:, None]
            b[:, :, 2] = one_a * (self.d * self.B)[:, None] * c["alpha"][None, :] \
                + g * (c["C"] * self.B / c["level"])[:, None]
            b[:, :, 3] = -g
            c["S"] = linear_recurrence(a, b)
        S = c["S"]
        # Gather the rows (state after the last moving step; zero before the first).
        steps = np.arange(self.m + 1) - 1 if rows is None else np.asarray(rows) - 1
        src = np.where(steps >= 0, self.last[np.maximum(steps, 0)], -1)
        valid = src >= 0
        Sr = np.zeros((len(steps),) + S.shape[1:])
        Sr[valid] = S[src[valid]]
        y = self._expand(F.sum(axis=1), rows)
        return y, self._chain(Sr, c["k"], c["alpha"], c["rho"], c["C"])

    def _chain(self, S: NDArray[np.float64], k: NDArray[np.float64], alpha: NDArray[np.float64], rho: float,
               C: float) -> NDArray[np.float64]:
        """Jacobian of the summed force in the free (log) parameters from the element sensitivities."""
        n, m = self.n, S.shape[0]
        J = np.zeros((m, self.n_p))
        J[:, :n] = S[:, :, 0] * k[None, :]
        if self.n_w:
            free = np.arange(self.n_w)
            # d alpha_i / d theta_j = alpha_i (delta_ij - alpha_j): alpha = w / sum w, w_j = w0_j exp(theta_j).
            dalpha = np.diag(alpha)[:, free] - np.outer(alpha, alpha[free])
            J[:, n:n + self.n_w] = S[:, :, 1] @ dalpha
            if self.fit_sum_W:
                J[:, n:n + self.n_w] += S[:, :, 2].sum(axis=1)[:, None] * (rho * alpha[free])[None, :]
        if self.fit_C:
            J[:, -1] = S[:, :, 3].sum(axis=1) * C
        return J


class _CasadiPatternModel(_PatternModel):
    """The same fixed-pattern recursion built in casadi (``mapaccum``) with its AD Jacobian.

    The reference the hand-derived sensitivities of :class:`_PatternModel` are tested
    against (tests/test_fit_gms.py); too slow for whole records (``O(m N^2)``, seconds
    per Jacobian on 60k samples).
    """

    def __init__(self, record: FrictionRecord, static: Any, k0: NDArray[np.float64], W0: NDArray[np.float64],
                 C0: float, fit_sum_W: bool, fit_C: bool) -> None:
        import casadi as ca

        super().__init__(record, static, k0, W0, C0, fit_sum_W, fit_C)
        n = self.n
        th = ca.SX.sym("th", self.n_p)
        F = ca.SX.sym("F", n)
        u = ca.SX.sym("u", 5 + 3 * n)
        k = self.k0 * ca.exp(th[:n])
        if fit_sum_W:
            W = self.W0 * ca.exp(th[n:2 * n])
        elif n == 1:
            W = ca.DM([self.F_s_ref])
        else:
            w = ca.vertcat(self.W0[:-1] * ca.exp(th[n:2 * n - 1]), self.W0[-1])
            W = w * (self.F_s_ref / ca.sum1(w))
        C = self.C0 * ca.exp(th[self.n_p - 1]) if fit_C else self.C0
        sum_W = ca.sum1(W)
        rho = sum_W / self.F_s_ref
        dx, d, A, B, dt = (u[i] for i in range(5))
        stick, clamp, slip = u[5:5 + n], u[5 + n:5 + 2 * n], u[5 + 2 * n:5 + 3 * n]
        level = A + rho * B
        target = d * level * W / sum_W
        decay = ca.exp(-C * dt / level)
        Fn = F + stick * (k * dx) + clamp * (target - F) + slip * ((target - F) * (1 - decay))
        step = ca.Function("gms_step", [F, th, u], [Fn, ca.sum1(Fn)])
        m = len(self.dt)  # moving steps only
        sim = step.mapaccum("gms_record", m)
        TH = ca.MX.sym("TH", self.n_p)
        U = ca.MX.sym("U", 5 + 3 * n, m)
        _, Y = sim(ca.DM.zeros(n), ca.repmat(TH, 1, m), U)
        self._fj = ca.Function("fj", [TH, U], [Y.T, ca.jacobian(Y.T, TH)])
        self._U: Any = None

    def set_pattern(self, modes: NDArray[np.int8]) -> None:
        import casadi as ca

        super().set_pattern(modes)
        masks = [(self.modes == c).T.astype(float) for c in (1, 2, 3)]
        self._U = ca.DM(np.vstack([self.vdt, self.d, self.A, self.B, self.dt, *masks]))

    def simulate(self, th: NDArray[np.float64], rows: NDArray[np.intp] | None = None) -> NDArray[np.float64]:
        return self.jacobian(th, rows)[0]

    def jacobian(self, th: NDArray[np.float64], rows: NDArray[np.intp] | None = None
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        y, J = self._fj(th, self._U)
        J = np.asarray(J)
        steps = np.arange(self.m + 1) - 1 if rows is None else np.asarray(rows) - 1
        src = np.where(steps >= 0, self.last[np.maximum(steps, 0)], -1)
        Jr = np.where((src >= 0)[:, None], J[np.maximum(src, 0)], 0.0)
        return self._expand(np.asarray(y).ravel(), rows), Jr


def default_weights(record: FrictionRecord, reversals: Reversals) -> NDArray[np.float64]:
    """Time-domain weights: 1, except where the record cannot be reproduced at its sampling rate.

    Left out (weight 0): the samples before the first reversal of a record that does not
    start at rest (unknown initial state), and, after a branch shorter than
    ``MIN_BRANCH_SAMPLES`` samples (the axis turned round faster than the sampling
    resolves, e.g. hunting after an abrupt stop), everything up to the next branch long
    enough for a virgin-curve estimate: the model, driven by the sampled position,
    cannot follow those sub-sample reversals and its element states stay off until a
    large motion wipes them out.

    Examples
    --------
    >>> from ident.data.dataset import Dataset
    >>> t = np.linspace(0, 2, 2001); x = 1e-5 * np.sin(np.pi * t)
    >>> rec = measured_friction(Dataset(time=t, position=x, force=0 * t), 0.0)
    >>> w = default_weights(rec, find_reversals(t, x)); float(w[:400].sum()), float(w[600:].min())
    (0.0, 1.0)
    """
    w = np.ones(record.n_samples)
    if not reversals.starts_at_rest and reversals.reversals:
        w[:reversals.reversals[0].index + 1] = 0.0
    branches = reversals.branches
    j = 0
    while j < len(branches):
        b = branches[j]
        if b.stop - b.start < MIN_BRANCH_SAMPLES and not b.from_rest:
            nxt = next((c for c in branches[j + 1:] if c.usable and c.stop - c.start >= MIN_BRANCH_SAMPLES), None)
            stop = nxt.start if nxt is not None else record.n_samples
            w[b.start:stop] = 0.0
            j = branches.index(nxt) if nxt is not None else len(branches)
        else:
            j += 1
    return w


def _cost(model: GMS, record: FrictionRecord, w: NDArray[np.float64]) -> float:
    F = model.simulate_displacement(record.time, record.position).force  # same numbers as simulate_pattern
    return float(np.sum(w * (F - record.friction) ** 2))


@dataclass(frozen=True)
class AttractionFit:
    """The attraction parameter from a 1-D search with the elements fixed.

    Attributes
    ----------
    C : float
        Estimate [N/s].
    identifiable : bool
        False when the cost hardly changes between C / 10 and 10 C (no Stribeck
        effect in the data: e.g. pre-sliding only, or a Coulomb static model).
    at_bound : bool
        True when the estimate is at a search bound.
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
        Elements and static part (its ``C`` is ignored).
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
    at_bound = best <= lo + 1e-3 or best >= hi - 1e-3
    return AttractionFit(10.0**best, bool(identifiable), bool(at_bound),
                         tuple((float(10.0**g), float(c)) for g, c in zip(grid, costs)))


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
    """

    model: GMS
    parameters: tuple[ParameterEstimate, ...]
    cost_start: float
    cost: float
    outer_iterations: int
    pattern_changes: tuple[int, ...]
    stderr_inflation: float
    evaluations: int = 0


def _autocorrelation_inflation(r: NDArray[np.float64], max_lag: int = 200) -> float:
    """``sqrt(1 + 2 sum rho_k)`` over the lags until the autocorrelation first drops below 0.

    Examples
    --------
    >>> round(_autocorrelation_inflation(np.repeat(np.random.default_rng(0).normal(size=5000), 4)), 2)
    2.0
    """
    r = r - r.mean()
    den = float(np.dot(r, r))
    if den <= 0 or len(r) < 4:
        return 1.0
    lags = min(max_lag, len(r) // 4)
    size = 1 << int(math.ceil(math.log2(2 * len(r))))
    spectrum = np.fft.rfft(r, size)
    rho = np.fft.irfft(spectrum * np.conj(spectrum), size)[1:lags] / den
    negative = np.flatnonzero(rho <= 0)
    total = float(np.sum(rho[:negative[0]] if len(negative) else rho))
    return math.sqrt(1.0 + 2.0 * total)


def refine_gms(
    model: GMS,
    record: FrictionRecord,
    weights: ArrayLike | None = None,
    fit_sum_W: bool = False,
    fit_C: bool = True,
    coarse_rows: int = COARSE_ROWS,
    progress: bool = False,
) -> Refinement:
    """Refine ``k_i``, ``W_i`` and ``C`` by time-domain least squares (module docstring).

    Two stages of the same bounded Gauss-Newton (scipy ``trf``) on the exact model: first
    on every ``q``-th residual (about ``coarse_rows`` of them; the model is still run at
    the full rate, only the rows of the least-squares problem are thinned), then on all
    residuals from there, so the solution is the full problem's; the coarse stage only
    makes the long way from the start cheap.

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
    progress : bool
        Print the cost after each stage to stderr.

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
    from scipy.optimize import least_squares

    w = np.ones(record.n_samples) if weights is None else np.asarray(weights, dtype=float)
    sw = np.sqrt(w)
    k0 = np.maximum(np.asarray(model.k, float), 1e-9 * max(model.k))
    W0 = np.maximum(np.asarray(model.W, float), 1e-9 * max(model.W))
    if fit_sum_W and isinstance(model.static, CoulombViscous):
        fit_sum_W = False
    pm = _PatternModel(record, model.static, k0, W0, model.C, fit_sum_W, fit_C)
    lim = math.log(REFINE_FACTOR)
    lower = np.full(pm.n_p, -lim)
    upper = np.full(pm.n_p, lim)
    if fit_C:
        lower[-1] = math.log(C_BOUNDS[0] / model.C)
        upper[-1] = math.log(C_BOUNDS[1] / model.C)
    th = np.zeros(pm.n_p)
    F, modes = simulate_pattern(pm.model(th), record.time, record.position)
    cost_start = float(np.sum(w * (F - record.friction) ** 2))
    pm.set_pattern(modes)
    _progress(progress, f"  refinement start: cost {cost_start:.6g} N^2")
    everything = np.flatnonzero(w > 0)
    q = max(1, len(everything) // max(int(coarse_rows), 1))
    stages = [("coarse", everything[::q], COARSE_FTOL, MAX_NFEV_COARSE)] if q > 1 else []
    stages.append(("full", everything, FULL_FTOL, MAX_NFEV_FULL))
    best_th = th
    changes: list[int] = []
    evaluations = 0
    for label, rows, ftol, max_nfev in stages:
        sw_r, target = sw[rows], record.friction[rows]
        start_modes = pm.modes.copy()

        def fun(p: NDArray[np.float64]) -> NDArray[np.float64]:
            pm.update_pattern(p)
            return sw_r * (pm.simulate(p, rows) - target)

        def jac(p: NDArray[np.float64]) -> NDArray[np.float64]:
            pm.update_pattern(p)
            return sw_r[:, None] * pm.jacobian(p, rows)[1]

        result = least_squares(fun, best_th, jac=jac, bounds=(lower, upper), method="trf", x_scale=1.0,
                               ftol=ftol, xtol=1e-10, gtol=1e-10, max_nfev=max_nfev)
        best_th = result.x.copy()
        evaluations += int(result.nfev)
        pm.update_pattern(best_th)
        changes.append(int(np.sum(pm.modes != start_modes)))
        _progress(progress, f"  refinement {label} ({len(rows)} rows): cost {2 * result.cost * len(everything) / len(rows):.6g} "
                            f"N^2, {result.nfev} evaluations, pattern changes {changes[-1]}")
    final = pm.model(best_th)
    cost = _cost(final, record, w)  # the exact kernel
    if not cost <= cost_start:  # pragma: no cover - the least-squares solver never increases the cost
        best_th, final, cost = th, pm.model(th), cost_start
    # Standard errors from the Jacobian at the solution (all rows).
    pm.update_pattern(best_th)
    sim, J = pm.jacobian(best_th)
    keep = w > 0
    r = (sim - record.friction)[keep] * sw[keep]
    Jw = J[keep] * sw[keep, None]
    cov, _cond = covariance_from_jacobian(Jw, r)
    inflation = _autocorrelation_inflation(r)
    params = _element_estimates(pm, best_th, None if cov is None else cov * inflation**2, fit_C, lower, upper)
    return Refinement(final, params, cost_start, cost, len(stages), tuple(changes), inflation, evaluations)


def _element_estimates(pm: _PatternModel, th: NDArray[np.float64], cov: NDArray[np.float64] | None, fit_C: bool,
                       lower: NDArray[np.float64], upper: NDArray[np.float64]) -> tuple[ParameterEstimate, ...]:
    """k_i, W_i, alpha_i, C with standard errors by the delta method (finite differences)."""
    n = pm.n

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
    var = None if cov is None else np.einsum("ij,jk,ik->i", G, cov, G)
    specs = {s.name: s for s in GMS_PARAMETERS}
    names = [f"k_{i + 1}" for i in range(n)] + [f"W_{i + 1}" for i in range(n)] + \
            [f"alpha_{i + 1}" for i in range(n)] + ["C"]
    at_bound = (th <= lower + 1e-6) | (th >= upper - 1e-6)
    out = []
    for i, name in enumerate(names):
        spec = specs[name.split("_")[0] if name != "C" else "C"]
        note = ""
        stderr = None if var is None or not (var[i] >= 0) else float(math.sqrt(var[i]))
        if name == "C" and not fit_C:
            stderr, note = None, "fixed: not identifiable from these data (no Stribeck effect)"
        elif name == "C" and fit_C and at_bound[-1]:
            stderr, note = None, "at its bound"
        if var is None and not note:
            note = "covariance not available"
        out.append(ParameterEstimate(name, float(base[i]), stderr, spec.unit, spec.description,
                                     fixed=(name == "C" and not fit_C), note=note))
    return tuple(out)


@dataclass(frozen=True)
class Validation:
    """Prediction quality of one model on one record.

    Attributes
    ----------
    label : str
        Which record (``fit record``, a file name).
    nrmse : float
        Normalised RMS error [-] (:func:`nrmse`).
    rmse : float
        RMS error [N].
    n_samples : int
        Samples compared.
    """

    label: str
    nrmse: float
    rmse: float
    n_samples: int

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"record": self.label, "nrmse": self.nrmse, "rmse": self.rmse, "n_samples": self.n_samples}


def predict_friction(model: Any, record: FrictionRecord) -> NDArray[np.float64]:
    """Friction predicted by a model along a record [N]: dynamic models driven by the
    measured displacement, static maps evaluated at the velocity estimate.

    Examples
    --------
    >>> t = np.linspace(0, 1, 11); x = 1e-3 * t
    >>> rec = FrictionRecord(t, x, 0 * t, np.full(11, 1e-3), 0.0, 0.0, 100.0)
    >>> predict_friction(Stribeck(), rec)[-1].round(3)
    np.float64(23.944)
    """
    if is_dynamic(model):
        return np.asarray(model.simulate_displacement(record.time, record.position).force)
    return np.asarray(model.force(record.velocity))


def validate_model(model: Any, record: FrictionRecord, label: str, weights: ArrayLike | None = None) -> Validation:
    """NRMSE and RMSE of a model's friction prediction on a record.

    Examples
    --------
    >>> t = np.linspace(0, 1, 11); x = 1e-3 * t
    >>> rec = FrictionRecord(t, x, Stribeck().force(np.full(11, 1e-3)), np.full(11, 1e-3), 0.0, 0.0, 100.0)
    >>> validate_model(Stribeck(), rec, "demo").rmse
    0.0
    """
    F = predict_friction(model, record)
    mask = None if weights is None else np.asarray(weights) > 0
    e = F - record.friction if mask is None else (F - record.friction)[mask]
    return Validation(label, nrmse(F, record.friction, mask), float(np.sqrt(np.mean(e**2))), int(len(e)))


@dataclass(frozen=True)
class GMSFit:
    """Everything :func:`fit_gms` found.

    Attributes
    ----------
    record : FrictionRecord
        The fit record.
    reversals : Reversals
        Turning points and branches.
    estimates : tuple of VirginEstimate
        Branch estimates (Stribeck-corrected).
    raw_estimates : tuple of VirginEstimate
        The naive Masing estimates (no correction), for comparison.
    pooled : PooledVirginCurve
        Pooled virgin curve with spread.
    selection : ElementSelection or None
        The N = 1.. fits when N was chosen automatically.
    knots : KnotsFit
        Knots-and-slopes fit with the chosen N.
    attraction : AttractionFit
        C of the knots stage.
    knots_model : GMS
        Stage 1: elements from the knots, C from the 1-D search.
    refinement : Refinement or None
        Stage 2 (None when refinement was switched off).
    weights : ndarray
        Time-domain weights used.
    validations : dict
        ``{"knots": [Validation...], "refined": [...]}`` on the fit record and held-out records.
    comparison : ComparisonTable or None
        GMS / LuGre / Dahl / static (from :mod:`ident.fitting.dynamic`).
    warnings : tuple of str
        What the user should know.
    """

    record: FrictionRecord
    reversals: Reversals
    estimates: tuple[VirginEstimate, ...]
    raw_estimates: tuple[VirginEstimate, ...]
    pooled: PooledVirginCurve
    selection: ElementSelection | None
    knots: KnotsFit
    attraction: AttractionFit
    knots_model: GMS
    refinement: Refinement | None
    weights: NDArray[np.float64] = field(repr=False)
    validations: dict[str, tuple[Validation, ...]] = field(default_factory=dict)
    comparison: Any = None
    held_out: tuple[FrictionRecord, ...] = field(default=(), repr=False)
    warnings: tuple[str, ...] = ()

    @property
    def model(self) -> GMS:
        """The identified GMS (refined when available)."""
        return self.refinement.model if self.refinement is not None else self.knots_model

    def parameters(self) -> tuple[ParameterEstimate, ...]:
        """k_i, W_i, alpha_i, C with standard errors where they can be had."""
        if self.refinement is not None:
            return self.refinement.parameters
        m = self.knots_model
        note = "knots fit only: no standard error"
        rows = [ParameterEstimate(f"k_{i + 1}", k, None, "N/m", "element stiffness", note=note)
                for i, k in enumerate(m.k)]
        rows += [ParameterEstimate(f"W_{i + 1}", w, None, "N", "element break-away force", note=note)
                 for i, w in enumerate(m.W)]
        rows += [ParameterEstimate(f"alpha_{i + 1}", a, None, "-", "element weight", note=note)
                 for i, a in enumerate(m.alpha)]
        rows.append(ParameterEstimate("C", m.C, None, "N/s", "attraction parameter", note=note))
        return tuple(rows)

    def report(self) -> str:
        """lmfit-style text report of both stages, the validation and the comparison."""
        from ident.fitting.results import parameter_table

        m = self.model
        lines = [f"GMS fit of {self.record.source or 'record'}: {self.record.n_samples} samples, mass "
                 f"{self.record.mass:g} kg, offset {self.record.offset:g} N, friction low-passed at "
                 f"{self.record.cutoff_hz:g} Hz",
                 self.reversals.report(),
                 f"virgin curve: {len(self.estimates)} branch estimates (Stribeck-corrected), top "
                 f"{self.pooled.top:.4g} N, pre-sliding range {self.pooled.u_saturation * 1e6:.3g} um, "
                 f"max spread {self.pooled.spread.max():.3g} N"]
        if self.selection is not None:
            lines.append(self.selection.report())
        lines.append(self.knots.report())
        lines.append(f"attraction C (elements fixed): {self.attraction.C:.4g} N/s"
                     + ("" if self.attraction.identifiable else "  [not identifiable: kept]")
                     + ("  [at its search bound]" if self.attraction.at_bound else ""))
        if self.refinement is not None:
            r = self.refinement
            lines.append(f"time-domain refinement: cost {r.cost_start:.5g} -> {r.cost:.5g} N^2 in {r.evaluations} "
                         f"evaluations over {r.outer_iterations} stage(s) (pattern changes {list(r.pattern_changes)}); "
                         f"standard errors x "
                         f"{r.stderr_inflation:.2f} for residual autocorrelation")
        lines.append(f"[[GMS parameters]] N = {m.n_elements}, sum W = {sum(m.W):.5g} N")
        lines.append(parameter_table(self.parameters()))
        lines.append("[[validation]] NRMSE of the friction prediction (driven by the measured displacement)")
        for stage, rows in self.validations.items():
            for v in rows:
                lines.append(f"  {stage:<8} {v.label:<28} NRMSE {100 * v.nrmse:7.3f} %   RMSE {v.rmse:.4g} N")
        if self.comparison is not None:
            lines.append(self.comparison.report())
        for w in self.warnings:
            lines.append(f"warning: {w}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Fit summary (JSON-ready): the model file's ``fit`` section."""
        out: dict[str, Any] = {
            "method": "Masing virgin-curve estimates -> knots-and-slopes NLP (casadi/ipopt) -> C by 1-D search "
                      "-> time-domain least squares (exact forward sensitivities of the kernel's switching pattern, "
                      "re-read at every evaluation; trf on thinned then all rows)",
            "source": self.record.source, "n_samples": self.record.n_samples,
            "mass": self.record.mass, "offset": self.record.offset, "cutoff_hz": self.record.cutoff_hz,
            "reversals": len(self.reversals.reversals), "branches_used": len(self.estimates),
            "virgin_curve": self.pooled.to_dict(),
            "knots_fit": self.knots.to_dict(),
            "knots_stage": {"C": self.knots_model.C, "C_identifiable": self.attraction.identifiable,
                            "k": list(self.knots_model.k), "W": list(self.knots_model.W)},
            "validation": {stage: [v.to_dict() for v in rows] for stage, rows in self.validations.items()},
            "warnings": list(self.warnings),
        }
        fit_v = self.validations.get("refined" if self.refinement is not None else "knots", ())
        if fit_v:
            out["rmse"] = fit_v[0].rmse
            out["nrmse"] = fit_v[0].nrmse
        if self.selection is not None:
            out["element_selection"] = self.selection.to_dict()
        if self.refinement is not None:
            r = self.refinement
            out["refinement"] = {"cost_start": r.cost_start, "cost": r.cost, "outer_iterations": r.outer_iterations,
                                 "evaluations": r.evaluations,
                                 "pattern_changes": list(r.pattern_changes), "stderr_inflation": r.stderr_inflation}
        if self.comparison is not None:
            out["comparison"] = self.comparison.to_dict()
        return out

    def model_document(self, plant: dict[str, float] | None = None) -> dict[str, Any]:
        """The model-file dictionary (DESIGN.md contract) of the identified GMS."""
        from ident.modelfile import model_to_dict

        params = {p.name: p for p in self.parameters()}
        n = self.model.n_elements
        stderr: dict[str, Any] = {
            "k": [params[f"k_{i + 1}"].stderr for i in range(n)],
            "W": [params[f"W_{i + 1}"].stderr for i in range(n)],
            "alpha": [params[f"alpha_{i + 1}"].stderr for i in range(n)],
            "C": params["C"].stderr,
        }
        return model_to_dict(self.model, plant=plant, stderr=stderr, fit=self.to_dict())

    def plot(self, ax: Any = None) -> Any:
        """Virgin curve with the knots (on ``ax``), or the full figure when ``ax`` is None."""
        from ident.report import gms_plots

        if ax is not None:
            return gms_plots.plot_virgin_curve(self.pooled, knots=self.knots, ax=ax, model=self.model)
        return gms_plots.plot_gms_fit(self)


def _check_elements_arg(elements: int | str) -> int | None:
    if elements == "auto":
        return None
    try:
        n = int(elements)
    except (TypeError, ValueError):
        n = None
    from ident.fitting.virgin import MAX_ELEMENTS

    if n is None or isinstance(elements, bool) or str(elements).strip() != str(n) or not 1 <= n <= MAX_ELEMENTS:
        raise InputError(f"The 'elements' parameter must be an int in [1, {MAX_ELEMENTS}] or 'auto'. "
                         f"Got {elements!r} instead.")
    return n


def fit_gms(
    record: FrictionRecord,
    static: Any,
    elements: int | str = "auto",
    refine: bool = True,
    fit_sum_W: bool = False,
    held_out: Sequence[tuple[str, FrictionRecord]] = (),
    compare: bool = True,
    max_elements: int = AUTO_MAX_ELEMENTS,
    hysteresis: float | None = None,
    min_excursion: float | None = None,
    progress: bool = False,
) -> GMSFit:
    """Identify a GMS from a record (module docstring), validate it, compare with LuGre/Dahl/static.

    Parameters
    ----------
    record : FrictionRecord
        From :func:`measured_friction`.
    static : static map
        The static model (its ``F_s`` sets ``sum W``, its ``s(v)`` the slip levels).
    elements : int or "auto"
        Number of elements, or ``auto`` (knee of the residual curve).
    refine : bool
        Run the time-domain refinement (stage 2).
    fit_sum_W : bool
        Let the refinement move ``sum W`` (and so ``F_s``) away from the static model.
    held_out : sequence of (label, FrictionRecord)
        Records for validation only.
    compare : bool
        Fit LuGre and Dahl and build the comparison table.
    max_elements : int
        Largest N tried by ``auto``.
    hysteresis, min_excursion : float, optional
        Reversal detection settings [m] (:func:`~ident.fitting.reversals.find_reversals`).
    progress : bool
        Print progress to stderr.

    Returns
    -------
    GMSFit

    Raises
    ------
    InputError
        No reversals, no pre-sliding range, more elements than the data support, bad
        ``elements``.
    FitError
        A fit failed to converge.

    Examples
    --------
    >>> from ident.data.generators import generate_presliding
    >>> exp = generate_presliding(seed=1, amplitudes=(25e-6, 8e-6, 3e-6), frequency=0.5, gross_amplitude=0.0)
    >>> rec = measured_friction(exp.dataset, mass=20.0)
    >>> fit = fit_gms(rec, Stribeck(), elements=4, compare=False)
    >>> bool(fit.validations["refined"][0].nrmse < 0.01), fit.model.n_elements
    (True, 4)
    """
    n_fixed = _check_elements_arg(elements)
    warnings: list[str] = []
    _progress(progress, f"fit-gms: {record.n_samples} samples of {record.source or 'record'}")
    reversals = find_reversals(record.time, record.position, hysteresis, min_excursion)
    if not reversals.reversals:
        raise InputError(f"{record.source or 'record'}: no velocity reversals found (hysteresis "
                         f"{reversals.hysteresis * 1e6:.3g} um); expected a pre-sliding record with reversals "
                         f"(e.g. `ident generate presliding`)")
    raw = virgin_curve_estimates(record.position, record.friction, reversals)
    estimates = virgin_curve_estimates(record.position, record.friction, reversals, static=static,
                                       velocity=record.velocity)
    if not estimates:
        raise InputError(f"{record.source or 'record'}: {len(reversals.reversals)} reversal(s) but no branch longer "
                         f"than {reversals.min_excursion * 1e6:.3g} um; expected pre-sliding excursions")
    where = record.source or "record"
    try:
        pooled = pool_virgin_curves(estimates, reversals.resolution)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    sum_W = float(np.asarray(static.kernel_params())[1])
    if abs(pooled.top - sum_W) > 0.05 * sum_W:
        warnings.append(f"the virgin curve's plateau ({pooled.top:.4g} N) differs from the static model's F_s "
                        f"({sum_W:.4g} N) by {100 * (pooled.top / sum_W - 1):+.1f} %: check the static model, mass "
                        f"and offset")
    selection = None
    if n_fixed is None:
        _progress(progress, "  choosing the number of elements (knots fits N = 1..)")
        selection = select_elements(pooled, max_elements=max_elements, sum_W=sum_W, progress=progress)
        knots = selection.best
    else:
        try:
            knots = fit_knots(pooled, n_fixed, sum_W=sum_W)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    _progress(progress, knots.report())
    close = [j for j in range(knots.n_elements - 1) if knots.knots[j + 1] < knots.knots[j] * 1.05]
    tiny = [j + 1 for j, a in enumerate(knots.alpha) if a < 1e-3]
    if close or tiny:
        warnings.append(f"{knots.n_elements} elements are more than the virgin curve resolves (coincident knots or "
                        f"elements of negligible weight: {sorted(set([j + 1 for j in close] + tiny))}); fewer "
                        f"elements or 'auto' is advised")
    weights = default_weights(record, reversals)
    if weights.min() == 0.0:
        left = record.time[weights == 0.0]
        warnings.append(f"{len(left)} samples ({left[0]:.3f}..{left[-1]:.3f} s) left out of the time-domain fit: "
                        f"reversals faster than the sampling resolves, or an unknown initial state")
    start = GMS.from_elements(knots.k, np.asarray(knots.W), 2000.0, static)
    _progress(progress, "  attraction C by 1-D search (elements fixed)")
    attraction = fit_attraction(start, record, weights)
    knots_model = replace(start, C=attraction.C)
    if not attraction.identifiable:
        knots_model = replace(start, C=GMS_PARAMETERS[3].default)
        warnings.append("C is not identifiable from these data (no Stribeck effect: pre-sliding only or a Coulomb "
                        f"static model); kept at {knots_model.C:g} N/s")
    elif attraction.at_bound:
        warnings.append(f"C is at its search bound ({attraction.C:.3g} N/s)")
    refinement = None
    if refine:
        _progress(progress, "  time-domain refinement of k, W, C")
        refinement = refine_gms(knots_model, record, weights, fit_sum_W=fit_sum_W, fit_C=attraction.identifiable,
                                progress=progress)
        C_row = next(p for p in refinement.parameters if p.name == "C")
        if C_row.note == "at its bound":
            warnings.append(f"the refined C is at its bound ({C_row.value:.3g} N/s)")
    stages: dict[str, GMS] = {"knots": knots_model}
    if refinement is not None:
        stages["refined"] = refinement.model
    validations: dict[str, tuple[Validation, ...]] = {}
    for stage, m in stages.items():
        rows = [validate_model(m, record, "fit record", weights)]
        rows += [validate_model(m, rec, label) for label, rec in held_out]
        validations[stage] = tuple(rows)
    comparison = None
    if compare:
        from ident.fitting.dynamic import compare_models

        _progress(progress, "  LuGre and Dahl fits for the comparison")
        comparison = compare_models(stages.get("refined", knots_model), static, record, weights, held_out,
                                    sigma_0_start=float(knots.slopes[0]), progress=progress)
    return GMSFit(record, reversals, estimates, raw, pooled, selection, knots, attraction, knots_model, refinement,
                  weights, validations, comparison, tuple(rec for _, rec in held_out), tuple(warnings))
