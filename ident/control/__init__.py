"""Controllers in kernel form: PID and sliding mode variants.

A controller is a frozen dataclass whose ``kernel()`` gives ``(kind, parameters, state)``;
:data:`CONTROL_STEPS` maps the kind to its per-sample step function
``step(c, cs, r, v_ref, a_ref, y, u_ff, Ts) -> u``.
"""

from ident.control.pid import PID, PIDController, pid_step
from ident.control.smc import SMC, SWITCHING, SMCController, smc_step

CONTROL_STEPS = {PID: pid_step, SMC: smc_step}

__all__ = ["PID", "PIDController", "pid_step", "SMC", "SWITCHING", "SMCController", "smc_step", "CONTROL_STEPS"]
