"""The GMS fit's standard errors cover the truth where the model is the truth (the default axis).

benchmarks/bench_gms_coverage.py runs the same over ten seeds and with the demo's fitted static
map and mass (benchmarks/RESULTS.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from ident.data.generators import MeasurementSetup, generate_presliding
from ident.fitting.gms import fit_gms, measured_friction
from ident.models.plant import default_axis

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def fits() -> list:
    truth = default_axis()
    return [fit_gms(measured_friction(generate_presliding(seed=s).dataset, truth.mass), truth.friction.static,
                    elements=4, compare=False, max_workers=1) for s in SEEDS]


def test_every_element_parameter_and_C_is_within_3_standard_errors_of_the_truth(fits: list) -> None:
    g = default_axis().friction
    truth = {**{f"k_{i + 1}": k for i, k in enumerate(g.k)}, **{f"W_{i + 1}": w for i, w in enumerate(g.W)},
             "C": g.C}
    worst = {}
    for fit in fits:
        for p in fit.parameters():
            if p.name in truth:
                assert p.stderr is not None and p.stderr > 0, p
                worst[p.name] = max(worst.get(p.name, 0.0), abs(p.value - truth[p.name]) / p.stderr)
    assert set(worst) == set(truth)
    assert max(worst.values()) <= 3.0, worst


#: Where the planned pre-sliding record's axis starts within an encoder count (fractions of a count).
PHASES = (0.0, 0.25, 0.5, 0.75)


@pytest.fixture(scope="module")
def planned_fits() -> list:
    from ident.data.plan import make_plan, simulate_plan

    truth = default_axis()
    plan = make_plan("presliding")
    return [fit_gms(measured_friction(simulate_plan(plan, seed=i, encoder_phase=phase).dataset, truth.mass),
                    truth.friction.static, elements=4, compare=False, max_workers=1)
            for i, phase in enumerate(PHASES)]


def test_the_planned_presliding_fits_cover_the_truth_at_every_encoder_phase(planned_fits: list) -> None:
    # The noise seed leaves the simulated motion as it is; where the axis starts within an encoder
    # count does not. Near each turn of the plan's rest-to-rest strokes the axis creeps and the loop
    # hunts on the counts, so the quantised position that drives the model is off by up to a count
    # there, differently at each phase and the same at every seed. The residuals' standard errors
    # miss that (k_1, k_2, W_1 by up to 19 of them here); the branch jackknife's carry it. A jackknife
    # over 15 unequal branches is itself uncertain (its errors go about as a t with 5 to 10 degrees
    # of freedom): 36 values are held to 4.
    g = default_axis().friction
    truth = {**{f"k_{i + 1}": k for i, k in enumerate(g.k)}, **{f"W_{i + 1}": w for i, w in enumerate(g.W)},
             "C": g.C}
    worst: dict[str, float] = {}
    widened = 0
    for fit in planned_fits:
        parts = fit.refinement.uncertainty["parameters"]
        assert fit.refinement.uncertainty["jackknife_branches"] == len(fit.reversals.reversals) + 1
        for p in fit.parameters():
            if p.name in truth:
                assert p.stderr is not None and p.stderr >= parts[p.name]["residual"] * (1 - 1e-9), p
                assert parts[p.name]["jackknife"] is None or p.stderr >= parts[p.name]["jackknife"] * (1 - 1e-9), p
                widened += parts[p.name]["jackknife"] > parts[p.name]["residual"]
                worst[p.name] = max(worst.get(p.name, 0.0), abs(p.value - truth[p.name]) / p.stderr)
    assert set(worst) == set(truth)
    assert max(worst.values()) <= 4.0, worst
    assert widened >= len(PHASES), widened


def test_the_timing_found_is_the_simulators_half_plant_step(fits: list) -> None:
    # The engine's friction acts over each plant sub-step from its start: it lags the
    # position by about half a sub-step, which the fit finds (and is not biased by).
    setup = MeasurementSetup()
    half_step = 0.5 * setup.sample_time / setup.substeps
    for fit in fits:
        r = fit.refinement
        # Its standard error is the branch jackknife's (the encoder's counts move the timing from turn
        # to turn): a few us, against the residuals' 5 us.
        assert r.timing_stderr is not None and 0 < r.timing_stderr < 0.5 * half_step
        assert r.uncertainty["jackknife_branches"] == len(fit.reversals.reversals) + 1
        assert abs(r.timing - half_step) < 0.3 * half_step, (r.timing, half_step)
        parts = r.uncertainty["parameters"]["k_1"]
        assert parts["timing_held"] < parts["stderr"] and parts["timing"] > 0
        assert fit.to_dict()["uncertainty"]["timing"] == r.timing


def test_the_held_force_is_taken_at_the_position_samples_for_a_drive_record_only() -> None:
    exp = generate_presliding(seed=0, amplitudes=(25e-6, 8e-6), frequency=0.5, gross_amplitude=0.0)
    static = default_axis().friction.static
    drive = fit_gms(measured_friction(exp.dataset, 20.0), static, elements=2, compare=False, refine=False)
    assert drive.drive is None and drive.record.drive is not None and drive.record.drive["delay"] == 0.0
    assert drive.to_dict()["force"].startswith("the logged command")
    assert "hold's half sample" in drive.report()
    ds = exp.dataset
    force = np.asarray(ds.force)
    # A rig that measures friction (mass 0): the force as logged.
    rig = fit_gms(measured_friction(ds, 0.0), static, elements=2, compare=False, refine=False)
    assert rig.drive is None and rig.record.drive is None and "force" not in rig.to_dict()
    assert np.array_equal(rig.record.friction, measured_friction(ds, 0.0).friction)
    # Half a sample later: the held force's mean of the intervals either side, to the filter's rounding.
    shifted = drive.record.force - measured_friction(ds, 20.0).force
    held = type(ds)(time=ds.time, position=ds.position, force=np.r_[force[0], 0.5 * (force[1:] + force[:-1])])
    mid = measured_friction(held, 20.0).force - measured_friction(ds, 20.0).force
    inner = slice(50, -50)
    assert np.max(np.abs(shifted[inner] - mid[inner])) < 0.05 * np.max(np.abs(mid[inner]))


def test_the_static_maps_uncertainty_widens_the_elements_and_is_correlated_with_them(fits: list) -> None:
    from dataclasses import replace

    from ident.fitting.gms.result import static_covariance
    from ident.modelfile import model_to_dict

    fit = fits[0]
    static = default_axis().friction.static
    doc = model_to_dict(static, stderr={"F_c": 0.01, "F_s": 0.01, "v_s": 1e-5, "delta": 0.01, "sigma_2": 0.1})
    names, cov = static_covariance(doc)
    assert names == ("F_c", "F_s", "v_s", "delta", "sigma_2") and cov[1, 1] == 0.01**2
    wide = replace(fit, static_covariance=(names, cov))
    before = {p.name: p.stderr for p in fit.parameters()}
    after = {p.name: p.stderr for p in wide.parameters()}
    assert all(after[n] >= before[n] for n in before if before[n] is not None)
    # sum W = F_s: the W_i move by as much as F_s together (the data decide how it is shared).
    own, D = fit.refinement.static_sensitivity
    assert abs(D[4:8, own.index("F_s")].sum() - 1.0) < 1e-3
    assert max(after[f"W_{i + 1}"] for i in range(4)) > 0.25 * 0.01
    budget = wide.to_dict()["uncertainty"]
    assert budget["static_parameters"] == list(names) and budget["parameters"]["W_1"]["static"] > 0
    # The model file from the static file carries the same, with the block between elements and map.
    document = fit.model_document(static=doc)
    assert document["parameters"]["W"]["stderr"] == [after[f"W_{i + 1}"] for i in range(4)]
    block = document["fit"]["correlation"]
    M = np.array(block["matrix"])
    i, j = block["names"].index("W_1"), block["names"].index("F_s")
    assert np.allclose(M, M.T) and M[i, j] > 0.1
    assert np.linalg.eigvalsh(M).min() > -1e-4
    assert "static_conditional" not in document["fit"]
    # A static file whose errors hold a parameter at a bound: the carried ones keep that condition,
    # and a Monte Carlo on the GMS file says its spread leaves it out.
    from ident.modelfile import model_from_dict, parameter_uncertainty
    from ident.validation.monte_carlo import PlantUncertainty

    held = {**doc, "fit": {"uncertainty": {"method": "s^2 (J^T J)^-1; conditional on sigma_2 = 0 (at its bound): "
                                                     "the standard errors of F_c hold it fixed"}}}
    carried = fit.model_document(static=held)
    assert carried["fit"]["static_conditional"].endswith("from the static file, are conditional on sigma_2 = 0 "
                                                         "(at its bound)")
    mf = model_from_dict(carried)
    assert PlantUncertainty(mf, parameter_uncertainty(mf)).conditional == "conditional on sigma_2 = 0 (at its bound)"


def test_a_shifted_direction_dependent_map_keeps_its_standard_errors_with_the_shifts() -> None:
    from ident.modelfile import model_to_dict
    from ident.models import Stribeck
    from ident.models.static import AsymmetricStribeck

    truth = default_axis()
    # The true map is symmetric; this one has the positive side 0.05 N too high, the negative too low.
    static = AsymmetricStribeck(Stribeck(F_c=20.05, F_s=25.05), Stribeck(F_c=19.95, F_s=24.95))
    errors = {f"{name}_{side}": se for side in ("pos", "neg")
              for name, se in (("F_c", 0.01), ("F_s", 0.01), ("v_s", 1e-5), ("delta", 0.01), ("sigma_2", 0.1))}
    doc = model_to_dict(static, stderr=errors)
    fit = fit_gms(measured_friction(generate_presliding(seed=0).dataset, truth.mass), static, elements=4,
                  compare=False, max_workers=1)
    se = fit.refinement.level_shift_stderr
    assert se is not None and 0 < se < 0.01
    assert abs(fit.level_shift + 0.05) < 3 * se + 0.005, (fit.level_shift, se)
    params = fit.model_document(static=doc)["parameters"]
    for name in ("F_c_pos", "F_s_pos", "F_c_neg", "F_s_neg"):
        assert abs(params[name]["stderr"] - np.hypot(0.01, se)) < 1e-9, name
        assert "level shift" in params[name]["note"]
    assert params["v_s_pos"]["stderr"] == 1e-5 and "note" not in params["v_s_pos"]


def test_auto_drops_elements_the_refinement_cannot_identify(monkeypatch) -> None:
    import ident.fitting.gms.fit as gms_fit
    import ident.models.parameters as parameters

    exp = generate_presliding(seed=1, amplitudes=(25e-6, 8e-6, 3e-6), frequency=0.5, gross_amplitude=0.0)
    rec = measured_friction(exp.dataset, mass=20.0)
    static = default_axis().friction.static
    chosen = fit_gms(rec, static, compare=False, max_workers=1)
    assert chosen.model.n_elements > 1 and not gms_fit.unidentified_elements(chosen.refinement)
    # With a limit no element meets, auto goes down to one element and says why.
    monkeypatch.setattr(parameters, "MAX_RELATIVE_STDERR", 1e-12)
    fewer = fit_gms(rec, static, compare=False, max_workers=1)
    assert fewer.model.n_elements == 1 and fewer.selection.chosen == 1
    assert "relative standard error above" in fewer.selection.rule


def test_a_value_its_standard_error_exceeds_is_printed_in_full_in_a_note(fits: list) -> None:
    from dataclasses import replace

    fit = fits[0]
    rows = tuple(replace(p, stderr=3.0 * p.value) if p.name in ("C", "k_2") else p for p in fit.refinement.parameters)
    vague = replace(fit, refinement=replace(fit.refinement, parameters=rows))
    C = next(p for p in vague.parameters() if p.name == "C")
    assert C.note == f"not determined: fitted {C.value:.6g}"
    line = next(line for line in vague.report().splitlines() if line.lstrip().startswith("C "))
    assert line.endswith(f"[not determined: fitted {C.value:.6g}; standard error {C.stderr:.2g} {C.unit}]")
    assert "+/-" not in line  # a value rounded to that standard error would show one digit
    assert all("not determined" not in p.note for p in fit.parameters())
    # The model file flags it (its standard error kept), so that a Monte Carlo holds it at its value.
    entry = vague.model_document()["parameters"]["C"]
    assert entry["identifiable"] is False and entry["note"] == C.note and entry["stderr"] == C.stderr
    k = vague.model_document()["parameters"]["k"]
    assert k["identifiable"] == [True, False, True, True] and k["note"].startswith("k_2: not determined: fitted")
    assert all("identifiable" not in e for e in fit.model_document()["parameters"].values())


def test_the_widened_covariance_is_at_least_both_in_every_direction() -> None:
    # The residuals' covariance raised to the jackknife's: for any combination of the values (a
    # break-away displacement W_i / k_i, the sum of the k_i, a Monte Carlo's draw), its variance is at
    # least the residuals' and the jackknife's, not only each value's alone.
    from ident.fitting.gms.refinement import widened

    rng = np.random.default_rng(5)
    for _ in range(20):
        a, b = rng.normal(size=(2, 6, 6))
        res, jack = a @ a.T, b @ b.T * rng.uniform(0.2, 5.0)
        wide = widened(res, jack)
        assert np.allclose(wide, wide.T) and np.linalg.eigvalsh(wide).min() >= -1e-9 * np.abs(wide).max()
        for d in rng.normal(size=(50, 6)):
            assert d @ wide @ d >= max(d @ res @ d, d @ jack @ d) * (1 - 1e-9)
    assert widened(None, np.eye(2)) is None and np.array_equal(widened(np.eye(2), None), np.eye(2))
    assert np.array_equal(widened(np.eye(2), np.full((2, 2), np.nan)), np.eye(2))  # no jackknife to raise it to
