"""Bristle model of Haessig and Friedland (1991), deterministic form.

D. A. Haessig and B. Friedland, "On the modeling and simulation of friction", J. Dyn.
Sys., Meas., Control 113 (1991) 354-362; described in the survey of Olsson, Astrom,
Canudas de Wit, Gafvert and Lischinsky, "Friction models and friction compensation",
European Journal of Control 4 (1998).

The contact is ``N`` bristles of stiffness ``sigma_0``. Bristle i is bonded at ``b_i``
and carries ``sigma_0 (x - b_i)`` while its strain ``|x - b_i| < delta_s``; when the
strain reaches ``delta_s`` the bond snaps and re-forms at zero strain (the published
model re-forms it at a random place; here it re-forms where the bristle stands, which
makes the model deterministic). The friction force is

    F = sigma_0 * sum_i (x - b_i) + sigma_2 v.

At rest the initial strains are spread uniformly over ``(-delta_s/2, delta_s/2)`` (zero
force). Known behaviour, all independent of the speed (the model is rate independent):
pre-sliding stiffness ``N sigma_0`` from rest; in sliding a sawtooth of mean
``N sigma_0 delta_s / 2`` and peak-to-peak ripple ``sigma_0 delta_s`` (one bristle
snapping) with period ``delta_s / N`` in displacement, the model's known drawback.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.kernels import friction as kernels
from ident.models.base import KernelDriven, number, take
from ident.models.parameters import ParameterSpec, check_values
from ident.models.static import COULOMB_VISCOUS_PARAMETERS, CoulombViscous

BRISTLE_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("N", "-", 1.0, 1e5, 20.0, "number of bristles (an integer)"),
    ParameterSpec("sigma_0", "N/m", 1e-3, 1e12, 5e5, "stiffness of one bristle"),
    ParameterSpec("delta_s", "m", 1e-12, 1.0, 4e-6, "strain at which a bristle's bond snaps"),
    COULOMB_VISCOUS_PARAMETERS[1],
)


@dataclass(frozen=True)
class Bristle(KernelDriven):
    """Deterministic bristle model (Haessig and Friedland 1991).

    Parameters
    ----------
    N : int
        Number of bristles [-].
    sigma_0 : float
        Stiffness of one bristle [N/m].
    delta_s : float
        Strain at which a bond snaps [m].
    sigma_2 : float
        Viscous coefficient [N s/m].

    Examples
    --------
    >>> m = Bristle(N=20, sigma_0=5e5, delta_s=4e-6, sigma_2=0.0)
    >>> m.static.F_c  # mean sliding force N sigma_0 delta_s / 2
    20.0
    >>> r = m.simulate_displacement([0.0, 1.0], [0.0, 1e-6])  # pre-sliding: N sigma_0 x
    >>> round(float(r.force[-1]), 9)
    10.0
    """

    N: int = 20
    sigma_0: float = 5e5
    delta_s: float = 4e-6
    sigma_2: float = 50.0

    MODEL = "bristle"
    KIND = kernels.BRISTLE
    PARAMETERS = BRISTLE_PARAMETERS

    def __post_init__(self) -> None:
        if isinstance(self.N, bool) or not float(self.N).is_integer():
            raise InputError(f"The 'N' parameter must be an int in [1, 100000]. Got {self.N!r} instead.")
        check_values(self, BRISTLE_PARAMETERS)
        object.__setattr__(self, "N", int(self.N))

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> Bristle:
        """The model from ``N``, ``sigma_0``, ``delta_s`` and ``sigma_2``; every one required.

        Examples
        --------
        >>> Bristle.from_parameters(Bristle().parameters()) == Bristle()
        True
        """
        got = take(values, [spec.name for spec in BRISTLE_PARAMETERS], cls.MODEL)
        return cls(**{name: number(value, name) for name, value in got.items()})  # type: ignore[arg-type]

    def parameters(self) -> dict[str, Any]:
        """Parameter values by name (``N`` as an int)."""
        return {"N": int(self.N), "sigma_0": float(self.sigma_0), "delta_s": float(self.delta_s),
                "sigma_2": float(self.sigma_2)}

    def initial_strains(self) -> list[float]:
        """Strains at rest [m]: ``delta_s ((i + 1/2) / N - 1/2)``, uniform, summing to zero."""
        n = self.N
        return [self.delta_s * ((i + 0.5) / n - 0.5) for i in range(n)]

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form: ``(BRISTLE, [static block, N, sigma_0, delta_s], strains)``."""
        static = [0.0, 0.0, 1.0, 1.0, float(self.sigma_2)] * 2
        return self.KIND, static + [float(self.N), float(self.sigma_0), float(self.delta_s)], self.initial_strains()

    @property
    def static(self) -> CoulombViscous:
        """Mean sliding force ``N sigma_0 delta_s / 2`` and the viscous term."""
        return CoulombViscous(F_c=self.N * self.sigma_0 * self.delta_s / 2.0, sigma_2=float(self.sigma_2))

    @property
    def contact_stiffness(self) -> float:
        """Pre-sliding stiffness with every bristle bonded, ``N sigma_0`` [N/m]."""
        return float(self.N * self.sigma_0)

    @property
    def ripple(self) -> float:
        """Peak-to-peak force ripple in sliding, one bristle's ``sigma_0 delta_s`` [N]."""
        return float(self.sigma_0 * self.delta_s)

    @property
    def ripple_period(self) -> float:
        """Displacement between two snaps in sliding, ``delta_s / N`` [m]."""
        return float(self.delta_s / self.N)

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Mean sliding force ``N sigma_0 delta_s / 2 sgn(v) + sigma_2 v`` [N] (the ripple averaged out)."""
        return self.static.force(v)

    def presliding_range(self) -> float:
        """Displacement from rest before the first snap, ``delta_s (1 + 1/N) / 2`` [m]."""
        return float(self.delta_s * (1.0 + 1.0 / self.N) / 2.0)
