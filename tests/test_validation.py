"""Closed-loop validation: controllers on the circle test, metrics, the validate command."""

from __future__ import annotations

import json
import math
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
    # Every figure of a run has its unit (the lists and numbers; not the nested blocks).
    for m in d.values():
        figures = {k for k, v in m.items() if isinstance(v, (int, float, list)) and not isinstance(v, bool)}
        assert figures <= set(m["units"]), figures - set(m["units"])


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


def test_validate_command_writes_metrics_with_mismatch(model_files, tmp_path: Path, capsys, monkeypatch) -> None:
    design, truth = model_files
    out = tmp_path / "run"
    # No plant file in the working folder: the design mass comes from the model file.
    monkeypatch.chdir(tmp_path)
    code = main(["validate", "--model", str(design),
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
    assert "lost the track" not in capsys.readouterr().out
    # A switching gain far below the friction (F_s 24.6 N) cannot hold the axis: the table says so.
    assert main(["validate", "--model", str(design), "--controller", "smc-pseudo", "--sweep", "K=2:60:3",
                 "--out", str(tmp_path / "weak"), *FAST]) == 0
    assert "note: K = 2, 10.95 N: the loop lost the track" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--model", "{tmp}/missing.json", "--controller", "pid"], "missing.json: model file not found"),
        (["--model", "{design}", "--controller", "pd"], "--controller 'pd' is not a run"),
        (["--model", "{design}", "--controller", "smc", "--K", "-5"], "--K must be positive"),
        (["--model", "{design}", "--controller", "pid", "--frequency", "20"], "the reference needs"),
        (["--model", "{design}", "--controller", "pid", "--compare", "lqr"], "--compare 'lqr'"),
        (["--model", "{design}", "--controller", "pid", "--sweep", "K=1:2"], "--sweep expects"),
        (["--model", "{design}", "--controller", "smc-pseudo", "--feedforward", "static", "--compare",
          "smc-pseudo+ff"], "--compare names smc-pseudo+ff again: --controller smc-pseudo with --feedforward static"),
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


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--duration", "1"], "--duration must be at least 2.5 s (a quarter revolution at 0.1 Hz)"),
        (["--reference", "sine", "--duration", "4"], "--duration must be at least 5 s (half a period"),
        (["--force-limit", "-1"], "--force-limit must be a finite positive number [N; N m on a rotary axis]"),
        (["--force-limit", "0"], "--force-limit must be a finite positive number [N; N m on a rotary axis]"),
        (["--encoder", "nan"], "--encoder must be a finite non-negative number [m; rad on a rotary axis]. Got nan"),
        (["--observer", "nan"], "--observer must be a finite non-negative number [Hz]. Got nan"),
        (["--noise", "inf"], "--noise must be a finite non-negative number [m; rad on a rotary axis]"),
        (["--encoder", "1"], "--encoder (1 m; rad on a rotary axis) must be finer than a tenth of the radius (0.003)"),
        (["--plant-params", "{tmp}/plnat.json"], "--plant-params {tmp}/plnat.json does not exist"),
        (["--duration", "inf"], "--duration must be a finite positive number [s]. Got inf"),
        (["--sample-time", "inf"], "--sample-time must be a finite positive number [s]. Got inf"),
        (["--sample-time", "0.5"], "--sample-time must be at most 0.0625 s"),
        (["--sample-time", "1e-9"], "GiB of memory"),
        (["--duration", "1e4"], "raise --sample-time or --duration"),
        (["--controller", "smc", "--sample-time", "1e-9", "--duration", "0.001"], "--duration must be at least"),
        (["--sweep", "K=10:10:3"], "expected distinct finite positive START and STOP"),
        (["--sweep", "K=10:inf:3"], "expected distinct finite positive START and STOP"),
        (["--controller", "smc", "--K", "inf"], "--K must be positive and finite [N; N m on a rotary axis]. Got inf"),
        (["--controller", "smc", "--lam", "inf"], "--lam must be positive and finite [1/s]. Got inf"),
        (["--baseline", "smc"], "--baseline must be one of the run labels"),
        (["--reference", "{tmp}/nothere.csv"], "--reference {tmp}/nothere.csv does not exist"),
    ],
)
def test_validate_input_cases_exit_2_before_any_simulation(model_files, tmp_path: Path, capsys, monkeypatch,
                                                           argv, message) -> None:
    from ident.validation import scenario

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated before refusing the input")

    monkeypatch.setattr(scenario, "run_one", no_simulation)
    design, _ = model_files
    argv = [a.format(tmp=tmp_path) for a in argv]
    if "--controller" not in argv:
        argv = ["--controller", "pid", *argv]
    out = tmp_path / "never"
    code = main(["validate", "--model", str(design), *argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message.format(tmp=tmp_path) in err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_memory_estimate_names_the_figure(monkeypatch) -> None:
    from ident.errors import InputError
    from ident.validation import build

    # 1e-9 s over the default circle (1 s run-in, 2 s to the first crossing, 7.5 s to the
    # fourth, 0.5 s tail: 11 s): 1.1e10 samples, 20 arrays of 8 bytes per axis and run.
    samples = build.ScenarioOptions(sample_time=1e-9).built_in_samples()
    assert abs(samples - 1.1e10) <= 1
    assert build.estimate_memory(samples, 1) == samples * (9 + 20) * 8
    monkeypatch.setattr(build, "memory_bound", lambda: 2**30)
    with pytest.raises(InputError, match=r"about 2376\.7 GiB .* allows 1\.0 GiB"):
        build.check_memory(samples, 1)


@pytest.mark.parametrize("argv", [["--observer", "1e4"], ["--bandwidth", "1e6"]])
def test_unstable_loop_exits_1_without_a_figure(model_files, tmp_path: Path, capsys, argv) -> None:
    design, _ = model_files
    out = tmp_path / "unstable"
    code = main(["validate", "--model", str(design), "--controller", "pid", *argv, "--out", str(out), *FAST])
    err = capsys.readouterr().err
    assert code == 1
    assert "the closed loop diverged: run 'pid'" in err
    assert not out.exists()


def test_plot_survives_non_positive_glitches(circle_runs) -> None:
    from dataclasses import replace

    runs = {k: replace(r, metrics=replace(r.metrics, glitches=(0.0,) * len(r.metrics.glitches)))
            for k, r in circle_runs.runs.items()}
    fig = replace(circle_runs, runs=runs).plot()
    fig.canvas.draw()
    assert fig.axes[3].get_yscale() == "linear"
    assert circle_runs.plot().axes[3].get_yscale() == "log"
    # Runs within tenfold of each other: bars from 0 on a linear axis, so that their lengths compare.
    close = {k: replace(r, metrics=replace(r.metrics, glitches=tuple(1e-6 * (1 + i) for i, _ in
                                                                       enumerate(r.metrics.glitches))))
             for k, r in circle_runs.runs.items()}
    bars = replace(circle_runs, runs=close).plot().axes[3]
    assert bars.get_yscale() == "linear" and bars.get_ylim()[0] == 0.0
    assert circle_runs.plot().axes[3].get_ylim()[0] == 10.0 ** np.floor(np.log10(0.5 * min(
        min(r.metrics.glitches) for r in circle_runs.runs.values()) * 1e6))


def test_plot_into_given_axes(circle_runs) -> None:
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.subplots()
    assert circle_runs.plot(ax) is fig
    assert len(ax.lines) == len(circle_runs.runs) + 1  # every run and the reference circle


def test_reference_csv_with_time_and_position_only(model_files, tmp_path: Path) -> None:
    design, _ = model_files
    t = np.arange(0.0, 6.0, 1e-3)
    csv = tmp_path / "ref.csv"
    np.savetxt(csv, np.c_[t, 0.005 * np.sin(2 * np.pi * 0.5 * t)], delimiter=",", header="time,position",
               comments="")
    out = tmp_path / "csv"
    code = main(["validate", "--model", str(design), "--controller", "pid", "--reference", str(csv),
                 "--frequency", "0.5", "--sample-time", "2e-4", "--out", str(out)])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    # Reversals at the sine's peaks: 0.5 s, 1.5 s, ... (six in six seconds).
    assert len(metrics["pid"]["glitches"]) == 6


def test_a_reference_file_coarser_than_the_controllers_adds_no_chattering(model_files, tmp_path: Path, capsys) -> None:
    """A smooth move logged at 1 kHz for controllers at 10 kHz: interpolated by a cubic spline (no steps
    in the feedforward's acceleration for the loop to chatter on), it scores as the same move at 10 kHz."""
    design, _ = model_files
    chattering = {}
    for rate in (1000, 10000):
        t = np.arange(0.0, 2.0 + 0.5 / rate, 1.0 / rate)
        csv = tmp_path / f"ref{rate}.csv"
        np.savetxt(csv, np.c_[t, 0.005 * (1 - np.cos(np.pi * t))], delimiter=",", header="time,position", comments="")
        assert main(["validate", "--model", str(design), "--controller", "pid", "--reference", str(csv),
                     "--out", str(tmp_path / f"v{rate}")]) == 0
        chattering[rate] = json.loads((tmp_path / f"v{rate}" / "metrics.json").read_text())["pid"]["chattering"]
    assert abs(chattering[1000] / chattering[10000] - 1) < 0.1, chattering
    assert "interpolated by a cubic spline from its 1000 Hz" in capsys.readouterr().out


def test_reference_csv_in_ms_is_refused_by_its_size(model_files, tmp_path: Path, capsys, monkeypatch) -> None:
    from ident.validation import build

    design, _ = model_files
    t = np.arange(0.0, 46574.0, 2.0)  # a record of 46.6 s logged in ms, read as s
    csv = tmp_path / "ref_ms.csv"
    np.savetxt(csv, np.c_[t, 0.01 * np.sin(2 * np.pi * t / 4000)], delimiter=",", header="time,position", comments="")
    monkeypatch.setattr(build, "memory_bound", lambda: 8 * 2**30)
    code = main(["validate", "--model", str(design), "--controller", "pid", "--reference", str(csv),
                 "--out", str(tmp_path / "never")])
    err = capsys.readouterr().err
    assert code == 2
    assert "GiB of memory" in err and "46572 s long; a time column in ms?" in err
    # one line for the data warning (with the hint that validate accepts), one for the error
    warning, error = err.strip().splitlines()
    assert warning.startswith("ident validate: warning: ") and "--column time=time:ms" in warning
    assert error.startswith("ident validate: error: ")


def test_out_folder_keeps_the_users_files(model_files, tmp_path: Path) -> None:
    design, _ = model_files
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "notes.txt").write_text("mine")
    assert main(["validate", "--model", str(design), "--controller", "pid", "--out", str(keep), *FAST]) == 0
    assert (keep / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in keep.iterdir()) == ["metrics.json", "notes.txt", "overview.png", "report.txt"]


def test_out_folder_holding_the_inputs_keeps_them(model_files, tmp_path: Path) -> None:
    design, truth = model_files
    before = {p.name: p.read_bytes() for p in (design, truth)}
    code = main(["validate", "--model", str(design), "--plant-model", str(truth), "--controller", "pid",
                 "--out", str(tmp_path), *FAST])
    assert code == 0
    assert {p.name: p.read_bytes() for p in (design, truth)} == before
    assert (tmp_path / "metrics.json").exists()


def test_out_naming_an_input_is_refused(model_files, tmp_path: Path, capsys) -> None:
    design, _ = model_files
    folder = tmp_path / "m"
    folder.mkdir()
    model = folder / "metrics.json"
    model.write_bytes(design.read_bytes())
    code = main(["validate", "--model", str(model), "--controller", "pid", "--out", str(folder), *FAST])
    assert code == 2
    assert "would overwrite the input" in capsys.readouterr().err
    assert model.read_bytes() == design.read_bytes()


def _whole_record_figures(t, start, rx, ry, px, py, fx, fy, radius, reversals, window):
    """The figures of the evaluation window as whole-record formulas (the definition)."""
    from ident.validation.metrics import contour_error, glitch_heights, rms

    ex, ey = (rx - px)[start:], (ry - py)[start:]
    norm = np.hypot(ex, ey)
    # The norm's RMS: sqrt of the mean of e_x^2 + e_y^2, the two axes' sums of squares added.
    norm_rms = float(np.sqrt((np.sum(ex * ex) + np.sum(ey * ey)) / len(ex)))
    ce = (rx - px) if radius is None else contour_error(px, py, radius)
    u = np.concatenate([fx[start:], fy[start:]])
    return (norm_rms, float(norm.max()), rms(ex), float(np.abs(ex).max()), rms(ey), float(np.abs(ey).max()),
            rms(ce[start:]), float(np.abs(ce[start:]).max()), rms(u),
            tuple(glitch_heights(t, ce, reversals, window).tolist()))


@pytest.mark.parametrize("n, radius", [(50_003, 0.03), (20_011, None), (1_000, 0.03)])
def test_window_figures_are_the_whole_record_formulas_bit_for_bit(n: int, radius: float | None) -> None:
    from ident.validation.metrics import window_figures

    rng = np.random.default_rng(n)
    t = np.arange(n) * 1e-4
    theta = np.linspace(0.0, 7.0, n)
    rx, ry = 0.03 * np.cos(theta), 0.03 * np.sin(theta)
    px, py = rx + 1e-6 * rng.standard_normal(n), ry + 1e-6 * rng.standard_normal(n)
    fx, fy = 20.0 * rng.standard_normal(n), 5.0 + rng.standard_normal(n)
    start = n // 7
    # Windows inside the record, one over its end, one past it (no samples: NaN).
    reversals = (t[start] + 0.01, t[n // 2], t[-1] - 0.002, t[-1] + 1.0)
    w = window_figures(t, start, (rx, ry), (px, py), (fx, fy), radius, reversals, 0.05)
    ours = (w.rms_error, w.max_error, w.rms_error_x, w.max_error_x, w.rms_error_y, w.max_error_y, w.contour_rms,
            w.contour_max, w.control_effort, w.glitches)
    theirs = _whole_record_figures(t, start, rx, ry, px, py, fx, fy, radius, reversals, 0.05)
    assert ours[:9] == theirs[:9]
    assert ours[9][:3] == theirs[9][:3] and np.isnan(ours[9][3]) and np.isnan(theirs[9][3])
    # The norm's RMS is that of hypot(e_x, e_y) and the exactly rounded one, to rounding.
    ex, ey = (rx - px)[start:], (ry - py)[start:]
    exact = math.sqrt(math.fsum(np.concatenate([ex * ex, ey * ey]).tolist()) / len(ex))
    assert abs(w.rms_error - exact) <= 4e-16 * exact
    assert abs(w.rms_error - float(np.sqrt(np.mean(np.hypot(ex, ey) ** 2)))) <= 4e-16 * exact


@pytest.mark.parametrize("seed", range(3))
def test_the_norm_peak_and_the_magnitude_peak_are_the_whole_formulas(seed: int) -> None:
    from ident.validation.metrics import abs_peak, norm_peak

    rng = np.random.default_rng(seed)
    x, y = 1e-6 * rng.standard_normal(5_000), 1e-6 * rng.standard_normal(5_000)
    # Ties of the largest norm in both orders, a sample of each sign and exact zeros.
    x[10], y[10], x[20], y[20] = 3e-5, 4e-5, -4e-5, 3e-5
    cases = [(x, y), (np.zeros(3), -np.zeros(3)), (np.array([1e-200, 0.0]), np.array([0.0, 1e-201])),
             (np.array([1.0, np.nan]), np.array([0.0, 1.0])), (np.array([np.inf, 1.0]), np.array([np.nan, 0.0]))]
    for a, b in cases:
        whole, peak = float(np.hypot(a, b).max()), norm_peak(a, b)
        assert peak == whole or (np.isnan(whole) and np.isnan(peak))
        for values in (a, b):
            whole = float(np.abs(values).max())
            got = abs_peak(values)
            assert (got == whole and math.copysign(1.0, got) == 1.0) or (np.isnan(whole) and np.isnan(got))


def test_pairwise_sums_are_numpys_sum_for_any_length() -> None:
    from ident.validation.metrics import pairwise_sums

    x = np.random.default_rng(3).standard_normal(70_001) + 1e3
    for n in (1, 7, 128, 129, 1_000, 8_193, 70_001):
        for leaf in (128, 1_000, 8_192):
            (total,) = pairwise_sums(n, lambda lo, hi: (float(np.add.reduce(x[lo:hi])),), leaf)
            assert total == float(np.sum(x[:n]))


def test_chattering_of_rows_given_apart_is_that_of_the_stacked_rows() -> None:
    from ident.validation.metrics import PARALLEL_SAMPLES, chattering_indices

    rng = np.random.default_rng(4)
    for n in (3_000, PARALLEL_SAMPLES + 5):
        u = np.stack([40.0 * np.sign(rng.standard_normal(n)), rng.standard_normal(n)])
        assert chattering_indices([u[0], u[1]], 1e-4).tolist() == chattering_indices(u, 1e-4).tolist()


def test_a_spare_noise_serves_the_metrics_and_changes_no_number(circle_runs) -> None:
    from ident.validation.scenario import encoder_noise

    scenario, specs = circle_runs.scenario, [circle_runs.runs[label].spec for label in ("pid", "smc")]
    kept, spare = encoder_noise(scenario), encoder_noise(scenario)
    a = run_validation(scenario, specs, noise=kept)
    b = run_validation(scenario, specs, noise=spare, spare_noise=True)
    assert a.to_dict() == b.to_dict()
    assert all(a.runs[label].axes == circle_runs.runs[label].axes for label in a.runs)
    # Not lent: the caller's noise is untouched; lent: the last run's filter wrote over it.
    assert np.array_equal(kept, encoder_noise(scenario)) and not np.array_equal(spare, kept)


def test_run_metrics_in_chunks_are_the_whole_record_ones(circle_runs, monkeypatch) -> None:
    from ident.validation import scenario as scenario_module

    result = circle_runs
    run = result.runs["pid"]
    chunked = scenario_module._evaluate(result.scenario, run.x, run.y)
    # An unsorted time base takes the whole-record path: the same numbers on this record.
    monkeypatch.setattr(scenario_module, "is_sorted", lambda t: False)
    whole = scenario_module._evaluate(result.scenario, run.x, run.y)
    assert chunked == whole


@pytest.mark.parametrize("seed", range(4))
def test_chunked_column_extremes_are_those_of_each_whole_run(seed: int, monkeypatch) -> None:
    from ident import plotting

    rng = np.random.default_rng(seed)
    n, run, factor = int(rng.integers(10, 40_000)), int(rng.integers(1, 2_500)), int(rng.integers(1, 6))
    v = np.round(rng.normal(size=n).cumsum())  # rounded: ties, which go to the first sample
    v[rng.integers(0, n, 5)] += rng.normal(0, 100, 5)  # glitches of one sample
    monkeypatch.setattr(plotting, "DECIMATION_CHUNK", int(rng.integers(1, 5_000)))  # runs cut into many chunks

    def values(k):
        return v[k]

    lowest, highest = plotting.column_extremes(n, run, values)
    starts = range(0, n, run)
    assert lowest.tolist() == [s + int(np.argmin(v[s:s + run])) for s in starts]
    assert highest.tolist() == [s + int(np.argmax(v[s:s + run])) for s in starts]
    coarse = plotting.coarser_extremes(lowest, highest, factor, values)
    whole = plotting.column_extremes(n, factor * run, values)
    assert [c.tolist() for c in coarse] == [w.tolist() for w in whole]


def test_overview_lines_keep_every_pixel_columns_extremes(circle_runs) -> None:
    from ident.plotting import minmax_run, pixel_columns

    result = circle_runs
    ref = result.scenario.reference
    first = int(np.searchsorted(ref.t, ref.evaluate_from))
    fig = result.plot()
    ax_c, ax_e = fig.axes[0], fig.axes[1]
    fine = 4 * pixel_columns(ax_c)
    n = len(ref.t) - first
    run = fine // pixel_columns(ax_e) * minmax_run(n, fine)
    for r, contour, line in zip(result.runs.values(), ax_c.lines, ax_e.lines):
        x, y = r.x.position[first:], r.y.position[first:]
        error = (np.sqrt(x**2 + y**2) - ref.radius) * 1e6
        t, drawn = line.get_xdata(), line.get_ydata()
        assert len(drawn) <= 2 * pixel_columns(ax_e) + 2 < n  # a screen's worth, not every sample
        at = np.searchsorted(ref.t[first:], t)
        assert np.array_equal(ref.t[first:][at], t) and np.array_equal(error[at], drawn)
        # Every run of samples (one pixel column) shows the range of all its samples.
        for start in range(0, n, run):
            part = drawn[(at >= start) & (at < start + run)]
            assert part.max() == error[start:start + run].max() and part.min() == error[start:start + run].min()
        # The contour panel: every glitch peak, magnified, at four points per pixel column.
        xm, ym = contour.get_xdata() * 1e-3, contour.get_ydata() * 1e-3
        assert len(xm) <= 2 * fine + 2
        gain = 0.2 * ref.radius / max(run_.metrics.contour_max for run_ in result.runs.values())
        radial = (np.hypot(xm, ym) - ref.radius) / gain * 1e6
        assert radial.max() == pytest.approx(error.max(), rel=1e-6)
        assert radial.min() == pytest.approx(error.min(), rel=1e-6)


@pytest.mark.parametrize("heights", [[8.1, 0.3, 1.1, 0.03], [0.0, -1.0, 2.0, np.nan]])
def test_glitch_bars_draw_what_axes_bar_draws(heights: list[float]) -> None:
    from ident.plotting import new_figure
    from ident.validation.plots import glitch_bars

    h = np.array(heights)
    images, limits = [], []
    for ours in (False, True):
        fig, axes = new_figure(size=(4.0, 3.0), margins={"left": 0.15, "right": 0.95, "bottom": 0.1, "top": 0.95})
        ax = axes[0, 0]
        for j in range(3):
            x = np.arange(len(h)) + j * 0.25
            if ours:
                glitch_bars(ax, x, h * (j + 1), 0.25, f"C{j}", f"run {j}")
            else:
                ax.bar(x, h * (j + 1), 0.25, label=f"run {j}")
        if np.all(h > 0):
            ax.set_yscale("log")
        ax.legend(loc="best")
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba()).copy())
        limits.append((ax.get_xlim(), ax.get_ylim()))
    assert limits[0] == limits[1]
    assert np.array_equal(images[0], images[1])


def test_validate_draws_the_scenarios_noise_while_building_it(model_files, monkeypatch) -> None:
    from ident.errors import InputError
    from ident.validation import run as run_module
    from ident.validation.build import ScenarioOptions
    from ident.validation.scenario import encoder_noise

    seen = {}
    real = run_module.run_validation

    def spy(scenario, specs, *args, noise=None, **kwargs):
        # A copy: validate lends the noise's memory to the metrics once the runs are simulated.
        seen["scenario"], seen["noise"], seen["spare"] = scenario, noise.copy(), kwargs.get("spare_noise")
        return real(scenario, specs, *args, noise=noise, **kwargs)

    monkeypatch.setattr(run_module, "run_validation", spy)
    options = ScenarioOptions(radius=0.01, frequency=0.5, sample_time=2e-4, seed=7)
    run_module.validate(model_files[0], "pid", options=options)
    assert seen["noise"] is not None and np.array_equal(seen["noise"], encoder_noise(seen["scenario"]))
    assert seen["spare"] is True
    with pytest.raises(InputError, match="'noise' parameter must have shape"):
        real(seen["scenario"], [RunSpec("pid")], noise=seen["noise"][:, 1:])


_COUNTED_FORKS = r"""
import sys
import ident.fileio as fileio
import ident.validation.run as run_module
from ident.cli import main

forks = [0]
submit = fileio.BackgroundContents.submit_group
def counted(self, names, produce):
    submit(self, names, produce)
    forks.append(self.forked)
fileio.BackgroundContents.submit_group = counted
"""

_FAILING_FIGURE = _COUNTED_FORKS + r"""
def broken(self, ax=None):
    raise RuntimeError("no room left for the figure")
run_module.ValidationResult.plot = broken
code = main(sys.argv[1:])
print("exit", code, "forked", max(forks))
"""


def test_validate_draws_its_two_figures_without_a_child(model_files, tmp_path: Path) -> None:
    """The overview and the small glitch-per-revolution figure alone are drawn one after the other
    in the command's process: a child would cost more (the fork, and every page either process
    then touches copied) than the small figure it draws beside; a third figure, or the overview
    with another (its --plot copy), takes children."""
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    script = _COUNTED_FORKS + 'code = main(sys.argv[1:])\nprint("exit", code, "forked", max(forks))\n'
    for duration, extra, forked in (("23", (), 0), ("23", ("--plot", str(tmp_path / "again.png")), 2),
                                    ("2", ("--plot", str(tmp_path / "short.png")), 1)):
        out = tmp_path / f"run{duration}-{forked}"
        argv = ["validate", "--model", str(model_files[0]), "--controller", "pid", "--duration", duration,
                "--out", str(out), *FAST, *extra]
        done = subprocess.run([sys.executable, "-c", script, *argv], capture_output=True, text=True,
                              timeout=120, env={**os.environ, "PYTHONPATH": str(root)})
        assert done.stdout.splitlines()[-1] == f"exit 0 forked {forked}", done.stdout + done.stderr
        assert (out / "glitch_per_revolution.png").exists() == (duration == "23")


def test_validate_figure_failing_in_its_child_exits_1_with_a_message(model_files, tmp_path: Path) -> None:
    """The overview fails in its forked child (with ``--plot``, three figures: the last is drawn
    in the caller; a fresh process: the suite's threads would draw all in the caller): exit 1,
    one line naming the file and the error, the old folder untouched, the plot not written."""
    import os
    import subprocess
    import sys

    design, _ = model_files
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("old")
    root = Path(__file__).resolve().parents[1]
    argv = ["validate", "--model", str(design), "--controller", "pid", "--duration", "4", "--out", str(out), *FAST,
            "--plot", str(tmp_path / "plot.png")]
    done = subprocess.run([sys.executable, "-c", _FAILING_FIGURE, *argv], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "PYTHONPATH": str(root)})
    assert done.stdout.splitlines()[-1] == "exit 1 forked 2", done.stdout + done.stderr
    assert not (tmp_path / "plot.png").exists()
    last = done.stderr.strip().splitlines()[-1]
    assert last == (f"ident validate: failed: {out / 'overview.png'}: could not be made "
                    f"(RuntimeError: no room left for the figure)"), done.stderr
    assert "Traceback" not in done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
    assert (out / "metrics.json").read_text() == "old"


def test_validation_files_draw_the_same_figures_as_before(circle_runs) -> None:
    """``ValidationRun.files()`` hands out builders: each draws the figure the result's own
    ``plot`` draws (the bytes of a PNG at the command's resolution)."""
    from types import SimpleNamespace

    from ident.fileio import figure_bytes
    from ident.validation.build import ScenarioSetup
    from ident.validation.run import ValidationRun

    run_ = ValidationRun(ScenarioSetup(SimpleNamespace(loop=None, observer_bandwidth_hz=0.0)), circle_runs)  # type: ignore[arg-type]
    files = run_.files()
    assert [name for name, content in files.items() if callable(content)] == ["overview.png"]
    assert figure_bytes(files["overview.png"]()) == figure_bytes(circle_runs.plot())


@pytest.mark.parametrize("friction", [
    Stribeck(), Stribeck(F_c=30.0, F_s=10.0, v_s=0.05, delta=1.3, sigma_2=400.0), GMS(),
    "asymmetric", "coulomb-viscous", "lugre",
])
def test_feasibility_bound_is_above_the_peak_and_decides_as_the_peak(friction) -> None:
    from ident.errors import InputError
    from ident.models import AsymmetricStribeck, CoulombViscous, LuGre
    from ident.validation.scenario import check_feasible, force_bound, force_needed

    made = {"asymmetric": AsymmetricStribeck(Stribeck(F_s=40.0, sigma_2=10.0), Stribeck(F_c=5.0, sigma_2=90.0)),
            "coulomb-viscous": CoulombViscous(F_c=12.0, sigma_2=300.0), "lugre": LuGre()}
    friction = made.get(friction, friction) if isinstance(friction, str) else friction
    ref = circle_reference(0.03, 2.0, 1e-4, revolutions=0.5)  # a fast circle: the map's sides both matter
    plant = AxisPlant(friction=friction, damping=7.0)
    needs = [force_needed(plant, v, a) for v, a in ((ref.vx, ref.ax), (ref.vy, ref.ay))]
    bounds = [force_bound(plant, v, a) for v, a in ((ref.vx, ref.ax), (ref.vy, ref.ay))]
    assert all(n <= b for n, b in zip(needs, bounds)), (needs, bounds)
    need = max(needs)
    # A limit between the peak and the bound passes; one just under the peak is refused, quoting the peak.
    for limit, refused in ((need * (1 + 1e-12), False), (need * (1 - 1e-6), True)):
        scenario = Scenario(ref, AxisPlant(friction=friction, damping=7.0, force_limit=limit),
                            DesignModel(20.0, 7.0, friction))
        if refused:
            with pytest.raises(InputError, match=f"needs {need:.1f} N but the motor is limited"):
                check_feasible(scenario)
        else:
            check_feasible(scenario)


def test_a_loop_at_its_force_limit_is_written_with_a_warning(model_files, tmp_path: Path, capsys) -> None:
    # A PID placed far above what the sample rate carries chatters between the force limits:
    # bounded (no divergence), but not a working loop, and the run says so.
    design, _ = model_files
    assert main(["validate", "--model", str(design), "--controller", "pid", "--bandwidth", "1500",
                 "--duration", "3", "--out", str(tmp_path / "sat")]) == 0
    err = capsys.readouterr().err
    assert "warning: run 'pid': its motor force is" in err and "sits at its force limit" in err
    assert "scenario.py" not in err  # one line for the user, not a source location
    saved = (tmp_path / "sat" / "report.txt").read_text()
    assert "\nwarning: run 'pid': its motor force is" in saved and "warning: --sample-time" in saved


def test_the_report_names_a_disturbance_observer(model_files, tmp_path: Path) -> None:
    # it changes every run's numbers, so the saved report (and the printed notes) say it ran
    design, _ = model_files
    out = tmp_path / "obs"
    assert main(["validate", "--model", str(design), "--controller", "pid", "--observer", "50", "--frequency", "0.5",
                 "--duration", "0.5", "--sample-time", "2e-4", "--out", str(out)]) == 0
    assert "disturbance observer: 50 Hz bandwidth on every run" in (out / "report.txt").read_text()


def test_a_static_map_plant_sticks_at_the_reversals(model_files, tmp_path: Path) -> None:
    """A static map as the plant is stepped exactly: each axis comes to rest at its reversals (and
    nowhere else) and stays there while the force is within the break-away level, with no warning."""
    from ident.validation.build import ScenarioOptions
    from ident.validation.run import validate

    static = tmp_path / "static.json"
    write_model(static, model_to_dict(Stribeck(20.3, 24.6, 2.1e-3, 1.9, 51.0), plant={"mass": 20.4, "damping": 0.0}))
    options = ScenarioOptions(radius=0.01, frequency=0.5, sample_time=2e-4, duration=2.0)
    done = validate(static, "pid", options=options)
    assert not [w for w in done.warnings if "static map" in w or "stiction" in w], done.warnings
    run = done.result.runs["pid"]
    ref = done.result.scenario.reference
    for axis in (run.x, run.y):
        # At rest for whole samples (stepped without stiction, an axis would creep through them).
        rest = np.flatnonzero(np.diff(axis.position) == 0.0) * options.sample_time
        rest = rest[rest >= ref.evaluate_from]  # after the start from rest
        assert rest.size >= 5
        # The circle starts at a reversal of the x axis, which the evaluation does not count.
        turns = np.array([ref.evaluate_from, *ref.reversals])
        assert np.all(np.min(np.abs(rest[:, None] - turns[None, :]), axis=1) < 0.1)


def test_metrics_json_says_when_the_observer_was_on(model_files) -> None:
    from ident.validation.build import ScenarioOptions
    from ident.validation.run import validate

    fast = dict(radius=0.01, frequency=0.5, sample_time=2e-4, duration=2.0)
    on = validate(model_files[0], "pid", options=ScenarioOptions(observer_bandwidth_hz=40.0, **fast)).metrics()
    off = validate(model_files[0], "pid", options=ScenarioOptions(**fast)).metrics()
    assert on["pid"]["observer_bandwidth_hz"] == 40.0 and on["pid"]["units"]["observer_bandwidth_hz"] == "Hz"
    assert "observer_bandwidth_hz" not in off["pid"] and "observer_bandwidth_hz" not in off["pid"]["units"]
