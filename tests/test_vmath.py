"""The compiled kernel's own exp, log and pow (ckernel.c, ``ident_vmath``).

The Stribeck level and the GMS relaxation factor of the compiled kernel use them instead of the C
library's: IEEE ``+ - * /`` and exact bit operations only, one text for the scalar code and the
vector lanes, so that a run's numbers are the same bits in a lane as alone. Checked here against
the math module (the C library's functions, within about half an ulp of the exact values) on random
points, at the special values, and lanes against alone bit for bit.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from ident.kernels import native

LIB = native.load()
needs_c = pytest.mark.skipif(LIB is None, reason="no C compiler")

EXP, EXP_NEAR0, LOG, POW = 0, 1, 2, 3
_P = ctypes.POINTER(ctypes.c_double)


def own_math(fn: int, x: np.ndarray, y: np.ndarray | None = None, lanes: int = 1) -> np.ndarray:
    """The kernel's function ``fn`` of the values ``x`` (and exponents ``y`` for POW), computed by
    the scalar code (``lanes`` 1) or by the vector lanes (4 or 8, where the machine has them)."""
    assert LIB is not None
    f = LIB.cdll.ident_vmath
    f.argtypes = [ctypes.c_int, ctypes.c_int, _P, _P, ctypes.c_int64, _P]
    f.restype = ctypes.c_int
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ones_like(x) if y is None else np.ascontiguousarray(np.broadcast_to(y, x.shape), dtype=np.float64)
    out = np.empty_like(x)
    assert f(fn, lanes, x.ctypes.data_as(_P), y.ctypes.data_as(_P), len(x), out.ctypes.data_as(_P)) == 0
    return out


def vector_widths() -> list[int]:
    assert LIB is not None
    return [w for w in (LIB.cdll.ident_vector_lanes(), LIB.cdll.ident_wide_lanes()) if w > 0]


def ulps(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    """|got - want| in units of the last place of want (of the smallest normal's below it)."""
    unit = np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))
    return np.abs(got - want) / unit


def points(seed: int = 5) -> dict[int, tuple[np.ndarray, np.ndarray | None]]:
    rng = np.random.default_rng(seed)
    n = 4000
    return {
        EXP: (np.concatenate([rng.uniform(-746.0, 709.78, n), rng.uniform(-1.0, 1.0, n)]), None),
        EXP_NEAR0: (rng.uniform(-0.08, 0.08, n), None),
        LOG: (np.concatenate([np.exp(rng.uniform(-690.0, 690.0, n)), rng.uniform(0.5, 2.0, n)]), None),
        # the last third: fitted Stribeck exponents near 2 over the speeds below the exact level's
        POW: (np.concatenate([np.exp(rng.uniform(-12.0, 4.0, n)), rng.uniform(0.0, 40.0, n),
                              np.exp(rng.uniform(-6.0, 3.5, n))]),
              np.concatenate([rng.uniform(0.2, 4.0, n), rng.uniform(1.5, 2.5, n), rng.uniform(1.99, 2.01, n)])),
    }


@needs_c
def test_exp_and_log_within_about_an_ulp() -> None:
    pts = points()
    for fn, ref in ((EXP, math.exp), (EXP_NEAR0, math.exp), (LOG, math.log)):
        x = pts[fn][0]
        want = np.array([ref(v) for v in x])
        err = ulps(own_math(fn, x), want)
        # the math module's are within about half an ulp of the exact value: ours within 2
        assert err.max() <= 2.0, (fn, err.max(), x[np.argmax(err)])
        assert err.mean() < 0.5


@needs_c
def test_pow_within_the_rounding_of_its_exponent() -> None:
    x, d = points()[POW]
    want = np.array([math.pow(u, e) for u, e in zip(x, d)])
    got = own_math(POW, x, d)
    # exp(delta log u): the roundings of log u and of the product cost up to about 3 |delta log u|
    # ulp; for delta in [1.5, 2.5] the power is u^2 exp((delta - 2) log u), whose exponent is smaller
    shape = np.where((d >= 1.5) & (d <= 2.5), np.abs((d - 2.0) * np.log(np.maximum(x, 1e-300))),
                     np.abs(d * np.log(np.maximum(x, 1e-300))))
    err = ulps(got, want)
    assert np.all(err <= 2.5 + 3.0 * shape), (err.max(), x[np.argmax(err - 3.0 * shape)])
    near = (d >= 1.5) & (d <= 2.5) & (np.abs((d - 2.0) * np.log(np.maximum(x, 1e-300))) <= 1.0 / 16.0)
    assert near.sum() > 4000 and err[near].max() <= 3.0


@needs_c
def test_special_values_as_the_c_library_gives_them() -> None:
    inf, nan = math.inf, math.nan
    x = np.array([0.0, -0.0, inf, -inf, nan, 709.78, 709.79, 710.0, 1e300, -745.1, -745.2, -746.0, -1e300,
                  -708.5, -720.0, -740.0, 708.0, -708.0])
    got = own_math(EXP, x)
    for v, g in zip(x, got):
        try:
            want = math.exp(v)
        except OverflowError:
            want = inf
        if math.isnan(want):
            assert math.isnan(g)
        else:
            # subnormal results: within an ulp of the smallest subnormal
            assert g == want or abs(g - want) <= 1.5 * math.ulp(want), (v, g, want)
    assert own_math(EXP, np.array([0.0]))[0] == 1.0
    x = np.array([1.0, 0.0, -0.0, -1.0, inf, nan, 5e-324, 1e-310, 2.2250738585072014e-308, 1.7976931348623157e308])
    got = own_math(LOG, x)
    assert got[0] == 0.0 and got[1] == -inf and got[2] == -inf and math.isnan(got[3]) and got[4] == inf
    assert math.isnan(got[5])
    for v, g in zip(x[6:], got[6:]):
        assert abs(g - math.log(v)) <= 1.5 * math.ulp(math.log(v)), (v, g)
    got = own_math(POW, np.array([0.0, 1.0, 1.0, inf]), np.array([2.0036, 2.0036, 0.7, 2.0036]))
    assert got.tolist() == [0.0, 1.0, 1.0, inf]


@needs_c
def test_vector_lanes_give_the_bits_of_the_scalar_code() -> None:
    widths = vector_widths()
    if not widths:
        pytest.skip("no vector lanes on this machine")
    special = np.array([0.0, -0.0, math.inf, -math.inf, 709.9, -745.5, -800.0, 5e-324, 1e-310, 1.0, 0.03])
    for fn, (x, y) in points(seed=9).items():
        x = np.concatenate([x, np.abs(special) if fn in (LOG, POW) else special])
        y = None if y is None else np.concatenate([y, np.full(len(special), 2.0036)])
        alone = own_math(fn, x, y)
        for width in widths:
            # every count modulo the width: the tail of a call runs padded
            for n in (len(x), len(x) - 1, 3):
                lanes = own_math(fn, x[:n], None if y is None else y[:n], lanes=width)
                assert np.array_equal(lanes.view(np.int64), alone[:n].view(np.int64)), (fn, width, n)
