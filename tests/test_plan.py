"""Experiment plans (ident.data.plan, ``ident plan``, ``ident generate --plan``).

Every plan keeps to the limits it was given (speed, acceleration, jerk, stroke, sample
time) for random limits; a plan file round-trips through the record loader; and a plan
run on the simulated axis gives a record whose fit recovers the axis's truth.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ident.cli import main
from ident.data.loaders import load_columns
from ident.data.plan import (
    PLAN_KINDS,
    MachineLimits,
    make_plan,
    plan_constant_velocity,
    plan_frf,
    plan_presliding,
    read_plan,
    simulate_plan,
)
from ident.errors import InputError
from ident.models import default_axis

LIMITS = st.fixed_dictionaries({
    "stroke": st.floats(0.05, 0.5),
    "max_velocity": st.floats(0.005, 0.3),
    "max_acceleration": st.floats(0.05, 20.0),
    "max_jerk": st.floats(5.0, 1e4),
    "sample_time": st.sampled_from([2e-4, 5e-4, 1e-3, 2e-3, 5e-3]),
})


def _check_limits(plan, limits: dict[str, float]) -> None:
    """The plan's samples keep to every limit it was given (to rounding)."""
    ts = limits["sample_time"]
    tol = 1 + 1e-9
    assert np.allclose(np.diff(plan.time), ts, rtol=1e-9, atol=0)
    assert plan.time[0] == 0.0
    peaks = plan.peaks()
    assert peaks["max_abs_velocity"] <= limits["max_velocity"] * tol
    assert peaks["max_abs_acceleration"] <= limits["max_acceleration"] * tol
    assert peaks["max_abs_jerk"] <= limits["max_jerk"] * tol
    assert 0.0 <= peaks["position_min"] and peaks["position_max"] <= limits["stroke"] * tol
    # The columns are consistent: position integrates velocity, acceleration differentiates it.
    increments = np.diff(plan.position)
    inside = (plan.position[1:] > 0) & (plan.position[1:] < limits["stroke"]) & (plan.position[:-1] > 0)
    assert np.allclose(increments[inside], (0.5 * (plan.velocity[1:] + plan.velocity[:-1]) * ts)[inside],
                       rtol=0, atol=1e-15)
    assert np.allclose(plan.acceleration, np.gradient(plan.velocity, ts))
    # From rest to rest.
    assert plan.velocity[0] == 0.0 and abs(plan.velocity[-1]) < 1e-12 and abs(plan.acceleration[-1]) < 1e-9


def _plan_or_stroke_error(maker, limits: dict[str, float], **extra):
    try:
        return maker(MachineLimits(**limits), **extra)
    except InputError as exc:  # only a stroke too short may refuse these limits
        assert "'stroke' parameter is too short" in str(exc), str(exc)
        return None


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(limits=LIMITS, pitch=st.one_of(st.none(), st.floats(1e-4, 5e-3)))
def test_constant_velocity_plan_keeps_to_its_limits(limits, pitch) -> None:
    plan = _plan_or_stroke_error(plan_constant_velocity, limits, pitch=pitch, speeds=6)
    if plan is None:
        return
    _check_limits(plan, limits)
    s = plan.settings
    speeds = np.array(s["plateau_velocities"])
    assert speeds[0] == pytest.approx(2e-3 / 40) and speeds[-1] == pytest.approx(limits["max_velocity"])
    assert np.allclose(np.diff(np.log(speeds)), np.log(speeds[1] / speeds[0]), rtol=1e-6)
    for v, hold in zip(speeds, s["plateau_holds"]):
        assert hold >= s["min_hold_time"] - 1e-9
        if pitch is not None:
            assert v * hold >= 3 * pitch * (1 - 1e-9)
        for signed in (v, -v):  # each plateau, in both directions, lasts its hold time at its speed
            at_speed = np.isclose(plan.velocity, signed, rtol=1e-12, atol=0)
            assert at_speed.sum() * limits["sample_time"] >= hold - 1e-9


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(limits=LIMITS, displacement=st.floats(5e-6, 100e-6))
def test_presliding_plan_keeps_to_its_limits(limits, displacement) -> None:
    plan = plan_presliding(MachineLimits(**limits), max_displacement=displacement,
                           gross_amplitude=min(1e-3, limits["stroke"] / 4))
    _check_limits(plan, limits)
    start = limits["stroke"] / 2
    assert plan.position[0] == start and plan.position[-1] == pytest.approx(start, abs=1e-12)
    # The axis rests (zero velocity) exactly at the reversal points: +-A_i around the start, decreasing.
    rests = plan.position[plan.velocity == 0.0] - start
    points = rests[np.concatenate([[True], np.abs(np.diff(rests)) > 1e-13])]
    expected = [0.0] + [a * sign for a in plan.settings["amplitudes"] for sign in (1, -1)] + [0.0]
    assert np.allclose(points[:len(expected)], expected, rtol=0, atol=1e-12)
    assert np.abs(points).max() == pytest.approx(max(displacement, plan.settings["gross_amplitude"]), abs=1e-12)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(limits=LIMITS, seed=st.integers(0, 100))
def test_frf_plan_keeps_to_its_limits_and_never_reverses(limits, seed) -> None:
    limits = {**limits, "stroke": limits["stroke"] + 0.1}
    velocity = limits["max_velocity"] / 3
    plan = _plan_or_stroke_error(plan_frf, limits, velocity=velocity, f_max=min(200.0, 0.4 / limits["sample_time"]),
                                 n_lines=10, seed=seed, periods=None)
    if plan is None:
        return
    _check_limits(plan, limits)
    s = plan.settings
    ts = limits["sample_time"]
    i0, per = int(round(s["excitation_start"] / ts)), int(round(s["period"] / ts))
    steady = plan.velocity[i0:i0 + s["periods"] * per]
    assert steady.min() >= 0.5 * velocity * (1 - 1e-9)  # one-way: the multisine takes at most half the speed
    if s["periods"] >= 2:  # periodic: whole periods repeat
        assert np.allclose(steady[:per], steady[per:2 * per], rtol=0, atol=1e-9 * velocity)


def test_force_limit_bounds_the_acceleration() -> None:
    plan = plan_constant_velocity(MachineLimits(max_acceleration=10.0, force_limit=60.0, mass=20.0,
                                                friction_force=30.0))
    assert plan.settings["acceleration_limit"] == pytest.approx(1.5)
    assert plan.peaks()["max_abs_acceleration"] <= 1.5 * (1 + 1e-9)
    assert plan.peaks()["max_abs_acceleration"] > 1.2  # the fastest speed change uses it


def test_plan_file_round_trips_through_the_loader(tmp_path: Path) -> None:
    for kind in PLAN_KINDS:
        plan = make_plan(kind, MachineLimits(stroke=0.3, sample_time=2e-3))
        path = tmp_path / f"{kind}.csv"
        path.write_text(plan.csv_text(), encoding="utf-8")
        columns = load_columns(path, required=("time", "position", "velocity"))
        for name in ("time", "position", "velocity"):
            assert np.allclose(columns[name], getattr(plan, name), rtol=1e-11, atol=1e-15)
        again = read_plan(path)
        assert again.kind == kind and again.settings == plan.settings
        assert np.allclose(again.acceleration, plan.acceleration, rtol=0,
                           atol=1e-9 * np.abs(plan.acceleration).max())
        assert json.dumps(again.to_dict()) == json.dumps(plan.to_dict()) or \
            again.peaks() == pytest.approx(plan.peaks(), rel=1e-9, abs=1e-15)


def test_plan_header_writes_short_numbers(tmp_path: Path) -> None:
    plan = make_plan("presliding", MachineLimits(stroke=0.1)).on_axis("rotary")
    text = plan.csv_text()
    assert "# amplitudes [rad]: [3e-05, 2e-05, 1.2e-05, 6e-06, 3e-06]" in text
    header = [line for line in text.splitlines() if line.startswith("#")]
    assert not [line for line in header if "99999" in line or "00000" in line], header
    path = tmp_path / "plan.csv"
    path.write_text(text, encoding="utf-8")
    assert read_plan(path).settings == plan.settings


def test_an_edited_plan_beyond_its_limits_is_refused(tmp_path: Path) -> None:
    text = plan_constant_velocity(MachineLimits(stroke=0.05, max_velocity=0.01), speeds=2).csv_text()
    path = tmp_path / "edited.csv"
    path.write_text(text.replace("# max_velocity [m/s]: 0.01", "# max_velocity [m/s]: 0.005"))
    with pytest.raises(InputError, match=r"\|velocity\| reaches 0.01, beyond its own limit 0.005"):
        read_plan(path)
    path.write_text(text.replace("# friction-ident experiment plan: constant-velocity", "# a table"))
    with pytest.raises(InputError, match="not an ident plan file"):
        read_plan(path)


def test_planned_constant_velocity_record_recovers_its_truth() -> None:
    from ident.fitting.static import fit_static

    truth = default_axis().friction.static
    for seed in (0, 1):
        exp = simulate_plan(plan_constant_velocity(), seed=seed)
        fit = fit_static(exp.dataset)
        for name in ("F_c", "F_s", "sigma_2"):
            value, stderr = fit[name].value, fit[name].stderr
            expected = getattr(truth, name)
            assert abs(value - expected) <= max(4 * stderr, 1e-9), (seed, name, value, stderr)
            assert abs(value - expected) <= 1e-3 * expected, (seed, name, value)


def test_planned_presliding_record_recovers_the_gms_elements() -> None:
    from ident.fitting.gms import fit_gms, measured_friction

    axis = default_axis()
    exp = simulate_plan(plan_presliding(gross_cycles=1), seed=3)
    fit = fit_gms(measured_friction(exp.dataset, axis.mass), axis.friction.static, elements=4, refine=False,
                  compare=False)
    model = fit.knots_model
    assert np.allclose(model.k, axis.friction.k, rtol=0.02)
    assert np.allclose(np.array(model.alpha), np.array(axis.friction.alpha), rtol=0.02)
    assert model.C == pytest.approx(axis.friction.C, rel=0.1)


@pytest.mark.parametrize("call, message", [
    (lambda: plan_constant_velocity(MachineLimits(stroke=0.0)),
     "The 'stroke' parameter must be a number > 0 m. Got 0.0"),
    (lambda: plan_presliding(MachineLimits(stroke=-1.0)), "The 'stroke' parameter must be a number > 0 m"),
    (lambda: plan_constant_velocity(MachineLimits(max_velocity=5e-5)), "must be above the slowest plateau speed"),
    (lambda: plan_constant_velocity(MachineLimits(stroke=0.01), pitch=5e-3), "too short for the plateau at 5e-05 m/s"),
    (lambda: plan_constant_velocity(MachineLimits(stroke=0.02)), "'stroke' parameter is too short for the plateau"),
    (lambda: MachineLimits(sample_time=0.5), "The 'sample_time' parameter must be a number in (0, 0.1]"),
    (lambda: MachineLimits(force_limit=20.0, mass=20.0, friction_force=25.0), "must exceed"),
    (lambda: MachineLimits(force_limit=20.0), "needs the 'mass' parameter"),
    (lambda: plan_presliding(MachineLimits(stroke=5e-5), gross_amplitude=0.0),
     "'max_displacement' parameter must be at most half the 'stroke'"),
    (lambda: plan_frf(MachineLimits(stroke=0.01)), "too short for one multisine period"),
    (lambda: plan_frf(velocity=0.1), "The 'velocity' parameter must be at most 'max_velocity' / 1.5"),
    (lambda: plan_frf(f_max=600.0), "The 'f_max' parameter must be in ['f_min', Nyquist)"),
    (lambda: make_plan("frf", pitch=1e-3), "The 'pitch' parameter does not apply to the frf plan."),
    (lambda: make_plan("circle"), "The 'kind' parameter must be one of"),
])
def test_bad_limits_are_refused_in_one_line(call, message) -> None:
    with pytest.raises(InputError) as info:
        call()
    assert message in str(info.value) and "\n" not in str(info.value)


def test_cli_plan_then_generate_then_fit(tmp_path: Path, capsys) -> None:
    from ident.data.loaders import load_record
    from ident.fitting.static import fit_static

    plan_csv, record = tmp_path / "plan" / "cv.csv", tmp_path / "cv.csv"
    assert main(["plan", "constant-velocity", "--stroke", "0.08", "--max-velocity", "0.05", "--speeds", "8",
                 "--pitch", "5e-5", "--out", str(plan_csv), "--plot", str(tmp_path / "plan.png")]) == 0
    out = capsys.readouterr().out
    assert "plan constant-velocity" in out and f"wrote {plan_csv}" in out and (tmp_path / "plan.png").stat().st_size
    plan = read_plan(plan_csv)
    assert plan.settings["pitch"] == 5e-5 and plan.settings["plateau_holds"][0] == pytest.approx(3.0)
    assert plan.peaks()["position_max"] <= 0.08
    assert main(["generate", "constant-velocity", "--plan", str(plan_csv), "--out", str(record), "--seed", "4"]) == 0
    truth = json.loads((tmp_path / "cv.truth.json").read_text())
    assert truth["generator"]["plan"]["stroke"] == 0.08 and truth["model"] == "gms"
    fit = fit_static(load_record(record))
    for name, expected in (("F_c", 20.0), ("F_s", 25.0), ("sigma_2", 50.0)):
        assert abs(fit[name].value - expected) <= max(4 * fit[name].stderr, 1e-9)


def test_cli_generate_plan_on_the_realistic_axis(tmp_path: Path, capsys) -> None:
    """A plan run on the realistic axis (another simulator, with its artifacts): its reference is the
    plan's, its truth the realistic axis's, and the direction-dependent levels come back within 3
    standard errors; --without switches artifacts off, and a plan at another sample time is refused."""
    from ident.data.loaders import load_record
    from ident.fitting.static import fit_static

    plan_csv, record = tmp_path / "cv.csv", tmp_path / "r.csv"
    assert main(["plan", "constant-velocity", "--out", str(plan_csv)]) == 0
    assert main(["generate", "constant-velocity", "--plan", str(plan_csv), "--axis", "realistic", "--out",
                 str(record)]) == 0
    truth = json.loads((tmp_path / "r.truth.json").read_text())
    assert truth["generator"]["axis_kind"] == "realistic" and truth["generator"]["plan"] == str(plan_csv)
    assert record.read_text().startswith("# friction-ident generated record of the realistic axis: ")
    data, plan = load_record(record), read_plan(plan_csv)
    assert np.max(np.abs(data.reference - (plan.position - plan.position[0]))) < 1e-9  # the velocity integrated
    fit = fit_static(data, asymmetric=True, position_force="auto")  # its cogging fitted, as the warning advises
    for name in ("F_c_pos", "F_c_neg", "F_s_pos", "F_s_neg"):
        assert abs(fit[name].value - truth["parameters"][name]["value"]) < 3 * fit[name].stderr, name
    assert main(["generate", "constant-velocity", "--plan", str(plan_csv), "--axis", "realistic", "--without",
                 "cogging,drift", "--out", str(tmp_path / "r2.csv")]) == 0
    assert "without cogging, drift" in (tmp_path / "r2.csv").read_text().splitlines()[0]
    assert main(["plan", "constant-velocity", "--sample-time", "5e-4", "--out", str(tmp_path / "fast.csv")]) == 0
    capsys.readouterr()
    assert main(["generate", "constant-velocity", "--plan", str(tmp_path / "fast.csv"), "--axis", "realistic",
                 "--out", str(tmp_path / "r3.csv")]) == 2
    assert "the realistic axis samples at 0.001 s" in capsys.readouterr().err


def test_cli_generate_plan_on_a_model_file(tmp_path: Path) -> None:
    from ident.modelfile import model_to_dict, write_model
    from ident.models import GMS, Stribeck

    plan_csv, model, record = tmp_path / "ps.csv", tmp_path / "axis.json", tmp_path / "rec.csv"
    assert main(["plan", "presliding", "--stroke", "0.01", "--gross-amplitude", "0", "--frequency", "1",
                 "--out", str(plan_csv)]) == 0
    write_model(model, model_to_dict(GMS(static=Stribeck(F_c=5.0, F_s=6.0)), plant={"mass": 4.0}))
    assert main(["generate", "presliding", "--plan", str(plan_csv), "--truth", str(model), "--out", str(record)]) == 0
    truth = json.loads((tmp_path / "rec.truth.json").read_text())
    assert truth["model"] == "gms" and truth["parameters"]["mass"]["value"] == 4.0
    assert truth["parameters"]["F_c"]["value"] == 5.0
    # a static map is simulated too: stepped exactly, it holds the axis at rest at each reversal
    static = tmp_path / "static.json"
    write_model(static, model_to_dict(Stribeck(F_c=5.0, F_s=6.0), plant={"mass": 4.0}))
    assert main(["generate", "presliding", "--plan", str(plan_csv), "--truth", str(static), "--out",
                 str(tmp_path / "s.csv")]) == 0
    assert json.loads((tmp_path / "s.truth.json").read_text())["model"] == "stribeck"
    from ident.data import load_record

    held = load_record(tmp_path / "s.csv")
    # The true friction changes sign at the reversals only (stepped without stiction, it would flip
    # from step to step wherever the axis comes to rest).
    sign = np.sign(held.friction[held.friction != 0.0])
    turns = np.count_nonzero(np.diff(np.sign(np.diff(held.reference))))
    assert 0 < np.count_nonzero(sign[1:] != sign[:-1]) <= turns


def test_cli_generate_plan_friction_column_is_without_the_position_force(tmp_path: Path, capsys) -> None:
    """A truth with a position force: the record's friction column is the map's friction without g(x),
    as the docs say and predict compares (with g it would ripple by the cogging's amplitude on a
    plateau); a realistic truth file's sections that the plan's axis does not simulate are named."""
    from ident.data import load_record
    from ident.modelfile import model_to_dict, write_model
    from ident.models import Stribeck
    from ident.models.position import PeriodicForce, PositionDependent

    plan_csv, model, record = tmp_path / "cv.csv", tmp_path / "cog.json", tmp_path / "rec.csv"
    assert main(["plan", "constant-velocity", "--out", str(plan_csv)]) == 0
    cogged = PositionDependent(Stribeck(F_c=20.0, F_s=25.0), PeriodicForce(0.024, (1,), (2.0,), (0.6,)))
    write_model(model, model_to_dict(cogged, plant={"mass": 20.0}))
    assert main(["generate", "constant-velocity", "--plan", str(plan_csv), "--truth", str(model), "--out",
                 str(record)]) == 0
    d = load_record(record)
    v = np.gradient(d.reference, d.time)
    fast = np.abs(v - v.max()) < 1e-9 * v.max()  # the fastest plateau
    assert fast.sum() > 200 and float(np.std(d.friction[fast])) < 0.3
    capsys.readouterr()
    realistic = tmp_path / "real.csv"
    assert main(["generate", "constant-velocity", "--axis", "realistic", "--out", str(realistic)]) == 0
    assert main(["generate", "constant-velocity", "--plan", str(plan_csv), "--truth", str(tmp_path / "real.truth.json"),
                 "--out", str(tmp_path / "r2.csv")]) == 0
    said = capsys.readouterr().err
    assert "not simulated: its pre-sliding elements, its position force" in said


@pytest.mark.parametrize("argv, message", [
    (["plan", "constant-velocity", "--stroke", "0", "--out", "{tmp}/p.csv"], "--stroke must be a number > 0 m"),
    (["plan", "constant-velocity", "--max-velocity", "1e-5", "--out", "{tmp}/p.csv"],
     "--max-velocity must be above the slowest plateau speed, --stribeck-velocity / 40"),
    (["plan", "constant-velocity", "--stroke", "0.005", "--out", "{tmp}/p.csv"], "--stroke is too short"),
    (["plan", "constant-velocity", "--out", "{tmp}"], "is an existing folder"),
    (["plan", "frf", "--max-displacement", "1e-5", "--out", "{tmp}/p.csv"], "--max-displacement applies to the"),
    (["plan", "presliding", "--force-limit", "10", "--mass", "5", "--friction-force", "12", "--out",
      "{tmp}/p.csv"], "--force-limit must exceed --friction-force"),
    (["generate", "presliding", "--plan", "{tmp}/cv.csv", "--out", "{tmp}/r.csv"], "a constant-velocity plan"),
    (["generate", "constant-velocity", "--plan", "{tmp}/cv.csv"], "--plan needs --out"),
    (["generate", "constant-velocity", "--plan", "{tmp}/nothing.csv", "--out", "{tmp}/r.csv"], "nothing.csv"),
    (["generate", "constant-velocity", "--plan", "{tmp}/cv.csv", "--axis", "realistic", "--truth", "{tmp}/cv.csv",
      "--out", "{tmp}/r.csv"], "--axis realistic and --truth name two axes"),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path: Path, capsys, argv, message) -> None:
    (tmp_path / "cv.csv").write_text(plan_constant_velocity(MachineLimits(stroke=0.05, max_velocity=0.01),
                                                                speeds=2).csv_text())
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_plan_results_carry_report_dict_and_plot() -> None:
    plan = plan_frf(MachineLimits(stroke=0.2), periods=3, n_lines=8)
    d = plan.to_dict()
    assert d["kind"] == "frf" and d["settings"]["periods"] == 3 and math.isfinite(d["peaks"]["max_abs_jerk"])
    json.dumps(d, allow_nan=False)
    assert "3 periods" in plan.report()
    fig = plan.plot()
    assert len(fig.axes) == 2
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    assert plan.plot(ax) is ax.figure and len(ax.lines) == 1


def test_rotary_plan_names_its_units_and_keeps_them_through_the_file(tmp_path, capsys):
    """``plan --rotary``: the same trajectory, in rad; the file says so; ``generate --plan`` writes a joint's record."""
    from ident.cli import main
    from ident.data.loaders import load_record
    from ident.data.plan import read_plan

    out = tmp_path / "p.csv"
    assert main(["plan", "constant-velocity", "--rotary", "--stroke", "1.0", "--max-velocity", "0.5",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "axis: rotary" in text and "mrad/s" in text and "rad/s^3" in text and " mm" not in text
    head = out.read_text().splitlines()[:5]
    assert head[1] == "# axis: rotary" and "position rad" in head[2] and head[4] == "# stroke [rad]: 1.0"
    plan = read_plan(out)
    assert plan.axis == "rotary" and plan.to_dict()["axis_kind"] == "rotary"
    assert [a.get_ylabel() for a in plan.plot().axes] == ["position [mrad]", "velocity [mrad/s]"]
    assert main(["plan", "constant-velocity", "--stroke", "1.0", "--max-velocity", "0.5",
                 "--out", str(tmp_path / "lin.csv")]) == 0
    linear = read_plan(tmp_path / "lin.csv")
    assert linear.axis == "linear" and np.array_equal(linear.position, plan.position)
    assert "axis" not in capsys.readouterr().out
    record = tmp_path / "r.csv"
    assert main(["generate", "constant-velocity", "--plan", str(out), "--out", str(record)]) == 0
    assert "rotary axis (rad, N m)" in capsys.readouterr().out
    assert load_record(record).axis == "rotary"


@pytest.mark.parametrize(("kind", "settings"), [
    ("constant-velocity", {"limits": MachineLimits(sample_time=1e-9)}),
    ("constant-velocity", {"limits": MachineLimits(stroke=1e4), "hold_time": 1e7}),
    ("presliding", {"frequency": 1e-9}),
])
def test_a_plan_too_long_to_hold_is_refused_before_it_is_built(kind: str, settings: dict) -> None:
    with pytest.raises(InputError, match=r"The record would hold .* samples .*; at most 2e\+07"):
        make_plan(kind, **settings)


def test_an_frf_period_shorter_than_its_lowest_line_is_refused() -> None:
    # the lines lie at multiples of 1 / period: 1e-9 s would put the one line at the sample rate
    with pytest.raises(InputError, match=r"The 'period' parameter must be at least 1 / f_min = 0.5 s"):
        make_plan("frf", period=1e-9)
    assert min(make_plan("frf", period=0.5).settings["lines_hz"]) == pytest.approx(2.0)


def test_a_plan_and_a_truth_of_two_axis_kinds_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from ident.modelfile import model_to_dict, write_model
    from ident.models import GMS

    truth = tmp_path / "gms.json"
    write_model(truth, model_to_dict(GMS(), plant={"mass": 20.0}))
    plan = tmp_path / "rotary.csv"
    assert main(["plan", "presliding", "--rotary", "--out", str(plan)]) == 0
    capsys.readouterr()
    out = tmp_path / "g.csv"
    assert main(["generate", "presliding", "--plan", str(plan), "--truth", str(truth), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a model of a linear axis" in err[0] and "rotary axis" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("argv, message", [
    (["constant-velocity", "--stroke", "0.0001"], "--stroke is too short for the plateau at 0.0002889 rad/s: it needs "
                                                  "0.000146 rad (0.5 s at speed, --min-hold-time, plus its speed "
                                                  "changes). Got 0.0001 rad instead."),
    (["presliding", "--max-displacement", "0.2"], "--max-displacement must be at most half --stroke (0.05 rad): the "
                                                  "plan starts in the middle of the stroke. Got 0.2 rad instead."),
    (["constant-velocity", "--max-velocity", "-1"], "--max-velocity must be a number > 0 rad/s. Got -1.0 instead."),
    (["constant-velocity", "--pitch", "0.5"], "it needs 1.5 rad (3 pitches of 0.5 rad, plus its speed changes). "
                                              "Got 0.1 rad instead."),
    (["frf", "--force-limit", "0.01", "--mass", "20"], "one multisine period at 0.01 rad/s: it needs 0.356 rad. "
                                                       "Got 0.1 rad instead."),
    (["frf", "--force-limit", "100"], "--force-limit needs --mass (kg m^2) and the other way round"),
    (["frf", "--velocity", "1"], "--velocity must be at most --max-velocity / 1.5 (0.06667 rad/s)"),
    (["presliding", "--force-limit", "10", "--mass", "5", "--friction-force", "12"],
     "--force-limit must exceed --friction-force (12 N m): no torque is left to accelerate the axis. Got 10 N m "
     "instead."),
])
def test_a_joints_plan_refusals_name_rotary_units(tmp_path: Path, capsys, argv, message) -> None:
    out = tmp_path / "p.csv"
    assert main(["plan", *argv, "--rotary", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    words = err[0].replace("N m", "torque-unit")
    assert " m/s" not in words and " m " not in words and " m)" not in words and "(kg)" not in words
    assert not out.exists()
    # the linear plan's message keeps its units
    assert main(["plan", *argv, "--out", str(out)]) == 2
    linear = capsys.readouterr().err
    assert "rad" not in linear and ("m" in linear or "(kg)" in linear)


def test_a_plan_of_over_an_hour_is_written_with_a_warning_of_its_size() -> None:
    """A plan longer than an hour (or of more samples than an hour at 1 kHz) says how long it lasts, how
    large its file is and which settings shorten it; the default plans say nothing."""
    from ident.data.plan import LONG_PLAN_SAMPLES, LONG_PLAN_SECONDS

    # 3 pitches of 40 mm at the slowest plateau (0.05 mm/s) hold 2400 s each way; 100 Hz keeps it small
    slow = plan_constant_velocity(MachineLimits(stroke=0.3, sample_time=0.01), speeds=2, pitch=0.04)
    assert slow.duration > LONG_PLAN_SECONDS and len(slow.time) < LONG_PLAN_SAMPLES
    (warning,) = slow.warnings()
    size = len(slow.csv_text().encode()) / 1e6
    assert warning.startswith(f"the plan lasts 1.33 h ({len(slow.time)} samples, a plan file of about ")
    assert float(warning.split("about ")[1].split(" MB")[0]) == pytest.approx(size, rel=0.05)
    assert "fewer 'pitches' or a larger 'stribeck_velocity'" in warning
    assert slow.report().splitlines()[-1] == f"warning: {warning}"
    assert "fewer --pitches or a larger --stribeck-velocity" in _flags(slow.report())
    fine = plan_constant_velocity(MachineLimits(stroke=0.3, sample_time=0.01), speeds=2, pitch=0.004)
    assert fine.duration < LONG_PLAN_SECONDS and fine.warnings() == () and "warning" not in fine.report()
    for kind in PLAN_KINDS:
        assert make_plan(kind).warnings() == ()
    many = make_plan("presliding", MachineLimits(sample_time=1e-5), gross_amplitude=0.0)
    assert len(many.time) > LONG_PLAN_SAMPLES and many.duration < LONG_PLAN_SECONDS
    assert "a longer 'sample_time' thins it" in many.warnings()[0]


def _flags(text: str) -> str:
    from ident.cli.flags import to_flags

    return to_flags("plan", text)
