"""Position-dependent force ``g(x)``: cogging, preload over the stroke, a gravity residual.

A real axis adds to its friction a force that depends on where it is, not on how it
moves: the cogging of a linear motor (periodic in the magnet pitch), the preload of a
ball screw along its stroke, the residual of a gravity model of a robot joint. Two forms:

* :class:`PeriodicForce`: ``g(x) = sum_j A_j sin(2 pi n_j x / pitch + phi_j)``, a few
  harmonics ``n_j`` of one pitch;
* :class:`TabulatedForce`: a natural cubic spline through values at knots over the
  stroke, held at its end values beyond the knots.

:class:`PositionDependent` composes either one with any registered friction model:
``F = F_friction(state, v) + g(x)``. Its kernel (kind ``position`` of
:mod:`ident.kernels.layout`) integrates the position in its own state (``x += v dt``
from ``x0``, the plant's own update), so the closed-loop engine, the driven simulations
and feedforward need nothing else; a simulation that starts the plant at ``x0`` starts
the model there too (:func:`at_position`).

In a model file the position force is stored as further parameters beside the friction
model's (``position_pitch``, ``position_harmonic``, ``position_amplitude``,
``position_phase``, or ``position_knots``, ``position_table``), under the friction
model's own ``model`` name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.kernels.layout import FRICTION
from ident.models.base import FrictionModel, FrictionResponse, KernelDriven, driven_record, number, numbers, take
from ident.models.parameters import ParameterSpec

PERIODIC_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("position_pitch", "m", 1e-6, 100.0, 0.024,
                  "pitch of the periodic position force g(x) (the cogging period)"),
    ParameterSpec("position_harmonic", "-", 1, 1000, 1,
                  "harmonic number n_j of each term A_j sin(2 pi n_j x / pitch + phi_j) of g(x) (list of integers)"),
    ParameterSpec("position_amplitude", "N", 0.0, 1e6, 2.4, "amplitude A_j of each harmonic of g(x) (list)"),
    ParameterSpec("position_phase", "rad", -1e3, 1e3, 0.0, "phase phi_j of each harmonic of g(x) (list)"),
)
"""Parameters of :class:`PeriodicForce` (model-file names)."""

TABULATED_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("position_knots", "m", -1e3, 1e3, 0.0,
                  "positions of the knots of the tabulated g(x), increasing (list)"),
    ParameterSpec("position_table", "N", -1e6, 1e6, 0.0,
                  "g(x) at each knot (list); a natural cubic spline between knots, held beyond them"),
)
"""Parameters of :class:`TabulatedForce` (model-file names)."""

POSITION_PARAMETERS = PERIODIC_PARAMETERS + TABULATED_PARAMETERS
"""Every name the position part of a model file may carry."""
POSITION_NAMES = tuple(spec.name for spec in POSITION_PARAMETERS)


def _in_bounds(spec: ParameterSpec, values: tuple[float, ...]) -> None:
    for value in values:
        if not (spec.lower <= value <= spec.upper):
            unit = "" if spec.unit in ("", "-") else f" {spec.unit}"
            raise InputError(f"The '{spec.name}' parameter must hold numbers in [{spec.lower:g}, {spec.upper:g}]"
                             f"{unit}. Got {value!r} instead.")


@dataclass(frozen=True)
class PeriodicForce:
    """Periodic position force ``g(x) = sum_j A_j sin(2 pi n_j x / pitch + phi_j)`` [N].

    Parameters
    ----------
    pitch : float
        Period of the fundamental [m] (a linear motor's magnet pitch).
    harmonics : tuple of int
        Harmonic numbers ``n_j`` (1 is the pitch itself, 2 half the pitch, ...).
    amplitude : tuple of float
        Amplitudes ``A_j`` [N], one per harmonic.
    phase : tuple of float
        Phases ``phi_j`` [rad], one per harmonic.

    Examples
    --------
    >>> g = PeriodicForce(0.024, (1, 2), (2.4, 0.9), (0.0, 0.0))
    >>> round(float(g.force(0.006)), 6), g.peak
    (2.4, 3.3)
    """

    pitch: float = 0.024
    harmonics: tuple[int, ...] = (1,)
    amplitude: tuple[float, ...] = (2.4,)
    phase: tuple[float, ...] = (0.0,)

    KIND = "periodic"
    FORM = 0
    PARAMETERS = PERIODIC_PARAMETERS

    def __post_init__(self) -> None:
        n = len(self.harmonics)
        if n == 0 or len(self.amplitude) != n or len(self.phase) != n:
            raise InputError("The 'position_harmonic', 'position_amplitude' and 'position_phase' parameters must "
                             f"have one entry per harmonic. Got {n}, {len(self.amplitude)} and {len(self.phase)}.")
        if any(int(h) != h for h in self.harmonics):
            raise InputError(f"The 'position_harmonic' parameter must hold integers. Got {self.harmonics!r} instead.")
        if not (math.isfinite(self.pitch) and PERIODIC_PARAMETERS[0].lower <= self.pitch
                <= PERIODIC_PARAMETERS[0].upper):
            raise InputError(f"The 'position_pitch' parameter must be a finite number in [1e-06, 100] m. "
                             f"Got {self.pitch!r} instead.")
        for spec, values in zip(PERIODIC_PARAMETERS[1:], (self.harmonics, self.amplitude, self.phase)):
            _in_bounds(spec, tuple(float(v) for v in values))

    @property
    def wavenumbers(self) -> NDArray[np.float64]:
        """``2 pi n_j / pitch`` [rad/m]."""
        return 2.0 * math.pi * np.asarray(self.harmonics, dtype=float) / self.pitch

    def force(self, x: ArrayLike) -> NDArray[np.float64]:
        """``g(x)`` [N] at positions ``x`` [m] (vectorised)."""
        x = np.asarray(x, dtype=float)
        out = np.zeros_like(x)
        for w, a, phi in zip(self.wavenumbers, self.amplitude, self.phase):
            out = out + a * np.sin(w * x + phi)
        return out

    @property
    def peak(self) -> float:
        """Bound of ``|g|``: the sum of the amplitudes [N]."""
        return float(sum(self.amplitude))

    def kernel_block(self) -> tuple[int, int, list[float]]:
        """``(form, M, values)`` of the kernel (:data:`ident.kernels.layout.POSITION_FORCE_WIDTH`)."""
        w = [float(2.0 * math.pi * h / self.pitch) for h in self.harmonics]
        return self.FORM, len(w), w + [float(a) for a in self.amplitude] + [float(p) for p in self.phase]

    def parameters(self) -> dict[str, Any]:
        """Values by model-file name."""
        return {"position_pitch": float(self.pitch), "position_harmonic": [int(h) for h in self.harmonics],
                "position_amplitude": [float(a) for a in self.amplitude],
                "position_phase": [float(p) for p in self.phase]}

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> PeriodicForce:
        """The force from :meth:`parameters`-style values (each one required)."""
        got = take(values, [spec.name for spec in PERIODIC_PARAMETERS], "position force")
        harmonics = numbers(got["position_harmonic"], "position_harmonic")
        if any(not h.is_integer() for h in harmonics):
            raise InputError(f"The 'position_harmonic' parameter must hold integers. Got {harmonics!r} instead.")
        return cls(number(got["position_pitch"], "position_pitch"), tuple(int(h) for h in harmonics),
                   numbers(got["position_amplitude"], "position_amplitude"),
                   numbers(got["position_phase"], "position_phase"))


def natural_spline(knots: ArrayLike, values: ArrayLike) -> NDArray[np.float64]:
    """Coefficients ``(c0, c1, c2, c3)`` per knot of the natural cubic spline through ``(knots, values)``.

    On ``[x_i, x_{i+1}]``, ``g = c0_i + c1_i d + c2_i d^2 + c3_i d^3`` with ``d = x - x_i``;
    the row of the last knot is ``(value, 0, 0, 0)``.

    Examples
    --------
    >>> natural_spline([0.0, 1.0, 2.0], [0.0, 1.0, 2.0]).round(12).tolist()  # a straight line
    [[0.0, 1.0, 2.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    """
    x = np.asarray(knots, dtype=float)
    y = np.asarray(values, dtype=float)
    n = len(x)
    h = np.diff(x)
    second = np.zeros(n)
    if n > 2:
        # Tridiagonal system of the second derivatives, zero at both ends (natural spline).
        a = np.zeros((n - 2, n - 2))
        idx = np.arange(n - 2)
        a[idx, idx] = 2.0 * (h[:-1] + h[1:])
        a[idx[1:], idx[:-1]] = h[1:-1]
        a[idx[:-1], idx[1:]] = h[1:-1]
        rhs = 6.0 * (np.diff(y[1:]) / h[1:] - np.diff(y[:-1]) / h[:-1])
        second[1:-1] = np.linalg.solve(a, rhs)
    c = np.zeros((4, n))
    c[0] = y
    c[1, :-1] = np.diff(y) / h - h * (2.0 * second[:-1] + second[1:]) / 6.0
    c[2, :-1] = second[:-1] / 2.0
    c[3, :-1] = np.diff(second) / (6.0 * h)
    return c


@dataclass(frozen=True)
class TabulatedForce:
    """Tabulated position force: a natural cubic spline through ``values`` at ``knots`` [N].

    Parameters
    ----------
    knots : tuple of float
        Increasing knot positions [m] (at least 2).
    values : tuple of float
        ``g`` at each knot [N]; held at the end values outside ``[knots[0], knots[-1]]``.

    Examples
    --------
    >>> g = TabulatedForce((0.0, 0.1, 0.2), (0.0, 1.0, 0.0))
    >>> g.force([-1.0, 0.1, 0.05, 5.0]).round(4).tolist()
    [0.0, 1.0, 0.6875, 0.0]
    """

    knots: tuple[float, ...] = (0.0, 0.1)
    values: tuple[float, ...] = (0.0, 0.0)

    KIND = "table"
    FORM = 1
    PARAMETERS = TABULATED_PARAMETERS

    def __post_init__(self) -> None:
        if len(self.knots) < 2 or len(self.values) != len(self.knots):
            raise InputError("The 'position_knots' and 'position_table' parameters must have the same length, at "
                             f"least 2. Got {len(self.knots)} and {len(self.values)}.")
        if np.any(np.diff(np.asarray(self.knots, dtype=float)) <= 0):
            raise InputError("The 'position_knots' parameter must be strictly increasing.")
        for spec, values in zip(TABULATED_PARAMETERS, (self.knots, self.values)):
            _in_bounds(spec, tuple(float(v) for v in values))

    def coefficients(self) -> NDArray[np.float64]:
        """Spline coefficients, shape (4, M) (:func:`natural_spline`)."""
        return natural_spline(self.knots, self.values)

    def force(self, x: ArrayLike) -> NDArray[np.float64]:
        """``g(x)`` [N] at positions ``x`` [m] (vectorised; the kernel's formula)."""
        x = np.asarray(x, dtype=float)
        knots = np.asarray(self.knots, dtype=float)
        c = self.coefficients()
        i = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, len(knots) - 1)
        d = x - knots[i]
        inside = ((c[3, i] * d + c[2, i]) * d + c[1, i]) * d + c[0, i]
        return np.where(x <= knots[0], c[0, 0], np.where(x >= knots[-1], c[0, -1], inside))

    @property
    def peak(self) -> float:
        """Largest ``|g|`` at the knots [N]."""
        return float(np.max(np.abs(self.values)))

    def kernel_block(self) -> tuple[int, int, list[float]]:
        """``(form, M, values)`` of the kernel: knots, then the rows of :meth:`coefficients`."""
        c = self.coefficients()
        return self.FORM, len(self.knots), [float(k) for k in self.knots] + [float(v) for v in c.ravel()]

    def parameters(self) -> dict[str, Any]:
        """Values by model-file name."""
        return {"position_knots": [float(k) for k in self.knots], "position_table": [float(v) for v in self.values]}

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> TabulatedForce:
        """The force from :meth:`parameters`-style values (each one required)."""
        got = take(values, [spec.name for spec in TABULATED_PARAMETERS], "position force")
        return cls(numbers(got["position_knots"], "position_knots"), numbers(got["position_table"], "position_table"))


PositionForce = PeriodicForce | TabulatedForce
"""Either form of a position force."""

POSITION_FORCES: dict[str, Any] = {PeriodicForce.KIND: PeriodicForce, TabulatedForce.KIND: TabulatedForce}
"""The position-force forms by name."""


def position_force_from_parameters(values: Mapping[str, Any]) -> PositionForce:
    """The position force of a model file's ``position_*`` values (one form, every name of it).

    Examples
    --------
    >>> position_force_from_parameters({"position_pitch": 0.024, "position_harmonic": [1],
    ...                                 "position_amplitude": [2.4], "position_phase": [0.0]}).pitch
    0.024
    >>> position_force_from_parameters({"position_pitch": 0.024, "position_knots": [0.0, 1.0]})
    ... # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The position force is either periodic (position_pitch, position_harmonic,
        position_amplitude, position_phase) or tabulated (position_knots, position_table), not both.
    """
    forms = [cls for cls in POSITION_FORCES.values() if any(spec.name in values for spec in cls.PARAMETERS)]
    if len(forms) != 1:
        raise InputError("The position force is either periodic (" + ", ".join(s.name for s in PERIODIC_PARAMETERS)
                         + ") or tabulated (" + ", ".join(s.name for s in TABULATED_PARAMETERS) + "), not both.")
    force: PositionForce = forms[0].from_parameters(values)
    return force


@dataclass(frozen=True)
class PositionDependent(KernelDriven):
    """A friction model plus a position-dependent force: ``F = F_friction + g(x)``.

    Parameters
    ----------
    friction : FrictionModel
        Any registered friction model (static map or dynamic).
    position_force : PeriodicForce or TabulatedForce
        The force ``g(x)`` [N].
    x0 : float
        Position at which the model's integrated position starts [m] (a simulation
        setting, not stored in model files; :func:`at_position`).

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> m = PositionDependent(Stribeck(), PeriodicForce(0.024, (1,), (2.4,), (0.0,)))
    >>> m.MODEL, sorted(m.parameters())[:2]
    ('stribeck', ['F_c', 'F_s'])
    >>> t = np.linspace(0.0, 0.6, 601)
    >>> r = m.simulate_velocity(t, np.full(601, 0.01))  # 6 mm at 10 mm/s: a quarter pitch
    >>> round(float(r.force[-1] - Stribeck().force(0.01)), 6)
    2.4
    """

    friction: FrictionModel
    position_force: PeriodicForce | TabulatedForce
    x0: float = 0.0
    MODEL: str = field(init=False, repr=False, compare=False, default="")
    """The friction model's registry name (the file keeps it; the position part adds keys)."""
    PARAMETERS: tuple[ParameterSpec, ...] = field(init=False, repr=False, compare=False, default=())
    """The friction model's parameter table and the position force's."""

    def __post_init__(self) -> None:
        if isinstance(self.friction, PositionDependent):
            raise InputError("The 'friction' parameter must be a friction model without a position force.")
        if not isinstance(self.position_force, (PeriodicForce, TabulatedForce)):
            raise InputError("The 'position_force' parameter must be a PeriodicForce or a TabulatedForce. "
                             f"Got {type(self.position_force).__name__} instead.")
        if not math.isfinite(self.x0):
            raise InputError(f"The 'x0' parameter must be a finite number in m. Got {self.x0!r} instead.")
        object.__setattr__(self, "MODEL", str(self.friction.MODEL))
        object.__setattr__(self, "PARAMETERS", tuple(self.friction.PARAMETERS) + self.position_force.PARAMETERS)

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form of kind ``position``: header, inner kernel, force block; state ``[x0, inner state]``."""
        kind, p, st = self.friction.kernel()
        form, count, block = self.position_force.kernel_block()
        header = [float(kind), float(len(p)), float(len(st)), float(form), float(count)]
        return FRICTION["position"].kind, [*p[:10], *header, *p, *block], [float(self.x0), *st]

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """The friction model's steady sliding force [N] (``g`` depends on the position, not on ``v``)."""
        return self.friction.steady_state(v)

    @property
    def static(self) -> Any:
        """The friction model's static map."""
        return self.friction.static

    @property
    def contact_stiffness(self) -> float:
        """The friction model's pre-sliding stiffness [N/m]."""
        return float(self.friction.contact_stiffness)

    def parameters(self) -> dict[str, Any]:
        """The friction model's values, then the position force's (model-file names)."""
        return {**self.friction.parameters(), **self.position_force.parameters()}

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], friction: Any = None) -> PositionDependent:
        """The model from its values; ``friction`` is the friction model's class (required).

        Examples
        --------
        >>> from ident.models import CoulombViscous
        >>> values = {"F_c": 20.0, "sigma_2": 50.0, "position_knots": [0.0, 1.0], "position_table": [1.0, -1.0]}
        >>> PositionDependent.from_parameters(values, CoulombViscous).position_force.values
        (1.0, -1.0)
        """
        if friction is None:
            raise InputError("The 'friction' parameter (the friction model's class) is required.")
        inner = {k: v for k, v in values.items() if k not in POSITION_NAMES}
        own = {k: v for k, v in values.items() if k in POSITION_NAMES}
        return cls(friction.from_parameters(inner), position_force_from_parameters(own))

    def simulate_displacement(
        self, t: ArrayLike, x: ArrayLike, substeps: int = 1, state: ArrayLike | None = None
    ) -> FrictionResponse:
        """Friction plus ``g`` along ``x(t)``; the integrated position starts at ``x[0]`` (or as ``state`` says)."""
        t, x = driven_record(t, x, "x", "m")
        model = self if state is not None else replace(self, x0=float(x[0]))
        return KernelDriven.simulate_displacement(model, t, x, substeps, state)

    def simulate_velocity(
        self, t: ArrayLike, v: ArrayLike, substeps: int = 1, state: ArrayLike | None = None
    ) -> FrictionResponse:
        """Friction plus ``g`` along a velocity record, from ``x0`` (the response's ``x`` starts there)."""
        response = KernelDriven.simulate_velocity(self, t, v, substeps, state)
        start = self.x0 if state is None else float(np.asarray(state, dtype=float)[0])
        return replace(response, x=response.x + start)


def split_position(model: FrictionModel) -> tuple[FrictionModel, PeriodicForce | TabulatedForce | None]:
    """``(friction model, position force or None)`` of any model.

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> split_position(Stribeck())
    (Stribeck(F_c=20.0, F_s=25.0, v_s=0.002, delta=2.0, sigma_2=50.0), None)
    """
    if isinstance(model, PositionDependent):
        return model.friction, model.position_force
    return model, None


def at_position(model: FrictionModel, x0: float) -> FrictionModel:
    """The model with its integrated position starting at ``x0`` [m] (other models unchanged).

    A closed-loop run that starts the plant at ``x0`` runs ``at_position(friction, x0)``.

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> at_position(PositionDependent(Stribeck(), PeriodicForce()), 0.03).kernel()[2]
    [0.03]
    """
    return replace(model, x0=float(x0)) if isinstance(model, PositionDependent) else model


def position_force_of(model: FrictionModel, x: ArrayLike) -> NDArray[np.float64]:
    """``g(x)`` [N] of a model (zeros for a model without a position force).

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> position_force_of(Stribeck(), [0.0, 1.0]).tolist()
    [0.0, 0.0]
    """
    g = split_position(model)[1]
    x = np.asarray(x, dtype=float)
    return np.zeros_like(x) if g is None else g.force(x)
