"""The engine and the model simulations refuse non-finite inputs and say when a run diverged.

A NaN in a reference, a feedforward force or a noise record is refused before the run, naming the
argument and the sample; a loop that blows up warns (SimulationWarning) with the time it did, on
both backends; the numbers of a run that did not diverge are unchanged.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ident.control.pid import PIDController
from ident.errors import InputError, SimulationWarning
from ident.models import GMS, AxisPlant, PeriodicForce, PositionDependent, Stribeck
from ident.simulation.batch import ClosedLoopRun, simulate_batch
from ident.simulation.engine import divergence, simulate_closed_loop, simulate_interleaved

PLANT = AxisPlant(mass=20.0, friction=GMS(static=Stribeck()))
T = np.arange(0.0, 2.0, 1e-3)
REF = 0.01 * np.sin(2 * np.pi * 0.5 * T)


def _pid(bandwidth: float = 20.0) -> PIDController:
    return PIDController.from_bandwidth(20.0, bandwidth_hz=bandwidth)


@pytest.mark.parametrize(("argument", "unit"), [("reference", "m"), ("feedforward_force", "N"),
                                                ("external_force", "N"), ("position_noise", "m"),
                                                ("reference_velocity", "m/s")])
def test_a_nan_sample_is_refused_naming_argument_and_sample(argument: str, unit: str) -> None:
    bad = REF.copy() if argument == "reference" else np.zeros_like(REF)
    bad[7] = np.nan
    kwargs = {"reference": REF, argument: bad}
    with pytest.raises(InputError, match=rf"^The '{argument}' parameter must be finite \[{unit}\]: "
                                         r"sample 7 \(0-based\) is nan\.$"):
        simulate_closed_loop(PLANT, _pid(), sample_time=1e-3, **kwargs)


def test_inf_and_scalars_are_refused() -> None:
    with pytest.raises(InputError, match=r"'feedforward_force' .* sample 3 \(0-based\) is inf \(2 non-finite"):
        simulate_closed_loop(PLANT, _pid(), REF, 1e-3, feedforward_force=np.r_[0, 0, 0, np.inf, -np.inf,
                                                                                  np.zeros(REF.size - 5)])
    for name, value in (("x0", np.nan), ("encoder_resolution", -1e-9), ("observer_bandwidth_hz", "20")):
        with pytest.raises(InputError, match=rf"^The '{name}' parameter must be a finite number"):
            simulate_closed_loop(PLANT, _pid(), REF, 1e-3, **{name: value})


@pytest.mark.parametrize("backend", ["c", "python"])
def test_a_diverging_loop_warns_with_the_time(backend: str) -> None:
    t = np.arange(0.0, 10.0, 1e-3)
    with pytest.warns(SimulationWarning, match=r"the closed loop diverged: the \w[\w ]* is nan from t = 0\.2\d+ s "
                                               r"\(sample 2\d\d of 10000\)"):
        r = simulate_closed_loop(PLANT, _pid(2000.0), 0.01 * np.sin(2 * np.pi * 0.1 * t), 1e-3, backend=backend)
    assert not np.isfinite(r.position[-1])


def test_a_run_growing_beyond_every_bound_warns() -> None:
    # An axis pushed away by a steady force the saturated controller cannot hold: finite, but far off.
    plant = AxisPlant(mass=1.0, friction=Stribeck(F_c=0.1, F_s=0.1, sigma_2=0.0), force_limit=1.0)
    t = np.arange(0.0, 100.0, 1e-2)
    with pytest.warns(SimulationWarning, match=r"the position reaches .*\(more than 1000 times"):
        simulate_closed_loop(plant, PIDController.from_bandwidth(1.0, 1.0, u_max=1.0), np.zeros_like(t), 1e-2,
                             external_force=np.full_like(t, 5.0))


def test_stable_runs_do_not_warn_and_keep_their_numbers() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = simulate_closed_loop(PLANT, _pid(), REF, 1e-3)
        together = simulate_interleaved([dict(plant=PLANT, controller=_pid(), reference=REF, sample_time=1e-3)])
    assert divergence(r) is None
    assert np.array_equal(together[0].position, r.position)
    # The batch engine (Monte Carlo, tune) counts diverged runs itself: it does not warn, and gives the same numbers.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        batch = simulate_batch([ClosedLoopRun(PLANT, _pid(), REF, 1e-3)], chunk_size=1)
    assert np.array_equal(batch[0].position, r.position)


@pytest.mark.parametrize("model", [GMS(static=Stribeck()),
                                   PositionDependent(Stribeck(), PeriodicForce(0.004, (1,), (1.0,), (0.0,)))])
def test_model_simulation_refuses_nan_and_mismatched_lengths(model) -> None:
    t = np.arange(10.0) * 1e-3
    x = 1e-6 * np.arange(10.0)
    x[4] = np.nan
    with pytest.raises(InputError, match=r"^The 'x' argument must be finite \[m\]: sample 4 \(0-based\) is nan\.$"):
        model.simulate_displacement(t, x)
    with pytest.raises(InputError, match=r"'t' and 'x' arguments must be 1-D arrays of one length.*\(10,\) and \(9,\)"):
        model.simulate_displacement(t, np.arange(9.0))
    with pytest.raises(InputError, match=r"'t' argument must be strictly increasing"):
        model.simulate_displacement(t[::-1], np.arange(10.0))
    with pytest.raises(InputError, match=r"'v' argument must be finite \[m/s\]: sample 0"):
        model.simulate_velocity(t, np.r_[np.inf, np.zeros(9)])
