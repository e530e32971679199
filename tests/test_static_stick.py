"""A static map in the closed loop sticks: the engine steps it exactly (docs/models.md, "Static maps
in a closed loop"), checked against closed-form motion, the break-away level and both backends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ident.control import PIDController
from ident.kernels import native
from ident.models import AxisPlant, Stribeck
from ident.models.position import PeriodicForce, PositionDependent
from ident.simulation.engine import simulate_closed_loop

TS = 1e-3
IDLE = PIDController(kp=0.0, ki=0.0, kd=0.0, tf=1e-3)
"""A controller that commands nothing: the external force alone drives the mass."""

needs_c = pytest.mark.skipif(native.load() is None, reason="no C compiler")
BACKENDS = ["python", pytest.param("c", marks=needs_c)]


def _run(plant: AxisPlant, force: np.ndarray, backend: str, substeps: int = 10, x0: float = 0.0):
    return simulate_closed_loop(plant, IDLE, np.zeros(len(force)), TS, substeps=substeps, external_force=force,
                                x0=x0, backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
def test_coulomb_viscous_motion_is_the_closed_form(backend: str) -> None:
    """Below the Coulomb level the mass does not move at all; above it, x(t) of
    m a = F - F_c - c v from rest, to rounding (semi-implicit Euler is off by ~h c / m)."""
    m, F_c, c = 20.0, 10.0, 50.0
    plant = AxisPlant(mass=m, damping=0.0, friction=Stribeck(F_c=F_c, F_s=F_c, v_s=1e-3, delta=2.0, sigma_2=c))
    n = 400
    held = _run(plant, np.full(n, 0.8 * F_c), backend)
    assert np.all(held.position == 0.0) and np.all(held.velocity == 0.0)
    # At rest the friction is the force it holds.
    assert np.all(held.friction[1:] == 0.8 * F_c)
    F = 30.0
    moving = _run(plant, np.full(n, F), backend)
    t = np.arange(n) * TS
    lam, v_inf = c / m, (F - F_c) / c
    x = v_inf * (t - (1.0 - np.exp(-lam * t)) / lam)
    np.testing.assert_allclose(moving.position, x, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(moving.velocity, v_inf * (1.0 - np.exp(-lam * t)), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_axis_breaks_away_at_the_static_level_and_stops_for_good(backend: str) -> None:
    """A force ramp moves the mass only once it exceeds F_s (not F_c); taken back below F_c, the
    mass decelerates to rest and stays there: no creep, no sign switching."""
    F_c, F_s = 10.0, 15.0
    plant = AxisPlant(mass=20.0, damping=0.0, friction=Stribeck(F_c=F_c, F_s=F_s, v_s=1e-3, delta=2.0, sigma_2=0.0))
    ramp = np.linspace(0.0, 20.0, 2001)
    force = np.concatenate([ramp, np.full(1500, 5.0)])
    res = _run(plant, force, backend)
    first = int(np.flatnonzero(res.position != 0.0)[0])
    # Sample k's force acts from sample k on; the position moves from the sample after.
    assert force[first - 2] <= F_s < force[first - 1]
    tail = res.position[-300:]
    assert np.all(res.velocity[-300:] == 0.0) and np.all(tail == tail[0]) and tail[0] > 0.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_position_force_around_the_map_holds_or_moves_the_mass(backend: str) -> None:
    """With g(x) around the map, a mass at rest where |g| is within the break-away level stays there;
    where it exceeds it, it slides down the slope of g until the friction holds it again."""
    F_s = 15.0
    g = PeriodicForce(0.01, (1,), (20.0,), (0.0,))  # 20 sin(2 pi x / 10 mm) [N]
    plant = AxisPlant(mass=20.0, friction=PositionDependent(Stribeck(F_c=10.0, F_s=F_s, v_s=1e-3, delta=2.0,
                                                                     sigma_2=0.0), g))
    zero = np.zeros(500)
    at_rest = _run(plant, zero, backend, x0=0.0001)  # g = 1.3 N
    assert np.all(at_rest.position == 0.0001)
    # The friction holds g there, from the first sample on: the total on the mass is zero.
    assert np.all(at_rest.friction == 0.0)
    pushed = _run(plant, zero, backend, x0=0.0025)  # g = 20 N: pushed towards -x, to where |g| <= F_c
    x_end = float(pushed.position[-1])
    assert x_end < 0.0025 and np.all(pushed.velocity[-100:] == 0.0)
    assert abs(float(g.force(np.array([x_end]))[0])) <= F_s


@needs_c
@pytest.mark.parametrize("cogging", [False, True])
def test_the_backends_agree_on_a_sticking_circle_test(cogging: bool) -> None:
    """A PID circle test on a Stribeck plant, alone or with a cogging force around it: both backends
    stick at the same samples."""
    static = Stribeck()
    friction = PositionDependent(static, PeriodicForce(0.002, (1,), (3.0,), (0.4,))) if cogging else static
    plant = AxisPlant(friction=friction)
    pid = PIDController.from_bandwidth(plant.mass, 20.0)
    t = np.arange(0.0, 2.0, TS)
    r = 1e-3 * np.sin(2.0 * math.pi * t)
    c, py = (simulate_closed_loop(plant, pid, r, TS, backend=b) for b in ("c", "python"))
    stuck = c.velocity == 0.0
    assert stuck.sum() > 50
    assert np.array_equal(stuck, py.velocity == 0.0)
    np.testing.assert_allclose(c.position, py.position, rtol=0.0, atol=1e-15)
