"""Step kernels of the friction models: the numerics of the simulation hot path.

Every model is a flat parameter list ``p`` and a flat state list ``st``; a kernel
advances the state over ``dt`` at constant velocity ``v`` and returns the friction force
at the end of the step. Kernels use scalars and lists only (no allocation, no numpy
calls), so the same code is the plain-Python reference of the closed-loop engine and
has the shape a compiled backend needs.

Integration is exact for constant ``v`` over the step: elastic elements integrate
``k v dt``; the first-order relaxations (GMS slip, LuGre, Dahl) use the exponential
(or power-law) solution, so the stiff contact needs no tiny steps for stability.

Parameter layout (``S`` is the 10-value static block: F_c, F_s, v_s, delta, sigma_2 of
the positive then of the negative direction):

==============  =====================================  ===============================
kind            p                                      st
==============  =====================================  ===============================
STATIC          S                                      (empty)
DAHL            S, sigma_0, delta_d                    F_d
LUGRE           S, sigma_0, sigma_1                    z
MAXWELL_SLIP    S, N, k_1..k_N, W_1..W_N               F_1..F_N
GMS             S, C, N, k_1..k_N, alpha_1..alpha_N    dir, F_1..F_N, slip_1..slip_N
BRISTLE         S, N, sigma_0, delta_s                 strain_1..strain_N
POSITION        S, kind, P, Q, form, M, p_inner, g     x, st_inner
==============  =====================================  ===============================

``POSITION`` adds a position-dependent force ``g(x)`` to another kernel (``p_inner`` of
length ``P``, ``st_inner`` of length ``Q``, ``S`` the inner model's static block); the
state integrates the position ``x += v dt``. ``g`` is periodic (form 0:
``w_1..w_M, A_1..A_M, phi_1..phi_M``, ``g = sum A_j sin(w_j x + phi_j)``) or a
tabulated cubic spline (form 1: knots ``x_1..x_M`` then the coefficients ``c0, c1, c2,
c3`` of the cubic starting at each knot, ``M`` values each; held at the end values
outside the knots).

Kind numbers and sizes are those of :mod:`ident.kernels.layout` (the one table).
"""

from __future__ import annotations

from math import exp, fmod, sin

from ident.kernels.layout import FRICTION, POSITION_HEADER, state_size

STATIC, DAHL, LUGRE, MAXWELL_SLIP, GMS, BRISTLE, POSITION = (
    FRICTION[name].kind for name in ("static", "dahl", "lugre", "maxwell-slip", "gms", "bristle", "position")
)
KIND_NAMES = {layout.kind: name for name, layout in FRICTION.items()}


def stribeck_level(p: list[float], v: float) -> float:
    """Signed Stribeck part ``s(v)`` [N] from the static block of ``p``; 0 at ``v = 0``.

    Examples
    --------
    >>> p = [20.0, 25.0, 2e-3, 2.0, 50.0] * 2
    >>> round(stribeck_level(p, 2e-3), 3), stribeck_level(p, 0.0)
    (21.839, 0.0)
    """
    if v > 0.0:
        F_c, F_s, v_s, delta = p[0], p[1], p[2], p[3]
        return F_c + (F_s - F_c) * exp(-stribeck_power(v / v_s, delta))
    if v < 0.0:
        F_c, F_s, v_s, delta = p[5], p[6], p[7], p[8]
        return -(F_c + (F_s - F_c) * exp(-stribeck_power(-v / v_s, delta)))
    return 0.0


def stribeck_power(u: float, delta: float) -> float:
    """``u ** delta`` of the Stribeck curve; ``u * u`` for the common Gaussian shape.

    The product is correctly rounded and faster than ``pow``; the compiled kernel does the
    same, so for ``delta`` 1 and 2 both backends give identical powers (other exponents: the
    compiled kernel's own ``pow``, within a few ulp of this one near 2, a few tens of ulp for
    others).
    """
    if delta == 2.0:
        return u * u
    return u if delta == 1.0 else u**delta


def viscous(p: list[float], v: float) -> float:
    """Viscous force ``sigma_2 v`` [N] with the coefficient of the direction of ``v``."""
    return p[4] * v if v >= 0.0 else p[9] * v


def static_step(p: list[float], st: list[float], v: float, dt: float) -> float:
    """Steady-state map (no state)."""
    return stribeck_level(p, v) + viscous(p, v)


def dahl_step(p: list[float], st: list[float], v: float, dt: float) -> float:
    """Dahl: ``dF/dx = sigma_0 |u|^delta_d sgn(u)``, ``u = 1 - F sgn(v) / F_c``.

    The limit force is the Coulomb level of the direction of motion. Along the path
    ``|u|`` decays as ``du/d|x| = -(sigma_0 / F_c) |u|^delta_d``, solved exactly.
    """
    F = st[0]
    if v == 0.0:
        return F
    sigma_0, delta_d = p[10], p[11]
    F_c = p[0] if v > 0.0 else p[5]
    d = 1.0 if v > 0.0 else -1.0
    u = 1.0 - F * d / F_c
    r = sigma_0 / F_c * abs(v) * dt
    au = abs(u)
    if delta_d == 1.0:
        au = au * exp(-r)
    elif delta_d < 1.0:
        base = au ** (1.0 - delta_d) - (1.0 - delta_d) * r
        au = base ** (1.0 / (1.0 - delta_d)) if base > 0.0 else 0.0
    elif au > 0.0:
        au = (au ** (1.0 - delta_d) + (delta_d - 1.0) * r) ** (1.0 / (1.0 - delta_d))
    u = au if u >= 0.0 else -au
    F = d * F_c * (1.0 - u)
    st[0] = F
    return F + viscous(p, v)


def lugre_step(p: list[float], st: list[float], v: float, dt: float) -> float:
    """LuGre: ``dz/dt = v - sigma_0 |v| z / |s(v)|``, ``F = sigma_0 z + sigma_1 dz/dt + sigma_2 v``."""
    z = st[0]
    sigma_0, sigma_1 = p[10], p[11]
    if v == 0.0:
        return sigma_0 * z
    s = stribeck_level(p, v)
    a = sigma_0 * abs(v) / abs(s)
    z_ss = s / sigma_0
    z = z_ss + (z - z_ss) * exp(-a * dt)
    st[0] = z
    return sigma_0 * z + sigma_1 * (v - a * z) + viscous(p, v)


def maxwell_slip_step(p: list[float], st: list[float], v: float, dt: float) -> float:
    """Rate-independent Maxwell-slip: elastic-plastic elements ``|F_i| <= W_i``."""
    n = int(p[10])
    dx = v * dt
    total = 0.0
    for i in range(n):
        F = st[i] + p[11 + i] * dx
        W = p[11 + n + i]
        if F > W:
            F = W
        elif F < -W:
            F = -W
        st[i] = F
        total += F
    return total + viscous(p, v)


def gms_step(p: list[float], st: list[float], v: float, dt: float) -> float:
    """Generalized Maxwell-Slip, force-state form (Al-Bender et al. 2005).

    Stick: ``dF_i/dt = k_i v``; slip: ``dF_i/dt = sgn(v) C (alpha_i - F_i / s(v))``.
    An element slips once ``F_i`` reaches ``alpha_i s(v)`` in the direction of motion and
    sticks again at the next velocity reversal.
    """
    n = int(p[11])
    total = 0.0
    if v == 0.0:
        for i in range(n):
            total += st[1 + i]
        return total
    d = 1.0 if v > 0.0 else -1.0
    if d != st[0]:
        # A reversal (or the first motion): every element sticks.
        st[0] = d
        for i in range(n):
            st[1 + n + i] = 0.0
    s = stribeck_level(p, v)
    decay = exp(-p[10] * dt / abs(s))
    for i in range(n):
        F = st[1 + i]
        target = p[12 + n + i] * s
        if st[1 + n + i] == 0.0 and d * F < d * target:
            # Stick: elastic until F_i reaches the slip level; at constant v the element
            # then stays at alpha_i s(v), so clamping at the crossing is exact.
            F += p[12 + i] * v * dt
            if d * F >= d * target:
                F = target
                st[1 + n + i] = 1.0
        else:
            # Slip, or a sticking element already at/beyond alpha_i s(v) at the start of
            # the step (s(v) dropped with a rise in speed): it slips and relaxes, no jump.
            st[1 + n + i] = 1.0
            F = target + (F - target) * decay
        st[1 + i] = F
        total += F
    return total + viscous(p, v)


def bristle_step(p: list[float], st: list[float], v: float, dt: float) -> float:
    """Bristle model (Haessig and Friedland 1991): ``N`` bonds of stiffness ``sigma_0``.

    Bristle i carries ``sigma_0 * strain_i``; the strain follows the displacement until
    ``|strain_i|`` reaches ``delta_s``, where the bond snaps and re-forms at zero strain,
    so the strain after a step is the exact remainder ``fmod(strain_i + v dt, delta_s)``
    (``fmod`` is exact in IEEE arithmetic: both backends give the same bits).
    """
    n = int(p[10])
    sigma_0, delta_s = p[11], p[12]
    dx = v * dt
    total = 0.0
    for i in range(n):
        s = st[i] + dx
        if abs(s) >= delta_s:
            s = fmod(s, delta_s)
        st[i] = s
        total += s
    return sigma_0 * total + viscous(p, v)


def position_force_value(p: list[float], at: int, form: int, m: int, x: float) -> float:
    """Position force ``g(x)`` [N] of the block of ``p`` starting at ``at`` (form 0 or 1, ``m`` entries).

    Examples
    --------
    >>> round(position_force_value([0.0, 1.0, 2.0, 0.5], 1, 0, 1, 0.25), 12)  # 2 sin(x + 0.5)
    1.363277520047
    >>> position_force_value([0.0, 1.0, 3.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0, 1, 2, 9.0)  # held at the end
    5.0
    """
    if form == 0:
        total = 0.0
        for j in range(m):
            total += p[at + m + j] * sin(p[at + j] * x + p[at + 2 * m + j])
        return total
    if x <= p[at]:
        return p[at + m]
    if x >= p[at + m - 1]:
        return p[at + 2 * m - 1]
    lo, hi = 0, m - 1  # p[at + lo] <= x < p[at + hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if p[at + mid] <= x:
            lo = mid
        else:
            hi = mid
    d = x - p[at + lo]
    return ((p[at + 4 * m + lo] * d + p[at + 3 * m + lo]) * d + p[at + 2 * m + lo]) * d + p[at + m + lo]


def position_step(p: list[float], st: list[float], v: float, dt: float) -> float:
    """Friction of the inner kernel plus the position force ``g(x)`` at the position after the step.

    The position integrates ``x += v dt``, the plant's own update in the closed loop, so
    it stays the plant position bit for bit when it starts there.
    """
    x = st[0] + v * dt
    st[0] = x
    n_p, n_s = int(p[11]), int(p[12])
    inner = st[1:1 + n_s]
    force = STEPS[int(p[10])](p[POSITION_HEADER:POSITION_HEADER + n_p], inner, v, dt)
    st[1:1 + n_s] = inner
    return force + position_force_value(p, POSITION_HEADER + n_p, int(p[13]), int(p[14]), x)


STEPS = {
    STATIC: static_step, DAHL: dahl_step, LUGRE: lugre_step, MAXWELL_SLIP: maxwell_slip_step, GMS: gms_step,
    BRISTLE: bristle_step, POSITION: position_step,
}

__all__ = [
    "BRISTLE",
    "DAHL",
    "GMS",
    "KIND_NAMES",
    "LUGRE",
    "MAXWELL_SLIP",
    "POSITION",
    "STATIC",
    "STEPS",
    "bristle_step",
    "dahl_step",
    "drive",
    "gms_step",
    "lugre_step",
    "maxwell_slip_step",
    "position_force_value",
    "position_step",
    "state_size",
    "static_step",
    "stribeck_level",
    "stribeck_power",
    "viscous",
]


def drive(kind: int, p: list[float], st: list[float], v: list[float], dt: list[float]) -> list[float]:
    """Run a kernel over a velocity record: ``v[j]`` held for ``dt[j]``; returns forces."""
    step = STEPS[kind]
    return [step(p, st, v[j], dt[j]) for j in range(len(v))]
