"""The circle test's overview force panel, its reference line, and the position-force range warning."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from ident.modelfile import model_to_dict, write_model
from ident.models import AxisPlant, Stribeck
from ident.models.position import PeriodicForce, PositionDependent, TabulatedForce
from ident.validation.build import ScenarioOptions, make_reference, make_scenario
from ident.validation.references import circle_reference
from ident.validation.scenario import DesignModel, RunSpec, Scenario, reversal_axes, run_validation


def _force_panel(ref_args: dict) -> tuple:
    """The overview's force panel of a PID run on a short circle, the run and the reference."""
    from ident.validation.plots import plot_validation

    plant = AxisPlant()
    ref = circle_reference(0.01, sample_time=1e-4, ramp_time=0.5, **ref_args)
    scenario = Scenario(reference=ref, plant=plant, design=DesignModel(plant.mass, plant.damping, plant.friction),
                        glitch_window=0.05)
    result = run_validation(scenario, [RunSpec("pid")])
    fig = plot_validation(result)
    (panel,) = [ax for ax in fig.axes if ax.get_title().startswith("control signal")]
    return panel, result.runs["pid"], ref


@pytest.mark.parametrize("ref_args, axis", [
    ({"frequency": 0.25, "revolutions": 0.25}, "y"),  # one quarter: the y axis' reversal alone
    ({"frequency": 0.25, "revolutions": 1.0}, "x"),   # y, x, y, x: the x axis' first, the second crossing
    ({"frequency": 1.5, "revolutions": 1.0}, "x"),    # a run-in past pi/2: x, y, x, y, the first crossing
])
def test_force_panel_shows_the_axis_that_reverses(ref_args, axis) -> None:
    panel, run, ref = _force_panel(ref_args)
    owners = reversal_axes(ref)
    t_zoom = ref.reversals[owners.index(axis)]
    assert panel.get_title() == f"control signal, {axis} axis, at its reversal ({t_zoom:.1f} s)"
    assert panel.get_ylabel() == f"motor force {axis} [N]"
    # The line is that axis' force around the reversal, not the other axis'.
    (line,) = panel.get_lines()
    lo, hi = np.searchsorted(ref.t, t_zoom - 0.2, side="right"), np.searchsorted(ref.t, t_zoom + 0.3)
    own, other = (run.x, run.y) if axis == "x" else (run.y, run.x)
    drawn = np.asarray(line.get_ydata())
    assert np.isin(drawn, own.motor_force[lo:hi]).all()
    assert not np.isin(drawn, other.motor_force[lo:hi]).all()
    assert float(np.ptp(drawn)) > 10.0  # the force swings through the reversal (about 2 F_c)


def _scenario_note(options: ScenarioOptions) -> str:
    plant = AxisPlant()
    setup = make_scenario(DesignModel(plant.mass, plant.damping, plant.friction), plant, options)
    (line,) = [n for n in setup.notes if n.startswith("reference:")]
    return line


def test_reference_line_says_the_span_evaluated_and_the_rounding() -> None:
    options = ScenarioOptions(duration=3.0, sample_time=1e-3)
    ref = make_reference(options)
    # One quarter revolution of 2.5 s at 0.1 Hz, from the run-in's end to the reference's end.
    assert len(ref.reversals) == 1
    assert math.isclose(ref.t[-1] - ref.evaluate_from, 2.5, rel_tol=1e-9)
    assert _scenario_note(options) == ("reference: circle, 1 reversal (at 3 s) evaluated from 1.0 to 3.5 s at 1000 "
                                       "Hz (the duration, 3 s, rounded to whole quarter revolutions: 1, 2.5 s)")
    sine = ScenarioOptions(reference="sine", duration=7.0, sample_time=1e-3)
    assert _scenario_note(sine).endswith("(the duration, 7 s, rounded to whole quarter periods: 3, 7.5 s)")
    # A half rounds up (6.25 s at 0.1 Hz is 2.5 quarters: 3, as 8.75 s is 4), never to the even neighbour.
    for duration, quarters in ((6.25, 3), (8.75, 4)):
        circle = make_reference(ScenarioOptions(duration=duration, sample_time=1e-3))
        assert len(circle.reversals) == quarters


@pytest.mark.parametrize("duration", [5.0, 7.0, 10.0, 12.5, 15.0, 20.0])
def test_a_sine_evaluates_every_peak_in_its_window(duration: float) -> None:
    # The sine's reversals are its peaks between the run-in's end and its last evaluated quarter period
    # (12.5 s at 0.1 Hz: 5 quarters holding three peaks, at 3, 8 and 13 s, where two were counted).
    ref = make_reference(ScenarioOptions(reference="sine", duration=duration, sample_time=1e-3))
    peaks = ref.t[1:-1][(np.diff(np.sign(ref.vx))[:-1] != 0) & (ref.t[1:-1] > ref.evaluate_from)]
    assert len(ref.reversals) == len(peaks) >= 1
    assert np.allclose(ref.reversals, peaks, atol=2e-3)
    assert ref.t[-1] >= ref.reversals[-1] + 0.5 - 2e-3


@pytest.mark.parametrize("duration", [None, 10.0, 5.0])
def test_reference_line_without_rounding_says_no_rounding(duration) -> None:
    options = ScenarioOptions(duration=duration, sample_time=1e-3)
    ref = make_reference(options)
    n = len(ref.reversals)
    span = f"{round(ref.reversals[0], 3):g} to {round(ref.reversals[-1], 3):g} s"
    assert _scenario_note(options) == (f"reference: circle, {n} reversals ({span}) evaluated from "
                                       f"{ref.evaluate_from:.1f} to {ref.t[-1]:.1f} s at 1000 Hz")


SHORT = ScenarioOptions(frequency=0.5, duration=1.0, sample_time=2e-4)
"""A short circle of R 30 mm (x and y from -30 to 30 mm)."""


def _write(path: Path, position_force) -> Path:
    model = Stribeck() if position_force is None else PositionDependent(Stribeck(), position_force)
    write_model(path, model_to_dict(model, plant={"mass": 20.0, "damping": 0.0}))
    return path


def _range_warnings(run_warnings) -> list[str]:
    return [w for w in run_warnings if "tabulated position force" in w]


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("position_range")
    return {
        # Knots over a stroke from 0 to 60 mm, as a fit of a record from 0: the circle's negative half is outside.
        "stroke": _write(folder / "stroke.json", TabulatedForce((0.0, 0.02, 0.04, 0.06), (1.0, -1.5, 0.5, 2.0))),
        "covering": _write(folder / "covering.json",
                           TabulatedForce((-0.04, -0.01, 0.01, 0.04), (1.0, -1.5, 0.5, 2.0))),
        "periodic": _write(folder / "periodic.json", PeriodicForce(0.024, (1,), (2.4,), (0.0,))),
        "plain": _write(folder / "plain.json", None),
    }


def test_validate_warns_when_the_circle_leaves_the_table(models) -> None:
    from ident.validation.run import validate

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        said = _range_warnings(validate(models["stroke"], "pid", options=SHORT).warnings)
    ref = make_reference(SHORT)
    x = (f"{ref.x.min() / 1e-3:.4g} to {ref.x.max() / 1e-3:.4g} mm")
    y = (f"{ref.y.min() / 1e-3:.4g} to {ref.y.max() / 1e-3:.4g} mm")
    assert said == ["a tabulated position force is held at its end values beyond its knots, where it was not "
                    "identified, and the reference runs there: the design model and the plant have knots from 0 to "
                    f"60 mm; the reference's x spans {x}, its y {y}"]
    assert x == "-30 to 30 mm"


@pytest.mark.parametrize("model", ["covering", "periodic", "plain"])
def test_validate_is_silent_within_the_knots_and_for_a_periodic_force(models, model) -> None:
    from ident.validation.run import validate

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        assert _range_warnings(validate(models[model], "pid", options=SHORT).warnings) == []


def test_validate_names_the_plant_whose_table_the_circle_leaves(models) -> None:
    from ident.validation.run import validate

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        said = _range_warnings(validate(models["periodic"], "pid", options=SHORT,
                                        plant_model=models["stroke"]).warnings)
    assert len(said) == 1 and ": the plant has knots from 0 to 60 mm;" in said[0]


def test_tune_warns_when_the_circle_leaves_the_table(models) -> None:
    from ident.validation.tune import tune_from_files

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tune_from_files(models["stroke"], "pid", options=SHORT)
    said = _range_warnings([str(w.message) for w in caught])
    assert len(said) == 1 and "knots from 0 to 60 mm" in said[0] and "x spans -30 to 30 mm" in said[0]


@pytest.mark.parametrize("reference, share", [("circle", 0.25), ("sine", 0.5)])
def test_the_shortest_duration_allowed_runs_at_any_frequency(reference: str, share: float) -> None:
    # A --duration of exactly a quarter revolution (half a sine period), whose product with the frequency
    # may round below it, gives one reversal rather than a refusal.
    for frequency in (0.1, 0.09, 0.18, 0.36, 0.41, 0.47, 0.72, 0.73):  # all but 0.1 round below
        ref = make_reference(ScenarioOptions(reference=reference, frequency=frequency, duration=share / frequency,
                                             sample_time=1e-3))
        assert len(ref.reversals) == 1
