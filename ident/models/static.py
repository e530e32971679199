"""Static (steady-state) friction maps: Coulomb-viscous and Stribeck.

Sign convention: friction opposes motion and is reported with the sign of
the velocity, so that ``F_motor = mass * a + F_ss(v) + offset``.

    s(v)    = sgn(v) * [F_c + (F_s - F_c) * exp(-|v / v_s|^delta)]
    F_ss(v) = s(v) + sigma_2 * v
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.kernels.friction import STATIC
from ident.models.base import KernelDriven, number, take
from ident.models.parameters import ParameterSpec, check_values

SIDES = ("_pos", "_neg")

STRIBECK_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("F_c", "N", 0.0, math.inf, 20.0, "Coulomb friction level in gross sliding"),
    ParameterSpec("F_s", "N", 0.0, math.inf, 25.0, "static (break-away) friction level at zero speed"),
    ParameterSpec("v_s", "m/s", 1e-7, 10.0, 2e-3, "Stribeck velocity: speed scale of the drop from F_s to F_c"),
    ParameterSpec("delta", "-", 0.2, 5.0, 2.0, "Stribeck shape exponent"),
    ParameterSpec("sigma_2", "N s/m", 0.0, math.inf, 50.0, "viscous friction coefficient"),
)

COULOMB_VISCOUS_PARAMETERS: tuple[ParameterSpec, ...] = (
    STRIBECK_PARAMETERS[0],
    STRIBECK_PARAMETERS[4],
)


def stribeck_curve(
    v: ArrayLike, F_c: float, F_s: float, v_s: float, delta: float, sigma_2: float
) -> NDArray[np.float64]:
    """Signed steady-state friction ``F_ss(v)`` of a symmetric Stribeck map [N].

    Parameters
    ----------
    v : array_like
        Velocity [m/s].
    F_c, F_s : float
        Coulomb and static friction levels [N].
    v_s : float
        Stribeck velocity [m/s].
    delta : float
        Shape exponent [-].
    sigma_2 : float
        Viscous coefficient [N s/m].

    Returns
    -------
    ndarray
        Friction force [N], with the sign of ``v`` (zero at ``v = 0``).

    Examples
    --------
    >>> stribeck_curve([-1e-9, 0.0, 1e-9], 20.0, 25.0, 2e-3, 2.0, 50.0).round(3)
    array([-25.,   0.,  25.])
    """
    v = np.asarray(v, dtype=float)
    level = F_c + (F_s - F_c) * np.exp(-np.abs(v / v_s) ** delta)
    return np.sign(v) * level + sigma_2 * v


_StaticT = TypeVar("_StaticT", bound="_Static")


def side_parameters(static: Any, v: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    """Per-sample ``(F_c, F_s, v_s, delta, sigma_2)`` of the side each velocity is on.

    The vectorised reading of a static map's kernel block (positive side for ``v >= 0``),
    for fits that need the levels element by element.

    Parameters
    ----------
    static : static map
        Anything with ``kernel_params()`` (Stribeck, asymmetric or Coulomb-viscous).
    v : array_like
        Velocity [m/s].

    Examples
    --------
    >>> F_c, F_s, v_s, delta, sigma_2 = side_parameters(Stribeck(), [-1.0, 1.0])
    >>> F_c.tolist(), sigma_2.tolist()
    ([20.0, 20.0], [50.0, 50.0])
    """
    p = np.asarray(static.kernel_params(), dtype=float)
    pos = np.asarray(v, dtype=float) >= 0
    return tuple(np.where(pos, p[i], p[i + 5]) for i in range(5))


class _Static(KernelDriven):
    """What the three static maps share: they are their own static part and have no state."""

    def force(self, v: ArrayLike) -> NDArray[np.float64]:  # pragma: no cover - defined by each map
        raise NotImplementedError

    def kernel_params(self) -> NDArray[np.float64]:  # pragma: no cover - defined by each map
        raise NotImplementedError

    @property
    def static(self: _StaticT) -> _StaticT:
        """The static part of a static map: the map itself."""
        return self

    @property
    def contact_stiffness(self) -> float:
        """A static map has no pre-sliding spring: 0 N/m."""
        return 0.0

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady sliding force, the map itself [N]."""
        return self.force(v)

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form ``(STATIC, kernel_params, [])`` (no state)."""
        return STATIC, [float(value) for value in self.kernel_params()], []


@dataclass(frozen=True)
class Stribeck(_Static):
    """Symmetric Stribeck map with viscous friction.

    Parameters
    ----------
    F_c : float
        Coulomb friction level [N].
    F_s : float
        Static friction level [N].
    v_s : float
        Stribeck velocity [m/s].
    delta : float
        Stribeck shape exponent [-].
    sigma_2 : float
        Viscous coefficient [N s/m].

    Examples
    --------
    >>> m = Stribeck(F_c=20.0, F_s=25.0, v_s=2e-3, delta=2.0, sigma_2=50.0)
    >>> float(m.force(0.1))
    25.0
    >>> float(m.force(-2e-3)).__round__(3)
    -21.939
    """

    F_c: float = 20.0
    F_s: float = 25.0
    v_s: float = 2e-3
    delta: float = 2.0
    sigma_2: float = 50.0

    MODEL = "stribeck"
    PARAMETERS = STRIBECK_PARAMETERS

    def __post_init__(self) -> None:
        check_values(self, STRIBECK_PARAMETERS)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> Stribeck | AsymmetricStribeck:
        """The map from values by name; ``_pos``/``_neg`` names give an :class:`AsymmetricStribeck`.

        Every parameter is required (no defaults); an unknown name raises InputError.

        Examples
        --------
        >>> Stribeck.from_parameters({"F_c": 20.0, "F_s": 25.0, "delta": 2.0, "sigma_2": 50.0})
        Traceback (most recent call last):
        ...
        ident.errors.InputError: The 'v_s' parameter of model 'stribeck' is missing.
        """
        if any(name.endswith(SIDES) for name in values):
            return AsymmetricStribeck.from_parameters(values)
        names = [spec.name for spec in STRIBECK_PARAMETERS]
        got = take(values, names, cls.MODEL)
        return cls(**{name: number(value, name) for name, value in got.items()})

    def stribeck(self, v: ArrayLike) -> NDArray[np.float64]:
        """Signed Stribeck part ``s(v)`` [N] (no viscous term)."""
        return stribeck_curve(v, self.F_c, self.F_s, self.v_s, self.delta, 0.0)

    def force(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady-state friction ``F_ss(v) = s(v) + sigma_2 v`` [N]."""
        return stribeck_curve(v, self.F_c, self.F_s, self.v_s, self.delta, self.sigma_2)

    def parameters(self) -> dict[str, float]:
        """Parameter values by name (model-file keys)."""
        return {spec.name: float(getattr(self, spec.name)) for spec in STRIBECK_PARAMETERS}

    def kernel_params(self) -> NDArray[np.float64]:
        """Flat vector used by the simulation kernels: positive then negative side."""
        side = [self.F_c, self.F_s, self.v_s, self.delta, self.sigma_2]
        return np.array(side + side, dtype=float)

    @property
    def peak(self) -> float:
        """Largest Stribeck level ``max(F_s, F_c)`` [N] (the break-away force)."""
        return max(self.F_s, self.F_c)


@dataclass(frozen=True)
class AsymmetricStribeck(_Static):
    """Direction-dependent Stribeck map: one :class:`Stribeck` per direction.

    The negative side holds magnitudes; ``force(v)`` is negative for ``v < 0``.

    Examples
    --------
    >>> m = AsymmetricStribeck(Stribeck(20, 20, 1, 1, 160), Stribeck(21, 21, 1, 1, 240))
    >>> m.force([0.1, -0.1]).round(2)
    array([ 36., -45.])
    >>> sorted(m.parameters())[:3]
    ['F_c_neg', 'F_c_pos', 'F_s_neg']
    """

    positive: Stribeck
    negative: Stribeck

    MODEL = "stribeck"
    PARAMETERS = STRIBECK_PARAMETERS

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> AsymmetricStribeck:
        """The map from ``F_c_pos``, ``F_c_neg``, ... (every one required, no unknown names)."""
        names = [spec.name + suffix for suffix in SIDES for spec in STRIBECK_PARAMETERS]
        got = {name: number(value, name) for name, value in take(values, names, cls.MODEL).items()}
        sides = [Stribeck(**{spec.name: got[spec.name + suffix] for spec in STRIBECK_PARAMETERS}) for suffix in SIDES]
        return cls(*sides)

    def stribeck(self, v: ArrayLike) -> NDArray[np.float64]:
        """Signed Stribeck part ``s(v)`` [N]."""
        v = np.asarray(v, dtype=float)
        return np.where(v >= 0, self.positive.stribeck(v), self.negative.stribeck(v))

    def force(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady-state friction [N]."""
        v = np.asarray(v, dtype=float)
        return np.where(v >= 0, self.positive.force(v), self.negative.force(v))

    def parameters(self) -> dict[str, float]:
        """Parameter values by name, with ``_pos`` and ``_neg`` suffixes."""
        out: dict[str, float] = {}
        for suffix, side in (("_pos", self.positive), ("_neg", self.negative)):
            out.update({k + suffix: v for k, v in side.parameters().items()})
        return out

    def kernel_params(self) -> NDArray[np.float64]:
        """Flat vector used by the simulation kernels: positive then negative side."""
        return np.concatenate([self.positive.kernel_params()[:5], self.negative.kernel_params()[:5]])

    @property
    def peak(self) -> float:
        """Largest Stribeck level of both directions [N]."""
        return max(self.positive.peak, self.negative.peak)


@dataclass(frozen=True)
class CoulombViscous(_Static):
    """Coulomb plus viscous friction: ``F = F_c sgn(v) + sigma_2 v``.

    Parameters
    ----------
    F_c : float
        Coulomb friction level [N].
    sigma_2 : float
        Viscous coefficient [N s/m].

    Examples
    --------
    >>> CoulombViscous(20.0, 200.0).force([-0.1, 0.0, 0.1]).round(1)
    array([-40.,   0.,  40.])
    """

    F_c: float = 20.0
    sigma_2: float = 50.0

    MODEL = "coulomb-viscous"
    PARAMETERS = COULOMB_VISCOUS_PARAMETERS

    def __post_init__(self) -> None:
        check_values(self, COULOMB_VISCOUS_PARAMETERS)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> CoulombViscous | AsymmetricStribeck:
        """The map from ``F_c`` and ``sigma_2`` (or both with ``_pos``/``_neg``: then the
        :class:`AsymmetricStribeck` with ``F_s = F_c`` in each direction, the same map).

        Examples
        --------
        >>> CoulombViscous.from_parameters({"F_c": 20.0, "sigma_2": 50.0})
        CoulombViscous(F_c=20.0, sigma_2=50.0)
        """
        names = [spec.name for spec in COULOMB_VISCOUS_PARAMETERS]
        if any(name.endswith(SIDES) for name in values):
            sided = [name + suffix for suffix in SIDES for name in names]
            got = {name: number(value, name) for name, value in take(values, sided, cls.MODEL).items()}
            pos, neg = (cls(**{name: got[name + suffix] for name in names}).to_stribeck() for suffix in SIDES)
            return AsymmetricStribeck(pos, neg)
        got = take(values, names, cls.MODEL)
        return cls(**{name: number(value, name) for name, value in got.items()})

    def to_stribeck(self) -> Stribeck:
        """The same map as a :class:`Stribeck` with ``F_s = F_c``."""
        return Stribeck(F_c=self.F_c, F_s=self.F_c, v_s=1.0, delta=1.0, sigma_2=self.sigma_2)

    def stribeck(self, v: ArrayLike) -> NDArray[np.float64]:
        """Signed Coulomb part [N]."""
        return self.F_c * np.sign(np.asarray(v, dtype=float))

    def force(self, v: ArrayLike) -> NDArray[np.float64]:
        """Friction force [N]."""
        v = np.asarray(v, dtype=float)
        return self.F_c * np.sign(v) + self.sigma_2 * v

    def parameters(self) -> dict[str, float]:
        """Parameter values by name."""
        return {"F_c": float(self.F_c), "sigma_2": float(self.sigma_2)}

    def kernel_params(self) -> NDArray[np.float64]:
        """Flat vector used by the simulation kernels."""
        return self.to_stribeck().kernel_params()

    @property
    def peak(self) -> float:
        """Coulomb level [N]."""
        return self.F_c


StaticMap = Stribeck | AsymmetricStribeck | CoulombViscous

STRIBECK_ONLY = tuple(spec.name for spec in STRIBECK_PARAMETERS if spec not in COULOMB_VISCOUS_PARAMETERS)


def static_from_parameters(values: Mapping[str, Any], model: str = "stribeck") -> StaticMap:
    """The static map of a set of values: Stribeck when any Stribeck-only name is present
    (``F_s``, ``v_s``, ``delta``, with or without direction suffix), else Coulomb-viscous.

    Examples
    --------
    >>> static_from_parameters({"F_c": 20.0, "sigma_2": 50.0})
    CoulombViscous(F_c=20.0, sigma_2=50.0)
    >>> static_from_parameters({"F_c": 20.0, "F_s": 25.0, "sigma_2": 50.0, "delta": 2.0}, "gms")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'v_s' parameter of model 'gms' is missing.
    """
    stribeck = any(name.removesuffix("_pos").removesuffix("_neg") in STRIBECK_ONLY for name in values)
    cls = Stribeck if stribeck else CoulombViscous
    try:
        return cls.from_parameters(values)
    except ValueError as exc:
        raise InputError(str(exc).replace(f"model '{cls.MODEL}'", f"model '{model}'")) from None


def with_values(model: Stribeck, **values: float) -> Stribeck:
    """Return a copy of ``model`` with some parameters replaced (validated again).

    Examples
    --------
    >>> with_values(Stribeck(), F_c=18.0).F_c
    18.0
    """
    return replace(model, **values)
