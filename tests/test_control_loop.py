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
