"""Direction dependence found, not assumed: a symmetric map tested against the direction-dependent one.

A symmetric fit of a record whose friction differs by direction gives a level between the
two with a large scatter, and blames the Stribeck parameters. :func:`direction_test`
compares the symmetric fit with the direction-dependent fit of the same data:

* each parameter's two values (``_pos`` for ``v > 0``, ``_neg`` for ``v < 0``) against
  their standard errors, ``z = (p_pos - p_neg) / sqrt(se_pos^2 + se_neg^2 - 2 cov)``;
* both models' BIC on the same weights.

The friction depends on the direction when some ``|z|`` reaches :data:`Z_LIMIT` and the
direction-dependent model has the lower BIC; ``asymmetric="auto"`` takes the model of
lower BIC. With an offset in the symmetric fit, ``F_c`` and ``F_s`` are not compared: a
constant force is indistinguishable from a difference of the two directions' levels (the
direction-dependent model, fitted without the offset, carries it in them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ident.fitting.results import format_value
from ident.units import LINEAR, UnitSystem

if TYPE_CHECKING:  # pragma: no cover
    from ident.fitting.static.result import StaticFitResult

#: Standard errors apart from which two directions' values count as different.
Z_LIMIT = 3.0

#: What a warning suggests, in the words of the Python call; the command line puts its flags in
#: its place (in its report and in the model file it writes).
DIRECTION_HINT = ("fit the direction-dependent map (asymmetric=True), or let the BIC choose between the two "
                  "(asymmetric=\"auto\")")

#: The note of an ``auto`` fit with an offset that chose the direction-dependent map.
OFFSET_ABSORBED = ("the direction-dependent map has no offset: a constant force is indistinguishable from a "
                   "difference of F_c_pos and F_c_neg, which carry it")


@dataclass(frozen=True)
class DirectionDifference:
    """One parameter's values in both directions.

    Parameters
    ----------
    name : str
        Parameter name without suffix (``F_c``, ``sigma_2``...).
    unit : str
        Its unit.
    positive, negative : float
        Values for ``v > 0`` and ``v < 0`` (magnitudes).
    positive_stderr, negative_stderr : float
        Their standard errors.
    z : float
        Difference over its standard error.
    """

    name: str
    unit: str
    positive: float
    positive_stderr: float
    negative: float
    negative_stderr: float
    z: float

    def text(self) -> str:
        """``F_c 22.41 +/- 0.07 N for v > 0 against 19.58 +/- 0.06 N for v < 0``."""
        pos = format_value(self.positive, self.positive_stderr)
        neg = format_value(self.negative, self.negative_stderr)
        return (f"{self.name} {pos} +/- {self.positive_stderr:.2g} {self.unit} for v > 0 against "
                f"{neg} +/- {self.negative_stderr:.2g} {self.unit} for v < 0")

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"name": self.name, "unit": self.unit, "positive": self.positive,
                "positive_stderr": self.positive_stderr, "negative": self.negative,
                "negative_stderr": self.negative_stderr, "z": self.z}


@dataclass(frozen=True)
class DirectionTest:
    """The symmetric map against the direction-dependent one on the same data.

    Parameters
    ----------
    differences : tuple of DirectionDifference
        The compared parameters (those with a standard error in both directions).
    bic_symmetric, bic_asymmetric : float
        BIC of both fits, on the same weights.
    excluded : tuple of str
        Parameters not compared, with the reason in :attr:`note`.
    note : str
        Why some parameters were not compared ("" if none).
    chosen : str
        ``symmetric`` or ``direction-dependent``: the model the fit returned.

    Examples
    --------
    >>> d = DirectionDifference("F_c", "N", 22.4, 0.07, 19.6, 0.06, 30.4)
    >>> t = DirectionTest((d,), 325.5, 55.3)
    >>> t.differs, t.prefers_asymmetric
    (True, True)
    >>> print(t.line())  # doctest: +NORMALIZE_WHITESPACE
    direction test: F_c 22.400 +/- 0.07 N for v > 0 against 19.600 +/- 0.06 N for v < 0 (30 standard errors
    apart); BIC 55.3 direction-dependent against 325.5 symmetric: the friction depends on the direction
    """

    differences: tuple[DirectionDifference, ...]
    bic_symmetric: float
    bic_asymmetric: float
    excluded: tuple[str, ...] = ()
    note: str = ""
    chosen: str = "symmetric"

    @property
    def prefers_asymmetric(self) -> bool:
        """True when the direction-dependent model has the lower BIC."""
        return self.bic_asymmetric < self.bic_symmetric

    @property
    def largest(self) -> DirectionDifference | None:
        """The difference to report: ``F_c`` when it is beyond :data:`Z_LIMIT`, else the largest ``|z|``."""
        if not self.differences:
            return None
        for d in self.differences:
            if d.name == "F_c" and abs(d.z) >= Z_LIMIT:
                return d
        return max(self.differences, key=lambda d: abs(d.z))

    @property
    def differs(self) -> bool:
        """True when some parameter differs beyond :data:`Z_LIMIT` and the BIC prefers the direction-dependent map."""
        big = self.largest
        return big is not None and abs(big.z) >= Z_LIMIT and self.prefers_asymmetric

    def _body(self) -> str:
        big = self.largest
        head = (f"{big.text()} ({abs(big.z):.2g} standard errors apart)" if big is not None
                else "no parameter with standard errors in both directions")
        return (f"{head}; BIC {self.bic_asymmetric:.1f} direction-dependent against {self.bic_symmetric:.1f} "
                "symmetric")

    def line(self) -> str:
        """One report line with the verdict."""
        verdict = ("the friction depends on the direction" if self.differs
                   else "no direction dependence beyond the uncertainty")
        text = f"direction test: {self._body()}: {verdict}"
        if self.chosen == "direction-dependent":
            text += " (direction-dependent map chosen by BIC)"
        if self.note:
            text += f" ({self.note})"
        return text

    def warning(self) -> str:
        """The one-line warning of a symmetric fit whose directions differ."""
        return f"the friction depends on the direction: {self._body()}; {DIRECTION_HINT}"

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"differs": self.differs, "bic_symmetric": self.bic_symmetric, "bic_asymmetric": self.bic_asymmetric,
                "chosen": self.chosen, "z_limit": Z_LIMIT,
                "differences": [d.to_dict() for d in self.differences], "excluded": list(self.excluded),
                "note": self.note}


def direction_test(
    symmetric: StaticFitResult, asymmetric: StaticFitResult, bic_symmetric: float, bic_asymmetric: float,
    offset: bool, units: UnitSystem = LINEAR,
) -> DirectionTest:
    """Compare a symmetric fit with the direction-dependent fit of the same data.

    Parameters
    ----------
    symmetric, asymmetric : StaticFitResult
        The two fits (the direction-dependent one without an offset).
    bic_symmetric, bic_asymmetric : float
        Their BIC on the same weights.
    offset : bool
        Whether the symmetric fit has an offset (``F_c``, ``F_s`` then not compared).
    units : UnitSystem
        The axis kind's units, which the differences name (the fits' rows carry the linear ones).

    Returns
    -------
    DirectionTest
    """
    sides = [n.removesuffix("_pos") for n in (p.name for p in asymmetric.parameters) if n.endswith("_pos")]
    excluded = tuple(n for n in sides if offset and n in ("F_c", "F_s"))
    note = (f"{', '.join(excluded)} not compared: the offset is indistinguishable from a difference of the two "
            "directions' levels" if excluded else "")
    names = list(asymmetric.fitted_names)
    corr = asymmetric.correlation
    rows = []
    for name in sides:
        if name in excluded:
            continue
        p, n = asymmetric[name + "_pos"], asymmetric[name + "_neg"]
        if p.stderr is None or n.stderr is None or not p.identifiable or not n.identifiable:
            continue
        cov = 0.0
        if corr is not None and p.name in names and n.name in names:
            cov = float(corr[names.index(p.name), names.index(n.name)]) * p.stderr * n.stderr
        var = p.stderr**2 + n.stderr**2 - 2.0 * cov
        z = (p.value - n.value) / math.sqrt(var) if var > 0 else (math.inf if p.value != n.value else 0.0)
        rows.append(DirectionDifference(name, units.render(p.unit), p.value, p.stderr, n.value, n.stderr, float(z)))
    bic_s = float(bic_symmetric) if np.isfinite(bic_symmetric) else math.inf
    return DirectionTest(tuple(rows), bic_s, float(bic_asymmetric), excluded, note)


def check_asymmetric(asymmetric: Any) -> None:
    """Refuse anything but True, False and ``"auto"`` for the 'asymmetric' parameter.

    Examples
    --------
    >>> check_asymmetric("yes")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'asymmetric' parameter must be True, False or 'auto'. Got 'yes' instead.
    """
    from ident.errors import InputError

    if not (isinstance(asymmetric, (bool, np.bool_)) or asymmetric == "auto"):
        raise InputError(f"The 'asymmetric' parameter must be True, False or 'auto'. Got {asymmetric!r} instead.")


__all__ = ["DIRECTION_HINT", "OFFSET_ABSORBED", "Z_LIMIT", "DirectionDifference", "DirectionTest", "check_asymmetric",
           "direction_test"]
