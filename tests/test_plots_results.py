"""What the result figures show: legends, axis labels and scales, panels (no pixel comparisons)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_plotting_figures import assert_texts_fit

ROOT = Path(__file__).resolve().parents[1]
DATA, FITTING = ROOT / "data", ROOT / "fitting"


def legend_texts(ax: Any) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


@pytest.fixture(scope="module")
def plant_fit_with_map() -> Any:
    from ident.data.loaders import load_record
    from ident.fitting.plant import fit_plant
    from ident.modelfile import read_model

    static = read_model(FITTING / "static.json").model
    return fit_plant(load_record(DATA / "frf.csv"), static=static, static_source="static.json")


def test_plant_figure_names_the_apparent_damping_and_the_plants(plant_fit_with_map: Any) -> None:
    fit = plant_fit_with_map
    fig = fit.plot()
    magnitude, coherence = fig.axes[0], fig.axes[2]
    label = next(t for t in legend_texts(magnitude) if t.startswith("fit:"))
    assert f"apparent damping {fit.apparent_damping.value:.3g}" in label
    assert f"friction slope {fit.friction_slope:.3g} N s/m included" in label
    assert coherence.get_ylabel() == "coherence [-]"


def test_monte_carlo_ticks_are_few_plain_and_distinct() -> None:
    from ident.validation.monte_carlo import METRICS, MonteCarloResult

    rng = np.random.default_rng(0)
    # a spread of parts per million about a level: the default ticks ran into each other
    levels = {"pid": (8.1465e-6, 0.9056e-6, 0.0533), "smc-pseudo": (1.1294e-6, 1.0314e-6, 0.2866)}
    values = {label: {name: level * (1.0 + 1e-5 * rng.standard_normal(20)) for name, level in zip(METRICS, run)}
              for label, run in levels.items()}
    fig = MonteCarloResult(values, n=20, rejected=0).plot()
    assert_texts_fit(fig)  # the fixed margins hold every label
    assert not fig.get_layout_engine()
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text() and lo <= t.get_position()[0] <= hi]
        assert 2 <= len(labels) <= 4 and len(set(labels)) == len(labels), labels
        assert ax.xaxis.get_offset_text().get_text() == ""


@pytest.fixture(scope="module")
def sweep_run() -> Any:
    from ident.validation.run import validate

    # K = 5 N is below the static friction: the axis sticks and the error is millimetres.
    return validate(FITTING / "gms.json", "smc-pseudo", plant_params=FITTING / "plant.json",
                    sweep=("K", [5.0, 50.0, 200.0]))


def test_sweep_figure_is_logarithmic_and_marks_the_runs_that_lost_the_track(sweep_run: Any) -> None:
    from ident.validation.sweep import lost_track

    sweep = sweep_run.sweep
    assert lost_track(sweep).tolist() == [True, False, False]
    fig = sweep.plot()
    glitch = fig.axes[0]
    assert glitch.get_yscale() == "log"
    # one legend below the panels, clear of every point and tick label
    assert_legend_below_the_axes(fig, ["run", "lost the track (peak error > 10 % of the move's half span)"])
    crosses = [line for line in glitch.get_lines() if line.get_marker() == "x"]
    assert len(crosses) == 1 and crosses[0].get_xdata().tolist() == [5.0]
    assert not fig.get_layout_engine()
    assert_texts_fit(fig)


def assert_legend_below_the_axes(fig: Any, labels: list[str]) -> None:
    fig.canvas.draw()
    assert all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == labels
    top = legend.get_window_extent().y1
    assert all(top < ax.get_window_extent().y0 for ax in fig.axes)


@pytest.fixture(scope="module")
def seven_runs() -> Any:
    from ident.validation.build import ScenarioOptions
    from ident.validation.run import validate

    return validate(FITTING / "gms.json", "pid", compare=["smc", "smc-pseudo", "smc-pseudo+ff", "pid+rc", "smc+rc",
                                                           "smc-pseudo+rc"],
                    plant_params=FITTING / "plant.json", options=ScenarioOptions(duration=20.0))


def test_overview_and_per_revolution_legends_lie_below_the_axes(seven_runs: Any) -> None:
    labels = list(seven_runs.result.runs)
    assert len(labels) == 7
    assert_legend_below_the_axes(seven_runs.result.plot(), [*labels, "reference"])
    assert_texts_fit(seven_runs.result.plot())
    assert seven_runs.revolution_glitches.revolutions >= 2
    assert_legend_below_the_axes(seven_runs.revolution_glitches.plot(), labels)


def test_a_sine_overview_names_the_x_tracking_error() -> None:
    from ident.validation.build import ScenarioOptions
    from ident.validation.run import validate

    run = validate(FITTING / "gms.json", "pid", plant_params=FITTING / "plant.json",
                   options=ScenarioOptions(reference="sine"))
    position, error = run.result.plot().axes[:2]
    assert error.get_ylabel().startswith("x tracking error [") and "contour" not in error.get_title()
    assert position.get_ylabel().startswith("x tracking error [") and position.get_xlabel().startswith("x reference")


def test_presliding_plan_figure_zooms_on_the_nested_reversals() -> None:
    from ident.data.plan import MachineLimits, plan_presliding

    plan = plan_presliding(MachineLimits(stroke=0.1))
    fig = plan.plot()
    assert_texts_fit(fig)
    assert len(fig.axes) == 3
    nested = fig.axes[2]
    assert nested.get_ylabel() == "displacement [um]"
    drawn = np.concatenate([line.get_ydata() for line in nested.get_lines()])
    # the 30 um reversal is the largest drawn: no millimetre stroke flattens it
    assert drawn.max() == pytest.approx(30.0, rel=1e-3) and drawn.min() == pytest.approx(-30.0, rel=1e-3)
    assert len(plan.time) > 10_000 > len(fig.axes[0].get_lines()[0].get_xdata())


def test_constant_velocity_plan_ticks_leave_the_linear_range_free() -> None:
    from ident.data.plan import MachineLimits, plan_constant_velocity

    plan = plan_constant_velocity(MachineLimits(stroke=0.1), pitch=0.024)
    fig = plan.plot()
    assert_texts_fit(fig)
    velocity = fig.axes[1]
    assert velocity.get_yscale() == "symlog"
    linthresh = plan.settings["plateau_velocities"][0] * 1e3
    ticks = [t for t in velocity.get_yticks() if t != 0.0]
    assert ticks and all(abs(t) > linthresh for t in ticks)
    labels = [t.get_text() for t in velocity.get_yticklabels()]
    assert "0" in labels and len(set(labels)) == len(labels)
    boxes = [t.get_window_extent() for t in velocity.get_yticklabels()]
    assert all(a.y1 <= b.y0 or b.y1 <= a.y0 for i, a in enumerate(boxes) for b in boxes[i + 1:])


@pytest.mark.parametrize("cogging", [False, True])
def test_predict_figure_draws_a_position_force_panel_only_for_a_model_with_one(cogging: bool) -> None:
    from ident.data.loaders import Columns
    from ident.models import CoulombViscous, PeriodicForce, PositionDependent
    from ident.validation.predict import predict

    t = np.arange(0.0, 1.0, 1e-3)
    model: Any = CoulombViscous(20.0, 50.0)
    if cogging:
        model = PositionDependent(model, PeriodicForce(0.004, (1,), (1.0,), (0.0,)))
    record = Columns(values={"time": t, "position": 0.01 * t, "friction": 20.5 + np.sin(2 * np.pi * 2.5 * t)})
    fig = predict(model, record).plot()
    assert len(fig.axes) == (2 if cogging else 1)
    assert fig.axes[0].get_ylabel().startswith("force [")
    assert not fig.get_layout_engine()


def test_static_fit_figure_draws_the_fitted_position_force() -> None:
    from ident.data.dataset import Dataset
    from ident.fitting.static import fit_static
    from ident.models import PeriodicForce
    from ident.models.static import stribeck_curve

    cogging = PeriodicForce(0.012, (1, 2), (1.5, 0.5), (0.4, 2.0))
    v = []
    for speed in (0.5e-3, 2e-3, 5e-3, 10e-3, 20e-3, 40e-3):
        for sign in (1.0, -1.0):
            v += [0.0] * 200 + [sign * speed] * 1000
    v = np.array(v + [0.0] * 200)
    t = np.arange(len(v)) * 1e-3
    x = 0.01 + np.concatenate([[0.0], np.cumsum(v[:-1]) * 1e-3])
    force = stribeck_curve(v, 20.0, 25.0, 2e-3, 2.0, 50.0) + cogging.force(x)
    force = force + 0.05 * np.random.default_rng(0).standard_normal(len(t))
    data = Dataset(time=t, position=x, force=force, source="passes")
    plain = fit_static(data, compare=False).plot()
    joint = fit_static(data, compare=False, position_force="auto")
    fig = joint.plot()
    assert_texts_fit(fig)
    assert len(fig.axes) == len(plain.axes) + 1 == 5
    panel = fig.axes[-1]
    assert panel.get_ylabel() == "g(x) [N]" and panel.get_title().startswith("position force: periodic")
    fitted = next(line for line in panel.get_lines() if line.get_label().startswith("fitted g(x)"))
    grid = fitted.get_xdata() * 1e-3
    assert np.allclose(fitted.get_ydata(), joint.position.force_function(grid))
    assert np.max(np.abs(fitted.get_ydata() - cogging.force(grid))) < 0.2


def test_closed_loop_fit_figure_draws_measured_against_simulated() -> None:
    from ident.fitting.closed_loop import ClosedLoopCandidate, ClosedLoopFit

    t = np.arange(0.0, 2.0, 1e-3)
    measured = 30.0 * np.sign(np.sin(2 * np.pi * t)) + np.random.default_rng(0).standard_normal(len(t))
    simulated = 30.0 * np.sign(np.sin(2 * np.pi * t))
    candidate = ClosedLoopCandidate("coulomb-viscous", {"F_c": 30.0, "sigma_2": 0.0, "mass": 1.0}, {}, 1.0,
                                    len(t), 3, 0.0, 0.0, 3.3, None, 10)
    fit = ClosedLoopFit("coulomb-viscous", "bic", (candidate,), {}, t, measured, simulated, 5,
                        {"record": "r", "loop": "l"})
    fig = fit.plot()
    assert_texts_fit(fig)
    assert len(fig.axes) == 3 and not fig.get_layout_engine()
    force, difference, scatter = fig.axes
    assert legend_texts(force) == ["measured", "simulated (coulomb-viscous)"]
    assert np.allclose(difference.get_lines()[0].get_ydata().max(), (measured - simulated)[5:].max())
    assert scatter.get_xlabel() == "simulated force [N]" and scatter.get_ylabel() == "measured force [N]"
    # With the replayed loop's velocity kept: every candidate's friction map over its speeds, the chosen one bold.
    other = ClosedLoopCandidate("symmetric", {"F_c": 25.0, "sigma_2": 100.0, "mass": 1.0}, {}, 2.0, len(t), 3,
                                0.0, 0.0, 4.0, None, 10)
    symmetric = ClosedLoopCandidate("symmetric", {"F_c": 30.0, "sigma_2": 0.0, "mass": 1.0}, {}, 1.0, len(t), 3,
                                    0.0, 0.0, 3.3, None, 10)
    velocity = 0.05 * np.cos(2 * np.pi * t)
    fig = replace(fit, chosen="symmetric", candidates=(symmetric, replace(other, name="direction-dependent",
                  values={"F_c_pos": 25.0, "F_c_neg": 25.0, "sigma_2_pos": 100.0, "sigma_2_neg": 100.0,
                          "mass": 1.0})), velocity=velocity).plot()
    assert_texts_fit(fig)
    maps = fig.axes[3]
    assert maps.get_xlabel() == "velocity [m/s]" and maps.get_ylabel() == "friction [N]"
    assert legend_texts(maps) == ["symmetric (chosen)", "direction-dependent"]
    chosen_line = maps.get_lines()[0]
    assert np.isclose(chosen_line.get_xdata().max(), 0.05) and np.isclose(chosen_line.get_ydata().max(), 30.0)


def test_a_figure_of_several_panels_refuses_too_few_axes_in_one_line() -> None:
    # plot(ax) with one Axes where a result draws three panels: an InputError naming them, not
    # an IndexError halfway through the drawing.
    from ident.data.loaders import load_record
    from ident.errors import InputError
    from ident.fitting.plant import fit_plant
    from ident.plotting import new_figure

    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    res = fit_plant(load_record(root / "data/frf.csv"))
    fig, axes = new_figure(3, 1)
    with pytest.raises(InputError, match="3 panels .magnitude, phase, coherence."):
        res.plot(ax=axes[0, 0])
    assert res.plot(ax=list(axes[:, 0])) is fig


def test_a_one_panel_drawing_takes_one_axes_and_refuses_a_grid_in_one_line() -> None:
    from ident.data.loaders import load_record
    from ident.errors import InputError
    from ident.fitting.static import fit_static
    from ident.plotting import new_figure

    root = Path(__file__).resolve().parents[1]
    res = fit_static(load_record(root / "data/constant_velocity.csv"), compare=False)
    fig, axes = new_figure(2, 2)
    assert res.plot(ax=axes[0, 0]) is not None and res.plot(ax=[axes[0, 1]]) is not None
    with pytest.raises(InputError, match="draws one panel"):
        res.plot(ax=axes)


def test_monte_carlo_counts_of_plants_have_whole_number_ticks() -> None:
    from ident.validation.monte_carlo import METRICS, MonteCarloResult

    rng = np.random.default_rng(3)
    # five plants (--monte-carlo 5): a histogram's counts of 0..2 got ticks at 0.5 and 1.5 plants
    values = {"pid": {name: level * (1.0 + 0.1 * rng.standard_normal(5))
                      for name, level in zip(METRICS, (8e-6, 9e-7, 0.05))}}
    fig = MonteCarloResult(values, n=5, rejected=0, axis="rotary").plot()
    fig.canvas.draw()
    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        ticks = [t for t in ax.get_yticks() if lo <= t <= hi]
        assert len(ticks) >= 2 and all(float(t).is_integer() for t in ticks), ticks
    assert_texts_fit(fig)


def test_tune_figure_labels_the_chattering_limit_and_marks_lost_tracks() -> None:
    from ident.validation.tune import Evaluation, TuneResult

    ok = Evaluation({"bandwidth": 40.0}, 1e-6, 0.1, 50.0, 1e-7, True)
    loud = Evaluation({"bandwidth": 80.0}, 5e-7, 0.9, 60.0, 1e-7, False)
    lost = Evaluation({"bandwidth": 5.0}, 2e-2, 0.05, 30.0, 1e-2, False, lost_track=True)
    result = TuneResult("pid", ok, ok, (ok, loud, lost), max_chattering=0.5, force_limit=400.0, axis="rotary")
    fig = result.plot()
    ax = fig.axes[0]
    # one legend below the axes (covering no point and no line)
    (legend,) = fig.legends
    texts = [t.get_text() for t in legend.get_texts()]
    assert_legend_below_the_axes(fig, texts)
    assert "chattering limit 0.5 N m" in texts
    (limit,) = [line for line in ax.get_lines() if line.get_label() == "chattering limit 0.5 N m"]
    assert limit.get_xdata()[0] == 0.5 and limit.get_linestyle() == "--"
    marked = {c.get_label(): c.get_offsets().tolist() for c in ax.collections}
    lost_label = next(t for t in texts if t.startswith("lost the track"))
    assert marked[lost_label] == [[0.05, 2e4]]  # the lost design, a cross of its own
    assert marked["feasible"] == [[0.1, 1.0]] and marked["outside the limits"] == [[0.9, 0.5]]
    assert "(lost the track)" in TuneResult("pid", ok, lost, (ok, lost), axis="rotary").report()


# ------------------------------------------------------------------ every result's plot(ax=None) returns a Figure


def plotting_classes() -> set[str]:
    """``module.Class`` of every class under ident/ with a ``plot`` method (read from the source)."""
    import ast

    found = set()
    for path in sorted((ROOT / "ident").rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and any(
                    isinstance(item, ast.FunctionDef) and item.name == "plot" for item in node.body):
                found.add(f"{module}.{node.name}")
    return found


@pytest.fixture(scope="module")
def rotary_gms_fit() -> Any:
    """A GMS fit (with LuGre and Dahl) on a joint's pre-sliding record: its sub-results name rotary units."""
    from ident.data.generators import generate_presliding
    from ident.fitting.gms import fit_gms, measured_friction
    from ident.models import Stribeck

    exp = generate_presliding(seed=1, amplitudes=(25e-6, 8e-6, 3e-6), frequency=0.5, gross_amplitude=0.0)
    fit = fit_gms(measured_friction(exp.on_axis("rotary").dataset, mass=20.0), Stribeck())
    assert fit.axis == "rotary" and fit.selection is not None and fit.comparison is not None
    return fit


def every_result(gms: Any, plant: Any, sweep: Any) -> dict[str, Any]:
    """One instance of each result class that draws itself, by ``module.Class``."""
    from ident.data.delay import DriveEstimate
    from ident.data.loaders import Columns, load_record
    from ident.data.plan import MachineLimits, plan_presliding
    from ident.export import export_c
    from ident.fitting.closed_loop import ClosedLoopCandidate, ClosedLoopFit
    from ident.fitting.position import fit_position_force
    from ident.fitting.static import fit_static
    from ident.models import CoulombViscous
    from ident.pipeline import DemoResult
    from ident.validation.monte_carlo import METRICS, MonteCarloResult
    from ident.validation.predict import predict
    from ident.validation.replay import SIGNALS, ReplayResult
    from ident.validation.tune import Evaluation, TuneResult

    t = np.arange(0.0, 1.0, 1e-3)
    signals = {name: np.sin(2 * np.pi * t) for name in SIGNALS}
    candidate = ClosedLoopCandidate("coulomb-viscous", {"F_c": 30.0, "sigma_2": 0.0, "mass": 1.0}, {}, 1.0, len(t),
                                    3, 0.0, 0.0, 3.3, None, 10)
    record = Columns(values={"time": t, "position": 0.01 * t, "friction": 20.5 + np.sin(2 * np.pi * 2.5 * t)})
    good = Evaluation({"bandwidth": 40.0}, 1e-6, 0.1, 50.0, 1e-7, True)
    rng = np.random.default_rng(0)
    static = fit_static(load_record(DATA / "constant_velocity.csv"), compare=False, position_force="auto")
    return {
        "ident.validation.tune.TuneResult": TuneResult("pid", good, good, (good,), max_chattering=0.5),
        "ident.export.c99.ExportResult": export_c(gms.model, axis=gms.axis),
        "ident.validation.replay.ReplayResult": ReplayResult(t, signals, signals, 0, dict.fromkeys(SIGNALS, 0.0),
                                                             dict.fromkeys(SIGNALS, 0.0), 1, {}),
        "ident.validation.monte_carlo.MonteCarloResult": MonteCarloResult(
            {"pid": {name: 1.0 + 0.1 * rng.standard_normal(5) for name in METRICS}}, n=5, rejected=0),
        "ident.validation.scenario.ValidationResult": sweep.result,
        "ident.validation.run.RevolutionGlitches": sweep.revolution_glitches,
        "ident.validation.run.ValidationRun": sweep,
        "ident.validation.predict.Prediction": predict(CoulombViscous(20.0, 50.0), record),
        "ident.validation.sweep.SweepResult": sweep.sweep,
        "ident.data.plan.ExperimentPlan": plan_presliding(MachineLimits(stroke=0.1)),
        "ident.data.delay.DriveEstimate": DriveEstimate(1e-3, 1e-5, 0.0, None, "auto", "none", 1e-3, 10, 2.0, 1.0,
                                                        1.0, (0.0, 1e-3, 2e-3), (2.0, 1.0, 2.0), "scan"),
        "ident.pipeline.DemoResult": DemoResult(*[None] * 6, validations={"circle": sweep.result},  # type: ignore
                                                steps=(), files=(), seconds=0.0),
        "ident.fitting.gms.result.GMSFit": gms,
        "ident.fitting.static.result.StaticFitResult": fit_static(load_record(DATA / "constant_velocity.csv"),
                                                                  compare=False),
        "ident.fitting.position.StaticPositionFit": static,
        "ident.fitting.position.PositionForceFit": fit_position_force(load_record(DATA / "constant_velocity.csv")),
        "ident.fitting.plant.PlantFitResult": plant,
        "ident.fitting.closed_loop.ClosedLoopFit": ClosedLoopFit("coulomb-viscous", "bic", (candidate,), {}, t,
                                                                 signals["force"], signals["force"], 5, {}),
        "ident.fitting.virgin.PooledVirginCurve": gms.pooled,
        "ident.fitting.virgin.KnotsFit": gms.knots,
        "ident.fitting.virgin.ElementSelection": gms.selection,
        "ident.fitting.dynamic.DynamicFit": gms.comparison.fits["lugre"],
        "ident.fitting.dynamic.ComparisonTable": gms.comparison,
        "ident.fitting.reversals.Reversals": gms.reversals,
    }


def test_every_result_plot_returns_a_figure_of_its_own_or_of_the_given_axes(
        rotary_gms_fit: Any, plant_fit_with_map: Any, sweep_run: Any) -> None:
    # The README's contract: result.plot(ax=None) is a new matplotlib Figure (save it with
    # fig.savefig), plot(ax=...) draws into the given Axes and returns their figure.
    import re

    from matplotlib.figure import Figure

    from ident.errors import InputError
    from ident.plotting import new_figure

    results = every_result(rotary_gms_fit, plant_fit_with_map, sweep_run)
    assert set(results) == plotting_classes()  # a new result class that draws itself is checked here too
    for name, result in results.items():
        assert f"{type(result).__module__}.{type(result).__name__}" == name
        fig = result.plot()
        assert isinstance(fig, Figure) and fig.axes, name
        given, axes = new_figure(4, 1)
        try:
            drawn = result.plot(ax=axes[0, 0])
        except InputError as exc:  # a result of several panels asks for as many Axes
            need = int(re.search(r"draws (\d) panels", str(exc)).group(1))  # type: ignore[union-attr]
            drawn = result.plot(ax=list(axes[:need, 0]))
        assert drawn is given, name
        assert any(ax.has_data() for ax in given.axes), name


def test_loop_figures_keep_their_legends_off_the_data_and_their_titles_short(rotary_gms_fit: Any) -> None:
    from test_plotting_figures import assert_legends_clear

    from ident.plotting import new_figure

    fit = rotary_gms_fit
    lugre, dahl = fit.comparison.fits["lugre"], fit.comparison.fits["dahl"]
    # three given Axes side by side: no title runs into a neighbour or out of the figure
    fig, axes = new_figure(1, 3, size=(12.0, 4.0))
    for ax, part in zip(axes[0], (fit.selection, lugre, dahl)):
        assert part.plot(ax=ax) is fig
    assert_texts_fit(fig)
    for ax, part in zip(axes[0, 1:], (lugre, dahl)):
        title = ax.get_title().splitlines()
        assert len(title) == 1 + len(part.parameters), title  # one line a parameter
        for line, p in zip(title[1:], part.parameters):
            assert line.startswith(f"{p.name} = ") and line.endswith(f" [{p.note}]") == bool(p.note), line
    assert any(p.note == "at its bound" for p in lugre.parameters)  # sigma_1 at its lower bound on this record
    for part in (lugre, dahl):  # the legend a row above the loop, clear of the title
        assert_legends_clear(part.plot())
    # the GMS figure's hysteresis panels: the legends above the loops, off every Axes
    fig = fit.plot()
    fig.canvas.draw()
    for k in (1, 2, 5):
        box = fig.axes[k].get_legend().get_window_extent()
        assert box.y0 >= fig.axes[k].bbox.y1 - 1
        assert not [j for j, other in enumerate(fig.axes) if j != k and box.overlaps(other.bbox)]
        assert fig.axes[k].title.get_window_extent().y0 >= box.y1 - 1
    assert_texts_fit(fig)


def test_the_optional_files_of_a_validation_folder_are_named_once(sweep_run: Any) -> None:
    # validate's note on files left from an earlier run reads this list: every file only some runs write
    from ident.validation.run import OPTIONAL_FILES

    optional = set(sweep_run.files()) - {"metrics.json", "report.txt", "overview.png"}
    assert optional and optional <= set(OPTIONAL_FILES)
