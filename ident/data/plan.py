"""Experiment plans: reference trajectories a drive can run for the identification records.

A plan is what a user runs on their own axis: a sampled reference (time, position,
velocity, acceleration) inside the limits of the machine (stroke, speed, acceleration,
jerk, sample time). Three plans, one per identification record:

* :func:`plan_constant_velocity`: plateaus of constant speed in both directions,
  log-spaced from well below the expected Stribeck velocity to the top speed, each long
  enough in time (and in travel, several cogging pitches where a pitch is given), joined
  by jerk-limited speed changes (S-curves); each ``+v`` run is followed by a ``-v`` run
  back, so the axis never leaves its stroke.
* :func:`plan_presliding`: from rest, nested reversals of decreasing amplitude (the
  virgin curve and non-local memory), then gross-sliding strokes through the Stribeck
  region.
* :func:`plan_frf`: a periodic multisine in the acceleration riding on a one-way move
  (the axis never reverses, so friction does not bias the plant's FRF).

Every speed change is a raised-cosine S-curve in velocity (:func:`~ident.data.generators.smooth_profile`):
velocity and acceleration are continuous and the jerk is bounded. Positions are measured
from the start of the usable stroke: every sample lies in ``[0, stroke]``; the
constant-velocity and FRF plans start at 0, the pre-sliding plan in the middle of the stroke.

A plan is written as a CSV (``time, position, velocity, acceleration`` [s, m, m/s, m/s^2])
whose ``#`` header lines hold the plan's kind and settings (:meth:`ExperimentPlan.csv_text`,
:func:`read_plan`); :func:`simulate_plan` runs one on the simulated axis, so that a plan is
tested (its record fitted back) before it goes to a machine.

Examples
--------
>>> plan = plan_constant_velocity(MachineLimits(stroke=0.05, max_velocity=0.01), speeds=3)
>>> plan.kind, plan.settings["plateau_velocities"]
('constant-velocity', [5e-05, 0.000707106781187, 0.01])
>>> p = plan.peaks()
>>> bool(p["max_abs_velocity"] <= 0.01 and p["position_max"] <= 0.05)
True
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ident.data.generators import (
    Experiment,
    MeasurementSetup,
    _integrate,
    _run,
    check_record_size,
    multisine,
    nested_reversals,
    plateau_velocities,
    smooth_profile,
)
from ident.errors import InputError
from ident.units import axis_entry, check_axis, unit_system

if TYPE_CHECKING:  # pragma: no cover
    from ident.models.plant import AxisPlant

PLAN_KINDS = ("constant-velocity", "presliding", "frf")
"""The plans :func:`make_plan` knows."""

HEADER = "friction-ident experiment plan"
"""First ``#`` line of a plan file: ``friction-ident experiment plan: KIND``."""

STRIBECK_FRACTION = 40.0
"""The slowest constant-velocity plateau runs at ``stribeck_velocity / STRIBECK_FRACTION``."""

PRESLIDING_RATIOS = (1.0, 2.0 / 3.0, 0.4, 0.2, 0.1)
"""Reversal amplitudes of the pre-sliding plan as fractions of ``max_displacement``."""

LONG_PLAN_SECONDS = 3600.0
"""A plan lasting longer than this [s] (an hour of the machine's time) is reported with a warning."""

LONG_PLAN_SAMPLES = 3_600_000
"""A plan of more samples than this (an hour at 1 kHz, a plan file of about 150 MB) is reported with a warning."""

SETTING_UNITS = {
    "stroke": "m", "max_velocity": "m/s", "max_acceleration": "m/s^2", "max_jerk": "m/s^3",
    "sample_time": "s", "force_limit": "N", "mass": "kg", "friction_force": "N", "acceleration_limit": "m/s^2",
    "stribeck_velocity": "m/s", "hold_time": "s", "min_hold_time": "s", "pitch": "m", "rest_time": "s",
    "plateau_velocities": "m/s", "plateau_holds": "s", "max_displacement": "m", "amplitudes": "m",
    "frequency": "Hz", "gross_amplitude": "m", "gross_frequency": "Hz", "start_position": "m", "velocity": "m/s",
    "f_min": "Hz", "f_max": "Hz", "period": "s", "lines_hz": "Hz", "line_acceleration": "m/s^2",
    "excitation_start": "s", "excitation_stop": "s",
}
"""Unit of each setting that has one (written into the plan file's header)."""

_SETTING = re.compile(r"^(?P<name>\w+)(?: \[(?P<unit>[^\]]+)\])?: (?P<value>.*)$")


SHORT_DIGITS = 12
"""Significant digits of a plan setting in the file's header (the columns' precision)."""


def short_numbers(value: Any) -> Any:
    """``value`` with each float (also inside lists and dicts) rounded to :data:`SHORT_DIGITS`
    significant digits, so that its JSON is short: ``2e-05``, not ``1.9999999999999998e-05``.

    Examples
    --------
    >>> json.dumps(short_numbers({"a": [3e-05, 1e-05 * 2.0 * (1 - 1e-16), 4], "b": True}))
    '{"a": [3e-05, 2e-05, 4], "b": true}'
    """
    if isinstance(value, float):
        return float(f"{value:.{SHORT_DIGITS}g}") if math.isfinite(value) else value
    if isinstance(value, (list, tuple)):
        return [short_numbers(v) for v in value]
    if isinstance(value, dict):
        return {k: short_numbers(v) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class ExperimentPlan:
    """A reference trajectory for one identification record, with the settings that made it.

    Attributes
    ----------
    kind : str
        One of :data:`PLAN_KINDS`.
    settings : dict
        The limits and choices of the plan (SI units, see :data:`SETTING_UNITS`).
    time : ndarray
        Sample times [s], from 0 on a uniform grid of ``settings["sample_time"]``.
    position : ndarray
        Position reference [m], inside ``[0, settings["stroke"]]``.
    velocity : ndarray
        Velocity reference [m/s].
    acceleration : ndarray
        Acceleration reference [m/s^2] (central differences of the velocity).

    Examples
    --------
    >>> plan = plan_presliding(MachineLimits(stroke=0.01), max_displacement=20e-6, gross_amplitude=0.0)
    >>> round(float(np.ptp(plan.position)) * 1e6, 6), plan.report().splitlines()[0]
    (40.0, 'plan presliding: 56001 samples, 56.0 s at 1000 Hz')
    """

    kind: str
    settings: dict[str, Any]
    time: NDArray[np.float64] = field(repr=False)
    position: NDArray[np.float64] = field(repr=False)
    velocity: NDArray[np.float64] = field(repr=False)
    acceleration: NDArray[np.float64] = field(repr=False)
    axis: str = "linear"

    def on_axis(self, axis: str) -> ExperimentPlan:
        """The same plan for an axis kind (:mod:`ident.units`): on a rotary axis (a joint) its
        positions are angles [rad] and its settings in rad, rad/s, N m, kg m^2; the numbers stay."""
        from dataclasses import replace

        from ident.units import check_axis

        return replace(self, axis=check_axis(axis))

    def _u(self, si_unit: str) -> str:
        from ident.units import render_unit

        return render_unit(si_unit, self.axis)

    def __post_init__(self) -> None:
        for name in ("time", "position", "velocity", "acceleration"):
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def sample_time(self) -> float:
        """Sample time [s]."""
        return float(self.settings["sample_time"])

    @property
    def duration(self) -> float:
        """Time the plan covers [s]."""
        return float(self.time[-1] - self.time[0]) + self.sample_time

    @property
    def jerk(self) -> NDArray[np.float64]:
        """Jerk [m/s^3] between samples: differences of the acceleration over the sample time."""
        return np.diff(self.acceleration) / self.sample_time

    def peaks(self) -> dict[str, float]:
        """What the plan asks of the machine: peak speed, acceleration, jerk and the positions covered.

        Returns
        -------
        dict
            ``max_abs_velocity`` [m/s], ``max_abs_acceleration`` [m/s^2], ``max_abs_jerk``
            [m/s^3], ``position_min`` and ``position_max`` [m], ``duration`` [s].
        """
        return {
            "max_abs_velocity": float(np.abs(self.velocity).max()),
            "max_abs_acceleration": float(np.abs(self.acceleration).max()),
            "max_abs_jerk": float(np.abs(self.jerk).max()) if len(self.time) > 1 else 0.0,
            "position_min": float(self.position.min()),
            "position_max": float(self.position.max()),
            "duration": self.duration,
        }

    def warnings(self) -> tuple[str, ...]:
        """What a user may not expect of the plan: one that lasts over :data:`LONG_PLAN_SECONDS` or holds
        over :data:`LONG_PLAN_SAMPLES` samples, with its size and the settings that shorten it.

        Examples
        --------
        >>> plan_presliding(MachineLimits(stroke=0.01), gross_amplitude=0.0).warnings()
        ()
        >>> slow = plan_constant_velocity(MachineLimits(stroke=0.3, sample_time=0.01), speeds=2, pitch=0.04)
        >>> print(slow.warnings()[0])  # doctest: +NORMALIZE_WHITESPACE
        the plan lasts 1.33 h (480481 samples, a plan file of about 13.3 MB): the slowest plateau (5e-05 m/s)
        holds 2400 s each way to travel 3 pitches of 0.04 m: fewer 'pitches' or a larger 'stribeck_velocity'
        (the slowest plateau runs 40 times slower) shorten it
        """
        samples = len(self.time)
        if self.duration <= LONG_PLAN_SECONDS and samples <= LONG_PLAN_SAMPLES:
            return ()
        s, u = self.settings, self._u
        if self.kind == "constant-velocity":
            slowest, hold = s["plateau_velocities"][0], s["plateau_holds"][0]
            how = (f"the slowest plateau ({slowest:.4g} {u('m/s')}) holds {hold:.4g} s each way"
                   + (f" to travel {s['pitches']} pitches of {s['pitch']:g} {u('m')}: fewer 'pitches' or a larger "
                      "'stribeck_velocity' (the slowest plateau runs 40 times slower) shorten it"
                      if s.get("pitch") is not None and hold > s["hold_time"] else
                      ": a larger 'stribeck_velocity', fewer 'speeds' or a shorter 'hold_time' shorten it"))
        elif self.kind == "presliding":
            how = "a higher 'frequency' of the nested strokes or fewer 'gross_cycles' shorten it"
        else:
            how = "fewer 'periods' or a shorter 'period' shorten it"
        if samples > LONG_PLAN_SAMPLES:
            how += ", a longer 'sample_time' thins it"
        return (f"the plan lasts {_hours(self.duration)} ({samples} samples, a plan file of about "
                f"{self._csv_megabytes():.3g} MB): {how}",)

    def _csv_megabytes(self) -> float:
        """Size of :meth:`csv_text` [MB], from the rows of a thousand samples spread over the plan."""
        import io

        pick = np.unique(np.linspace(0, len(self.time) - 1, min(len(self.time), 1000)).astype(int))
        buffer = io.StringIO()
        np.savetxt(buffer, np.column_stack([self.time, self.position, self.velocity, self.acceleration])[pick],
                   fmt="%.12g", delimiter=",")
        return len(buffer.getvalue()) / len(pick) * len(self.time) / 1e6

    def report(self) -> str:
        """A few lines: the plan's size, its peaks against its limits (and :meth:`warnings`)."""
        from ident.data.dataset import describe_time

        s, p, u = self.settings, self.peaks(), self._u
        lines = [f"plan {self.kind}: {describe_time(self.time)}",
                 f"  position {p['position_min'] * 1e3:.4g}..{p['position_max'] * 1e3:.4g} {u('mm')} "
                 f"(stroke {s['stroke'] * 1e3:.4g} {u('mm')})",
                 f"  |velocity| <= {p['max_abs_velocity']:.4g} {u('m/s')} (limit {s['max_velocity']:.4g})",
                 f"  |acceleration| <= {p['max_abs_acceleration']:.4g} {u('m/s^2')} "
                 f"(limit {s['acceleration_limit']:.4g})",
                 f"  |jerk| <= {p['max_abs_jerk']:.4g} {u('m/s^3')} (limit {s['max_jerk']:.4g})"]
        if self.axis != "linear":
            from ident.units import axis_line

            lines.insert(1, f"  {axis_line(self.axis)}")
        if self.kind == "constant-velocity":
            speeds = s["plateau_velocities"]
            lines.append(f"  {len(speeds)} speeds {speeds[0] * 1e3:.4g}..{speeds[-1] * 1e3:.4g} {u('mm/s')}, "
                         "both ways, "
                         f"plateaus {min(s['plateau_holds']):.3g}..{max(s['plateau_holds']):.3g} s")
        elif self.kind == "presliding":
            amps = ", ".join(f"{a * 1e6:.3g}" for a in s["amplitudes"])
            gross = (f"{s['gross_cycles']} gross cycles of +-{s['gross_amplitude'] * 1e3:.4g} {u('mm')}"
                     if s["gross_amplitude"] > 0 else "no gross sliding")
            lines.append(f"  reversals {amps} {u('um')} from rest at {s['start_position'] * 1e3:.4g} {u('mm')}; "
                         f"{gross}")
        else:
            lines.append(f"  {len(s['lines_hz'])} lines {s['lines_hz'][0]:.3g}..{s['lines_hz'][-1]:.3g} Hz, "
                         f"{s['periods']} periods of {s['period']:.3g} s on {s['velocity'] * 1e3:.4g} {u('mm/s')}, "
                         f"{s['line_acceleration']:.3g} {u('m/s^2')} a line")
        lines += [f"warning: {w}" for w in self.warnings()]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: kind, settings, peaks and size (not the samples)."""
        return {"kind": self.kind, "settings": dict(self.settings), "peaks": self.peaks(),
                "n_samples": int(len(self.time)), **axis_entry(self.axis)}

    def csv_text(self) -> str:
        """The plan file: ``#`` lines with the kind and each setting, then the four columns.

        Examples
        --------
        >>> text = plan_frf(MachineLimits(stroke=0.3), periods=2, n_lines=3).csv_text()
        >>> text.splitlines()[0], text.splitlines()[3]
        ('# friction-ident experiment plan: frf', '# stroke [m]: 0.3')
        """
        u = self._u
        lines = [f"# {HEADER}: {self.kind}",
                 f"# columns: time s, position {u('m')} (from the start of the stroke), velocity {u('m/s')}, "
                 f"acceleration {u('m/s^2')}",
                 "# positions lie in [0, stroke]: move the axis to the plan's first position before running it"]
        if self.axis != "linear":
            lines.insert(1, f"# axis: {self.axis}")
        for name, value in self.settings.items():
            unit = SETTING_UNITS.get(name)
            unit = u(unit) if unit else unit
            label = f"{name} [{unit}]" if unit else name
            lines.append(f"# {label}: {json.dumps(short_numbers(value), allow_nan=False)}")
        lines.append("time,position,velocity,acceleration")
        import io

        table = np.column_stack([self.time, self.position, self.velocity, self.acceleration])
        buffer = io.StringIO()
        np.savetxt(buffer, table, fmt="%.12g", delimiter=",")
        return "\n".join(lines) + "\n" + buffer.getvalue()

    def plot(self, ax: Any = None) -> Any:
        """Position and velocity against time (and, for a pre-sliding plan, its nested reversals).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw the velocity [mm/s] into these axes. Default: a new figure with the
            position [mm] above the velocity (on a symmetric-log axis for a constant-velocity
            plan); a pre-sliding plan adds a third panel, the displacement from the start
            [um] over the nested reversals, with the planned amplitudes.

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.
        """
        u = self._u
        if ax is not None:
            from ident.plotting import single_axes

            ax = single_axes(ax, "the planned velocity against time")
            ax.plot(self.time, self.velocity * 1e3, lw=0.8)
            ax.set_xlabel("time [s]")
            ax.set_ylabel(f"velocity [{u('mm/s')}]")
            ax.set_title(f"plan {self.kind}")
            return ax.figure
        from ident.plotting import inch_margins, new_figure, plot_columns, symlog_scale

        zoom = self.kind == "presliding"
        size = (9.0, 7.5 if zoom else 5.0)
        # Fixed margins (no layout engine measuring every text twice): short labels, plain ticks.
        fig, axes = new_figure(3 if zoom else 2, 1, size=size, sharex=not zoom,
                               margins=inch_margins(size, 3 if zoom else 2, 1, left=0.85, right=0.2, bottom=0.55,
                                                    top=0.35, hgap=0.8 if zoom else 0.2))
        top, bottom = axes[0, 0], axes[1, 0]
        stroke = self.settings["stroke"] * 1e3
        # Lines through the extremes of each pixel column: the look of every sample at a few
        # thousand points (a constant-velocity plan has millions).
        plot_columns(top, self.time, self.position * 1e3, lw=0.8)
        if zoom:  # the millimetre strokes would be a flat line between the stroke's ends
            top.set_title(f"plan {self.kind} (stroke 0..{stroke:.4g} {u('mm')})")
        else:
            top.axhline(stroke, color="0.6", lw=0.6, ls="--")
            top.axhline(0.0, color="0.6", lw=0.6, ls="--")
            top.set_title(f"plan {self.kind}")
        top.set_ylabel(f"position [{u('mm')}]")
        plot_columns(bottom, self.time, self.velocity * 1e3, lw=0.8)
        bottom.set_ylabel(f"velocity [{u('mm/s')}]")
        bottom.set_xlabel("time [s]")
        if self.kind == "constant-velocity":
            symlog_scale(bottom, max(self.settings["plateau_velocities"][0] * 1e3, 1e-6),
                         float(np.max(np.abs(self.velocity))) * 1e3)
        if zoom:
            self._plot_nested(axes[2, 0])
        return fig

    def _plot_nested(self, ax: Any) -> None:
        """The nested reversals of a pre-sliding plan: displacement from the start [um] up to
        the first gross stroke, with the planned amplitudes dotted."""
        u = self._u
        start, largest = self.settings["start_position"], self.settings["max_displacement"]
        d = (self.position - start) * 1e6
        beyond = np.flatnonzero(np.abs(d) > 1.5 * largest * 1e6)
        end = len(d)
        if len(beyond):  # up to the rest before the first gross stroke
            rest = np.flatnonzero(self.velocity[:beyond[0]] == 0.0)
            end = int(rest[-1]) + 1 if len(rest) else int(beyond[0])
        from ident.plotting import plot_columns

        plot_columns(ax, self.time[:end], d[:end], lw=0.8)
        amplitudes = np.asarray(self.settings["amplitudes"], dtype=float) * 1e6
        ax.hlines(np.r_[amplitudes, -amplitudes], 0.0, 1.0, transform=ax.get_yaxis_transform(), colors="0.6",
                  lw=0.6, ls=":")
        ax.set(xlabel="time [s]", ylabel=f"displacement [{u('um')}]",
               title=f"nested reversals from rest at {start * 1e3:.4g} {u('mm')} (amplitudes dotted)")


# --------------------------------------------------------------------------- checks


def _positive(name: str, value: Any, unit: str, upper: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value <= 0 or (upper is not None and value > upper):
        where = f"in (0, {upper:g}]" if upper is not None else "> 0"
        raise InputError(f"The '{name}' parameter must be a number {where} {unit}. Got {value!r} instead.")
    return float(value)


def _non_negative(name: str, value: Any, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value < 0:
        raise InputError(f"The '{name}' parameter must be a number >= 0 {unit}. Got {value!r} instead.")
    return float(value)


def _count(name: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise InputError(f"The '{name}' parameter must be an int in [{low}, {high}]. Got {value!r} instead.")
    return int(value)


@dataclass(frozen=True)
class MachineLimits:
    """What the axis allows: every plan keeps its samples within these limits.

    Parameters
    ----------
    stroke : float
        Usable travel of the axis [m]; every planned position lies in ``[0, stroke]``.
    max_velocity : float
        Speed limit [m/s].
    max_acceleration : float
        Acceleration limit [m/s^2].
    max_jerk : float
        Jerk limit [m/s^3].
    sample_time : float
        Sample time of the drive's reference [s], at most 0.1 s.
    force_limit : float, optional
        Motor force limit [N]; with ``mass`` it bounds the acceleration by
        ``(force_limit - friction_force) / mass``.
    mass : float, optional
        Moving mass [kg] (given with ``force_limit``).
    friction_force : float
        Largest friction force expected [N], kept out of ``force_limit``.
    axis : {"linear", "rotary"}
        Axis kind (:mod:`ident.units`): on a rotary axis (a joint) the limits are in rad, rad/s,
        rad/s^2, rad/s^3, N m and kg m^2 (the same numbers), and so are the messages and the
        plans made within them (:attr:`ExperimentPlan.axis`).

    Raises
    ------
    InputError
        A limit out of range, a force limit without a mass, or one not above the friction.

    Examples
    --------
    >>> MachineLimits(max_acceleration=5.0, force_limit=100.0, mass=20.0, friction_force=40.0).acceleration_limit
    3.0
    >>> MachineLimits(stroke=0.0)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'stroke' parameter must be a number > 0 m. Got 0.0 instead.
    >>> MachineLimits(max_velocity=-1.0, axis="rotary")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'max_velocity' parameter must be a number > 0 rad/s. Got -1.0 instead.
    """

    stroke: float = 0.1
    max_velocity: float = 0.1
    max_acceleration: float = 1.0
    max_jerk: float = 1000.0
    sample_time: float = 1e-3
    force_limit: float | None = None
    mass: float | None = None
    friction_force: float = 0.0
    axis: str = "linear"

    def __post_init__(self) -> None:
        u = unit_system(check_axis(self.axis)).render
        _positive("stroke", self.stroke, u("m"))
        _positive("max_velocity", self.max_velocity, u("m/s"))
        _positive("max_acceleration", self.max_acceleration, u("m/s^2"))
        _positive("max_jerk", self.max_jerk, u("m/s^3"))
        _positive("sample_time", self.sample_time, "s", upper=0.1)
        friction = _non_negative("friction_force", self.friction_force, u("N"))
        if (self.force_limit is None) != (self.mass is None):
            raise InputError(f"The 'force_limit' parameter needs the 'mass' parameter ({u('kg')}) and the other way "
                             f"round: together they give an acceleration limit")
        if self.force_limit is not None and self.mass is not None:
            force = _positive("force_limit", self.force_limit, u("N"))
            _positive("mass", self.mass, u("kg"))
            if force <= friction:
                raise InputError(f"The 'force_limit' parameter must exceed the 'friction_force' parameter "
                                 f"({friction:g} {u('N')}): no {unit_system(self.axis).force_name} is left to "
                                 f"accelerate the axis. Got {force:g} {u('N')} instead.")

    @property
    def acceleration_limit(self) -> float:
        """The acceleration a plan may use [m/s^2]: ``max_acceleration``, or less where the force limits it."""
        if self.force_limit is None or self.mass is None:
            return float(self.max_acceleration)
        return min(float(self.max_acceleration), (self.force_limit - self.friction_force) / self.mass)

    def to_dict(self) -> dict[str, Any]:
        """The limits as plan settings (SI; the force entries only where a force limit is given)."""
        settings: dict[str, Any] = {name: float(getattr(self, name)) for name in
                                    ("stroke", "max_velocity", "max_acceleration", "max_jerk", "sample_time")}
        if self.force_limit is not None and self.mass is not None:
            settings.update(force_limit=float(self.force_limit), mass=float(self.mass),
                            friction_force=float(self.friction_force))
        settings["acceleration_limit"] = self.acceleration_limit
        return settings


def _hours(seconds: float) -> str:
    """A duration in hours, or in minutes below an hour.

    Examples
    --------
    >>> _hours(6511.4), _hours(1200.0)
    ('1.81 h', '20 min')
    """
    return f"{seconds / 3600:.3g} h" if seconds >= 3600 else f"{seconds / 60:.3g} min"


def _ceil_steps(duration: float, step: float, multiple: int = 1) -> float:
    """``duration`` rounded up to a whole number of ``multiple * step`` [s]."""
    unit = multiple * step
    return max(math.ceil(duration / unit - 1e-9), 1) * unit


def _transition(change: float, settings: dict[str, Any]) -> float:
    """Duration [s] of a raised-cosine speed change of ``change`` [m/s] within the limits.

    A change ``dv`` over ``T`` along ``(1 - cos(pi t / T)) / 2`` peaks at ``pi dv / (2 T)``
    in acceleration and ``pi^2 dv / (2 T^2)`` in jerk.
    """
    dv = abs(change)
    ts = settings["sample_time"]
    duration = max(math.pi * dv / (2 * settings["acceleration_limit"]),
                   math.pi * math.sqrt(dv / (2 * settings["max_jerk"])), 4 * ts)
    return _ceil_steps(duration, ts)


def _bump(distance: float, settings: dict[str, Any], shortest: float) -> tuple[float, float]:
    """Duration [s] and peak speed [m/s] of a stroke of ``distance`` [m] from rest to rest.

    The velocity is a raised-cosine bump of ``T``: peak speed ``2 D / T``, acceleration
    ``2 pi D / T^2``, jerk ``4 pi^2 D / T^3``.
    """
    d = abs(distance)
    ts = settings["sample_time"]
    duration = max(shortest, 2 * d / settings["max_velocity"],
                   math.sqrt(2 * math.pi * d / settings["acceleration_limit"]),
                   (4 * math.pi ** 2 * d / settings["max_jerk"]) ** (1 / 3), 8 * ts)
    duration = _ceil_steps(duration, ts, multiple=2)
    return duration, 2 * distance / duration


def _plan(kind: str, settings: dict[str, Any], velocity: NDArray[np.float64], start: float,
          axis: str = "linear") -> ExperimentPlan:
    ts = settings["sample_time"]
    position = start + _integrate(velocity, ts)
    # Clip the rounding of the integration (1e-18 m) at the stroke's ends.
    position = np.clip(position, 0.0, settings["stroke"])
    time = np.arange(len(velocity)) * ts
    return ExperimentPlan(kind=kind, settings=settings, time=time, position=position, velocity=velocity,
                          acceleration=np.gradient(velocity, ts), axis=axis)


# --------------------------------------------------------------------------- plans


def plan_constant_velocity(
    limits: MachineLimits = MachineLimits(),
    *,
    stribeck_velocity: float = 2e-3,
    speeds: int = 14,
    hold_time: float = 1.5,
    min_hold_time: float = 0.5,
    pitch: float | None = None,
    pitches: int = 3,
    rest_time: float = 0.2,
) -> ExperimentPlan:
    """Constant-velocity plan: plateaus both ways for the friction-velocity map.

    ``speeds`` plateau speeds log-spaced (:func:`~ident.data.generators.plateau_velocities`)
    from ``stribeck_velocity / 40`` to ``max_velocity``; for each, a run at ``+v`` and one
    back at ``-v`` from the start of the stroke, each with an S-curve speed change at both
    ends and a rest after. Each plateau lasts ``hold_time``, shortened at high speed to fit
    the stroke, but never below ``min_hold_time`` nor below the time to travel ``pitches``
    cogging pitches (where ``pitch`` is given).

    Parameters
    ----------
    limits : MachineLimits
        What the axis allows; the fastest plateau runs at ``limits.max_velocity``.
    stribeck_velocity : float
        Expected Stribeck velocity [m/s]; the slowest plateau runs 40 times slower.
    speeds : int
        Number of plateau speeds in [2, 100].
    hold_time : float
        Plateau duration [s] where the stroke allows.
    min_hold_time : float
        Shortest plateau [s]: the plan is refused when the stroke cannot hold it.
    pitch : float, optional
        Cogging (magnet or screw) pitch [m]: each plateau travels at least ``pitches`` of them.
    pitches : int
        Pitches a plateau travels at least, in [1, 1000].
    rest_time : float
        Rest after each run [s].

    Returns
    -------
    ExperimentPlan

    Raises
    ------
    InputError
        A limit out of range, ``max_velocity`` not above the slowest plateau speed, or a
        plateau that cannot fit in the stroke.

    Examples
    --------
    >>> plan_constant_velocity(MachineLimits(stroke=0.01, max_velocity=0.05))  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'stroke' parameter is too short for the plateau at 0.02939 m/s: it needs
        0.0161 m (0.5 s at speed, 'min_hold_time', plus its speed changes). Got 0.01 m instead.
    """
    settings = limits.to_dict()
    u = unit_system(limits.axis).render
    vs = _positive("stribeck_velocity", stribeck_velocity, u("m/s"))
    n = _count("speeds", speeds, 2, 100)
    hold = _positive("hold_time", hold_time, "s")
    shortest = _positive("min_hold_time", min_hold_time, "s")
    if shortest > hold:
        raise InputError(f"The 'min_hold_time' parameter must be at most 'hold_time' ({hold:g} s). "
                         f"Got {shortest:g} s instead.")
    if pitch is not None:
        pitch = _positive("pitch", pitch, u("m"))
    n_pitches = _count("pitches", pitches, 1, 1000)
    rest = _positive("rest_time", rest_time, "s")
    slowest = vs / STRIBECK_FRACTION
    if settings["max_velocity"] <= slowest:
        raise InputError(f"The 'max_velocity' parameter must be above the slowest plateau speed, "
                         f"'stribeck_velocity' / {STRIBECK_FRACTION:g} = {slowest:.4g} {u('m/s')}. "
                         f"Got {settings['max_velocity']:g} {u('m/s')} instead.")
    ts = settings["sample_time"]
    velocities = [float(f"{v:.12g}") for v in plateau_velocities(slowest, settings["max_velocity"], n)]
    velocities[-1] = min(velocities[-1], settings["max_velocity"])
    # Every plateau is checked before any profile is built.
    holds: list[float] = []
    ramps: list[float] = []
    for v in velocities:
        ramp = _transition(v, settings)
        need = max(shortest, n_pitches * pitch / v if pitch is not None else 0.0)
        need = _ceil_steps(need, ts)
        room = (settings["stroke"] - v * ramp) / v  # travel of both speed changes: v * ramp
        if room < need * (1 - 1e-9):
            why = (f"{need:.3g} s at speed, 'min_hold_time'" if need <= _ceil_steps(shortest, ts)
                   else f"{n_pitches} pitches of {pitch:g} {u('m')}")
            raise InputError(f"The 'stroke' parameter is too short for the plateau at {v:.4g} {u('m/s')}: it "
                             f"needs {v * (need + ramp):.3g} {u('m')} ({why}, plus its speed changes). "
                             f"Got {settings['stroke']:g} {u('m')} instead.")
        duration = max(math.floor(min(hold, room) / ts + 1e-9) * ts, need)
        holds.append(duration)
        ramps.append(ramp)
    points: list[tuple[float, float]] = [(rest, 0.0)]
    for v, duration, ramp in zip(velocities, holds, ramps):
        for signed in (v, -v):
            points += [(ramp, signed), (duration, signed), (ramp, 0.0), (rest, 0.0)]
    settings.update(stribeck_velocity=vs, speeds=n, hold_time=hold, min_hold_time=shortest, pitch=pitch,
                    pitches=n_pitches, rest_time=rest, plateau_velocities=velocities,
                    plateau_holds=[round(h, 12) for h in holds], start_position=0.0)
    return _plan("constant-velocity", settings, smooth_profile(points, ts), 0.0, limits.axis)


def plan_presliding(
    limits: MachineLimits = MachineLimits(),
    *,
    max_displacement: float = 30e-6,
    frequency: float = 0.1,
    gross_amplitude: float = 1e-3,
    gross_frequency: float = 0.5,
    gross_cycles: int = 2,
    rest_time: float = 0.5,
) -> ExperimentPlan:
    """Pre-sliding plan: nested reversals from rest, then gross-sliding strokes.

    From rest in the middle of the stroke, the axis visits the reversal points of
    :func:`~ident.data.generators.nested_reversals` with amplitudes ``max_displacement``
    times 1, 2/3, 0.4, 0.2, 0.1 (30, 20, 12, 6, 3 um by default), each stroke lasting half a
    period of ``frequency`` (longer where a limit asks), back to the start; after a rest,
    ``gross_cycles`` cycles of ``+-gross_amplitude`` at ``gross_frequency`` pass through the
    Stribeck region. Every stroke goes from rest to rest with a raised-cosine velocity.

    Parameters
    ----------
    limits : MachineLimits
        What the axis allows.
    max_displacement : float
        Largest reversal amplitude [m]; it should exceed the pre-sliding range.
    frequency : float
        Frequency of the nested strokes [Hz] (a stroke lasts half a period).
    gross_amplitude : float
        Amplitude of the gross-sliding cycles [m]; 0 leaves them out.
    gross_frequency : float
        Their frequency [Hz].
    gross_cycles : int
        Their number, in [1, 100].
    rest_time : float
        Rest at the start, between the parts and at the end [s].

    Returns
    -------
    ExperimentPlan

    Raises
    ------
    InputError
        A limit out of range, or amplitudes that do not fit in half the stroke.

    Examples
    --------
    >>> plan_presliding(MachineLimits(stroke=1e-3))  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'gross_amplitude' parameter must be at most half the 'stroke' (0.0005 m):
        the plan starts in the middle of the stroke. Got 0.001 m instead.
    """
    settings = limits.to_dict()
    u = unit_system(limits.axis).render
    amplitude = _positive("max_displacement", max_displacement, u("m"))
    f = _positive("frequency", frequency, "Hz")
    gross_amplitude = _non_negative("gross_amplitude", gross_amplitude, u("m"))
    gf = _positive("gross_frequency", gross_frequency, "Hz")
    cycles = _count("gross_cycles", gross_cycles, 1, 100)
    rest = _positive("rest_time", rest_time, "s")
    half = settings["stroke"] / 2
    for name, value in (("max_displacement", amplitude), ("gross_amplitude", float(gross_amplitude))):
        if value > half:
            raise InputError(f"The '{name}' parameter must be at most half the 'stroke' ({half:g} {u('m')}): the "
                             f"plan starts in the middle of the stroke. Got {value:g} {u('m')} instead.")
    ts = settings["sample_time"]
    amplitudes = [amplitude * r for r in PRESLIDING_RATIOS]
    reversals = [0.0] + nested_reversals(tuple(amplitudes))
    points: list[tuple[float, float]] = [(rest, 0.0)]
    for a, b in zip(reversals[:-1], reversals[1:]):
        duration, peak = _bump(b - a, settings, 0.5 / f)
        points += [(duration / 2, peak), (duration / 2, 0.0)]
    points.append((rest, 0.0))
    if gross_amplitude > 0:
        gross = [float(gross_amplitude)]
        for _ in range(cycles - 1):
            gross += [-float(gross_amplitude), float(gross_amplitude)]
        gross += [-float(gross_amplitude), 0.0]
        previous = 0.0
        for target in gross:
            distance = target - previous
            shortest = 0.5 / gf * abs(distance) / (2 * gross_amplitude)  # a full 2A stroke lasts half a period
            duration, peak = _bump(distance, settings, shortest)
            points += [(duration / 2, peak), (duration / 2, 0.0)]
            previous = target
        points.append((rest, 0.0))
    settings.update(max_displacement=amplitude, amplitudes=short_numbers(amplitudes), frequency=f,
                    gross_amplitude=float(gross_amplitude), gross_frequency=gf, gross_cycles=cycles,
                    rest_time=rest, start_position=half)
    return _plan("presliding", settings, smooth_profile(points, ts), half, limits.axis)


def plan_frf(
    limits: MachineLimits = MachineLimits(),
    *,
    velocity: float = 0.01,
    f_min: float = 2.0,
    f_max: float = 200.0,
    n_lines: int = 40,
    period: float = 1.0,
    periods: int | None = None,
    seed: int = 0,
    rest_time: float = 0.2,
) -> ExperimentPlan:
    """FRF plan: a periodic multisine acceleration riding on a one-way move.

    The axis accelerates to ``velocity``, settles, then a multisine (``n_lines`` lines
    log-spaced from ``f_min`` to ``f_max``, rounded to harmonics of ``1 / period``, equal
    acceleration amplitude per line, random phases from ``seed``) is faded in over one
    period, runs ``periods`` whole periods and is faded out over one more; then the axis
    stops. The multisine is scaled to the largest level the limits allow: its velocity
    stays within half of ``velocity`` (the axis never reverses), its acceleration and jerk
    within the limits.

    Parameters
    ----------
    limits : MachineLimits
        What the axis allows.
    velocity : float
        Speed of the move [m/s]; 1.5 times it must not exceed ``max_velocity``.
    f_min, f_max : float
        Frequency band [Hz]; ``f_max`` below the Nyquist frequency.
    n_lines : int
        Lines before rounding to harmonics, in [1, 1000].
    period : float
        Multisine period [s].
    periods : int, optional
        Whole periods at steady state, in [1, 1000]; default as many as the stroke holds, at most 24.
    seed : int
        Seed of the phases (>= 0).
    rest_time : float
        Rest at the start and the end [s].

    Returns
    -------
    ExperimentPlan

    Raises
    ------
    InputError
        A limit out of range, a band above the Nyquist frequency, a move faster than the
        limit allows, or a stroke that cannot hold the periods.

    Examples
    --------
    >>> plan = plan_frf(MachineLimits(stroke=0.3), periods=4, n_lines=10)
    >>> bool(plan.velocity.min() >= 0), plan.settings["periods"]
    (True, 4)
    """
    settings = limits.to_dict()
    u = unit_system(limits.axis).render
    ts = settings["sample_time"]
    v0 = _positive("velocity", velocity, u("m/s"))
    if 1.5 * v0 > settings["max_velocity"]:
        raise InputError(f"The 'velocity' parameter must be at most 'max_velocity' / 1.5 "
                         f"({settings['max_velocity'] / 1.5:.4g} {u('m/s')}): the multisine adds up to half the "
                         f"speed. Got {v0:g} {u('m/s')} instead.")
    lo = _positive("f_min", f_min, "Hz")
    hi = _positive("f_max", f_max, "Hz")
    if hi >= 0.5 / ts or hi < lo:
        raise InputError(f"The 'f_max' parameter must be in ['f_min', Nyquist) = [{lo:g}, {0.5 / ts:g}) Hz. "
                         f"Got {hi:g} Hz instead.")
    lines = _count("n_lines", n_lines, 1, 1000)
    t_period = _ceil_steps(_positive("period", period, "s"), ts)
    if t_period * lo < 1.0 - 1e-9:
        # the lines sit at multiples of 1 / period: a shorter period puts them above f_min, up to Nyquist
        raise InputError(f"The 'period' parameter must be at least 1 / f_min = {1.0 / lo:.4g} s (the multisine's "
                         f"lines lie at multiples of 1 / period). Got {period!r} instead.")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"The 'seed' parameter must be an int >= 0. Got {seed!r} instead.")
    rest = _positive("rest_time", rest_time, "s")
    ramp = _transition(v0, settings)
    settle = _ceil_steps(0.5, ts)
    # Travel: both speed changes (v0 ramp), the settling, fade-in, periods, fade-out; 2 % kept
    # for the multisine's own displacement.
    room = 0.98 * settings["stroke"] / v0 - ramp - settle
    fits = math.floor(room / t_period + 1e-9) - 2
    if periods is None:
        if fits < 1:
            raise InputError(f"The 'stroke' parameter is too short for one multisine period at {v0:g} "
                             f"{u('m/s')}: it needs {v0 * (ramp + settle + 3 * t_period) / 0.98:.3g} {u('m')}. "
                             f"Got {settings['stroke']:g} {u('m')} instead.")
        n = min(fits, 24)
    else:
        n = _count("periods", periods, 1, 1000)
        if n > fits:
            raise InputError(f"The 'stroke' parameter is too short for {n} multisine periods at {v0:g} "
                             f"{u('m/s')}: it needs {v0 * (ramp + settle + (n + 2) * t_period) / 0.98:.3g} {u('m')}. "
                             f"Got {settings['stroke']:g} {u('m')} instead.")
    check_record_size((n + 2) * t_period / ts, ts)
    per = int(round(t_period / ts))
    freqs = np.geomspace(lo, hi, lines)
    shape = multisine(freqs, 1.0, t_period, ts, n + 2, seed)  # acceleration, equal lines
    vel = _integrate(shape, ts)
    vel = vel - vel[per:-per].mean()
    s = np.arange(per) / per
    window = np.ones(len(vel))
    window[:per] = 0.5 * (1 - np.cos(np.pi * s))
    window[-per:] = 0.5 * (1 + np.cos(np.pi * s))
    excitation = np.concatenate([[0.0], window * vel, [0.0]])
    accel = np.gradient(excitation, ts)
    jerk = np.diff(accel) / ts
    scale = min(0.5 * v0 / np.abs(excitation).max(), settings["acceleration_limit"] / np.abs(accel).max(),
                settings["max_jerk"] / np.abs(jerk).max())
    move = smooth_profile([(rest, 0.0), (ramp, v0), (settle + (n + 2) * t_period + 2 * ts, v0), (ramp, 0.0),
                           (rest, 0.0)], ts)
    begin = int(round((rest + ramp + settle) / ts))
    v = move.copy()
    v[begin:begin + len(excitation)] += scale * excitation
    harmonics = np.unique(np.maximum(np.round(freqs * t_period), 1)) / t_period
    start = (begin + 1 + per) * ts
    settings.update(velocity=v0, f_min=lo, f_max=hi, n_lines=lines, period=t_period, periods=n, seed=int(seed),
                    rest_time=rest, lines_hz=[float(f"{h:.12g}") for h in harmonics],
                    line_acceleration=float(f"{scale:.6g}"), excitation_start=round(start, 12),
                    excitation_stop=round(start + n * t_period, 12), start_position=0.0)
    top = float(_integrate(v, ts).max())
    if top > settings["stroke"]:
        raise InputError(f"The 'stroke' parameter is too short for the FRF move: it reaches {top:.4g} {u('m')}. "
                         f"Got {settings['stroke']:g} {u('m')} instead.")
    return _plan("frf", settings, v, 0.0, limits.axis)


_MAKERS: dict[str, Callable[..., ExperimentPlan]] = {
    "constant-velocity": plan_constant_velocity, "presliding": plan_presliding, "frf": plan_frf}


def make_plan(kind: str, limits: MachineLimits = MachineLimits(), **settings: Any) -> ExperimentPlan:
    """The plan of ``kind`` (one of :data:`PLAN_KINDS`) within ``limits``, with the kind's keyword settings.

    A setting the kind does not take is refused (not ignored).

    Examples
    --------
    >>> make_plan("presliding", MachineLimits(stroke=0.01), max_displacement=10e-6).settings["amplitudes"][0]
    1e-05
    >>> make_plan("presliding", pitch=1e-3)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'pitch' parameter does not apply to the presliding plan.
    """
    import inspect

    if kind not in _MAKERS:
        raise InputError(f"The 'kind' parameter must be one of {', '.join(PLAN_KINDS)}. Got {kind!r} instead.")
    maker = _MAKERS[kind]
    accepted = inspect.signature(maker).parameters
    for name in settings:
        if name not in accepted or name == "limits":
            raise InputError(f"The '{name}' parameter does not apply to the {kind} plan.")
    return maker(limits, **settings)


def read_plan(path: str | os.PathLike) -> ExperimentPlan:
    """Read a plan file written from :meth:`ExperimentPlan.csv_text`.

    The columns are loaded by :func:`ident.data.loaders.load_columns` (so every check of
    a record applies: units in headers, a uniform strictly increasing time, finite values);
    the kind and settings come from the ``#`` header lines. The acceleration is taken again
    as the central differences of the velocity.

    Raises
    ------
    InputError
        A file that is not a plan, whose settings lines do not parse, or whose samples go
        beyond the limits its header states (an edited file).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> plan = plan_presliding(MachineLimits(stroke=0.01), gross_amplitude=0.0)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "plan.csv"
    >>> _ = path.write_text(plan.csv_text())
    >>> again = read_plan(path)
    >>> again.kind, again.settings == plan.settings, bool(np.allclose(again.position, plan.position, atol=1e-15))
    ('presliding', True, True)
    """
    from ident.data.loaders import load_columns

    columns = load_columns(path, required=("time", "position", "velocity"))
    comments = list(columns.meta.get("comments", []))
    first = comments[0] if comments else ""
    prefix = f"{HEADER}: "
    if not first.startswith(prefix) or first[len(prefix):] not in PLAN_KINDS:
        raise InputError(f"{path}: not an ident plan file (its first line must be '# {HEADER}: KIND' with KIND "
                         f"one of {', '.join(PLAN_KINDS)})")
    kind = first[len(prefix):]
    settings: dict[str, Any] = {}
    axis = "linear"
    for line in comments[1:]:
        match = _SETTING.match(line)
        if match is None or match["name"] == "columns" or match["name"] == "positions":
            continue
        if match["name"] == "axis":
            from ident.units import check_axis

            axis = check_axis(match["value"].strip(), f"{path}: the plan's axis")
            continue
        try:
            settings[match["name"]] = json.loads(match["value"])
        except json.JSONDecodeError:
            raise InputError(f"{path}: plan setting {match['name']!r} is not a JSON value: "
                             f"{match['value']!r}") from None
    for name in ("stroke", "sample_time", "max_velocity", "max_jerk", "acceleration_limit"):
        if not isinstance(settings.get(name), (int, float)):
            raise InputError(f"{path}: the plan's header has no number for {name!r}")
    ts = float(settings["sample_time"])
    step = float(np.median(np.diff(columns.time)))
    if abs(step - ts) > 1e-6 * ts:
        raise InputError(f"{path}: the time step is {step:g} s, the plan's sample_time {ts:g} s")
    velocity = columns["velocity"]
    plan = ExperimentPlan(kind=kind, settings=settings, time=columns.time, position=columns.position,
                          velocity=velocity, acceleration=np.gradient(velocity, ts), axis=axis)
    peaks = plan.peaks()
    slack = 1 + 1e-6
    for what, value, limit in (("|velocity|", peaks["max_abs_velocity"], settings["max_velocity"]),
                               ("|acceleration|", peaks["max_abs_acceleration"], settings["acceleration_limit"]),
                               ("|jerk|", peaks["max_abs_jerk"], settings["max_jerk"]),
                               ("position", peaks["position_max"], settings["stroke"])):
        if value > limit * slack + 1e-9:
            raise InputError(f"{path}: the plan's {what} reaches {value:.6g}, beyond its own limit {limit:.6g}")
    if peaks["position_min"] < -1e-9:
        raise InputError(f"{path}: the plan's position reaches {peaks['position_min']:.6g} m, below the start "
                         f"of the stroke (0)")
    return plan


def simulate_plan(
    plan: ExperimentPlan,
    *,
    plant: AxisPlant | None = None,
    setup: MeasurementSetup | None = None,
    seed: int = 0,
    encoder_phase: float = 0.0,
) -> Experiment:
    """Run a plan on the simulated axis: the record a drive would measure, with its truth.

    The plan's velocity is the reference of the closed-loop generator of
    :mod:`ident.data.generators` (PID with acceleration feedforward, quantised encoder,
    force noise); positions are relative to the plan's first position.

    The force noise is all that ``seed`` changes: the simulated motion, and so the encoder's
    quantisation error along it, is the same for every seed. Where the axis starts within an
    encoder count (``encoder_phase``) changes that error, as another run of the same plan on
    the machine would: in pre-sliding, where the axis creeps and the loop hunts on the counts
    near each turn, it is what a fit's error is made of as much as the noise.

    Parameters
    ----------
    plan : ExperimentPlan
        The plan.
    plant : AxisPlant, optional
        Simulated axis (default :func:`~ident.models.default_axis`).
    setup : MeasurementSetup, optional
        Control and measurement settings; default :class:`~ident.data.generators.MeasurementSetup`
        at the plan's sample time.
    seed : int
        Seed of the force noise (>= 0).
    encoder_phase : float
        Where the axis starts within an encoder count, as a fraction of the encoder resolution
        in [0, 1) (0: in the middle of a count); the record's position and reference are
        measured from the encoder's zero, so they start within a count of 0. The truth's
        ``generator`` section records it when it is not 0.

    Returns
    -------
    Experiment
        Named after the plan's kind; the truth's ``generator`` section holds the plan's settings.

    Examples
    --------
    >>> exp = simulate_plan(plan_presliding(MachineLimits(stroke=0.01), max_displacement=10e-6, gross_amplitude=0.0))
    >>> exp.name, exp.truth["generator"]["plan"]["max_displacement"]
    ('presliding', 1e-05)
    >>> plan = plan_presliding(MachineLimits(stroke=0.01), max_displacement=10e-6, gross_amplitude=0.0)
    >>> simulate_plan(plan, encoder_phase=0.5).truth["generator"]["encoder_phase"]
    0.5
    """
    from ident.models.plant import default_axis

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"The 'seed' parameter must be an int >= 0. Got {seed!r} instead.")
    plant = plant or default_axis()
    if setup is None:
        setup = MeasurementSetup(sample_time=plan.sample_time)
    elif abs(setup.sample_time - plan.sample_time) > 1e-9 * plan.sample_time:
        raise InputError(f"The 'setup' parameter's sample_time ({setup.sample_time:g} s) must be the plan's "
                         f"({plan.sample_time:g} s).")
    if isinstance(encoder_phase, bool) or not isinstance(encoder_phase, (int, float, np.integer, np.floating)) \
            or not 0.0 <= encoder_phase < 1.0:
        raise InputError(f"The 'encoder_phase' parameter must be a number in [0, 1). Got {encoder_phase!r} instead.")
    extra: dict[str, Any] = {"plan": dict(plan.settings), "plan_kind": plan.kind}
    if encoder_phase:
        extra["encoder_phase"] = float(encoder_phase)
    return _run(plan.kind, plant, setup, int(seed), np.asarray(plan.velocity, dtype=float), None, extra,
                start=float(encoder_phase) * setup.encoder_resolution)


def plant_from_model(path: str | os.PathLike) -> AxisPlant:
    """The simulated axis of a model file: its friction, and its plant values where it has them.

    Mass, damping and force limit come from the file's plant section when present, else
    from the default axis (:func:`~ident.models.default_axis`).

    Raises
    ------
    InputError
        A file that cannot be read, or a plant-only file (no friction model).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ident.modelfile import model_to_dict, write_model
    >>> from ident.models import GMS, Stribeck
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "m.json"
    >>> write_model(p, model_to_dict(GMS(static=Stribeck(F_c=10.0, F_s=12.0)), plant={"mass": 5.0}))
    >>> axis = plant_from_model(p)
    >>> axis.mass, axis.friction.static.F_c, axis.force_limit
    (5.0, 10.0, 400.0)
    """
    from ident.modelfile import read_model, unsimulated_note
    from ident.models.plant import AxisPlant, default_axis

    model_file = read_model(path)
    if model_file.model is None:
        raise InputError(f"{path}: a plant file has no friction model; give a friction model file")
    left = unsimulated_note(model_file)
    if left:
        warnings.warn(f"{path}: {left}", stacklevel=2)
    base = default_axis()
    values = {name: model_file.plant_value(name) for name in ("mass", "damping", "force_limit")}
    try:
        return AxisPlant(
            mass=values["mass"] if values["mass"] is not None else base.mass,
            damping=values["damping"] if values["damping"] is not None else base.damping,
            friction=model_file.model,
            force_limit=values["force_limit"] if values["force_limit"] is not None else base.force_limit,
        )
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None
