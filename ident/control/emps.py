"""The EMPS benchmark's position controller (a P / PD law in command units).

    u = kp kv (r - y) - kv dq_f,    dq_f[k] = (y_f[k] - y_f[k-1]) / Ts,
    y_f[k] = w y[k] + (1 - w) y[k-1]

The proportional term acts on the raw position; the derivative term on the backward
difference of the position through the two-tap FIR ``[w, 1 - w]`` (``w = 0.5`` in the
benchmark: the ``filterq1 = [0.5 0.5]`` of its simulation script). The output is a drive
command (volts for the EMPS); the loop's drive gain turns it into a force. Kernel state:
``[y_f_prev, y_prev, first]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ident.models.parameters import ParameterSpec, check_values

EMPS = 3
"""Controller kernel kind of the EMPS law."""

EMPS_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("kp", "1/s", 0.0, math.inf, 160.18, "position gain: velocity demand per metre of error"),
    ParameterSpec("kv", "cmd s/m", 0.0, math.inf, 243.45, "velocity gain: command per m/s of velocity error"),
    ParameterSpec("w", "-", 0.0, 1.0, 0.5, "weight of the newest sample in the FIR [w, 1 - w] of the D term"),
)


@dataclass(frozen=True)
class EMPSController:
    """The EMPS law ``u = kp kv (r - y) - kv dq_f`` (see :data:`EMPS_PARAMETERS`).

    Examples
    --------
    >>> EMPSController(160.18, 243.45).kernel()
    (3, [160.18, 243.45, 0.5], [0.0, 0.0, 1.0])
    """

    kp: float = 160.18
    kv: float = 243.45
    w: float = 0.5

    KIND = EMPS
    PARAMETERS = EMPS_PARAMETERS
    FASTEST_LOOP = ("kp", 1.0 / (2.0 * math.pi), "kp / (2 pi)")
    """Its fastest loop: the gain that places it, its bandwidth per unit of that gain [Hz], its name."""

    def __post_init__(self) -> None:
        check_values(self, EMPS_PARAMETERS)

    @classmethod
    def for_design(
        cls, mass: float, damping: float, u_max: float, gains: dict[str, float], name: str = "emps"
    ) -> EMPSController:
        """The law with the given ``kp`` and ``kv`` (the design model is not used)."""
        return cls(kp=gains["kp"], kv=gains["kv"])

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form ``(kind, [kp, kv, w], [y_f_prev, y_prev, first])``."""
        return EMPS, [float(self.kp), float(self.kv), float(self.w)], [0.0, 0.0, 1.0]


def emps_step(
    c: list[float], cs: list[float], r: float, v_ref: float, a_ref: float, y: float, u_ff: float, Ts: float
) -> float:
    """One sample of the EMPS law: the command (no limit: the loop saturates) and ``cs`` updated.

    Examples
    --------
    >>> cs = [0.0, 0.0, 1.0]
    >>> emps_step([2.0, 3.0, 0.5], cs, 1.0, 0.0, 0.0, 0.0, 0.0, 1e-3)  # kp kv (r - y), no D kick
    6.0
    >>> round(emps_step([2.0, 3.0, 0.5], cs, 1.0, 0.0, 0.0, 2e-3, 0.0, 1e-3), 9)  # D: (1e-3 - 0) / 1e-3
    2.988
    """
    kp, kv, w = c[0], c[1], c[2]
    if cs[2] != 0.0:
        cs[0] = y
        cs[1] = y
        cs[2] = 0.0
    y_f = w * y + (1.0 - w) * cs[1]
    dq_f = (y_f - cs[0]) / Ts
    cs[0] = y_f
    cs[1] = y
    return u_ff + kp * kv * (r - y) - kv * dq_f
