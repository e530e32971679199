"""fit-gms: reversals, Masing estimates, knots fit, refinement, recovery against the truth, CLI errors.

The recovery tests use shortened pre-sliding records (nested reversals at 0.5 Hz and one
1 mm cycle, about 14 s) so that three noisy seeds run in well under a minute; the full
five-seed study on the default record is benchmarks/bench_fit_gms.py.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from ident.cli import main
from ident.data.dataset import Dataset
from ident.data.generators import generate_presliding
from ident.data.loaders import write_csv
from ident.fitting.gms import (
    FrictionRecord,
    PatternModel,
    fit_gms,
    linear_recurrence,
    measured_friction,
    nrmse,
    simulate_pattern,
)
from ident.fitting.reversals import find_reversals
from ident.fitting.virgin import (
    fit_knots,
    pool_virgin_curves,
    select_elements,
    virgin_curve_estimates,
)
from ident.modelfile import model_to_dict, read_model, write_model
from ident.models import GMS, AsymmetricStribeck, MaxwellSlip, Stribeck

TRUE = GMS()
SHORT = {"amplitudes": (30e-6, 20e-6, 12e-6, 6e-6, 3e-6), "frequency": 0.5, "gross_amplitude": 1e-3, "gross_cycles": 1}
HELD_OUT = {"amplitudes": (25e-6, 15e-6, 8e-6, 4e-6, 2e-6), "frequency": 0.5, "gross_amplitude": 0.0}
U_EVAL = np.linspace(0.0, 30e-6, 601)


def vc_rms_pct(model: GMS) -> float:
    return 100 * float(np.sqrt(np.mean((model.virgin_curve(U_EVAL) - TRUE.virgin_curve(U_EVAL)) ** 2))) / 25.0


# ----------------------------------------------------------------------------- kernels and reversals


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 5))
def test_simulate_pattern_is_the_kernel(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    model = GMS(k=tuple(rng.uniform(1e5, 1e7, n)), alpha=tuple(rng.uniform(0.1, 1, n)), C=float(rng.uniform(1e2, 1e4)))
    t = np.arange(0, 2, 1e-3)
    x = np.round(np.cumsum(rng.normal(0, 1e-6, len(t))) / 5e-9) * 5e-9
    F, modes = simulate_pattern(model, t, x)
    assert np.allclose(F, model.simulate_displacement(t, x).force, atol=1e-10)
    assert set(np.unique(modes)) <= {0, 1, 2, 3}


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 700), n=st.integers(1, 3))
def test_linear_recurrence_is_the_loop(seed: int, m: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.choice([0.0, 1.0, 0.5, 0.999], size=(m, n))
    b = rng.normal(size=(m, n, 2))
    x, ref = np.zeros((n, 2)), np.empty((m, n, 2))
    for j in range(m):
        x = a[j][:, None] * x + b[j]
        ref[j] = x
    assert np.allclose(linear_recurrence(a, b), ref, rtol=1e-12, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 900), n=st.integers(1, 4), c=st.integers(2, 4))
def test_linear_recurrence_of_several_channels_is_each_channel_alone(seed: int, m: int, n: int, c: int) -> None:
    # The channels of an element share its factor; the many-channel path (one wide scan) must
    # give each channel bit for bit what the one-channel path gives it.
    rng = np.random.default_rng(seed)
    a = rng.choice([0.0, 1.0, 0.5, 0.999], size=(m, n))
    b = rng.normal(size=(m, n, c))
    x = linear_recurrence(a, b)
    for j in range(c):
        assert np.array_equal(x[:, :, j], linear_recurrence(a, b[:, :, j:j + 1])[:, :, 0])


class CasadiPatternModel(PatternModel):
    """The same fixed-pattern recursion built in casadi (``mapaccum``) with its AD Jacobian.

    The reference the hand-derived sensitivities of :class:`PatternModel` are tested
    against; too slow for whole records (``O(m N^2)``, seconds per Jacobian on 60k samples).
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


def _small_record():
    t = np.arange(0, 3, 1e-3)
    x = np.where(t < 1.5, 2e-5 * np.sin(2 * np.pi * t), 1e-3 * np.sin(np.pi * t))
    x = np.round(x / 5e-9) * 5e-9  # quantised: zero-velocity steps, jitter reversals
    F = TRUE.simulate_displacement(t, x).force
    return FrictionRecord(t, x, F, np.gradient(x, t), 0.0, 0.0, 100.0)


@pytest.mark.parametrize("fit_sum_W", [False, True])
@pytest.mark.parametrize("fit_C", [False, True])
@pytest.mark.parametrize("asymmetric", [False, True])
def test_hand_derived_sensitivities_are_casadis_ad(fit_sum_W: bool, fit_C: bool, asymmetric: bool) -> None:
    """The numpy forward sensitivities of the fixed-pattern recursion against casadi's AD of it."""
    static = AsymmetricStribeck(Stribeck(), Stribeck(F_c=18.0, F_s=24.0, v_s=1e-3, delta=1.5, sigma_2=40.0)) \
        if asymmetric else Stribeck()
    rec = _small_record()
    start = GMS(k=(1.2e7, 0.9e6, 2.2e5), alpha=(0.45, 0.35, 0.2), C=1000.0, static=static)
    args = (rec, static, np.array(start.k), np.array(start.W), start.C, fit_sum_W, fit_C)
    fast, ref = PatternModel(*args), CasadiPatternModel(*args)
    modes = simulate_pattern(start, rec.time, rec.position)[1]
    fast.set_pattern(modes)
    ref.set_pattern(modes)
    th = np.random.default_rng(1).normal(0, 0.05, fast.n_p)
    rows = np.arange(0, rec.n_samples, 7)
    (y, J), (y_ref, J_ref) = fast.jacobian(th, rows), ref.jacobian(th, rows)
    assert np.allclose(y, y_ref, rtol=0, atol=1e-11)
    assert np.allclose(J, J_ref, rtol=0, atol=1e-12 * np.abs(J_ref).max())


@pytest.mark.parametrize("scale", [1e-3, 3e-2, 0.5])
def test_pattern_update_gives_the_exact_kernel(scale: float) -> None:
    """Re-read pattern (vectorised fixed point, or the fallback) = the kernel's forces."""
    rec = _small_record()
    start = GMS(k=(1.2e7, 0.9e6, 2.2e5), alpha=(0.45, 0.35, 0.2), C=1000.0)
    pm = PatternModel(rec, start.static, np.array(start.k), np.array(start.W), start.C, True, True)
    pm.set_pattern(simulate_pattern(start, rec.time, rec.position)[1])
    th = np.random.default_rng(2).normal(0, scale, pm.n_p)
    changed = pm.update_pattern(th)
    exact = pm.model(th).simulate_displacement(rec.time, rec.position).force
    assert changed > 0 or scale < 1e-2
    assert np.max(np.abs(pm.simulate(th) - exact)) < 1e-9


@settings(max_examples=20, deadline=None)
@given(amps=st.lists(st.floats(2e-6, 40e-6), min_size=1, max_size=5), seed=st.integers(0, 1000))
def test_reversals_survive_noise_and_quantisation(amps: list[float], seed: int) -> None:
    """One reversal per half-stroke: none lost, none added by 5 nm quantisation and 2 nm noise."""
    rng = np.random.default_rng(seed)
    points = [0.0]
    for a in amps:
        points += [a, -a]
    x_parts = []
    for p0, p1 in itertools.pairwise(points):
        s = np.linspace(0, 1, 500, endpoint=False)
        x_parts.append(p0 + (p1 - p0) * 0.5 * (1 - np.cos(np.pi * s)))
    x = np.r_[np.zeros(100), np.concatenate(x_parts), np.full(100, points[-1])]
    x = np.round((x + rng.normal(0, 2e-9, len(x))) / 5e-9) * 5e-9
    t = np.arange(len(x)) * 1e-3
    rv = find_reversals(t, x)
    assert len(rv.reversals) == len(points) - 2
    got = np.array([r.position for r in rv.reversals])
    assert np.allclose(got, points[1:-1], atol=2e-8)
    assert rv.starts_at_rest and rv.branches[0].from_rest


def test_masing_estimates_of_an_exact_maxwell_slip_are_its_virgin_curve() -> None:
    m = MaxwellSlip(k=(1e7, 2e6, 4e5), W=(10.0, 6.0, 4.0))
    t = np.arange(0, 8, 1e-3)
    amp = np.where(t < 2, 3e-5, np.where(t < 4, 1.5e-5, 6e-6))
    x = amp * np.sin(np.pi * np.clip(t - 0.5, 0, None))
    F = m.simulate_displacement(t, x).force
    est = virgin_curve_estimates(x, F, find_reversals(t, x))
    assert len(est) >= 5
    for e in est:
        assert np.allclose(e.force, m.virgin_curve(e.u), atol=1e-9)


# ----------------------------------------------------------------------------- virgin curve and knots


@pytest.fixture(scope="module")
def default_record():
    exp = generate_presliding(seed=0)
    return measured_friction(exp.dataset, mass=20.0)


def test_stribeck_correction_lifts_the_top_of_gross_sliding_branches(default_record) -> None:
    rec = default_record
    rv = find_reversals(rec.time, rec.position)
    raw = virgin_curve_estimates(rec.position, rec.friction, rv)
    corrected = virgin_curve_estimates(rec.position, rec.friction, rv, static=Stribeck(), velocity=rec.velocity)
    gross = [i for i, e in enumerate(raw) if e.u[-1] > 200e-6]
    assert len(gross) >= 3
    u = np.array([40e-6])
    naive = np.array([float(np.interp(u, raw[i].u, raw[i].force)[0]) for i in gross])
    fixed = np.array([float(np.interp(u, corrected[i].u, corrected[i].force)[0]) for i in gross])
    print(f"virgin curve at 40 um from gross-sliding branches: naive {naive.round(3)}, corrected {fixed.round(3)} N")
    assert np.all(naive < 0.97 * 25.0)          # the naive Masing curve sits 3-5 % low
    assert np.all(np.abs(fixed / 25.0 - 1) < 0.01)
    pooled = pool_virgin_curves(corrected, rv.resolution)
    fit = fit_knots(pooled, 4, sum_W=25.0)
    assert vc_rms_pct(GMS.from_elements(fit.k, fit.W, 2000.0, Stribeck())) < 0.5
    assert select_elements(pooled, max_elements=6, sum_W=25.0).chosen == 4


@pytest.mark.parametrize("n", [3, 8])
def test_knots_fit_meets_sum_W_by_construction(default_record, n: int) -> None:
    """sum W = F_s exactly (to rounding), whatever the solver's tolerance; its miss is reported."""
    rec = default_record
    rv = find_reversals(rec.time, rec.position)
    pooled = pool_virgin_curves(virgin_curve_estimates(rec.position, rec.friction, rv, static=Stribeck(),
                                                       velocity=rec.velocity), rv.resolution)
    F_s = 25.0 * (1 + 1.7e-5)  # a static level the knots do not hit by themselves
    fit = fit_knots(pooled, n, sum_W=F_s)
    print(f"N = {n}: solver residual {fit.sum_W_residual:.3g} N, sum W - F_s = {sum(fit.W) - F_s:.3g} N")
    assert abs(sum(fit.W) - F_s) <= 1e-12 * F_s
    assert fit.to_dict()["sum_W_residual"] == fit.sum_W_residual
    assert GMS.from_elements(fit.k, fit.W, 2000.0, Stribeck(F_s=F_s)).n_elements == n


def test_the_plateau_and_the_presliding_range_are_read_where_several_branches_cover() -> None:
    """Five Masing branches to 10 um and the loading from rest to 40 um, whose tail past 10 um
    (alone on the grid) dips and rises to 23 N: the plateau is the curve's 20 N and the range
    its 5 um, not the single tail's level and its far end."""
    from ident.fitting.reversals import Branch
    from ident.fitting.virgin import VirginEstimate, covered_extent

    m = MaxwellSlip(k=(1e7, 2e6), W=(10.0, 10.0))  # saturates at 5 um, 20 N
    short = np.linspace(0.0, 10e-6, 201)
    long = np.linspace(0.0, 40e-6, 801)
    beyond = np.clip(long - 10e-6, 0.0, None) / 30e-6
    tail = m.virgin_curve(long) - 2.0 * np.sin(np.pi * beyond) + 3.0 * beyond
    estimates = [VirginEstimate(Branch(0, 200, 1, 0.0, False, 1e-5, math.inf, True), short, m.virgin_curve(short))
                 for _ in range(5)]
    estimates.append(VirginEstimate(Branch(0, 800, 1, 0.0, True, 4e-5, math.inf, True), long, tail))
    assert covered_extent(estimates) == pytest.approx(10e-6)
    pooled = pool_virgin_curves(estimates, resolution=5e-9)
    assert pooled.top == pytest.approx(20.0, rel=1e-6)
    assert pooled.u_saturation == pytest.approx(4.975e-6, rel=0.02)  # 99.5 % of 20 N
    assert pooled.u[-1] <= 10e-6 and pooled.count.min() >= 2
    assert pooled.presliding_resolved and pooled.first_level < 0.01


def test_a_flat_attraction_cost_keeps_the_models_c() -> None:
    """Nothing slips (1 nm strokes): the cost does not change with C, and its grid minimum means
    nothing; the C of the model searched from is kept, not at a bound."""
    from dataclasses import replace

    from ident.fitting.gms import fit_attraction

    t = np.arange(0.0, 2.0, 1e-3)
    x = 1e-9 * np.sin(np.pi * t)
    F = TRUE.simulate_displacement(t, x).force
    rec = FrictionRecord(t, x, F, np.gradient(x, t), 0.0, 0.0, 100.0)
    fit = fit_attraction(replace(TRUE, C=1234.0), rec)
    costs = [c for _, c in fit.grid]
    assert max(costs) - min(costs) <= 1e-9 * max(max(costs), 1e-30)
    assert (fit.C, fit.identifiable, fit.at_bound) == (1234.0, False, False)


def _thinned(dataset: Dataset, fraction: float, seed: int) -> Dataset:
    keep = np.random.default_rng(seed).random(len(dataset.time)) >= fraction
    keep[0] = keep[-1] = True
    return Dataset(time=dataset.time[keep], position=dataset.position[keep], force=dataset.force[keep],
                   source="thinned.csv")


def test_missing_rows_are_named(capsys) -> None:
    """A record with 30 % of its rows missing (non-uniform time) fits with a warning naming the figure."""
    exp = generate_presliding(seed=0, amplitudes=(25e-6, 8e-6, 3e-6), frequency=0.5, gross_amplitude=0.0)
    assert measured_friction(exp.dataset, mass=20.0).warnings == ()
    rec = measured_friction(_thinned(exp.dataset, 0.3, 1), mass=20.0)
    assert len(rec.warnings) == 1 and rec.warnings[0].startswith("thinned.csv: time: non-uniform grid: ")
    share = float(rec.warnings[0].split("samples (")[1].split(" %)")[0])
    assert 28 < share < 32  # the share of rows removed
    fit = fit_gms(rec, Stribeck(), elements=2, refine=False, compare=False)
    assert rec.warnings[0] in fit.warnings and rec.warnings[0] in fit.report()


def test_a_record_of_an_axis_without_pre_sliding_is_said_to_have_none() -> None:
    """A pre-sliding plan run on a static map (the axis sticks at each reversal and slides off): the
    friction swings with the position at rest, so the fit says that the record holds no pre-sliding,
    not that the static model is wrong; a GMS axis' record gets no such warning."""
    from ident.data.plan import make_plan, simulate_plan
    from ident.models import AxisPlant

    static = Stribeck(F_c=20.0, F_s=25.0)
    plan = make_plan("presliding")
    said = {}
    for name, friction in (("static", static), ("gms", GMS(static=static))):
        exp = simulate_plan(plan, plant=AxisPlant(friction=friction), seed=0)
        fit = fit_gms(measured_friction(exp.dataset, mass=20.0), static, elements=1, compare=False)
        said[name] = fit.warnings
    assert [w for w in said["static"] if w.startswith("no pre-sliding in the record: at the median reversal")]
    assert not [w for w in said["static"] if "differs from the static model" in w or "--delay auto" in w
                or "further apart in time" in w]
    assert not [w for w in said["gms"] if "no pre-sliding" in w]
    # A delay estimated on it is the stick's edge, not the drive's (the record has none): said so.
    exp = simulate_plan(plan, plant=AxisPlant(friction=static), seed=0)
    fit = fit_gms(measured_friction(exp.dataset, mass=20.0), static, elements=1, compare=False, delay="auto")
    assert [w for w in fit.warnings if w.startswith("the delay estimated (delay auto: ") and "is not the drive's" in w]


# ----------------------------------------------------------------------------- recovery over seeds


@pytest.fixture(scope="module")
def seed_fits():
    fits = []
    for seed in (0, 1, 2):
        rec = measured_friction(generate_presliding(seed=seed, **SHORT).dataset, mass=20.0)
        held = measured_friction(generate_presliding(seed=100 + seed, **HELD_OUT).dataset, mass=20.0)
        fits.append(fit_gms(rec, Stribeck(), elements=4, held_out=[("held-out", held)], compare=(seed == 0)))
    return fits


def test_refined_gms_recovers_the_truth_over_seeds(seed_fits) -> None:
    for fit in seed_fits:
        assert not any("not uniform" in w for w in fit.warnings)
        assert fit.stage == "refined"
        m = fit.model
        k_err = np.abs(np.array(m.k) / TRUE.k - 1)
        W_err = np.abs(np.array(m.W) / np.array(TRUE.W) - 1)
        print(f"refined: virgin RMS {vc_rms_pct(m):.4f} % F_s, k {100 * k_err.round(4)} %, W {100 * W_err.round(4)} %, "
              f"C {m.C:.0f} N/s, held-out NRMSE {100 * fit.validations['refined'][1].nrmse:.3f} %; knots stage: "
              f"virgin RMS {vc_rms_pct(fit.knots_model):.3f} %, NRMSE {100 * fit.validations['knots'][1].nrmse:.3f} %")
        assert vc_rms_pct(m) < 0.2
        assert abs(sum(m.W) / 25.0 - 1) < 0.005
        assert k_err.max() < 0.05 and W_err.max() < 0.05
        assert abs(m.C / TRUE.C - 1) < 0.2
        assert fit.validations["refined"][1].nrmse < 0.01
        # The refinement improves on the knots stage, which is already near (it is the start).
        assert fit.validations["refined"][0].nrmse < fit.validations["knots"][0].nrmse
        assert vc_rms_pct(fit.knots_model) < 1.0


def test_level_shift_of_a_direction_dependent_map_is_recovered() -> None:
    # Truth: the test GMS on a direction-dependent map. Given that map with both directions'
    # friction shifted by -0.08 N (the positive levels down, the negative magnitudes up: what
    # a constant-velocity fit leaves when its position force is slightly off), the search
    # finds +0.08 N back from the pre-sliding record; a symmetric map is left alone.
    from dataclasses import replace

    from ident.fitting.gms.refinement import fit_level_shift, shifted_levels

    exp = generate_presliding(seed=5, **SHORT)
    rec = measured_friction(exp.dataset, mass=20.0)
    sides = AsymmetricStribeck(Stribeck(F_c=22.0, F_s=27.0), Stribeck(F_c=19.0, F_s=24.0))
    truth = replace(TRUE, static=sides)
    F = truth.simulate_displacement(rec.time, rec.position).force
    F = F + np.random.default_rng(1).normal(0.0, 0.05, len(F))
    noisy = FrictionRecord(rec.time, rec.position, F, rec.velocity, 20.0, 0.0, rec.cutoff_hz)
    found = fit_level_shift(replace(truth, static=shifted_levels(sides, -0.08)), noisy)
    print(f"shift found {found:+.4f} N (truth +0.08)")
    assert abs(found - 0.08) < 0.01
    assert fit_level_shift(TRUE, noisy) == 0.0


def test_one_thread_gives_the_same_fit(seed_fits) -> None:
    # fit_gms runs the knots fit's starts and the LuGre/Dahl fits in threads by default; in the
    # calling thread alone every number must be the same.
    rec = seed_fits[0].record
    held = seed_fits[0].held_out
    alone = fit_gms(rec, Stribeck(), elements=4, held_out=[("held-out", held[0])], compare=True, max_workers=1)
    assert alone.model == seed_fits[0].model and alone.knots == seed_fits[0].knots
    assert alone.comparison.to_dict() == seed_fits[0].comparison.to_dict()


def test_comparison_table_ranks_gms_first(seed_fits) -> None:
    table = seed_fits[0].comparison
    held = {r.model: r.validations[1].nrmse for r in table.rows}
    print(table.report())
    assert list(held) == ["gms", "lugre", "dahl", "static"]
    assert held["gms"] < 0.01 < held["lugre"] < held["static"]
    assert held["dahl"] > held["gms"]
    assert all(math.isfinite(v) for v in held.values())


def test_model_document_follows_the_contract(seed_fits, tmp_path) -> None:
    fit = seed_fits[1]
    path = tmp_path / "gms.json"
    write_model(path, fit.model_document(plant={"mass": 20.0, "offset": 0.0}))
    doc = json.loads(path.read_text())
    assert doc["model"] == "gms" and doc["format"] == "ident-model"
    for name in ("k", "alpha", "W", "C", "F_c", "F_s", "v_s", "delta", "sigma_2"):
        assert name in doc["parameters"]
    assert len(doc["parameters"]["k"]["stderr"]) == 4 and doc["parameters"]["C"]["stderr"] > 0
    back = read_model(path).model
    assert np.allclose(back.k, fit.model.k) and math.isclose(back.C, fit.model.C)


def test_figure_draws_the_stored_predictions(seed_fits) -> None:
    """The fit's figure draws what the fit carries: the predictions its validations came from."""
    fit = seed_fits[0]
    refined = fit.prediction("refined")
    assert np.array_equal(refined, fit.model.simulate_displacement(fit.record.time, fit.record.position).force)
    fig = fit.plot()
    assert len(fig.axes) == 6
    from test_plotting_figures import assert_texts_fit  # the fixed margins hold the texts

    fig.canvas.draw()
    assert_texts_fit(fig)
    drawn = fig.axes[2].lines[1].get_ydata()  # stage 2 hysteresis: measured, then the refined loop
    shown = np.isfinite(drawn)
    assert shown.sum() > 100 and np.array_equal(drawn[shown], refined[shown])


def test_gms_fitting_never_imports_report() -> None:
    """The GMS fit and its figures stand below the report layer (no import of it, not even lazily)."""
    import ident.fitting

    root = Path(ident.fitting.__file__).parent
    files = [*(root / "gms").glob("*.py"), *(root / name for name in ("virgin.py", "reversals.py", "dynamic.py"))]
    assert len(files) >= 10
    offenders = [str(p.relative_to(root)) for p in files if "ident.report" in p.read_text()]
    assert offenders == []


def test_nrmse_definition() -> None:
    assert nrmse([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 0.0
    assert math.isclose(nrmse([2.0, 2.0, 2.0], [1.0, 2.0, 3.0]), 1.0)


# ----------------------------------------------------------------------------- command line


@pytest.fixture()
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_model(tmp_path / "fitting" / "static.json", model_to_dict(Stribeck(), plant={"mass": 20.0}))
    return tmp_path


def _record(path, t, x, force) -> None:
    write_csv(Dataset(time=t, position=x, force=force), path)


def test_cli_missing_static_model(workdir, capsys) -> None:
    exp = generate_presliding(seed=0, amplitudes=(20e-6,), frequency=1.0, gross_amplitude=0.0)
    write_csv(exp.dataset, workdir / "rec.csv")
    code = main(["fit-gms", "rec.csv", "--static", "nothing/static.json"])
    err = capsys.readouterr().err
    print(err)
    assert code == 2 and "run `ident fit-static" in err and "nothing/static.json" in err
    assert len(err.strip().splitlines()) == 1


def test_cli_missing_default_record(workdir, capsys) -> None:
    assert main(["fit-gms"]) == 2
    err = capsys.readouterr().err
    assert "data/presliding.csv" in err and "ident generate presliding" in err


def test_cli_no_reversals(workdir, capsys) -> None:
    t = np.arange(0, 2, 1e-3)
    _record(workdir / "ramp.csv", t, 1e-3 * t, np.full_like(t, 20.0))
    assert main(["fit-gms", "ramp.csv", "--quiet"]) == 2
    err = capsys.readouterr().err
    print(err)
    assert "no velocity reversals" in err and "ramp.csv" in err


def test_cli_no_presliding_range(workdir, capsys) -> None:
    """A fast triangle wave: the friction flips within a few samples of each reversal."""
    t = np.arange(0, 4, 1e-3)
    x = 1e-3 * (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * 1.0 * t))
    F = TRUE.simulate_displacement(t, x).force
    _record(workdir / "fast.csv", t, x, F)
    assert main(["fit-gms", "fast.csv", "--quiet", "--mass", "0"]) == 2
    err = capsys.readouterr().err
    print(err)
    assert "fast.csv: no pre-sliding range" in err


def test_cli_more_elements_than_the_data_support(workdir, capsys) -> None:
    t = np.arange(0, 3, 1e-3)
    x = 1e-3 * np.sin(2 * np.pi * 2.0 * t) * (t > 0.5)
    F = TRUE.simulate_displacement(t, x).force
    _record(workdir / "quick.csv", t, x, F)
    assert main(["fit-gms", "quick.csv", "--quiet", "--mass", "0", "--elements", "20"]) == 2
    err = capsys.readouterr().err
    print(err)
    assert "quick.csv: --elements 20: the data support at most" in err


def test_cli_bad_elements_value(workdir, capsys) -> None:
    exp = generate_presliding(seed=0, amplitudes=(20e-6,), frequency=1.0, gross_amplitude=0.0)
    write_csv(exp.dataset, workdir / "rec.csv")
    assert main(["fit-gms", "rec.csv", "--elements", "0", "--quiet"]) == 2
    assert "must be an int in [1, 20] or 'auto'. Got '0' instead." in capsys.readouterr().err


def test_cli_fit_writes_model_and_plot(workdir, capsys) -> None:
    exp = generate_presliding(seed=3, amplitudes=(25e-6, 10e-6, 4e-6), frequency=1.0, gross_amplitude=0.0)
    held = generate_presliding(seed=4, amplitudes=(20e-6, 5e-6), frequency=1.0, gross_amplitude=0.0)
    write_csv(exp.dataset, workdir / "data" / "presliding.csv")
    write_csv(held.dataset, workdir / "held.csv")
    code = main(["fit-gms", "--elements", "4", "--validate-on", "held.csv", "--plot", "gms.png", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert (workdir / "fitting" / "gms.json").exists() and (workdir / "gms.png").stat().st_size > 10_000
    assert "held.csv" in out and "[[model comparison]]" in out
    doc = read_model(workdir / "fitting" / "gms.json")
    assert doc.model.n_elements == 4 and doc.fit["validation"]["refined"][1]["nrmse"] < 0.01


def test_branches_of_both_directions_pool_onto_one_curve_with_a_direction_dependent_map() -> None:
    """Elements of shared k_i break at alpha_i F_s,d / k_i: every branch, scaled back by its
    direction's level ratio in force and displacement, is the reference virgin curve."""
    static = AsymmetricStribeck(Stribeck(F_c=22.0, F_s=28.0), Stribeck(F_c=19.0, F_s=24.0))
    truth = GMS.from_elements((6e6, 2.5e6, 1e6, 3e5), (8.0, 9.0, 7.0, 4.0), 1e6, static)
    t = np.arange(0.0, 12.0, 1e-3)
    x = 30e-6 * np.sin(2 * np.pi * 0.25 * np.clip(t - 0.5, 0, None)) * np.exp(-0.1 * np.clip(t - 0.5, 0, None))
    rec = FrictionRecord(t, x, truth.simulate_displacement(t, x).force, np.gradient(x, t), 20.0, 0.0, 100.0)
    rv = find_reversals(rec.time, rec.position)
    est = virgin_curve_estimates(rec.position, rec.friction, rv, static=static, velocity=rec.velocity)
    assert {e.branch.direction for e in est} == {-1, 1} and len(est) >= 4
    u = np.array([1e-6, 3e-6, 8e-6])
    reference = truth.virgin_curve(u)  # sum min(k u, W), sum W = F_s of the positive side
    for e in est:
        inside = u <= e.u[-1]
        got = np.interp(u[inside], e.u, e.force)
        print(f"{e.label} (direction {e.branch.direction:+d}): {got.round(3)} against {reference[inside].round(3)} N")
        assert np.all(np.abs(got - reference[inside]) < 0.005 * 28.0)
    pooled = pool_virgin_curves(est, rv.resolution)
    fit = fit_knots(pooled, 4, sum_W=28.0)
    assert np.allclose(fit.k, truth.k, rtol=0.03) and np.allclose(fit.W, truth.W, rtol=0.03)


def test_a_jittered_record_made_in_memory_warns_once(tmp_path) -> None:
    # A file's reader warns of a non-uniform grid; a record made in memory had none, so
    # measured_friction does (and does not repeat a reader's warning).
    import warnings

    from ident.data.dataset import Dataset
    from ident.data.loaders import load_record, write_csv
    from ident.data.records import DataWarning
    from ident.fitting.gms import measured_friction

    t = np.sort(np.arange(0.0, 2.0, 1e-3) + np.random.default_rng(0).uniform(-2e-4, 2e-4, 2000))
    record = Dataset(time=t, position=1e-5 * np.sin(t), force=np.sin(t))
    with pytest.warns(DataWarning, match="non-uniform grid.*resample the record"):
        measured_friction(record, 20.0)
    path = write_csv(record, tmp_path / "jitter.csv")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        measured_friction(load_record(path), 20.0)
    assert sum("non-uniform" in str(w.message) for w in caught) == 1


# ----------------------------------------------------------------------------- figures of the selection and LuGre/Dahl


def _branch_estimate(y_of_u: Any) -> Any:
    from ident.fitting.reversals import Branch
    from ident.fitting.virgin import VirginEstimate

    u = np.linspace(0, 6e-5, 601)
    return VirginEstimate(Branch(0, 600, 1, 0.0, True, 6e-5, math.inf, True), u, y_of_u(u))


def test_element_selection_figure_draws_the_residual_curve_and_the_choice() -> None:
    from ident.errors import InputError
    from ident.plotting import new_figure
    from ident.units import ROTARY

    pooled = pool_virgin_curves([_branch_estimate(lambda u: np.minimum(1e7 * u, 10.0) + np.minimum(1e6 * u, 10.0)
                                                  + np.minimum(2e5 * u, 5.0))], 5e-9)
    selection = select_elements(pooled, max_elements=5)
    fig = selection.plot()
    assert type(fig).__name__ == "Figure" and len(fig.axes) == 1
    ax = fig.axes[0]
    curve, chosen, limit = ax.get_lines()
    assert curve.get_xdata().tolist() == [f.n_elements for f in selection.fits]
    assert chosen.get_xdata().tolist() == [selection.chosen] and chosen.get_ydata()[0] == selection.best.rms
    # the knee rule's limit, the first fit below it the chosen one
    from ident.fitting.virgin import KNEE_FACTOR, KNEE_FLOOR

    assert limit.get_ydata()[0] == selection.limit == max(KNEE_FACTOR * min(curve.get_ydata()), KNEE_FLOOR * pooled.top)
    assert [f.n_elements for f in selection.fits if f.rms <= selection.limit][0] == selection.chosen
    assert ax.get_xlabel() == "elements N [-]" and ax.get_ylabel() == "RMS residual [N]"
    assert ax.get_yscale() == "log"  # the residuals of this curve span decades
    assert "knee of the residual curve" in ax.get_title().replace("\n", " ")
    assert any(t.get_text().startswith(f"chosen: N = {selection.chosen}") for t in ax.get_legend().get_texts())
    # into a given Axes (or a sequence of one), in the units of the axis kind; a grid is refused
    fig2, axes = new_figure(1, 2)
    assert selection.plot(ax=axes[0, 0], units=ROTARY) is fig2 and selection.plot(ax=[axes[0, 1]]) is fig2
    assert axes[0, 0].get_ylabel() == "RMS residual [N m]"
    with pytest.raises(InputError, match="draws one panel"):
        selection.plot(ax=axes)


def test_dynamic_fit_figure_draws_the_fitted_loop_with_its_parameters() -> None:
    from ident.errors import InputError
    from ident.fitting.dynamic import fit_dahl, fit_lugre
    from ident.models import CoulombViscous, Dahl, LuGre
    from ident.plotting import new_figure
    from ident.units import ROTARY

    t = np.arange(0, 2, 1e-3)
    x = 2e-5 * np.sin(np.pi * t)
    true = LuGre(sigma_0=2e6, sigma_1=1000.0, static=Stribeck())
    rec = FrictionRecord(t, x, true.simulate_displacement(t, x).force, np.gradient(x, t), 0.0, 0.0, 100.0)
    fit = fit_lugre(rec, Stribeck(), sigma_0_start=5e6)
    fig = fit.plot()
    assert type(fig).__name__ == "Figure" and len(fig.axes) == 1
    ax = fig.axes[0]
    assert ax.get_xlabel() == "displacement [um]" and ax.get_ylabel() == "friction [N]"
    loop, slope, *levels = ax.get_lines()
    assert len(levels) == 2
    force = loop.get_ydata()
    # from rest to the steady sliding levels of both directions (F_s at a crawl), five pre-sliding displacements wide
    assert force[0] == 0.0 and np.isclose(force.max(), Stribeck().F_s, rtol=1e-3)
    assert np.isclose(force.min(), -Stribeck().F_s, rtol=1e-3)
    assert np.isclose(loop.get_xdata().max(), 5 * Stribeck().F_s / fit.model.sigma_0 * 1e6)
    assert np.isclose(np.diff(slope.get_ydata())[0] / np.diff(slope.get_xdata())[0] * 1e6, fit.model.sigma_0)
    title = ax.get_title().replace("\n", " ")
    assert title.startswith("LuGre fit: RMSE") and "sigma_1 = " in title and "N s/m" in title
    # a Dahl fit on a rotary axis into a given Axes; a grid is refused
    dahl_true = Dahl(sigma_0=3e6, delta_d=1.5, static=CoulombViscous(20.0, 0.0))
    rec = FrictionRecord(t, x, dahl_true.simulate_displacement(t, x).force, np.gradient(x, t), 0.0, 0.0, 100.0)
    dahl = fit_dahl(rec, CoulombViscous(20.0, 0.0), sigma_0_start=1e7)
    fig2, axes = new_figure(1, 2)
    assert dahl.plot(ax=axes[0, 0], units=ROTARY) is fig2 and dahl.plot(ax=[axes[0, 1]]) is fig2
    assert axes[0, 0].get_xlabel() == "displacement [urad]" and axes[0, 0].get_ylabel() == "friction [N m]"
    assert "N m/rad" in axes[0, 0].get_title().replace("\n", " ")
    with pytest.raises(InputError, match="draws one panel"):
        dahl.plot(ax=axes)


def test_comparison_table_shows_a_long_held_out_name_in_full_and_keeps_its_columns_aligned():
    """A held-out file's name longer than a cell (realistic_presliding_heldout.csv) heads its column in full,
    and every cell ends where its header does."""
    from ident.fitting.dynamic import ComparisonRow, ComparisonTable
    from ident.fitting.gms.prediction import Validation

    labels = ("fit record", "realistic_presliding_heldout.csv")
    rows = tuple(ComparisonRow(model, n, tuple(Validation(label, e * (1 + j), r, 100)
                                               for j, label in enumerate(labels)))
                 for model, n, e, r in (("gms", 24, 0.00432, 0.0902), ("static", 0, 1.10728, 23.1)))
    lines = ComparisonTable(rows, {}, {}).report().splitlines()
    head = lines[1]
    assert head.endswith(" realistic_presliding_heldout.csv") and head.split()[-2:] == ["record", labels[1]]
    cells = (("0.432 ( 0.0902)", "0.864 ( 0.0902)"), ("110.728 (   23.1)", "221.456 (   23.1)"))
    for line, values in zip(lines[2:4], cells):
        assert line.endswith(values[1]) and len(line) == len(head)
        assert line.index(values[0]) + len(values[0]) == head.index("fit record") + len("fit record")


def test_a_bad_elements_option_is_refused_before_the_record_loads(tmp_path, capsys):
    record = Path(__file__).resolve().parents[1] / "data" / "presliding.csv"
    assert main(["fit-gms", str(record), "--elements", "0", "--out", str(tmp_path / "g.json")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().endswith("--elements must be an int in [1, 20] or 'auto'. Got '0' instead.")


def test_a_delay_given_far_beyond_a_drives_is_questioned() -> None:
    # A delay of 60 samples (a drive has a few): said in a warning, the fit going on.
    from ident.data.loaders import load_record

    record = measured_friction(load_record(Path(__file__).resolve().parents[1] / "data" / "presliding.csv"),
                               mass=20.0)
    fit = fit_gms(record, Stribeck(), elements=1, refine=False, compare=False, delay=0.06)
    assert [w for w in fit.warnings if w.startswith("the delay given (60 ms, 60 samples) is far beyond a drive's")]
    plain = fit_gms(record, Stribeck(), elements=1, refine=False, compare=False, delay=2e-3)
    assert not [w for w in plain.warnings if "far beyond a drive's" in w]


def test_a_timing_of_most_of_a_sample_advises_estimating_the_delay() -> None:
    # The shipped record with its force logged 0.6 samples late: the refined timing takes it (+0.59
    # samples, 3 standard errors and more) and the fit advises --delay auto short of the timing's bound;
    # the record as generated (its own 0.05 sample) gets no such advice.
    from dataclasses import replace

    from ident.data.delay import fractional_shift
    from ident.data.loaders import load_record

    record = load_record(Path(__file__).resolve().parents[1] / "data" / "presliding.csv")
    static = read_model(Path(__file__).resolve().parents[1] / "fitting" / "static.json").model
    said = {}
    for shift in (0.0, 0.6):
        shifted = replace(record, force=fractional_shift(record.force, shift)) if shift else record
        fit = fit_gms(measured_friction(shifted, mass=20.0), static, elements=4, compare=False)
        said[shift] = [w for w in fit.warnings if w.startswith("the timing of the friction against the position is")]
    assert said[0.0] == []
    assert len(said[0.6]) == 1 and said[0.6][0].endswith("that far apart in time; try --delay auto")
