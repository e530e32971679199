"""The unit system of an axis: linear (m, N, kg) or rotary (rad, N m, kg m^2).

Every computation of the workbench is unit-agnostic: a rotary joint's angle [rad],
torque [N m] and inertia [kg m^2] take the places of a linear axis' position [m], force
[N] and mass [kg], and the same equations hold. What changes is the names of the units
in reports, model files and figures. Parameter tables (:mod:`ident.models.parameters`)
write each unit once, for the linear axis (SI); :func:`render_unit` turns such a unit into
the unit of the same dimension on another axis kind, and :class:`UnitSystem` names the
units of one axis kind.

A model file of a rotary axis carries the top-level key ``"axis_kind": "rotary"`` (a linear
axis' file has no such key: linear is the default).

Examples
--------
>>> ROTARY.force, ROTARY.damping, render_unit("N s/m", "rotary"), render_unit("N s/m", "linear")
('N m', 'N m s/rad', 'N m s/rad', 'N s/m')
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType

from ident.errors import InputError

__all__ = ["AXIS_KINDS", "LINEAR", "ROTARY", "UnitSystem", "axis_entry", "axis_line", "check_axis", "check_same_axis",
           "render_unit", "unit_system"]

#: Axis kinds, the default first.
AXIS_KINDS: tuple[str, ...] = ("linear", "rotary")


@dataclass(frozen=True)
class UnitSystem:
    """Names of the units of one axis kind.

    Parameters
    ----------
    axis : str
        ``"linear"`` or ``"rotary"``.
    position, velocity, acceleration : str
        Units of the position (displacement), velocity and acceleration.
    force : str
        Unit of the force (torque on a rotary axis).
    mass : str
        Unit of the mass (inertia).
    stiffness, damping : str
        Units of a stiffness (force per position) and of a viscous coefficient (force per velocity).

    Examples
    --------
    >>> LINEAR.stiffness, ROTARY.mass, ROTARY.render("N/m")
    ('N/m', 'kg m^2', 'N m/rad')
    """

    axis: str
    position: str
    velocity: str
    acceleration: str
    force: str
    mass: str
    stiffness: str
    damping: str

    @property
    def force_name(self) -> str:
        """What the force is called in texts and figures: ``force``, or ``torque`` on a rotary axis.

        Examples
        --------
        >>> f"motor {LINEAR.force_name} [{LINEAR.force}]", f"motor {ROTARY.force_name} [{ROTARY.force}]"
        ('motor force [N]', 'motor torque [N m]')
        """
        return "torque" if self.axis == "rotary" else "force"

    @property
    def table(self) -> Mapping[str, str]:
        """Linear SI unit -> this system's unit of the same dimension."""
        return _TABLES[self.axis]

    def render(self, si_unit: str) -> str:
        """The unit of this axis kind with the dimension of the linear SI unit ``si_unit``.

        Units without a length or force dimension (``s``, ``1/s``, ``rad``, ``-``, ``%``,
        ``samples``) are the same on every axis kind.

        Raises
        ------
        KeyError
            A unit whose dimension is not known here.
        """
        if self.axis == "linear":
            return si_unit
        return self.table[si_unit]


LINEAR = UnitSystem("linear", "m", "m/s", "m/s^2", "N", "kg", "N/m", "N s/m")
"""Units of a linear axis (SI): the units written in the parameter tables."""

# Linear SI unit -> rotary unit, for every unit the parameter tables use (the one place
# of the rotary names: ROTARY below is read from it).
_ROTARY_TABLE: Mapping[str, str] = MappingProxyType({
    "m": "rad", "m/s": "rad/s", "m/s^2": "rad/s^2", "m/s^3": "rad/s^3", "N": "N m", "kg": "kg m^2",
    "N/m": "N m/rad", "N s/m": "N m s/rad", "N/s": "N m/s", "N/(m s)": "N m/(rad s)", "cmd s/m": "cmd s/rad",
    "m/N": "rad/(N m)", "mm": "mrad", "mm/s": "mrad/s", "um": "urad", "dB re 1 m/N": "dB re 1 rad/(N m)",
    "N^2/Hz": "(N m)^2/Hz",
    "s": "s", "1/s": "1/s", "Hz": "Hz", "rad": "rad", "-": "-", "": "", "%": "%", "samples": "samples",
})
_TABLES: Mapping[str, Mapping[str, str]] = MappingProxyType({"rotary": _ROTARY_TABLE})

ROTARY = UnitSystem("rotary", **{f.name: _ROTARY_TABLE[getattr(LINEAR, f.name)] for f in fields(UnitSystem)
                                 if f.name != "axis"})
"""Units of a rotary axis (a joint): angle, torque, inertia (from the linear units through the table)."""


def check_axis(axis: object, name: str = "axis") -> str:
    """``axis`` if it is an axis kind (:data:`AXIS_KINDS`), else InputError naming ``name``.

    Examples
    --------
    >>> check_axis("rotary")
    'rotary'
    >>> check_axis("angular")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'axis' parameter must be one of linear, rotary. Got 'angular' instead.
    """
    if not isinstance(axis, str) or axis not in AXIS_KINDS:
        raise InputError(f"The '{name}' parameter must be one of {', '.join(AXIS_KINDS)}. Got {axis!r} instead.")
    return axis


def unit_system(axis: str = "linear") -> UnitSystem:
    """The :class:`UnitSystem` of an axis kind.

    Examples
    --------
    >>> unit_system("rotary").position
    'rad'
    """
    return ROTARY if check_axis(axis) == "rotary" else LINEAR


def render_unit(si_unit: str, axis: str = "linear") -> str:
    """A parameter's unit on an axis kind, from its linear SI unit (its dimension).

    Examples
    --------
    >>> render_unit("kg", "rotary"), render_unit("m", "rotary"), render_unit("-", "rotary")
    ('kg m^2', 'rad', '-')
    """
    return unit_system(axis).render(si_unit)


def unit_words(unit: str) -> str:
    """A unit's words one space apart, a product written with a space or ``*``, no space around a
    ``/``: how two spellings of a unit in a file are compared (``N ms/m``, a newton millisecond, is
    not ``N m s/m``).

    Examples
    --------
    >>> unit_words("N*s/m") == unit_words("N  s / m") == "N s/m", unit_words("N ms/m")
    (True, 'N ms/m')
    """
    words = " ".join(unit.replace("*", " ").replace("\u00b7", " ").split())
    return words.replace(" /", "/").replace("/ ", "/")


def stated_unit(entry: object) -> object | None:
    """The unit a file's ``{"value": ..., "unit": ...}`` entry states: None where it states none (a
    bare number, no ``unit`` key, or an empty one), else the entry's ``unit`` as written.

    Examples
    --------
    >>> stated_unit({"value": 1.0, "unit": "N/V"}), stated_unit({"value": 1.0, "unit": ""}), stated_unit(2.0)
    ('N/V', None, None)
    """
    unit = entry.get("unit") if isinstance(entry, dict) else None
    return None if unit is None or unit == "" else unit


def spelt_as(unit: object, *expected: str) -> bool:
    """Whether ``unit`` is a text that spells one of ``expected`` (:func:`unit_words`).

    Examples
    --------
    >>> spelt_as("N*s / m", "N s/m"), spelt_as("N ms/m", "N s/m", "N m s/rad"), spelt_as(3, "N")
    (True, False, False)
    """
    return isinstance(unit, str) and unit_words(unit) in {unit_words(e) for e in expected}


def axis_line(axis: str) -> str | None:
    """The report line naming a rotary axis' units (None for a linear axis, whose reports stay as they are).

    Examples
    --------
    >>> axis_line("rotary")
    'axis: rotary (angle rad, velocity rad/s, torque N m, inertia kg m^2)'
    >>> axis_line("linear") is None
    True
    """
    if axis == "linear":
        return None
    u = unit_system(axis)
    return f"axis: {axis} (angle {u.position}, velocity {u.velocity}, torque {u.force}, inertia {u.mass})"


def axis_entry(axis: str) -> dict[str, str]:
    """The ``axis_kind`` entry of an output document: ``{"axis_kind": axis}`` on a rotary axis,
    nothing on a linear one (whose documents stay as they were).

    Examples
    --------
    >>> axis_entry("rotary"), axis_entry("linear")
    ({'axis_kind': 'rotary'}, {})
    """
    return {"axis_kind": axis} if axis != "linear" else {}


def check_same_axis(model_axis: str, data_axis: str, model: str, data: str, what: str = "model") -> None:
    """Refuse a model of one axis kind on a record of the other (InputError, one line).

    Parameters
    ----------
    model_axis, data_axis : str
        Axis kinds of the model file and of the record.
    model, data : str
        Their names for the message (file names).
    what : str
        What the first one is (``model``, or ``record`` when two records are compared).

    Examples
    --------
    >>> check_same_axis("linear", "linear", "m.json", "r.csv")
    >>> check_same_axis("rotary", "linear", "m.json", "r.csv")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: m.json is a model of a rotary axis (rad, N m) but r.csv is a record of a linear axis (m, N)
    """
    if model_axis != data_axis:
        m, d = unit_system(model_axis), unit_system(data_axis)
        raise InputError(f"{model} is a {what} of a {model_axis} axis ({m.position}, {m.force}) but {data} is a "
                         f"record of a {data_axis} axis ({d.position}, {d.force})")
