"""Dynamic friction models: Dahl, LuGre, rate-independent Maxwell-slip and GMS.

Each model is a frozen dataclass of its own parameters plus a static map
(:mod:`ident.models.static`) for the levels it needs. Each one

* gives the flat kernel form used by the simulation engine (:meth:`kernel`),
* steps from a state (:meth:`step`),
* is driven by a displacement record ``x(t)`` (:meth:`simulate_displacement`) or a
  velocity record (:meth:`simulate_velocity`) and returns the friction force.

Each one also satisfies :class:`ident.models.base.FrictionModel` and checks its own
parameter table when built. Kernel equations: :mod:`ident.kernels.friction`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.kernels import friction as kernels
from ident.kernels.layout import state_size
from ident.models.base import FrictionModel, KernelDriven, number, numbers, take
from ident.models.parameters import ParameterSpec, as_floats, check_values
from ident.models.static import (
    COULOMB_VISCOUS_PARAMETERS,
    SIDES,
    STRIBECK_PARAMETERS,
    CoulombViscous,
    StaticMap,
    Stribeck,
    static_from_parameters,
)

LUGRE_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("sigma_0", "N/m", 1.0, 1e12, 1e7, "bristle (pre-sliding) stiffness"),
    ParameterSpec("sigma_1", "N s/m", 0.0, 1e9, 3000.0, "bristle micro-damping"),
)
DAHL_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("sigma_0", "N/m", 1.0, 1e12, 1e7, "stiffness at a reversal, dF/dx at F = 0"),
    ParameterSpec("delta_d", "-", 0.1, 5.0, 1.0, "Dahl shape exponent"),
)
MAXWELL_SLIP_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("k", "N/m", 0.0, 1e12, 1e7, "stiffness of each elasto-plastic element (list)"),
    ParameterSpec("W", "N", 0.0, 1e6, 10.0, "slip force of each element (list)"),
    COULOMB_VISCOUS_PARAMETERS[1],
)
GMS_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("k", "N/m", 0.0, 1e12, 1e7, "stiffness of each Maxwell-slip element (list)"),
    ParameterSpec("alpha", "-", 0.0, 1.0, 0.25, "weight of each element in the Stribeck level, sum 1 (list)"),
    ParameterSpec("W", "N", 0.0, 1e6, 10.0, "break-away force of each element, alpha_i F_s (list)",
                  "break-away torque of each element, alpha_i F_s (list)"),
    ParameterSpec("C", "N/s", 1e-3, 1e9, 2000.0,
                  "attraction parameter: rate at which slipping elements approach alpha_i s(v)"),
)


def _as_kernel_static(static: StaticMap) -> list[float]:
    return [float(value) for value in static.kernel_params()]


STATIC_NAMES = tuple(spec.name for spec in STRIBECK_PARAMETERS) + tuple(
    spec.name + suffix for suffix in SIDES for spec in STRIBECK_PARAMETERS
)
"""Every name a static part may carry in a model file."""


class _Dynamic(KernelDriven):
    """Shared code of the dynamic models (kernel form defined by subclasses)."""

    KIND: int
    MODEL: str
    PARAMETERS: tuple[ParameterSpec, ...]

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form: ``(kind, parameter list, initial state list)``."""
        p = self._kernel_params()
        return self.KIND, p, [0.0] * state_size(self.KIND, p)

    def _kernel_params(self) -> list[float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _own(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def parameters(self) -> dict[str, Any]:
        """Every parameter value by model-file name: the static part's, then the model's own."""
        static: StaticMap = self.static  # type: ignore[attr-defined]
        return {**static.parameters(), **self._own()}

    @classmethod
    def _split(cls, values: Mapping[str, Any], own: tuple[str, ...]) -> tuple[dict[str, Any], StaticMap]:
        """The model's own values (each required) and the static map of the others."""
        take(values, [], cls.MODEL, known=own + STATIC_NAMES)
        mine = take({k: v for k, v in values.items() if k in own}, own, cls.MODEL)
        rest = {k: v for k, v in values.items() if k not in own}
        return mine, static_from_parameters(rest, cls.MODEL)


@dataclass(frozen=True)
class Dahl(_Dynamic):
    """Dahl model: ``dF/dx = sigma_0 |u|^delta_d sgn(u)``, ``u = 1 - F sgn(v) / F_c``.

    Parameters
    ----------
    sigma_0 : float
        Stiffness at a reversal [N/m].
    delta_d : float
        Shape exponent [-].
    static : StaticMap
        Supplies the limit force ``F_c`` [N] and ``sigma_2`` [N s/m].

    Examples
    --------
    >>> m = Dahl(sigma_0=1e6, delta_d=1.0, static=CoulombViscous(F_c=1.0, sigma_2=0.0))
    >>> r = m.simulate_displacement([0.0, 1.0], [0.0, 1e-6], substeps=100)
    >>> round(float(r.force[-1]), 4)  # 1 - exp(-sigma_0 x / F_c)
    0.6321
    """

    sigma_0: float = 1e7
    delta_d: float = 1.0
    static: StaticMap = Stribeck()

    MODEL = "dahl"
    KIND = kernels.DAHL
    PARAMETERS = DAHL_PARAMETERS

    def __post_init__(self) -> None:
        check_values(self, DAHL_PARAMETERS)
        _check_levels(self.static, "Dahl")

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> Dahl:
        """Dahl from values by name (:meth:`parameters`); every one required.

        Examples
        --------
        >>> Dahl.from_parameters(Dahl().parameters()) == Dahl()
        True
        """
        own, static = cls._split(values, ("sigma_0", "delta_d"))
        return cls(**{name: number(value, name) for name, value in own.items()}, static=static)

    @property
    def contact_stiffness(self) -> float:
        """Stiffness at a reversal ``sigma_0`` [N/m]."""
        return float(self.sigma_0)

    def _kernel_params(self) -> list[float]:
        return _as_kernel_static(self.static) + [float(self.sigma_0), float(self.delta_d)]

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady sliding force ``F_c sgn(v) + sigma_2 v`` [N]."""
        v = np.asarray(v, dtype=float)
        p = self._kernel_params()
        return np.where(v >= 0, p[0] * np.sign(v) + p[4] * v, p[5] * np.sign(v) + p[9] * v)

    def _own(self) -> dict[str, Any]:
        return {"sigma_0": float(self.sigma_0), "delta_d": float(self.delta_d)}


@dataclass(frozen=True)
class LuGre(_Dynamic):
    """LuGre model (Canudas de Wit et al. 1995).

    ``dz/dt = v - sigma_0 |v| z / |s(v)|``, ``F = sigma_0 z + sigma_1 dz/dt + sigma_2 v``.

    Parameters
    ----------
    sigma_0 : float
        Bristle stiffness [N/m].
    sigma_1 : float
        Bristle damping [N s/m].
    static : StaticMap
        Stribeck part ``s(v)`` and ``sigma_2``.

    Examples
    --------
    >>> m = LuGre.canudas_1995()
    >>> round(float(m.steady_state(0.01)), 4) == round(float(m.static.force(0.01)), 4)
    True
    """

    sigma_0: float = 1e7
    sigma_1: float = 3000.0
    static: StaticMap = Stribeck()

    MODEL = "lugre"
    KIND = kernels.LUGRE
    PARAMETERS = LUGRE_PARAMETERS

    @classmethod
    def canudas_1995(cls) -> LuGre:
        """The published parameters of Canudas de Wit et al. (1995), Table I."""
        static = Stribeck(F_c=1.0, F_s=1.5, v_s=0.001, delta=2.0, sigma_2=0.4)
        return cls(sigma_0=1e5, sigma_1=math.sqrt(1e5), static=static)

    def __post_init__(self) -> None:
        check_values(self, LUGRE_PARAMETERS)
        _check_levels(self.static, "LuGre")

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> LuGre:
        """LuGre from values by name (:meth:`parameters`); every one required.

        Examples
        --------
        >>> LuGre.from_parameters({**Stribeck().parameters(), "sigma_0": 1e7})
        Traceback (most recent call last):
        ...
        ident.errors.InputError: The 'sigma_1' parameter of model 'lugre' is missing.
        """
        own, static = cls._split(values, ("sigma_0", "sigma_1"))
        return cls(**{name: number(value, name) for name, value in own.items()}, static=static)

    @property
    def contact_stiffness(self) -> float:
        """Bristle stiffness ``sigma_0`` [N/m]."""
        return float(self.sigma_0)

    def _kernel_params(self) -> list[float]:
        return _as_kernel_static(self.static) + [float(self.sigma_0), float(self.sigma_1)]

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady sliding force, equal to the static map [N]."""
        return self.static.force(v)

    def _own(self) -> dict[str, Any]:
        return {"sigma_0": float(self.sigma_0), "sigma_1": float(self.sigma_1)}


def _check_levels(static: StaticMap, model: str) -> None:
    """The relaxation laws divide by |s(v)|: both directions need a positive friction level."""
    if not callable(getattr(static, "kernel_params", None)):
        raise InputError(f"The 'static' parameter of {model} must be a static friction map (Stribeck, "
                         f"AsymmetricStribeck or CoulombViscous). Got {static!r} instead.")
    p = static.kernel_params()
    if min(p[0], p[1], p[5], p[6]) <= 0:
        raise InputError(f"{model} needs positive friction levels F_c and F_s in both directions; got {static!r}")


def _check_elements(k: tuple[float, ...], other: tuple[float, ...], other_name: str) -> None:
    if len(k) < 1 or len(k) != len(other):
        raise InputError(f"The 'k' and '{other_name}' parameters must be non-empty lists of the same length. "
                         f"Got {len(k)} and {len(other)} values instead.")
    for name, values in (("k", k), (other_name, other)):
        if any((not math.isfinite(value)) or value < 0 for value in values):
            raise InputError(f"The '{name}' parameter must be a list of finite numbers >= 0. Got {list(values)!r} "
                             "instead.")


def _check_list(values: tuple[float, ...], spec: ParameterSpec) -> None:
    """Every element of a list parameter within its table row's bounds."""
    for value in values:
        if not (spec.lower <= value <= spec.upper):
            raise InputError(f"The '{spec.name}' parameter must be a list of finite numbers in [{spec.lower:g}, "
                             f"{spec.upper:g}] {spec.unit}. Got {list(values)!r} instead.")


def virgin_curve(d: ArrayLike, k: ArrayLike, W: ArrayLike) -> NDArray[np.float64]:
    """Virgin curve of elasto-plastic elements, ``F_vc(d) = sum_i min(k_i d, W_i)`` [N].

    Parameters
    ----------
    d : array_like
        Displacement from rest or from a reversal, ``d >= 0`` [m].
    k : array_like
        Element stiffnesses [N/m].
    W : array_like
        Element slip forces [N].

    Examples
    --------
    >>> virgin_curve([0.0, 1e-6, 1e-3], k=[1e7, 1e6], W=[5.0, 5.0]).tolist()  # min(10, 5) + min(1, 5)
    [0.0, 6.0, 10.0]
    """
    d = np.asarray(d, dtype=float)[..., None]
    return np.minimum(np.asarray(k, dtype=float) * d, np.asarray(W, dtype=float)).sum(axis=-1)


@dataclass(frozen=True)
class MaxwellSlip(_Dynamic):
    """Rate-independent Maxwell-slip model: N elasto-plastic elements in parallel.

    Parameters
    ----------
    k : tuple of float
        Element stiffnesses [N/m].
    W : tuple of float
        Element slip forces [N].
    sigma_2 : float
        Viscous coefficient [N s/m] (0 for a purely rate-independent model).

    Examples
    --------
    >>> m = MaxwellSlip(k=(1e7, 1e6), W=(5.0, 5.0))
    >>> r = m.simulate_displacement([0.0, 1.0], [0.0, 1e-6])
    >>> float(r.force[-1]), float(m.virgin_curve(1e-6))  # min(10, 5) + min(1, 5)
    (6.0, 6.0)
    """

    k: tuple[float, ...] = (1e7, 2.5e6, 6.25e5, 1.25e5)
    W: tuple[float, ...] = (10.0, 7.5, 5.0, 2.5)
    sigma_2: float = 0.0

    MODEL = "maxwell-slip"
    KIND = kernels.MAXWELL_SLIP
    PARAMETERS = MAXWELL_SLIP_PARAMETERS

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", as_floats(self.k, "k", MAXWELL_SLIP_PARAMETERS[0].unit))
        object.__setattr__(self, "W", as_floats(self.W, "W", MAXWELL_SLIP_PARAMETERS[1].unit))
        _check_elements(self.k, self.W, "W")
        _check_list(self.k, MAXWELL_SLIP_PARAMETERS[0])
        _check_list(self.W, MAXWELL_SLIP_PARAMETERS[1])
        check_values(self, MAXWELL_SLIP_PARAMETERS[2:])

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> MaxwellSlip:
        """Maxwell-slip from ``k``, ``W`` (lists) and ``sigma_2``; every one required.

        Examples
        --------
        >>> MaxwellSlip.from_parameters({"k": [1e7], "W": [5.0], "sigma_2": 0.0}).W
        (5.0,)
        """
        got = take(values, ("k", "W", "sigma_2"), cls.MODEL)
        return cls(k=numbers(got["k"], "k"), W=numbers(got["W"], "W"), sigma_2=number(got["sigma_2"], "sigma_2"))

    def parameters(self) -> dict[str, Any]:
        """Parameter values by name (lists for the elements)."""
        return {"k": list(self.k), "W": list(self.W), "sigma_2": float(self.sigma_2)}

    @property
    def static(self) -> CoulombViscous:
        """The steady sliding map: every element at its slip force, ``sum W sgn(v) + sigma_2 v``."""
        return CoulombViscous(F_c=float(sum(self.W)), sigma_2=float(self.sigma_2))

    @property
    def contact_stiffness(self) -> float:
        """Pre-sliding stiffness at a reversal ``sum k`` [N/m]."""
        return float(sum(self.k))

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady sliding force ``sum W sgn(v) + sigma_2 v`` [N]."""
        return self.static.force(v)

    def _kernel_params(self) -> list[float]:
        static = [0.0, 0.0, 1.0, 1.0, float(self.sigma_2)] * 2
        return static + [float(len(self.k)), *self.k, *self.W]

    def virgin_curve(self, d: ArrayLike) -> NDArray[np.float64]:
        """``sum_i min(k_i d, W_i)`` [N] at displacement ``d >= 0`` [m]."""
        return virgin_curve(d, self.k, self.W)


@dataclass(frozen=True)
class GMS(_Dynamic):
    """Generalized Maxwell-Slip model (Al-Bender, Lampaert, Swevers 2005), force-state form.

    Parameters
    ----------
    k : tuple of float
        Element stiffnesses [N/m].
    alpha : tuple of float
        Element weights [-]. The constructor normalises them to sum 1 (``(2, 1)`` gives
        ``(2/3, 1/3)``); a model file whose alpha does not sum to 1 is refused instead
        (:meth:`from_parameters`).
    C : float
        Attraction parameter [N/s].
    static : StaticMap
        Stribeck part ``s(v)`` (its level at zero speed sets ``W_i = alpha_i F_s``) and
        ``sigma_2``.

    Examples
    --------
    >>> m = GMS()
    >>> [round(w, 2) for w in m.W]
    [10.0, 7.5, 5.0, 2.5]
    >>> round(float(m.steady_state(0.01)), 3) == round(float(m.static.force(0.01)), 3)
    True
    """

    k: tuple[float, ...] = (1e7, 2.5e6, 6.25e5, 1.25e5)
    alpha: tuple[float, ...] = (0.4, 0.3, 0.2, 0.1)
    C: float = 2000.0
    static: StaticMap = Stribeck()

    MODEL = "gms"
    KIND = kernels.GMS
    PARAMETERS = GMS_PARAMETERS

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", as_floats(self.k, "k", GMS_PARAMETERS[0].unit))
        alpha = as_floats(self.alpha, "alpha", GMS_PARAMETERS[1].unit)
        _check_elements(self.k, alpha, "alpha")
        total = sum(alpha)
        if total <= 0:
            raise InputError("alpha must have a positive sum")
        object.__setattr__(self, "alpha", tuple(value / total for value in alpha))
        _check_list(self.k, GMS_PARAMETERS[0])
        _check_list(self.alpha, GMS_PARAMETERS[1])
        check_values(self, GMS_PARAMETERS[3:])
        _check_levels(self.static, "GMS")

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> GMS:
        """GMS from values by name (:meth:`parameters`), every one required, checked as a file is:

        ``alpha`` must sum to 1 (within 1e-9; no silent renormalisation: the weights are
        kept as given, so a written model reads back identical), each ``W_i``
        must equal ``alpha_i F_s`` (within 1e-9 of ``F_s``), and each ``k_i > 0``.

        Examples
        --------
        >>> values = GMS().parameters()
        >>> GMS.from_parameters(values) == GMS()
        True
        >>> GMS.from_parameters({**values, "alpha": [0.8, 0.6, 0.4, 0.2]})
        Traceback (most recent call last):
        ...
        ident.errors.InputError: The 'alpha' parameter must sum to 1. Got a sum of 2 instead.
        """
        own, static = cls._split(values, ("k", "alpha", "W", "C"))
        k, alpha, W = (numbers(own[name], name) for name in ("k", "alpha", "W"))
        if abs(sum(alpha) - 1.0) > 1e-9:
            raise InputError(f"The 'alpha' parameter must sum to 1. Got a sum of {sum(alpha):.12g} instead.")
        if any(value <= 0 for value in k):
            raise InputError(f"The 'k' parameter must be a list of positive stiffnesses in N/m. Got {list(k)!r} "
                             "instead.")
        model = cls(k=k, alpha=alpha, C=number(own["C"], "C"), static=static)
        # The weights as written (they sum to 1 to 1e-9): normalising again would move them by an ulp.
        object.__setattr__(model, "alpha", alpha)
        F_s = float(static.stribeck(1e-300))
        if len(W) != len(k) or any(abs(w - ref) > 1e-9 * F_s for w, ref in zip(W, model.W)):
            raise InputError(f"The 'W' parameter must be alpha_i F_s = {[float(f'{w:.12g}') for w in model.W]} N "
                             f"(F_s = {F_s:g} N). Got {list(W)!r} instead.")
        return model

    @property
    def contact_stiffness(self) -> float:
        """Pre-sliding stiffness at a reversal ``sum k`` [N/m]."""
        return float(sum(self.k))

    @classmethod
    def from_elements(cls, k: ArrayLike, W: ArrayLike, C: float, static: StaticMap) -> GMS:
        """GMS from virgin-curve elements ``(k_i, W_i)``: ``alpha_i = W_i / sum W``.

        In steady sliding the elements carry ``alpha_i s(v)``, so ``sum W`` must be the
        static map's break-away level ``F_s``; a mismatch beyond 1e-6 (relative) raises
        InputError rather than rescaling the elements silently.

        Examples
        --------
        >>> GMS.from_elements([1e7, 1e6], [15.0, 10.0], 2000.0, Stribeck()).alpha
        (0.6, 0.4)
        >>> GMS.from_elements([1e7], [20.0], 2000.0, Stribeck())
        Traceback (most recent call last):
        ...
        ident.errors.InputError: sum W = 20 N differs from the static map's F_s = 25 N; scale W or the static map
        """
        W = np.asarray(W, dtype=float)
        F_s = float(static.stribeck(1e-300))
        if abs(W.sum() - F_s) > 1e-6 * F_s:
            raise InputError(f"sum W = {W.sum():g} N differs from the static map's F_s = {F_s:g} N; "
                             "scale W or the static map")
        return cls(k=tuple(np.asarray(k, dtype=float)), alpha=tuple(W / W.sum()), C=C, static=static)

    @property
    def n_elements(self) -> int:
        """Number of elements N."""
        return len(self.k)

    @property
    def W(self) -> tuple[float, ...]:
        """Element break-away forces ``alpha_i F_s`` [N] (positive direction)."""
        F_s = float(self.static.stribeck(1e-300))
        return tuple(a * F_s for a in self.alpha)

    @property
    def break_displacements(self) -> tuple[float, ...]:
        """``Delta_i = W_i / k_i`` [m]: where element i starts to slip on the virgin curve."""
        return tuple(w / k if k > 0 else math.inf for w, k in zip(self.W, self.k))

    def _kernel_params(self) -> list[float]:
        return _as_kernel_static(self.static) + [float(self.C), float(self.n_elements), *self.k, *self.alpha]

    def virgin_curve(self, d: ArrayLike) -> NDArray[np.float64]:
        """Rate-independent virgin curve ``sum_i min(k_i d, W_i)`` [N] at ``d >= 0`` [m]."""
        return virgin_curve(d, self.k, self.W)

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady sliding force: ``sum_i alpha_i s(v) + sigma_2 v = F_ss(v)`` [N]."""
        return self.static.force(v)

    def _own(self) -> dict[str, Any]:
        return {"k": list(self.k), "alpha": list(self.alpha), "W": list(self.W), "C": float(self.C)}


def kernel_of(model: FrictionModel) -> tuple[int, list[float], list[float]]:
    """Kernel form ``(kind, parameters, initial state)`` of any friction model: ``model.kernel()``.

    Kept for existing callers; new code calls ``model.kernel()``.

    Examples
    --------
    >>> kind, p, st = kernel_of(Stribeck())
    >>> kind == kernels.STATIC, len(p), st
    (True, 10, [])
    """
    return model.kernel()
