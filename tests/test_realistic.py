"""The realistic-axis generator, and static fits proven on records our models did not make.

The generator (ident.data.realistic) has its own integrator and another structure than
the project's models: a direction-dependent Stribeck map, a 160-element distributed
Maxwell-slip, cogging, a 600 Hz current loop between the logged command and the force,
the position logged one sample late, quantisation, noise and a slow drift. The static fit
must find the direction dependence when asked for a symmetric map, and its standard
errors must cover the truth under that mismatch, over seeds.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ident.data.generators import constant_velocity_reference
from ident.data.realistic import ARTIFACTS, RealisticAxis, realistic_record, realistic_run
from ident.errors import InputError
from ident.fitting.static import fit_static

AXIS = RealisticAxis()
SIDE = ("F_c", "F_s", "sigma_2")
COVERAGE_SEEDS = tuple(range(8))


def short_constant_velocity(axis: RealisticAxis, seed: int):
    """9 speeds 0.1-100 mm/s, 1 s plateaus: the default run's shape, a third of its length."""
    vr, extra = constant_velocity_reference(axis.sample_time, np.geomspace(1e-4, 0.1, 9), hold_time=1.0)
    return realistic_run(axis, vr, seed, name="constant-velocity", extra=extra)


def plateau_slices(v_ref: np.ndarray, min_len: int) -> list[slice]:
    """Second halves of the runs where the reference velocity is constant and non-zero."""
    flat = (np.abs(np.diff(v_ref, prepend=v_ref[0])) < 1e-12) & (np.abs(v_ref) > 0)
    edges = np.flatnonzero(np.diff(np.r_[0, flat.astype(int), 0]))
    return [slice((a + b) // 2, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_len]


@pytest.fixture(scope="module")
def record():
    return short_constant_velocity(AXIS, seed=0)


# --------------------------------------------------------------------------- the generator


def test_friction_on_plateaus_is_the_direction_dependent_map(record) -> None:
    d = record.dataset
    true_map = AXIS.static_map()
    windows = plateau_slices(record.response.reference_velocity, 200)
    assert len(windows) == 18
    for w in windows:
        v = float(np.mean(record.response.velocity[w]))
        # every element slips at the level of the current speed: the friction is F_ss(v)
        assert np.mean(d.friction[w]) == pytest.approx(float(true_map.force(v)), rel=2e-3)
    fast = [w for w in windows if abs(np.mean(record.response.velocity[w])) > 0.05]
    levels = sorted(abs(float(np.mean(d.friction[w]))) for w in fast)
    assert levels[-1] - levels[0] > 1.5  # 27.0 N against 25.3 N at 100 mm/s


def test_logged_force_is_friction_plus_position_force_and_drift(record) -> None:
    d, s = record.dataset, record.signals
    w = plateau_slices(record.response.reference_velocity, 200)[-1]  # 100 mm/s: 40 mm, cogging visible
    balance = s["actuator_force"][w] - d.friction[w] - s["position_force"][w] - s["drift_force"][w]
    assert np.sqrt(np.mean(balance**2)) < 0.2  # the mass term of the small speed ripple
    g = AXIS.position_force(record.response.position[w])
    assert np.ptp(g) > 4.0 and np.allclose(s["position_force"][w], g)


def test_position_is_logged_one_sample_late_and_force_is_the_command(record) -> None:
    d = record.dataset
    np.testing.assert_array_equal(d.position[1:], record.response.measured_position[:-1])
    assert np.std(d.force - record.signals["command"]) == pytest.approx(AXIS.force_noise, rel=0.05)
    # the motor force follows the command through the first-order current loop
    tau = record.truth["drive"]["actuator_time_constant"]
    assert tau == pytest.approx(1 / (2 * np.pi * 600.0))
    u, f = record.signals["command"], record.signals["actuator_force"]
    lag = np.exp(-AXIS.sample_time / AXIS.substeps / tau) ** AXIS.substeps
    np.testing.assert_allclose(f[1:], u[:-1] + (f[:-1] - u[:-1]) * lag, atol=1e-9)


def test_encoder_is_quantised() -> None:
    exp = realistic_run(AXIS, np.full(400, 1e-3), seed=1)
    steps = np.unique(np.round(np.diff(exp.dataset.position) / AXIS.encoder_resolution, 6))
    assert np.allclose(steps, np.round(steps))


def test_each_artifact_switches_off() -> None:
    clean = AXIS.without(*ARTIFACTS)
    assert clean.symmetric and clean.cogging == () and clean.current_loop_hz == 0.0 and clean.log_delay == 0
    assert clean.elements == 4 and clean.encoder_resolution == 0.0 and clean.force_noise == 0.0
    assert clean.drift_amplitude == 0.0
    exp = realistic_run(clean, np.full(300, 1e-2), seed=3)
    np.testing.assert_array_equal(exp.dataset.position, exp.response.position)
    np.testing.assert_array_equal(exp.dataset.force, exp.signals["command"])
    assert not np.any(exp.signals["position_force"]) and not np.any(exp.signals["drift_force"])
    assert exp.truth["model"] == "stribeck" and "F_c_pos" not in exp.truth["parameters"]


def test_truth_document_carries_every_part() -> None:
    exp = realistic_record("frf", AXIS, seed=0)
    doc = json.loads(json.dumps(exp.truth))  # JSON-ready
    p = doc["parameters"]
    for name in SIDE + ("v_s", "delta"):
        assert p[name + "_pos"]["value"] == getattr(AXIS, name + "_pos")
        assert p[name + "_neg"]["value"] == getattr(AXIS, name + "_neg")
    assert [(h["amplitude"], h["pitch"]) for h in doc["position_force"]["harmonics"]] == [(2.4, 0.024), (0.9, 0.012)]
    assert doc["drive"]["position_delay"] == pytest.approx(1e-3) and doc["drive"]["current_loop_hz"] == 600.0
    assert doc["presliding"]["elements"] == 160 and len(doc["presliding"]["k"]) == 160
    assert doc["generator"]["experiment"] == "frf" and doc["parameters"]["mass"]["value"] == AXIS.mass


def test_seeds_change_noise_and_drift_only() -> None:
    a = realistic_run(AXIS.without("drift"), np.full(500, 1e-2), seed=0)
    b = realistic_run(AXIS.without("drift"), np.full(500, 1e-2), seed=1)
    np.testing.assert_array_equal(a.dataset.position, b.dataset.position)
    assert 0.05 < np.std(a.dataset.force - b.dataset.force) / np.sqrt(2) < 0.15
    c = realistic_run(AXIS, np.full(10, 1e-2), seed=0)
    assert c.truth["drift"]["phase"] != realistic_run(AXIS, np.full(10, 1e-2), seed=1).truth["drift"]["phase"]


def test_bad_settings_are_refused() -> None:
    with pytest.raises(InputError, match="'kind'"):
        realistic_record("sine")
    with pytest.raises(InputError, match="'seed'"):
        realistic_record("frf", seed=-1)
    with pytest.raises(InputError, match="'elements'"):
        RealisticAxis(elements=0)
    with pytest.raises(InputError, match="'cogging'"):
        RealisticAxis(cogging=((1.0, 0.0, 0.0),))
    with pytest.raises(InputError, match="'artifacts'"):
        AXIS.without("gravity")


def test_cli_generate_realistic(tmp_path, capsys) -> None:
    from ident.cli import main
    from ident.data.loaders import load_record
    from ident.modelfile import read_model

    code = main(["generate", "frf", "--axis", "realistic", "--seed", "2", "--out", str(tmp_path / "r.csv")])
    out = capsys.readouterr().out
    assert code == 0 and "r.csv" in out
    d = load_record(tmp_path / "r.csv")
    assert d.n_samples == realistic_record("frf", seed=2).dataset.n_samples
    mf = read_model(tmp_path / "r.truth.json")
    assert mf.document["parameters"]["F_c_neg"]["value"] == 19.6


def test_a_realistic_truth_as_the_plant_says_what_is_not_simulated() -> None:
    from ident.modelfile import model_from_dict
    from ident.validation.setup import plant_from_model_file

    doc = json.loads(json.dumps(realistic_record("frf", AXIS, seed=0).truth))
    plant, note = plant_from_model_file(model_from_dict(doc), "r.truth.json")
    assert plant.mass == AXIS.mass
    assert "not simulated" in note and all(f"{name}," in note or f"{name} sections" in note
                                           for name in ("presliding", "position_force", "drive", "drift"))
    for name in ("presliding", "position_force", "drive", "drift"):
        del doc[name]
    assert "not simulated" not in plant_from_model_file(model_from_dict(doc), "r.truth.json")[1]


# --------------------------------------------------------------------------- static fits on it


def test_symmetric_fit_finds_the_direction_dependence_and_auto_picks_it(record) -> None:
    sym = fit_static(record.dataset, model="coulomb-viscous", compare=False)  # (Stribeck: slower, same verdict)
    test = sym.direction_test
    assert test is not None and test.differs and test.bic_asymmetric < test.bic_symmetric
    warning = sym.summary.warnings[0]
    assert warning.startswith("the friction depends on the direction: F_c") and "asymmetric" in warning
    assert "for v > 0 against" in warning and len(warning.splitlines()) == 1
    auto = fit_static(record.dataset, model="coulomb-viscous", asymmetric="auto", compare=False)
    assert auto.asymmetric and auto.direction_test is not None
    assert auto.direction_test.chosen == "direction-dependent"
    assert "direction-dependent map chosen by BIC" in auto.report()
    doc = auto.to_dict()["fit"]
    assert doc["direction_test"]["bic_asymmetric"] < doc["direction_test"]["bic_symmetric"]
    assert "method" in doc["uncertainty"]
    with pytest.raises(InputError, match="'asymmetric'"):
        fit_static(record.dataset, asymmetric="both")


def test_standard_errors_cover_the_truth_over_seeds() -> None:
    """Direction-dependent fits of mismatched records (every artifact but cogging): |error| <= 3 stderr.

    The records carry drift, the spread of pre-sliding elements, the current loop, the late
    position, quantisation and noise; cogging is left to the position-force fit. Without
    the plateau-to-plateau scatter and the time-correlation inflation, about a third of the
    errors exceed three standard errors.
    """
    axis = AXIS.without("cogging")
    z, rel = [], {name: [] for name in SIDE}
    for seed in COVERAGE_SEEDS:
        exp = realistic_record("constant-velocity", axis, seed)
        res = fit_static(exp.dataset, asymmetric=True, compare=False)
        for name in SIDE:
            for suffix in ("_pos", "_neg"):
                true = getattr(axis, name + suffix)
                est = res[name + suffix]
                assert est.stderr is not None, name + suffix
                z.append((est.value - true) / est.stderr)
                rel[name].append(abs(est.value / true - 1.0))
    z = np.abs(np.array(z))
    coverage = float(np.mean(z <= 3.0))
    print(f"coverage |error| <= 3 stderr: {coverage:.3f} over {len(z)} estimates; max |z| {z.max():.2f}; "
          + ", ".join(f"{n} worst {100 * max(r):.2f} %" for n, r in rel.items()))
    assert coverage >= 0.95
    assert max(rel["F_c"]) < 0.01 and max(rel["F_s"]) < 0.01 and max(rel["sigma_2"]) < 0.08


def test_position_force_uncertainty_covers_the_shared_bias_over_seeds() -> None:
    """Every artifact but the drift, cogging fitted: each F_c, F_s, sigma_2 within 3 standard errors.

    Without the drift's plateau-to-plateau scatter, the fitted position force's own error
    is what the plateau means share (about -0.01 N at the middle speeds, in both
    directions and in every seed: the F_c of both directions about 5 standard errors off
    before it was carried into the covariance). The method is named in the model file.
    """
    axis = AXIS.without("drift")
    z = []
    for seed in range(3):
        res = fit_static(realistic_record("constant-velocity", axis, seed).dataset, asymmetric=True, compare=False,
                         position_force="auto")
        assert res.position.found
        for name in SIDE:
            for suffix in ("_pos", "_neg"):
                est = res[name + suffix]
                assert est.stderr is not None, name + suffix
                assert abs(est.value / getattr(axis, name + suffix) - 1.0) < (0.05 if name == "sigma_2" else 0.01)
                z.append(abs(est.value - getattr(axis, name + suffix)) / est.stderr)
    print(f"max |error| / stderr over {len(z)} estimates: {max(z):.2f}")
    assert max(z) <= 3.0
    assert "position force's uncertainty" in res.to_dict()["fit"]["uncertainty"]["method"]


# --------------------------------------------------------------------------- GMS on the realistic axis


def test_presliding_branches_of_both_directions_agree_on_the_realistic_axis() -> None:
    """The generator's elements share k_i and break at s_d / N per direction: scaled back by
    the static map's level ratio, the reversal branches of both directions give one curve."""
    from ident.fitting.gms import measured_friction
    from ident.fitting.reversals import find_reversals
    from ident.fitting.virgin import virgin_curve_estimates

    axis = AXIS.without("cogging", "drift", "noise", "current-loop", "delay", "quantisation")
    exp = realistic_record("presliding", axis, 0)
    rec = measured_friction(exp.dataset, mass=axis.mass)
    rv = find_reversals(rec.time, rec.position)
    est = virgin_curve_estimates(rec.position, rec.friction, rv, static=axis.static_map(), velocity=rec.velocity)
    from ident.models import GMS

    u = np.array([1e-6, 3e-6, 6e-6])
    # The reference curve: the generator's elements at the positive side's level (sum W = F_s,pos).
    n = axis.elements
    reference = GMS.from_elements(axis.stiffnesses(), np.full(n, axis.F_s_pos / n), 1e7, axis.static_map())
    expected = reference.virgin_curve(u)
    level = {d: np.median([np.interp(u, e.u, e.force) for e in est
                           if e.branch.direction == d and not e.branch.from_rest and e.u[-1] > 8e-6], axis=0)
             for d in (-1, 1)}
    print(f"virgin curve at 1, 3, 6 um: positive branches {level[1].round(3)}, negative {level[-1].round(3)}, "
          f"reference {expected.round(3)} N")
    # Scaled in force only, the negative branches sit F_s,pos / F_s,neg - 1 = 16 % high.
    for d in (-1, 1):
        assert np.all(np.abs(level[d] / expected - 1) < 0.01)


@pytest.mark.benchmark
def test_gms_held_out_error_on_the_full_realistic_record() -> None:
    """Every artifact on: the GMS (elements auto, delay auto) predicts the held-out record's true
    friction within 0.5 % NRMSE, and the measured friction about as well as the true model does."""
    from ident.data.compare import nrmse
    from ident.fitting.gms import fit_gms, measured_friction
    from ident.models import GMS

    static = fit_static(realistic_record("constant-velocity", AXIS, 0).dataset, asymmetric=True, compare=False,
                        position_force="auto")
    g = static.position.force
    rec = measured_friction(realistic_record("presliding", AXIS, 0).dataset, mass=AXIS.mass, position_force=g)
    held = measured_friction(realistic_record("presliding-heldout", AXIS, 0).dataset, mass=AXIS.mass,
                             position_force=g)
    fit = fit_gms(rec, static.model, elements="auto", compare=False, held_out=[("held-out", held)], delay="auto")
    t = held.time
    truth = np.interp(t - fit.drive.delay, t, held.true_friction)
    predicted = fit.validations["refined"][-1].prediction
    n = AXIS.elements
    true_model = GMS.from_elements(AXIS.stiffnesses(), np.full(n, AXIS.F_s_pos / n), 1e7, AXIS.static_map())
    floor = nrmse(true_model.simulate_displacement(t, held.position).force, fit.held_out[-1].friction)
    measured = fit.validations["refined"][-1].nrmse
    print(f"N = {fit.model.n_elements}, delay {fit.drive.delay * 1e3:.3f} ms: held-out NRMSE {100 * measured:.3f} % "
          f"against the measured friction (true model {100 * floor:.3f} %), {100 * nrmse(predicted, truth):.3f} % "
          f"against the true friction")
    assert nrmse(predicted, truth) < 0.005
    assert measured < 1.5 * floor


def test_plant_fit_on_the_realistic_frf_takes_out_the_cogging() -> None:
    # The FRF record's move crosses the cogging pitch at 0.4 Hz and its harmonics: a force no
    # mass explains. With the static fit's g(x) subtracted (here the truth's), the mass is found.
    from ident.errors import FitError
    from ident.fitting.plant import fit_plant
    from ident.models.position import PeriodicForce
    from ident.models.static import Stribeck

    exp = realistic_record("frf", AXIS, seed=0)
    static = Stribeck(AXIS.F_c_pos, AXIS.F_s_pos, AXIS.v_s_pos, AXIS.delta_pos, AXIS.sigma_2_pos)
    harmonics = exp.truth["position_force"]["harmonics"]
    pitch = harmonics[0]["pitch"]
    g = PeriodicForce(pitch, tuple(int(round(pitch / h["pitch"])) for h in harmonics),
                      tuple(h["amplitude"] for h in harmonics), tuple(h["phase"] for h in harmonics))
    res = fit_plant(exp.dataset, static=static, position_force=g)
    mass = res.parameters[0]
    assert abs(mass.value - AXIS.mass) < 3 * mass.stderr
    assert any("position force g(x) subtracted" in n for n in res.notes)
    with pytest.raises(FitError, match="does not follow"):
        fit_plant(exp.dataset, static=static)


@pytest.mark.parametrize("drift", [False, True])
def test_few_plateaus_standard_errors_cover_the_truth_and_warn(drift) -> None:
    """Six speeds (12 plateaus for the 10 parameters of a direction-dependent map, 2 residual degrees of
    freedom): the errors are not shrunk by a small reduced chi-square, widened by the Student-t factor when the
    scatter is estimated, carry the drift, and a fit with all ten free warns of its few degrees of
    freedom."""
    from ident.data.plan import plan_constant_velocity
    from ident.data.realistic import realistic_run

    axis = AXIS.without("cogging") if drift else AXIS.without("cogging", "drift")
    velocity = plan_constant_velocity(speeds=6).velocity
    z = []
    for seed in range(6):
        res = fit_static(realistic_run(axis, velocity, seed=seed, name="constant-velocity").dataset,
                         asymmetric=True, compare=False)
        if all(p.stderr is not None for p in res.parameters):  # else fewer parameters, more freedom
            assert any("only 2 residual degree(s) of freedom (12 plateaus)" in w for w in res.summary.warnings)
        z += [abs(p.value - getattr(axis, p.name)) / p.stderr for p in res.parameters if p.stderr is not None]
    z = np.array(z)
    print(f"{len(z)} estimates: {np.mean(z <= 3):.3f} within 3 standard errors, max {z.max():.2f}")
    # With the drift, part of it still hides in the levels (0.72 of the estimates within 3 before, max 14)
    assert np.mean(z <= 3.0) >= (0.9 if drift else 1.0)


def test_short_plateaus_carry_the_drift_over_seeds() -> None:
    """27 plateaus of 0.5 s, speeds visited in one sweep: the slow drift moves both directions at a speed
    together and the direction-dependent levels take it, where no residual shows it (F_c about 9 standard
    errors off before the drift covariance); nearly every estimate is now within 3 standard errors, and the
    model file names the drift."""
    from ident.data.plan import plan_constant_velocity
    from ident.data.realistic import realistic_run

    axis = AXIS.without("cogging")
    velocity = plan_constant_velocity(hold_time=0.5, min_hold_time=0.3).velocity
    z = []
    for seed in range(6):
        res = fit_static(realistic_run(axis, velocity, seed=seed, name="constant-velocity").dataset,
                         asymmetric=True, compare=False)
        z += [abs(p.value - getattr(axis, p.name)) / p.stderr for p in res.parameters]
    z = np.array(z)
    print(f"{len(z)} estimates: {np.mean(z <= 3):.3f} within 3 standard errors, max {z.max():.2f}")
    assert np.mean(z <= 3.0) >= 0.95 and z.max() < 4.0
    assert "slow drift of the force of rms" in res.to_dict()["fit"]["uncertainty"]["method"]


def test_a_joints_realistic_truth_names_a_joints_units_and_words() -> None:
    """generate --axis realistic --rotary: the position force in N m per rad, the drift in N m on the
    joint, the drive's note in torque and angle; the generator's axis_kind (the simulator) is explained
    beside the top-level one (the units); the numbers are the linear file's."""
    exp = realistic_run(AXIS, np.full(300, 0.01), seed=2)
    linear, joint = exp.truth, exp.on_axis("rotary").truth
    assert joint["axis_kind"] == "rotary" and joint["generator"]["axis_kind"] == "realistic"
    assert "top-level axis_kind" in joint["generator"]["note"] and linear["generator"]["note"] == \
        joint["generator"]["note"]
    assert [h["units"] for h in joint["position_force"]["harmonics"]] == \
        [{"amplitude": "N m", "pitch": "rad", "phase": "rad"}] * 2
    assert [h["units"] for h in linear["position_force"]["harmonics"]] == \
        [{"amplitude": "N", "pitch": "m", "phase": "rad"}] * 2
    assert joint["drift"]["form"].endswith("[N m] on the joint") and linear["drift"]["form"].endswith("[N] on the axis")
    assert joint["drive"]["note"].startswith("torque = command (logged); the motor torque follows it")
    assert "tau_motor" in joint["position_force"]["form"] and "F_motor" in linear["position_force"]["form"]
    for section in ("position_force", "drive", "drift", "presliding", "axis"):
        numbers = {k: v for k, v in linear[section].items() if k not in ("form", "note", "harmonics")}
        assert {k: v for k, v in joint[section].items() if k in numbers} == numbers, section
    assert [(h["amplitude"], h["pitch"]) for h in joint["position_force"]["harmonics"]] == [(2.4, 0.024),
                                                                                           (0.9, 0.012)]
    assert joint["parameters"]["mass"]["description"] == "moment of inertia of the joint"
    held_out = realistic_record("presliding-heldout", AXIS.without("noise"), seed=0).truth["generator"]
    assert (held_out["seed"], held_out["noise_seed"]) == (0, 1000)


def test_generate_switches_artifacts_off_from_the_command_line(tmp_path, capsys) -> None:
    # `--without` gives the records of RealisticAxis().without(...): the same numbers, the truth file
    # the axis without them, and the CSV's first comment names them; a name not among the artifacts,
    # or the default axis, is refused in one line before any work.
    from ident.cli import main
    from ident.data import load_record

    out = tmp_path / "cv.csv"
    assert main(["generate", "presliding", "--axis", "realistic", "--without", "cogging, drift", "--out",
                 str(out)]) == 0
    exp = realistic_record("presliding", RealisticAxis().without("cogging", "drift"))
    assert np.array_equal(load_record(out).force, exp.dataset.force)
    assert json.loads((tmp_path / "cv.truth.json").read_text()) == json.loads(json.dumps(exp.truth))
    first, units = out.read_text().splitlines()[:2]
    assert first.endswith("realistic axis, without cogging, drift: presliding, seed 0")
    assert units == ("# units: time s, position m (encoder, quantised, logged one sample late), force N (the force "
                     "command with noise; the motor force follows it through the current loop), reference m, "
                     "friction N (true friction)")
    assert main(["generate", "presliding", "--axis", "realistic", "--without", "noise,delay", "--out",
                 str(tmp_path / "nd.csv")]) == 0
    assert (tmp_path / "nd.csv").read_text().splitlines()[1] == (
        "# units: time s, position m (encoder, quantised), force N (the force command; the motor force follows it "
        "through the current loop), reference m, friction N (true friction, without the position force)")
    capsys.readouterr()
    for argv, said in ((["--axis", "realistic", "--without", "gravity"], "--without gravity: expected artifacts among "
                        + ", ".join(ARTIFACTS) + ", separated by commas"),
                       (["--without", "noise"], "--without applies with --axis realistic only")):
        assert main(["generate", "presliding", *argv, "--out", str(tmp_path / "x.csv")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0], err
    assert not (tmp_path / "x.csv").exists()
