"""Dynamic friction models: Dahl, LuGre, rate-independent Maxwell-slip and GMS.

Each model is a frozen dataclass of its own parameters plus a static map
(:mod:`ident.models.static`) for the levels it needs. Each one

* gives the flat kernel form used by the simulation engine (:meth:`kernel`),
* steps from a state (:meth:`step`),
* is driven by a displacement record ``x(t)`` (:meth:`simulate_displacement`) or a
  velocity record (:meth:`simulate_velocity`) and returns the friction force.

Equations and signs are those of DESIGN.md; see :mod:`ident.models.kernels`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.models import kernels
from ident.models.parameters import ParameterSpec
from ident.models.static import AsymmetricStribeck, CoulombViscous, StaticMap, Stribeck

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
)
GMS_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("k", "N/m", 0.0, 1e12, 1e7, "stiffness of each Maxwell-slip element (list)"),
    ParameterSpec("alpha", "-", 0.0, 1.0, 0.25, "weight of each element in the Stribeck level, sum 1 (list)"),
    ParameterSpec("W", "N", 0.0, 1e6, 10.0, "break-away force of each element, alpha_i F_s (list)"),
    ParameterSpec("C", "N/s", 1e-3, 1e9, 2000.0, "attraction parameter: rate at which slipping elements approach alpha_i s(v)"),
)


@dataclass(frozen=True)
class FrictionResponse:
    """Friction force along a driven record.

    Attributes
    ----------
    t : ndarray
        Time [s].
    x : ndarray
        Displacement [m].
    v : ndarray
        Velocity held over each interval, ``v[j]`` on ``[t[j], t[j+1]]`` [m/s]
        (the last value repeats).
    force : ndarray
        Friction force at ``t`` [N].
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    v: NDArray[np.float64]
    force: NDArray[np.float64]


def _as_kernel_static(static: StaticMap) -> list[float]:
    return [float(value) for value in static.kernel_params()]


class _Dynamic:
    """Shared driving code of the dynamic models (kernel form defined by subclasses)."""

    KIND: int

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form: ``(kind, parameter list, initial state list)``."""
        p = self._kernel_params()
        return self.KIND, p, [0.0] * kernels.state_size(self.KIND, p)

    def _kernel_params(self) -> list[float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def initial_state(self) -> NDArray[np.float64]:
        """State at rest with no pre-sliding memory."""
        return np.array(self.kernel()[2], dtype=float)

    def step(self, state: ArrayLike, v: float, dt: float) -> tuple[float, NDArray[np.float64]]:
        """Advance ``state`` over ``dt`` [s] at velocity ``v`` [m/s].

        Returns
        -------
        force : float
            Friction force at the end of the step [N].
        state : ndarray
            New state (the input is not modified).
        """
        kind, p, _ = self.kernel()
        st = [float(value) for value in np.asarray(state, dtype=float)]
        force = kernels.STEPS[kind](p, st, float(v), float(dt))
        return force, np.array(st)

    def simulate_velocity(
        self, t: ArrayLike, v: ArrayLike, substeps: int = 1, state: ArrayLike | None = None
    ) -> FrictionResponse:
        """Friction along a velocity record, ``v[j]`` held on ``[t[j], t[j+1]]``.

        Parameters
        ----------
        t : array_like
            Increasing time [s].
        v : array_like
            Velocity [m/s], same length as ``t``.
        substeps : int
            Kernel steps per interval (the stick-slip switch is located to one sub-step).
        state : array_like, optional
            Initial state (default: at rest, no memory).
        """
        t = np.asarray(t, dtype=float)
        v = np.asarray(v, dtype=float)
        x = np.concatenate([[0.0], np.cumsum(v[:-1] * np.diff(t))])
        return self._drive(t, x, v, substeps, state)

    def simulate_displacement(
        self, t: ArrayLike, x: ArrayLike, substeps: int = 1, state: ArrayLike | None = None
    ) -> FrictionResponse:
        """Friction along a displacement record ``x(t)`` (linear between samples).

        Parameters
        ----------
        t : array_like
            Increasing time [s].
        x : array_like
            Displacement [m], same length as ``t``.
        substeps : int
            Kernel steps per interval.
        state : array_like, optional
            Initial state (default: at rest, no memory).
        """
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        dt = np.diff(t)
        v = np.diff(x) / dt
        return self._drive(t, x, np.append(v, v[-1] if len(v) else 0.0), substeps, state)

    def _drive(
        self,
        t: NDArray[np.float64],
        x: NDArray[np.float64],
        v: NDArray[np.float64],
        substeps: int,
        state: ArrayLike | None,
    ) -> FrictionResponse:
        if t.ndim != 1 or t.shape != x.shape or len(t) < 2:
            raise ValueError("t and x (or v) must be 1-D arrays of the same length, at least 2")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        if substeps < 1:
            raise ValueError(f"The 'substeps' parameter must be an int >= 1. Got {substeps!r} instead.")
        kind, p, st = self.kernel()
        if state is not None:
            st = [float(value) for value in np.asarray(state, dtype=float)]
        # The compiled kernel when a C compiler is available (same numbers; the import is
        # lazy and ident.simulation.native imports nothing of the package).
        from ident.simulation import native

        lib = native.load()
        if lib is not None:
            forces = lib.drive(kind, p, st, v[:-1], np.diff(t) / substeps, int(substeps))
            return FrictionResponse(t=t, x=x, v=v, force=forces)
        step = kernels.STEPS[kind]
        h = np.repeat(np.diff(t) / substeps, substeps).tolist()
        vv = np.repeat(v[:-1], substeps).tolist()
        forces = np.empty(len(t))
        forces[0] = step(p, st, 0.0, 0.0)
        out = [step(p, st, vv[j], h[j]) for j in range(len(vv))]
        forces[1:] = out[substeps - 1 :: substeps]
        return FrictionResponse(t=t, x=x, v=v, force=forces)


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
        _check_levels(self.static, "Dahl")

    def _kernel_params(self) -> list[float]:
        return _as_kernel_static(self.static) + [float(self.sigma_0), float(self.delta_d)]

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady sliding force ``F_c sgn(v) + sigma_2 v`` [N]."""
        v = np.asarray(v, dtype=float)
        p = self._kernel_params()
        return np.where(v >= 0, p[0] * np.sign(v) + p[4] * v, p[5] * np.sign(v) + p[9] * v)

    def parameters(self) -> dict[str, float]:
        """Dynamic parameter values by name."""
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
    def canudas_1995(cls) -> "LuGre":
        """The published parameters of Canudas de Wit et al. (1995), Table I."""
        static = Stribeck(F_c=1.0, F_s=1.5, v_s=0.001, delta=2.0, sigma_2=0.4)
        return cls(sigma_0=1e5, sigma_1=math.sqrt(1e5), static=static)

    def __post_init__(self) -> None:
        _check_levels(self.static, "LuGre")

    def _kernel_params(self) -> list[float]:
        return _as_kernel_static(self.static) + [float(self.sigma_0), float(self.sigma_1)]

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Steady sliding force, equal to the static map [N]."""
        return self.static.force(v)

    def parameters(self) -> dict[str, float]:
        """Dynamic parameter values by name."""
        return {"sigma_0": float(self.sigma_0), "sigma_1": float(self.sigma_1)}


def _check_levels(static: StaticMap, model: str) -> None:
    """The relaxation laws divide by |s(v)|: both directions need a positive friction level."""
    p = static.kernel_params()
    if min(p[0], p[1], p[5], p[6]) <= 0:
        raise ValueError(f"{model} needs positive friction levels F_c and F_s in both directions; got {static!r}")


def _check_elements(k: tuple[float, ...], other: tuple[float, ...], other_name: str) -> None:
    if len(k) < 1 or len(k) != len(other):
        raise ValueError(f"k and {other_name} must be non-empty and of the same length; got {len(k)} and {len(other)}")
    if any((not math.isfinite(value)) or value < 0 for value in (*k, *other)):
        raise ValueError(f"k and {other_name} must be finite and non-negative")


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
        object.__setattr__(self, "k", tuple(float(value) for value in self.k))
        object.__setattr__(self, "W", tuple(float(value) for value in self.W))
        _check_elements(self.k, self.W, "W")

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
        Element weights [-], normalised to sum 1.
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
        object.__setattr__(self, "k", tuple(float(value) for value in self.k))
        alpha = tuple(float(value) for value in self.alpha)
        _check_elements(self.k, alpha, "alpha")
        total = sum(alpha)
        if total <= 0:
            raise ValueError("alpha must have a positive sum")
        object.__setattr__(self, "alpha", tuple(value / total for value in alpha))
        if not (math.isfinite(self.C) and self.C > 0):
            raise ValueError(f"The 'C' parameter must be a positive number in N/s. Got {self.C!r} instead.")
        _check_levels(self.static, "GMS")

    @classmethod
    def from_elements(cls, k: ArrayLike, W: ArrayLike, C: float, static: StaticMap) -> "GMS":
        """GMS from virgin-curve elements ``(k_i, W_i)``: ``alpha_i = W_i / sum W``.

        In steady sliding the elements carry ``alpha_i s(v)``, so ``sum W`` must be the
        static map's break-away level ``F_s``; a mismatch beyond 1e-6 (relative) raises
        ValueError rather than rescaling the elements silently.

        Examples
        --------
        >>> GMS.from_elements([1e7, 1e6], [15.0, 10.0], 2000.0, Stribeck()).alpha
        (0.6, 0.4)
        >>> GMS.from_elements([1e7], [20.0], 2000.0, Stribeck())
        Traceback (most recent call last):
        ...
        ValueError: sum W = 20 N differs from the static map's F_s = 25 N; scale W or the static map
        """
        W = np.asarray(W, dtype=float)
        F_s = float(static.stribeck(1e-300))
        if abs(W.sum() - F_s) > 1e-6 * F_s:
            raise ValueError(f"sum W = {W.sum():g} N differs from the static map's F_s = {F_s:g} N; "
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

    def parameters(self) -> dict[str, object]:
        """Dynamic parameter values by name (lists for the elements)."""
        return {"k": list(self.k), "alpha": list(self.alpha), "W": list(self.W), "C": float(self.C)}


FrictionModel = Union[Stribeck, AsymmetricStribeck, CoulombViscous, Dahl, LuGre, MaxwellSlip, GMS]


def kernel_of(model: FrictionModel) -> tuple[int, list[float], list[float]]:
    """Kernel form ``(kind, parameters, initial state)`` of any friction model.

    Examples
    --------
    >>> kind, p, st = kernel_of(Stribeck())
    >>> kind == kernels.STATIC, len(p), st
    (True, 10, [])
    """
    if isinstance(model, _Dynamic):
        return model.kernel()
    if isinstance(model, (Stribeck, AsymmetricStribeck, CoulombViscous)):
        return kernels.STATIC, _as_kernel_static(model), []
    raise TypeError(f"not a friction model: {type(model).__name__}")
