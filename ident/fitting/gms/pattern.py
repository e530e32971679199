"""The GMS recursion with its switching pattern fixed: friction and exact Jacobian in a few passes.

With the branch of every element at every step fixed, the record is a linear recursion in
the element forces, ``F+ = a F + b``; its forward sensitivities obey the same recursion
(:class:`PatternModel`), and :func:`linear_recurrence` runs many such recursions at once.
:mod:`ident.fitting.gms.refinement` says why the time-domain fit is built on it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.fitting.gms.prediction import simulate_pattern, step_levels
from ident.fitting.gms.record import FrictionRecord
from ident.models.dynamic import GMS
from ident.models.static import AsymmetricStribeck, Stribeck, side_parameters


def _static_arrays(static: Any, v: NDArray[np.float64]) -> dict[str, Any]:
    F_c, F_s, v_s, delta, sigma_2 = side_parameters(static, v)
    F_s_ref = float(static.kernel_params()[1])
    return {"F_c": F_c, "F_s": F_s, "E": np.exp(-np.abs(v / v_s) ** delta), "visc": sigma_2 * v, "F_s_ref": F_s_ref}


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
    if c == 1:
        return _scan(a, b[:, :, 0])[:, :, None]
    # Channel-major columns (one factor column per element and channel): no broadcast in the scan.
    wide = np.empty((m, c, n))
    wide[:] = a[:, None, :]
    x = _scan(wide.reshape(m, c * n), np.ascontiguousarray(b.transpose(0, 2, 1)).reshape(m, c * n))
    return x.reshape(m, c, n).transpose(0, 2, 1)


def _scan(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`linear_recurrence` of ``k`` columns, ``a`` and ``b`` of shape (m, k).

    The same operations in the same order as the blocked scan of the docstring there, in
    two buffers that become the running products and the states in place (no temporaries
    of the record's size).
    """
    m, k = b.shape
    P, X = _scan_buffers(m, k)
    P[:m] = a
    X[:m] = b
    return _scan_in_place(P, X, m)


def _scan_buffers(m: int, k: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Factor and input buffers of :func:`_scan_in_place` for ``m`` steps of ``k`` columns (padding set)."""
    size = max(1, math.ceil(math.sqrt(m)))
    rows = -(-m // size) * size
    P = np.empty((rows, k))
    P[m:] = 1.0
    X = np.empty((rows, k))
    X[m:] = 0.0
    return P, X


def _scan_in_place(P: NDArray[np.float64], X: NDArray[np.float64], m: int) -> NDArray[np.float64]:
    """:func:`_scan` on buffers from :func:`_scan_buffers` holding the factors and inputs (both overwritten)."""
    k = P.shape[1]
    size = max(1, math.ceil(math.sqrt(m)))
    nb = P.shape[0] // size
    P = P.reshape(nb, size, k)  # the factors, turned into their running products within a block
    X = X.reshape(nb, size, k)  # the inputs, turned into the states within a block
    tmp = np.zeros((nb, k))     # a_0 times the zero state first
    np.multiply(P[:, 0], tmp, out=tmp)
    np.add(tmp, X[:, 0], out=X[:, 0])
    for j in range(1, size):
        np.multiply(P[:, j], X[:, j - 1], out=tmp)
        np.add(tmp, X[:, j], out=X[:, j])
        np.multiply(P[:, j - 1], P[:, j], out=P[:, j])
    carry = np.zeros((nb, k))
    last_p, last_x = P[:, -1], X[:, -1]
    for blk in range(nb - 1):
        np.multiply(last_p[blk], carry[blk], out=carry[blk + 1])
        np.add(carry[blk + 1], last_x[blk], out=carry[blk + 1])
    P *= carry[:, None]
    X += P
    return X.reshape(nb * size, k)[:m]



def _step_factors(out: NDArray[np.float64], modes: NDArray[np.int8], decay: NDArray[np.float64]) -> None:
    """The element forces' recursion factor of each step into ``out`` (shape of ``modes``): 1 where an
    element sticks (mode 1), 0 where it is clamped at its slip level (2), the step's ``decay`` where
    it slips (3)."""
    out[:] = 1.0
    np.copyto(out, decay[:, None], where=modes == 3)
    np.copyto(out, 0.0, where=modes == 2)


class PatternModel:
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
        self.branch_length = np.diff(np.r_[self.branch_start, len(v)])
        # Free parameters: log k (n), log W (n, or n - 1 with sum W fixed), log C (if fitted).
        self.n_w = n if fit_sum_W else n - 1
        self.n_p = n + self.n_w + (1 if fit_C else 0)
        self.modes: NDArray[np.int8] | None = None     # moving steps only
        self.tie_tolerance = 1e-9 * self.F_s_ref
        self.fallbacks = 0
        self._state: dict[str, Any] = {}
        self._levels: tuple[tuple[float, ...], list[float]] | None = None  # (static parameters, s(v) per step)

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

    @property
    def pattern(self) -> NDArray[np.int8]:
        """The fixed pattern of the moving steps (RuntimeError before :meth:`set_pattern`)."""
        if self.modes is None:
            raise RuntimeError("set_pattern first")
        return self.modes

    def set_pattern(self, modes: NDArray[np.int8]) -> None:
        """Fix the pattern: ``modes`` of every step, shape (len(t) - 1, N), as from :func:`simulate_pattern`."""
        self.modes = np.ascontiguousarray(np.asarray(modes)[self.idx], dtype=np.int8)
        for name in ("F", "S", "exact"):
            self._state.pop(name, None)

    def _forces(self, c: dict[str, Any]) -> NDArray[np.float64]:
        """Element forces after each moving step for the current pattern, shape (m_moving, N)."""
        if "F" not in c:
            # Written straight into the scan's buffers: a = 1 (stick), 0 (clamp), decay (slip);
            # b = kv (stick) + (1 - a) target.
            modes = self.pattern
            m, n = modes.shape
            P, X = _scan_buffers(m, n)
            a, b = P[:m], X[:m]
            _step_factors(a, modes, c["decay"])
            np.subtract(1.0, a, out=b)
            b *= c["target"]
            np.add(b, c["kv"], out=b, where=modes == 1)
            c["F"] = _scan_in_place(P, X, m)
        return c["F"]

    def _pattern_of(self, c: dict[str, Any], F: NDArray[np.float64]) -> NDArray[np.int8]:
        """The kernel's branches given the element forces (module docstring)."""
        d = self.d[:, None]
        if "d_target" not in c:
            c["d_target"] = d * c["target"]
        target = c["d_target"]
        F_pre = np.empty_like(F)
        F_pre[0] = 0.0
        F_pre[1:] = F[:-1]
        work = np.multiply(d, F_pre)
        pre = work >= target                           # already at (or past) the slip level: slip
        np.add(F_pre, c["kv"], out=work)
        work *= d
        trigger = work >= target                       # reaches it in this step: clamp ...
        trigger |= pre                                 # ... or slips
        before = np.cumsum(trigger, axis=0, dtype=np.int32)
        before -= trigger                              # triggers before step j ...
        before -= np.repeat(before[self.branch_start], self.branch_length, axis=0)  # ... within its branch
        modes = trigger.astype(np.int8)
        modes += pre
        modes += 1                                     # 1 stick, 2 clamp, 3 slip at the trigger
        modes[before > 0] = 3                          # slips after its branch's trigger
        return modes

    def update_pattern(self, th: NDArray[np.float64]) -> int:
        """Make the pattern the exact kernel's at ``th``; returns the element-steps changed."""
        c = self._coefficients(th)
        if c.get("exact"):
            return 0
        old = current = self.pattern
        F = self._forces(c)
        for _ in range(self.MAX_PATTERN_PASSES):
            new = self._pattern_of(c, F)
            if np.array_equal(new, current):
                break
            self.modes = current = new
            for name in ("F", "S"):
                c.pop(name, None)
            F_old, F = F, self._forces(c)
            # Ties decided by rounding (a quantised record returns an element exactly to its
            # slip level) flip a step between stick and clamp without changing the forces.
            if np.max(np.abs(F - F_old)) <= self.tie_tolerance:
                break
        else:
            self.fallbacks += 1
            self.modes = np.ascontiguousarray(self.exact_pattern(th)[1][self.idx])
            for name in ("F", "S"):
                c.pop(name, None)
        c["exact"] = True
        return int(np.sum(self.modes != old))

    def exact_pattern(self, th: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
        """:func:`simulate_pattern` of the model at ``th`` along the record (friction, modes of every step).

        The Stribeck levels of the steps are kept for the next call with the same static part.
        """
        model = self.model(th)
        key = tuple(model.kernel()[1][:10])  # the static block of the kernel's parameters
        if self._levels is None or self._levels[0] != key:
            t, x = self.record.time, self.record.position
            self._levels = (key, step_levels(model, (np.diff(x) / np.diff(t)).tolist()))
        return simulate_pattern(model, self.record.time, self.record.position, self._levels[1])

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
            modes = self.pattern
            m, n = F.shape
            # Channel-major (step, channel, element), written straight into the scan's buffers:
            # the four recursions share the factor a (as in _forces).
            P, X = _scan_buffers(m, 4 * n)
            wide, b = P[:m].reshape(m, 4, n), X[:m].reshape(m, 4, n)
            a = wide[:, 0]
            _step_factors(a, modes, c["decay"])
            wide[:, 1:] = a[:, None, :]
            one_a = 1.0 - a
            F_pre = np.vstack([np.zeros((1, self.n)), F[:-1]])
            g = np.where(modes == 3, F_pre - c["target"], 0.0) * (c["decay"] * self.dt / c["level"])[:, None]
            b[:, 0] = np.where(modes == 1, self.vdt[:, None], 0.0)
            np.multiply(one_a, c["dl"][:, None], out=b[:, 1])
            np.multiply(one_a, (self.d * self.B)[:, None], out=b[:, 2])
            b[:, 2] *= c["alpha"][None, :]
            b[:, 2] += g * (c["C"] * self.B / c["level"])[:, None]
            np.negative(g, out=b[:, 3])
            c["S"] = _scan_in_place(P, X, m).reshape(m, 4, n)
        S = c["S"]
        # Gather the rows (state after the last moving step; zero before the first).
        steps = np.arange(self.m + 1) - 1 if rows is None else np.asarray(rows) - 1
        src = np.where(steps >= 0, self.last[np.maximum(steps, 0)], -1)
        Sr = np.take(S, np.maximum(src, 0), axis=0)
        Sr[src < 0] = 0.0
        y = self._expand(F.sum(axis=1), rows)
        return y, self._chain(Sr, c["k"], c["alpha"], c["rho"], c["C"])

    def _chain(self, S: NDArray[np.float64], k: NDArray[np.float64], alpha: NDArray[np.float64], rho: float,
               C: float) -> NDArray[np.float64]:
        """Jacobian of the summed force in the free (log) parameters from the element sensitivities
        ``S`` of shape (rows, 4, N): to k, alpha, rho and C."""
        n, m = self.n, S.shape[0]
        J = np.zeros((m, self.n_p))
        J[:, :n] = S[:, 0] * k[None, :]
        if self.n_w:
            free = np.arange(self.n_w)
            # d alpha_i / d theta_j = alpha_i (delta_ij - alpha_j): alpha = w / sum w, w_j = w0_j exp(theta_j).
            dalpha = np.diag(alpha)[:, free] - np.outer(alpha, alpha[free])
            J[:, n:n + self.n_w] = np.ascontiguousarray(S[:, 1]) @ dalpha
            if self.fit_sum_W:
                J[:, n:n + self.n_w] += S[:, 2].sum(axis=1)[:, None] * (rho * alpha[free])[None, :]
        if self.fit_C:
            J[:, -1] = S[:, 3].sum(axis=1) * C
        return J

