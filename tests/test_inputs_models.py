"""Bad parameters of models, controllers and the engine: one InputError naming the parameter.

``InputError`` is a ``ValueError``, so callers that caught ValueError still do; these tests
check the project's own type (``except InputError`` is the documented way to catch bad input).
"""

from __future__ import annotations

import numpy as np
import pytest

from ident.control.cascade import CascadeController
from ident.control.pid import PIDController
from ident.control.smc import SMCController
from ident.errors import InputError
from ident.models import GMS, AxisPlant, Bristle, LuGre, MaxwellSlip, Stribeck
from ident.simulation.engine import simulate_closed_loop


def _strict(call, match: str) -> None:
    """``call()`` raises exactly InputError (not a bare ValueError/TypeError/AttributeError) matching ``match``."""
    with pytest.raises(InputError, match=match):
        call()


@pytest.mark.parametrize(("call", "match"), [
    (lambda: GMS(k=(1e7, -1.0), alpha=(0.5, 0.5), C=2000.0, static=Stribeck()), "'k' parameter"),
    (lambda: Stribeck(F_c=-1.0), "'F_c' parameter"),
    (lambda: Stribeck(v_s=0.0), "'v_s' parameter"),
    (lambda: LuGre(sigma_0=-1.0), "'sigma_0' parameter"),
    (lambda: Bristle(N=2.5), "'N' parameter"),
    (lambda: AxisPlant(mass=0.0, friction=Stribeck()), "'mass' parameter"),
    (lambda: SMCController("smc-fast"), "smc-fast"),
])
def test_bad_model_and_controller_values_raise_input_error(call, match: str) -> None:
    _strict(call, match)


@pytest.mark.parametrize(("call", "match"), [
    (lambda: Stribeck(F_c="20"), r"'F_c' parameter must be a number .* Got '20' \(str\)"),
    (lambda: Stribeck(F_c=None), r"'F_c' parameter"),
    (lambda: GMS(static=None), r"'static' parameter of GMS must be a static friction map"),
    (lambda: LuGre(static="stribeck"), r"'static' parameter of LuGre"),
    (lambda: GMS(k="1e7"), r"'k' parameter must be a list of numbers"),
    (lambda: MaxwellSlip(k=(1e7,), W=("5",)), r"'W' parameter must be a list of numbers"),
    (lambda: AxisPlant(friction=None), r"'friction' parameter must be a friction model"),
    (lambda: PIDController(kp="1", ki=0.0, kd=0.0, tf=0.0), r"'kp' parameter"),
])
def test_wrong_types_of_parameters_are_named(call, match: str) -> None:
    _strict(call, match)


@pytest.mark.parametrize("make", [PIDController.from_bandwidth, CascadeController.from_bandwidth])
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"mass": 20.0, "bandwidth_hz": 0.0}, r"'bandwidth_hz' parameter must be a finite number > 0 \[Hz\]"),
    ({"mass": 20.0, "bandwidth_hz": -5.0}, r"'bandwidth_hz'"),
    ({"mass": 20.0, "bandwidth_hz": float("nan")}, r"'bandwidth_hz'"),
    ({"mass": 0.0, "bandwidth_hz": 20.0}, r"'mass' parameter must be a finite number > 0 \[kg\]"),
    ({"mass": "20", "bandwidth_hz": 20.0}, r"'mass'"),
    ({"mass": 20.0, "bandwidth_hz": 20.0, "damping": "x"}, r"'damping' parameter"),
])
def test_from_bandwidth_refuses_bad_numbers(make, kwargs: dict, match: str) -> None:
    _strict(lambda: make(**kwargs), match)


def test_engine_bad_step_raises_input_error() -> None:
    plant = AxisPlant(mass=20.0, friction=GMS(static=Stribeck()))
    pid = PIDController.from_bandwidth(20.0, bandwidth_hz=20.0)
    r = np.zeros(100)
    _strict(lambda: simulate_closed_loop(plant, pid, r, sample_time=-1e-3), "'sample_time' parameter")
    _strict(lambda: simulate_closed_loop(plant, pid, r, sample_time=3e-2), "stability limit")
