"""Plant fit: do the standard errors cover the truth over seeds, where the model is not the truth?

Three kinds of record: the project's stationary FRF runs (a multisine on a constant-velocity
move of the GMS axis), the docstring's record of :func:`fit_plant` (a broadband force from
rest, integrated with the damping acting on the velocity at the start of each sample, so
the axis accelerates through the record), and the realistic axis (its own simulator, with
a current loop, a one-sample position delay, drift, noise and quantisation).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ident.data.dataset import Dataset
from ident.fitting.plant import MAX_JACKKNIFE_GROUPS, MIN_JACKKNIFE_SEGMENTS, fit_plant, zoh_response
from ident.models.static import CoulombViscous


def _from_rest(seed: int) -> Dataset:
    """The record of fit_plant's docstring: 10 kg, 10 N s/m, 18 N friction, 20 +/- 5 N force."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 20.0, 1e-3)
    u = 20.0 + 5.0 * rng.normal(0, 1, t.size)
    x = np.zeros_like(t)
    v = 0.0
    for k in range(len(t) - 1):
        acc = (u[k] - 10.0 * v - 18.0) / 10.0
        x[k + 1] = x[k] + 1e-3 * v + 0.5e-6 * acc
        v += 1e-3 * acc
    return Dataset(time=t, position=x, force=u)


def _within(value: float, truth: float, stderr: float | None, k: float = 3.0) -> bool:
    return stderr is not None and abs(value - truth) < k * stderr


def test_zoh_response_is_smooth_in_the_damping():
    # the damping's share of the position gain is of the order damping T / mass of it: a
    # closed form losing it to cancellation gives finite differences of noise, and a fit
    # of the damping that stops anywhere in a wide valley
    f, m, c, T = np.array([1.0, 100.0, 400.0]), 10.0, 10.0, 1e-3
    slopes = [(zoh_response(f, m, c + h, T) - zoh_response(f, m, c - h, T)) / (2 * h) for h in (1e-6, 1e-3)]
    assert np.allclose(slopes[0], slopes[1], rtol=1e-4, atol=0.0)


def test_non_stationary_record_from_rest_is_covered():
    hits_m, hits_c, plain_m, jack_wins = 0, 0, 0, 0
    for seed in range(1, 9):
        record = _from_rest(seed)
        res = fit_plant(record, static=CoulombViscous(18.0, 10.0), integration_allowance=True)
        mass, app = res.parameters[0], res.apparent_damping
        hits_m += _within(mass.value, 10.0, mass.stderr)
        hits_c += _within(app.value, 10.0, app.stderr)
        # honest, not blown up: the mass to 0.1 %, the damping to 10 %
        assert mass.relative_stderr < 1e-3 and app.stderr < 1.0
        b = res.uncertainty
        jack_wins += b.jackknife_stderr["damping"] > (b.residual_stderr["damping"] or 0.0)
        # the record's explicit step reads as a mass lower by c T / 2: without the allowance
        # the mass's error bar does not reach the truth
        plain = fit_plant(record, static=CoulombViscous(18.0, 10.0)).parameters[0]
        plain_m += _within(plain.value, 10.0, plain.stderr)
    assert hits_m >= 7 and hits_c >= 7 and plain_m <= 2
    # the start-up shows in the Welch segments: the jackknife, not the residuals, sets the damping's SE
    assert jack_wins >= 6
    # the damping's corner (0.16 Hz) lies below the first fitted point: said, with why
    assert any("damping is poorly determined by the excited band" in w for w in res.summary.warnings)
    assert any("velocity is not steady" in n for n in res.notes)
    budget = res.to_dict()["fit"]["uncertainty"]
    assert set(budget["jackknife_stderr"]) == {"mass", "damping", "delay"}
    assert budget["jackknife_groups"] == res.frf.n_averages and budget["jackknife_replicates"] >= 4
    assert budget["integration_mass"] == pytest.approx(res.apparent_damping.value * 1e-3 / (2 * np.sqrt(3)))


def test_jackknife_groups_and_its_absence():
    record = _from_rest(1)
    # short segments: more than MAX_JACKKNIFE_GROUPS of them, left out in groups of neighbours
    many = fit_plant(record, nperseg=256).uncertainty
    assert many.jackknife_groups == MAX_JACKKNIFE_GROUPS and 4 <= many.jackknife_replicates <= MAX_JACKKNIFE_GROUPS
    # three segments: no jackknife, and the report says the residuals' alone
    few = fit_plant(record, nperseg=8192)
    assert few.frf.n_averages < MIN_JACKKNIFE_SEGMENTS and few.uncertainty.jackknife_stderr == {}
    assert few.uncertainty.jackknife_groups == 0
    assert "too few segments for a jackknife" in few.report()
    assert few.parameters[0].stderr == few.uncertainty.residual_stderr["mass"]


def test_stationary_project_records_stay_covered():
    from ident.data.generators import generate_frf

    factors = []
    for seed in range(8):
        exp = generate_frf(seed=seed)
        res = fit_plant(exp.dataset)
        factors.append(res.uncertainty.correlation_factor)
        mass, app = res.parameters[0], res.apparent_damping
        assert _within(mass.value, exp.truth["parameters"]["mass"]["value"], mass.stderr)
        assert _within(app.value, exp.truth["generator"]["effective_damping"], app.stderr)
        assert mass.relative_stderr < 2e-3 and app.relative_stderr < 0.08
    # the Hann window's neighbouring bins share their errors: the residuals are correlated on some seeds
    assert min(factors) >= 1.0 and max(factors) > 1.3


def test_realistic_axis_with_drive_artifacts_is_covered():
    from ident.data.realistic import RealisticAxis, realistic_record
    from ident.modelfile import model_from_dict

    # current loop (600 Hz), one-sample position delay, drift, noise, quantisation; not
    # cogging, whose position force makes the FRF not that of a mass (refused)
    axis = RealisticAxis().without("cogging")
    for seed in range(4):
        exp = realistic_record("frf", axis, seed=seed)
        static = model_from_dict(exp.truth).model
        v0, dv = exp.truth["generator"]["velocity"], 1e-7
        apparent = float((static.force(v0 + dv) - static.force(v0 - dv)) / (2 * dv))
        res = fit_plant(exp.dataset)
        mass, app = res.parameters[0], res.apparent_damping
        assert _within(mass.value, axis.mass, mass.stderr)
        assert _within(app.value, apparent, app.stderr)
        # the simulator's own structure makes the mass depend on the band: the half-band term sees it
        assert res.uncertainty.band_mass > 0.0


def test_jackknife_counts_failed_replicates_as_missing(monkeypatch):
    import ident.fitting.plant as plant

    record = _from_rest(2)
    plain = plant._fit_log
    calls, kept = [0], []
    groups = fit_plant(record, nperseg=256).uncertainty.jackknife_groups

    def failing(*args, **kwargs):  # the first call is the full fit, then the replicates, then the half-bands
        calls[0] += 1
        if 2 <= calls[0] <= 4:
            raise plant.FitError("made to fail")
        sol = plain(*args, **kwargs)
        if calls[0] <= groups + 1:
            kept.append(sol.values)
        return sol

    monkeypatch.setattr(plant, "_fit_log", failing)
    res = fit_plant(record, nperseg=256)
    b = res.uncertainty
    k = len(kept) - 1  # less the full fit
    assert b.jackknife_groups == groups and b.jackknife_replicates == k == groups - 3
    d = np.array(kept[1:])
    expected = np.sqrt((groups - 1) / k * np.sum((d - d.mean(axis=0)) ** 2, axis=0))
    assert [b.jackknife_stderr[n] for n in ("mass", "damping", "delay")] == pytest.approx(expected, rel=1e-12)
    assert any("3 of the jackknife's 16 replicate fits failed" in n for n in res.notes)


def test_half_band_term_is_the_excess_over_random_error():
    from ident.fitting.plant import _band_terms, _fit_log

    f = np.linspace(5.0, 200.0, 80)
    sigma = np.full(f.size, 1e-3)
    upper = f > np.median(f)
    # the upper half's response is that of a mass 1 % heavier: a model that is not the truth
    H = np.where(upper, zoh_response(f, 10.1, 5.0, 1e-3), zoh_response(f, 10.0, 5.0, 1e-3))
    sol = _fit_log(f, H, sigma, 1e-3, (10.0, 5.0), False)
    band = _band_terms(f, H, sigma, 1e-3, sol, False, 1.0)["mass"]
    assert band == pytest.approx(0.05, rel=0.05)
    # no gap, only noise: the halves differ by their random errors alone, and the term is 0 in
    # about two thirds of the runs (within one standard deviation) and never far beyond them
    exact = zoh_response(f, 10.0, 5.0, 1e-3)
    zeros, sizes = 0, []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        noisy = exact * np.exp(1e-3 * (rng.normal(size=f.size) + 1j * rng.normal(size=f.size)))
        fit = _fit_log(f, noisy, sigma, 1e-3, (10.0, 5.0), False)
        term = _band_terms(f, noisy, sigma, 1e-3, fit, False, 1.0)["mass"]
        zeros += term == 0.0
        sizes.append(term / (fit.stderr_of("mass") or 1.0))
    assert zeros >= 9 and max(sizes) < 6.0
    # a band the model follows: nothing
    exact = zoh_response(f, 10.0, 5.0, 1e-3)
    sol = _fit_log(f, exact, sigma, 1e-3, (10.0, 5.0), False)
    assert _band_terms(f, exact, sigma, 1e-3, sol, False, 1.0) == {"mass": 0.0}


def test_half_band_term_of_the_delay_sees_a_lag_that_the_delay_stands_for():
    from ident.fitting.plant import _band_terms, _fit_log

    f = np.linspace(5.0, 200.0, 80)
    sigma = np.full(f.size, 1e-3)
    w = 2.0 * np.pi * f
    plain = zoh_response(f, 10.0, 5.0, 1e-3)
    # a pure delay of 1 ms: both halves see it, no term
    delayed = plain * np.exp(-1j * w * 1e-3)
    sol = _fit_log(f, delayed, sigma, 1e-3, (10.0, 5.0, 0.0), True)
    assert sol.values[2] == pytest.approx(1e-3, rel=1e-6)
    terms = _band_terms(f, delayed, sigma, 1e-3, sol, True, 1.0)
    assert terms["mass"] < 1e-6 * 10.0 and terms["delay"] < 1e-6 * 1e-3  # rounding of a noise-free fit
    # a first-order lag of 0.8 ms: its apparent delay atan(w tau) / w falls across the band, so the
    # halves disagree, and the term is about half their difference
    lagged = plain / (1.0 + 1j * w * 8e-4)
    sol = _fit_log(f, lagged, sigma, 1e-3, (10.0, 5.0, 0.0), True)
    split = f <= np.median(f)
    halves = [_fit_log(f[p], lagged[p], sigma[p], 1e-3, tuple(sol.values), True, damping=float(sol.values[1])).values[1]
              for p in (split, ~split)]
    terms = _band_terms(f, lagged, sigma, 1e-3, sol, True, 1.0)
    assert terms["delay"] == pytest.approx(0.5 * abs(halves[0] - halves[1]), rel=0.05)
    assert terms["delay"] > 0.05 * sol.values[2]


def test_half_band_term_of_the_delay_is_not_the_upper_halfs_damping_at_its_bound():
    # The shipped FRF record: its damping's corner lies below the band, so fitted free in the upper
    # half it ran to 0 and the delay took its phase (a term of 2.9 us, twice the delay's own
    # standard error, on a simulator without any lag). Held at the full fit's value, the halves
    # agree to their random errors.
    from ident.data import load_record

    res = fit_plant(load_record(Path(__file__).resolve().parents[1] / "data" / "frf.csv"))
    b = res.uncertainty
    assert b.band_compared and b.band_delay < b.residual_stderr["delay"]
    assert res.delay.stderr == pytest.approx(math.hypot(max(b.residual_stderr["delay"], b.jackknife_stderr["delay"]),
                                                        b.band_delay), rel=1e-12)
