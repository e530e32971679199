"""Sliding mode position control, three switching laws.

    e = x_ref - x,   s = lambda e + de/dt
    u = mass (a_ref + lambda de/dt) + damping v_ref + u_ff + K sw(s)

with ``sw(s) = sgn(s)`` (ideal sliding, ``smc``), ``s / (|s| + delta)`` (pseudo sliding,
``smc-pseudo``) or ``sat(s / phi)`` (boundary layer, ``smc-sat``). ``de/dt`` uses the
reference velocity and a velocity estimate from the encoder (backward difference through
a first-order filter of time constant ``tf``), as a sampled controller must.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ident.errors import InputError
from ident.models.parameters import ParameterSpec, check_values

SMC = 1
"""Controller kernel kind of the sliding mode controllers."""

SWITCHING = {"smc": 0, "smc-pseudo": 1, "smc-sat": 2}
"""Switching laws by controller name: ideal sign, pseudo sliding, boundary layer."""

SMC_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("lam", "1/s", 0.0, math.inf, 200.0, "sliding-surface slope lambda: s = lambda e + de/dt"),
    ParameterSpec("K", "N", 0.0, math.inf, 40.0, "switching gain (should exceed the friction it must overcome)"),
    ParameterSpec("delta", "m/s", 0.0, math.inf, 2e-3, "pseudo-sliding constant: sw(s) = s / (|s| + delta)"),
    ParameterSpec("phi", "m/s", 0.0, math.inf, 2e-3, "boundary-layer width: sw(s) = sat(s / phi)"),
    ParameterSpec("mass", "kg", 0.0, math.inf, 20.0, "model mass of the equivalent control"),
    ParameterSpec("damping", "N s/m", 0.0, math.inf, 0.0, "model damping of the equivalent control"),
    ParameterSpec("tf", "s", 0.0, math.inf, 5e-4, "time constant of the velocity-estimate filter"),
    ParameterSpec("u_max", "N", 0.0, math.inf, 400.0, "output limit |u| <= u_max"),
)


@dataclass(frozen=True)
class SMCController:
    """Sliding mode controller (see :data:`SMC_PARAMETERS` for units).

    Parameters
    ----------
    switching : str
        ``smc`` (ideal sign), ``smc-pseudo`` or ``smc-sat``.

    Examples
    --------
    >>> c = SMCController("smc-pseudo", mass=20.0)
    >>> c.kernel()[1][:3]
    [1.0, 200.0, 40.0]
    >>> SMCController("smc-fast")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: unknown sliding mode controller 'smc-fast'; expected one of smc, smc-pseudo, smc-sat
    """

    switching: str = "smc"
    lam: float = 200.0
    K: float = 40.0
    delta: float = 2e-3
    phi: float = 2e-3
    mass: float = 20.0
    damping: float = 0.0
    tf: float = 5e-4
    u_max: float = 400.0

    KIND = SMC
    PARAMETERS = SMC_PARAMETERS
    FASTEST_LOOP = ("lam", 1.0 / (2.0 * math.pi), "lam / (2 pi)")
    """Its fastest loop: the gain that places it, its bandwidth per unit of that gain [Hz], its name."""

    def __post_init__(self) -> None:
        if self.switching not in SWITCHING:
            raise InputError(
                f"unknown sliding mode controller {self.switching!r}; expected one of {', '.join(SWITCHING)}"
            )
        check_values(self, SMC_PARAMETERS, finite=False)
        if self.switching == "smc-pseudo" and self.delta <= 0:
            raise InputError("The 'delta' parameter must be > 0 m/s for smc-pseudo.")
        if self.switching == "smc-sat" and self.phi <= 0:
            raise InputError("The 'phi' parameter must be > 0 m/s for smc-sat.")

    @classmethod
    def for_design(
        cls, mass: float, damping: float, u_max: float, gains: dict[str, float], name: str = "smc"
    ) -> SMCController:
        """The ``name`` variant with the gains ``lam``, ``K`` (and ``delta`` or ``phi``) on the design model."""
        return cls(name, lam=gains["lam"], K=gains["K"], delta=gains.get("delta", 2e-3), phi=gains.get("phi", 2e-3),
                   mass=mass, damping=damping, u_max=u_max)

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form ``(kind, parameters, initial state)``; state ``[y_prev, v_hat, first]``.

        Parameters: switching code, lam, K, width (delta or phi), mass, damping, tf, u_max.
        """
        width = self.delta if self.switching == "smc-pseudo" else self.phi
        p = [float(SWITCHING[self.switching]), self.lam, self.K, width, self.mass, self.damping, self.tf, self.u_max]
        return SMC, [float(value) for value in p], [0.0, 0.0, 1.0]


def smc_step(
    c: list[float], cs: list[float], r: float, v_ref: float, a_ref: float, y: float, u_ff: float, Ts: float
) -> float:
    """One SMC sample: returns the saturated force command [N] and updates ``cs``."""
    law, lam, K, width, mass, damping, tf, u_max = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
    if cs[2] != 0.0:
        cs[0] = y
        cs[2] = 0.0
    # Filtered backward difference of the encoder: v_hat = (tf v_hat + (y - y_prev)) / (tf + Ts).
    v_hat = (tf * cs[1] + (y - cs[0])) / (tf + Ts)
    cs[0] = y
    cs[1] = v_hat
    e = r - y
    de = v_ref - v_hat
    s = lam * e + de
    if law == 0.0:
        sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    elif law == 1.0:
        sw = s / (abs(s) + width)
    else:
        sw = s / width
        sw = 1.0 if sw > 1.0 else (-1.0 if sw < -1.0 else sw)
    u = mass * (a_ref + lam * de) + damping * v_ref + u_ff + K * sw
    return u_max if u > u_max else (-u_max if u < -u_max else u)
