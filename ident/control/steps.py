"""Per-sample step functions of the controller kernels, by kind (the plain-Python reference)."""

from __future__ import annotations

from collections.abc import Callable

from ident.control.cascade import CASCADE, cascade_step
from ident.control.emps import EMPS, emps_step
from ident.control.pid import PID, pid_step
from ident.control.smc import SMC, smc_step

CONTROL_STEPS: dict[int, Callable[[list[float], list[float], float, float, float, float, float, float], float]] = {
    PID: pid_step, SMC: smc_step, CASCADE: cascade_step, EMPS: emps_step,
}
"""Step function ``step(c, cs, r, v_ref, a_ref, y, u_ff, Ts) -> u`` of each controller kind."""
