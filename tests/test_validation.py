"""Closed-loop validation: controllers on the circle test, metrics, the validate command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.modelfile import model_to_dict, write_model
from ident.models import GMS, AxisPlant, Stribeck
from ident.validation.references import circle_reference
from ident.validation.scenario import DesignModel, RunSpec, Scenario, run_validation


@pytest.fixture(scope="module")
def circle_runs():
    # A shorter circle than the default (R 10 mm at 0.25 Hz) keeps the test fast; the friction
    # and the controllers are the defaults.
    plant = AxisPlant()
    design = DesignModel(plant.mass, plant.damping, plant.friction)
    ref = circle_reference(0.01, 0.25, 1e-4, ramp_time=0.5)
    scenario = Scenario(reference=ref, plant=plant, design=design, glitch_window=0.25)
    specs = [RunSpec("pid"), RunSpec("smc"), RunSpec("smc-pseudo"), RunSpec("smc-sat"), RunSpec("smc-pseudo", "gms")]
    return run_validation(scenario, specs)


def test_every_quadrant_crossing_is_evaluated(circle_runs) -> None:
    for run in circle_runs.runs.values():
        assert len(run.metrics.glitches) == 4
        assert all(np.isfinite(run.metrics.glitches))


def test_pid_shows_quadrant_glitches(circle_runs) -> None:
    m = circle_runs.runs["pid"].metrics
    # Friction leaves a spike at each reversal: the glitch stands far above the RMS contour error.
    assert m.glitch_mean > 3 * m.contour_rms
    assert m.glitch_mean > 1e-6


def test_smc_reduces_glitches_and_pseudo_sliding_removes_chattering(circle_runs) -> None:
    runs = {k: r.metrics for k, r in circle_runs.runs.items()}
    assert runs["smc"].glitch_reduction_pct > 50
    assert runs["smc-pseudo"].glitch_reduction_pct > 50
    # Ideal sign switching chatters at the sample rate with about K; pseudo sliding is smooth.
    assert runs["smc"].chattering > 10.0
    assert runs["smc-pseudo"].chattering < 0.05 * runs["smc"].chattering
    assert runs["smc-sat"].chattering < 0.1 * runs["smc"].chattering


def test_exact_gms_feedforward_removes_most_of_the_glitch(circle_runs) -> None:
    ff = circle_runs.runs["smc-pseudo+ff"].metrics
    assert ff.glitch_reduction_pct > 95
    assert ff.glitch_mean < 0.2 * circle_runs.runs["smc-pseudo"].metrics.glitch_mean


def test_metrics_json_contract(circle_runs) -> None:
    d = circle_runs.to_dict()
    assert set(d) == {"pid", "smc", "smc-pseudo", "smc-sat", "smc-pseudo+ff"}
    for m in d.values():
        for key in ("rms_error", "max_error", "glitches", "glitch_mean", "chattering", "glitch_reduction_pct"):
            assert key in m
    assert d["pid"]["glitch_reduction_pct"] == 0.0
    json.dumps(d, allow_nan=False)


@pytest.fixture()
def model_files(tmp_path: Path) -> tuple[Path, Path]:
    design = tmp_path / "gms.json"
    truth = tmp_path / "truth.json"
    fitted = GMS(k=(1.1e7, 2.3e6, 6e5, 1.3e5), alpha=(0.42, 0.28, 0.2, 0.1), C=1800.0,
                 static=Stribeck(20.3, 24.6, 2.1e-3, 1.9, 51.0))
    write_model(design, model_to_dict(fitted, plant={"mass": 20.4, "damping": 0.0}))
    write_model(truth, model_to_dict(GMS(), plant={"mass": 20.0, "damping": 0.0}))
    return design, truth


FAST = ["--radius", "0.01", "--frequency", "0.5", "--sample-time", "2e-4"]


def test_validate_command_writes_metrics_with_mismatch(model_files, tmp_path: Path, capsys) -> None:
    design, truth = model_files
    out = tmp_path / "run"
    code = main(["validate", "--model", str(design), "--plant-params", str(tmp_path / "none.json"),
                 "--plant-model", str(truth), "--controller", "pid", "--compare", "smc-pseudo", "smc-pseudo+ff",
                 "--out", str(out), *FAST])
    assert code == 0
    text = capsys.readouterr().out
    assert "mass 20.4 kg" in text and "truth.json" in text
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics) == ["pid", "smc-pseudo", "smc-pseudo+ff"]
    assert (out / "overview.png").stat().st_size > 10_000
    # Under mismatch the feedforward still helps but is no longer perfect.
    assert 0 < metrics["smc-pseudo+ff"]["glitch_mean"] < metrics["smc-pseudo"]["glitch_mean"]


def test_validate_sweep(model_files, tmp_path: Path, capsys) -> None:
    design, _ = model_files
    out = tmp_path / "sweep"
    code = main(["validate", "--model", str(design), "--controller", "smc-pseudo", "--sweep", "delta=1e-4:1e-3:3",
                 "--out", str(out), *FAST])
    assert code == 0
    sweep = json.loads((out / "sweep.json").read_text())
    g = [m["glitch_mean"] for m in sweep["runs"].values()]
    # A wider pseudo-sliding layer is a softer loop: larger glitches.
    assert g[0] < g[1] < g[2]
    assert (out / "sweep.png").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--model", "{tmp}/missing.json", "--controller", "pid"], "missing.json: model file not found"),
        (["--model", "{design}", "--controller", "pd"], "invalid choice: 'pd'"),
        (["--model", "{design}", "--controller", "smc", "--K", "-5"], "--K must be positive"),
        (["--model", "{design}", "--controller", "pid", "--frequency", "20"], "the reference needs"),
        (["--model", "{design}", "--controller", "pid", "--compare", "lqr"], "--compare 'lqr'"),
        (["--model", "{design}", "--controller", "pid", "--sweep", "K=1:2"], "--sweep expects"),
    ],
)
def test_validate_bad_input_exits_2(model_files, tmp_path: Path, capsys, argv, message) -> None:
    design, _ = model_files
    argv = [a.format(tmp=tmp_path, design=design) for a in argv]
    out = tmp_path / "never"
    try:
        code = main(["validate", *argv, "--out", str(out)])
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()
