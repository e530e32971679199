"""Replay of the EMPS benchmark's measured closed loop against the published figures, and loop-file errors.

Published figures (Janot, Gautier, Brunot, "Data Set and Reference Models of EMPS", 2019,
section 3.5: the benchmark's Simulation_EMPS.m / Simulation_EMPS_Validation.m with the IDIM-LS
estimates): relative errors of position / velocity / acceleration / force.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.errors import InputError
from ident.modelfile import model_to_dict, write_model
from ident.models import LuGre
from ident.models.static import CoulombViscous
from ident.validation.replay import replay

EMPS = Path(__file__).resolve().parents[1] / "data" / "emps"
PUBLISHED = {
    "DATA_EMPS": {"position": 0.013752, "velocity": 0.22911, "acceleration": 8.6036, "force": 5.848},
    "DATA_EMPS_PULSES": {"position": 0.0080248, "velocity": 0.47888, "acceleration": 19.8152, "force": 8.9409},
}
IDIM_LS = {"F_c": (20.3935, "N"), "sigma_2": (203.5034, "N s/m"), "mass": (95.1089, "kg"), "offset": (-3.1648, "N")}

pytestmark = pytest.mark.skipif(not (EMPS / "DATA_EMPS_PULSES.mat").exists(), reason="EMPS data not shipped")


_CACHE: dict = {}


def _replay(record: str, model: Path, loop: str | Path = "loop.json", substeps: int | None = 10):
    """``loop``: a shipped loop file's name, or a path."""
    key = (record, str(loop), substeps)
    if key not in _CACHE:
        path = loop if isinstance(loop, Path) else EMPS / loop
        _CACHE[key] = replay(EMPS / f"{record}.mat", model, path, substeps=substeps)
    return _CACHE[key]


@pytest.fixture(scope="module")
def exact(tmp_path_factory) -> Path:
    """The benchmark's loop with the default (exact) plant step instead of the published integrator."""
    doc = json.loads((EMPS / "loop.json").read_text())
    doc.pop("integrator")
    path = tmp_path_factory.mktemp("loops") / "exact.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "idim.json"
    doc = {"format": "ident-model", "version": 1, "model": "coulomb-viscous",
           "parameters": {k: {"value": v, "unit": u} for k, (v, u) in IDIM_LS.items()}, "fit": {}}
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("record", sorted(PUBLISHED))
def test_published_integrator_reproduces_all_eight_published_figures(record, model):
    """The benchmark's loop file names the published simulation's plant step (fifth-order
    Dormand-Prince at tec/10, sign(0) = 0, the acceleration the plant's derivative at the sample
    instant, where the simulated axis chatters about zero velocity): all four figures of each
    record within 2 %."""
    result = _replay(record, model, substeps=None)
    assert result.integrator == "dormand-prince" and result.substeps == 10
    for name, value in PUBLISHED[record].items():
        assert result.relative_error_pct[name] == pytest.approx(value, rel=0.02), name


@pytest.mark.parametrize("record", sorted(PUBLISHED))
def test_replay_reproduces_the_published_relative_errors(record, model, exact):
    """Exact plant step: position, velocity and force within 2 % of the published figures. The acceleration is
    the plant's own at the sample instants; where the simulated axis sticks (about 75 samples)
    the published Simulink run chatters between the two signs of sign(dq) (our axis is at rest there, its friction
    holding the force: a = 0),
    which the published figure includes: within 6 % on DATA_EMPS, 2 % on the pulses record."""
    result = _replay(record, model, exact)
    for name, value in PUBLISHED[record].items():
        tol = 0.06 if (name == "acceleration" and record == "DATA_EMPS") else 0.02
        assert result.relative_error_pct[name] == pytest.approx(value, rel=tol), name


def test_replay_does_not_move_when_the_plant_step_is_refined(model, exact):
    """Step study: the exact stick-slip step gives the same errors at 1, 2, 4 and 8 sub-steps."""
    errs = [_replay("DATA_EMPS", model, exact, substeps=s).relative_error_pct for s in (1, 2, 4, 8)]
    for e in errs[1:]:
        for name in e:
            assert e[name] == pytest.approx(errs[0][name], rel=2e-3), name


def test_hardware_loop_replays_closer_than_the_published_loop(model):
    """Without the unit delay the benchmark's simulation adds (and on the record's own grid), the
    simulated position follows the measurement about 10 times closer."""
    bench = _replay("DATA_EMPS_PULSES", model, substeps=None).relative_error_pct
    hard = _replay("DATA_EMPS_PULSES", model, "loop_hardware.json").relative_error_pct
    assert hard["position"] < bench["position"] / 3
    assert hard["force"] < bench["force"]


def test_backends_agree_on_a_replay(model, exact):
    fast = _replay("DATA_EMPS", model, exact, substeps=2)
    ref = replay(EMPS / "DATA_EMPS.mat", model, exact, substeps=2, backend="python")
    for name in fast.simulated:
        np.testing.assert_allclose(fast.simulated[name], ref.simulated[name], rtol=1e-12, atol=1e-12 * np.abs(
            ref.simulated[name]).max())


def test_cli_writes_metrics(model, exact, tmp_path, capsys):
    out, plot = tmp_path / "run", tmp_path / "figure.svg"
    code = main(["replay", str(EMPS / "DATA_EMPS_PULSES.mat"), "--model", str(model), "--loop",
                 str(exact), "--out", str(out), "--plot", str(plot)])
    assert code == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["relative_error_pct"]) == {"position", "velocity", "acceleration", "force"}
    assert metrics["relative_error_pct"]["force"] == pytest.approx(8.9409, rel=0.02)
    assert (out / "replay.png").read_bytes().startswith(b"\x89PNG")
    # --plot writes the same figure too, in the format of its ending.
    assert plot.read_text().count("<svg") == 1 and f"wrote {plot}" in capsys.readouterr().out


def test_an_integrator_given_stands_in_for_the_loop_files(model, exact, tmp_path, capsys):
    # --integrator exact on the shipped loop (which names dormand-prince) is the loop file without its
    # integrator; a model with a state needs it there, and the refusal without it says so.
    given = replay(EMPS / "DATA_EMPS_PULSES.mat", model, EMPS / "loop.json", integrator="exact")
    alone = _replay("DATA_EMPS_PULSES", model, exact)
    assert given.integrator == "exact" and given.substeps == alone.substeps == 10
    for name in alone.simulated:
        assert np.array_equal(given.simulated[name], alone.simulated[name]), name
    lugre = tmp_path / "lugre.json"
    write_model(lugre, model_to_dict(LuGre(static=CoulombViscous(20.39, 203.5)), plant={"mass": 95.11}))
    words = ["replay", str(EMPS / "DATA_EMPS_PULSES.mat"), "--model", str(lugre), "--loop", str(EMPS / "loop.json"),
             "--out", str(tmp_path / "run")]
    assert main(words) == 2
    assert "(--integrator exact)" in capsys.readouterr().err
    assert main([*words, "--integrator", "exact"]) == 0
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["integrator"] == "exact"
    assert main([*words, "--integrator", "rk5"]) == 2
    assert "--integrator rk5: expected one of exact, euler, heun" in capsys.readouterr().err


@pytest.mark.parametrize("words, message", [
    (["--plot", "{out}/replay.png"], "--plot {out}/replay.png: is the same file as --out replay.png {out}/replay.png"),
    (["--plot", "{out}.txt"], "--plot {out}.txt: expected a file name ending in .png, .svg or .pdf"),
    (["--figure", "x.png"], "unrecognized arguments: --figure x.png"),
])
def test_cli_refuses_a_bad_plot_in_one_line_before_the_replay(words, message, model, exact, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["replay", str(EMPS / "DATA_EMPS.mat"), "--model", str(model), "--loop", str(exact),
                 "--out", str(out), *(w.format(out=out) for w in words)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err == [f"ident replay: error: {message.format(out=out)}"] and not out.exists()


def _loop(tmp_path, **changes) -> Path:
    doc = json.loads((EMPS / "loop.json").read_text())
    for key, value in changes.items():
        if value is None:
            doc.pop(key)
        else:
            doc[key] = value
    path = tmp_path / "loop.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("changes, message", [
    ({"controller": {"name": "emps", "gains": {"kp": 160.18}}}, "the 'kv' gain of controller 'emps' is missing"),
    ({"controller": {"name": "lqr", "gains": {}}}, "unknown controller 'lqr'"),
    ({"columns": {"time": "t", "reference": "q_ref", "position": "qm", "command": "vir"}}, "no column 'q_ref'"),
    ({"delay": {"value": 30000, "unit": "samples"}}, "not shorter than the record"),
    ({"integrator": {"method": "ode99", "steps": 10}}, "'integrator' must be"),
])
def test_bad_loop_files_give_one_line(changes, message, model, tmp_path, capsys):
    loop = _loop(tmp_path, **changes)
    with pytest.raises(InputError, match=message):
        replay(EMPS / "DATA_EMPS.mat", model, loop)
    code = main(["replay", str(EMPS / "DATA_EMPS.mat"), "--model", str(model), "--loop", str(loop),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_closed_loop_fit_lowers_the_replayed_force_error(tmp_path, capsys):
    """Output error from the IDIM-LS start: the fitted direction-dependent map replays DATA_EMPS closer
    than the start does (the IDIM-LS fit minimises another error), and the pulses record too."""
    from ident.fitting.closed_loop import fit_closed_loop

    fit = fit_closed_loop(EMPS / "DATA_EMPS.mat", EMPS / "loop_hardware.json", models=("direction-dependent",),
                          validate_on=EMPS / "DATA_EMPS_PULSES.mat")
    start = fit.start
    assert start["mass"] == pytest.approx(95.1089, rel=0.01)  # the IDIM-LS start is the published estimate
    path = tmp_path / "start.json"
    path.write_text(json.dumps({"format": "ident-model", "version": 1, "model": "coulomb-viscous", "fit": {},
                                "parameters": {k: {"value": v} for k, v in start.items()}}))
    at_start = replay(EMPS / "DATA_EMPS.mat", path, EMPS / "loop_hardware.json", substeps=5)
    best = fit.best
    assert best.relative_error_pct < at_start.relative_error_pct["force"] - 0.01
    on_pulses = replay(EMPS / "DATA_EMPS_PULSES.mat", path, EMPS / "loop_hardware.json", substeps=5)
    assert best.validation_pct < on_pulses.relative_error_pct["force"]
    se = best.stderr
    assert all(se[name] is not None and 0 < se[name] < 0.05 * abs(best.values[name])
               for name in ("mass", "F_c_pos", "F_c_neg", "sigma_2_pos", "sigma_2_neg"))
    doc = fit.to_dict()
    assert doc["parameters"]["mass"]["stderr"] == se["mass"] and "sigma_2_neg" in doc["parameters"]
    # every printed parameter names its unit and its meaning; the offset is shown as held at 0
    rows = {line.split()[0]: " ".join(line.split()[4:]) for line in fit.report().splitlines() if "+/-" in line}
    assert rows["mass"] == "kg moving mass of the axis" and rows["F_c_pos"].startswith("N Coulomb friction")
    assert rows["sigma_2_neg"] == "N s/m viscous friction coefficient"
    assert "  offset                  0 (held)     N      not identifiable" in fit.report()
    assert doc["parameters"]["offset"]["fixed"] is True and doc["fit"]["rmse"] > 0 and doc["fit"]["warnings"] == []
    assert 0 < doc["fit"]["effective_samples"] < doc["fit"]["n_samples"]


def test_column_and_force_gain_stand_in_for_the_loop_files_in_replay_and_the_closed_loop_fit(tmp_path, capsys):
    """--column KEY=HEADER and --force-gain G replace the loop file's column and drive gain: the same
    ones give the same numbers, another gain other numbers; a key the loop has not, a unit suffix, a
    column the record has not and --mass under --closed-loop are refused in one line."""
    model = tmp_path / "m.json"
    write_model(model, model_to_dict(CoulombViscous(F_c=20.4, sigma_2=212.0),
                                     plant={"mass": 95.1, "offset": -3.1}))
    record, loop = str(EMPS / "DATA_EMPS_PULSES.mat"), str(EMPS / "loop.json")

    def force_error(*options: str) -> float:
        out = tmp_path / f"r{len(list(tmp_path.iterdir()))}"
        assert main(["replay", record, "--model", str(model), "--loop", loop, "--out", str(out), *options]) == 0
        return json.loads((out / "metrics.json").read_text())["relative_error_pct"]["force"]

    plain = force_error()
    assert force_error("--column", "command=vir", "--column", "position=qm", "--force-gain", "35.15065188") == plain
    assert force_error("--force-gain", "30") != plain
    # the same record with other column names: found through --column alone, the same numbers
    from scipy.io import loadmat

    mat = loadmat(record)
    renamed = tmp_path / "renamed.csv"
    columns = np.column_stack([np.ravel(mat[name]) for name in ("t", "qg", "qm", "vir", "pulses_N")])
    renamed.write_text("time_s,ref,pos,cmd,pulses_N\n"
                       + "\n".join(",".join(map(repr, row)) for row in columns.tolist()) + "\n")
    mat_record, record = record, str(renamed)
    assert force_error("--column", "time=time_s", "--column", "reference=ref", "--column", "position=pos",
                       "--column", "command=cmd") == plain
    record = mat_record
    capsys.readouterr()
    for options, said in ((["--column", "force=vir"], "not a record column of a loop file"),
                          (["--column", "position=qm:mm"], "read in its own units"),
                          (["--column", "position=nope"], "'nope'"),
                          (["--force-gain", "-1"],
                           "--force-gain must be a positive number [N/V; N m/V on a rotary axis]")):
        code = main(["replay", record, "--model", str(model), "--loop", loop, "--out", str(tmp_path / "x"),
                     *options])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and said in err[0], (options, err)
    code = main(["fit-static", str(EMPS / "DATA_EMPS.mat"), "--closed-loop", loop, "--mass", "95",
                 "--out", str(tmp_path / "m2.json")])
    assert code == 2 and "--mass does not apply with --closed-loop" in capsys.readouterr().err


def test_closed_loop_standard_errors_cover_the_truth_under_coloured_noise(tmp_path):
    """Records simulated in the EMPS hardware loop (the first 6,300 samples of the DATA_EMPS reference,
    one reversal) from a known symmetric model, with AR(1) noise (pole 0.95, 2 N RMS) on the logged
    force: over 8 seeds the fitted parameters lie within 3 standard errors of the truth in at least
    90 % of (seed, parameter) cases (the white-residual ``s^2 (J^T J)^-1`` covers it in about 1 case in
    4 here), and the errors are not inflated beyond use (RMS of the z-scores above 0.4)."""
    import math

    from scipy.io import loadmat

    from ident.data.loop import LoopRecord, read_loop, simulate_record
    from ident.fitting.closed_loop import fit_closed_loop
    from ident.models.plant import AxisPlant
    from ident.models.static import CoulombViscous

    truth = {"mass": 95.0, "F_c": 20.0, "sigma_2": 200.0, "offset": -3.0}
    n = 6300
    mat = loadmat(EMPS / "DATA_EMPS.mat")
    t, qg = mat["t"].ravel()[:n], mat["qg"].ravel()[:n]
    doc = json.loads((EMPS / "loop_hardware.json").read_text())
    doc["sample_grid"] = {"step_of_samples": [0, n - 1]}
    loop = tmp_path / "loop.json"
    loop.write_text(json.dumps(doc))
    spec = read_loop(loop)
    zeros = np.zeros(n)
    rec = LoopRecord(t=t, reference=qg, position=np.full(n, qg[0]), command=zeros, sample_time=(t[-1] - t[0]) / (n - 1),
                     disturbance=zeros, disturbance_held=zeros, source="synthetic")
    plant = AxisPlant(mass=truth["mass"], damping=0.0, friction=CoulombViscous(truth["F_c"], truth["sigma_2"]),
                      force_limit=math.inf)
    sim = simulate_record(rec, spec, plant, truth["offset"], 5)
    from scipy.signal import lfilter

    z = []
    for seed in range(8):
        e = np.random.default_rng(seed).normal(size=n) * 2.0 * math.sqrt(1 - 0.95**2)
        noise = lfilter([1.0], [1.0, -0.95], e)
        path = tmp_path / f"record_{seed}.csv"
        np.savetxt(path, np.c_[t, qg, sim.position, sim.command + noise / spec.drive_gain], delimiter=",",
                   header="t,qg,qm,vir", comments="")
        best = fit_closed_loop(path, loop, models=("symmetric",)).best
        z += [(best.values[k] - v) / best.stderr[k] for k, v in truth.items()]
        if seed < 2:
            # All candidates: on residuals correlated over ~39 samples the richer maps' better fit
            # is counted on the effective samples, so the true symmetric map is chosen (counted as
            # white samples, the 9-parameter map was, with levels 20 standard errors off).
            assert fit_closed_loop(path, loop).chosen == "symmetric"
    z_arr = np.abs(np.array(z))
    assert np.mean(z_arr < 3.0) >= 0.9, z
    assert math.sqrt(float(np.mean(z_arr**2))) > 0.4, z


def test_runge_kutta_plant_step_skips_no_physics_away_from_zero_velocity():
    """The Dormand-Prince loop takes the closed form where the velocity cannot reach zero within a
    sample (a map with one level per direction); the stage-by-stage path everywhere (a Stribeck
    level above it by 1e-9 N) gives the same trajectory to 1e-9 of the stroke; and a map with a
    state is refused."""
    from ident.control.emps import EMPSController
    from ident.models import CoulombViscous, LuGre
    from ident.models.plant import AxisPlant
    from ident.models.static import AsymmetricStribeck, Stribeck
    from ident.simulation.replay import LoopProperties, simulate_loop

    t = np.arange(3000) * 1e-3
    r = 0.02 * np.sin(2 * np.pi * t)  # two reversals
    loop = LoopProperties(35.15, 10.0, 1)
    fast = simulate_loop(AxisPlant(mass=95.0, friction=CoulombViscous(20.0, 200.0)), EMPSController(), r, 1e-3, loop,
                         substeps=10, integrator="dormand-prince")
    side = Stribeck(20.0, 20.0 + 1e-9, 1e-2, 1.0, 200.0)
    stages = simulate_loop(AxisPlant(mass=95.0, friction=AsymmetricStribeck(side, side)), EMPSController(), r, 1e-3,
                           loop, substeps=10, integrator="dormand-prince")
    np.testing.assert_allclose(fast.position, stages.position, rtol=0, atol=1e-9 * 0.04)
    exact = simulate_loop(AxisPlant(mass=95.0, friction=CoulombViscous(20.0, 200.0)), EMPSController(), r, 1e-3, loop)
    assert np.max(np.abs(fast.position - exact.position)) < 1e-6  # the sticking differs, the motion does not
    with pytest.raises(ValueError, match="needs a static friction map"):
        simulate_loop(AxisPlant(mass=95.0, friction=LuGre()), EMPSController(), r, 1e-3, loop, integrator="rk4")


def _rotary(model: Path, exact: Path, tmp_path: Path) -> tuple[Path, Path]:
    """The model file and the loop file as a joint's: the same numbers in N m and kg m^2, a drive gain in N m/V."""
    from ident.modelfile import document_on_axis

    path = tmp_path / "idim_rot.json"
    path.write_text(json.dumps(document_on_axis(json.loads(model.read_text()), "rotary")))
    doc = json.loads(exact.read_text())
    doc["drive_gain"]["unit"] = "N m/V"
    loop = tmp_path / "exact_rot.json"
    loop.write_text(json.dumps(doc))
    return path, loop


def test_replay_refuses_a_model_of_the_other_axis_kind(model, exact, tmp_path, capsys):
    """The record's kind is its loop file's (a drive gain in N m/V: a joint); a model of the other kind, one line."""
    rotary_model, rotary_loop = _rotary(model, exact, tmp_path)
    record = EMPS / "DATA_EMPS.mat"
    cases = [(rotary_model, exact, f"{rotary_model} is a model of a rotary axis (rad, N m) but {record} is a record "
                                   f"of a linear axis (m, N)"),
             (model, rotary_loop, f"{model} is a model of a linear axis (m, N) but {record} is a record of a rotary "
                                  f"axis (rad, N m)")]
    for model_file, loop, message in cases:
        with pytest.raises(InputError) as caught:
            replay(record, model_file, loop)
        assert str(caught.value) == message
        out = tmp_path / "out"
        assert main(["replay", str(record), "--model", str(model_file), "--loop", str(loop), "--out", str(out)]) == 2
        assert capsys.readouterr().err.strip().splitlines() == [f"ident replay: error: {message}"]
        assert not out.exists()


def test_a_gain_given_with_rotary_replays_a_joint_on_a_linear_loop_file(model, exact, tmp_path):
    """--rotary with --force-gain G: the loop file's own gain (in N/V) no longer names the axis kind,
    so a joint's model replays on it; the numbers are those of the joint's loop file."""
    path, rotary_loop = _rotary(model, exact, tmp_path)
    gain = json.loads(exact.read_text())["drive_gain"]["value"]
    joint = replay(EMPS / "DATA_EMPS.mat", path, rotary_loop, substeps=10)
    given = replay(EMPS / "DATA_EMPS.mat", path, exact, substeps=10, force_gain=gain, axis="rotary")
    assert given.axis == "rotary" and given.relative_error_pct == joint.relative_error_pct
    with pytest.raises(InputError, match="gain of a linear axis"):
        replay(EMPS / "DATA_EMPS.mat", path, exact, substeps=10, axis="rotary")


def test_replay_of_a_joints_model_names_rotary_units(model, exact, tmp_path):
    """A model file of a rotary axis on a joint's loop: the same figures, its signals in rad, rad/s, rad/s^2 and N m."""
    path, rotary_loop = _rotary(model, exact, tmp_path)
    lin = _replay("DATA_EMPS", model, exact)
    rot = replay(EMPS / "DATA_EMPS.mat", path, rotary_loop, substeps=10)
    assert rot.relative_error_pct == lin.relative_error_pct and rot.axis == "rotary" and lin.axis == "linear"
    text = rot.report()
    assert "axis: rotary" in text and "position [rad]" in text and "torque [N m]" in text
    assert "[m]" not in lin.report() and "axis" not in lin.report()
    doc = rot.to_dict()
    assert doc["axis_kind"] == "rotary" and doc["units"]["velocity"] == "rad/s" and "axis_kind" not in lin.to_dict()
    fig = rot.plot()
    assert [a.get_ylabel() for a in fig.axes] == ["position [rad]", "velocity [rad/s]", "acceleration [rad/s^2]",
                                                 "torque [N m]"]


@pytest.mark.parametrize("where, unit", [("drive_gain", "kN/V"), ("kv", "mV s/um"), ("kp", "1/ms")])
def test_a_loop_file_in_other_units_is_refused_in_one_line(where: str, unit: str) -> None:
    # The values are read in N per command unit and in each gain's unit whatever the file says:
    # a drive gain in kN/V would be read a thousand times too weak.
    from ident.data.loop import loop_from_dict

    document = json.loads((Path(__file__).resolve().parents[1] / "data" / "emps" / "loop.json").read_text())
    entry = document["drive_gain"] if where == "drive_gain" else document["controller"]["gains"][where]
    entry["unit"] = unit
    key = "drive_gain" if where == "drive_gain" else f"controller.gains.{where}"
    with pytest.raises(InputError, match=f"loop.json: {key!r} says {unit!r}; a loop file holds it in "):
        loop_from_dict(document, "loop.json")
    for spelt in ({"drive_gain": "N*m/V", "kv": "V*s/m", "kp": "1/s"}[where],  # other spellings, a joint's force
                  {"drive_gain": "N / V", "kv": "V s / m", "kp": "1 / s"}[where]):
        entry["unit"] = spelt
        loop_from_dict(document, "loop.json")
    if where == "drive_gain":  # a force alone is no drive gain
        entry["unit"] = "N"
        with pytest.raises(InputError, match="'drive_gain' says 'N'; its unit is a force per command unit"):
            loop_from_dict(document, "loop.json")


def test_a_joints_drive_gain_spelt_with_a_product_sign_makes_its_loop_file_a_joints() -> None:
    # N*m/V is the unit check's N m/V: the loop file's axis kind reads it so too.
    from ident.data.loop import loop_axis, loop_from_dict

    document = json.loads((Path(__file__).resolve().parents[1] / "data" / "emps" / "loop.json").read_text())
    for spelt in ("N*m/V", "N m / V", "N\u00b7m/V"):
        document["drive_gain"]["unit"] = spelt
        assert loop_axis(loop_from_dict(document, "loop.json")) == "rotary", spelt
