"""Industrial cascade position control: position P, velocity PI, velocity and acceleration feedforward.

    v_dem = kp (r - y) + kvff v_ref
    u     = u_ff + kaff a_ref + kv (v_dem - v_hat) + I,    I[k+1] = I[k] + kv Ts / ti (v_dem - v_hat)
    v_hat = backward difference of the position, through a first-order filter of time constant tf

The structure of servo drives: an outer position loop feeding a velocity demand to an inner
velocity PI loop, the velocity measured as the backward difference of the encoder position.
The integrator stops while the command is saturated in the direction of the error
(conditional integration). Kernel state: ``[I, v_hat, y_prev, first]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ident.models.parameters import ParameterSpec, check_values, positive

CASCADE = 2
"""Controller kernel kind of the cascade."""

CASCADE_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("kp", "1/s", 0.0, math.inf, 125.7, "position gain: velocity demand per metre of error"),
    ParameterSpec("kv", "N s/m", 0.0, math.inf, 1.0e4, "velocity gain: command per m/s of velocity error"),
    ParameterSpec("ti", "s", 1e-9, math.inf, 8e-3, "integral time of the velocity PI"),
    ParameterSpec("kvff", "-", 0.0, math.inf, 1.0, "velocity feedforward factor on v_ref"),
    ParameterSpec("kaff", "kg", 0.0, math.inf, 20.0, "acceleration feedforward kaff a_ref"),
    ParameterSpec("tf", "s", 0.0, math.inf, 2e-4, "time constant of the velocity filter (0: raw backward difference)"),
    ParameterSpec("u_max", "N", 0.0, math.inf, 400.0, "output limit |u| <= u_max"),
)


VELOCITY_RATIO = 4.0
"""Velocity-loop over position-loop bandwidth of :meth:`CascadeController.from_bandwidth` [-]."""


@dataclass(frozen=True)
class CascadeController:
    """Cascade P / PI controller (see :data:`CASCADE_PARAMETERS` for units).

    Examples
    --------
    >>> c = CascadeController.from_bandwidth(mass=20.0, bandwidth_hz=20.0)
    >>> round(c.kp, 1), round(c.kv), round(c.ti * 1e3, 2)
    (125.7, 10053, 7.96)
    """

    kp: float
    kv: float
    ti: float
    kvff: float = 1.0
    kaff: float = 0.0
    tf: float = 0.0
    u_max: float = math.inf

    KIND = CASCADE
    PARAMETERS = CASCADE_PARAMETERS
    FASTEST_LOOP = ("bandwidth", VELOCITY_RATIO, f"velocity loop ({VELOCITY_RATIO:g} x bandwidth)")
    """Its fastest loop: the gain that places it, its bandwidth per unit of that gain [Hz], its name."""

    def __post_init__(self) -> None:
        check_values(self, CASCADE_PARAMETERS, finite=False)

    @classmethod
    def from_bandwidth(
        cls, mass: float, bandwidth_hz: float, damping: float = 0.0, u_max: float = 400.0,
        ratio: float = VELOCITY_RATIO, feedforward: bool = True,
    ) -> CascadeController:
        """Tune for a mass plant: position loop at ``bandwidth_hz``, velocity loop ``ratio`` times faster.

        With ``w = 2 pi bandwidth_hz`` and ``w_v = ratio w``: ``kp = w``, ``kv = mass w_v - damping``
        (velocity-loop crossover at ``w_v``), ``ti = 4 / w_v`` (integral corner a quarter of it:
        the usual drive setting), velocity filter ``tf = 1 / (10 w_v)``; with ``feedforward``,
        ``kvff = 1`` and ``kaff = mass``.

        Parameters
        ----------
        mass : float
            Moving mass [kg].
        bandwidth_hz : float
            Position-loop bandwidth [Hz].
        damping : float
            Plant damping [N s/m].
        u_max : float
            Output limit [N].
        ratio : float
            Velocity-loop over position-loop bandwidth [-].
        feedforward : bool
            Velocity and acceleration feedforward of the reference.

        Raises
        ------
        InputError
            A mass, bandwidth or ratio that is not a finite number > 0, or gains out of their
            bounds.
        """
        mass = positive(mass, "mass", "kg")
        damping = positive(damping, "damping", "N s/m", zero=True)
        w = 2.0 * math.pi * positive(bandwidth_hz, "bandwidth_hz", "Hz")
        w_v = positive(ratio, "ratio", "-") * w
        return cls(
            kp=w, kv=max(mass * w_v - damping, 0.0), ti=4.0 / w_v, kvff=1.0 if feedforward else 0.0,
            kaff=mass if feedforward else 0.0, tf=1.0 / (10.0 * w_v), u_max=u_max,
        )

    @classmethod
    def for_design(
        cls, mass: float, damping: float, u_max: float, gains: dict[str, float], name: str = "cascade"
    ) -> CascadeController:
        """Tuned on the design model with the ``bandwidth`` gain [Hz] (:meth:`from_bandwidth`)."""
        return cls.from_bandwidth(mass, gains["bandwidth"], damping, u_max=u_max)

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form ``(kind, parameters, initial state)``; state is ``[I, v_hat, y_prev, first]``."""
        p = [float(getattr(self, spec.name)) for spec in CASCADE_PARAMETERS]
        return CASCADE, p, [0.0, 0.0, 0.0, 1.0]


def cascade_step(
    c: list[float], cs: list[float], r: float, v_ref: float, a_ref: float, y: float, u_ff: float, Ts: float
) -> float:
    """One cascade sample: the saturated command, ``cs`` updated.

    Examples
    --------
    >>> cs = [0.0, 0.0, 0.0, 1.0]
    >>> cascade_step([10.0, 2.0, 0.1, 1.0, 0.0, 0.0, 100.0], cs, 1.0, 0.0, 0.0, 0.0, 0.0, 1e-3), cs[0]
    (20.0, 0.2)
    """
    kp, kv, ti, kvff, kaff, tf, u_max = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    if cs[3] != 0.0:
        cs[2] = y
        cs[3] = 0.0
    v_hat = (tf * cs[1] + (y - cs[2])) / (tf + Ts)
    cs[1] = v_hat
    cs[2] = y
    ev = kp * (r - y) + kvff * v_ref - v_hat
    u = u_ff + kaff * a_ref + kv * ev + cs[0]
    u_sat = u_max if u > u_max else (-u_max if u < -u_max else u)
    if u == u_sat or (u > u_sat) != (ev > 0.0):
        cs[0] += kv * Ts / ti * ev
    return u_sat
