"""Loop files: the closed loop of a measured experiment, and the measured side of a replay.

A loop file (JSON, ``{"format": "ident-loop", "version": 1, ...}``) names the controller and
its gains, the drive gain, the command saturation, the computational delay, the filter on
the position the controller reads, the controller's sample grid, the record's columns,
the disturbances added after the saturation (with their units), the samples over which
errors are computed and how the measured signals are processed for the comparison.
:func:`read_loop` parses one (one :class:`~ident.errors.InputError` line per problem);
:func:`loop_record` reads a record through it and :func:`measured_signals` gives the
measured position, velocity, acceleration and force.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.control import registry
from ident.data.filters import butter_lowpass_sos, filtfilt
from ident.errors import InputError
from ident.models.plant import AxisPlant
from ident.simulation.replay import INTEGRATORS, LoopProperties, LoopResponse, integrator_nodes, simulate_loop
from ident.units import AXIS_KINDS, render_unit, spelt_as, stated_unit, unit_words

FORMAT = "ident-loop"
VERSION = 1
COLUMN_KEYS = ("time", "reference", "position", "command")
"""Columns a loop file must map (``disturbance`` columns come with the disturbances)."""

_KEYS = {"format", "version", "description", "controller", "drive_gain", "saturation", "delay",
         "measurement_filter", "sample_grid", "columns", "disturbances", "errors_from_sample", "measured",
         "integrator"}


@dataclass(frozen=True)
class Disturbance:
    """A signal of the record added to the command after the saturation.

    Attributes
    ----------
    column : str
        Column (MAT variable) holding it.
    unit : str
        ``cmd`` units (multiplied by the drive gain) or ``N``.
    scale : float
        Factor on the column [-] (1: as recorded).
    optional : bool
        Records without the column have no such disturbance (else a missing column is an error).
    hold : bool
        ``interpolation: "hold"``: the value logged at a controller sample acts over that sample
        (a digital drive adds it to its command); default ``"linear"``: a continuous signal
        interpolated linearly between the record's samples (the benchmark's simulation).
    """

    column: str
    unit: str
    scale: float = 1.0
    optional: bool = False
    hold: bool = False


@dataclass(frozen=True)
class LoopSpec:
    """A parsed loop file.

    Attributes
    ----------
    controller : str
        Registered controller name (:mod:`ident.control.registry`).
    gains : dict
        Its gains by name (units of :data:`ident.control.registry.GAINS`).
    drive_gain : float
        Force per command unit [N/cmd].
    command_unit : str
        Unit of the command (``V`` for the EMPS).
    saturation : float
        Command limit [cmd] (``inf``: none).
    delay : float
        Computational delay [samples]; a fraction of a sample acts over plant sub-steps.
    measurement_filter : tuple of float
        FIR taps on the position the controller reads, newest first.
    sample_time : float or None
        Controller sample time [s]; None: from the record (``grid_step``).
    grid_step : tuple of int
        Samples ``(i, j)`` (0-based) of the record whose time difference ``t[j] - t[i]`` is the
        sample time when ``sample_time`` is None (the EMPS benchmark: ``t(10) - t(9)``).
    columns : dict
        Record column of each of ``time``, ``reference``, ``position``, ``command``.
    disturbances : tuple of Disturbance
        Signals added after the saturation.
    errors_from_sample : int
        First sample (0-based) of the error norms.
    measured_filter : tuple
        ``(order, cutoff)`` of the zero-phase Butterworth low-pass of the measured position
        (cut-off as a fraction of Nyquist); ``(0, 0.0)``: none.
    integrator : str
        Plant step of a replay (:data:`ident.simulation.replay.INTEGRATORS`; ``exact`` by default).
    integrator_steps : int or None
        Plant steps per controller sample the loop file names (None: the replay's own choice).
    """

    controller: str
    gains: dict[str, float]
    drive_gain: float
    command_unit: str
    saturation: float
    delay: float
    measurement_filter: tuple[float, ...]
    sample_time: float | None
    grid_step: tuple[int, int]
    columns: dict[str, str]
    disturbances: tuple[Disturbance, ...] = ()
    errors_from_sample: int = 0
    measured_filter: tuple[int, float] = (0, 0.0)
    integrator: str = "exact"
    integrator_steps: int | None = None
    source: str = ""
    document: dict[str, Any] = field(default_factory=dict)


def _number(doc: dict[str, Any], key: str, where: str, unit: str | None = None) -> float:
    if key not in doc:
        raise InputError(f"{where}: '{key}' is missing; it is required (a number{f' [{unit}]' if unit else ''})")
    entry = doc.get(key)
    value = entry.get("value") if isinstance(entry, dict) else entry
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        raise InputError(f"{where}: '{key}' must be a number{f' [{unit}]' if unit else ''}. Got {value!r} instead.")
    return float(value)


def _check_unit(entry: Any, key: str, expected: tuple[str, ...], where: str) -> None:
    """Refuse an entry whose ``unit`` is none of ``expected`` (its value is read in them; InputError).

    The force of the drive gain (N, or N m on a rotary axis) and each gain's unit with the drive
    gain's command unit for ``cmd``; a unit left out or empty is read in the expected one.
    """
    unit = stated_unit(entry)
    if unit is not None and not spelt_as(unit, *expected):
        shown = " or ".join(repr(e) for e in expected)
        raise InputError(f"{where}: {key!r} says {unit!r}; a loop file holds it in {shown}: write its value in "
                         f"that unit and its unit as such")


def loop_from_dict(doc: Any, where: str = "loop file") -> LoopSpec:
    """Parse a loop-file document; InputError naming the key for anything missing or wrong.

    Examples
    --------
    >>> doc = {"format": "ident-loop", "version": 1, "controller": {"name": "emps", "gains": {"kp": 160.18}},
    ...        "drive_gain": 35.15, "columns": {}}
    >>> loop_from_dict(doc)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: loop file: the 'kv' gain of controller 'emps' is missing (cmd s/m: EMPS velocity ...).
    """
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"{where}: not a loop file (expected \"format\": \"{FORMAT}\")")
    if doc.get("version") != VERSION:
        raise InputError(f"{where}: loop-file version {doc.get('version')!r} is not supported (expected {VERSION})")
    unknown = sorted(set(doc) - _KEYS)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}; expected some of {', '.join(sorted(_KEYS))}")
    ctrl = doc.get("controller")
    if not isinstance(ctrl, dict) or not isinstance(ctrl.get("name"), str):
        raise InputError(f"{where}: 'controller' must be an object with a 'name' and 'gains'")
    name = ctrl["name"]
    if name not in registry.CONTROLLERS:
        raise InputError(f"{where}: unknown controller {name!r}; expected one of {', '.join(registry.CONTROLLERS)}")
    raw_gains = ctrl.get("gains", {})
    if not isinstance(raw_gains, dict):
        raise InputError(f"{where}: 'controller.gains' must be an object of gain values")
    gains: dict[str, float] = {}
    for gain in registry.CONTROLLERS[name].gains:
        if gain not in raw_gains:
            unit, meaning, _ = registry.GAINS[gain]
            raise InputError(f"{where}: the '{gain}' gain of controller {name!r} is missing ({unit}: {meaning}).")
        gains[gain] = _number(raw_gains, gain, f"{where}: controller.gains", registry.GAINS[gain][0])
    extra = sorted(set(raw_gains) - set(gains))
    if extra:
        raise InputError(f"{where}: controller {name!r} has no gain {extra[0]!r}; its gains: "
                         f"{', '.join(registry.CONTROLLERS[name].gains)}")
    drive_gain = _number(doc, "drive_gain", where, "N/cmd; N m/cmd on a rotary axis")
    if not drive_gain > 0 or not math.isfinite(drive_gain):
        raise InputError(f"{where}: 'drive_gain' must be positive and finite [N/cmd; N m/cmd on a rotary axis]. "
                         f"Got {drive_gain!r} instead.")
    dg = doc["drive_gain"]
    spelt = stated_unit(dg)
    if spelt is not None and (not isinstance(spelt, str) or "/" not in spelt):
        raise InputError(f"{where}: 'drive_gain' says {spelt!r}; its unit is a force per command unit, such as "
                         "'N/V' (N m/V for a joint)")
    command_unit = unit_words(str(spelt or "N/cmd")).split("/")[-1] if isinstance(dg, dict) else "cmd"
    _check_unit(dg, "drive_gain", (f"N/{command_unit}", f"N m/{command_unit}"), where)
    for gain in gains:  # each gain's unit on either axis kind, its command unit the drive gain's
        spelt = (render_unit(registry.GAINS[gain][0], axis).replace("cmd", command_unit) for axis in AXIS_KINDS)
        _check_unit(raw_gains[gain], f"controller.gains.{gain}", tuple(dict.fromkeys(spelt)), where)
    saturation = _number(doc, "saturation", where, "cmd") if doc.get("saturation") is not None else math.inf
    if not saturation > 0:
        raise InputError(f"{where}: 'saturation' must be > 0 [cmd] or null. Got {saturation!r} instead.")
    delay = _number(doc, "delay", where, "samples") if "delay" in doc else 0.0
    if not (math.isfinite(delay) and delay >= 0):
        raise InputError(f"{where}: 'delay' must be a number >= 0 [samples]. Got {delay!r} instead.")
    taps = doc.get("measurement_filter", [1.0])
    if (not isinstance(taps, list) or not taps
            or not all(isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) for t in taps)):
        raise InputError(f"{where}: 'measurement_filter' must be a list of FIR taps (newest first). Got {taps!r}.")
    grid = doc.get("sample_grid", {})
    if not isinstance(grid, dict):
        raise InputError(f"{where}: 'sample_grid' must be an object")
    sample_time: float | None = None
    step = (0, 1)
    if "sample_time" in grid:
        sample_time = _number(grid, "sample_time", f"{where}: sample_grid", "s")
        if not sample_time > 0 or not math.isfinite(sample_time):
            raise InputError(f"{where}: 'sample_grid.sample_time' must be a positive number [s]. Got {sample_time}.")
    elif "step_of_samples" in grid:
        pair = grid["step_of_samples"]
        if (not isinstance(pair, list) or len(pair) != 2 or not all(isinstance(i, int) and i >= 0 for i in pair)
                or pair[0] == pair[1]):
            raise InputError(f"{where}: 'sample_grid.step_of_samples' must be two distinct sample indices [i, j] "
                             f"(0-based; sample time t[j] - t[i]). Got {pair!r} instead.")
        step = (pair[0], pair[1])
    columns = doc.get("columns")
    if not isinstance(columns, dict):
        raise InputError(f"{where}: 'columns' must map {', '.join(COLUMN_KEYS)} to record columns")
    for key in COLUMN_KEYS:
        if not isinstance(columns.get(key), str):
            raise InputError(f"{where}: 'columns.{key}' is missing (the record column of the {key})")
    disturbances = []
    for i, d in enumerate(doc.get("disturbances", [])):
        units = ("cmd", command_unit, "N")
        if not isinstance(d, dict) or not isinstance(d.get("column"), str) or d.get("unit") not in units:
            raise InputError(f"{where}: disturbances[{i}] must be {{\"column\": NAME, \"unit\": one of "
                             f"{', '.join(dict.fromkeys(units))}}}. Got {d!r} instead.")
        scale = _number(d, "scale", f"{where}: disturbances[{i}]") if "scale" in d else 1.0
        unit = "N" if d["unit"] == "N" else "cmd"
        interpolation = d.get("interpolation", "linear")
        if interpolation not in ("linear", "hold"):
            raise InputError(f"{where}: disturbances[{i}].interpolation must be 'linear' or 'hold'. "
                             f"Got {interpolation!r} instead.")
        disturbances.append(Disturbance(d["column"], unit, scale, bool(d.get("optional", False)),
                                        interpolation == "hold"))
    first = doc.get("errors_from_sample", 0)
    if isinstance(first, bool) or not isinstance(first, int) or first < 0:
        raise InputError(f"{where}: 'errors_from_sample' must be an int >= 0 (0-based). Got {first!r} instead.")
    measured = doc.get("measured", {})
    mf = measured.get("position_filter") if isinstance(measured, dict) else None
    mfilter = (0, 0.0)
    if mf is not None:
        order = mf.get("order") if isinstance(mf, dict) else None
        cutoff = mf.get("cutoff") if isinstance(mf, dict) else None
        if not (isinstance(order, int) and order >= 1 and isinstance(cutoff, (int, float)) and 0 < cutoff < 1):
            raise InputError(f"{where}: 'measured.position_filter' must be {{\"order\": int >= 1, \"cutoff\": "
                             f"(0, 1) of Nyquist}}. Got {mf!r} instead.")
        mfilter = (order, float(cutoff))
    integ = doc.get("integrator", {"method": "exact"})
    method = integ.get("method", "exact") if isinstance(integ, dict) else None
    steps = integ.get("steps") if isinstance(integ, dict) else None
    if (method not in INTEGRATORS or set(integ) - {"method", "steps"}
            or not (steps is None or (isinstance(steps, int) and not isinstance(steps, bool) and 1 <= steps <= 10000))):
        raise InputError(f"{where}: 'integrator' must be {{\"method\": one of {', '.join(INTEGRATORS)}, \"steps\": "
                         f"plant steps per sample, an int in [1, 10000] (optional)}}. Got {integ!r} instead.")
    return LoopSpec(controller=name, gains=gains, drive_gain=drive_gain, command_unit=command_unit,
                    saturation=saturation, delay=delay, measurement_filter=tuple(float(t) for t in taps),
                    sample_time=sample_time, grid_step=step, columns={k: columns[k] for k in COLUMN_KEYS},
                    disturbances=tuple(disturbances), errors_from_sample=first, measured_filter=mfilter,
                    integrator=method, integrator_steps=steps, source=where, document=doc)


def read_loop(path: str | os.PathLike) -> LoopSpec:
    """Read and parse a loop file (InputError: unreadable, not JSON, or a bad key)."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{p}: cannot read the loop file ({exc.strerror or exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not a JSON loop file ({exc})") from None
    return loop_from_dict(doc, str(p))


def with_overrides(spec: LoopSpec, columns: Mapping[str, str] | None = None,
                   force_gain: float | None = None) -> LoopSpec:
    """The loop file ``spec`` with some record columns and the drive gain given otherwise.

    For a record of the same loop whose columns are named differently, or a drive whose gain
    was measured again, without a second loop file (``--column KEY=HEADER`` and
    ``--force-gain G`` of ``ident replay`` and ``ident fit-static --closed-loop``).

    Parameters
    ----------
    spec : LoopSpec
        The parsed loop file.
    columns : mapping, optional
        Record column of some of ``time``, ``reference``, ``position``, ``command``.
    force_gain : float, optional
        The drive gain: force per command unit [N/cmd], positive.

    Returns
    -------
    LoopSpec

    Raises
    ------
    InputError
        A key that is not a loop column, an empty column name, or a gain that is not a
        positive finite number.

    Examples
    --------
    >>> doc = {"format": "ident-loop", "version": 1, "controller": {"name": "pid", "gains": {"bandwidth": 20}},
    ...        "drive_gain": 35.15, "columns": {"time": "t", "reference": "qg", "position": "qm", "command": "vir"}}
    >>> spec = with_overrides(loop_from_dict(doc), {"position": "q_motor"}, 35.0)
    >>> spec.columns["position"], spec.columns["time"], spec.drive_gain
    ('q_motor', 't', 35.0)
    >>> with_overrides(loop_from_dict(doc), {"force": "u"})
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'columns' parameter names 'force', not a record column of a loop file: expected \
time, reference, position or command.
    """
    from dataclasses import replace

    given = dict(columns or {})
    for key, header in given.items():
        if key not in COLUMN_KEYS:
            raise InputError(f"The 'columns' parameter names {key!r}, not a record column of a loop file: expected "
                             f"{', '.join(COLUMN_KEYS[:-1])} or {COLUMN_KEYS[-1]}.")
        if not isinstance(header, str) or not header.strip():
            raise InputError(f"The 'columns' parameter must give a column name of the record for {key!r}. "
                             f"Got {header!r} instead.")
    if force_gain is not None and not (isinstance(force_gain, (int, float)) and not isinstance(force_gain, bool)
                                       and math.isfinite(force_gain) and force_gain > 0):
        raise InputError(f"The 'force_gain' parameter must be a positive number [N/{spec.command_unit}; "
                         f"N m/{spec.command_unit} on a rotary axis]. "
                         f"Got {force_gain!r} instead.")
    if not given and force_gain is None:
        return spec
    if force_gain is None:
        return replace(spec, columns={**spec.columns, **given})
    # The gain given has no unit: the loop file's unit no longer says the axis kind (loop_axis).
    return replace(spec, columns={**spec.columns, **given}, drive_gain=float(force_gain),
                   document={**spec.document, "drive_gain": float(force_gain)})


def loop_axis(spec: LoopSpec, axis: str | None = None) -> str:
    """Axis kind of the records of a loop file, from the units in its column names and drive gain.

    A column named ``position [rad]`` (or ``reference [mrad]``, a command column ``torque [N m]``),
    or a drive gain in ``N m/V``, makes the records a rotary axis' (a joint's:
    :mod:`ident.units`); a loop file without such units (the EMPS files) is a linear axis'.

    Parameters
    ----------
    spec : LoopSpec
        The parsed loop file.
    axis : {"linear", "rotary"}, optional
        The axis kind the record is said to be of (None: from the units alone).

    Returns
    -------
    str
        ``linear`` or ``rotary``; InputError for units of both kinds, or of the other kind than ``axis``
        (:func:`ident.data.units.axis_of_columns`).

    Examples
    --------
    >>> doc = {"format": "ident-loop", "version": 1, "controller": {"name": "pid", "gains": {"bandwidth": 20}},
    ...        "drive_gain": {"value": 1.0, "unit": "N m/cmd"},
    ...        "columns": {"time": "t", "reference": "r [rad]", "position": "q [rad]", "command": "u"}}
    >>> emps = dict(doc, drive_gain=35.15, columns={"time": "t", "reference": "qg", "position": "qm", "command": "vir"})
    >>> loop_axis(loop_from_dict(doc)), loop_axis(loop_from_dict(emps)), loop_axis(loop_from_dict(emps), "rotary")
    ('rotary', 'linear', 'rotary')
    """
    from ident.data.units import UNITS, axis_of_columns, split_header

    units = {key: split_header(spec.columns[key])[1] for key in ("position", "reference", "command")}
    force = units.pop("command")
    gain_unit = None
    if force not in UNITS["force"]:  # a command in V or cmd: the drive gain's unit names the force (N/V)
        gain = spec.document.get("drive_gain")
        unit = gain.get("unit") if isinstance(gain, dict) else None
        force = unit_words(unit).rpartition("/")[0] if isinstance(unit, str) and "/" in unit else None
        gain_unit = unit if force is not None else None
    try:
        return axis_of_columns({**units, "force": force}, spec.source, axis)
    except InputError:
        if gain_unit is None:
            raise
        axis_of_columns(units, spec.source, axis)  # a column of the other kind: its own message
        # the columns agree: the drive gain's unit, not a column, is of the other kind
        if axis is not None:
            raise InputError(f"{spec.source}: the drive gain is in {gain_unit}, a gain of a "
                             f"{'linear' if axis == 'rotary' else 'rotary'} axis, but the 'axis' parameter declares "
                             f"a {axis} record: give the drive gain in {'N m' if axis == 'rotary' else 'N'}/"
                             f"{spec.command_unit}") from None
        raise InputError(f"{spec.source}: the drive gain is in {gain_unit}, a unit of the other axis kind than the "
                         "columns': give every unit of one axis kind") from None


@dataclass(frozen=True)
class LoopRecord:
    """A record read through a loop file: the signals of a replay, in SI and command units.

    Attributes
    ----------
    t, reference, position, command : ndarray
        Time [s], reference and measured position [m], logged command [cmd].
    sample_time : float
        Controller sample time [s] of the loop file.
    disturbance : ndarray
        Sum of the added disturbances interpolated linearly, as a force [N], on the record's grid.
    disturbance_held : ndarray
        Sum of those held over each controller sample [N].
    source : str
        Record path.
    """

    t: NDArray[np.float64]
    reference: NDArray[np.float64]
    position: NDArray[np.float64]
    command: NDArray[np.float64]
    sample_time: float
    disturbance: NDArray[np.float64]
    disturbance_held: NDArray[np.float64]
    source: str


def _columns(path: Path) -> dict[str, NDArray[np.float64]]:
    from ident.data.formats import read_table

    table = read_table(path)
    if table.kind == "mat":
        out = {}
        for name, value in table.variables.items():
            arr = np.asarray(value)
            if arr.dtype.kind in "biuf":
                out[name] = arr.astype(float).ravel()
        return out
    import pandas as pd

    frame = pd.read_csv(path, comment="#")
    return {str(c): frame[c].to_numpy(dtype=float) for c in frame.columns}


def loop_record(path: str | os.PathLike, spec: LoopSpec) -> LoopRecord:
    """Read the record's columns named by ``spec`` (InputError: a column the record lacks).

    The sample time comes from the loop file, or from the record's samples ``grid_step``.
    """
    p = Path(path)
    cols = _columns(p)
    present = tuple(d for d in spec.disturbances if not (d.optional and d.column not in cols))
    need = [*spec.columns.items(), *(("disturbance", d.column) for d in present)]
    for key, name in need:
        if name not in cols:
            raise InputError(f"{p}: no column {name!r} (the loop file's {key}); the record has "
                             f"{', '.join(sorted(cols))}")
    t = cols[spec.columns["time"]]
    n = len(t)
    for _, name in need:
        if len(cols[name]) != n:
            raise InputError(f"{p}: column {name!r} has {len(cols[name])} samples, the time column {n}")
    if n < 3 or not np.all(np.diff(t) > 0):
        raise InputError(f"{p}: the time column must increase strictly over at least 3 samples")
    if math.floor(spec.delay) >= n:
        raise InputError(f"{spec.source}: 'delay' of {spec.delay} samples is not shorter than the record "
                         f"({n} samples)")
    if spec.sample_time is not None:
        ts = spec.sample_time
    else:
        i, j = spec.grid_step
        if max(i, j) >= n:
            raise InputError(f"{spec.source}: 'sample_grid.step_of_samples' {list(spec.grid_step)} lies beyond the "
                             f"record ({n} samples)")
        ts = float(t[j] - t[i]) / (j - i)
    if spec.errors_from_sample >= n - 1:
        raise InputError(f"{spec.source}: 'errors_from_sample' {spec.errors_from_sample} leaves no samples "
                         f"of the record ({n})")
    dist, held = np.zeros(n), np.zeros(n)
    for d in present:
        force = d.scale * cols[d.column] * (spec.drive_gain if d.unit == "cmd" else 1.0)
        if d.hold:
            held += force
        else:
            dist += force
    return LoopRecord(t=t, reference=cols[spec.columns["reference"]], position=cols[spec.columns["position"]],
                      command=cols[spec.columns["command"]], sample_time=ts, disturbance=dist, disturbance_held=held,
                      source=str(p))


def central_differences(t: NDArray[np.float64], s: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(s[k+1] - s[k-1]) / (t[k+1] - t[k-1])`` inside, the neighbour's value at both ends.

    Examples
    --------
    >>> central_differences(np.arange(4.0), np.arange(4.0) ** 2).tolist()
    [2.0, 2.0, 4.0, 4.0]
    """
    out = np.empty_like(s)
    out[1:-1] = (s[2:] - s[:-2]) / (t[2:] - t[:-2])
    out[0], out[-1] = out[1], out[-2]
    return out


def measured_signals(record: LoopRecord, spec: LoopSpec) -> dict[str, NDArray[np.float64]]:
    """Measured position, velocity, acceleration and force of a replay's comparison.

    Position as recorded; velocity and acceleration by central differences of the position
    low-passed by the loop file's zero-phase Butterworth filter (``filtfilt``); force = drive
    gain times the logged command [N].
    """
    q = record.position
    if spec.measured_filter[0]:
        q_f = filtfilt(butter_lowpass_sos(spec.measured_filter[0], spec.measured_filter[1]), q)
    else:
        q_f = q
    v = central_differences(record.t, q_f)
    return {"position": q, "velocity": v, "acceleration": central_differences(record.t, v),
            "force": spec.drive_gain * record.command}


def simulate_record(record: LoopRecord, spec: LoopSpec, plant: AxisPlant, offset: float, substeps: int,
                    backend: str = "auto", integrator: str | None = None) -> LoopResponse:
    """The loop of ``spec`` on the record's reference, with the plant (mass, friction, offset).

    The controller samples at ``t[0] + k Ts`` (the loop file's grid); the reference is read on
    that grid by linear interpolation, the added disturbances too (at each sub-step's midpoint
    inside the sample, as a continuous signal), or held over the sample from the record's
    nearest sample (``interpolation: "hold"``); the plant starts at rest at the first
    measured position. ``integrator`` (default: the loop file's) is the plant step
    (:func:`ident.simulation.replay.simulate_loop`); a Runge-Kutta step reads the continuous
    disturbances at its stage times.
    """
    method = spec.integrator if integrator is None else integrator
    nodes = np.asarray(integrator_nodes(method))
    n = len(record.t)
    ts = record.sample_time
    tk = record.t[0] + np.arange(n) * ts
    r = np.interp(tk, record.t, record.reference)
    at = record.t[0] + (np.arange(n * substeps)[:, None] + nodes[None, :]) * (ts / substeps)
    nearest = np.rint(np.interp(tk, record.t, np.arange(n, dtype=float))).astype(int)
    held = record.disturbance_held[nearest]
    added = np.interp(tk, record.t, record.disturbance) + held
    added_sub = (np.interp(at.ravel(), record.t, record.disturbance).reshape(n, substeps, len(nodes))
                 + held[:, None, None])
    if method == "exact":
        added_sub = added_sub[:, :, 0]
    controller = registry.build(spec.controller, plant.mass, plant.damping, spec.saturation, spec.gains)
    loop = LoopProperties(spec.drive_gain, spec.saturation, spec.delay, spec.measurement_filter)
    return simulate_loop(plant, controller, r, ts, loop, substeps=substeps, added_force=added,
                         added_force_substeps=added_sub, offset=offset, x0=float(record.position[0]),
                         backend=backend, integrator=method)
