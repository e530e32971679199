"""Two different axes in the circle test: a design model and a plant per axis, metrics per axis."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.modelfile import model_to_dict, write_model
from ident.models import GMS, AsymmetricStribeck, AxisPlant, Bristle, CoulombViscous, Dahl, LuGre, MaxwellSlip, Stribeck
from ident.models.registry import model_from_parameters
from ident.validation.build import AxisFiles, ScenarioOptions
from ident.validation.metrics import RunMetrics
from ident.validation.references import circle_reference
from ident.validation.run import validate
from ident.validation.scenario import DesignModel, RunSpec, Scenario, run_validation
from ident.validation.setup import AxisScale, scale_axis, scale_friction

PLANT = AxisPlant()
DESIGN = DesignModel(PLANT.mass, PLANT.damping, PLANT.friction)
# A short circle (R 10 mm at 0.25 Hz, 0.5 s run-in) with the default friction and controllers.
REFERENCE = circle_reference(0.01, 0.25, 1e-4, ramp_time=0.5)
WINDOW = 1.0 / (16 * 0.25)


def scenario(scale: AxisScale | None = None) -> Scenario:
    """The default axis as x; y the same, or scaled (designed on its own scaled model)."""
    if scale is None:
        return Scenario(reference=REFERENCE, plant=PLANT, design=DESIGN, glitch_window=WINDOW)
    design_y, plant_y = scale_axis(DESIGN, PLANT, scale)
    return Scenario(reference=REFERENCE, plant=PLANT, design=DESIGN, glitch_window=WINDOW, plant_y=plant_y,
                    design_y=design_y)


@pytest.fixture(scope="module")
def alike():
    return run_validation(scenario(), [RunSpec("pid")]).runs["pid"]


def test_explicit_identical_axes_give_the_numbers_of_one_plant(alike) -> None:
    # The y axis given as its own (equal, distinct) objects runs the y path of every function.
    copy = Scenario(reference=REFERENCE, plant=PLANT, design=DESIGN, glitch_window=WINDOW,
                    plant_y=replace(PLANT), design_y=replace(DESIGN))
    assert not copy.axes_differ
    run = run_validation(copy, [RunSpec("pid")]).runs["pid"]
    assert run.metrics == alike.metrics
    np.testing.assert_array_equal(run.y.position, alike.y.position)


def test_axis_figures_split_the_run_figures(alike) -> None:
    x, y = alike.axes
    m = alike.metrics
    # The circle's reversals alternate: y reverses at theta = pi/2, 3 pi/2, x at pi, 2 pi.
    assert sorted(x.glitches + y.glitches) == sorted(m.glitches) and len(x.glitches) == len(y.glitches) == 2
    assert (x.rms_error, y.rms_error, x.max_error, y.max_error) == (m.rms_error_x, m.rms_error_y, m.max_error_x,
                                                                    m.max_error_y)
    assert np.isclose(np.sqrt(0.5 * (x.chattering ** 2 + y.chattering ** 2)), m.chattering, rtol=1e-12)
    # Alike axes: alike glitches (they differ by the encoder noise only).
    assert abs(x.glitch_mean / y.glitch_mean - 1) < 1e-3


def test_mass_and_friction_scaled_alike_leave_the_pid_axis_unchanged(alike) -> None:
    # PID gains are placed by the axis' own mass (kp = 3 m w^2, ki = m w^3, kd = 3 m w, and the
    # acceleration feedforward m a_ref): with the mass and every friction force times 0.6, the y
    # axis' equation divided by its mass is the unscaled one. Its errors stay, its motor force is
    # 0.6 times as large: to rounding, which the 5 nm encoder turns into at most a quantum of
    # position (half of it allowed), and a quantum through the derivative gain over one sample
    # (3 m w q / T = 0.34 N) of force.
    run = run_validation(scenario(AxisScale(mass=0.6, friction=0.6)), [RunSpec("pid")]).runs["pid"]
    np.testing.assert_allclose(run.y.error, alike.y.error, rtol=0, atol=2.5e-9)
    np.testing.assert_allclose(run.y.motor_force, 0.6 * alike.y.motor_force, rtol=0, atol=0.34)
    assert abs(run.axes[1].glitch_mean / alike.axes[1].glitch_mean - 1) < 1e-4
    assert abs(run.axes[1].chattering / alike.axes[1].chattering - 0.6) < 1e-3
    np.testing.assert_array_equal(run.x.position, alike.x.position)


@pytest.mark.parametrize(("mass", "friction"), [(1.0, 0.7), (0.6, 0.7)])
def test_pid_glitch_scales_with_friction_over_mass(alike, mass: float, friction: float) -> None:
    # Divided by its mass, the y axis sees its friction as an acceleration friction/mass times
    # the x axis' (its gains scale with its mass). Were the friction a force independent of the
    # motion, the error of the linear loop would scale by exactly friction/mass; it depends on the
    # micro-motion at the reversal (pre-sliding), so the glitch follows within a few per cent.
    run = run_validation(scenario(AxisScale(mass=mass, friction=friction)), [RunSpec("pid")]).runs["pid"]
    x, y = run.axes
    # The x axis is untouched; its glitch (of the contour error) sees the y error only through the
    # sine of the angle within its window, a second-order share.
    np.testing.assert_array_equal(run.x.position, alike.x.position)
    assert abs(x.glitch_mean / alike.axes[0].glitch_mean - 1) < 1e-5
    ratio = y.glitch_mean / x.glitch_mean
    assert abs(ratio / (friction / mass) - 1) < 0.06, ratio
    if mass == 1.0:  # friction 30 % lower, same mass: the y glitch is about 30 % smaller
        assert ratio < 0.75
    else:  # 40 % lighter as well: lower gains; the y glitch is larger (7/6)
        assert ratio > 1.1


FRICTIONS = [
    Stribeck(), CoulombViscous(20.0, 50.0), AsymmetricStribeck(Stribeck(), Stribeck(18.0, 22.0, 3e-3, 1.5, 40.0)),
    GMS(), LuGre(), Dahl(), MaxwellSlip(), Bristle(),
    model_from_parameters("coulomb-viscous", {"F_c": 20.0, "sigma_2": 50.0, "position_knots": [0.0, 1e-4],
                                              "position_table": [0.5, -0.5]}),
]


@pytest.mark.parametrize("model", FRICTIONS, ids=lambda m: type(m).__name__)
def test_scaled_friction_is_the_force_times_the_factor(model) -> None:
    t = np.linspace(0.0, 2.0, 4001)
    x = 40e-6 * np.sin(2 * np.pi * 1.0 * t) * np.exp(-t) + 2e-5 * t
    scaled = scale_friction(model, 0.7)
    assert type(scaled) is type(model)
    base = model.simulate_displacement(t, x).force
    position = getattr(model, "position_force", None)
    g = position.force(x) if position is not None else 0.0
    np.testing.assert_allclose(scaled.simulate_displacement(t, x).force - g, 0.7 * (base - g), rtol=1e-9,
                               atol=1e-9 * np.abs(base).max())


def _files(tmp_path: Path) -> dict[str, Path]:
    out = {}
    for name, mass in (("a", 20.0), ("b", 20.0)):
        out[name] = tmp_path / f"{name}.json"
        write_model(out[name], model_to_dict(GMS(), plant={"mass": mass, "damping": 0.0}))
    out["light"] = tmp_path / "light.json"
    write_model(out["light"], model_to_dict(None, plant={"mass": 12.0, "damping": 0.0}))
    return out


FAST = ["--controller", "pid", "--radius", "0.01", "--frequency", "0.5", "--sample-time", "2e-4"]


OPTIONS = ScenarioOptions(radius=0.01, frequency=0.5, sample_time=2e-4)


def test_identical_files_per_axis_give_the_metrics_of_one_model(tmp_path: Path, monkeypatch) -> None:
    files = _files(tmp_path)
    monkeypatch.chdir(tmp_path)  # no fitting/plant.json: the mass comes from the model files
    one = validate(files["a"], "pid", options=OPTIONS).to_dict()["metrics"]["pid"]
    run = validate(files["a"], "pid", options=OPTIONS, y=AxisFiles(files["b"]))
    assert not run.setup.scenario.axes_differ
    two = run.to_dict()["metrics"]["pid"]
    assert two["axes"]["y"]["sources"]["design"]["friction"] == str(files["b"])
    for block in (one, two):
        for axis in block.pop("axes").values():
            axis.pop("sources")
    assert one == two
    assert "per axis" not in run.report()


def test_two_axes_metrics_and_report(tmp_path: Path, monkeypatch, capsys) -> None:
    files = _files(tmp_path)
    monkeypatch.chdir(tmp_path)
    one = validate(files["a"], "pid", options=OPTIONS).to_dict()["metrics"]["pid"]
    assert main(["validate", "--model", str(files["a"]), "--plant-params-y", str(files["light"]),
                 "--compare", "smc-pseudo", *FAST, "--out", "two"]) == 0
    text = capsys.readouterr().out
    assert "design model y: " in text and "mass 12 kg" in text and "per axis" in text
    two = json.loads((tmp_path / "two" / "metrics.json").read_text())
    for run in two.values():
        # Every key of today's runs, and the axes block.
        assert set(run) == set(one) == set(RunMetrics(*[0.0] * 8, (), 0.0, 0.0, 0.0).to_dict()) | {"axes"}
        assert set(run["axes"]) == {"x", "y"}
        for axis in run["axes"].values():
            assert set(axis) == {"glitch_mean", "glitches", "rms_error", "max_error", "chattering", "sources"}
        assert run["axes"]["y"]["sources"]["design"]["mass and damping"] == str(files["light"])
        assert run["axes"]["x"]["sources"]["design"]["friction"] == str(files["a"])
    # The x axis of the two-axis run is the one-model run's x axis; the lighter y axis (gains
    # placed by its 12 kg, the same friction) has a larger glitch, by about 20/12.
    assert two["pid"]["rms_error_x"] == one["rms_error_x"]
    ratio = two["pid"]["axes"]["y"]["glitch_mean"] / two["pid"]["axes"]["x"]["glitch_mean"]
    assert abs(ratio / (20.0 / 12.0) - 1) < 0.1, ratio


@pytest.mark.parametrize(("argv", "words"), [
    (["--model", "{a}", "--model-x", "{b}"], "--model sets both axes and cannot be combined with --model-x"),
    (["--plant-model", "{a}", "--plant-model-y", "{b}"], "--plant-model sets both axes"),
    (["--plant-params", "{light}", "--plant-params-x", "{light}", "--plant-params-y", "{light}"],
     "with --plant-params-x and --plant-params-y"),
    (["--model", "{a}", "--scale-y", "mass=0.6,weight=2"], "--scale-y expects mass=M,friction=F"),
    (["--model", "{a}", "--scale-y", "mass=0.6,mass=0.5"], "--scale-y expects"),
    (["--model", "{a}", "--scale-y", "friction=low"], "friction must be a number"),
    (["--model", "{a}", "--scale-y", "mass=0"], "--scale-y's mass factor must be a finite positive number"),
    (["--model", "{a}", "--scale-y", "friction=inf"], "--scale-y's friction factor must be a finite positive"),
    (["--model-x", "{a}", "--model-y", "{tmp}/missing.json"], "missing.json: model file not found"),
    # R 10 mm at 0.5 Hz: 300 x 20 kg x 0.099 m/s^2 = 592 N (+ friction) on the y axis.
    (["--model", "{a}", "--scale-y", "mass=300"], "on the y axis but the motor is limited to 400.0 N"),
])
def test_bad_axis_options_exit_2_before_any_run(tmp_path: Path, monkeypatch, capsys, argv, words) -> None:
    files = _files(tmp_path)
    monkeypatch.chdir(tmp_path)
    argv = [a.format(tmp=tmp_path, **files) for a in argv]
    code = main(["validate", *argv, *FAST, "--out", str(tmp_path / "never")])
    err = capsys.readouterr().err
    assert code == 2
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "never").exists()


def test_a_plant_and_a_model_kind_per_axis(tmp_path: Path, monkeypatch) -> None:
    files = _files(tmp_path)
    monkeypatch.chdir(tmp_path)
    truth = tmp_path / "rough.json"  # the y axis' true friction 30 % above its design model's
    write_model(truth, model_to_dict(scale_friction(GMS(), 1.3), plant={"mass": 20.0, "damping": 0.0}))
    static = tmp_path / "static.json"
    write_model(static, model_to_dict(Stribeck(), plant={"mass": 20.0, "damping": 0.0}))
    run = validate(files["a"], "pid", ["smc-pseudo+ff"], options=OPTIONS, y=AxisFiles(files["b"], plant_model=truth))
    scenario = run.setup.scenario
    assert scenario.axes_differ and scenario.plants[1].friction == scale_friction(GMS(), 1.3)
    assert scenario.designs[1].friction == GMS() and "rough.json" in scenario.plant_notes[1]
    x, y = run.result.runs["pid"].axes
    assert abs(y.glitch_mean / x.glitch_mean / 1.3 - 1) < 0.06  # friction / mass again
    # A static design model on y: the +ff runs take the static feedforward on both axes.
    mixed = validate(files["a"], "pid", ["smc-pseudo+ff"], options=OPTIONS, y=AxisFiles(static))
    assert mixed.result.runs["smc-pseudo+ff"].spec.feedforward == "static"


def test_a_one_axis_reference_gives_every_glitch_to_x() -> None:
    from ident.validation.references import sine_reference

    ref = sine_reference(0.005, 0.5, 1e-4, 1.0, ramp_time=0.5)
    run = run_validation(Scenario(reference=ref, plant=PLANT, design=DESIGN, glitch_window=0.125),
                         [RunSpec("pid")]).runs["pid"]
    x, y = run.axes
    assert x.glitches == run.metrics.glitches and len(x.glitches) == 2
    assert y.glitches == () and y.glitch_mean is None and y.max_error < 2 * 5e-9  # y holds still: noise
