"""Plant fit: FRF (H1, coherence), 1/(mass s^2 + damping s) behind a zero-order hold, reversals.

Recovery runs on the lead's FRF generator (a multisine riding on a constant-velocity move
of the GMS axis in closed loop). The FRF sees the apparent damping ``damping + F_ss'(v0)``
(the truth file's ``effective_damping``); with the static map its slope is removed.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ident.cli import main
from ident.data.dataset import Dataset
from ident.errors import InputError
from ident.fitting.plant import excited_bins, fit_plant, one_direction_window, zoh_response
from ident.modelfile import read_model
from ident.models.static import Stribeck

SEEDS = (0, 1, 2, 3, 4)


@pytest.fixture(scope="module")
def frf_runs():
    from ident.data.generators import generate_frf

    return {seed: generate_frf(seed=seed) for seed in SEEDS}


@pytest.fixture(scope="module")
def long_frf_runs():
    from ident.data.generators import generate_frf

    return {seed: generate_frf(seed=seed, n_periods=24) for seed in SEEDS}


@pytest.mark.parametrize("damping", [0.0, 30.0, 3000.0])
def test_zoh_response_matches_scipy_discretisation(damping):
    from scipy.signal import cont2discrete, dfreqresp

    m, T = 12.0, 1e-3
    A = np.array([[0.0, 1.0], [0.0, -damping / m]])
    B = np.array([[0.0], [1.0 / m]])
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, np.array([[1.0, 0.0]]), np.array([[0.0]])), T, method="zoh")
    from scipy.signal import dlti

    f = np.array([0.3, 3.0, 30.0, 300.0])
    _, H = dfreqresp(dlti(Ad, Bd, Cd, Dd, dt=T), w=2 * np.pi * f * T)
    assert np.allclose(zoh_response(f, m, damping, T), H.ravel(), rtol=1e-6)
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


def test_reversing_axis_is_detected_and_warned():
    from ident.data.generators import generate_frf

    exp = generate_frf(seed=0, velocity=0.0, n_periods=3)
    res = fit_plant(exp.dataset)
    assert res.reversals > 10 and not res.one_direction
    assert any("reverses" in w and "biases" in w for w in res.summary.warnings)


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
