"""Closed-loop engine: against linear theory, anti-windup, step limits, convergence."""

from __future__ import annotations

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
