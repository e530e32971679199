"""Units of the contract columns: SI factors and the ``HEADER:UNIT`` / ``Name [unit]`` notations.

A column is converted to SI from the unit given in the column mapping
(``HEADER:UNIT``, e.g. ``{"position": "x:mm"}``) or, failing that, from a unit written
in its header as ``Name [unit]`` (``Position [mm]``). Without either the column is taken
to be in SI already. Known units, by the dimension of the contract column:

========== ==========================================================
dimension  units
========== ==========================================================
time       s, sec, ms, us, min, and a number before one of them for a column that
           counts steps of that time (``0.5ms``: a logger's sample index at 2 kHz)
length     m, cm, mm, um, nm (``µm`` and ``μm`` are accepted too)
force      N, kN, mN, uN (``µN``)
velocity   m/s, mm/s, um/s, nm/s, m/min, mm/min
========== ==========================================================

A rotary axis (a joint) gives its angle in ``rad``, ``mrad`` or ``urad``, its velocity in
``rad/s`` or ``mrad/s`` and its torque in ``N m`` (also written ``Nm``), ``mN m`` or
``kN m``: a record whose columns carry such units is the record of a rotary axis
(:func:`axis_of_columns`; :mod:`ident.units`), converted to rad, rad/s and N m.

A force column recorded as a signal (``V``, ``mV``, ``A``, ``mA``, ``%``) loads only
together with a force gain (newtons per signal unit).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from types import MappingProxyType

from ident.data.dataset import OPTIONAL_COLUMNS
from ident.errors import InputError

__all__ = ["CONTRACT_COLUMNS", "REQUIRED_COLUMNS", "ROTARY_UNITS", "UNITS", "axis_of_columns", "split_header",
           "unit_factor", "unit_ratio"]

#: Contract column names, in file order.
CONTRACT_COLUMNS: tuple[str, ...] = ("time", "position", "force", *OPTIONAL_COLUMNS)
#: Columns a record (:func:`ident.data.load_record`) must have.
REQUIRED_COLUMNS: tuple[str, ...] = ("time", "position", "force")

#: Dimension of each contract column.
DIMENSION: Mapping[str, str] = MappingProxyType({
    "time": "time", "position": "length", "reference": "length",
    "force": "force", "friction": "force", "velocity": "velocity",
})

#: Units of a rotary axis by dimension (angle in the place of length, torque of force).
ROTARY_UNITS: Mapping[str, Mapping[str, tuple[int, int]]] = MappingProxyType({
    "length": MappingProxyType({"rad": (1, 1), "mrad": (1, 1000), "urad": (1, 10**6), "µrad": (1, 10**6),
                                "μrad": (1, 10**6)}),
    "force": MappingProxyType({"N m": (1, 1), "Nm": (1, 1), "mN m": (1, 1000), "mNm": (1, 1000),
                               "kN m": (1000, 1), "kNm": (1000, 1)}),
    "velocity": MappingProxyType({"rad/s": (1, 1), "mrad/s": (1, 1000)}),
})

#: Units by dimension: unit -> factor to SI, as an exact ratio (multiplier, divisor),
#: so that ``mm`` converts by an exact division by 1000 (rotary units included).
UNITS: Mapping[str, Mapping[str, tuple[int, int]]] = MappingProxyType({
    "time": MappingProxyType({"s": (1, 1), "sec": (1, 1), "ms": (1, 1000), "us": (1, 10**6),
                              "µs": (1, 10**6), "μs": (1, 10**6), "min": (60, 1)}),
    "length": MappingProxyType({"m": (1, 1), "cm": (1, 100), "mm": (1, 1000), "um": (1, 10**6),
                                "µm": (1, 10**6), "μm": (1, 10**6), "nm": (1, 10**9), **ROTARY_UNITS["length"]}),
    "force": MappingProxyType({"N": (1, 1), "kN": (1000, 1), "mN": (1, 1000), "uN": (1, 10**6),
                               "µN": (1, 10**6), "μN": (1, 10**6), **ROTARY_UNITS["force"]}),
    "velocity": MappingProxyType({"m/s": (1, 1), "mm/s": (1, 1000), "um/s": (1, 10**6),
                                  "µm/s": (1, 10**6), "μm/s": (1, 10**6), "nm/s": (1, 10**9),
                                  "m/min": (1, 60), "mm/min": (1, 60000), **ROTARY_UNITS["velocity"]}),
})
#: SI unit of each dimension.
SI_UNIT: Mapping[str, str] = MappingProxyType({"time": "s", "length": "m", "force": "N", "velocity": "m/s"})
#: Signal units a force column may carry when a force gain converts it to newtons.
SIGNAL_UNITS = frozenset({"V", "mV", "A", "mA", "%"})

_HEADER_UNIT = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\[\]]*)\]\s*$")
_PAREN_UNIT = re.compile(r"^(?P<name>.*?\S)\s*\((?P<unit>[^()]*)\)\s*$")


def unit_factor(unit: str, column: str) -> float:
    """Factor that converts ``column`` values given in ``unit`` to SI.

    Parameters
    ----------
    unit : str
        Unit of the values, e.g. ``"mm"``, ``"uN"``, ``"mm/s"`` (see the module table).
    column : str
        Contract column (``time``, ``position``, ``force``, ``velocity``, ``reference``,
        ``friction``); it fixes the dimension.

    Returns
    -------
    float
        Multiply by it to get SI (s, m, N, m/s).

    Raises
    ------
    InputError
        Unknown column, or a unit that is not a unit of that column's dimension.

    Examples
    --------
    >>> unit_factor("mm", "position"), unit_factor("uN", "friction"), unit_factor("ms", "time")
    (0.001, 1e-06, 0.001)
    """
    if column not in DIMENSION:
        raise InputError(f"unknown column {column!r}; expected one of {', '.join(CONTRACT_COLUMNS)}")
    mult, div = unit_ratio(unit, column, where=f"column {column!r}")
    return mult / div


def unit_ratio(unit: str, key: str, where: str) -> tuple[int, int]:
    """``(multiplier, divisor)`` to SI of ``unit`` for contract column ``key``; InputError prefixed by ``where``.

    Examples
    --------
    >>> unit_ratio("mm/min", "velocity", where="here")
    (1, 60000)
    """
    dimension = DIMENSION[key]
    table = UNITS[dimension]
    if unit in table:
        return table[unit]
    scaled = _scaled_time(unit) if dimension == "time" else None
    if scaled is not None:
        return scaled
    other = [dim for dim, units in UNITS.items() if unit in units]
    known = ", ".join(u for u in table if u.isascii())
    if dimension == "time":
        known += " (or a positive number before one of them: 0.5ms, a column counting steps of 0.5 ms)"
    if other:
        raise InputError(f"{where}: unit {unit!r} is a {other[0]} unit, expected a {dimension} unit for {key}: "
                         f"one of {known}")
    raise InputError(f"{where}: unknown unit {unit!r} for {key}; expected one of {known}")


_SCALED_TIME = re.compile(r"^(?P<count>\d+(?:\.\d*)?|\.\d+)\s*(?P<unit>[^\d\s.]\S*)$")


def _scaled_time(unit: str) -> tuple[int, int] | None:
    """``(multiplier, divisor)`` of a time unit with a number in front (``0.5ms``: the column
    counts steps of 0.5 ms, as a logger's sample index does), or None when ``unit`` is not one.

    Examples
    --------
    >>> _scaled_time("0.5ms"), _scaled_time("250 us"), _scaled_time("2s"), _scaled_time("ms"), _scaled_time("0ms")
    ((1, 2000), (1, 4000), (2, 1), None, None)
    """
    from fractions import Fraction

    match = _SCALED_TIME.match(unit.strip())
    if not match or match.group("unit") not in UNITS["time"]:
        return None
    mult, div = UNITS["time"][match.group("unit")]
    ratio = Fraction(match.group("count")) * Fraction(mult, div)
    return (ratio.numerator, ratio.denominator) if ratio > 0 else None


def split_header(header: str) -> tuple[str, str | None]:
    """``"Position [mm]"`` -> ``("Position", "mm")``; no unit -> ``(header, None)``.

    A unit in parentheses, ``"Position (mm)"``, is read too when the text in them is a
    known unit (:data:`UNITS`, or a signal unit such as ``V``); other parentheses are part
    of the name (``"force (motor)"``).

    Examples
    --------
    >>> split_header("Position [mm]"), split_header("t"), split_header("time (ms)")
    (('Position', 'mm'), ('t', None), ('time', 'ms'))
    >>> split_header("force (motor)")
    ('force (motor)', None)
    """
    match = _HEADER_UNIT.match(header)
    if not match:
        paren = _PAREN_UNIT.match(header)
        if paren and known_unit(paren.group("unit").strip()):
            return paren.group("name").strip(), paren.group("unit").strip()
        return header, None
    unit = match.group("unit").strip()
    return match.group("name").strip(), (unit or None)


def known_unit(unit: str) -> bool:
    """Whether ``unit`` is a unit this module converts (:data:`UNITS`) or a signal unit (``V``, ``A``...).

    Examples
    --------
    >>> known_unit("mm"), known_unit("V"), known_unit("motor")
    (True, True, False)
    """
    return unit in SIGNAL_UNITS or any(unit in units for units in UNITS.values())


def axis_of_columns(units: Mapping[str, str | None], where: str, axis: str | None = None) -> str:
    """Axis kind (``linear`` or ``rotary``) of a record from the units of its columns.

    Parameters
    ----------
    units : mapping of str to (str or None)
        Contract column -> its unit as given by the mapping or the header (None: not given).
    where : str
        The file, for the message.
    axis : {"rotary", "linear"}, optional
        The axis kind the record is said to be of (None: from the units alone).

    Returns
    -------
    str
        ``axis`` when given; else ``rotary`` when a position, velocity or force column is in
        a rotary unit (rad, rad/s, N m...), else ``linear``.

    Raises
    ------
    InputError
        Rotary and linear units mixed (an angle with a force in N, a torque with a position
        in mm), or units of the other kind than ``axis``.

    Examples
    --------
    >>> axis_of_columns({"time": "ms", "position": "rad", "force": None}, "r.csv")
    'rotary'
    >>> axis_of_columns({"position": "mm", "force": "N"}, "r.csv")
    'linear'
    >>> axis_of_columns({"position": None, "force": None}, "r.csv", axis="rotary")
    'rotary'
    >>> axis_of_columns({"position": "rad", "force": "N"}, "r.csv")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: r.csv: column 'position' is in rad (a rotary axis) but column 'force' in N (a linear
        axis); give every column in the units of one axis kind
    """
    rotary: dict[str, str] = {}
    linear: dict[str, str] = {}
    for key, unit in units.items():
        if unit is None or key not in DIMENSION:
            continue
        dimension = DIMENSION[key]
        if unit in ROTARY_UNITS.get(dimension, {}):
            rotary.setdefault(key, unit)
        elif dimension in ROTARY_UNITS and unit in UNITS[dimension]:
            linear.setdefault(key, unit)
    if rotary and linear:
        (rk, ru), (lk, lu) = next(iter(rotary.items())), next(iter(linear.items()))
        raise InputError(f"{where}: column {rk!r} is in {ru} (a rotary axis) but column {lk!r} in {lu} (a linear "
                         f"axis); give every column in the units of one axis kind")
    found = "rotary" if rotary else "linear"
    if axis is not None and (rotary if axis == "linear" else linear):
        key, unit = next(iter((rotary if axis == "linear" else linear).items()))
        raise InputError(f"{where}: column {key!r} is in {unit}, a unit of a {'rotary' if rotary else 'linear'} "
                         f"axis, but the 'axis' parameter declares a {axis} record: give it in "
                         f"{_unit_names(DIMENSION[key], axis)}")
    return axis or found


def _unit_names(dimension: str, axis: str) -> str:
    """The units of ``dimension`` on an axis kind, for a message (ASCII spellings, no aliases).

    Examples
    --------
    >>> _unit_names("length", "rotary"), _unit_names("force", "linear")
    ('rad, mrad or urad', 'N, kN, mN or uN')
    """
    rotary = ROTARY_UNITS[dimension]
    names = [u for u in (rotary if axis == "rotary" else UNITS[dimension])
             if u.isascii() and (axis == "rotary" or u not in rotary) and u not in {"Nm", "mNm", "kNm"}]
    return ", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0]
