"""PID position controller with output limit, anti-windup and derivative filter.

The controller runs at the sample time ``Ts`` with zero-order hold. Its kernel form is a
flat parameter list and a flat state list, like the friction kernels, so the closed-loop
engine has no Python objects on its hot path.

    u = u_ff + m_ff a_ref + d_ff v_ref + kp e + I + D,    e = r - y
    I[k+1] = I[k] + ki Ts e + (Ts / Tt) (sat(u) - u)        (back-calculation)
    D      = first-order filtered kd de/dt, filter time constant Tf (backward Euler)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ident.models.parameters import ParameterSpec, check_values, positive

PID_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("kp", "N/m", 0.0, math.inf, 9.4e5, "proportional gain"),
    ParameterSpec("ki", "N/(m s)", 0.0, math.inf, 3.9e7, "integral gain"),
    ParameterSpec("kd", "N s/m", 0.0, math.inf, 7.5e3, "derivative gain"),
    ParameterSpec("tf", "s", 0.0, math.inf, 8e-4, "time constant of the derivative filter"),
    ParameterSpec("u_max", "N", 0.0, math.inf, 400.0, "output limit |u| <= u_max"),
    ParameterSpec("tt", "s", 1e-9, math.inf, 0.01, "anti-windup tracking time constant (back-calculation)"),
    ParameterSpec("m_ff", "kg", 0.0, math.inf, 20.0, "mass of the acceleration feedforward m_ff a_ref"),
    ParameterSpec("d_ff", "N s/m", 0.0, math.inf, 0.0, "damping of the velocity feedforward d_ff v_ref"),
)

PID = 0
"""Controller kernel kind of the PID."""


@dataclass(frozen=True)
class PIDController:
    """PID gains and limits (see :data:`PID_PARAMETERS` for units).

    Examples
    --------
    >>> c = PIDController.from_bandwidth(mass=20.0, bandwidth_hz=20.0)
    >>> round(c.kp), round(c.kd), round(c.ki)
    (947482, 7540, 39688034)
    """

    kp: float
    ki: float
    kd: float
    tf: float
    u_max: float = 400.0
    tt: float = 0.01
    m_ff: float = 0.0
    d_ff: float = 0.0

    KIND = PID
    PARAMETERS = PID_PARAMETERS
    FASTEST_LOOP = ("bandwidth", 1.0, "bandwidth")
    """Its fastest loop: the gain that places it, its bandwidth per unit of that gain [Hz], its name."""

    def __post_init__(self) -> None:
        check_values(self, PID_PARAMETERS, finite=False)

    @classmethod
    def from_bandwidth(
        cls,
        mass: float,
        bandwidth_hz: float,
        damping: float = 0.0,
        u_max: float = 400.0,
        filter_ratio: float = 10.0,
        feedforward: bool = True,
    ) -> PIDController:
        """Tune for a mass plant ``1 / (mass s^2 + damping s)`` by pole placement.

        The closed loop gets a triple pole at ``-w`` (``w = 2 pi bandwidth_hz``):
        ``mass s^3 + (kd + damping) s^2 + kp s + ki = mass (s + w)^3``. The derivative
        filter is ``filter_ratio`` times faster than ``w``; the anti-windup tracking time
        is ``1 / w``. With ``feedforward`` the reference acceleration and velocity are fed
        forward through the same mass and damping.

        Parameters
        ----------
        mass : float
            Moving mass [kg].
        bandwidth_hz : float
            Closed-loop bandwidth [Hz].
        damping : float
            Plant damping [N s/m].
        u_max : float
            Output limit [N].
        filter_ratio : float
            Derivative-filter pole over ``w`` [-].
        feedforward : bool
            Use mass and damping feedforward of the reference.

        Raises
        ------
        InputError
            A mass, bandwidth or filter ratio that is not a finite number > 0, or gains out of
            their bounds (a negative damping or force limit).
        """
        mass = positive(mass, "mass", "kg")
        damping = positive(damping, "damping", "N s/m", zero=True)
        w = 2.0 * math.pi * positive(bandwidth_hz, "bandwidth_hz", "Hz")
        filter_ratio = positive(filter_ratio, "filter_ratio", "-")
        return cls(
            kp=3.0 * mass * w**2,
            ki=mass * w**3,
            kd=max(3.0 * mass * w - damping, 0.0),
            tf=1.0 / (filter_ratio * w),
            u_max=u_max,
            tt=1.0 / w,
            m_ff=mass if feedforward else 0.0,
            d_ff=damping if feedforward else 0.0,
        )

    @classmethod
    def for_design(
        cls, mass: float, damping: float, u_max: float, gains: dict[str, float], name: str = "pid"
    ) -> PIDController:
        """Tuned on the design model with the ``bandwidth`` gain [Hz] (:meth:`from_bandwidth`)."""
        return cls.from_bandwidth(mass, gains["bandwidth"], damping, u_max=u_max)

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form ``(kind, parameters, initial state)``; state is ``[I, D, e_prev, first]``."""
        p = [float(getattr(self, spec.name)) for spec in PID_PARAMETERS]
        return PID, p, [0.0, 0.0, 0.0, 1.0]


def pid_step(
    c: list[float], cs: list[float], r: float, v_ref: float, a_ref: float, y: float, u_ff: float, Ts: float
) -> float:
    """One PID sample: returns the saturated force command [N] and updates ``cs``.

    ``u_ff`` is an external feedforward force [N] (e.g. friction compensation), added
    before the saturation so that the anti-windup sees it.
    """
    kp, ki, kd, tf, u_max, tt, m_ff, d_ff = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
    e = r - y
    if cs[3] != 0.0:
        # First sample: no derivative kick from an unknown previous error.
        cs[2] = e
        cs[3] = 0.0
    D = (tf * cs[1] + kd * (e - cs[2])) / (tf + Ts)
    u = u_ff + m_ff * a_ref + d_ff * v_ref + kp * e + cs[0] + D
    u_sat = u_max if u > u_max else (-u_max if u < -u_max else u)
    cs[0] += ki * Ts * e + (Ts / tt) * (u_sat - u)
    cs[1] = D
    cs[2] = e
    return u_sat


