"""Cascade and EMPS controllers and the loop kernel: both backends, analytic checks, the registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ident.control import CONTROL_STEPS, CascadeController, EMPSController, registry
from ident.kernels import native
from ident.kernels.layout import CONTROLLER
from ident.models import GMS, CoulombViscous, LuGre
from ident.models.plant import AxisPlant
from ident.simulation.engine import simulate_closed_loop, static_exact_step
from ident.simulation.replay import LoopProperties, simulate_loop

needs_c = pytest.mark.skipif(native.load() is None, reason="no C compiler")
T = np.arange(0, 0.6, 5e-4)
REF = 2e-3 * np.sin(2 * np.pi * 2.0 * T)


@needs_c
@pytest.mark.parametrize("controller", [CascadeController.from_bandwidth(20.0, 20.0), EMPSController(200.0, 3e3)],
                         ids=["cascade", "emps"])
def test_new_controllers_agree_between_backends(controller):
    plant = AxisPlant(friction=GMS())
    ref = simulate_closed_loop(plant, controller, REF, 5e-4, backend="python")
    fast = simulate_closed_loop(plant, controller, REF, 5e-4, backend="c")
    np.testing.assert_allclose(fast.position, ref.position, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(fast.motor_force, ref.motor_force, rtol=1e-12, atol=1e-9)


@needs_c
@pytest.mark.parametrize("friction", [GMS(), LuGre(), CoulombViscous(20.0, 50.0)], ids=["gms", "lugre", "static"])
def test_loop_kernel_agrees_between_backends(friction):
    """Drive gain, saturation that bites, a 3.5-sample delay, a 3-tap FIR and pulses after the saturation."""
    plant = AxisPlant(friction=friction)
    loop = LoopProperties(drive_gain=4.0, saturation=20.0, delay=3.5, measurement_filter=(0.5, 0.3, 0.2))
    ctrl = CascadeController.from_bandwidth(20.0 / 4.0, 10.0, u_max=math.inf)
    pulses = 30.0 * ((T > 0.2) & (T < 0.25))
    runs = [simulate_loop(plant, ctrl, REF, 5e-4, loop, substeps=4, added_force=pulses, offset=-3.0, backend=b)
            for b in ("python", "c")]
    assert np.abs(runs[0].command).max() == 20.0
    for name in ("position", "velocity", "command", "force", "friction"):
        a, b = getattr(runs[0], name), getattr(runs[1], name)
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * np.abs(a).max(), err_msg=name)


def test_delay_holds_the_command_back():
    """An EMPS law on a static map: with a delay of d samples the command sequence is the
    undelayed one of a loop whose plant saw it d samples late; the first d commands are 0."""
    plant = AxisPlant(mass=1.0, friction=CoulombViscous(0.0, 0.0))
    res = simulate_loop(plant, EMPSController(10.0, 1.0), np.ones(50), 1e-3, LoopProperties(delay=4))
    assert res.command[:4].tolist() == [0.0] * 4
    assert res.command[4] == pytest.approx(10.0)  # kp kv (1 - 0), no derivative kick on the first sample


def test_a_fraction_of_a_sample_delay_needs_whole_substeps():
    plant = AxisPlant(mass=1.0, friction=CoulombViscous(0.0, 0.0))
    with pytest.raises(ValueError, match="'substeps' parameter \\(3\\) must make the fraction"):
        simulate_loop(plant, EMPSController(10.0, 1.0), np.ones(50), 1e-3, LoopProperties(delay=0.5), substeps=3)
    # A half-sample delay on a free mass: the first command acts for half the first sample only.
    res = simulate_loop(plant, EMPSController(10.0, 1.0), np.ones(3), 1e-3, LoopProperties(delay=0.5), substeps=2)
    assert res.velocity[1] == pytest.approx(10.0 * 0.5e-3, rel=1e-12)


def test_exact_static_step_against_the_closed_form():
    """Coulomb-viscous from 1 m/s with no force: v(t) = (1 + F/c) e^{-c t / m} - F/c until it stops."""
    p = [2.0, 2.0, 1.0, 1.0, 3.0] * 2  # F_c 2 N, sigma_2 3 N s/m, m = 1 kg
    x, v = static_exact_step(p, 0.0, 1.0, 0.0, 1.0, 0.0, 0.1)
    v_true = (1.0 + 2.0 / 3.0) * math.exp(-0.3) - 2.0 / 3.0
    x_true = (1.0 + 2.0 / 3.0) * (1.0 - math.exp(-0.3)) / 3.0 - 2.0 / 3.0 * 0.1
    assert v == pytest.approx(v_true, rel=1e-13) and x == pytest.approx(x_true, rel=1e-12)
    v_inf = (1.9 - 2.0) / 3.0  # a force of 1.9 N: stops, then sticks (|force| < F_s)
    t_stop = math.log((1.0 - v_inf) / -v_inf) / 3.0
    x, v = static_exact_step(p, 0.0, 1.0, 1.9, 1.0, 0.0, 2.0)  # t_stop = ln(31) / 3 = 1.14 s
    assert v == 0.0
    assert x == pytest.approx(v_inf * t_stop + (1.0 - v_inf) * (1.0 - math.exp(-3.0 * t_stop)) / 3.0, rel=1e-12)


def test_registry_is_complete():
    """Every registered controller builds, has a kernel kind in the layout table and a step function."""
    kinds = {layout.kind for layout in CONTROLLER.values()}
    assert set(CONTROL_STEPS) == kinds
    gains = {name: default for name, (_, _, default) in registry.GAINS.items()}
    for name in registry.names():
        c = registry.build(name, 20.0, 0.0, 400.0, gains)
        kind, p, s = c.kernel()
        assert kind in kinds and (len(p), len(s)) == (CONTROLLER[[k for k, v in CONTROLLER.items()
                                                                  if v.kind == kind][0]].p_fixed,
                                                       CONTROLLER[[k for k, v in CONTROLLER.items()
                                                                   if v.kind == kind][0]].s_fixed)
    with pytest.raises(ValueError, match="'controller' parameter must be one of"):
        registry.build("lqr", 20.0, 0.0, 400.0, gains)


def _validate_files(tmp_path):
    import json as _json

    from ident.modelfile import model_to_dict, write_model

    design = tmp_path / "gms.json"
    write_model(design, model_to_dict(GMS(), plant={"mass": 20.0, "damping": 0.0}))
    loop = tmp_path / "loop.json"
    loop.write_text(_json.dumps({
        "format": "ident-loop", "version": 1, "controller": {"name": "emps", "gains": {
            "kp": {"value": 160.18, "unit": "1/s"}, "kv": {"value": 243.45, "unit": "V s/m"}}},
        "drive_gain": {"value": 35.0, "unit": "N/V"}, "saturation": {"value": 10.0, "unit": "V"},
        "delay": {"value": 2.5, "unit": "samples"}, "measurement_filter": [0.5, 0.5],
        "columns": {"time": "t", "reference": "qg", "position": "qm", "command": "vir"}}))
    return design, loop


VALIDATE_FAST = ["--radius", "0.01", "--frequency", "0.5", "--sample-time", "2e-4"]


def test_validate_runs_every_controller_through_the_loop_properties(tmp_path, capsys):
    import json as _json

    from ident.cli import main

    design, loop = _validate_files(tmp_path)
    outs = {}
    for name, extra in (("plain", []), ("loop", ["--loop", str(loop)])):
        outs[name] = tmp_path / name
        assert main(["validate", "--model", str(design), "--controller", "cascade", "--compare", "pid",
                     "--out", str(outs[name]), "--substeps", "2", *VALIDATE_FAST, *extra]) == 0
    printed = capsys.readouterr().out
    assert f"loop properties from {loop}: delay 2.5 samples of the circle test's controller, measurement filter " \
           "[0.5, 0.5], drive gain 35 N/V, " \
           "saturation 10 V (350 N)" in printed
    # the saved report is the printed one: its notes, the loop line among them, then the table
    saved = (outs["loop"] / "report.txt").read_text()
    assert f"\nloop properties from {loop}: delay 2.5 samples" in saved and saved.startswith("design model: ")
    assert "loop properties" not in (outs["plain"] / "report.txt").read_text()
    plain = _json.loads((outs["plain"] / "metrics.json").read_text())
    looped = _json.loads((outs["loop"] / "metrics.json").read_text())
    assert all("loop_properties" not in m for m in plain.values())
    for label in ("cascade", "pid"):
        props = looped[label]["loop_properties"]
        assert props["delay"] == 2.5 and props["drive_gain"] == 35.0 and props["saturation"] == 10.0
        assert props["measurement_filter"] == [0.5, 0.5] and props["source"] == str(loop)
        # 2.5 samples of delay and the FIR's half-sample lag on the encoder: the controllers track
        # an old position, so the true position lags the reference more, and the glitches grow.
        assert looped[label]["rms_error"] > 1.3 * plain[label]["rms_error"]
        assert looped[label]["glitch_mean"] > plain[label]["glitch_mean"]


def test_validate_refuses_a_loop_delay_the_substeps_cannot_split(tmp_path, capsys):
    from ident.cli import main

    design, loop = _validate_files(tmp_path)
    code = main(["validate", "--model", str(design), "--controller", "pid", "--loop", str(loop),
                 "--out", str(tmp_path / "never"), *VALIDATE_FAST])
    err = capsys.readouterr().err
    assert code == 2
    assert "--substeps must make the delay" in err and "use a multiple of 2. Got 1 instead." in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "never").exists()
