"""Controllers in kernel form: PID, sliding mode variants, the cascade and the EMPS law.

A controller is a frozen dataclass whose ``kernel()`` gives ``(kind, parameters, state)``;
:data:`CONTROL_STEPS` maps the kind to its per-sample step function
``step(c, cs, r, v_ref, a_ref, y, u_ff, Ts) -> u``. The registry of names and gains is
:mod:`ident.control.registry`. The names below are imported on first use, so that the
registry (a pure table) loads without numpy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ident.control.cascade import CASCADE, CascadeController, cascade_step
    from ident.control.emps import EMPS, EMPSController, emps_step
    from ident.control.pid import PID, PIDController, pid_step
    from ident.control.smc import SMC, SWITCHING, SMCController, smc_step
    from ident.control.steps import CONTROL_STEPS

_WHERE = {
    "PID": "pid", "PIDController": "pid", "pid_step": "pid",
    "SMC": "smc", "SWITCHING": "smc", "SMCController": "smc", "smc_step": "smc",
    "CASCADE": "cascade", "CascadeController": "cascade", "cascade_step": "cascade",
    "EMPS": "emps", "EMPSController": "emps", "emps_step": "emps",
    "CONTROL_STEPS": "steps",
}

__all__ = [
    "PID", "PIDController", "pid_step", "SMC", "SWITCHING", "SMCController", "smc_step",
    "CASCADE", "CascadeController", "cascade_step", "EMPS", "EMPSController", "emps_step", "CONTROL_STEPS",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"ident.control.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'ident.control' has no attribute {name!r}")
