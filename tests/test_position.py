"""Position-dependent force g(x): the model, both kernel backends, model files, feedforward, the fit.

The fit is checked on records whose truth is known: open-loop constant-velocity passes
with a Stribeck map, a periodic or smooth g(x) and noise (truth recovery over seeds,
errors against the standard errors; a record without g reports none), and one record of
the realistic axis (another simulator, with lag, delay, drift and quantisation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ident.cli import main
from ident.control import PIDController
from ident.control.feedforward import friction_feedforward
from ident.data.dataset import Dataset
from ident.errors import InputError
from ident.fitting.plateaus import find_plateaus
from ident.fitting.position import fit_position_force
from ident.fitting.static import fit_static
from ident.kernels import friction as kernels
from ident.kernels import native
from ident.kernels.layout import friction_sizes
from ident.modelfile import model_from_dict, model_to_dict, read_model
from ident.models import (
    GMS,
    AsymmetricStribeck,
    AxisPlant,
    Bristle,
    CoulombViscous,
    Dahl,
    LuGre,
    MaxwellSlip,
    PeriodicForce,
    PositionDependent,
    Stribeck,
    TabulatedForce,
    at_position,
    model_from_parameters,
)
from ident.models.static import stribeck_curve
from ident.simulation.engine import simulate_closed_loop

LIB = native.load()
needs_compiler = pytest.mark.skipif(LIB is None, reason="no working C compiler")
COGGING = PeriodicForce(0.012, (1, 2), (1.5, 0.5), (0.4, 2.0))
TABLE = TabulatedForce(tuple(np.linspace(-0.02, 0.06, 9)), (0.0, 0.8, -0.5, 1.2, 0.3, -1.0, 0.4, 0.9, -0.2))
INNERS = {
    "stribeck": Stribeck(), "asymmetric": AsymmetricStribeck(Stribeck(20.0, 26.0), Stribeck(15.0, 18.0, delta=1.3)),
    "coulomb-viscous": CoulombViscous(), "gms": GMS(), "lugre": LuGre(static=Stribeck()),
    "dahl": Dahl(sigma_0=2e6), "maxwell-slip": MaxwellSlip(), "bristle": Bristle(N=8, sigma_0=2.5e5, delta_s=1e-5),
}


def passes_record(g=None, seed: int = 0, speeds=(0.5e-3, 2e-3, 5e-3, 10e-3, 20e-3, 40e-3), duration: float = 1.0,
                  noise: float = 0.05) -> tuple[Dataset, Stribeck]:
    """Open-loop constant-velocity passes: +v then -v for each speed, 0.2 s dwells, 1 kHz."""
    static = Stribeck()
    dt = 1e-3
    v = []
    for speed in speeds:
        for sign in (1.0, -1.0):
            v += [0.0] * 200 + [sign * speed] * int(duration / dt)
    v = np.array(v + [0.0] * 200)
    t = np.arange(len(v)) * dt
    x = 0.01 + np.concatenate([[0.0], np.cumsum(v[:-1]) * dt])
    force = stribeck_curve(v, static.F_c, static.F_s, static.v_s, static.delta, static.sigma_2)
    if g is not None:
        force = force + g.force(x)
    force = force + noise * np.random.default_rng(seed).standard_normal(len(t))
    return Dataset(time=t, position=x, force=force, source=f"passes-{seed}"), static


# ---- model and kernels -------------------------------------------------------------------------------------------

def test_spline_interpolates_and_holds_its_end_values():
    x = np.array(TABLE.knots)
    assert np.allclose(TABLE.force(x), TABLE.values, atol=1e-12)
    assert TABLE.force(-1.0) == TABLE.values[0] and TABLE.force(1.0) == TABLE.values[-1]
    # The kernel's scalar evaluation is the vectorised one.
    form, m, block = TABLE.kernel_block()
    probe = np.linspace(-0.03, 0.07, 301)
    scalar = [kernels.position_force_value(block, 0, form, m, float(p)) for p in probe]
    assert np.allclose(scalar, TABLE.force(probe), rtol=0, atol=1e-12)
    form, m, block = COGGING.kernel_block()
    scalar = [kernels.position_force_value(block, 0, form, m, float(p)) for p in probe]
    assert np.allclose(scalar, COGGING.force(probe), rtol=0, atol=1e-12)


@pytest.mark.parametrize("bad, match", [
    (lambda: PeriodicForce(0.0, (1,), (1.0,), (0.0,)), "position_pitch"),
    (lambda: PeriodicForce(0.01, (1, 2), (1.0,), (0.0,)), "one entry per harmonic"),
    (lambda: PeriodicForce(0.01, (0,), (1.0,), (0.0,)), "position_harmonic"),
    (lambda: TabulatedForce((0.0, 0.0), (1.0, 2.0)), "strictly increasing"),
    (lambda: PositionDependent(PositionDependent(GMS(), COGGING), COGGING), "without a position force"),
])
def test_bad_position_forces_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        bad()


def test_composite_kernel_sizes_and_interface():
    model = PositionDependent(GMS(), COGGING, x0=0.02)
    kind, p, st = model.kernel()
    assert friction_sizes(kind, p) == (len(p), len(st)) and st[0] == 0.02
    assert model.MODEL == "gms" and model.static == GMS().static
    assert model.contact_stiffness == GMS().contact_stiffness
    assert np.array_equal(model.steady_state([0.01, -0.01]), GMS().steady_state([0.01, -0.01]))
    with pytest.raises(ValueError, match="not a plain friction kernel"):
        friction_sizes(kind, p[:10] + [float(kind)] + p[11:])


@pytest.mark.parametrize("name", sorted(INNERS))
@pytest.mark.parametrize("g", [COGGING, TABLE], ids=["periodic", "table"])
def test_position_force_adds_to_any_model_along_a_path(name, g):
    """Driven along x(t), the composite is the inner model plus g at the driven position."""
    inner = INNERS[name]
    t = np.linspace(0.0, 2.0, 2001)
    x = 0.01 + 0.02 * np.sin(2 * np.pi * 0.7 * t)
    both = PositionDependent(inner, g).simulate_displacement(t, x, substeps=2)
    alone = inner.simulate_displacement(t, x, substeps=2)
    assert np.allclose(both.force - alone.force, g.force(x), rtol=0, atol=1e-9)


@needs_compiler
@pytest.mark.parametrize("name", ["gms", "lugre", "asymmetric", "bristle"])
@pytest.mark.parametrize("g", [COGGING, TABLE], ids=["periodic", "table"])
def test_backends_agree_in_closed_loop_and_driven(name, g):
    model = at_position(PositionDependent(INNERS[name], g), 0.015)
    plant = AxisPlant(friction=model)
    pid = PIDController.from_bandwidth(plant.mass, 20.0)
    t = np.arange(0.0, 1.0, 1e-3)
    r = 0.015 + 0.03 * np.sin(2 * np.pi * 0.5 * t)
    ref = simulate_closed_loop(plant, pid, r, 1e-3, x0=0.015, backend="python")
    out = simulate_closed_loop(plant, pid, r, 1e-3, x0=0.015, backend="c")
    for signal in ("position", "velocity", "motor_force", "friction"):
        a, b = getattr(out, signal), getattr(ref, signal)
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), signal
    kind, p, st = model.kernel()
    v, h = np.diff(r) / 1e-3, np.full(len(r) - 1, 5e-4)
    compiled = LIB.drive(kind, p, list(st), v, h, 2)
    state = list(st)
    python = [kernels.STEPS[kind](p, state, 0.0, 0.0)]
    for vj in v:
        for _ in range(2):
            f = kernels.STEPS[kind](p, state, float(vj), 5e-4)
        python.append(f)
    assert np.max(np.abs(compiled - np.array(python))) <= 1e-12 * np.max(np.abs(python))


def test_closed_loop_position_is_the_plant_position():
    """With a static inner map the friction is F_ss(v) + g(x) at the plant's own v and x at every sample
    where it moves; at rest (it sticks at the reversals) the force it holds, within F_s around g(x)."""
    model = at_position(PositionDependent(Stribeck(), COGGING), 0.03)
    plant = AxisPlant(friction=model)
    t = np.arange(0.0, 2.0, 1e-3)
    r = 0.03 * np.cos(2 * np.pi * 0.5 * t)
    res = simulate_closed_loop(plant, PIDController.from_bandwidth(plant.mass, 20.0), r, 1e-3, x0=0.03)
    g = COGGING.force(res.position)
    moving = res.velocity != 0.0
    moving[0] = False
    expected = Stribeck().force(res.velocity) + g
    assert np.max(np.abs(res.friction[moving] - expected[moving])) < 1e-9
    rest = np.flatnonzero(~moving)[1:]
    assert rest.size > 10
    assert np.all(np.abs(res.friction[rest] - g[rest]) <= Stribeck().F_s + 1e-9)


def test_model_file_round_trip_and_refusals(tmp_path):
    from ident.modelfile import write_model

    for model in (PositionDependent(GMS(), COGGING), PositionDependent(INNERS["asymmetric"], TABLE)):
        path = tmp_path / "m.json"
        write_model(path, model_to_dict(model, plant={"mass": 20.0}))
        back = read_model(path)
        assert back.model == model and back.name == model.MODEL
        assert back.document["parameters"]["position_knots" if model.position_force is TABLE
                                           else "position_pitch"]["unit"] == "m"
    doc = model_to_dict(PositionDependent(Stribeck(), COGGING))
    del doc["parameters"]["position_phase"]
    with pytest.raises(InputError, match="'position_phase' parameter of model 'position force' is missing"):
        model_from_dict(doc, "m.json")
    values = {**Stribeck().parameters(), **COGGING.parameters(), "position_knots": [0.0, 1.0]}
    with pytest.raises(ValueError, match="either periodic"):
        model_from_parameters("stribeck", values)
    values = {**Stribeck().parameters(), **COGGING.parameters(), "position_harmonic": [1.5, 2]}
    with pytest.raises(ValueError, match="integers"):
        model_from_parameters("stribeck", values)


def test_feedforward_adds_the_position_force():
    model = PositionDependent(GMS(), COGGING)
    t = np.linspace(0.0, 1.0, 1001)
    x, v = 0.02 * t, np.full(1001, 0.02)
    static = friction_feedforward(model, "static", t, x, v)
    assert np.allclose(static - GMS().static.force(v), COGGING.force(x), atol=1e-12)
    dynamic = friction_feedforward(model, "gms", t, x, v)
    assert np.allclose(dynamic - friction_feedforward(GMS(), "gms", t, x, v), COGGING.force(x), atol=1e-9)


# ---- plateaus and the fit ---------------------------------------------------------------------------------------

def test_plateaus_are_not_lost_to_a_position_force():
    data, _ = passes_record(COGGING)
    assert len(find_plateaus(data)) < 12  # the slow plateaus drift with g and are dropped
    assert len(find_plateaus(data, check_force=False)) == 12
    corrected = find_plateaus(data, position_force=COGGING.force)
    assert len(corrected) == 12
    truth = Stribeck().force([p.velocity for p in corrected])
    assert np.max(np.abs([p.force for p in corrected] - truth)) < 0.02


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_periodic_force_recovered_within_its_standard_errors(seed):
    data, _ = passes_record(COGGING, seed=seed)
    fit = fit_position_force(data)
    assert fit.kind == "periodic" and [h.n for h in fit.harmonics] == [1, 2]
    assert abs(fit.pitch - COGGING.pitch) <= 4 * fit.pitch_stderr
    for h, amplitude, phase in zip(fit.harmonics, COGGING.amplitude, COGGING.phase):
        assert abs(h.amplitude - amplitude) <= 4 * h.amplitude_stderr
        assert abs(h.phase - phase) <= 4 * h.phase_stderr
    assert "pitch 11.99" in fit.report() or "pitch 12.00" in fit.report()
    fig = fit.plot()  # g against position and the periodogram, on a new figure or on given axes
    assert len(fig.axes) == 2 and fit.plot(ax=fig.axes) is fig


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_clean_record_reports_no_position_force(seed):
    fit = fit_position_force(passes_record(None, seed=seed)[0])
    assert fit.kind == "none" and not fit.found and "none found" in fit.report()


def test_a_line_not_taken_says_why_and_warns_of_no_pitch():
    """A periodogram line beyond the threshold whose pitch's harmonics are not significant
    (10 nm quantisation alone, no noise): none is taken, the report says why, and no warning
    says that a line's period was taken."""
    from ident.data.realistic import ARTIFACTS, RealisticAxis, realistic_record

    axis = RealisticAxis().without(*(a for a in ARTIFACTS if a != "quantisation"))
    fit = fit_position_force(realistic_record("constant-velocity", axis=axis, seed=3).dataset)
    assert fit.kind == "none" and fit.warnings == ()
    assert float(np.max(fit.power)) > fit.threshold and len(fit.rejected) == 3
    tried, best, needed = fit.rejected
    assert best < needed
    assert (f"not taken: the fit of the harmonics of pitch {1e3 * tried:.4g} mm to every sample of the passes finds "
            f"no harmonic amplitude significant, the largest at {best:.2g} standard errors where {needed:.2g} are "
            "needed" in fit.report())
    assert "warning" not in fit.report()


def test_a_force_of_position_the_periodic_form_misses_is_warned_of(tmp_path, capsys):
    """A period longer than the stroke (no periodic force found): the tables of both directions
    agree on it, so a periodic fit and the default fit warn that the levels may hold it; a clean
    record and the quantised one (its passes' own transients, not a force of position) do not."""
    from ident.data.realistic import ARTIFACTS, RealisticAxis, realistic_record
    from ident.fitting.position import TABLE_HINT

    data, _ = passes_record(PeriodicForce(0.1, (1,), (1.0,), (0.3,)))
    fit = fit_position_force(data, kind="periodic")
    chi, needed, scale = fit.table_test
    assert fit.kind == "none" and chi > needed and scale >= 1.0
    warning = fit.warnings[-1]
    assert warning.startswith("a position force the periodic form does not find is in the passes")
    assert warning.endswith(TABLE_HINT) and "standard errors do not include it" in warning
    assert f"chi-square {chi:.3g} with 39 degrees of freedom against {needed:.3g}" in warning
    assert fit.to_dict()["table_chi_square"] == chi and "tables of the two directions agree" not in fit.report()
    assert fit_static(data, compare=False).summary.warnings[-1] == warning
    csv = tmp_path / "slow.csv"
    np.savetxt(csv, np.column_stack([data.time, data.position, data.force]), delimiter=",",
               header="time,position,force", comments="")
    assert main(["fit-static", str(csv), "--position-force", "periodic", "--out", str(tmp_path / "s.json")]) == 0
    assert "fit it as a table (--position-force table) or record longer passes" in capsys.readouterr().out
    axis = RealisticAxis().without(*(a for a in ARTIFACTS if a != "quantisation"))
    for record in (passes_record(None)[0], realistic_record("constant-velocity", axis=axis, seed=3).dataset):
        clean = fit_position_force(record, kind="periodic")
        assert clean.table_test[0] < clean.table_test[1] and not any(w.endswith(TABLE_HINT) for w in clean.warnings)
    assert "nor do tables of the two directions agree on a force of position" in clean.report()


def test_tabulated_force_recovered():
    smooth = TabulatedForce(tuple(np.linspace(0.0, 0.08, 7)), (0.0, 1.0, 0.5, -0.8, -0.2, 0.6, 0.0))
    data, _ = passes_record(smooth)
    fit = fit_position_force(data, kind="table", knots=30)
    x = np.linspace(np.min(data.position) + 0.005, np.max(data.position) - 0.005, 400)
    err = fit.force.force(x) - (smooth.force(x) - np.mean(smooth.force(x)))
    assert fit.kind == "table" and np.sqrt(np.mean((err - err.mean()) ** 2)) < 0.05
    assert np.all(fit.values_stderr > 0) and np.all(fit.values_stderr < 0.1)


def test_fit_static_with_the_position_force_writes_one_model_file():
    data, static = passes_record(COGGING)
    plain = fit_static(data, compare=False)
    joint = fit_static(data, compare=False, position_force="auto")
    assert len(joint.plateaus) == 12 > len(plain.plateaus)
    for name in ("F_c", "F_s"):
        assert abs(joint.values()[name] - getattr(static, name)) < 0.01
    doc = joint.to_dict()
    assert doc["fit"]["position_force"]["kind"] == "periodic" and doc["parameters"]["position_pitch"]["stderr"] > 0
    model = model_from_dict(doc).model
    assert isinstance(model, PositionDependent) and model.position_force.harmonics == (1, 2)
    assert "position force: periodic" in joint.report()


def test_too_short_records_are_refused_in_one_line(tmp_path):
    data, _ = passes_record(COGGING, speeds=(0.5e-3, 1e-3))
    with pytest.raises(InputError, match="less than one pitch"):
        fit_position_force(data, kind="periodic", pitch=0.024)
    with pytest.raises(InputError, match="too short to find the pitch"):
        fit_position_force(data, kind="periodic")
    csv = tmp_path / "short.csv"
    csv.write_text("time,position,force\n" + "\n".join(f"{t!r},{x!r},{f!r}" for t, x, f in
                                                       zip(data.time, data.position, data.force)) + "\n")
    assert main(["fit-static", str(csv), "--position-force", "periodic", "--out", str(tmp_path / "s.json")]) == 2
    assert not (tmp_path / "s.json").exists()


def test_realistic_axis_cogging_amplitude_and_pitch():
    """Another simulator (current-loop lag, late position, drift, quantisation): within 0.5 % of the truth."""
    from ident.data.realistic import RealisticAxis, realistic_record

    axis = RealisticAxis()
    fit = fit_position_force(realistic_record("constant-velocity", axis, seed=3).dataset)
    assert [h.n for h in fit.harmonics] == [1, 2]
    (a1, p1, _), (a2, _, _) = axis.cogging
    assert math.isclose(fit.pitch, p1, rel_tol=0.005)
    assert math.isclose(fit.harmonics[0].amplitude, a1, rel_tol=0.01)
    assert math.isclose(fit.harmonics[1].amplitude, a2, rel_tol=0.02)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_plateau_fit_without_the_position_force_warns_when_the_record_holds_one(seed, tmp_path, capsys):
    """The default fit (no g) finds the cogging its plateau means keep and says how to fit it; a clean record
    gets no such warning."""
    data, _ = passes_record(COGGING, seed=seed)
    last = fit_static(data, compare=False).summary.warnings[-1]
    assert "position-periodic force (pitch 12" in last and "standard errors do not cover it" in last
    assert not any("position-periodic" in w for w in fit_static(passes_record(None, seed=seed)[0],
                                                                 compare=False).summary.warnings)
    assert not any("position-periodic" in w for w in fit_static(data, compare=False,
                                                                 position_force="auto").summary.warnings)
    csv = tmp_path / "cogged.csv"
    np.savetxt(csv, np.column_stack([data.time, data.position, data.force]), delimiter=",",
               header="time,position,force", comments="")
    assert main(["fit-static", str(csv), "--out", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "fit it with --position-force auto" in out and "position_force" not in out


def test_static_position_fit_figure_draws_g_under_the_maps_or_alone_into_an_axes():
    from ident.plotting import new_figure

    data, _ = passes_record(COGGING)
    joint = fit_static(data, compare=False, position_force="auto")
    fig = joint.plot()
    assert len(fig.axes) == 5  # both maps with their residuals, g(x) across the bottom
    assert fig.axes[-1].get_ylabel() == "g(x) [N]" and fig.axes[-1].get_xlabel() == "position [mm]"
    fig2, axes = new_figure(1, 2)
    assert joint.plot(ax=axes[0, 0]) is fig2 and joint.plot(ax=[axes[0, 1]]) is fig2
    ax = axes[0, 0]
    assert ax.get_xlabel() == "position [mm]" and ax.get_ylabel() == "g(x) [N]"
    assert ax.get_title().startswith("position force: periodic, pitch 12")
    points, fitted = ax.get_lines()
    assert np.allclose(points.get_xdata(), 1e3 * joint.position.x)
    assert np.allclose(fitted.get_ydata(), joint.position.force_function(fitted.get_xdata() * 1e-3))
    with pytest.raises(InputError, match="draws one panel .the position force"):
        joint.plot(ax=axes)
    # a record without a position force: the pass-demeaned points about g = 0, titled so
    plain = fit_static(passes_record(None)[0], compare=False, position_force="auto")
    fig3, axes3 = new_figure()
    plain.plot(ax=axes3[0, 0])
    assert axes3[0, 0].get_title() == "position force: none found"
    assert len(plain.plot().axes) == 4  # no g panel under the maps


def test_position_force_panel_of_a_rotary_axis_names_rotary_units():
    from ident.fitting.position import PositionForceFit
    from ident.fitting.static.plots import plot_position_force
    from ident.plotting import new_figure
    from ident.units import ROTARY

    x = np.linspace(0.0, 0.024, 200)
    fig, axes = new_figure()
    plot_position_force(PositionForceFit("periodic", COGGING, pitch=0.012, x=x, residual=0 * x), axes[0, 0], ROTARY)
    assert axes[0, 0].get_xlabel() == "position [mrad]" and axes[0, 0].get_ylabel() == "g(x) [N m]"
    assert "pitch 12 mrad" in axes[0, 0].get_title()


def test_a_table_position_force_writes_its_model_file_on_the_shipped_record(tmp_path, capsys):
    """A table has no periodogram: its threshold is null in the file, and its figure says so."""
    import json
    from pathlib import Path

    from ident.fitting.position import PositionForceFit

    record = Path(__file__).resolve().parents[1] / "data" / "constant_velocity.csv"
    out = tmp_path / "table.json"
    assert main(["fit-static", str(record), "--position-force", "table", "--model", "coulomb-viscous",
                 "--out", str(out)]) == 0
    doc = json.loads(out.read_text())  # strict JSON: no NaN
    section = doc["fit"]["position_force"]
    assert section["kind"] == "table" and section["threshold"] is None and section["peak_power"] is None
    assert section["n_knots"] == 40 and len(doc["parameters"]["position_table"]["value"]) == 40
    assert isinstance(read_model(out).model, PositionDependent)
    assert "error" not in capsys.readouterr().err
    table = fit_position_force(passes_record(TABLE)[0], kind="table", knots=12)
    fig = table.plot()
    assert not fig.axes[1].axison and "no periodogram" in fig.axes[1].texts[0].get_text()
    assert PositionForceFit("none", None).to_dict()["residual_rms"] is None
