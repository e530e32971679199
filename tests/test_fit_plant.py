"""Plant fit: FRF (H1, coherence), 1/(mass s^2 + damping s) behind a zero-order hold, reversals.

Recovery runs on the lead's FRF generator (a multisine riding on a constant-velocity move
of the GMS axis in closed loop). The FRF sees the apparent damping ``damping + F_ss'(v0)``
(the truth file's ``effective_damping``); with the static map its slope is removed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.data.dataset import Dataset
from ident.errors import FitError, InputError
from ident.fitting.plant import excited_bins, fit_plant, one_direction_window, zoh_response
from ident.modelfile import read_model
from ident.models.static import Stribeck

SEEDS = (0, 1, 2, 3, 4)
DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="module")
def frf_runs():
    from ident.data.generators import generate_frf

    return {seed: generate_frf(seed=seed) for seed in SEEDS}


@pytest.fixture(scope="module")
def long_frf_runs():
    from ident.data.generators import generate_frf

    return {seed: generate_frf(seed=seed, n_periods=24) for seed in SEEDS}


@pytest.mark.parametrize("damping", [0.0, 30.0, 3000.0, -10.0, -120.0])
def test_zoh_response_matches_scipy_discretisation(damping):
    from scipy.signal import cont2discrete, dfreqresp

    m, T = 12.0, 1e-3
    A = np.array([[0.0, 1.0], [0.0, -damping / m]])
    B = np.array([[0.0], [1.0 / m]])
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, np.array([[1.0, 0.0]]), np.array([[0.0]])), T, method="zoh")
    from scipy.signal import dlti

    f = np.array([0.3, 3.0, 30.0, 300.0])
    _, H = dfreqresp(dlti(Ad, Bd, Cd, Dd, dt=T), w=2 * np.pi * f * T)
    assert np.allclose(zoh_response(f, m, damping, T), H.ravel(), rtol=1e-9)  # negative: an unstable pole
    # the continuous model is the limit T -> 0
    assert zoh_response([0.5], m, damping, 1e-7)[0] == pytest.approx(zoh_response([0.5], m, damping, 0.0)[0], rel=1e-5)


@pytest.mark.parametrize("seed", SEEDS)
def test_plant_recovery_on_generated_frf_run(frf_runs, seed):
    exp = frf_runs[seed]
    mass = exp.truth["parameters"]["mass"]["value"]
    apparent = exp.truth["generator"]["effective_damping"]
    res = fit_plant(exp.dataset, static=Stribeck(), static_source="truth")
    assert res.reversals == 0 and res.one_direction
    assert res.mass == pytest.approx(mass, rel=0.01)
    assert abs(res.mass - mass) < 5 * res.parameters[0].stderr
    # the default record (6 periods) determines the damping to about +/- 10 %:
    # the error must lie within the reported uncertainty
    est = res.apparent_damping
    assert abs(est.value - apparent) < 3 * est.stderr
    assert est.stderr < 0.15 * apparent
    assert res.damping == pytest.approx(0.0, abs=3 * est.stderr)


@pytest.mark.parametrize("seed", SEEDS)
def test_plant_damping_within_5_percent_on_a_longer_run(long_frf_runs, seed):
    exp = long_frf_runs[seed]
    res = fit_plant(exp.dataset)
    assert res.mass == pytest.approx(exp.truth["parameters"]["mass"]["value"], rel=0.005)
    assert res.apparent_damping.value == pytest.approx(exp.truth["generator"]["effective_damping"], rel=0.05)
    assert any("includes the viscous friction slope" in w for w in res.summary.warnings)


def test_reversing_axis_is_detected_and_refused():
    from ident.data.generators import generate_frf

    # a multisine on an axis at rest: it reverses all the time, pre-sliding friction shapes
    # the FRF and the fit gives about 4.6 +/- 3.9 kg for the 20 kg axis: refused with the reason
    exp = generate_frf(seed=0, velocity=0.0, n_periods=3)
    start, stop, reversals, _ = one_direction_window(exp.dataset)
    assert reversals > 10
    with pytest.raises(FitError, match=r"does not determine the plant: mass .*\(relative standard error .*"
                                       r"the axis reverses \d+ times"):
        fit_plant(exp.dataset)


def test_records_without_broadband_excitation_are_refused():
    from ident.data.loaders import load_record

    # constant-velocity plateaus (no excitation of its own, 15 reversals): 151 coherent
    # points, but the FRF is not that of a mass (the fit gives 28 +/- 16 kg for 20 kg: the
    # Welch segments disagree)
    with pytest.raises(FitError, match=r"does not determine the plant: mass 2\d\.\d+ \+/- \d+ kg"):
        fit_plant(load_record(DATA / "constant_velocity.csv"))
    # pre-sliding reversals: a few coherent lines only, no FRF to fit
    with pytest.raises(InputError, match=r"only \d FRF points at excited frequencies .*\(need at least 10\)"):
        fit_plant(load_record(DATA / "presliding.csv"))
    # the held-out pre-sliding record: enough lines, but the mass is not determined
    with pytest.raises(FitError, match="does not determine the plant"):
        fit_plant(load_record(DATA / "presliding_heldout.csv"))


def _without_rows(record: Dataset, rows) -> Dataset:
    """``record`` with the samples ``rows`` dropped (a logger's missing rows)."""
    from dataclasses import replace

    keep = np.ones(record.n_samples, dtype=bool)
    keep[rows] = False
    cols = {k: (None if getattr(record, k) is None else getattr(record, k)[keep])
            for k in ("time", "position", "force", "velocity", "reference", "friction")}
    return replace(record, **cols)


def test_gaps_of_the_time_grid_are_named_and_avoided():
    from ident.data.loaders import load_record

    record = load_record(DATA / "frf.csv")
    # a 50 ms gap: the longer stretch without it (from 10.05 s) is analysed, and the fit says so
    res = fit_plant(_without_rows(record, np.arange(10000, 10050)))
    found = [w for w in res.summary.warnings if "time grid" in w]
    assert len(found) == 1 and "50 samples of the 0.001 s grid missing in 1 gap (50 after sample 10000 at " \
        "t = 9.999 s)" in found[0] and "only its longest stretch without a gap, 10.05-" in found[0]
    assert res.window[0] >= 10.05
    # 100 single rows dropped at random: no long stretch without a gap; the fit warns
    rows = np.random.default_rng(1).choice(np.arange(1000, 25000), 100, replace=False)
    res = fit_plant(_without_rows(record, rows))
    assert any("no stretch without a gap holds 30 % of the record" in w and "100 samples of the 0.001 s grid "
               "missing in 9" in w for w in res.summary.warnings)
    # a failed fit of a record with gaps names the gaps, not the excitation
    plateaus = load_record(DATA / "constant_velocity.csv")
    rows = np.random.default_rng(2).choice(np.arange(1000, plateaus.n_samples - 1000), 100, replace=False)
    with pytest.raises(FitError, match=r"; the time grid has gaps \(100 samples "
                                       r"of the 0.001 s grid missing in \d+ gaps \(.* after sample") as caught:
        fit_plant(_without_rows(plateaus, rows))
    assert "excite with a multisine" not in str(caught.value)


def test_a_lag_of_the_drive_shows_in_the_delay_only_in_part_as_its_description_says():
    from ident.data.realistic import ARTIFACTS, RealisticAxis, realistic_record

    fits, lag = {}, 0.0
    for only in ("none", "delay", "current-loop"):
        exp = realistic_record("frf", axis=RealisticAxis().without(*(a for a in ARTIFACTS if a != only)), seed=3)
        fits[only] = fit_plant(exp.dataset)
        lag = exp.truth["drive"]["actuator_time_constant"] or lag
    base = fits["none"].delay.value
    # a pure delay (one sample late) shows in full; the mass does not move
    assert fits["delay"].delay.value - base == pytest.approx(1e-3, abs=3 * fits["delay"].delay.stderr)
    assert fits["delay"].mass == pytest.approx(fits["none"].mass, rel=1e-3)
    # a first-order lag shows as a third of itself, and the mass comes out higher
    shift = fits["current-loop"].delay.value - base
    assert 0.2 * lag < shift < 0.5 * lag
    assert fits["current-loop"].mass > fits["none"].mass
    text = fits["current-loop"].delay.description
    assert "a pure delay in full" in text and "lag of the drive (a current loop) only in part, the mass taking" in text
    assert text in fits["current-loop"].report()


def test_the_counts_of_lines_and_fitted_points_agree():
    from ident.data.loaders import load_record

    res = fit_plant(load_record(DATA / "frf.csv"))
    n = int(res.fitted.sum())
    lines = int(excited_bins(res.frf.input_psd)[0].sum())
    report = res.report()
    chosen = res.frf.frequency[res.fitted]
    span = f"from {chosen.min():.3g} to {chosen.max():.3g} Hz"
    assert f"{n} points with coherence >= 0.9 {span}" in report.splitlines()[0]
    # the note's range is that of the same points (the band searched said apart)
    assert (f"note: line spectrum (multisine): only bins where the force has a line are fitted; {lines} bins stand 10x "
            f"above the force spectrum's median (the excitation's lines and any other peak of the force), {n} of them "
            f"with coherence >= 0.9 {span} (searched from 0.488 to 400 Hz)") in report


def test_a_quantised_position_without_noise_is_named_as_the_likely_cause():
    """The realistic axis' 10 nm encoder alone (no noise to dither it): the force holds tones of
    the quantisation error that the loop feeds back, and the mass is not determined."""
    from ident.data.realistic import ARTIFACTS, RealisticAxis, realistic_record
    from ident.fitting.plant import position_quantum

    axis = RealisticAxis().without(*(a for a in ARTIFACTS if a != "quantisation"))
    record = realistic_record("frf", axis=axis, seed=3).dataset
    assert position_quantum(record.position) == pytest.approx(1e-8, rel=1e-6)
    with pytest.raises(FitError, match=r"does not determine the plant: .*; the position is quantised in steps of "
                                       r"0\.01 um \(an encoder's count\): with little noise in the loop") as caught:
        fit_plant(record)
    assert "excite with a multisine" not in str(caught.value)
    # the same axis with its noise fits: the message is not given for a quantised position alone
    assert position_quantum(realistic_record("frf", seed=3).dataset.position) is not None


def test_the_shipped_frf_record_gives_the_shipped_plant():
    from ident.data.loaders import load_record

    res = fit_plant(load_record(DATA / "frf.csv"))
    truth = json.loads((DATA / "frf.truth.json").read_text())
    assert res.mass == pytest.approx(truth["parameters"]["mass"]["value"], rel=5e-4)
    # 0.07 %: the residuals' (the record's damping acts continuously: no integration allowance)
    assert res.parameters[0].relative_stderr < 1e-3 and res.summary.rmse < 0.1
    assert res.uncertainty.integration_mass == 0.0


def test_nperseg_must_fit_the_record(tmp_path, capsys):
    t = np.arange(0.0, 4.0, 1e-3)
    d = Dataset(time=t, position=0.01 * t, force=np.random.default_rng(0).normal(0, 1, t.size), source="r.csv")
    for bad in (100000, 16, 2.5):
        with pytest.raises(InputError, match=r"The 'nperseg' parameter must be an int in \[32, 3900\] \(the samples "
                                             r"of the analysed one-direction run"):
            fit_plant(d, nperseg=bad)
    code = main(["fit-plant", str(DATA / "frf.csv"), "--nperseg", "100000", "--static", "none",
                 "--out", str(tmp_path / "plant.json")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "nperseg" in err and "100000" in err
    assert not (tmp_path / "plant.json").exists()


def test_one_direction_window_and_excited_bins():
    t = np.arange(0.0, 6.0, 1e-3)
    x = 0.02 * t + 1e-4 * np.sin(2 * np.pi * 5 * t)
    start, stop, reversals, v = one_direction_window(Dataset(time=t, position=x, force=np.zeros_like(t)))
    assert reversals == 0 and stop - start > 0.9 * len(t)
    S = np.full(200, 1e-6)
    S[10::10] = 1.0
    mask, lines = excited_bins(S)
    assert lines and mask.sum() == 19


def test_plant_needs_motion_and_excitation():
    t = np.arange(0.0, 4.0, 1e-3)
    with pytest.raises(InputError, match="constant"):
        fit_plant(Dataset(time=t, position=np.zeros_like(t), force=np.ones_like(t), source="still"))
    with pytest.raises(InputError, match="coherence"):
        fit_plant(Dataset(time=t, position=0.01 * t, force=np.random.default_rng(0).normal(0, 1, t.size)))


def test_cli_fit_plant_with_static_file(tmp_path, frf_runs, capsys, monkeypatch):
    from ident.data.loaders import write_csv
    from ident.modelfile import model_to_dict, write_model

    csv = write_csv(frf_runs[0].dataset, tmp_path / "frf.csv")
    static = tmp_path / "static.json"
    write_model(static, model_to_dict(Stribeck()))
    monkeypatch.chdir(tmp_path)  # no fitting/static.json here: the default is not used
    out = tmp_path / "plant.json"
    png = tmp_path / "bode.png"
    code = main(["fit-plant", str(csv), "--static", str(static), "--out", str(out), "--plot", str(png)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads(out.read_text())
    assert doc["model"] == "plant" and set(doc["parameters"]) == {"mass", "damping"}
    assert doc["parameters"]["mass"]["unit"] == "kg" and doc["parameters"]["damping"]["unit"] == "N s/m"
    assert doc["fit"]["friction_slope"] == pytest.approx(50.0, rel=1e-3)
    assert read_model(out).plant_value("mass") == pytest.approx(20.0, rel=0.01)
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert "mass" in captured.out and "friction slope" in captured.out
    code = main(["fit-plant", str(csv), "--static", str(tmp_path / "missing.json"), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "missing.json" in err and len(err.splitlines()) == 1


def test_the_coherence_threshold_reported_is_the_one_used():
    from ident.data.loaders import load_record

    res = fit_plant(load_record(DATA / "frf.csv"), min_coherence=0.8)
    assert "coherence >= 0.8 " in res.report().splitlines()[0]
    assert res.to_dict()["fit"]["frf"]["min_coherence"] == 0.8


def test_short_segments_carry_their_leakage_bias_and_a_damping_at_its_bound_says_so() -> None:
    # 64-sample segments put the lowest coherent line at 62.5 Hz, four bins up: the leakage of
    # the Hann window biases the mass 8 % low (18.43 kg for 20), 5 residual standard errors.
    from pathlib import Path

    from ident.data.loaders import load_record

    record = load_record(Path(__file__).resolve().parents[1] / "data/frf.csv")
    res = fit_plant(record, nperseg=64)
    mass = res.parameters[0]
    assert mass.value < 19.0 and abs(mass.value - 20.0) < 3 * mass.stderr
    assert res.uncertainty.segments_mass > 1.0
    assert any("segments this short bias the FRF" in w for w in res.summary.warnings)
    assert any("ended at its bound 0" in w for w in res.summary.warnings)
    assert fit_plant(record).uncertainty.segments_mass == 0.0


def test_a_plant_no_command_would_read_is_not_written(tmp_path, capsys):
    """A time column in milliseconds read as seconds: the mass comes out 1e6 times too large, beyond
    the model file's bounds; the fit fails in one line (exit 1) and writes nothing."""
    root = Path(__file__).resolve().parents[1]
    lines = (root / "data" / "frf.csv").read_text().splitlines()
    body = [line for line in lines if not line.startswith("#")]
    header, rows = body[0], body[1:]
    ms = [",".join([repr(1e3 * float(r.split(",")[0])), *r.split(",")[1:]]) for r in rows]
    (tmp_path / "frf_ms.csv").write_text("\n".join([header, *ms]) + "\n")
    out = tmp_path / "p.json"
    assert main(["fit-plant", str(tmp_path / "frf_ms.csv"), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "if the column holds milliseconds" in err[0], err  # the reader's warning, then
    assert "not written" in err[1] and "mass 2.00038e+07 kg, outside [1e-06, 1e+06] kg" in err[1], err  # the failure
    assert not out.exists()


def test_the_default_static_file_of_the_other_axis_kind_is_named_as_the_default(tmp_path, capsys, monkeypatch):
    # A joint's FRF record with the linear default fitting/static.json: one line that says the file
    # was the default and how to give another (or none).
    from ident.cli import main
    from ident.data.generators import generate
    from ident.data.loaders import write_csv

    record = tmp_path / "frf.csv"
    write_csv(generate("frf").on_axis("rotary").dataset, record)
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    assert main(["fit-plant", str(record), "--out", str(tmp_path / "p.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (f"ident fit-plant: error: fitting/static.json (the default: pass --static FILE, or --static "
                       f"none) is a model of a linear axis (m, N) but {record} is a record of a rotary axis (rad, N m)")
