"""Friction models against outside references.

References used here are analytic results or independent solvers, never numbers taken
from our own code: the Stribeck formula written out again, sum_i min(k_i d, W_i), the
Masing rule, the Dahl closed form and ``scipy.integrate.solve_ivp`` of the model ODEs,
the Coulomb stick-slip swing and Canudas de Wit et al. (1995) Table I.

Run with ``pytest -s tests/test_models.py`` to see the measured figures ("[figure]" lines
and a summary table at the end of the module).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from ident.kernels import friction as kernels
from ident.models import GMS, AsymmetricStribeck, Bristle, CoulombViscous, Dahl, LuGre, MaxwellSlip, Stribeck

# The python run sets IDENT_CC=none; its one-off "backend unavailable" note is expected.
pytestmark = pytest.mark.filterwarnings("ignore:.*compiled simulation backend unavailable")

FIGURES: dict[str, float] = {}
HYPOTHESIS = settings(max_examples=12, deadline=None, derandomize=True, database=None)
_BACKEND = {"name": "kernel"}


def record(name: str, value: float) -> None:
    """Keep the worst measured figure per name (hypothesis calls a test many times)."""
    key = f"[{_BACKEND['name']}] {name}"
    FIGURES[key] = max(FIGURES.get(key, -math.inf), float(value))


@pytest.fixture(scope="module", autouse=True)
def _print_figures():
    yield
    print("\n[figures] test_models.py measured figures (worst case over examples):")
    for name, value in FIGURES.items():
        print(f"[figure] {name}: {value:.3g}")


@pytest.fixture(scope="module", params=["compiled", "python"])
def backend(request):
    """Run a test through ``simulate_*`` with the compiled kernel (when a C compiler is
    available) and with the plain-Python reference kernels of ident.kernels.friction."""
    with pytest.MonkeyPatch.context() as mp:
        if request.param == "python":
            mp.setenv("IDENT_CC", "none")
        _BACKEND["name"] = request.param
        yield request.param
        _BACKEND["name"] = "kernel"


# ----------------------------------------------------------------------------- references


def stribeck_ref(v, F_c, F_s, v_s, delta, sigma_2):
    """The Stribeck map written out: F_ss(v) = sgn(v) [F_c + (F_s - F_c) exp(-|v/v_s|^delta)] + sigma_2 v."""
    v = np.asarray(v, dtype=float)
    return np.sign(v) * (F_c + (F_s - F_c) * np.exp(-np.abs(v / v_s) ** delta)) + sigma_2 * v


def static_ref(static, v):
    """Reference steady-state map of a Stribeck or AsymmetricStribeck, from its fields."""
    v = np.asarray(v, dtype=float)
    if isinstance(static, AsymmetricStribeck):
        pos, neg = static.positive, static.negative
        return np.where(
            v >= 0,
            stribeck_ref(v, pos.F_c, pos.F_s, pos.v_s, pos.delta, pos.sigma_2),
            stribeck_ref(v, neg.F_c, neg.F_s, neg.v_s, neg.delta, neg.sigma_2),
        )
    return stribeck_ref(v, static.F_c, static.F_s, static.v_s, static.delta, static.sigma_2)


def virgin_ref(d, k, W):
    """The virgin curve: F_vc(d) = sum_i min(k_i d, W_i), evaluated element by element."""
    d = np.asarray(d, dtype=float)
    return sum(np.minimum(ki * d, Wi) for ki, Wi in zip(k, W))


def cos_path(points, v_max, n_per_segment):
    """Smooth path through ``points``: each leg ``a + (b-a)(1-cos(pi tau))/2`` with peak
    speed ``v_max``, so the velocity goes to zero at each reversal."""
    t, x = [0.0], [float(points[0])]
    tau = np.linspace(0.0, 1.0, n_per_segment + 1)[1:]
    for a, b in zip(points[:-1], points[1:]):
        T = math.pi * abs(b - a) / (2.0 * v_max)
        t.extend(t[-1] + T * tau)
        x.extend(a + (b - a) * (1.0 - np.cos(np.pi * tau)) / 2.0)
    return np.array(t), np.array(x)


def linear_path(points, n_per_segment, rng=None):
    """Piecewise-linear path through ``points``; optional random (monotone) sampling."""
    xs = [np.array([points[0]], dtype=float)]
    for a, b in zip(points[:-1], points[1:]):
        if rng is None:
            tau = np.linspace(0.0, 1.0, n_per_segment + 1)[1:]
        else:
            tau = np.sort(rng.uniform(0.0, 1.0, n_per_segment - 1))
            tau = np.append(tau, 1.0)
        xs.append(a + (b - a) * tau)
    return np.concatenate(xs)


def delta_s(static, v):
    """F_s - |s(v)|: how far the Stribeck level at speed |v| is below its zero-speed value."""
    return float(static.peak - abs(float(static.stribeck(v))))


# ----------------------------------------------------------------------------- strategies

log_uniform = lambda lo, hi: st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)  # noqa: E731


@st.composite
def element_sets(draw, n_max=6):
    """Random Maxwell-slip elements: stiffness 1e4..1e8 N/m, slip force 0.1..50 N."""
    n = draw(st.integers(1, n_max))
    k = tuple(draw(log_uniform(1e4, 1e8)) for _ in range(n))
    W = tuple(draw(st.floats(0.1, 50.0)) for _ in range(n))
    return k, W


@st.composite
def stribeck_maps(draw):
    F_c = draw(st.floats(0.5, 100.0))
    return Stribeck(
        F_c=F_c,
        F_s=F_c * draw(st.floats(0.6, 2.0)),  # includes F_s < F_c (rising map)
        v_s=draw(log_uniform(1e-4, 1e-2)),
        delta=draw(st.floats(0.5, 3.0)),
        sigma_2=draw(st.floats(0.0, 200.0)),
    )


@st.composite
def gms_models(draw):
    n = draw(st.integers(1, 6))
    k = tuple(draw(log_uniform(1e4, 1e8)) for _ in range(n))
    alpha = tuple(draw(st.floats(0.05, 1.0)) for _ in range(n))
    static = draw(stribeck_maps())
    if draw(st.booleans()):
        static = AsymmetricStribeck(static, draw(stribeck_maps()))
    return GMS(k=k, alpha=alpha, C=draw(log_uniform(10.0, 1e6)), static=static)


ASYMMETRIC = AsymmetricStribeck(
    Stribeck(F_c=20.0, F_s=25.0, v_s=2e-3, delta=2.0, sigma_2=50.0),
    Stribeck(F_c=23.0, F_s=31.0, v_s=1e-3, delta=1.3, sigma_2=80.0),
)
VELOCITIES = np.concatenate([np.logspace(-5, -1, 13), -np.logspace(-5, -1, 13)])


# ----------------------------------------------------------------------------- 1. GMS steady state


def gms_final_force(model: GMS, v: float) -> float:
    """Drive the GMS with a pre-history in the other direction, a ramp to ``v`` and a long
    hold at ``v``; return the force at the end."""
    peak = model.static.peak
    travel = 2.0 * max(a * peak / k for a, k in zip(model.alpha, model.k))  # to full slip after a reversal
    T_move = travel / abs(v)
    T_relax = 50.0 * 2.0 * peak / model.C  # 50 time constants |s|/C (|s| <= 2 F_s here)
    segments = [
        (np.full(20, -0.5 * v), T_move),  # opposite direction first: exercises a reversal
        (np.linspace(0.0, v, 51)[1:], 2.0 * T_move),  # ramp: elements break at various |s(v)|
        (np.full(200, v), 4.0 * T_move + T_relax),  # hold
    ]
    vel = np.concatenate([seg for seg, _ in segments] + [[v]])
    dt = np.concatenate([np.full(len(seg), T / len(seg)) for seg, T in segments])
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return float(model.simulate_velocity(t, vel).force[-1])


@pytest.mark.parametrize("static", [Stribeck(), ASYMMETRIC], ids=["default", "asymmetric"])
def test_gms_steady_state_equals_stribeck(backend, static):
    """GMS steady state = F_ss(v) over 26 velocities, 1e-5..0.1 m/s, both signs.

    The kernel is exact per step and the hold lasts 50 relaxation times, so only
    rounding is left: bound 1e-9 F_s (any error in the slip law or the sign handling of
    s(v) gives errors of order alpha_i (F_s - F_c) ~ 1 N)."""
    model = GMS(static=static)
    diffs = [abs(gms_final_force(model, v) - float(static_ref(static, v))) for v in VELOCITIES]
    # The package's own static map must agree with the formula written out as well.
    assert np.max(np.abs(static.force(VELOCITIES) - static_ref(static, VELOCITIES))) < 1e-12 * static.peak
    worst = max(diffs)
    record(f"GMS steady state vs Stribeck, {static.__class__.__name__}: max |diff| [N] over 26 v", worst)
    assert worst < 1e-9 * static.peak


@HYPOTHESIS
@given(model=gms_models())
def test_gms_steady_state_equals_stribeck_random(backend, model):
    """Same as above for random elements, C in 10..1e6 N/s and random (a)symmetric maps."""
    peak = model.static.peak
    worst = max(abs(gms_final_force(model, v) - float(static_ref(model.static, v))) for v in VELOCITIES)
    record("GMS steady state vs Stribeck, random models: max |diff| / F_s", worst / peak)
    assert worst < 1e-9 * peak


# ----------------------------------------------------------------------------- 2. Maxwell-slip virgin curve


@HYPOTHESIS
@given(elements=element_sets(), seed=st.integers(0, 2**32 - 1))
def test_maxwell_slip_virgin_curve(backend, elements, seed):
    """From rest, F(x) = sum_i min(k_i x, W_i) on irregular samples up to 3 max(Delta_i).

    The model is piecewise linear and integrated exactly: bound 1e-10 sum W (rounding of
    a few hundred increments)."""
    k, W = elements
    rng = np.random.default_rng(seed)
    model = MaxwellSlip(k=k, W=W)
    x_max = 3.0 * max(w / ki for ki, w in zip(k, W))
    x = linear_path([0.0, x_max], 300, rng)
    t = np.cumsum(rng.uniform(0.5, 2.0, len(x)))
    F = model.simulate_displacement(t, x).force
    err = np.max(np.abs(F - virgin_ref(x, k, W)))
    record("Maxwell-slip virgin curve: max |F - sum min(k d, W)| / sum W", err / sum(W))
    assert err < 1e-10 * sum(W)
    assert np.max(np.abs(model.virgin_curve(x) - virgin_ref(x, k, W))) < 1e-10 * sum(W)


@HYPOTHESIS
@given(elements=element_sets(), seed=st.integers(0, 2**32 - 1))
def test_maxwell_slip_rate_independent(backend, elements, seed):
    """The same path with reversals run 1e7 times faster (and with a random time warp)
    gives the same force-displacement curve: bound 1e-10 sum W (rounding)."""
    k, W = elements
    rng = np.random.default_rng(seed)
    model = MaxwellSlip(k=k, W=W)
    D = max(w / ki for ki, w in zip(k, W))
    x = linear_path([0.0, 2 * D, -0.5 * D, 1.2 * D, -3 * D, 0.3 * D], 80)
    t_slow = np.arange(len(x)) * 10.0  # ~ 1e-8..1e-4 m/s
    t_fast = np.arange(len(x)) * 1e-6  # 1e7 times faster
    t_warp = np.cumsum(rng.uniform(1e-6, 1.0, len(x)))
    F_slow = model.simulate_displacement(t_slow, x).force
    F_fast = model.simulate_displacement(t_fast, x).force
    F_warp = model.simulate_displacement(t_warp, x).force
    err = max(np.max(np.abs(F_slow - F_fast)), np.max(np.abs(F_slow - F_warp)))
    record("Maxwell-slip rate independence: max |F_slow - F_fast| / sum W", err / sum(W))
    assert err < 1e-10 * sum(W)


# ----------------------------------------------------------------------------- 3. Masing rule


def masing_errors(F, x, i_r, vc, sign):
    """Max |F - (F_r - sign 2 F_vc(|x - x_r| / 2))| on the samples after reversal i_r."""
    F_r, x_r = F[i_r], x[i_r]
    ref = F_r - sign * 2.0 * vc(np.abs(x[i_r:] - x_r) / 2.0)
    return np.max(np.abs(F[i_r:] - ref))


@HYPOTHESIS
@given(elements=element_sets(), frac=st.floats(0.2, 3.0))
def test_maxwell_slip_masing(backend, elements, frac):
    """Virgin loading to x_r, down to -x_r, back up to x_r: both reversal branches are
    F_r -/+ 2 F_vc(|x - x_r|/2) (valid for |x - x_r| <= 2 x_r); exact up to rounding."""
    k, W = elements
    model = MaxwellSlip(k=k, W=W)
    x_r = frac * max(w / ki for ki, w in zip(k, W))
    n = 200
    x = linear_path([0.0, x_r, -x_r, x_r], n)
    F = model.simulate_displacement(np.arange(len(x), dtype=float), x).force
    vc = lambda d: virgin_ref(d, k, W)  # noqa: E731
    assert abs(F[n] - vc(x_r)) < 1e-10 * sum(W)
    err_down = masing_errors(F[: 2 * n + 1], x[: 2 * n + 1], n, vc, +1.0)
    err_up = masing_errors(F, x, 2 * n, vc, -1.0)
    record("Maxwell-slip Masing: max |F - (F_r -/+ 2 F_vc)| / sum W", max(err_down, err_up) / sum(W))
    assert max(err_down, err_up) < 1e-10 * sum(W)
    assert abs(F[2 * n] + F[n]) < 1e-10 * sum(W)  # symmetric loop: F(-x_r) = -F(x_r)


@pytest.mark.parametrize("v_max,C", [(1e-5, 2e3), (1e-4, 2e2), (1e-4, 2e6), (1e-3, 2e3)])
def test_gms_masing_approximate(backend, v_max, C):
    """GMS (default elements) on a smooth path 0 -> 30 um -> -30 um -> 30 um: virgin curve
    and Masing branches (of the hysteretic part F - sigma_2 v) hold up to the drop of the
    Stribeck level over the speeds used.

    Bound: every element lies between alpha_i |s(v_max)| and alpha_i F_s when slipping, so
    the virgin curve is off by at most dS = F_s - |s(v_max)| and a branch (which also
    inherits the offset of F_r) by at most 2 dS. At v_max = 1e-5 m/s, dS = 1.25e-4 N."""
    model = GMS(C=C)
    sigma_2 = model.static.sigma_2
    x_r, n = 30e-6, 1000
    t, x = cos_path([0.0, x_r, -x_r, x_r], v_max, n)
    r = model.simulate_displacement(t, x)
    H = r.force.copy()  # hysteretic part F - sigma_2 v; the force at t_j ends the interval held at v[j-1]
    H[1:] -= sigma_2 * r.v[:-1]
    dS = delta_s(model.static, v_max)
    err_vc = np.max(np.abs(H[: n + 1] - virgin_ref(x[: n + 1], model.k, model.W)))
    vc = lambda d: virgin_ref(d, model.k, model.W)  # noqa: E731
    err = max(masing_errors(H[: 2 * n + 1], x[: 2 * n + 1], n, vc, +1.0), masing_errors(H, x, 2 * n, vc, -1.0))
    print(f"[figure] GMS Masing v_max={v_max:g} C={C:g}: virgin err {err_vc:.3g} N, branch err {err:.3g} N"
          f" ({err / model.static.peak:.2e} F_s), bound 2 dS = {2 * dS:.3g} N")
    record(f"GMS Masing branch error [N], v_max={v_max:g} m/s, C={C:g} N/s", err)
    assert err_vc <= dS * (1 + 1e-6) + 1e-9
    assert err <= 2 * dS * (1 + 1e-6) + 1e-9
    if v_max <= 1e-5:  # well below v_s: the rule holds to ~5e-6 F_s
        assert err < 1e-5 * model.static.peak


# ----------------------------------------------------------------------------- 4. wiping-out


@HYPOTHESIS
@given(elements=element_sets(), d1=st.floats(0.05, 0.95), d2=st.floats(0.05, 0.95))
def test_maxwell_slip_wiping_out(backend, elements, d1, d2):
    """Major branch from x_max down to -x_max, with a minor loop x1 -> x1 + D2 -> x1 inside.
    After the loop closes the force is back on the major branch, which is the Masing curve
    F_r - 2 F_vc((x_max - x)/2): exact up to rounding."""
    k, W = elements
    model = MaxwellSlip(k=k, W=W)
    D = max(w / ki for ki, w in zip(k, W))
    x_max = 1.5 * D
    x1 = x_max - d1 * 2 * x_max  # somewhere on the major branch, in (-x_max, x_max)
    x2 = x1 + d2 * (x_max - x1)  # minor loop top, below the major reversal
    n = 100
    x_loop = linear_path([0.0, x_max, x1, x2, x1, -x_max], n)
    x_major = linear_path([0.0, x_max, x1, -x_max], n)
    F_loop = model.simulate_displacement(np.arange(len(x_loop), dtype=float), x_loop).force
    F_major = model.simulate_displacement(np.arange(len(x_major), dtype=float), x_major).force
    # continuation after the loop: the last leg, identical samples on both paths
    cont_loop, cont_major = F_loop[-(n + 1) :], F_major[-(n + 1) :]
    F_r = F_loop[n]
    masing = F_r - 2.0 * virgin_ref((x_max - x_loop[-(n + 1) :]) / 2.0, k, W)
    err = max(np.max(np.abs(cont_loop - cont_major)), np.max(np.abs(cont_loop - masing)))
    # the loop itself: the return leg x2 -> x1 is the Masing branch of the reversal at x2
    F2, i2 = F_loop[3 * n], 3 * n
    ret = F_loop[i2 : 4 * n + 1]
    err_loop = np.max(np.abs(ret - (F2 - 2.0 * virgin_ref((x2 - x_loop[i2 : 4 * n + 1]) / 2.0, k, W))))
    record("Maxwell-slip wiping-out: max |F_after_loop - F_major| / sum W", err / sum(W))
    assert err < 1e-10 * sum(W)
    assert err_loop < 1e-10 * sum(W)


@pytest.mark.parametrize("v_max", [1e-5, 1e-4])
def test_gms_wiping_out_approximate(backend, v_max):
    """GMS (default): the same experiment on smooth paths (zero speed at each reversal).
    The continuation after the minor loop is compared with the run without loop (which
    stops at x1 instead). Bound 2 dS as for Masing (both runs lie within dS-bands of the
    rate-independent curve, which has the exact wiping-out property)."""
    model = GMS()
    n, x_max = 800, 30e-6
    x1, x2 = 5e-6, 20e-6
    t_l, x_l = cos_path([0.0, x_max, x1, x2, x1, -x_max], v_max, n)
    t_m, x_m = cos_path([0.0, x_max, x1, -x_max], v_max, n)  # a stop at x1, no loop
    F_l = model.simulate_displacement(t_l, x_l).force
    F_m = model.simulate_displacement(t_m, x_m).force
    # the last leg x1 -> -x_max has the same samples and speeds on both runs
    err = np.max(np.abs(F_l[-(n + 1) :] - F_m[-(n + 1) :]))
    dS = delta_s(model.static, v_max)
    print(f"[figure] GMS wiping-out v_max={v_max:g}: max |F_after_loop - F_major| = {err:.3g} N "
          f"({err / model.static.peak:.2e} F_s), bound 2 dS = {2 * dS:.3g} N")
    record(f"GMS wiping-out error [N], v_max={v_max:g} m/s", err)
    assert err <= 2 * dS * (1 + 1e-6) + 1e-9


# ----------------------------------------------------------------------------- 5. LuGre, Canudas de Wit 1995


def test_lugre_canudas_parameters():
    m = LuGre.canudas_1995()
    s = m.static
    assert (m.sigma_0, m.sigma_1, s.sigma_2, s.F_c, s.F_s, s.v_s) == (1e5, math.sqrt(1e5), 0.4, 1.0, 1.5, 0.001)


@pytest.mark.parametrize("model", [LuGre.canudas_1995(), LuGre(sigma_0=1e6, sigma_1=500.0, static=ASYMMETRIC)],
                         ids=["canudas_1995", "asymmetric"])
def test_lugre_steady_state_equals_stribeck(backend, model):
    """Constant velocity for 50 time constants |s|/(sigma_0 |v|) after rest: F -> F_ss(v)
    (exact kernel: bound 1e-9 F_s). Reference: Canudas' g(v) (delta = 2) written out, and
    an asymmetric map."""
    peak = model.static.peak
    diffs = []
    for v in VELOCITIES:
        T = 50.0 * peak / (model.sigma_0 * abs(v))
        t = np.linspace(0.0, T, 201)
        F = model.simulate_velocity(t, np.full_like(t, v)).force[-1]
        diffs.append(abs(F - float(static_ref(model.static, v))))
    record(f"LuGre steady state vs Stribeck ({'Canudas 1995' if peak == 1.5 else 'asymmetric'}):"
           " max |diff| [N] over 26 v", max(diffs))
    assert max(diffs) < 1e-9 * peak


def lugre_stick_slip_kernel(T, dt):
    """Unit mass pulled through a spring k = 2 N/m whose end moves at 0.1 m/s, friction by
    ``lugre_step``; semi-implicit Euler (velocity first, then position with the new
    velocity)."""
    kind, p, st_ = LuGre.canudas_1995().kernel()
    mass, k_spring, v_pull = 1.0, 2.0, 0.1
    n = int(round(T / dt))
    x = v = F = 0.0
    out_v, out_F, out_spring = np.empty(n), np.empty(n), np.empty(n)
    step = kernels.lugre_step
    for j in range(n):
        spring = k_spring * (v_pull * j * dt - x)
        v += dt * (spring - F) / mass
        F = step(p, st_, v, dt)
        x += v * dt
        out_v[j], out_F[j], out_spring[j] = v, F, spring
    return (np.arange(n) + 1) * dt, out_v, out_F, out_spring


def lugre_stick_slip_reference(t):
    """The same system, LuGre written from the paper, by solve_ivp (LSODA, rtol 1e-9)."""
    s0, s1, s2, Fc, Fs, vs = 1e5, math.sqrt(1e5), 0.4, 1.0, 1.5, 1e-3

    def rhs(time, y):
        x, v, z = y
        g = Fc + (Fs - Fc) * math.exp(-((v / vs) ** 2))
        zd = v - s0 * abs(v) * z / g
        return [v, 2.0 * (0.1 * time - x) - (s0 * z + s1 * zd + s2 * v), zd]

    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-9,
                    atol=[1e-12, 1e-12, 1e-14], max_step=1e-2, dense_output=True)
    assert sol.success
    x, v, z = sol.sol(t)
    g = Fc + (Fs - Fc) * np.exp(-((v / vs) ** 2))
    return v, s0 * z + s1 * (v - s0 * np.abs(v) * z / g) + s2 * v


def slip_starts(t, v, level=0.05):
    return t[1:][(v[1:] > level) & (v[:-1] <= level)]


def test_lugre_stick_slip_canudas():
    """Stick-slip of Canudas de Wit et al. (1995): the velocity returns to ~0 in every
    cycle, the motion is periodic, and the friction is a sawtooth whose top is the
    break-away force ~F_s and whose bottom lies between the Coulomb swing 2 F_c - F_s
    (no damping) and F_c. Checked against an independent solve_ivp run of the same ODEs."""
    t, v, F, spring = lugre_stick_slip_kernel(25.0, 1e-4)
    starts = slip_starts(t, v)
    assert len(starts) >= 3
    periods = np.diff(starts)
    # periodic: cycle-to-cycle spread of the period < 0.1 %
    assert np.ptp(periods) < 1e-3 * periods.mean()
    # stick: in every cycle the velocity comes back to ~0 (1 % of the pulling speed)
    for a, b in zip(starts[:-1], starts[1:]):
        cyc = (t >= a) & (t < b)
        assert np.min(np.abs(v[cyc])) < 1e-3
        # sawtooth levels
        top, bottom = F[cyc].max(), F[cyc].min()
        assert 0.95 * 1.5 < top <= 1.5 + 0.4 * 0.1  # break-away close to F_s
        assert 2 * 1.0 - 1.5 < bottom < 1.0
        # during stick the friction carries the spring force, which rises at k v_pull = 0.2 N/s
        stick = cyc & (np.abs(v) < 1e-4)
        slope = np.polyfit(t[stick], F[stick], 1)[0]
        assert abs(slope - 0.2) < 0.01 * 0.2
    # independent reference: solve_ivp of the paper's equations
    v_ref, F_ref = lugre_stick_slip_reference(t)
    starts_ref = slip_starts(t, v_ref)
    period_err = abs(periods.mean() - np.diff(starts_ref).mean()) / np.diff(starts_ref).mean()
    top_err = abs(F.max() - F_ref.max())
    first = t < 7.0  # first stick phase and first slip: phase drift not yet accumulated
    rms = float(np.sqrt(np.mean((F[first] - F_ref[first]) ** 2)))
    print(f"[figure] LuGre stick-slip: period {periods.mean():.4f} s (solve_ivp {np.diff(starts_ref).mean():.4f} s,"
          f" rel diff {period_err:.2e}), peak friction {F.max():.5f} N (ref {F_ref.max():.5f}),"
          f" trough {F[t > starts[0]].min():.4f} N, RMS diff first 7 s {rms:.2e} N")
    record("LuGre stick-slip: period rel. diff vs solve_ivp", period_err)
    record("LuGre stick-slip: peak friction diff vs solve_ivp [N]", top_err)
    record("LuGre stick-slip: RMS friction diff vs solve_ivp over 0-7 s [N]", rms)
    # dt = 1e-4 s against the bristle period 2 pi/sqrt(sigma_0) = 20 ms: 0.5 % is generous
    assert period_err < 5e-3
    assert top_err < 5e-3
    assert rms < 1e-2


def test_lugre_presliding_stiffness(backend):
    """Displacement 0.1 um << F_c/sigma_0 = 10 um from rest: F ~ sigma_0 x. The bristle
    nonlinearity is of relative size sigma_0 |z| / F_s <= sigma_0 A / F_s = 0.67 %."""
    m = LuGre.canudas_1995()
    A, w = 1e-7, 2 * math.pi
    t = np.linspace(0.0, 2.0, 4001)
    r = m.simulate_displacement(t, A * np.sin(w * t))
    slope = np.polyfit(r.x, r.force, 1)[0]
    rel = abs(slope / m.sigma_0 - 1.0)
    record("LuGre pre-sliding: |dF/dx / sigma_0 - 1|", rel)
    assert rel < m.sigma_0 * A / 1.5


# ----------------------------------------------------------------------------- 6. Dahl


@pytest.mark.parametrize("static", [CoulombViscous(F_c=2.0, sigma_2=0.0),
                                    Stribeck(F_c=2.0, F_s=3.0, v_s=1e-3, delta=2.0, sigma_2=0.0)])
def test_dahl_exponential(backend, static):
    """delta_d = 1: from rest F = F_c (1 - exp(-sigma_0 x / F_c)); after a reversal at
    (x_r, F_r): F = -F_c + (F_r + F_c) exp(-sigma_0 (x_r - x) / F_c). The limit force is
    F_c, also with a Stribeck map. Exact kernel: bound 1e-10 F_c."""
    sigma_0, F_c = 1e6, 2.0
    m = Dahl(sigma_0=sigma_0, delta_d=1.0, static=static)
    L = 5 * F_c / sigma_0
    n = 300
    x = linear_path([0.0, L, -L], n)
    F = m.simulate_displacement(np.linspace(0.0, 1.0, len(x)), x).force
    up = F_c * (1 - np.exp(-sigma_0 * x[: n + 1] / F_c))
    F_r = F[n]
    down = -F_c + (F_r + F_c) * np.exp(-sigma_0 * (L - x[n:]) / F_c)
    err = max(np.max(np.abs(F[: n + 1] - up)), np.max(np.abs(F[n:] - down)), abs(F_r - up[-1]))
    record("Dahl delta_d=1 vs analytic: max |diff| / F_c", err / F_c)
    assert err < 1e-10 * F_c


def dahl_reference(x, sigma_0, delta_d, F_c_pos, F_c_neg):
    """solve_ivp of dF/dx = sigma_0 |u|^delta_d sgn(u), u = 1 - F sgn(dx)/F_c, leg by leg
    (F_c of the direction of motion)."""
    F = [0.0]
    legs = np.flatnonzero(np.diff(np.sign(np.diff(x)))) + 1
    bounds = [0, *legs, len(x) - 1]
    for a, b in zip(bounds[:-1], bounds[1:]):
        d = math.copysign(1.0, x[b] - x[a])
        F_c = F_c_pos if d > 0 else F_c_neg

        def rhs(xx, y, d=d, F_c=F_c):
            u = 1.0 - y[0] * d / F_c
            return [sigma_0 * abs(u) ** delta_d * math.copysign(1.0, u)]

        def saturated(xx, y, d=d, F_c=F_c):  # u = 0: for delta_d < 1 reached at a finite distance, then F stays
            return 1.0 - y[0] * d / F_c

        saturated.terminal = True
        sol = solve_ivp(rhs, (x[a], x[b]), [F[-1]], t_eval=x[a : b + 1], method="LSODA",
                        rtol=1e-10, atol=1e-12 * F_c, events=saturated)
        assert sol.success
        leg = np.full(b - a + 1, d * F_c)
        leg[: sol.y.shape[1]] = sol.y[0]
        F.extend(leg[1:])
    return np.array(F)


@HYPOTHESIS
@given(delta_d=st.floats(0.3, 3.0).filter(lambda d: abs(d - 1.0) > 0.05),
       sigma_0=log_uniform(1e4, 1e8), F_c=st.floats(0.1, 100.0), ratio=st.sampled_from([1.0, 0.7, 1.4]))
def test_dahl_vs_solve_ivp(backend, delta_d, sigma_0, F_c, ratio):
    """delta_d != 1 (and a direction-dependent F_c): virgin loading, reversal, partial
    return; against solve_ivp of dF/dx (rtol 1e-10). Bound 1e-6 F_c: the non-Lipschitz
    right-hand side at u = 0 (delta_d < 1) limits the reference's accuracy near saturation."""
    F_neg = ratio * F_c
    static = AsymmetricStribeck(Stribeck(F_c, F_c, 1e-3, 1.0, 0.0), Stribeck(F_neg, F_neg, 1e-3, 1.0, 0.0))
    m = Dahl(sigma_0=sigma_0, delta_d=delta_d, static=static)
    L = 3 * max(F_c, F_neg) / sigma_0
    x = linear_path([0.0, L, -L, 0.2 * L], 150)
    F = m.simulate_displacement(np.linspace(0.0, 1.0, len(x)), x).force
    ref = dahl_reference(x, sigma_0, delta_d, F_c, F_neg)
    err = np.max(np.abs(F - ref))
    record("Dahl delta_d!=1 vs solve_ivp: max |diff| / F_c", err / F_c)
    assert err < 1e-6 * F_c


# ----------------------------------------------------------------------------- 7. GMS -> Maxwell-slip


@pytest.mark.parametrize("C", [1.0, 1e2, 1e4, 1e7])
def test_gms_constant_level_is_maxwell_slip(backend, C):
    """With s(v) = F_c (F_s = F_c), a slipping element sits on alpha_i F_c and the slip law
    has nothing to relax: the GMS is the Maxwell-slip model with W_i = alpha_i F_c, at any
    C and any speed (the rate-independent limit is reached exactly). Bound 1e-10 F_c."""
    k = (1e7, 2.5e6, 6.25e5, 1.25e5)
    alpha = (0.4, 0.3, 0.2, 0.1)
    F_c = 20.0
    gms = GMS(k=k, alpha=alpha, C=C, static=CoulombViscous(F_c=F_c, sigma_2=0.0))
    maxwell = MaxwellSlip(k=k, W=tuple(a * F_c for a in alpha))
    t, x = cos_path([0.0, 30e-6, -5e-6, 10e-6, -40e-6, 0.0], 1e-3, 300)
    worst = 0.0
    for scale in (1.0, 1e-4, 1e3):  # peak speed 1e-3, 10, 1e-6 m/s
        F_g = gms.simulate_displacement(t * scale, x).force
        F_m = maxwell.simulate_displacement(t * scale, x).force
        worst = max(worst, np.max(np.abs(F_g - F_m)))
    record(f"GMS (F_s = F_c) vs Maxwell-slip, C={C:g}: max |diff| [N]", worst)
    assert worst < 1e-10 * F_c


def gms_limit_reference(model: GMS, x, t):
    """C -> infinity limit of the GMS equations, written independently:
    stick elements are elastic, slip elements sit on alpha_i s(v); all stick at a reversal."""
    k, alpha = np.array(model.k), np.array(model.alpha)
    F = np.zeros_like(k)
    slip = np.zeros(len(k), dtype=bool)
    direction = 0.0
    out = [0.0]
    for dx, dt in zip(np.diff(x), np.diff(t)):
        v = dx / dt
        d = math.copysign(1.0, v)
        if d != direction:
            direction, slip[:] = d, False
        target = alpha * float(model.static.stribeck(v))
        F = np.where(slip, target, F + k * dx)
        hit = ~slip & (d * F >= d * target)
        F[hit], slip[hit] = target[hit], True
        out.append(F.sum() + model.static.sigma_2 * v)
    return np.array(out)


def test_gms_tends_to_rate_independent_limit(backend):
    """With a Stribeck map and speeds around v_s, the slipping elements lag behind
    alpha_i s(v(t)) by ~ |s|/C: the distance to the C -> infinity limit falls like 1/C
    (factor ~10 per decade once |s|/C is short against a leg, 63 ms here, and while
    C dt/|s| << 1; asserted 4..20)."""
    t, x = cos_path([0.0, 60e-6, -60e-6, 60e-6], 3e-3, 3000)
    errs = []
    for C in (3e3, 3e4, 3e5):
        model = GMS(C=C)
        ref = gms_limit_reference(model, x, t)
        errs.append(float(np.max(np.abs(model.simulate_displacement(t, x).force - ref))))
    ratios = [a / b for a, b in zip(errs[:-1], errs[1:])]
    print("[figure] GMS distance to the C->inf limit [N] for C = 3e3, 3e4, 3e5: "
          + ", ".join(f"{e:.3g}" for e in errs) + "; ratios " + ", ".join(f"{r:.2f}" for r in ratios))
    record("GMS distance to the rate-independent limit at C=3e5 [N]", errs[-1])
    assert all(4.0 < r < 20.0 for r in ratios)


# ----------------------------------------------------------------------------- 8. kernels


def all_models():
    return [
        Dahl(sigma_0=1e6, delta_d=1.0), Dahl(sigma_0=1e6, delta_d=0.5, static=ASYMMETRIC),
        Dahl(sigma_0=1e6, delta_d=2.5), LuGre.canudas_1995(), LuGre(static=ASYMMETRIC),
        MaxwellSlip(sigma_2=30.0), GMS(), GMS(C=50.0, static=ASYMMETRIC),
    ]


@pytest.mark.parametrize("model", all_models(), ids=lambda m: f"{type(m).__name__}")
def test_substeps_invariance_piecewise_constant_velocity(backend, model):
    """For a piecewise-constant velocity record the kernels are exact per step, so
    splitting each interval into 7 sub-steps changes nothing beyond rounding (1e-9 F_s).
    Velocities are random in sign and magnitude (1e-6..1e-2 m/s), with zeros."""
    rng = np.random.default_rng(1)
    n = 200
    v = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-6, -2, n)
    v[rng.choice(n, 20, replace=False)] = 0.0
    t = np.cumsum(rng.uniform(1e-4, 2e-3, n))
    F1 = model.simulate_velocity(t, v, substeps=1).force
    F7 = model.simulate_velocity(t, v, substeps=7).force
    err = np.max(np.abs(F1 - F7))
    record("sub-step invariance (piecewise-constant v): max |F_1 - F_7| [N]", err)
    assert err < 1e-9 * 31.0


def lugre_smooth_reference(model: LuGre, t, A, w):
    """solve_ivp (Radau, rtol 1e-11) of the LuGre ODE driven by x = A sin(wt)."""
    s0, s1 = model.sigma_0, model.sigma_1
    S = model.static

    def g(v):
        return S.F_c + (S.F_s - S.F_c) * math.exp(-((v / S.v_s) ** S.delta))

    def rhs(time, z):
        v = A * w * math.cos(w * time)
        return [v - s0 * abs(v) * z[0] / g(v)]

    sol = solve_ivp(rhs, (t[0], t[-1]), [0.0], t_eval=t, method="Radau", rtol=1e-11, atol=1e-16)
    assert sol.success
    v = A * w * np.cos(w * t)
    z = sol.y[0]
    gv = S.F_c + (S.F_s - S.F_c) * np.exp(-((v / S.v_s) ** S.delta))
    return s0 * z + s1 * (v - s0 * np.abs(v) * z / gv) + S.sigma_2 * v


def test_lugre_converges_to_solve_ivp_on_smooth_input(backend):
    """x = 0.1 mm sin(2 pi t) (peak speed 0.63 v_s, gross sliding): sampled at n = 100..1600
    per period, the kernel force converges to a solve_ivp solution of the ODE driven by
    the smooth v(t). Velocity is held per sample (secant), so first order is expected."""
    m = LuGre.canudas_1995()
    A, w = 1e-4, 2 * math.pi
    t_ref = np.linspace(0.0, 1.0, 1601)
    F_ref = lugre_smooth_reference(m, t_ref, A, w)
    errs = []
    for n in (100, 200, 400, 800, 1600):
        t = np.linspace(0.0, 1.0, n + 1)
        F = m.simulate_displacement(t, A * np.sin(w * t)).force
        errs.append(float(np.max(np.abs(F[1:] - F_ref[:: 1600 // n][1:]))))
    orders = [math.log2(a / b) for a, b in zip(errs[:-1], errs[1:])]
    print("[figure] LuGre vs solve_ivp, n = 100..1600 per period: max err [N] "
          + ", ".join(f"{e:.3g}" for e in errs) + "; observed orders " + ", ".join(f"{o:.2f}" for o in orders))
    record("LuGre vs solve_ivp at 1600 samples/period: max err [N]", errs[-1])
    assert all(o > 0.8 for o in orders)
    assert errs[-1] < 1e-2 * 1.5


def test_gms_converges_on_smooth_input(backend):
    """GMS (default) on x = 30 um sin(2 pi t): refining the sampling converges (error
    against a 51200-sample run falls at least ~linearly)."""
    m = GMS()
    A, w = 30e-6, 2 * math.pi

    def run(n):
        t = np.linspace(0.0, 1.5, n + 1)
        return m.simulate_displacement(t, A * np.sin(w * t)).force

    fine = run(51200)
    errs = [float(np.max(np.abs(run(n) - fine[:: 51200 // n]))) for n in (400, 800, 1600, 3200)]
    orders = [math.log2(a / b) for a, b in zip(errs[:-1], errs[1:])]
    print("[figure] GMS self-convergence, n = 400..3200: max err [N] "
          + ", ".join(f"{e:.3g}" for e in errs) + "; observed orders " + ", ".join(f"{o:.2f}" for o in orders))
    record("GMS self-convergence at 3200 samples: max err [N]", errs[-1])
    assert all(o > 0.8 for o in orders)


@pytest.mark.parametrize("model", all_models(), ids=lambda m: f"{type(m).__name__}")
def test_step_does_not_mutate_and_matches_simulation(backend, model):
    state = model.initial_state()
    for v in (3e-4, 3e-4, -1e-3, 2e-4):  # move the state away from rest
        _, state = model.step(state, v, 1e-2)
    before = state.copy()
    F1, s1 = model.step(state, 5e-4, 1e-3)
    np.testing.assert_array_equal(state, before)
    F2, s2 = model.step(state, 5e-4, 1e-3)
    assert F1 == F2 and np.array_equal(s1, s2)
    r = model.simulate_velocity([0.0, 1e-3], [5e-4, 5e-4], state=state)
    np.testing.assert_array_equal(state, before)
    assert r.force[-1] == pytest.approx(F1, rel=1e-12, abs=1e-12)  # compiled pow() may differ by 1 ulp


@pytest.mark.parametrize("model", all_models(), ids=lambda m: f"{type(m).__name__}")
def test_zero_velocity_holds_state(model):
    """v = 0: no motion, no change (no drift of the bristles or elements during a dwell)."""
    state = model.initial_state()
    for v in (3e-4, -1e-3, 2e-4):
        F, state = model.step(state, v, 1e-2)
    F0, s0 = model.step(state, 0.0, 10.0)
    np.testing.assert_array_equal(s0, state)
    hysteretic = F - kernels.viscous(model.kernel()[1], 2e-4)
    if isinstance(model, LuGre):  # F = sigma_0 z + sigma_1 dz/dt: the damping term vanishes at rest
        hysteretic = model.sigma_0 * state[0]
    assert F0 == pytest.approx(hysteretic, rel=1e-12, abs=1e-12)


def test_gms_reversal_all_elements_stick():
    """Right after a reversal from gross sliding the GMS is elastic with stiffness sum k_i
    (all elements stick), whichever direction."""
    m = GMS()
    for d in (1.0, -1.0):
        state = m.initial_state()
        F, state = m.step(state, d * 1e-4, 1.0)  # 100 um: all elements slip
        h = 1e-9
        F2, _ = m.step(state, -d * h / 1e-3, 1e-3)  # 1 nm back
        visc = m.static.sigma_2 * (-d * h / 1e-3)
        slope = (F - m.static.sigma_2 * d * 1e-4 - (F2 - visc)) / (d * h)
        assert slope == pytest.approx(sum(m.k), rel=1e-6)


def test_gms_stick_element_beyond_slip_level_relaxes():
    """One element loaded in stick to 24 N at 1e-6 m/s, then the speed steps to 0.05 m/s,
    where alpha s(v) ~ 20 N < 24 N. By the slip law the element relaxes,
    F(t) = s + (F0 - s) exp(-C t / |s|) (it must not jump to s)."""
    static = Stribeck(F_c=20.0, F_s=25.0, v_s=2e-3, delta=2.0, sigma_2=0.0)
    m = GMS(k=(1e6,), alpha=(1.0,), C=100.0, static=static)
    _, state = m.step(m.initial_state(), 1e-6, 24.0)  # 24 um at 1e-6 m/s: F = 24 N, sticking
    assert state[1] == pytest.approx(24.0, rel=1e-12)
    s = float(stribeck_ref(0.05, 20.0, 25.0, 2e-3, 2.0, 0.0))
    for dt in (1e-3, 1e-2, 0.1):
        F, _ = m.step(state, 0.05, dt)
        assert F == pytest.approx(s + (24.0 - s) * math.exp(-100.0 * dt / s), rel=1e-12)


# ----------------------------------------------------------------------------- bristle model

BRISTLE_CASES = [(20, 5e5, 4e-6), (7, 2e6, 1e-6), (1, 1e6, 2e-6)]


@pytest.mark.parametrize("N, sigma_0, delta_s", BRISTLE_CASES)
def test_bristle_presliding_stiffness_from_rest(backend, N, sigma_0, delta_s):
    """Haessig and Friedland (1991): from rest every bristle is bonded, F = N sigma_0 x,
    up to the first snap at x = delta_s (1 + 1/N) / 2 (strains spread over +-delta_s/2)."""
    m = Bristle(N=N, sigma_0=sigma_0, delta_s=delta_s, sigma_2=0.0)
    x_end = 0.999 * m.presliding_range()
    t = np.linspace(0.0, 1.0, 201)
    r = m.simulate_displacement(t, x_end * t)
    slope = np.polyfit(r.x, r.force, 1)[0]
    record("bristle pre-sliding stiffness rel. error", abs(slope / (N * sigma_0) - 1.0))
    assert slope == pytest.approx(N * sigma_0, rel=1e-9)
    assert r.force[0] == pytest.approx(0.0, abs=1e-12 * N * sigma_0 * delta_s)
    # Just past the first snap the force drops by one bristle's sigma_0 delta_s.
    after = m.simulate_displacement([0.0, 1.0], [0.0, 1.001 * m.presliding_range()]).force[-1]
    peak = sigma_0 * delta_s * (N + 1) / 2
    assert after == pytest.approx(peak - sigma_0 * delta_s + 0.001 * m.presliding_range() * N * sigma_0, rel=1e-6)


@pytest.mark.parametrize("N, sigma_0, delta_s", BRISTLE_CASES)
def test_bristle_sliding_mean_ripple_and_period(backend, N, sigma_0, delta_s):
    """In sliding the force is a sawtooth: mean N sigma_0 delta_s / 2, peak-to-peak one
    bristle's sigma_0 delta_s, period delta_s / N in displacement (the model's drawback)."""
    m = Bristle(N=N, sigma_0=sigma_0, delta_s=delta_s, sigma_2=0.0)
    period = delta_s / N
    per = 64  # samples per ripple period
    n_periods = 200
    x0 = 2 * delta_s  # every bristle has snapped at least once
    x = x0 + period * np.arange(n_periods * per + 1) / per
    x = np.concatenate([np.linspace(0.0, x0, 101)[:-1], x])
    t = np.arange(len(x)) * 1e-4
    F = m.simulate_displacement(t, x).force[100:]
    mean_exact = N * sigma_0 * delta_s / 2
    ripple = float(np.ptp(F))
    spectrum = np.abs(np.fft.rfft(F[:-1] - F[:-1].mean()))
    cycles = int(np.argmax(spectrum))  # dominant ripple: cycles over the n_periods window
    record("bristle mean force rel. error", abs(F[:-1].mean() / mean_exact - 1.0))
    record("bristle ripple rel. error", abs(ripple / (sigma_0 * delta_s) - 1.0))
    # Sampled sawtooth: mean within one sample's rise, ripple within one sample's rise.
    assert F[:-1].mean() == pytest.approx(mean_exact, abs=sigma_0 * delta_s / per)
    assert ripple == pytest.approx(sigma_0 * delta_s, rel=2.0 / per)
    assert cycles == n_periods
    assert m.static.F_c == pytest.approx(mean_exact, rel=1e-15)


def test_bristle_is_rate_independent(backend):
    """Force against displacement does not depend on the speed (sigma_2 = 0), also over reversals."""
    m = Bristle(N=9, sigma_0=3e5, delta_s=5e-6, sigma_2=0.0)
    s = np.linspace(0.0, 1.0, 4001)
    x = 12e-6 * np.sin(2 * np.pi * 2.5 * s) + 3e-6 * s
    forces = [m.simulate_displacement(T * s, x).force for T in (1e-3, 1.0, 1e3)]
    worst = max(float(np.max(np.abs(f - forces[1]))) for f in forces)
    record("bristle rate dependence [N]", worst)
    assert worst <= 1e-12 * m.static.F_c
    assert np.ptp(forces[1]) > m.static.F_c  # the record loads and reverses the contact


def test_bristle_checks_its_parameters():
    for bad in (dict(N=0), dict(N=2.5), dict(sigma_0=float("nan")), dict(delta_s=-1e-6), dict(sigma_2=-1.0)):
        with pytest.raises(ValueError, match=f"'{next(iter(bad))}' parameter"):
            Bristle(**bad)


def test_a_model_files_parameters_carry_their_own_models_meaning() -> None:
    # k and W mean other things in the GMS and in the Maxwell-slip model: each file says its own
    from ident.modelfile import model_to_dict

    for model in (GMS(), MaxwellSlip()):
        doc = model_to_dict(model)["parameters"]
        for spec in type(model).PARAMETERS:
            assert doc[spec.name]["description"] == spec.description, (type(model).__name__, spec.name)
            assert doc[spec.name]["unit"] == spec.unit
