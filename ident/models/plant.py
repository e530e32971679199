"""The axis plant: ``mass * a = F_motor - damping * v - F_friction``."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ident.errors import InputError
from ident.models.dynamic import GMS, FrictionModel
from ident.models.parameters import ParameterSpec, check_values

PLANT_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("mass", "kg", 1e-6, 1e6, 20.0, "moving mass of the axis", "moment of inertia of the joint"),
    ParameterSpec("damping", "N s/m", 0.0, 1e7, 0.0, "linear damping of the plant, apart from friction"),
    ParameterSpec("force_limit", "N", 0.0, math.inf, 400.0, "motor force saturation, |F_motor| <= force_limit",
                  "motor torque saturation, |tau_motor| <= force_limit"),
)


@dataclass(frozen=True)
class AxisPlant:
    """One axis: rigid mass with linear damping, friction and a force-limited motor.

    Parameters
    ----------
    mass : float
        Moving mass [kg].
    damping : float
        Linear damping apart from friction [N s/m].
    friction : FrictionModel
        Friction model of the contact.
    force_limit : float
        Motor force saturation [N].

    Examples
    --------
    >>> AxisPlant().mass, AxisPlant().friction.n_elements
    (20.0, 4)
    """

    mass: float = 20.0
    damping: float = 0.0
    friction: FrictionModel = GMS()
    force_limit: float = 400.0

    def __post_init__(self) -> None:
        check_values(self, PLANT_PARAMETERS, finite=False)
        if not callable(getattr(self.friction, "kernel", None)):
            raise InputError(f"The 'friction' parameter must be a friction model (e.g. GMS, Stribeck). "
                             f"Got {self.friction!r} instead.")


def default_axis() -> AxisPlant:
    """The default illustrative linear-motor axis (not from a paper; see README).

    20 kg moving mass, Stribeck friction F_c = 20 N, F_s = 25 N, v_s = 2 mm/s,
    delta = 2, sigma_2 = 50 N s/m, and a 4-element GMS whose elements break at
    1, 3, 8 and 20 um (pre-sliding range 1-20 um) with C = 2000 N/s.
    """
    return AxisPlant()
