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


def table_text(specs: tuple[ParameterSpec, ...]) -> str:
    """Return a parameter table as lines of text, one per parameter.

    Examples
    --------
    >>> print(table_text((ParameterSpec("m", "kg", 0, math.inf, 20.0, "moving mass"),)))
    m [kg]: moving mass (default 20)
    """
    return "\n".join(spec.line() for spec in specs)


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
