"""Parameter tables: one row per model parameter (name, unit, bounds, default, meaning).

The tables feed bounds of fits, fit reports, ``--help`` texts and the model file, so a
parameter's unit and meaning are written once, here and in the model modules.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ident.errors import ParameterError


@dataclass(frozen=True)
class ParameterSpec:
    """One row of a model's parameter table.

    Parameters
    ----------
    name : str
        Name as used in the model file and on the command line (``F_c``).
    unit : str
        SI unit (``N``, ``m/s``, ``-`` for dimensionless).
    lower, upper : float
        Physical bounds used by fits (``math.inf`` when unbounded).
    default : float
        Value of the default illustrative axis.
    description : str
        One line saying what the parameter is.
    rotary : str
        The line on a rotary axis where its words differ (a torque, an inertia); "": the same.

    Examples
    --------
    >>> spec = ParameterSpec("F_c", "N", 0.0, math.inf, 20.0, "Coulomb friction level")
    >>> spec.line()
    'F_c [N]: Coulomb friction level (default 20)'
    """

    name: str
    unit: str
    lower: float
    upper: float
    default: float
    description: str
    rotary: str = ""

    def line(self) -> str:
        """Return ``name [unit]: meaning (default value)`` for help texts."""
        return f"{self.name} [{self.unit}]: {self.description} (default {self.default:g})"

    def description_for(self, axis: str = "linear") -> str:
        """The one-line meaning on an axis kind (:attr:`rotary` where it has one on a rotary axis).

        Examples
        --------
        >>> spec = ParameterSpec("mass", "kg", 0.0, math.inf, 20.0, "moving mass", "moment of inertia")
        >>> spec.description_for("linear"), spec.description_for("rotary")
        ('moving mass', 'moment of inertia')
        """
        return self.rotary if axis == "rotary" and self.rotary else self.description

    def unit_for(self, axis: str = "linear") -> str:
        """The unit on an axis kind (``linear``: :attr:`unit`; ``rotary``: rad, N m, kg m^2...).

        Examples
        --------
        >>> ParameterSpec("sigma_2", "N s/m", 0.0, math.inf, 50.0, "viscous").unit_for("rotary")
        'N m s/rad'
        """
        from ident.units import render_unit

        return render_unit(self.unit, axis)


def table_text(specs: tuple[ParameterSpec, ...]) -> str:
    """Return a parameter table as lines of text, one per parameter.

    Examples
    --------
    >>> print(table_text((ParameterSpec("m", "kg", 0, math.inf, 20.0, "moving mass"),)))
    m [kg]: moving mass (default 20)
    """
    return "\n".join(spec.line() for spec in specs)


MAX_RELATIVE_STDERR = 1.0
"""A fitted number whose standard error exceeds this times its magnitude is not determined by its
data (:func:`stderr_exceeds_value`): its linearised standard error is no distribution to draw from."""


def stderr_exceeds_value(value: float, stderr: float | None) -> bool:
    """Whether a fitted number is not determined by its data: a standard error above
    :data:`MAX_RELATIVE_STDERR` times its magnitude (fit-static's shape parameters, fit-gms's
    elements and ``C``, the Monte Carlo's held numbers: one rule).

    Examples
    --------
    >>> stderr_exceeds_value(2.5e6, 5.1e44), stderr_exceeds_value(6.3e4, 2.7e5), stderr_exceeds_value(3e4, 1.2e4)
    (True, True, False)
    >>> stderr_exceeds_value(1.0, None)
    False
    """
    return stderr is not None and stderr > MAX_RELATIVE_STDERR * abs(value)


def check_values(obj: object, specs: tuple[ParameterSpec, ...], finite: bool = True) -> None:
    """Raise :class:`~ident.errors.ParameterError` (an InputError) unless each attribute in ``specs`` is in bounds.

    Parameters
    ----------
    obj : object
        Holder of the values (a model or controller dataclass).
    specs : tuple of ParameterSpec
        The parameter table.
    finite : bool
        Refuse infinite values too (limits such as a force limit may be infinite).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> check_values(SimpleNamespace(m=-1.0), (ParameterSpec("m", "kg", 0, math.inf, 20.0, "mass"),))
    Traceback (most recent call last):
    ...
    ident.errors.ParameterError: The 'm' parameter must be a finite number in [0, inf] kg. Got -1.0 instead.
    """
    for spec in specs:
        value = getattr(obj, spec.name)
        if not is_real(value):
            raise ParameterError(f"The '{spec.name}' parameter must be a number in [{spec.lower:g}, {spec.upper:g}] "
                             f"{spec.unit}. Got {value!r} ({type(value).__name__}) instead.")
        if math.isnan(value) or not (spec.lower <= value <= spec.upper) or (finite and math.isinf(value)):
            kind = "a finite number" if finite else "a number"
            raise ParameterError(
                f"The '{spec.name}' parameter must be {kind} in [{spec.lower:g}, {spec.upper:g}] {spec.unit}. "
                f"Got {value!r} instead."
            )


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number (an int, float, numpy scalar or 0-d array; not a bool, str or None).

    Examples
    --------
    >>> is_real(2), is_real(np.float32(1.5)), is_real("20"), is_real(True), is_real(None)
    (True, True, False, False, False)
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def positive(value: object, name: str, unit: str, *, zero: bool = False) -> float:
    """``value`` as a float when it is a finite number > 0 (``zero``: >= 0); ParameterError naming it otherwise.

    Examples
    --------
    >>> positive(20, "bandwidth_hz", "Hz"), positive(0, "damping", "N s/m", zero=True)
    (20.0, 0.0)
    >>> positive(0.0, "bandwidth_hz", "Hz")
    Traceback (most recent call last):
    ...
    ident.errors.ParameterError: The 'bandwidth_hz' parameter must be a finite number > 0 [Hz]. Got 0.0 instead.
    """
    number = float(value) if is_real(value) else math.nan  # type: ignore[arg-type]
    if not (math.isfinite(number) and (number >= 0 if zero else number > 0)):
        raise ParameterError(f"The {name!r} parameter must be a finite number {'>=' if zero else '>'} 0 [{unit}]. "
                         f"Got {value!r} instead.")
    return number


def check_flag(value: object, name: str) -> bool:
    """``value`` when it is True or False; ParameterError naming it otherwise (a truthy "no" is no yes).

    Examples
    --------
    >>> check_flag(True, "offset")
    True
    >>> check_flag("no", "offset")
    Traceback (most recent call last):
    ...
    ident.errors.ParameterError: The 'offset' parameter must be True or False. Got 'no' instead.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"The {name!r} parameter must be True or False. Got {value!r} instead.")
    return bool(value)


def as_floats(values: object, name: str, unit: str) -> tuple[float, ...]:
    """A list parameter as a tuple of floats; ParameterError naming it when it is not a list of numbers.

    Examples
    --------
    >>> as_floats([1, 2.5], "k", "N/m")
    (1.0, 2.5)
    >>> as_floats("1e7", "k", "N/m")
    Traceback (most recent call last):
    ...
    ident.errors.ParameterError: The 'k' parameter must be a list of numbers [N/m]. Got '1e7' instead.
    """
    items = list(values) if isinstance(values, (list, tuple, np.ndarray)) else None
    if items is None or not all(is_real(item) for item in items):
        raise ParameterError(f"The {name!r} parameter must be a list of numbers [{unit}]. Got {values!r} instead.")
    return tuple(float(item) for item in items)


def spec_by_name(specs: tuple[ParameterSpec, ...], name: str) -> ParameterSpec:
    """Return the row called ``name`` (the direction suffix ``_pos``/``_neg`` is ignored).

    Examples
    --------
    >>> spec_by_name((ParameterSpec("F_c", "N", 0, 1, 0.5, "Coulomb level"),), "F_c_neg").unit
    'N'
    """
    base = name.removesuffix("_pos").removesuffix("_neg")
    for spec in specs:
        if spec.name == base:
            return spec
    raise KeyError(f"no parameter called {name!r}; known: {[s.name for s in specs]}")
