"""The least-squares helper: truth recovery, covariance coverage over seeds, the log-scale
chain rule, bounds and held parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ident.errors import FitError, InputError
from ident.fitting.lsq import LeastSquaresResult, fit_least_squares

T = np.linspace(0.0, 1.0, 200)


def _decay(x: np.ndarray) -> np.ndarray:
    return x[0] * np.exp(-T / x[1]) + x[2]


def _fit(y: np.ndarray, **kw) -> LeastSquaresResult:
    return fit_least_squares(lambda x: _decay(x) - y, kw.pop("x0", [1.0, 1.0, 0.0]), lower=[0.0, 1e-4, -10.0],
                             upper=[10.0, 10.0, 10.0], names=("a", "tau", "c"), **kw)


def test_linear_problem_matches_the_normal_equations():
    rng = np.random.default_rng(3)
    x = np.linspace(-1, 2, 30)
    A = np.c_[np.ones_like(x), x, x**2]
    y = A @ [1.0, -2.0, 0.5] + rng.normal(0, 0.1, x.size)
    res = fit_least_squares(lambda p: A @ p - y, np.zeros(3), lower=-np.inf, upper=np.inf, names=("p0", "p1", "p2"))
    coef, rss = np.linalg.lstsq(A, y, rcond=None)[:2]
    assert np.allclose(res.values, coef, rtol=1e-8, atol=1e-10)
    cov = rss[0] / (len(x) - 3) * np.linalg.inv(A.T @ A)
    assert np.allclose(res.covariance, cov, rtol=1e-6)
    assert res.dof == 27 and res.rss == pytest.approx(rss[0])


def test_standard_errors_cover_the_truth_over_seeds():
    truth = np.array([3.0, 0.2, 0.5])
    z = []
    for seed in range(40):
        y = _decay(truth) + np.random.default_rng(seed).normal(0, 0.05, T.size)
        res = _fit(y, log_scale=("tau",))
        z.append((res.values - truth) / res.stderr)
    z = np.array(z)
    # standardised errors: mean 0, spread 1 (40 seeds: loose but falsifiable limits)
    assert np.all(np.abs(z.mean(axis=0)) < 0.5)
    assert np.all((0.7 < z.std(axis=0)) & (z.std(axis=0) < 1.4))


@pytest.mark.parametrize("jac_kind", ["numeric", "analytic", "together"])
def test_log_scale_changes_the_coordinates_not_the_covariance(jac_kind):
    y = _decay(np.array([3.0, 0.2, 0.5])) + np.random.default_rng(0).normal(0, 0.05, T.size)

    def jac(x):
        e = np.exp(-T / x[1])
        return np.c_[e, x[0] * e * T / x[1] ** 2, np.ones_like(T)]

    kw = {"numeric": {}, "analytic": {"jac": jac}}.get(jac_kind, {})
    if jac_kind == "together":
        res_log = fit_least_squares(lambda x: (_decay(x) - y, jac(x)), [1.0, 1.0, 0.0], lower=[0.0, 1e-4, -10.0],
                                    upper=[10.0, 10.0, 10.0], names=("a", "tau", "c"), log_scale=("tau",), jac=True)
    else:
        res_log = _fit(y, log_scale=("tau",), **kw)
    res_lin = _fit(y, jac=jac)
    assert np.allclose(res_log.values, res_lin.values, rtol=1e-6)
    # the chain rule: d tau = tau d ln tau
    assert np.allclose(res_log.covariance, res_lin.covariance, rtol=1e-3)
    assert res_log.condition == pytest.approx(res_lin.condition, rel=1e-3)  # column scaling: same condition


def test_a_parameter_at_its_bound_has_no_standard_error_and_hold_removes_others():
    y = _decay(np.array([3.0, 0.2, -0.5]))
    res = fit_least_squares(lambda x: _decay(x) - y, [1.0, 1.0, 0.5], lower=[0.0, 1e-4, 0.0],
                            upper=[10.0, 10.0, 10.0], names=("a", "tau", "c"))
    assert res.at_bound == ("c",)
    assert res.values[2] == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(res.stderr[2]) and res.stderr_of("c") is None
    assert res.free() == ("a", "tau")
    held = res.hold({"tau"})
    assert held.held == ("tau",) and held.free() == ("a",)
    assert math.isnan(held.stderr[1]) and math.isfinite(held.stderr[0])
    # holding tau removes its correlation with a: a's standard error shrinks
    assert held.stderr[0] < res.stderr[0]


def test_best_of_several_starts_and_errors():
    y = _decay(np.array([3.0, 0.2, 0.5]))
    res = _fit(y, x0=[[9.0, 9.0, 9.0], [2.0, 0.3, 0.0]], log_scale=("tau",))
    assert res.values == pytest.approx([3.0, 0.2, 0.5], rel=1e-6)
    with pytest.raises(FitError, match="no finite residuals"):
        fit_least_squares(lambda x: np.full(5, np.nan), [1.0], lower=[0.0], upper=[2.0], names=("p",))
    with pytest.raises(InputError, match="'x0' parameter"):
        fit_least_squares(lambda x: x, [1.0, 2.0], lower=[0.0], upper=[2.0], names=("p",))
    with pytest.raises(InputError, match="lower bound >= 0"):
        fit_least_squares(lambda x: x, [1.0], lower=[-1.0], upper=[2.0], names=("p",), log_scale=("p",))


def test_the_linearised_block_jackknife_is_the_refit_one_for_a_linear_model() -> None:
    # Leaving each of 10 runs out and refitting gives the jackknife's spread; for a model linear in its
    # parameters the one Gauss-Newton step of block_jackknife is that refit exactly.
    from ident.fitting.static.solve import block_jackknife

    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 300)
    y = 1.0 + 2.0 * t + np.convolve(rng.standard_normal(320), np.ones(20) / 20, "valid")[:300]  # correlated

    def fit(rows):
        return fit_least_squares(lambda p: y[rows] - p[0] - p[1] * t[rows], [[0.0, 0.0]], lower=[-9.0, -9.0],
                                 upper=[9.0, 9.0], names=("a", "b"))

    whole = fit(np.arange(300))
    moves = np.array([fit(np.setdiff1d(np.arange(300), rows)).values for rows in np.array_split(np.arange(300), 10)])
    d = moves - moves.mean(axis=0)
    np.testing.assert_allclose(block_jackknife(whole, 10), 0.9 * d.T @ d, rtol=1e-6)
    assert block_jackknife(whole, 10)[1, 1] > 2.0 * whole.covariance[1, 1]  # the correlation shows
