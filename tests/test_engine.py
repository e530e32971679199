"""Closed-loop engine: against linear theory, anti-windup, step limits, convergence."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from ident.control.pid import PIDController
from ident.models import GMS, AxisPlant, CoulombViscous, LuGre, Stribeck
from ident.simulation.engine import simulate_closed_loop, step_limit


def test_frictionless_loop_matches_continuous_closed_loop_theory() -> None:
    # Outside reference: the continuous closed loop T = CP / (1 + CP) of the PID with
    # derivative filter on 1/(m s^2 + d s). At Ts = 1e-4 s and 5 Hz bandwidth
    # (w Ts = 3e-3) the sampled loop differs from it by O(w Ts) of the step.
    m, d = 20.0, 30.0
    plant = AxisPlant(mass=m, damping=d, friction=CoulombViscous(0.0, 0.0), force_limit=1e9)
    pid = PIDController.from_bandwidth(m, 5.0, damping=d, u_max=1e9, feedforward=False)
    Ts = 1e-4
    t = np.arange(0, 1.0, Ts)
    r = np.where(t > 0, 1e-3, 0.0)
    res = simulate_closed_loop(plant, pid, r, Ts, substeps=4, reference_velocity=np.zeros_like(t),
                               reference_acceleration=np.zeros_like(t))
    # C(s) = kp + ki/s + kd s/(tf s + 1); P(s) = 1/(m s^2 + d s)
    kp, ki, kd, tf = pid.kp, pid.ki, pid.kd, pid.tf
    c_num = np.polyadd(np.polymul([kp * tf + kd, kp], [1, 0]), np.polymul([ki], [tf, 1]))  # over s (tf s + 1)
    c_den = np.polymul([1, 0], [tf, 1])
    p_num, p_den = [1.0], [m, d, 0.0]
    num = np.polymul(c_num, p_num)
    den = np.polyadd(np.polymul(c_den, p_den), num)
    _, y = signal.step(signal.lti(num, den), T=t)
    y *= 1e-3
    rms = np.sqrt(np.mean((res.position - y) ** 2))
    assert rms < 0.01 * 1e-3, rms
    assert abs(res.position[-1] - 1e-3) < 1e-6


def test_anti_windup_limits_overshoot_under_saturation() -> None:
    plant = AxisPlant(mass=20.0, friction=CoulombViscous(0.0, 0.0), force_limit=50.0)
    Ts = 1e-3
    t = np.arange(0, 3.0, Ts)
    r = np.where(t > 0.01, 5e-3, 0.0)
    zeros = np.zeros_like(t)
    with_aw = PIDController.from_bandwidth(20.0, 10.0, u_max=50.0, feedforward=False)
    without = PIDController(**{**with_aw.__dict__, "tt": 1e9})
    over = {}
    for name, pid in (("aw", with_aw), ("none", without)):
        res = simulate_closed_loop(plant, pid, r, Ts, substeps=2, reference_velocity=zeros,
                                   reference_acceleration=zeros)
        assert np.all(np.abs(res.motor_force) <= 50.0 + 1e-9)
        over[name] = (res.position.max() - 5e-3) / 5e-3
    # Back-calculation keeps the overshoot small; without it the integrator winds up.
    assert over["aw"] < 0.25
    assert over["none"] > 2 * over["aw"]


@pytest.mark.parametrize(
    ("friction", "tolerance"),
    # The static map switches discontinuously at each reversal, so it converges only to
    # first order in the step there; the dynamic models are smooth through reversals.
    [(GMS(), 2e-7), (LuGre(static=Stribeck()), 2e-7), (Stribeck(), 1e-6)],
)
def test_substeps_converge(friction, tolerance: float) -> None:
    plant = AxisPlant(friction=friction)
    pid = PIDController.from_bandwidth(plant.mass, 20.0)
    Ts = 1e-3
    t = np.arange(0, 2.0, Ts)
    r = 2e-3 * np.sin(2 * np.pi * 1.0 * t)
    coarse = simulate_closed_loop(plant, pid, r, Ts, substeps=10).position
    fine = simulate_closed_loop(plant, pid, r, Ts, substeps=80).position
    # Tracking error is O(10 um); refinement moves the trajectory by far less.
    assert np.sqrt(np.mean((coarse - fine) ** 2)) < tolerance


def test_step_beyond_stability_limit_is_refused() -> None:
    plant = AxisPlant(friction=GMS())
    h = step_limit(plant)
    pid = PIDController.from_bandwidth(plant.mass, 5.0)
    with pytest.raises(ValueError, match="substeps >="):
        simulate_closed_loop(plant, pid, np.zeros(10), sample_time=2 * h, substeps=1)


def test_tracking_removes_constant_disturbance_and_saturates() -> None:
    # The integrator must remove the Coulomb friction in steady motion at constant speed.
    plant = AxisPlant(friction=CoulombViscous(20.0, 50.0))
    pid = PIDController.from_bandwidth(plant.mass, 20.0)
    Ts = 1e-3
    t = np.arange(0, 2.0, Ts)
    r = 0.01 * t
    res = simulate_closed_loop(plant, pid, r, Ts, substeps=5)
    late = t > 1.0
    assert np.abs(res.error[late]).max() < 1e-7
    assert abs(np.mean(res.motor_force[late]) - (20.0 + 50.0 * 0.01)) < 1e-3


# ---- loop properties in the closed loop: the circle test and the replay run one loop -------------

LOOP_T = np.arange(0, 0.4, 5e-4)
LOOP_REF = 2e-3 * np.sin(2 * np.pi * 2.0 * LOOP_T)


@pytest.mark.parametrize("backend", ["python", "c"])
@pytest.mark.parametrize("delay", [0, 3.5])
def test_circle_loop_with_loop_properties_is_the_replay_loop(backend: str, delay: float) -> None:
    # The same controller, plant and loop properties through simulate_closed_loop (the circle
    # test's path) and simulate_loop (the replay's): the same numbers, to the last bit.
    from ident.control import CascadeController
    from ident.kernels import native
    from ident.simulation.replay import LoopProperties, simulate_loop

    if backend == "c" and native.load() is None:
        pytest.skip("no C compiler")
    plant = AxisPlant(friction=GMS(), force_limit=1e12)
    loop = LoopProperties(drive_gain=4.0, saturation=20.0, delay=delay, measurement_filter=(0.5, 0.3, 0.2))
    ctrl = CascadeController.from_bandwidth(20.0 / 4.0, 10.0, u_max=math.inf)
    circle = simulate_closed_loop(plant, ctrl, LOOP_REF, 5e-4, substeps=4, loop=loop, backend=backend)
    replay = simulate_loop(plant, ctrl, LOOP_REF, 5e-4, loop, substeps=4, backend=backend)
    assert np.abs(replay.command).max() == 20.0  # the saturation bites
    assert np.array_equal(circle.position, replay.position)
    assert np.array_equal(circle.measured_position, replay.controller_position)
    assert np.array_equal(circle.motor_force, loop.drive_gain * replay.command)


def test_neutral_loop_properties_change_nothing_and_real_ones_do() -> None:
    from ident.control.repetitive import RepetitiveControl
    from ident.simulation.replay import LoopProperties

    rng = np.random.default_rng(2)
    plant = AxisPlant(friction=GMS())
    pid = PIDController.from_bandwidth(plant.mass, 30.0)
    n = len(LOOP_REF)
    kwargs = dict(substeps=2, position_noise=1e-8 * rng.standard_normal(n), encoder_resolution=5e-9,
                  observer_bandwidth_hz=20.0, feedforward_force=np.full(n, 2.0),
                  repetitive=RepetitiveControl(400, gain=1e5, lead=3))
    for backend in ("python", "auto"):
        plain = simulate_closed_loop(plant, pid, LOOP_REF, 5e-4, backend=backend, **kwargs)
        neutral = simulate_closed_loop(plant, pid, LOOP_REF, 5e-4, backend=backend, loop=LoopProperties(), **kwargs)
        for name in ("position", "measured_position", "velocity", "motor_force", "friction"):
            assert np.array_equal(getattr(neutral, name), getattr(plain, name)), (backend, name)
    # A drive of 35 N/V with a 2-sample delay and a 2-tap FIR: the command is volts, the force newtons.
    loop = LoopProperties(drive_gain=35.0, saturation=10.0, delay=2, measurement_filter=(0.5, 0.5))
    ref = simulate_closed_loop(plant, pid, LOOP_REF, 5e-4, backend="python", loop=loop, command_scale=1 / 35.0,
                               **kwargs)
    fast = simulate_closed_loop(plant, pid, LOOP_REF, 5e-4, backend="auto", loop=loop, command_scale=1 / 35.0,
                                **kwargs)
    np.testing.assert_allclose(fast.position, ref.position, rtol=0, atol=1e-9 * np.abs(ref.position).max())
    np.testing.assert_allclose(fast.motor_force, ref.motor_force, rtol=0, atol=1e-9 * np.abs(ref.motor_force).max())
    assert np.abs(ref.motor_force).max() <= 350.0 + 1e-9
    assert np.abs(ref.error).max() > 1.2 * np.abs(plain.error).max()  # the delay costs tracking


def test_motor_force_with_an_external_force_survives_reuse_of_the_callers_buffer() -> None:
    # The motor force of a run with an external force is a new array (command + external force), not a
    # view of the compiled loop's buffer: a caller reusing that buffer for the next run must not change it.
    from ident.control.smc import SMCController
    from ident.kernels import native
    from ident.simulation.engine import simulate_interleaved

    if native.load() is None:
        pytest.skip("no compiled kernel")
    ts, n = 1e-4, 500
    plant = AxisPlant(friction=GMS())
    ctrl = SMCController("smc-pseudo", mass=20.0)
    first = dict(plant=plant, controller=ctrl, reference=1e-3 * np.sin(np.arange(n) * ts * 20), sample_time=ts,
                 substeps=1, external_force=np.full(n, 0.5))
    second = dict(first, reference=2e-3 * np.cos(np.arange(n) * ts * 30))
    buf = np.empty((native.many_rows(False, False), n))
    kept = simulate_interleaved([first], "c", [buf])[0]
    simulate_interleaved([second], "c", [buf])
    alone = simulate_interleaved([first], "c")[0]
    np.testing.assert_array_equal(kept.motor_force, alone.motor_force)


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_the_observer_estimates_what_the_feedforward_leaves(backend: str) -> None:
    # A friction feedforward that is the plant's own friction along the reference leaves the
    # observer nothing to estimate: the run with both is the run with the feedforward alone (to
    # the observer's small start-up), not one with the friction compensated twice. A feedforward
    # of half the friction leaves the other half to the observer, which then does as well as with
    # no feedforward at all.
    from ident.models import CoulombViscous

    t = np.arange(0.0, 2.0, 2e-4)
    ref = 1e-3 * np.sin(2.0 * np.pi * 1.0 * t)
    v_ref = np.gradient(ref, t)
    friction = CoulombViscous(10.0, 40.0)
    plant = AxisPlant(friction=friction)
    pid = PIDController.from_bandwidth(plant.mass, 30.0)
    full = np.asarray(friction.force(v_ref))

    def peak(ff: np.ndarray | None, observer: float) -> float:
        out = simulate_closed_loop(plant, pid, ref, 2e-4, substeps=1, reference_velocity=v_ref,
                                   feedforward_force=ff, observer_bandwidth_hz=observer, backend=backend)
        return float(np.abs(out.error[t > 0.5]).max())

    alone = peak(full, 0.0)
    assert peak(full, 30.0) <= 1.2 * alone + 2e-7
    assert peak(0.5 * full, 30.0) <= 1.2 * peak(None, 30.0)
    assert peak(full, 30.0) < 0.5 * peak(None, 30.0)
