"""Static friction fits: plateaus, Stribeck / Coulomb-viscous recovery, inverse dynamics, CLI.

Recovery is checked against the truth of generated records (the lead's closed-loop
generator with a GMS axis and force noise), over five seeds, at the floors the issue sets
(F_c, F_s 0.2 %, sigma_2 1 %, v_s, delta 3 %); the reported standard errors must cover
the true errors (|error| <= 5 stderr). Bad inputs go through the command line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.data.dataset import Dataset
from ident.data.loaders import load_record
from ident.errors import InputError
from ident.fitting.plateaus import Plateau, batch_mean, find_plateaus
from ident.fitting.static import (
    fit_inverse_dynamics,
    fit_static,
    fit_stribeck,
    prepare_inverse_dynamics,
    validate_static,
)
from ident.modelfile import read_model
from ident.models.static import AsymmetricStribeck, CoulombViscous, Stribeck

TRUTH = {"F_c": 20.0, "F_s": 25.0, "v_s": 2e-3, "delta": 2.0, "sigma_2": 50.0}
TOLERANCE = {"F_c": 0.002, "F_s": 0.002, "v_s": 0.03, "delta": 0.03, "sigma_2": 0.01}
SEEDS = (0, 1, 2, 3, 4)


# --------------------------------------------------------------------------- helpers


def plateau_record(
    friction, seed: int, speeds=None, hold: float = 1.0, noise: float = 0.2, mass: float = 20.0,
    tau: float = 0.03, reference: bool = True, fs: float = 1000.0,
) -> Dataset:
    """Plateaus in both directions: first-order speed changes, F = m a + friction(v) + noise."""
    rng = np.random.default_rng(seed)
    speeds = np.geomspace(2e-4, 0.1, 12) if speeds is None else np.asarray(speeds)
    dt = 1.0 / fs
    vref = np.concatenate([np.full(int(hold * fs), s) for v in speeds for s in (v, 0.0, -v, 0.0)])
    alpha = math.exp(-dt / tau)
    from scipy.signal import lfilter

    v = lfilter([1 - alpha], [1, -alpha], vref)
    x = np.cumsum(v) * dt
    a = np.gradient(v, dt)
    moving = np.abs(v) > 1e-9
    F = mass * a + np.where(moving, friction(v), 0.0) + rng.normal(0.0, noise, len(v))
    t = np.arange(len(v)) * dt
    return Dataset(time=t, position=x + rng.normal(0, 2e-8, len(t)), force=F,
                   reference=np.cumsum(vref) * dt if reference else None, source=f"synthetic-{seed}")


@pytest.fixture(scope="module")
def generated():
    from ident.data.generators import generate_constant_velocity

    return {seed: generate_constant_velocity(seed=seed) for seed in SEEDS}


# --------------------------------------------------------------------------- plateaus


def test_batch_mean_standard_error_is_honest():
    rng = np.random.default_rng(3)
    ses, means = [], []
    for _ in range(200):
        m, se = batch_mean(rng.normal(1.0, 0.5, 2000))
        means.append(m)
        ses.append(se)
    assert np.std(means) == pytest.approx(np.mean(ses), rel=0.15)


@pytest.mark.parametrize("reference", [True, False])
def test_find_plateaus_finds_every_speed_and_drops_transients(reference):
    speeds = np.geomspace(5e-4, 0.05, 6)
    d = plateau_record(Stribeck().force, seed=1, speeds=speeds, reference=reference, noise=0.05)
    ps = find_plateaus(d)
    assert len(ps) == 2 * len(speeds)
    found = np.sort([p.velocity for p in ps])
    assert found == pytest.approx(np.sort(np.r_[speeds, -speeds]), rel=2e-3)
    for p in ps:
        truth = float(Stribeck().force(p.velocity))
        assert abs(p.force - truth) < 5 * p.force_stderr + 1e-3
        assert p.duration > 0.5


def test_find_plateaus_on_a_sine_finds_none():
    t = np.arange(0.0, 5.0, 1e-3)
    x = 0.01 * np.sin(2 * np.pi * t)
    assert find_plateaus(Dataset(time=t, position=x, force=np.zeros_like(t))) == ()


def test_find_plateaus_rejects_bad_settings():
    d = plateau_record(Stribeck().force, seed=0, speeds=[1e-2])
    with pytest.raises(InputError, match="tolerance"):
        find_plateaus(d, tolerance=2.0)


# --------------------------------------------------------------------------- recovery


@pytest.mark.parametrize("seed", SEEDS)
def test_stribeck_recovery_on_generated_record(generated, seed):
    exp = generated[seed]
    truth = exp.truth["parameters"]
    res = fit_static(exp.dataset)
    assert res.route == "plateaus" and res.identifiable and not res.summary.warnings
    for name, tol in TOLERANCE.items():
        true = truth[name]["value"]
        est = res[name]
        assert abs(est.value / true - 1.0) < tol, (name, est.value, true)
        assert est.stderr is not None and abs(est.value - true) < 5 * est.stderr + 1e-9 * abs(true), name
    rows = {r.model: r for r in res.comparison}
    assert rows["stribeck"].bic < rows["coulomb-viscous"].bic


def test_stribeck_recovery_is_far_below_the_floors(generated):
    worst = {name: 0.0 for name in TRUTH}
    for exp in generated.values():
        res = fit_static(exp.dataset, compare=False)
        for name in TRUTH:
            worst[name] = max(worst[name], abs(res[name].value / TRUTH[name] - 1.0))
    # a plain plateau-and-least-squares fit reaches ~0.15 % on such a record
    assert worst["F_c"] < 2e-4 and worst["F_s"] < 2e-4
    assert worst["sigma_2"] < 2e-3 and worst["v_s"] < 2e-3 and worst["delta"] < 5e-3


def test_asymmetric_recovery_and_model_file_roundtrip(tmp_path):
    true = AsymmetricStribeck(Stribeck(18.0, 24.0, 1.5e-3, 1.5, 60.0), Stribeck(21.0, 26.0, 2.5e-3, 2.5, 40.0))
    d = plateau_record(true.force, seed=5, speeds=np.geomspace(1.5e-4, 0.1, 14), noise=0.1)
    res = fit_static(d, asymmetric=True)
    for name, value in true.parameters().items():
        assert res[name].value == pytest.approx(value, rel=0.03), name
    path = tmp_path / "static.json"
    from ident.modelfile import write_model

    write_model(path, res.to_dict())
    mf = read_model(path)
    assert isinstance(mf.model, AsymmetricStribeck)
    assert mf.model.negative.F_c == pytest.approx(21.0, rel=2e-3)
    assert mf.document["parameters"]["sigma_2_neg"]["unit"] == "N s/m"


def test_plateau_fit_converges_on_the_tiny_errors_of_a_noise_free_record():
    """Plateau means with errors of 1e-14..1e-10 N (a record without noise): the weighted
    problem spans four decades of weights, and the solver must still reach the minimum, so
    that the chi-square test finds no scatter beyond the plateaus' errors and the truth lies
    within the standard errors (an inexact trust-region step stopped short, added a spurious
    scatter and put the truth 4 standard errors away)."""
    speeds = np.geomspace(2e-4, 0.1, 14)
    true = AsymmetricStribeck(Stribeck(21.0, 26.0, 2.2e-3, 2.0, 51.5), Stribeck(19.0, 24.0, 1.8e-3, 1.6, 48.0))
    v = np.r_[speeds, -speeds]
    for seed in range(2):
        rng = np.random.default_rng(seed)
        se = 10 ** rng.uniform(-14, -10, v.size)
        F = true.force(v) + se * rng.standard_normal(v.size)
        ps = [Plateau(i, i + 1, 1000, vi, 1e-16, Fi, s) for i, (vi, Fi, s) in enumerate(zip(v, F, se))]
        res = fit_stribeck(ps, asymmetric=True, compare=False)
        assert res.summary.scatter == 0.0
        for name, value in true.parameters().items():
            assert res[name].stderr is not None and abs(res[name].value - value) < 4 * res[name].stderr, name


def test_coulomb_viscous_with_offset_on_plateaus():
    d = plateau_record(lambda v: 15.0 * np.sign(v) + 120.0 * v - 1.5, seed=2, speeds=np.geomspace(1e-3, 0.1, 8))
    res = fit_static(d, model="coulomb-viscous", offset=True)
    assert res["F_c"].value == pytest.approx(15.0, rel=2e-3)
    assert res["sigma_2"].value == pytest.approx(120.0, rel=5e-3)
    assert res["offset"].value == pytest.approx(-1.5, abs=0.01)
    doc = res.to_dict()
    assert doc["model"] == "coulomb-viscous" and set(doc["parameters"]) == {"F_c", "sigma_2", "offset"}


def test_stribeck_parameters_flagged_without_low_speed_plateaus():
    d = plateau_record(Stribeck().force, seed=4, speeds=np.geomspace(1e-2, 0.1, 8), noise=0.05)
    res = fit_static(d)
    assert not res.identifiable
    for name in ("F_s", "v_s", "delta"):
        assert res[name].stderr is None and not res[name].identifiable
    assert res["F_c"].stderr is not None and res["F_c"].value == pytest.approx(20.0, rel=0.02)
    warning = " ".join(res.summary.warnings)
    assert "not identifiable" in warning and "coulomb-viscous" in warning
    assert "not identifiable" in res.report()


@pytest.mark.parametrize("model", ["stribeck", "coulomb-viscous"])
@pytest.mark.parametrize("asymmetric", [False, True])
def test_one_speed_plateaus_give_the_friction_level_with_sigma_2_held(model, asymmetric):
    """Plateaus within 7 % of one speed: F_c = the level there, sigma_2 held at 0 (not identifiable)."""
    d = plateau_record(Stribeck().force, seed=5, speeds=[1e-2, 1.05e-2, 0.98e-2], noise=0.05)
    res = fit_static(d, model=model, asymmetric=asymmetric)
    print(res.report())
    level = float(Stribeck().force(1e-2))  # 20.5 N: Coulomb plus viscous at the recorded speed
    assert res.model_name == "coulomb-viscous" and res.comparison and len(res.comparison) == 1
    for suffix in (("_pos", "_neg") if asymmetric else ("",)):
        assert res["F_c" + suffix].value == pytest.approx(level, rel=2e-3)
        held = res["sigma_2" + suffix]
        assert held.value == 0.0 and held.fixed and not held.identifiable and held.stderr is None
    assert "cannot be told apart" in res.report() and "factor 1.07" in res.report()
    assert isinstance(res.model, (CoulombViscous, AsymmetricStribeck))
    assert float(res.model.force(1e-2)) == pytest.approx(level, rel=2e-3)


def test_two_speeds_a_factor_four_apart_separate_viscous_from_coulomb():
    d = plateau_record(lambda v: 20.0 * np.sign(v) + 50.0 * v, seed=6, speeds=[5e-3, 2e-2], noise=0.05)
    res = fit_static(d, model="coulomb-viscous")
    assert not any("cannot be told apart" in w for w in res.summary.warnings)
    assert res["sigma_2"].value == pytest.approx(50.0, rel=0.02) and res["sigma_2"].identifiable


def test_inverse_dynamics_at_one_speed_holds_sigma_2():
    """A reversing move at one speed (smoothed square wave of velocity): mass and level only."""
    from scipy.signal import lfilter

    t = np.arange(0.0, 20.0, 1e-3)
    alpha = math.exp(-1e-3 / 0.02)
    v = lfilter([1 - alpha], [1, -alpha], 0.01 * np.sign(np.sin(2 * np.pi * 0.5 * t + 0.1)))
    x = np.cumsum(v) * 1e-3
    a = np.gradient(v, 1e-3)
    F = 20.0 * a + 20.0 * np.sign(v) + 50.0 * v + np.random.default_rng(3).normal(0, 0.05, t.size)
    res = fit_inverse_dynamics(Dataset(time=t, position=x, force=F), offset=False)
    print(res.report())
    assert res.model_name == "coulomb-viscous" and res["sigma_2"].fixed and not res["sigma_2"].identifiable
    assert "quasi-steady sliding samples span only" in res.report()
    assert res["F_c"].value == pytest.approx(20.5, rel=0.01)
    assert res["mass"].value == pytest.approx(20.0, rel=0.03)


def test_fit_stribeck_needs_enough_plateaus():
    ps = [Plateau(0, 1, 100, v, 0.0, 20.0 + v, 0.01) for v in (0.01, 0.02, 0.03)]
    with pytest.raises(InputError, match="needs at least 6"):
        fit_stribeck(ps)


def test_offset_with_asymmetric_is_refused():
    d = plateau_record(Stribeck().force, seed=0, speeds=[1e-2, 2e-2])
    with pytest.raises(InputError, match="indistinguishable"):
        fit_static(d, asymmetric=True, offset=True)


def test_inverse_dynamics_recovers_mass_friction_offset():
    t = np.arange(0.0, 20.0, 1e-3)
    x = 0.1 * np.sin(2 * np.pi * 0.3 * t) + 0.01 * np.sin(2 * np.pi * 2.3 * t)
    v = np.gradient(x, t)
    a = np.gradient(v, t)
    rng = np.random.default_rng(0)
    F = 30.0 * a + 18.0 * np.sign(v) + 90.0 * v + 2.0 + rng.normal(0, 0.5, t.size)
    res = fit_inverse_dynamics(Dataset(time=t, position=x, force=F, source="traj"))
    assert res["mass"].value == pytest.approx(30.0, rel=0.01)
    assert res["F_c"].value == pytest.approx(18.0, rel=0.01)
    assert res["sigma_2"].value == pytest.approx(90.0, rel=0.01)
    assert res["offset"].value == pytest.approx(2.0, abs=0.05)
    # the known mass route
    fixed = fit_inverse_dynamics(Dataset(time=t, position=x, force=F), mass=30.0, compare=False)
    assert fixed["mass"].fixed and fixed["F_c"].value == pytest.approx(18.0, rel=0.01)
    # the same model predicts another record of the same axis
    x2 = 0.05 * np.sin(2 * np.pi * 0.7 * t)
    v2 = np.gradient(x2, t)
    F2 = 30.0 * np.gradient(v2, t) + 18.0 * np.sign(v2) + 90.0 * v2 + 2.0
    assert validate_static(res, Dataset(time=t, position=x2, force=F2)).relative_error_pct < 3.0


def test_inverse_dynamics_leaves_out_the_rests_of_a_stop_and_go_record():
    """The shipped constant-velocity record rests or creeps half its time (its holds, and its plateaus below
    1 mm/s, where the axis sticks and slips): those samples left out, with 8 decimation factors around,
    the level, the viscous slope and the mass are the truth's within 3 standard errors (with them: F_c
    22.3 +/- 0.15 N against 20; with 4 factors around, sigma_2 3.4 standard errors off)."""
    root = Path(__file__).resolve().parents[1]
    record = load_record(root / "data" / "constant_velocity.csv")
    truth = json.loads((root / "data" / "constant_velocity.truth.json").read_text())
    res = fit_inverse_dynamics(record, model="stribeck", offset=False, compare=False)
    assert res.processing["rest_left_out_s"] > 0.4 * (record.time[-1] - record.time[0])
    for name in ("F_c", "sigma_2", "mass"):
        value = truth["parameters"][name]["value"]
        assert abs(res[name].value - value) < 3.0 * res[name].stderr, (name, res[name].value, value)
    # A trajectory that never rests keeps every sample (the EMPS records: exactly IDIM-LS).
    t = np.arange(0.0, 4.0, 1e-3)
    prep = prepare_inverse_dynamics(Dataset(time=t, position=0.01 * np.sin(2 * np.pi * t), force=np.zeros_like(t)))
    assert prep.rows is None and prep.rest_time == 0.0


def test_inverse_dynamics_needs_a_mass_option():
    t = np.arange(0.0, 2.0, 1e-3)
    d = Dataset(time=t, position=np.sin(t), force=np.zeros_like(t))
    with pytest.raises(InputError, match="'mass' parameter \\(kg\\) or set 'estimate_mass'"):
        fit_inverse_dynamics(d, estimate_mass=False)


# --------------------------------------------------------------------------- command line


def write_csv(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(str(c) for c in r) for r in rows) + "\n")
    return path


@pytest.fixture()
def plateau_csv(tmp_path):
    from ident.data.loaders import write_csv as write

    d = plateau_record(Stribeck().force, seed=7, speeds=np.geomspace(2e-4, 0.1, 10), noise=0.05)
    return write(d, tmp_path / "cv.csv")


def test_cli_fit_static_writes_model_plot_and_report(tmp_path, plateau_csv, capsys):
    out = tmp_path / "fit" / "static.json"
    png = tmp_path / "static.png"
    code = main(["fit-static", str(plateau_csv), "--out", str(out), "--plot", str(png),
                 "--validate-on", str(plateau_csv)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads(out.read_text())
    assert doc["format"] == "ident-model" and doc["model"] == "stribeck"
    for name, entry in doc["parameters"].items():
        assert entry["unit"] and entry["description"] and entry["stderr"] is not None, name
    assert doc["fit"]["validation"]["relative_error_pct"] < 0.1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "F_c" in captured.out and "+/-" in captured.out and "BIC" in captured.out
    assert read_model(out).model.F_s == pytest.approx(25.0, rel=2e-3)


def _bad(capsys, argv):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_cli_bad_inputs_one_line_exit_2(tmp_path, capsys):
    rows = [(0.001 * i, 1e-4 * i, 20.0) for i in range(100)]
    missing = write_csv(tmp_path / "missing.csv", "time,position", [r[:2] for r in rows])
    assert "force" in _bad(capsys, ["fit-static", str(missing)])

    nan_rows = list(rows)
    nan_rows[10] = (0.010, "nan", 20.0)
    nan = write_csv(tmp_path / "nan.csv", "time,position,force", nan_rows)
    err = _bad(capsys, ["fit-static", str(nan)])
    assert "nan.csv" in err and "position" in err and "NaN" in err

    unsorted_rows = list(rows)
    unsorted_rows[20], unsorted_rows[21] = unsorted_rows[21], unsorted_rows[20]
    unsorted = write_csv(tmp_path / "unsorted.csv", "time,position,force", unsorted_rows)
    err = _bad(capsys, ["fit-static", str(unsorted)])
    assert "time" in err and "increasing" in err

    t = np.arange(0.0, 3.0, 1e-3)
    sine = write_csv(tmp_path / "sine.csv", "time,position,force",
                     [(ti, 0.01 * math.sin(2 * math.pi * ti), 20.0) for ti in t])
    err = _bad(capsys, ["fit-static", str(sine)])
    # the library names the API parameter; the command line may translate it to its flag
    assert "no constant-velocity plateaus" in err and "--estimate-mass" in err

    const = write_csv(tmp_path / "const.csv", "time,position,force", [(r[0], 0.0, 20.0) for r in rows])
    err = _bad(capsys, ["fit-static", str(const)])
    assert "constant" in err and "position" in err

    empty = tmp_path / "empty.csv"
    empty.write_text("")
    assert "empty" in _bad(capsys, ["fit-static", str(empty)])

    assert "argument" in _bad(capsys, ["fit-static", str(sine), "--mass", "-1", "--estimate-mass"])


def test_cli_inconsistent_options(tmp_path, plateau_csv, capsys):
    err = _bad(capsys, ["fit-static", str(plateau_csv), "--asymmetric", "--offset", "--out",
                        str(tmp_path / "x.json")])
    assert "--offset" in err
    err = _bad(capsys, ["fit-static", str(plateau_csv), "--mass", "-3", "--out", str(tmp_path / "x.json")])
    assert "mass" in err and "-3" in err
    assert not (tmp_path / "x.json").exists()
    err = _bad(capsys, ["fit-static", str(plateau_csv), "--plot", str(tmp_path / "x.gif"),
                        "--out", str(tmp_path / "x.json")])
    assert "gif" in err or "format" in err
    assert not (tmp_path / "x.json").exists()


# --------------------------------------------------------------------------- direction dependence


def test_direction_test_finds_an_asymmetric_map_and_auto_picks_it_by_bic(capsys, tmp_path):
    true = AsymmetricStribeck(Stribeck(21.0, 21.0, 1.0, 1.0, 45.0), Stribeck(19.0, 19.0, 1.0, 1.0, 55.0))
    d = plateau_record(true.force, seed=8, speeds=np.geomspace(2e-4, 0.1, 10), noise=0.05)
    res = fit_static(d, model="coulomb-viscous", compare=False)
    assert res.direction_test is not None and res.direction_test.differs
    first = res.summary.warnings[0]
    assert first.startswith("the friction depends on the direction: F_c") and len(first.splitlines()) == 1
    assert res.direction_test.largest.name == "F_c" and abs(res.direction_test.largest.z) > 10
    from ident.data.loaders import write_csv as write

    path = write(d, tmp_path / "asym.csv")
    code = main(["fit-static", str(path), "--model", "coulomb-viscous", "--asymmetric", "auto",
                 "--out", str(tmp_path / "auto.json")])
    out = capsys.readouterr().out
    assert code == 0
    doc = json.loads((tmp_path / "auto.json").read_text())
    assert doc["fit"]["asymmetric"] is True and doc["fit"]["direction_test"]["chosen"] == "direction-dependent"
    bics = doc["fit"]["direction_test"]
    assert bics["bic_asymmetric"] < bics["bic_symmetric"] and "chosen by BIC" in out
    assert doc["parameters"]["F_c_neg"]["value"] == pytest.approx(19.0, rel=0.01)
    code = main(["fit-static", str(path), "--model", "coulomb-viscous", "--out", str(tmp_path / "sym.json")])
    out = capsys.readouterr().out
    warning = [line for line in out.splitlines() if line.startswith("warning: the friction depends")]
    assert code == 0 and len(warning) == 1 and "--asymmetric auto" in warning[0]


def test_direction_test_stays_quiet_on_a_symmetric_map():
    d = plateau_record(Stribeck().force, seed=9, speeds=np.geomspace(2e-4, 0.1, 10), noise=0.05)
    res = fit_static(d, asymmetric="auto", compare=False)
    assert not res.asymmetric and not res.direction_test.differs and not res.summary.warnings
    assert "no direction dependence" in res.report()
    assert res.summary.uncertainty and res.to_dict()["fit"]["uncertainty"]["scatter"] == 0.0


def test_emps_direction_test_verdict(tmp_path, capsys):
    """EMPS: the published direction-dependent fit has Fv+ 166.7 and Fv- 240.4 N s/m."""
    from pathlib import Path

    emps = Path(__file__).resolve().parents[1] / "data" / "emps" / "DATA_EMPS.mat"
    if not emps.exists():
        pytest.skip("EMPS data not found")
    out = tmp_path / "emps.json"
    code = main(["fit-static", str(emps), "--column", "time=t", "--column", "position=qm", "--column", "force=vir",
                 "--force-gain", "35.15065188", "--model", "coulomb-viscous", "--estimate-mass", "--offset",
                 "--out", str(out)])
    report = capsys.readouterr().out
    assert code == 0
    test = json.loads(out.read_text())["fit"]["direction_test"]
    assert test["differs"] and test["bic_asymmetric"] < test["bic_symmetric"]
    (sigma_2,) = [row for row in test["differences"] if row["name"] == "sigma_2"]
    assert sigma_2["positive"] == pytest.approx(166.7061, rel=0.01)
    assert sigma_2["negative"] == pytest.approx(240.4236, rel=0.01)
    assert abs(sigma_2["z"]) > 10
    assert test["excluded"] == ["F_c"]  # with the offset, the levels' difference is not evidence
    assert "warning: the friction depends on the direction: sigma_2" in report


def test_position_force_error_carried_into_the_plateau_means_matches_its_scatter_over_seeds():
    """The covariance a fitted cogging force gives the plateau means (D C_g D^T) against the
    actual error of those means, mean over each plateau of g_fit - g_true, over noise seeds:
    the standardised errors scatter like a unit normal (neither far below nor above one).
    Plateaus of 8 mm and 20 mm, a 12 mm pitch: each mean keeps part of a pitch's error."""
    from ident.fitting.position import fit_position_force, plateau_covariance

    t = np.arange(0.0, 8.0, 1e-3)
    v = np.select([t < 2, t < 4, t < 6], [0.004, -0.004, 0.01], -0.01)
    x = np.concatenate([[0.0], np.cumsum(v[:-1]) * 1e-3])
    g_true = 1.5 * np.sin(2 * np.pi * x / 0.012 + 0.4)
    z = []
    for seed in range(12):
        noise = np.random.default_rng(seed).normal(0.0, 0.3, t.size)
        d = Dataset(time=t, position=x, force=np.sign(v) * 21.0 + g_true + noise)
        g = fit_position_force(d)
        plateaus = find_plateaus(d, position_force=g.force_function)
        cov = plateau_covariance(d, g, plateaus)
        assert cov is not None and cov.shape == (len(plateaus), len(plateaus)) == (4, 4)
        for j, p in enumerate(plateaus):
            inside = (t >= p.t_start) & (t <= p.t_stop)
            z.append(float(np.mean(g.force_function(x[inside]) - g_true[inside])) / math.sqrt(cov[j, j]))
    spread = float(np.std(z))
    print(f"standardised plateau-mean errors: sd {spread:.2f} over {len(z)}")
    assert 0.5 < spread < 1.5
    assert plateau_covariance(d, fit_position_force(d, kind="none"), plateaus) is None


def test_a_force_logged_with_the_wrong_sign_is_refused(tmp_path, capsys) -> None:
    from pathlib import Path

    from ident.cli import main

    record = Path(__file__).resolve().parents[1] / "data" / "constant_velocity.csv"
    out = tmp_path / "static.json"
    assert main(["fit-static", str(record), "--force-gain", "-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the force opposes the motion on 28 of 28 plateaus" in err[0] and "force sign" in err[0]
    assert not out.exists()
    # the same record as logged fits
    assert main(["fit-static", str(record), "--out", str(out)]) == 0


def test_standard_errors_with_parameters_held_say_they_are_conditional_in_the_model_file():
    """Held (not identifiable) or at a bound: the others' errors leave out its uncertainty, and the file says so."""
    d = plateau_record(Stribeck().force, seed=4, speeds=np.geomspace(1e-2, 0.1, 8), noise=0.05)
    method = fit_static(d, compare=False).to_dict()["fit"]["uncertainty"]["method"]
    assert "conditional on F_s = " in method and "v_s = " in method and "delta = " in method
    assert "the standard errors of F_c, sigma_2 hold these fixed" in method
    from scipy.signal import lfilter

    t = np.arange(0.0, 20.0, 1e-3)  # inverse dynamics at one speed: sigma_2 held at 0
    v = lfilter([1 - math.exp(-0.05)], [1, -math.exp(-0.05)], 0.01 * np.sign(np.sin(2 * np.pi * 0.5 * t + 0.1)))
    F = 20.0 * np.gradient(v, 1e-3) + 20.0 * np.sign(v) + np.random.default_rng(3).normal(0, 0.05, t.size)
    res = fit_inverse_dynamics(Dataset(time=t, position=np.cumsum(v) * 1e-3, force=F), offset=False)
    assert res["sigma_2"].stderr is None and res["mass"].stderr is not None
    assert "conditional on sigma_2 = 0 (held)" in res.to_dict()["fit"]["uncertainty"]["method"]
    clean = fit_static(plateau_record(Stribeck().force, seed=1, noise=0.05), compare=False)
    assert "conditional" not in clean.to_dict()["fit"]["uncertainty"]["method"]


def test_a_comparison_row_says_which_parameter_at_a_bound_it_does_not_count():
    """k of an information criterion leaves out a parameter held at a bound: the row says so."""
    res = fit_static(plateau_record(Stribeck(sigma_2=0.0).force, seed=0, noise=0.05))
    rows = {row["model"]: row for row in res.to_dict()["fit"]["comparison"]}
    assert rows["stribeck"]["at_bound"] == ["sigma_2"] and rows["stribeck"]["n_parameters"] == 4
    assert "k without sigma_2 (at a bound)" in res.report()
    clean = fit_static(plateau_record(Stribeck().force, seed=1, noise=0.05))
    assert all("at_bound" not in row for row in clean.to_dict()["fit"]["comparison"])


def test_an_estimated_mass_at_its_bound_is_a_failed_fit(tmp_path, capsys):
    """No mass explains a force that is a spring of the position (pre-sliding): exit 1 with why, no file."""
    from pathlib import Path

    from ident.errors import FitError

    t = np.arange(0.0, 10.0, 1e-3)
    x = 1e-3 * np.sin(2 * np.pi * 0.5 * t)
    v = np.gradient(x, t)
    spring = Dataset(time=t, position=x, force=2e4 * x + 5.0 * np.sign(v), source="spring.csv")
    with pytest.raises(FitError, match="spring.csv: the estimated mass ended at its bound 1e-06 kg"):
        fit_static(spring, estimate_mass=True, compare=False)
    record = Path(__file__).resolve().parents[1] / "data" / "presliding.csv"
    out = tmp_path / "s.json"
    assert main(["fit-static", str(record), "--estimate-mass", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "mass ended at its bound" in err and "give --mass (kg)" in err and not out.exists()


def test_a_small_reduced_chi_square_does_not_shrink_the_standard_errors():
    """Plateau means closer to the map than their errors say (chance, with few degrees of freedom): the errors
    are those of the plateaus' own errors, not scaled down by the reduced chi-square."""
    speeds = np.geomspace(2e-4, 0.1, 4)
    v = np.r_[speeds, -speeds]
    rng = np.random.default_rng(1)
    truth = Stribeck(20.0, 20.0, 2e-3, 2.0, 50.0)
    plateaus = lambda noise: [Plateau(i, i + 1, 1000, vi, 1e-12, Fi, 0.05) for i, (vi, Fi) in  # noqa: E731
                              enumerate(zip(v, truth.force(v) + noise * rng.standard_normal(v.size)))]
    close = fit_stribeck(plateaus(0.002), model="coulomb-viscous", compare=False)
    honest = fit_stribeck(plateaus(0.05), model="coulomb-viscous", compare=False)
    assert close.summary.method.startswith("weighted") and "does not shrink them" in close.summary.uncertainty
    for name in ("F_c", "sigma_2"):
        assert close[name].stderr == pytest.approx(honest[name].stderr, rel=0.3), name


def test_a_held_stribeck_shape_widens_the_levels_to_cover_the_truth(tmp_path):
    # A plan of three speeds, the slowest inside the Stribeck region: many shapes fit the six
    # plateaus, and the one held bends at the slowest plateau. The levels' errors conditional on
    # it missed the truth by hundreds of them (F_c 21.47 +/- 0.0011 N for 20); with the
    # coulomb-viscous fit's disagreement added they cover it.
    from ident.cli import main
    from ident.modelfile import read_model

    plan = tmp_path / "plan.csv"
    assert main(["plan", "constant-velocity", "--speeds", "3", "--out", str(plan)]) == 0
    for seed in (1, 2):
        record, fitted = tmp_path / f"r{seed}.csv", tmp_path / f"s{seed}.json"
        assert main(["generate", "constant-velocity", "--plan", str(plan), "--seed", str(seed), "--out",
                     str(record)]) == 0
        assert main(["fit-static", str(record), "--out", str(fitted)]) == 0
        mf = read_model(fitted)
        for name, truth in (("F_c", 20.0), ("sigma_2", 50.0)):
            assert abs(mf.values[name] - truth) < 3 * mf.stderr[name], (seed, name)
        assert any("Stribeck shape is held" in w for w in mf.fit["warnings"])


def test_the_comparison_row_of_a_refit_says_so_and_a_linear_coefficient_keeps_its_standard_error(tmp_path, capsys):
    """On the shipped record the coulomb-viscous fit scatters more than the Stribeck fit: its comparison row
    is a refit on the common weights (sigma_2 at its bound there, not in the fit printed), and says so."""
    from pathlib import Path

    from ident.fitting.static.identifiability import NOT_FROM_ZERO

    record = Path(__file__).resolve().parents[1] / "data" / "constant_velocity.csv"
    out = tmp_path / "cv.json"
    assert main(["fit-static", str(record), "--model", "coulomb-viscous", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    doc = json.loads(out.read_text())
    rows = {row["model"]: row for row in doc["fit"]["comparison"]}
    assert rows["coulomb-viscous"]["refit"] is True and "refit" not in rows["stribeck"]
    line = next(line for line in printed.splitlines() if line.strip().startswith("coulomb-viscous"))
    assert "fitted (refit on the common weights)" in line
    assert "model comparison (the same plateaus on common weights" in printed
    sigma_2 = doc["parameters"]["sigma_2"]
    assert sigma_2["stderr"] > sigma_2["value"] > 0  # the fit printed: not at its bound, its standard error kept
    assert sigma_2["note"] == NOT_FROM_ZERO and "identifiable" not in sigma_2
    assert "F_c" in doc["parameters"] and "note" not in doc["parameters"]["F_c"]


def test_the_hints_of_the_warnings_read_as_sentences_and_the_file_keeps_the_printed_words(tmp_path, capsys):
    from ident.fitting.position import POSITION_HINT
    from ident.fitting.static.direction import DIRECTION_HINT

    assert "asymmetric=True" in DIRECTION_HINT and "('" not in DIRECTION_HINT
    assert POSITION_HINT == 'fit it with the map (position_force="auto")'
    asym = plateau_record(lambda v: np.where(v > 0, 22.0, 18.0) * np.sign(v) + 50.0 * v, 0,
                          speeds=np.geomspace(1e-3, 0.1, 6))
    result = fit_static(asym, model="coulomb-viscous")
    assert result.summary.warnings[0].endswith(DIRECTION_HINT)
    path = tmp_path / "asym.csv"
    from ident.data.loaders import write_csv

    write_csv(asym, path)
    out = tmp_path / "asym.json"
    assert main(["fit-static", str(path), "--model", "coulomb-viscous", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    warnings = json.loads(out.read_text())["fit"]["warnings"]
    assert warnings[0].endswith("fit with --asymmetric (or --asymmetric auto: the map of lower BIC)")
    assert all(f"warning: {w}" in printed for w in warnings)


def test_a_one_speed_record_tests_its_directions_and_auto_writes_the_test():
    """The shipped tribometer record (one sliding speed): the two directions' levels are compared."""
    from pathlib import Path

    from ident.data.loaders import load_tribometer

    record = load_tribometer(Path(__file__).resolve().parents[1] / "data" / "tribometer" / "test_data_2.txt")
    for asymmetric in (False, "auto"):
        result = fit_static(record, asymmetric=asymmetric)
        test = result.direction_test
        assert test is not None and [d.name for d in test.differences] == ["F_c"]
        assert "direction test: F_c" in result.report() and "direction_test" in result.to_dict()["fit"]
        assert result.asymmetric == (test.chosen == "direction-dependent")
    both = fit_static(record, asymmetric=True)
    span = both.summary.warnings[0]
    assert "(positive direction, a factor" in span and "(negative direction, a factor" in span
    assert span.count("(") == span.count(")")


@pytest.mark.parametrize("seed", [7, 15, 16])
def test_the_readme_figures_of_the_realistic_axis_hold_on_its_worst_seeds(seed):
    """The README's accuracy on the realistic axis (seeds 0-16): these seeds give its worst levels
    (7), sigma_2 (15) and amplitude (16); the biases it names have their stated sign."""
    import re
    from pathlib import Path

    from ident.data.realistic import RealisticAxis, realistic_record

    text = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())

    def figure(pattern: str) -> float:
        found = re.search(pattern, text)
        assert found, pattern
        return float(found.group(1))

    pitch_bound, amp_bound = figure(r"the cogging pitch within ([\d.]+) %"), figure(r"its amplitudes within ([\d.]+) %")
    level_bound = figure(r"the friction levels per direction within ([\d.]+) %")
    sigma_bound = figure(r"\(sigma_2 within ([\d.]+) %\)")
    z_bound = figure(r"every error within ([\d.]+) of its standard errors")
    axis = RealisticAxis()
    exp = realistic_record("constant-velocity", axis, seed)
    res = fit_static(exp.dataset, asymmetric=True, compare=False, position_force="auto")
    for key in ("F_c_pos", "F_c_neg", "F_s_pos", "F_s_neg", "sigma_2_pos", "sigma_2_neg"):
        est, true = res[key], getattr(axis, key)
        assert abs(100 * (est.value / true - 1.0)) <= (sigma_bound if key.startswith("sigma") else level_bound), key
        assert abs(est.value - true) <= z_bound * est.stderr, key
    g = res.position
    truth = exp.truth["position_force"]["harmonics"]
    assert 0.0 < 100 * (1.0 - g.pitch / truth[0]["pitch"]) <= pitch_bound  # short on every seed
    for h in g.harmonics:
        assert abs(100 * (h.amplitude / truth[h.n - 1]["amplitude"] - 1.0)) <= amp_bound
        assert h.phase < truth[h.n - 1]["phase"]  # low on every seed
    assert g.harmonics[0].amplitude > truth[0]["amplitude"]  # the 2.4 N amplitude high on every seed


def test_a_cogging_over_slow_short_plateaus_is_found_and_the_levels_cover_the_truth(tmp_path, capsys):
    # A plan record of a direction-dependent map with a cogging of 2.4 N at 24 mm over a 66 mm
    # stroke: the slow plateaus each cover a small part of a pitch. The periodogram took the
    # smooth cogging for noise (its smoothness for a correlation inflating that noise 199
    # times): "none found", and the levels were off by 5 to 6 standard errors.
    from ident.modelfile import model_to_dict, write_model
    from ident.models import PeriodicForce, PositionDependent

    static = AsymmetricStribeck(Stribeck(22.3, 27.84, 2.67e-3, 1.94, 47.9), Stribeck(19.68, 24.15, 1.75e-3, 2.04, 54.9))
    cogging = PeriodicForce(0.02397, (1, 2), (2.41, 0.90), (0.593, 2.286))
    truth, plan = tmp_path / "truth.json", tmp_path / "plan.csv"
    write_model(truth, model_to_dict(PositionDependent(static, cogging), plant={"mass": 20.0}))
    assert main(["plan", "constant-velocity", "--hold-time", "0.5", "--min-hold-time", "0.3", "--out", str(plan)]) == 0
    record, fitted = tmp_path / "r.csv", tmp_path / "s.json"
    assert main(["generate", "constant-velocity", "--plan", str(plan), "--truth", str(truth), "--seed", "1",
                 "--out", str(record)]) == 0
    assert main(["fit-static", str(record), "--asymmetric", "--position-force", "auto", "--out", str(fitted)]) == 0
    assert "position force: periodic, pitch 23.9" in capsys.readouterr().out
    mf = read_model(fitted)
    for side, curve in (("_pos", static.positive), ("_neg", static.negative)):
        for name in ("F_c", "F_s", "v_s", "delta", "sigma_2"):
            assert abs(mf.values[name + side] - getattr(curve, name)) < 3 * mf.stderr[name + side], name + side
    assert abs(mf.values["position_pitch"] - cogging.pitch) < 3 * mf.stderr["position_pitch"]


def test_the_report_names_the_plan_speeds_that_gave_no_plateau(tmp_path, capsys):
    # The two slowest speeds of a 14-speed plan stick at each start and overshoot: their holds
    # settle too late to give a plateau. The fit said only "24 plateaus: 12 positive, 12 negative".
    from ident.fitting.plateaus import LostSegment, lost_line
    from ident.modelfile import model_to_dict, write_model

    truth, plan = tmp_path / "truth.json", tmp_path / "plan.csv"
    write_model(truth, model_to_dict(Stribeck(20.0, 25.0, 2e-3, 2.0, 50.0), plant={"mass": 20.0}))
    assert main(["plan", "constant-velocity", "--hold-time", "0.5", "--min-hold-time", "0.3", "--out", str(plan)]) == 0
    record, fitted = tmp_path / "r.csv", tmp_path / "s.json"
    assert main(["generate", "constant-velocity", "--plan", str(plan), "--truth", str(truth), "--seed", "1",
                 "--out", str(record)]) == 0
    capsys.readouterr()
    assert main(["fit-static", str(record), "--out", str(fitted)]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("static friction fit:"))
    assert "(24 plateaus: 12 positive, 12 negative)" in lines[head]
    lost = json.loads(fitted.read_text())["fit"]["lost_plateaus"]
    speeds = sorted({round(abs(g["velocity"]) * 1e3, 2) for g in lost})
    assert len(lost) == 4 and speeds == [0.05, 0.09] and {g["reason"] for g in lost} == {"short"}
    assert all(g["settled"] < g["needed"] for g in lost)
    line = lines[head + 1]
    assert line.startswith("no plateau from 4 constant-speed segments of the record: +0.05, -0.05, +0.0897, "
                           "-0.0897 mm/s too short after the start transient (break-away, stick-slip")
    assert line.endswith("s of the 0.20 s needed")
    rotary = lost_line([LostSegment(0.0, 0.5, 1e-4, "speed", 0.5)], "rotary")
    assert rotary == ("no plateau from 1 constant-speed segment of the record: +0.1 mrad/s its measured speed is "
                      "not constant")
    assert lost_line([]) is None
    # A segment cut short at its end is not said to be cut at its start; many segments of one kind are
    # counted with their range of speeds, not listed one by one.
    end = lost_line([LostSegment(0.0, 0.5, 1e-4, "short", 0.1, "speed", 0.2, "end")])
    assert "too short before its end transient" in end and "start transient" not in end
    speeds = np.linspace(1e-4, 2e-4, 40) * np.resize([1, -1], 40)
    many = lost_line([LostSegment(0.0, 0.5, v, "drift", 0.5) for v in speeds])
    assert many == ("no plateau from 40 constant-speed segments of the record: 40 segments at 0.1 to 0.2 mm/s (both "
                    "ways) its force does not settle (it drifts, as a position force makes it)")
