"""The friction-model interface and the code that drives any model through its kernel.

Every friction model, static map or dynamic, satisfies :class:`FrictionModel`: a
registry name, a parameter table, a kernel form for the simulation engine, a
steady-state map, its static part, the contact stiffness the engine's step limit
needs, and its parameter values by model-file name (``parameters`` and
``from_parameters``). :class:`KernelDriven` gives every model the same driving code
(``step``, ``simulate_displacement``, ``simulate_velocity``) on top of ``kernel()``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.kernels import friction as kernels
from ident.kernels import native
from ident.models.parameters import ParameterSpec


@runtime_checkable
class FrictionModel(Protocol):
    """What every friction model offers (static maps and dynamic models alike).

    Attributes
    ----------
    MODEL : str
        Registry and model-file name (``"gms"``).
    PARAMETERS : tuple of ParameterSpec
        The model's own parameter table (units, bounds, meaning).

    Examples
    --------
    >>> from ident.models import GMS, Stribeck
    >>> isinstance(GMS(), FrictionModel), isinstance(Stribeck(), FrictionModel)
    (True, True)
    >>> Stribeck().static == Stribeck(), GMS().contact_stiffness
    (True, 13250000.0)
    """

    MODEL: str
    PARAMETERS: tuple[ParameterSpec, ...]

    def kernel(self) -> tuple[int, list[float], list[float]]:
        """Kernel form ``(kind, parameter list, initial state list)`` (:mod:`ident.kernels`)."""
        ...

    def steady_state(self, v: ArrayLike) -> NDArray[np.float64]:
        """Friction in steady sliding at constant velocity ``v`` [m/s], in N."""
        ...

    @property
    def static(self) -> Any:
        """The static map of the model (a static map returns itself)."""
        ...

    @property
    def contact_stiffness(self) -> float:
        """Pre-sliding stiffness of the contact [N/m] (0 for static maps)."""
        ...

    def parameters(self) -> dict[str, Any]:
        """Every parameter value by model-file name (lists for element parameters)."""
        ...

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> Any:
        """The model from :meth:`parameters`-style values; InputError for a missing or unknown name."""
        ...

    def simulate_displacement(
        self, t: ArrayLike, x: ArrayLike, substeps: int = 1, state: ArrayLike | None = None
    ) -> FrictionResponse:
        """Friction along a displacement record ``x(t)``."""
        ...


def is_dynamic(model: FrictionModel) -> bool:
    """True when the model has a state of its own (its static part is another object).

    Examples
    --------
    >>> from ident.models import LuGre, Stribeck
    >>> is_dynamic(LuGre()), is_dynamic(Stribeck())
    (True, False)
    """
    return model.static is not model


def take(values: Mapping[str, Any], names: Iterable[str], model: str, known: Iterable[str] = ()) -> dict[str, Any]:
    """The values called ``names``; InputError for a missing one, or for an unknown one.

    Parameters
    ----------
    values : mapping
        Parameter values by name.
    names : iterable of str
        Names the model needs (each one must be present).
    model : str
        Model name for the messages.
    known : iterable of str
        Further names that may be present (checked by the caller).

    Examples
    --------
    >>> take({"F_c": 1.0}, ["F_c", "v_s"], "stribeck")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'v_s' parameter of model 'stribeck' is missing.
    >>> take({"F_c": 1.0, "F_cc": 2.0}, ["F_c"], "coulomb-viscous")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The model 'coulomb-viscous' has no parameter 'F_cc'; its parameters are F_c.
    """
    names = list(names)
    allowed = set(names) | set(known)
    for name in values:
        if name not in allowed:
            raise InputError(f"The model '{model}' has no parameter {name!r}; its parameters are "
                             f"{', '.join(sorted(allowed, key=str.lower))}.")
    for name in names:
        if name not in values:
            raise InputError(f"The {name!r} parameter of model '{model}' is missing.")
    return {name: values[name] for name in names}


def number(value: Any, name: str) -> float:
    """``value`` as a finite float; InputError naming the parameter otherwise.

    Examples
    --------
    >>> number("x", "C")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'C' parameter must be a finite number. Got 'x' instead.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(value)):
        raise InputError(f"The {name!r} parameter must be a finite number. Got {value!r} instead.")
    return float(value)


def numbers(value: Any, name: str) -> tuple[float, ...]:
    """``value`` as a non-empty tuple of finite floats; InputError naming the parameter otherwise."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) == 0:
        raise InputError(f"The {name!r} parameter must be a non-empty list of numbers. Got {value!r} instead.")
    return tuple(number(item, name) for item in value)


def driven_record(t: ArrayLike, signal: ArrayLike, name: str, unit: str,
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``t`` and the driving ``signal`` (``x`` or ``v``) as float arrays, checked; InputError naming the argument.

    Both 1-D of one length of at least 2 samples, finite (the first NaN or inf is named),
    ``t`` strictly increasing.

    Examples
    --------
    >>> driven_record([0.0, 1.0, 2.0], [0.0, float("nan"), 1.0], "x", "m")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'x' argument must be finite [m]: sample 1 (0-based) is nan.
    """
    arrays = []
    for label, value, what in (("t", t, "s"), (name, signal, unit)):
        try:
            arrays.append(np.asarray(value, dtype=float))
        except (TypeError, ValueError):
            raise InputError(f"The {label!r} argument must be a 1-D array of numbers [{what}]. "
                             f"Got {type(value).__name__} instead.") from None
    tt, ss = arrays
    if tt.ndim != 1 or tt.shape != ss.shape or len(tt) < 2:
        raise InputError(f"The 't' and {name!r} arguments must be 1-D arrays of one length, at least 2 samples. "
                         f"Got shapes {tt.shape} and {ss.shape} instead.")
    for label, values, what in (("t", tt, "s"), (name, ss, unit)):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise InputError(f"The {label!r} argument must be finite [{what}]: sample {int(bad[0])} (0-based) is "
                             f"{float(values[bad[0]])!r}.")
    steps = np.flatnonzero(~(np.diff(tt) > 0))
    if steps.size:
        i = int(steps[0]) + 1
        raise InputError(f"The 't' argument must be strictly increasing [s]: sample {i} (0-based) is "
                         f"{float(tt[i])!r} s after {float(tt[i - 1])!r} s.")
    return tt, ss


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


class KernelDriven:
    """Driving code shared by every model: a model only defines ``kernel()``."""

    def kernel(self) -> tuple[int, list[float], list[float]]:  # pragma: no cover - defined by each model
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
        t, v = driven_record(t, v, "v", "m/s")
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
        t, x = driven_record(t, x, "x", "m")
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
        if isinstance(substeps, bool) or not isinstance(substeps, (int, float, np.integer, np.floating)) \
                or not math.isfinite(substeps) or int(substeps) != substeps or substeps < 1:
            raise InputError(f"The 'substeps' parameter must be an int >= 1. Got {substeps!r} instead.")
        kind, p, st = self.kernel()
        if state is not None:
            st = [float(value) for value in np.asarray(state, dtype=float)]
        # The compiled kernel when a C compiler is available (the same numbers to rounding: its
        # own exp and pow in the Stribeck level and the GMS relaxation factor).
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
