"""From a table to checked SI columns: column lookup, unit conversion, checks and warnings.

Every problem of the input raises :class:`~ident.errors.InputError` with one line naming
the file and the column, row or value. Values that are valid but suspect warn with a
:class:`DataWarning` (and the same sentence goes into ``meta["warnings"]``):

* **time in milliseconds read as seconds**: the time column has no unit (neither a
  mapping ``HEADER:UNIT`` nor ``[unit]`` in the header) and its median step is at
  least :data:`MS_TIME_STEP` (0.05 s, i.e. sampled at 20 Hz or slower). A drive record
  for friction identification is sampled at 100 Hz or faster, so such a step is far
  likelier to be 1 ms (or 50 us) written as a number of milliseconds;
* **a non-uniform time grid**: any sample missing (a step of at least 1.5 median steps,
  :func:`~ident.data.dataset.time_gaps`; the warning names the largest gaps by sample
  number and time), or more than :data:`GAP_FRACTION` (1 %) of the steps differ from the
  median step by more than :data:`STEP_TOLERANCE` (5 %).
"""

from __future__ import annotations

import difflib
import logging
import math
import os
import re
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType, MappingProxyType

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import COLUMN_UNITS, derivatives, describe_gaps, describe_time, time_gaps
from ident.data.tables import MIN_SAMPLES, Table, read_columns
from ident.data.units import (
    CONTRACT_COLUMNS,
    DIMENSION,
    SI_UNIT,
    SIGNAL_UNITS,
    axis_of_columns,
    split_header,
    unit_ratio,
)
from ident.errors import InputError

__all__ = ["MIN_SAMPLES", "DataWarning", "check_force_gain", "check_mapping", "contract_columns"]

logger = logging.getLogger("ident.data")
_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))

#: A position or reference spanning more than this [m] peak to peak is taken for mm/um given as m.
MAX_POSITION_SPAN = 5.0
#: A position or reference farther than this from zero [m] is taken for mm/um given as m.
MAX_ABS_POSITION = 10.0
#: A measured velocity above this [m/s] is taken for mm/s given as m/s.
MAX_SPEED = 20.0
#: A motor force beyond this [N] is taken for a wrong unit or force gain.
MAX_ABS_FORCE = 1e15
#: Measured velocity and the derivative of position disagreeing by more than this factor
#: (RMS ratio) add a warning.
VELOCITY_MISMATCH_FACTOR = 20.0
#: A time column without unit whose median step is at least this [s] is suspected to be in ms.
MS_TIME_STEP = 0.05
#: Fraction of irregular steps above which the time grid is called non-uniform (a missing sample always is).
GAP_FRACTION = 0.01
#: Relative deviation from the median step above which a step counts as irregular.
STEP_TOLERANCE = 0.05

#: Usual names of the contract columns in other tools, used only to suggest a ``--column``
#: in error messages, never to map a column automatically.
_USUAL_NAMES = MappingProxyType({
    "time": ("t", "zeit", "timestamp", "time_s"),
    "position": ("x", "pos", "q", "qm", "displacement", "encoder", "x_meas"),
    "force": ("u", "f", "vir", "tau", "command", "current", "motor_force", "control"),
    "velocity": ("v", "vel", "speed", "qd", "dx"),
    "reference": ("ref", "r", "qg", "x_ref", "setpoint", "xref"),
    "friction": ("ff", "f_friction", "friction_force"),
})


class DataWarning(UserWarning):
    """A record that loads but looks suspect (time in ms, a non-uniform time grid, ...)."""


@dataclass(frozen=True)
class Column:
    """One resolved column: where it comes from and its unit."""

    key: str
    name: str            # header or variable as in the file
    index: int           # position in table.names
    unit: str | None     # unit of the file's values (None: SI assumed)
    unit_from: str       # "mapping", "header" or "none"

    def what(self, table: Table) -> str:
        """``column 'force' (header 'u')``, ``variable 'vir' (force)`` or ``column 'u' (force)``, for messages."""
        if table.kind == "csv":
            return f"column {self.key!r} (header {self.name!r})"
        if table.kind == "mat":
            return f"variable {self.name!r} ({self.key})"
        return f"column {self.key!r}" if self.name == self.key else f"column {self.name!r} ({self.key})"

    def named(self, table: Table) -> str:
        """``time (header 't')`` or, in memory, ``column 'time'``: the column as the subject of a message."""
        if table.kind in ("csv", "mat"):
            return f"{self.key} (header {self.name!r})"
        return self.what(table)


# --------------------------------------------------------------------------- arguments


def check_force_gain(force_gain: float | None) -> float | None:
    """The force gain as a float: any finite non-zero number (negative flips the sign); None passes.

    Examples
    --------
    >>> check_force_gain(-10), check_force_gain(None)
    (-10.0, None)
    >>> check_force_gain(0)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'force_gain' parameter must be a finite non-zero number (newtons per unit of the
        force column; negative flips the sign). Got 0 instead.
    """
    if force_gain is None:
        return None
    try:
        gain = float(force_gain)
    except (TypeError, ValueError):
        gain = math.nan
    if not math.isfinite(gain) or gain == 0.0:
        raise InputError(f"The 'force_gain' parameter must be a finite non-zero number (newtons per unit of the "
                         f"force column; negative flips the sign). Got {force_gain!r} instead.")
    return gain


def check_mapping(columns: Mapping[str, str] | None) -> dict[str, str]:
    """The column mapping checked: contract keys, non-empty header names."""
    if columns is None:
        return {}
    out: dict[str, str] = {}
    for key, spec in columns.items():
        if key not in CONTRACT_COLUMNS:
            close = difflib.get_close_matches(str(key), CONTRACT_COLUMNS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(f"column mapping (--column KEY=HEADER, columns={{KEY: HEADER}} in Python): unknown "
                             f"key {key!r}{hint}; expected one of {', '.join(CONTRACT_COLUMNS)}")
        if not isinstance(spec, str) or not spec.strip():
            raise InputError(f"column mapping {key}=: expected a header or variable name (a str), got {spec!r}")
        out[key] = spec
    return out


def check_required(required: Sequence[str]) -> tuple[str, ...]:
    """``required`` checked: contract columns including ``time`` and ``position``, no repeats."""
    keys = tuple(required) if not isinstance(required, str) else (required,)
    unknown = [k for k in keys if k not in CONTRACT_COLUMNS]
    if unknown or "time" not in keys or "position" not in keys or len(set(keys)) != len(keys):
        raise InputError("The 'required' parameter must list distinct contract columns "
                         f"({', '.join(CONTRACT_COLUMNS)}) including 'time' and 'position'. Got {required!r} instead.")
    return keys


# --------------------------------------------------------------------------- column resolution


def _indices(table: Table, wanted: str, *, fold_case: bool) -> list[int]:
    """Columns whose full header or header without ``[unit]`` equals ``wanted``."""
    def norm(s: str) -> str:
        return s.casefold() if fold_case else s

    target = norm(wanted.strip())
    full = [i for i, n in enumerate(table.names) if norm(n) == target]
    if full:
        return full
    return [i for i, n in enumerate(table.names) if norm(split_header(n)[0]) == target]


def _unique(table: Table, indices: list[int], what: str, key: str) -> int:
    if len(indices) > 1:
        cols = ", ".join(str(i + 1) for i in indices)
        raise InputError(f"{table.label}: {what} matches several columns ({cols}: "
                         f"{', '.join(repr(table.names[i]) for i in indices)}); expected unique headers, "
                         f"name the one to use with {mapping_hint(table, key, table.names[indices[0]])}")
    return indices[0]


def mapping_hint(table: Table, key: str, name: str, unit: str | None = None) -> str:
    """How to map contract column ``key`` to ``name`` (in ``unit``): the command-line flag and the Python argument.

    Examples
    --------
    >>> from pathlib import Path
    >>> mapping_hint(Table(Path("r.csv"), "csv", ("t",)), "time", "t", "ms")
    "--column time=t:ms (columns={'time': 't:ms'} in Python)"
    >>> mapping_hint(Table(Path("df"), "frame", ("t",)), "time", "t")
    "columns={'time': 't'}"
    """
    suffix = "" if unit is None else f":{unit}"
    python = f"columns={{{key!r}: {name + suffix!r}}}"
    return python if table.kind == "frame" else f"--column {key}={shell(name)}{suffix} ({python} in Python)"


def _suggestion(table: Table, key: str) -> str:
    """The mapping of ``key`` to the most likely name of the file (:func:`mapping_hint`), for error messages."""
    plain = {(split_header(n)[0]).casefold(): n for n in table.names}
    for guess in (key, *_USUAL_NAMES[key]):
        if guess in plain:
            return mapping_hint(table, key, plain[guess])
    close = difflib.get_close_matches(key, list(plain), n=1, cutoff=0.6)
    if close:
        return mapping_hint(table, key, plain[close[0]])
    return mapping_hint(table, key, table.noun.upper())


def resolve(table: Table, key: str, spec: str | None, *, required: bool) -> Column | None:
    """Find the column for contract ``key``: from the mapping ``spec`` or by the contract name."""
    if spec is None:
        found = _indices(table, key, fold_case=True)
        if not found:
            if not required:
                return None
            noun = "variable" if table.kind == "mat" else "column"
            advice = table._cache.get("layout_hint") or f"map one with {_suggestion(table, key)}"
            raise InputError(f"{table.label}: no {noun} for {key!r} [{COLUMN_UNITS[key]}]; "
                             f"{table.listing()}; {advice}")
        index = _unique(table, found, f"{key!r}", key)
        header_unit = split_header(table.names[index])[1]
        return Column(key, table.names[index], index, header_unit, "header" if header_unit else "none")

    header, unit = spec, None
    found = _indices(table, spec, fold_case=False)
    if not found and ":" in spec:
        head, _, tail = spec.rpartition(":")
        found = _indices(table, head, fold_case=False)
        header, unit = head, tail.strip()
        if found and not unit:
            raise InputError(f"{table.label}: empty unit in mapping {key}={spec!r}; expected HEADER:UNIT")
    if not found:
        close = [n for n in table.names if n.casefold() == header.strip().casefold()
                 or split_header(n)[0].casefold() == header.strip().casefold()]
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise InputError(f"{table.label}: mapped {table.noun} "
                         f"{header!r} (for {key}) does not exist; {table.listing()}{hint}{layout_hint(table)}")
    index = _unique(table, found, f"mapping {key}={header!r}", key)
    if unit is not None:
        return Column(key, table.names[index], index, unit, "mapping")
    header_unit = split_header(table.names[index])[1]
    return Column(key, table.names[index], index, header_unit, "header" if header_unit else "none")


# --------------------------------------------------------------------------- values


def raw_values(table: Table, columns: Sequence[Column]) -> dict[str, NDArray[np.float64]]:
    """The columns' numbers as floats in file units, by key, or InputError naming the bad cell."""
    if table.kind == "csv":
        arrays = read_columns(table, [(col.index, col.what(table)) for col in columns])
        return {col.key: values for col, values in zip(columns, arrays, strict=True)}
    out: dict[str, NDArray[np.float64]] = {}
    n_expected: int | None = None
    for col in columns:
        value = table.variables[col.name]
        what = col.what(table)
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
            kind = "text" if isinstance(value, np.ndarray) and value.dtype.kind in "US" else \
                ("complex" if isinstance(value, np.ndarray) and value.dtype.kind == "c" else "not numeric")
            raise InputError(f"{table.label}: {what} is {kind}, expected a real numeric vector")
        shape = value.shape
        if value.ndim > 2 or (value.ndim == 2 and min(shape) != 1) or value.size < 2:
            matrix = "; save each column of a matrix as a vector of its own" if value.ndim == 2 and min(shape) > 1 \
                else ""
            raise InputError(f"{table.label}: {what} has shape {shape}, expected a vector (N x 1 or 1 x N){matrix}")
        values = value.astype(np.float64).ravel()
        if n_expected is not None and values.size != n_expected:
            raise InputError(f"{table.label}: {what} has {values.size} samples, expected {n_expected} "
                             f"(the length of the time variable)")
        if col.key == "time":
            n_expected = values.size
        out[col.key] = values
    return out


def to_si(table: Table, column: Column, raw: NDArray[np.float64], force_gain: float | None,
          ) -> tuple[NDArray[np.float64], dict]:
    """Convert ``raw`` to SI; returns the values and the column's notes for ``meta``."""
    where = f"{table.label}: {column.what(table)}"
    note: dict = {"name": column.name, "unit": column.unit or SI_UNIT[DIMENSION[column.key]],
                  "unit_from": column.unit_from}
    values = raw
    if column.key == "force" and column.unit in SIGNAL_UNITS:
        if force_gain is None:
            raise InputError(f"{where} is in {column.unit}, expected N; give {gain_hint(table, column.unit)}")
        mult, div = 1, 1
    elif column.unit is not None:
        mult, div = unit_ratio(column.unit, column.key, where=where)
    else:
        mult, div = 1, 1
    with np.errstate(over="ignore"):
        if mult != 1:
            values = values * float(mult)
        if div != 1:
            values = values / float(div)
        note["factor_to_si"] = mult / div
        if column.key == "force" and force_gain is not None:
            values = values * force_gain
            note["force_gain"] = force_gain
    return np.ascontiguousarray(values, dtype=np.float64), note


def check_finite(table: Table, column: Column, raw: NDArray[np.float64], values: NDArray[np.float64],
                 force_gain: float | None) -> None:
    """NaN or inf in the file, or finite values that overflow in the conversion to SI."""
    bad = np.flatnonzero(~np.isfinite(raw))
    if bad.size:
        i = int(bad[0])
        kind = "NaN" if math.isnan(raw[i]) else "infinite"
        more = f" ({bad.size} non-finite values in all)" if bad.size > 1 else ""
        raise InputError(f"{table.label}: {table.where(i)}, {column.what(table)} is {kind}{more}; "
                         f"expected finite numbers")
    if values is raw:
        return
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        by = f"the force gain {force_gain!r}" if column.key == "force" and force_gain is not None else \
            "the unit conversion"
        raise InputError(f"{table.label}: {table.where(i)}, {column.what(table)}: {float(raw[i])!r} overflows to "
                         f"{float(values[i])!r} with {by} ({bad.size} such values); expected finite forces")


def check_time(table: Table, column: Column, time: NDArray[np.float64]) -> None:
    """Time strictly increasing, or InputError naming the first line where it is not."""
    steps = np.diff(time)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        i = int(bad[0]) + 1
        problem = "repeats" if time[i] == time[i - 1] else "goes backwards"
        raise InputError(f"{table.label}: {table.where(i)}, {column.named(table)} {problem}: "
                         f"{float(time[i])!r} s after {float(time[i - 1])!r} s; expected strictly increasing time")


def check_samples(label: str, n: int) -> None:
    """At least :data:`MIN_SAMPLES` samples."""
    if n < MIN_SAMPLES:
        raise InputError(f"{label}: {n} samples, expected at least {MIN_SAMPLES}")


def check_plausible(table: Table, columns: Mapping[str, Column], values: Mapping[str, NDArray[np.float64]],
                    axis: str | None = None) -> None:
    """Constant position and units that cannot be SI for a precision axis.

    A rotary axis (columns in rad, rad/s, N m) may turn many revolutions: its angle and
    speed are not limited; units of both axis kinds mixed are refused.
    """
    rotary = axis_of_columns({key: col.unit for key, col in columns.items()}, table.label, axis) == "rotary"
    pos = values["position"]
    if np.ptp(pos) == 0.0:
        raise InputError(f"{table.label}: {columns['position'].named(table)} is constant "
                         f"({float(pos[0])!r} {'rad' if rotary else 'm'}); expected a moving axis")
    for key in () if rotary else ("position", "reference"):
        if key not in values:
            continue
        span, peak = float(np.ptp(values[key])), float(np.max(np.abs(values[key])))
        if span > MAX_POSITION_SPAN or peak > MAX_ABS_POSITION:
            col = columns[key]
            size = f"spans {span:.4g} m" if span > MAX_POSITION_SPAN else f"reaches {peak:.4g} m"
            raise InputError(f"{table.label}: {col.named(table)} {size}, implausible for a precision "
                             f"axis in metres (limits {MAX_POSITION_SPAN:g} m span, {MAX_ABS_POSITION:g} m from zero); "
                             f"{unit_hint(table, col, 'mm')}")
    limits = (("velocity", MAX_SPEED, "m/s", "for a precision axis"),
              ("force", MAX_ABS_FORCE, "N m" if rotary else "N", "for a drive"))
    for key, limit, unit, what in limits:
        if key in values and not (rotary and key == "velocity"):
            peak = float(np.max(np.abs(values[key])))
            if peak > limit:
                hint = unit_hint(table, columns[key], "mm/s") if key == "velocity" else \
                    (f"check the force's unit ({'N m' if rotary else 'N'})" if table.kind == "memory" else
                     "check the force column's unit and the force gain")
                raise InputError(f"{table.label}: {columns[key].named(table)} reaches {peak:.4g} {unit}, implausible "
                                 f"{what} (limit {limit:g} {unit}); {hint}")


def unit_hint(table: Table, column: Column, unit: str) -> str:
    """What to do when ``column`` seems to hold ``unit`` (mm, mm/s, ms) rather than SI, for messages.

    Examples
    --------
    >>> from pathlib import Path
    >>> unit_hint(Table(Path("r.csv"), "csv", ("x",)), Column("position", "x", 0, None, "none"), "mm")
    "if the file holds mm use --column position=x:mm (columns={'position': 'x:mm'} in Python)"
    >>> unit_hint(Table(Path("Dataset"), "memory", ("position",)), Column("position", "position", 0, None, "none"),
    ...           "mm")
    'if the values are in mm, give them in m (divide by 1000)'
    """
    if table.kind == "memory":
        si = SI_UNIT[DIMENSION[column.key]]
        mult, div = unit_ratio(unit, column.key, where=table.label)
        return f"if the values are in {unit}, give them in {si} (divide by {div // mult})"
    return f"if the {'file' if table.kind != 'frame' else 'table'} holds {unit} use " \
           f"{mapping_hint(table, column.key, column.name, unit)}"


def gain_hint(table: Table, per: str, gain: str = "G") -> str:
    """The force gain argument by its command-line and Python names, in newtons ``per`` signal unit.

    Examples
    --------
    >>> from pathlib import Path
    >>> gain_hint(Table(Path("r.csv"), "csv", ("u",)), "V")
    '--force-gain G (newtons per V; force_gain=G in Python)'
    """
    if table.kind == "frame":
        return f"force_gain={gain} (newtons per {per})"
    return f"--force-gain {gain} (newtons per {per}; force_gain={gain} in Python)"


def layout_hint(table: Table) -> str:
    """A hint for layouts the readers refuse (set by :mod:`ident.data.formats` and the text reader), or ""."""
    hint = table._cache.get("layout_hint", "")
    return f"; {hint}" if hint else ""


def memory_table(label: str, columns: Mapping[str, NDArray[np.float64]]) -> tuple[Table, dict[str, Column]]:
    """Arrays in memory (a :class:`~ident.data.dataset.Dataset`'s columns, in SI) as a table, for the file checks."""
    table = Table(path=Path(label), kind="memory", names=tuple(columns), variables=columns, name=label)
    return table, {key: Column(key, key, i, None, "none") for i, key in enumerate(columns)}


def check_arrays(label: str, columns: Mapping[str, NDArray[np.float64]]) -> None:
    """The checks of a file's values on arrays in memory: finite values, strictly increasing ``time``.

    Parameters
    ----------
    label : str
        How the message names the arrays (a dataset's source, or ``"Dataset"``).
    columns : mapping of str to ndarray
        Contract column -> values in SI, ``time`` among them.

    Raises
    ------
    InputError
        A NaN or inf (naming the column, the index and the sample), or time that repeats
        or goes backwards, in the words :func:`ident.data.load_record` uses for a file.

    Examples
    --------
    >>> t = np.arange(5.0)
    >>> check_arrays("Dataset", {"time": t, "force": np.r_[1.0, np.nan, 1.0, 1.0, 1.0]})
    Traceback (most recent call last):
    ...
    ident.errors.InputError: Dataset: index 1 (sample 2), column 'force' is NaN; expected finite numbers
    """
    table, cols = memory_table(label, columns)
    for key, col in cols.items():
        check_finite(table, col, columns[key], columns[key], None)
    check_time(table, cols["time"], columns["time"])


def check_record(label: str, columns: Mapping[str, NDArray[np.float64]], axis: str) -> None:
    """The rest of a file's checks on a record in memory: enough samples, a moving axis, units plausible for SI.

    :func:`check_arrays` (which every :class:`~ident.data.dataset.Dataset` passes when made)
    plus at least :data:`MIN_SAMPLES` samples, a position that is not constant and, on a
    linear ``axis``, position, reference, velocity and force within the plausibility limits
    of a file in SI (:data:`MAX_POSITION_SPAN`, :data:`MAX_ABS_POSITION`,
    :data:`MAX_SPEED`, :data:`MAX_ABS_FORCE`): a column in mm given as m is refused.
    """
    table, cols = memory_table(label, columns)
    check_samples(label, columns["time"].size)
    check_plausible(table, cols, columns, axis)


def shell(name: str) -> str:
    """``name`` quoted for a shell command line when it needs it."""
    return name if re.fullmatch(r"[A-Za-z0-9_.+/-]+", name) else repr(name)


def velocity_warning(time: NDArray[np.float64], position: NDArray[np.float64],
                     velocity: NDArray[np.float64]) -> str | None:
    """A warning when the measured velocity and d(position)/dt differ in scale by > 20x."""
    estimate = derivatives(time, position)[0]
    rms_est = float(np.sqrt(np.mean(estimate**2)))
    rms_meas = float(np.sqrt(np.mean(velocity**2)))
    if rms_est == 0.0 or rms_meas == 0.0:
        return None
    ratio = rms_meas / rms_est
    if ratio > VELOCITY_MISMATCH_FACTOR or ratio < 1.0 / VELOCITY_MISMATCH_FACTOR:
        return (f"measured velocity is {ratio:.3g} times the derivative of position (RMS); "
                f"check the units of the velocity, position and time columns")
    return None


def milliseconds_warning(label: str, step: float, advice: str) -> str | None:
    """The warning of a time column whose median ``step`` [s] suggests milliseconds read as
    seconds (at least :data:`MS_TIME_STEP`), with ``advice`` on what to do; else None.

    Examples
    --------
    >>> milliseconds_warning("time", 1.0, "divide it by 1000")  # doctest: +ELLIPSIS
    'time: median step 1 s (1 Hz); a drive record is ...: if the column holds milliseconds, divide it by 1000'
    >>> milliseconds_warning("time", 1e-3, "") is None
    True
    """
    if step < MS_TIME_STEP:
        return None
    return (f"{label}: median step {step:.4g} s ({1.0 / step:.4g} Hz); a drive record is sampled at 100 Hz or "
            f"faster: if the column holds milliseconds, {advice}")


def time_warnings(column: Column, time: NDArray[np.float64]) -> list[str]:
    """Warnings about the time grid: milliseconds read as seconds, missing rows, irregular steps.

    Examples
    --------
    >>> col = Column("time", "t", 0, None, "none")
    >>> time_warnings(col, np.arange(100.0))[0][:60]
    "time (header 't'): median step 1 s (1 Hz); a drive record is"
    >>> t = np.delete(np.arange(1000) * 1e-3, np.arange(100, 400))
    >>> time_warnings(col, t)  # doctest: +NORMALIZE_WHITESPACE
    ["time (header 't'): non-uniform grid: 300 of the 1000 samples (30 %) the time span holds at the median step
        0.001 s, in 1 gap (300 after sample 100 at t = 0.099 s), are missing"]
    """
    steps = np.diff(time)
    step = float(np.median(steps))
    out: list[str] = []
    if column.unit_from == "none":
        advice = (f"use --column time={shell(column.name)}:ms (columns={{'time': '{column.name}:ms'}} in Python)")
        if bool(np.all(steps == 1.0)):  # 0, 1, 2, ...: a logger's sample index counts like this too
            advice += (f"; if it counts samples, give the sample time as its unit: --column "
                       f"time={shell(column.name)}:0.5ms for a 2 kHz logger (columns={{'time': '{column.name}:0.5ms'}} "
                       "in Python)")
        found = milliseconds_warning(f"time (header {column.name!r})", step, advice)
        out += [found] if found else []
    gaps = time_gaps(time)
    if gaps:
        missing = sum(g[2] for g in gaps)
        span_samples = time.size + missing
        out.append(f"time (header {column.name!r}): non-uniform grid: {missing} of the {span_samples} samples "
                   f"({100.0 * missing / span_samples:.3g} %) the time span holds at the median step {step:.4g} s, "
                   f"{describe_gaps(gaps)}, are missing")
    else:
        irregular = int(np.count_nonzero(np.abs(steps - step) > STEP_TOLERANCE * step))
        if irregular > GAP_FRACTION * steps.size:
            out.append(f"time (header {column.name!r}): non-uniform grid: {irregular} of {steps.size} steps "
                       f"({100.0 * irregular / steps.size:.3g} %) differ from the median step {step:.4g} s by more "
                       f"than {100 * STEP_TOLERANCE:g} % (steps from {float(np.min(steps)):.4g} to "
                       f"{float(np.max(steps)):.4g} s)")
    return out


def warn(label: str, messages: Sequence[str]) -> None:
    """Issue each message as a :class:`DataWarning` naming the file."""
    for message in messages:
        warnings.warn(f"{label}: {message}", DataWarning, stacklevel=_caller_level())


def _caller_level() -> int:
    """``stacklevel`` of the first frame outside this package, so a warning points at the user's call."""
    level = 1
    frame: FrameType | None = sys._getframe(1)
    while frame is not None and frame.f_code.co_filename.startswith(_PACKAGE_DIR):
        frame, level = frame.f_back, level + 1
    return level


def layout_meta(table: Table, time: NDArray[np.float64]) -> dict:
    """The facts of reading: separator, decimal mark, reader, samples, duration [s], sample rate [Hz]."""
    step = float(np.median(np.diff(time)))
    facts: dict = {"samples": int(time.size), "duration_s": float(time[-1] - time[0]), "sample_rate_hz": 1.0 / step}
    if table.kind == "csv":
        facts.update(delimiter=table.delimiter, decimal=table.decimal, reader=table._cache.get("reader", ""))
    logger.info("%s: %s%s", table.label, describe_time(time),
                f"; {table.separator_name}-separated, decimal mark {table.decimal!r}, "
                f"read by {facts['reader']}" if table.kind == "csv" else "")
    return facts


# --------------------------------------------------------------------------- contract columns


def contract_columns(table: Table, mapping: Mapping[str, str], force_gain: float | None,
                     required: Sequence[str], optional: Sequence[str],
                     axis: str | None = None) -> tuple[dict, dict, dict, list[str]]:
    """Resolve, read, convert and check the contract columns of ``table`` (of an ``axis`` kind, None: by its units).

    Returns ``(resolved, values, notes, warnings)``: the :class:`Column` of each key
    found, its SI values, its conversion notes, and the warnings (already issued as
    :class:`DataWarning`).
    """
    resolved: dict[str, Column] = {}
    for key in CONTRACT_COLUMNS:
        if key not in required and key not in optional and key not in mapping:
            continue
        col = resolve(table, key, mapping.get(key), required=key in required or key in mapping)
        if col is not None:
            resolved[key] = col
    raw = raw_values(table, list(resolved.values()))
    values: dict[str, NDArray[np.float64]] = {}
    notes: dict[str, dict] = {}
    for key, col in resolved.items():
        values[key], notes[key] = to_si(table, col, raw[key], force_gain)
    for key, col in resolved.items():
        check_finite(table, col, raw[key], values[key], force_gain)
    check_samples(table.label, values["time"].size)
    check_time(table, resolved["time"], values["time"])
    check_plausible(table, resolved, values, axis)
    messages: list[str] = []
    for key, col in resolved.items():
        header_unit = split_header(col.name)[1]
        if col.unit_from == "mapping" and header_unit is not None and header_unit != col.unit:
            messages.append(f"{key}: the mapping's unit {col.unit!r} overrides the header's unit {header_unit!r}")
    if "velocity" in values:
        message = velocity_warning(values["time"], values["position"], values["velocity"])
        if message:
            messages.append(message)
    messages += time_warnings(resolved["time"], values["time"])
    warn(table.label, messages)
    return resolved, values, notes, messages
