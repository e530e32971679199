"""Parameter tables: one row per model parameter (name, unit, bounds, default, meaning).

The tables feed bounds of fits, fit reports, ``--help`` texts and the model file, so a
parameter's unit and meaning are written once, here and in the model modules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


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

    def line(self) -> str:
        """Return ``name [unit]: meaning (default value)`` for help texts."""
        return f"{self.name} [{self.unit}]: {self.description} (default {self.default:g})"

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


def check_values(obj: object, specs: tuple[ParameterSpec, ...], finite: bool = True) -> None:
    """Raise ValueError unless each attribute named in ``specs`` lies in its bounds.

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
    ValueError: The 'm' parameter must be a finite number in [0, inf] kg. Got -1.0 instead.
    """
    for spec in specs:
        value = getattr(obj, spec.name)
        if math.isnan(value) or not (spec.lower <= value <= spec.upper) or (finite and math.isinf(value)):
            kind = "a finite number" if finite else "a number"
            raise ValueError(
                f"The '{spec.name}' parameter must be {kind} in [{spec.lower:g}, {spec.upper:g}] {spec.unit}. "
                f"Got {value!r} instead."
            )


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
