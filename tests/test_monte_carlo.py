"""Monte Carlo through the closed loop: the draw, the rejections, the metrics over plants."""

from __future__ import annotations

import json
import re
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.data.filters import butter_lowpass_sos, sos_filtfilt
from ident.errors import FitError, InputError
from ident.kernels import native
from ident.modelfile import model_from_dict, model_to_dict, parameter_uncertainty, write_model
from ident.models import GMS, AxisPlant, Stribeck
from ident.simulation.batch import default_interleave
from ident.validation.build import ScenarioOptions, make_scenario
from ident.validation.metrics import chattering_indices, is_sorted, spread_figures, window_figures
from ident.validation.monte_carlo import (
    PlantMetrics,
    PlantUncertainty,
    check_count,
    draw_plants,
    plant_uncertainty,
    run_monte_carlo,
)
from ident.validation.run import validate
from ident.validation.scenario import DesignModel, RunSpec, axis_runs, evaluate, run_validation

NAMES = ["F_c", "F_s", "v_s", "sigma_2"]
STDERR = {"F_c": 0.2, "F_s": 0.3, "v_s": 1e-5, "sigma_2": 0.5}
CORR = [[1.0, 0.6, -0.3, 0.0], [0.6, 1.0, 0.2, -0.5], [-0.3, 0.2, 1.0, 0.1], [0.0, -0.5, 0.1, 1.0]]
SHORT = ScenarioOptions(frequency=0.5, duration=0.5, sample_time=2e-4)


def stribeck_file(stderr: dict, correlation: dict | None = None):
    doc = model_to_dict(Stribeck(), plant={"mass": 20.0}, stderr=stderr)
    if correlation is not None:
        doc["fit"]["correlation"] = correlation
    return model_from_dict(doc)


def test_draws_recover_the_files_covariance_with_its_correlations() -> None:
    mf = stribeck_file({**STDERR, "mass": 0.05}, {"names": NAMES, "matrix": CORR})
    source = PlantUncertainty(mf, parameter_uncertainty(mf), mass_stderr=0.05)
    draws = draw_plants(source, AxisPlant(mass=20.0, friction=mf.model), 4000, seed=3)
    assert draws.names == (*NAMES, "mass") and draws.fixed == ("delta",) and draws.rejected == 0
    s = np.array([STDERR[n] for n in NAMES] + [0.05])
    want = np.zeros((5, 5))
    want[:4, :4] = np.array(CORR)
    want[4, 4] = 1.0
    cov = np.cov(draws.samples.T)
    np.testing.assert_allclose(np.sqrt(np.diag(cov)) / s, 1.0, atol=0.06)
    np.testing.assert_allclose(cov / np.outer(np.sqrt(np.diag(cov)), np.sqrt(np.diag(cov))), want, atol=0.05)
    assert np.all(np.abs(draws.samples.mean(axis=0) - draws.nominal) < 4 * s / np.sqrt(4000))
    # The drawn numbers are the plants' values.
    first = draws.plants[0]
    assert first.friction.F_c == draws.samples[0, 0] and first.mass == draws.samples[0, 4]


def test_invalid_draws_are_rejected_and_counted() -> None:
    # F_c = 20 +- 20 N, F_s = 25 N fixed: F_c < 0 (p = 0.159) and F_c > F_s (p = 0.401) are invalid.
    mf = stribeck_file({"F_c": 20.0})
    draws = draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf)), AxisPlant(friction=mf.model), 400, seed=5)
    f_c = draws.samples[:, 0]
    assert draws.n == 400 and f_c.min() >= 0.0 and f_c.max() <= 25.0
    total = draws.n + draws.rejected
    p = 0.5600
    assert abs(draws.rejected - p * total) < 4 * np.sqrt(p * (1 - p) * total)


def test_hopeless_draws_fail_as_a_computation() -> None:
    mf = stribeck_file({"F_c": 1e4, "v_s": 1.0})
    with pytest.raises(FitError, match="physically valid") as info:
        draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf)), AxisPlant(friction=mf.model), 50, seed=0)
    # The message names what was rejected, worst first: F_c (negative or above F_s) in nearly
    # every draw, v_s (1 m/s around 2 mm/s) negative in about half.
    text = str(info.value)
    found = re.search(r"; the numbers drawn invalid most often \(out of their range, or F_s below F_c\) were F_c "
                      r"\(in (\d+) of the (\d+) rejected draws\) and v_s \(in (\d+)\): a relative standard error", text)
    assert found is not None and "model refused" not in text, text
    f_c, rejected, v_s = (int(g) for g in found.groups())
    assert f"only 0 of {rejected} plant draws" in text
    assert f_c > 0.9 * rejected and 0.4 * rejected < v_s < 0.6 * rejected


def test_the_rejection_names_the_element_with_too_large_a_standard_error() -> None:
    gms = GMS()
    # k_2..k_4 and C a hundred times their value: each negative (C: or above its range) in about half the
    # draws. The file says they are determined (identifiable: true), so they are drawn.
    doc = model_to_dict(gms, stderr={"k": [1e4, 2.5e8, 6e7, 1.2e7], "C": 2e5, "alpha": [1e-3, 1e-3, 1e-3, 10.0]})
    for key in ("k", "alpha", "C"):
        doc["parameters"][key]["identifiable"] = True
    mf = model_from_dict(doc)
    with pytest.raises(FitError, match="drawn invalid most often") as info:
        draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf)), AxisPlant(friction=mf.model), 20, seed=1)
    text = str(info.value)
    assert all(f"{name} (in " in text for name in ("k_2", "k_3", "k_4", "C")) and "k_1 (" not in text
    assert "none of those" not in text and "model refused" not in text


def test_numbers_the_fit_left_undetermined_are_held_and_named() -> None:
    # C = 2.5e6 +- 5.1e44 N/s: what fit-gms wrote on a clean record before it flagged such a number. A
    # standard error above the value is fit-gms's "not determined"; the draw holds C at its value.
    gms = replace(GMS(), C=2.458e6)
    doc = model_to_dict(gms, plant={"mass": 22.0}, stderr={"k": [1e3] * 4, "C": 5.1e44, "F_c": 0.01})
    mf, scenario = gms_setup({})
    for written in (doc, {**doc, "parameters": {**doc["parameters"],
                                                "C": {**doc["parameters"]["C"], "identifiable": False}}}):
        source = PlantUncertainty(model_from_dict(written), parameter_uncertainty(model_from_dict(written)))
        assert source.not_determined == ("C",)
        draws = draw_plants(source, AxisPlant(mass=22.0, friction=gms), 30, seed=0)
        assert draws.rejected == 0 and "C" not in draws.names and "C" in draws.fixed
        assert draws.not_determined == ("C",) and all(p.friction.C == gms.C for p in draws.plants)
        assert "k_1" in draws.names and "F_c" in draws.names
    # The report and the block name it among the numbers held fixed, with the reason (C = 2000 +- 5e4 N/s).
    flagged = model_from_dict(model_to_dict(mf.model, plant={"mass": 20.0}, stderr={"C": 5e4, "F_s": 0.5}))
    source = PlantUncertainty(flagged, parameter_uncertainty(flagged))
    out = run_monte_carlo(scenario, [RunSpec("pid")], draw_plants(source, scenario.plant, 2, 0))
    assert out.not_determined == ("C",) and out.to_dict()["pid"]["not_determined"] == ["C"]
    assert "; held fixed: C (not determined by its fit: the percentiles are conditional on its value), " in out.report()
    assert "varied: F_s;" in out.report()
    # A file that insists (identifiable: true) has C drawn: negative or above its range (1e9 N/s) in every
    # draw, which the message says in one sentence (the model refused none of them with C in its range).
    forced = {**doc, "parameters": {**doc["parameters"], "C": {**doc["parameters"]["C"], "identifiable": True}}}
    source = PlantUncertainty(model_from_dict(forced), parameter_uncertainty(model_from_dict(forced)))
    with pytest.raises(FitError) as info:
        draw_plants(source, AxisPlant(mass=22.0, friction=gms), 10, seed=0)
    text = str(info.value)
    assert re.search(r"; the number drawn invalid most often \(out of its range, or F_s below F_c\) was C \(in "
                     r"(\d+) of the \1 rejected draws\): a relative standard error near or above 100 % gives such "
                     r"draws$", text), text
    # An explicit "identifiable": false holds a number whatever its standard error; a bad flag is refused.
    bad = model_to_dict(GMS(), stderr={"C": 10.0})
    bad["parameters"]["C"]["identifiable"] = "no"
    with pytest.raises(InputError, match="the 'identifiable' of parameter 'C' must be true, false"):
        PlantUncertainty(model_from_dict(bad), parameter_uncertainty(model_from_dict(bad))).split()


def gms_setup(stderr: dict):
    gms = GMS()
    mf = model_from_dict(model_to_dict(gms, plant={"mass": 20.0}, stderr=stderr))
    design = DesignModel(mass=20.0, damping=0.0, friction=mf.model)
    plant = AxisPlant(mass=20.0, friction=mf.model)
    return mf, make_scenario(design, plant, SHORT).scenario


def test_same_seed_same_block_other_seed_another() -> None:
    mf, scenario = gms_setup({"k": [2e6, 5e5, 1e5, 2e4], "F_s": 1.0, "C": 300.0})
    source = PlantUncertainty(mf, parameter_uncertainty(mf), mass_stderr=1.0)
    specs = [RunSpec("smc-pseudo")]

    def block(seed: int) -> dict:
        return run_monte_carlo(scenario, specs, draw_plants(source, scenario.plant, 6, seed)).to_dict()["smc-pseudo"]

    a, b, c = block(1), block(1), block(2)
    assert a == b
    with ThreadPoolExecutor(max_workers=2) as pool:  # any executor gives the same block
        draws = draw_plants(source, scenario.plant, 6, 1)
        assert run_monte_carlo(scenario, specs, draws, executor=pool).to_dict()["smc-pseudo"] == a
    assert a["glitch_mean"] != c["glitch_mean"] and a["chattering"] != c["chattering"]
    assert a["n"] == 6 and a["glitch_mean"]["p50"] <= a["glitch_mean"]["p95"] <= a["glitch_mean"]["max"]


def test_zero_stderr_gives_the_nominal_plant_and_the_plain_runs_metrics() -> None:
    mf, scenario = gms_setup({"k": [0.0] * 4, "alpha": [0.0] * 4, "F_c": 0.0, "C": 0.0})
    source = PlantUncertainty(mf, parameter_uncertainty(mf), mass_stderr=0.0)
    draws = draw_plants(source, scenario.plant, 4, seed=7)
    assert all(p == scenario.plant for p in draws.plants)
    np.testing.assert_array_equal(draws.samples, np.tile(draws.nominal, (4, 1)))
    specs = [RunSpec("pid"), RunSpec("smc-pseudo")]
    mc = run_monte_carlo(scenario, specs, draws)
    plain = run_validation(scenario, specs)
    for label in ("pid", "smc-pseudo"):
        block = mc.to_dict()[label]
        for name in ("glitch_mean", "rms_error", "chattering"):
            want = getattr(plain.runs[label].metrics, name)
            assert block[name]["p50"] == pytest.approx(want, rel=1e-12)
            assert block[name]["p95"] == pytest.approx(want, rel=1e-12)
    fig = mc.plot()
    assert len(fig.axes) == 2 * 3
    import matplotlib.figure

    ax = matplotlib.figure.Figure().subplots()
    assert mc.plot(ax) is ax.figure and len(ax.get_xticklabels()) == 2
    assert "monte carlo: 4 plants" in mc.report()


def test_a_plants_figures_are_those_of_its_whole_evaluation_bit_for_bit() -> None:
    # PlantMetrics computes the three numbers alone (spread_figures); they must be evaluate's, to the bit.
    mf, scenario = gms_setup({"k": [2e6, 5e5, 1e5, 2e4], "F_s": 1.0, "C": 300.0})
    ref = scenario.reference
    assert is_sorted(ref.t) and all(tr >= ref.evaluate_from for tr in ref.reversals)  # the chunked path
    draws = draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf), 1.0), scenario.plant, 2, seed=3)
    start = int(np.searchsorted(ref.t, ref.evaluate_from))
    window = 0.05 * (ref.t[-1] - ref.evaluate_from)
    for spec in (RunSpec("pid"), RunSpec("smc-pseudo"), RunSpec("smc-pseudo", feedforward="gms")):
        both, wholes = [], []
        for plant in draws.plants:
            rx, ry = (replace(run, plant=plant).run() for run in axis_runs(scenario, spec))
            whole = evaluate(scenario, rx, ry)
            both += [rx, ry]
            wholes.append((whole.glitch_mean, whole.rms_error, whole.chattering))
            assert PlantMetrics(scenario)(rx, ry) == (wholes[-1],)
            # No circle: the contour error is the x tracking error; a NaN in a window stays a NaN.
            px = rx.position.copy()
            px[int(np.searchsorted(ref.t, ref.reversals[0])) + 3] = np.nan
            args = (ref.t, start, (rx.reference, ry.reference), (px, ry.position))
            w = window_figures(*args, (rx.motor_force, ry.motor_force), None, ref.reversals, window)
            f = spread_figures(*args, (rx.motor_force, ry.motor_force), None, ref.reversals, window, 2e-4)
            np.testing.assert_array_equal(f.glitches, w.glitches)
            assert np.isnan(f.glitches[0]) and np.isnan(f.glitch_mean) and np.isnan(f.rms_error)
        # Both plants at once (their four forces filtered in one call): each plant's own numbers.
        assert PlantMetrics(scenario)(*both) == tuple(wholes)


@pytest.mark.parametrize("compiled", [True, False])
def test_chattering_indices_are_the_former_formula_bit_for_bit(compiled: bool, monkeypatch: pytest.MonkeyPatch
                                                              ) -> None:
    # The high-pass part overwrites the call's own memory; the numbers are those of "u - zero-phase
    # low-pass" of the stacked rows (the compiled recursion, or in blocks without a compiler), and an
    # array passed in is left alone.
    import ident.validation.metrics as metrics

    if not compiled:
        monkeypatch.setattr(metrics, "compiled_recursion", lambda: None)
    elif metrics.compiled_recursion() is None:
        pytest.skip("no compiled kernel")
    rng = np.random.default_rng(11)
    u = np.cumsum(rng.standard_normal((2, 30_001)), axis=1) + 5.0 * np.sign(rng.standard_normal((2, 30_001)))
    sos, padlen = butter_lowpass_sos(4, 100.0 / 5000.0), 1000
    high = u - sos_filtfilt(sos, u, padlen, compiled=compiled)
    high *= high
    former = np.sqrt(np.mean(high, axis=1))
    kept = u.copy()
    np.testing.assert_array_equal(chattering_indices([u[0], u[1]], 1e-4, parallel=False), former)
    np.testing.assert_array_equal(chattering_indices(u, 1e-4), former)
    np.testing.assert_array_equal(u, kept)
    if compiled:  # rows filtered with others (lanes of a vector): each row's own numbers
        many = np.concatenate([u[::-1] * 0.5, u[:1], u])
        np.testing.assert_array_equal(chattering_indices(list(many), 1e-4)[3:], former)


def test_progress_counts_every_plant_run_once() -> None:
    mf, scenario = gms_setup({"C": 300.0})
    draws = draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf)), scenario.plant, 5, seed=2)
    seen: list[tuple[int, int, str]] = []
    specs = [RunSpec("pid"), RunSpec("smc-pseudo")]
    out = run_monte_carlo(scenario, specs, draws, progress=lambda *a: seen.append(a), plants_per_task=2)
    assert [d for d, _, _ in seen] == sorted(d for d, _, _ in seen) and seen[-1][:2] == (10, 10)
    # A task per 2 plants, rounded up to whole lane groups of one axis each (eights: 8 plants, quads: 4).
    per_task = default_interleave(native.load())
    assert len(seen) == 2 * -(-5 // per_task) and {label for _, _, label in seen} == {"pid", "smc-pseudo"}
    assert out.to_dict() == run_monte_carlo(scenario, specs, draws, plants_per_task=5).to_dict()


def test_every_run_that_can_take_the_vector_lanes_takes_them(monkeypatch: pytest.MonkeyPatch) -> None:
    # The runs of one structure (smc-pseudo with and without feedforward share one) fill lane groups
    # together: of 2 x 5 runs of pid 8 can step as lanes, of 2 x 2 x 5 of smc-pseudo all 20.
    lib = native.load()
    if lib is None or lib.vector_lanes() != native.VECTOR_LANES:
        pytest.skip("no vector lanes on this machine")
    mf, scenario = gms_setup({"C": 300.0, "F_s": 1.0})
    draws = draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf), 1.0), scenario.plant, 5, seed=4)
    specs = [RunSpec("pid"), RunSpec("smc-pseudo"), RunSpec("smc-pseudo", feedforward="gms")]
    counts: list[tuple[int, int]] = []
    plain = type(lib).simulate_many

    def counted(self, calls, out=None, outputs=None, vector_runs=None, exact=False):  # type: ignore[no-untyped-def]
        found: list[int] = []
        filled = plain(self, calls, out, outputs, found, exact)
        counts.append((len(calls), found[0]))
        return filled

    monkeypatch.setattr(type(lib), "simulate_many", counted)
    wide = lib.wide_lanes()
    # With 512-bit lanes (eights), and as a kernel without them (quads): the same runs take lanes.
    for lanes in sorted({wide or native.VECTOR_LANES, native.VECTOR_LANES}, reverse=True):
        monkeypatch.setattr(type(lib), "wide_lanes", lambda self, lanes=lanes: 0 if lanes < 8 else wide)
        for per_task in (4, 3, 1):  # rounded up to whole lane groups (8 or 4 plants: one axis each)
            counts.clear()
            out = run_monte_carlo(scenario, specs, draws, plants_per_task=per_task)
            assert sum(n for n, _ in counts) == 30 and sum(v for _, v in counts) == 8 + 20
            # Every call of three runs or more is one structure's and takes vector lanes: whole groups.
            assert max(n for n, _ in counts) == lanes and all(v == n for n, v in counts if n >= 3)
    monkeypatch.undo()
    assert out.to_dict() == run_monte_carlo(scenario, specs, draws, plants_per_task=5).to_dict()


def test_bad_counts_are_refused_before_any_work(tmp_path: Path) -> None:
    for bad in (0, -3, 2.5, True):
        with pytest.raises(InputError, match="'monte_carlo' parameter must be an int >= 1"):
            check_count(bad)
    with pytest.raises(InputError, match="monte_carlo"):  # the file does not exist: the count is checked first
        validate(tmp_path / "missing.json", "pid", monte_carlo=0)
    assert main(["validate", "--controller", "pid", "--monte-carlo", "0", "--out", str(tmp_path / "v")]) == 2
    assert not (tmp_path / "v").exists()


def test_a_file_without_standard_errors(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bare = tmp_path / "bare.json"
    write_model(bare, model_to_dict(GMS(), plant={"mass": 20.0}))
    with pytest.raises(InputError, match="nothing to vary"):
        plant_uncertainty(bare, plant_params=tmp_path / "none.json")
    assert main(["validate", "--model", str(bare), "--plant-params", str(bare), "--controller", "pid",
                 "--monte-carlo", "3", "--out", str(tmp_path / "v")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing to vary" in err[0]
    # Some standard errors: the rest are held fixed and named.
    partial = tmp_path / "partial.json"
    write_model(partial, model_to_dict(GMS(), plant={"mass": 20.0}, stderr={"C": 50.0}))
    found = plant_uncertainty(partial, plant_params=tmp_path / "none.json")
    varied, fixed = found.split()
    assert varied == ("C",) and "F_c" in fixed and "k_1" in fixed and "mass" in fixed and "W_1" not in fixed


def test_validate_writes_a_monte_carlo_block_per_run(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    model = tmp_path / "gms.json"
    write_model(model, model_to_dict(GMS(), plant={"mass": 20.0, "damping": 0.0},
                                     stderr={"k": [1e5] * 4, "mass": 0.2}))
    out = tmp_path / "v"
    code = main(["validate", "--model", str(model), "--plant-params", str(model), "--controller", "smc-pseudo",
                 "--frequency", "0.5", "--duration", "0.5", "--sample-time", "2e-4",
                 "--monte-carlo", "3", "--out", str(out)])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for label in ("smc-pseudo",):
        block = metrics[label]["monte_carlo"]
        assert block["n"] == 3 and block["rejected"] == 0 and "mass" in block["varied"]
        assert set(block["chattering"]) == {"p50", "p95", "max"}
    assert (out / "monte_carlo.png").exists()
    # report.txt holds the printed Monte Carlo table too, with its p95 as metrics.json has it
    report = (out / "report.txt").read_text()
    p95 = metrics["smc-pseudo"]["monte_carlo"]["glitch_mean"]["p95"] * 1e6
    assert "monte carlo: 3 plants" in report and f"{p95:.3f}" in report.split("monte carlo:")[1]
    # a later run without --monte-carlo into the same folder says the figure left there is not its own
    figure = (out / "monte_carlo.png").read_bytes()
    assert main(["validate", "--model", str(model), "--plant-params", str(model), "--controller", "smc-pseudo",
                 "--frequency", "0.5", "--duration", "0.5", "--sample-time", "2e-4", "--out", str(out)]) == 0
    assert f"note: monte_carlo.png in {out} is of an earlier run (this run wrote none)" in capsys.readouterr().out
    assert (out / "monte_carlo.png").read_bytes() == figure and "monte_carlo" not in (out / "metrics.json").read_text()


def test_bad_correlation_blocks_are_refused() -> None:
    for bad in ({"names": ["F_c", "F_s"], "matrix": [[1.0, 1.5], [1.5, 1.0]]},
                {"names": ["F_c", "nope"], "matrix": [[1.0, 0.0], [0.0, 1.0]]},
                {"names": ["F_c"], "matrix": [[2.0]]}, "not an object"):
        mf = stribeck_file(STDERR, bad)  # type: ignore[arg-type]
        with pytest.raises(InputError, match="correlation"):
            parameter_uncertainty(mf)


def test_the_gms_refinement_writes_a_correlation_matrix() -> None:
    from ident.fitting.gms.record import FrictionRecord
    from ident.fitting.gms.refinement import refine_gms

    t = np.arange(0, 4, 1e-3)
    x = np.where(t < 2, 2e-5 * np.sin(np.pi * t), 1e-3 * np.sin(np.pi * t))
    true = GMS(k=(1e7, 1e6), alpha=(0.5, 0.5))
    rec = FrictionRecord(t, x, true.simulate_displacement(t, x).force + 0.01 * np.random.default_rng(0).standard_normal(
        len(t)), np.gradient(x, t), 0.0, 0.0, 100.0)
    ref = refine_gms(GMS(k=(1.2e7, 0.9e6), alpha=(0.45, 0.55), C=1000.0), rec)
    named = [p.name for p in ref.parameters if p.stderr]
    assert ref.correlation is not None
    r = np.array(ref.correlation)
    assert r.shape == (len(named), len(named))
    np.testing.assert_allclose(np.diag(r), 1.0, atol=1e-6)
    np.testing.assert_allclose(r, r.T)
    # W_1 + W_2 = F_s is held: the two element forces are fully anti-correlated.
    assert r[named.index("W_1"), named.index("W_2")] == pytest.approx(-1.0, abs=1e-3)


@pytest.mark.benchmark
def test_monte_carlo_cost_per_axis_second_beside_the_python_loop() -> None:
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_monte_carlo import measure

    figures = measure(plants=10, python_seconds=1.0)
    print(figures.report())
    # A ratio of times taken in the same run: the Monte Carlo (simulation and metrics, every core) per
    # axis per simulated second against one axis of the plain-Python loop; the target is 250x.
    assert figures.python_ms >= 250.0 * figures.ms_per_axis_second


def test_monte_carlo_on_a_dask_cluster() -> None:
    distributed = pytest.importorskip("distributed")
    mf, scenario = gms_setup({"C": 300.0})
    source = PlantUncertainty(mf, parameter_uncertainty(mf))
    draws = draw_plants(source, scenario.plant, 2, 4)
    specs = [RunSpec("pid")]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) \
            as cluster, distributed.Client(cluster) as client:
        remote = run_monte_carlo(scenario, specs, draws, executor=client.get_executor())
    assert remote.to_dict() == run_monte_carlo(scenario, specs, draws).to_dict()


def test_the_contour_peak_is_the_whole_formulas_bit_for_bit() -> None:
    from ident.validation.metrics import contour_error, contour_peak

    rng = np.random.default_rng(21)
    theta = rng.uniform(0.0, 2 * np.pi, 20_000)
    cases = []
    for scale in (1e-6, 1e-9, 1e-12, 0.0):  # errors down to exact points of the circle
        r = 0.03 + scale * rng.standard_normal(theta.size)
        cases.append((r * np.cos(theta), r * np.sin(theta)))
    ties = np.full(50, 0.03 + 1e-7)
    cases += [(ties, np.zeros(50)), (np.zeros(50), -ties), (np.zeros(7), np.zeros(7)),
              (np.array([0.03, np.nan, 0.02]), np.zeros(3)), (np.array([0.03, np.inf]), np.array([np.nan, 0.0])),
              (np.array([1e-200, 0.03]), np.zeros(2))]
    for x, y in cases:
        for radius in (0.03, 0.0, 1e-3):
            whole = float(np.abs(contour_error(x, y, radius)).max())
            assert contour_peak(x, y, radius) == whole or (np.isnan(whole) and np.isnan(contour_peak(x, y, radius)))


def test_a_mass_standard_error_that_is_not_one_is_refused(tmp_path: Path) -> None:
    model = tmp_path / "gms.json"
    write_model(model, model_to_dict(GMS(), stderr={"C": 50.0}))
    for bad in (-0.1, -1e-9):
        plant = tmp_path / "plant.json"
        doc = model_to_dict(None, plant={"mass": 20.0, "damping": 0.0}, stderr={"mass": 0.01})
        doc["parameters"]["mass"]["stderr"] = bad
        plant.write_text(json.dumps(doc))
        with pytest.raises(InputError, match=r"plant.json: the mass' standard error .* is not a finite number >= 0"):
            plant_uncertainty(model, plant_params=plant)


def test_gms_on_a_direction_dependent_map_draws_its_weights() -> None:
    from ident.models import Stribeck
    from ident.models.static import AsymmetricStribeck

    gms = GMS(static=AsymmetricStribeck(Stribeck(F_s=26.0), Stribeck(F_s=24.0)))
    mf = model_from_dict(model_to_dict(gms, stderr={"alpha": [1e-3] * 4, "F_s_pos": 0.05}))
    draws = draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf)), AxisPlant(friction=mf.model), 20, seed=2)
    # W_i = alpha_i F_s of the positive side follows every draw: none is rejected for it.
    assert draws.n == 20 and draws.rejected == 0
    for plant in draws.plants:
        f = plant.friction
        assert np.allclose(f.W, np.asarray(f.alpha) * f.static.positive.F_s)


def test_standard_errors_conditional_on_a_held_parameter_are_said_to_be_a_lower_bound() -> None:
    # A fit that held sigma_2 at its bound writes so in fit.uncertainty: the draw's spread leaves out
    # sigma_2's own uncertainty, and the report and the block say it; a file without such words says nothing.
    mf, scenario = gms_setup({"F_s": 0.5, "C": 300.0})
    held = "s^2 (J^T J)^-1; conditional on sigma_2 = 0 (at its bound): the standard errors of F_c hold it fixed"
    conditional = model_from_dict({**model_to_dict(mf.model, plant={"mass": 20.0}, stderr={"F_s": 0.5, "C": 300.0}),
                                   "fit": {"uncertainty": held}})
    specs = [RunSpec("pid")]
    for source, said in ((PlantUncertainty(conditional, parameter_uncertainty(conditional)), True),
                         (PlantUncertainty(mf, parameter_uncertainty(mf)), False)):
        out = run_monte_carlo(scenario, specs, draw_plants(source, scenario.plant, 2, 0))
        block = out.to_dict()["pid"]
        assert ("conditional" in block) is said and ("lower bound" in out.report()) is said
        if said:
            assert block["conditional"].startswith("conditional on sigma_2 = 0 (at its bound)")


def test_the_figure_names_its_axes_in_words_and_the_axis_kinds_units() -> None:
    from ident.validation.monte_carlo import METRICS, MonteCarloResult

    rng = np.random.default_rng(0)
    values = {"pid": {name: 1e-6 + 1e-8 * rng.standard_normal(6) for name in METRICS}}
    for axis, small, force in (("linear", "um", "N"), ("rotary", "urad", "N m")):
        fig = MonteCarloResult(values, n=6, rejected=0, axis=axis).plot()
        assert [ax.get_xlabel() for ax in fig.axes] == [f"glitch mean [{small}]", f"RMS error [{small}]",
                                                        f"chattering [{force}]"]
