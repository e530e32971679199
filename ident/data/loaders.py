"""Reading and writing records: contract CSV, MATLAB ``.mat`` files, the shipped tribometer file.

Every loader returns a :class:`~ident.data.dataset.Dataset` in SI units and checks its
input; anything wrong with the input raises :class:`~ident.errors.InputError` with one
line that names the file, the column or row, and what was expected. Inputs are only
ever opened for reading.

Units
-----
A column is converted to SI from the unit given in the column mapping
(``HEADER:UNIT``, e.g. ``--column position=x:mm``) or, failing that, from a unit written
in its header as ``Name [unit]`` (``Position [mm]``). Without either the column is taken
to be in SI already. Known units, by the dimension of the contract column:

========== ==========================================================
dimension  units
========== ==========================================================
time       s, sec, ms, us, min
length     m, cm, mm, um, nm (``µm`` and ``μm`` are accepted too)
force      N, kN, mN, uN (``µN``)
velocity   m/s, mm/s, um/s, nm/s, m/min, mm/min
========== ==========================================================

A force column recorded as a signal (``V``, ``mV``, ``A``, ``mA``, ``%``) loads only
together with a force gain (``--force-gain``, newtons per signal unit).
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Iterable, Mapping

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import COLUMN_UNITS, OPTIONAL_COLUMNS, Dataset, derivatives
from ident.errors import InputError
from ident.fileio import atomic_write

__all__ = [
    "CONTRACT_COLUMNS",
    "MIN_SAMPLES",
    "UNITS",
    "load_emps",
    "load_record",
    "load_tribometer",
    "unit_factor",
    "write_csv",
]

#: Contract column names, in file order.
CONTRACT_COLUMNS: tuple[str, ...] = ("time", "position", "force", *OPTIONAL_COLUMNS)
REQUIRED_COLUMNS: tuple[str, ...] = ("time", "position", "force")

#: Fewest samples a record may have: below this no fit or filter makes sense.
MIN_SAMPLES = 20
#: A position or reference spanning more than this [m] peak to peak is taken for mm/um given as m.
MAX_POSITION_SPAN = 5.0
#: A position or reference farther than this from zero [m] is taken for mm/um given as m.
MAX_ABS_POSITION = 10.0
#: A measured velocity above this [m/s] is taken for mm/s given as m/s.
MAX_SPEED = 20.0
#: Default of ``load_fraction`` in :func:`load_tribometer`.
DEFAULT_LOAD_FRACTION = 0.99
#: Measured velocity and the derivative of position disagreeing by more than this factor
#: (RMS ratio) add a warning to ``meta["warnings"]``.
VELOCITY_MISMATCH_FACTOR = 20.0

_DIMENSION = MappingProxyType({
    "time": "time", "position": "length", "reference": "length",
    "force": "force", "friction": "force", "velocity": "velocity",
})

#: Units by dimension: unit -> factor to SI, as an exact ratio (multiplier, divisor),
#: so that ``mm`` converts by an exact division by 1000.
UNITS: Mapping[str, Mapping[str, tuple[int, int]]] = MappingProxyType({
    "time": MappingProxyType({"s": (1, 1), "sec": (1, 1), "ms": (1, 1000), "us": (1, 10**6),
                              "µs": (1, 10**6), "μs": (1, 10**6), "min": (60, 1)}),
    "length": MappingProxyType({"m": (1, 1), "cm": (1, 100), "mm": (1, 1000), "um": (1, 10**6),
                                "µm": (1, 10**6), "μm": (1, 10**6), "nm": (1, 10**9)}),
    "force": MappingProxyType({"N": (1, 1), "kN": (1000, 1), "mN": (1, 1000), "uN": (1, 10**6),
                               "µN": (1, 10**6), "μN": (1, 10**6)}),
    "velocity": MappingProxyType({"m/s": (1, 1), "mm/s": (1, 1000), "um/s": (1, 10**6),
                                  "µm/s": (1, 10**6), "μm/s": (1, 10**6), "nm/s": (1, 10**9),
                                  "m/min": (1, 60), "mm/min": (1, 60000)}),
})
_SI_UNIT = MappingProxyType({"time": "s", "length": "m", "force": "N", "velocity": "m/s"})
#: Signal units a force column may carry when a force gain converts it to newtons.
_SIGNAL_UNITS = frozenset({"V", "mV", "A", "mA", "%"})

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

_HEADER_UNIT = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\[\]]*)\]\s*$")
_MAX_LISTED = 12

# The shipped tribometer file: header names (lower case, without units) -> role.
_TRIBOMETER_HEADERS = MappingProxyType(
    {"time": "time", "normal": "normal", "position": "position", "friction": "friction"})


# --------------------------------------------------------------------------- units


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
    if column not in _DIMENSION:
        raise InputError(f"unknown column {column!r}; expected one of {', '.join(CONTRACT_COLUMNS)}")
    mult, div = _unit_ratio(unit, column, where=f"column {column!r}")
    return mult / div


def _unit_ratio(unit: str, key: str, where: str) -> tuple[int, int]:
    """``(multiplier, divisor)`` to SI of ``unit`` for contract column ``key``, or InputError."""
    dimension = _DIMENSION[key]
    table = UNITS[dimension]
    if unit in table:
        return table[unit]
    other = [dim for dim, units in UNITS.items() if unit in units]
    known = ", ".join(u for u in table if u.isascii())
    if other:
        raise InputError(f"{where}: unit {unit!r} is a {other[0]} unit, expected a {dimension} unit for {key}: "
                         f"one of {known}")
    raise InputError(f"{where}: unknown unit {unit!r} for {key}; expected one of {known}")


# --------------------------------------------------------------------------- reading files


@dataclass(frozen=True)
class _Table:
    """Raw content of a file: named columns as strings (text) or arrays (MAT), not yet checked."""

    path: Path
    kind: str                              # "csv" or "mat"
    names: tuple[str, ...]                 # headers / variable names, in file order
    rows: list[list[str]] = field(default_factory=list)  # text: data cells
    line_numbers: list[int] = field(default_factory=list)  # text: file line of each row
    variables: Mapping[str, np.ndarray] = field(default_factory=dict)  # mat: raw arrays
    comments: tuple[str, ...] = ()
    delimiter: str = ""

    @property
    def label(self) -> str:
        return str(self.path)

    def where(self, index: int) -> str:
        """Human position of sample ``index`` (0-based): the file line, or the MAT row."""
        if self.kind == "csv":
            return f"line {self.line_numbers[index]} (sample {index + 1})"
        return f"row {index + 1}"

    def listing(self) -> str:
        """The headers or variables found, quoted, for messages."""
        shown = ", ".join(repr(n) for n in self.names[:_MAX_LISTED])
        more = len(self.names) - _MAX_LISTED
        noun = "headers" if self.kind == "csv" else "variables"
        return f"{noun} found: {shown}" + (f" (and {more} more)" if more > 0 else "") if self.names \
            else f"no {noun} found"


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a data file (CSV or MAT)") from None
    except PermissionError:
        raise InputError(f"{path}: cannot read the file (permission denied)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the file ({exc.strerror or exc})") from None


def _read_table(path: str | os.PathLike) -> _Table:
    """Read ``path`` as a MAT file (by signature or ``.mat`` ending) or as a text table."""
    p = Path(path)
    raw = _read_bytes(p)
    if not raw:
        raise InputError(f"{p}: the file is empty, expected a header row and data rows")
    if raw.startswith(b"MATLAB ") or p.suffix.lower() == ".mat":
        return _mat_table(p, raw)
    if b"\x00" in raw:
        raise InputError(f"{p}: neither a text table (CSV) nor a MATLAB .mat file (binary content)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        try:
            text = raw.decode("cp1252")
        except UnicodeDecodeError:
            raise InputError(f"{p}: neither a text table (CSV, UTF-8) nor a MATLAB .mat file") from None
    return _text_table(p, text)


def _text_table(path: Path, text: str) -> _Table:
    comments: list[str] = []
    header_line = ""
    data_lines: list[str] = []
    line_numbers: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            body = stripped[1:]
            comments.append(body[1:] if body.startswith(" ") else body)
            continue
        if not header_line:
            header_line = line
            continue
        data_lines.append(line)
        line_numbers.append(number)
    if not header_line:
        if comments:
            raise InputError(f"{path}: only comment lines, expected a header row and data rows")
        raise InputError(f"{path}: the file is empty, expected a header row and data rows")
    delimiter = next((d for d in (",", "\t", ";") if d in header_line), ",")
    names = tuple(cell.strip() for cell in next(csv.reader([header_line], delimiter=delimiter)))
    if not data_lines:
        raise InputError(f"{path}: a header row but no data rows, expected at least {MIN_SAMPLES} samples")
    rows = list(csv.reader(data_lines, delimiter=delimiter))
    for row, number in zip(rows, line_numbers):
        if len(row) != len(names):
            raise InputError(f"{path}: line {number} has {len(row)} fields, the header has {len(names)} "
                             f"({'tab' if delimiter == chr(9) else repr(delimiter)}-separated)")
    return _Table(path=path, kind="csv", names=names, rows=rows, line_numbers=line_numbers,
                  comments=tuple(comments), delimiter=delimiter)


def _mat_table(path: Path, raw: bytes) -> _Table:
    from scipy.io import loadmat

    if raw.startswith(b"MATLAB 7.3"):
        raise InputError(f"{path}: MATLAB v7.3 (HDF5) files are not supported; "
                         f"save the variables with save(..., '-v7') as a MAT v5/v7 file")
    try:
        content = loadmat(io.BytesIO(raw), squeeze_me=False, mat_dtype=False)
    except Exception as exc:  # scipy raises several types for corrupt or foreign files
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{path}: not a readable MATLAB .mat file ({reason})") from None
    variables = {k: v for k, v in content.items() if not k.startswith("__")}
    return _Table(path=path, kind="mat", names=tuple(variables), variables=variables)


# --------------------------------------------------------------------------- column resolution


@dataclass(frozen=True)
class _Column:
    """One resolved column: where it comes from and its unit."""

    key: str
    name: str            # header or variable as in the file
    index: int           # position in table.names
    unit: str | None     # unit of the file's values (None: SI assumed)
    unit_from: str       # "mapping", "header" or "none"


def _split_header(header: str) -> tuple[str, str | None]:
    """``"Position [mm]"`` -> ``("Position", "mm")``; no brackets -> ``(header, None)``."""
    match = _HEADER_UNIT.match(header)
    if not match:
        return header, None
    unit = match.group("unit").strip()
    return match.group("name").strip(), (unit or None)


def _indices(table: _Table, wanted: str, *, fold_case: bool) -> list[int]:
    """Columns whose full header or header without ``[unit]`` equals ``wanted``."""
    def norm(s: str) -> str:
        return s.casefold() if fold_case else s

    target = norm(wanted.strip())
    full = [i for i, n in enumerate(table.names) if norm(n) == target]
    if full:
        return full
    return [i for i, n in enumerate(table.names) if norm(_split_header(n)[0]) == target]


def _unique(table: _Table, indices: list[int], what: str) -> int:
    if len(indices) > 1:
        cols = ", ".join(str(i + 1) for i in indices)
        raise InputError(f"{table.label}: {what} matches several columns ({cols}: "
                         f"{', '.join(repr(table.names[i]) for i in indices)}); expected unique headers, "
                         f"name the one to use with --column")
    return indices[0]


def _suggestion(table: _Table, key: str) -> str:
    """``--column key=NAME`` with the most likely NAME of the file, for error messages."""
    plain = {(_split_header(n)[0]).casefold(): n for n in table.names}
    candidates = list(plain)
    for guess in (key, *_USUAL_NAMES[key]):
        if guess in plain:
            return f"--column {key}={_shell(plain[guess])}"
    close = difflib.get_close_matches(key, candidates, n=1, cutoff=0.6)
    if close:
        return f"--column {key}={_shell(plain[close[0]])}"
    return f"--column {key}=HEADER"


def _resolve(table: _Table, key: str, spec: str | None, *, required: bool) -> _Column | None:
    """Find the column for contract ``key``: from the mapping ``spec`` or by the contract name."""
    if spec is None:
        found = _indices(table, key, fold_case=True)
        if not found:
            if not required:
                return None
            noun = "column" if table.kind == "csv" else "variable"
            raise InputError(f"{table.label}: no {noun} for {key!r} [{COLUMN_UNITS[key]}]; "
                             f"{table.listing()}; map one with {_suggestion(table, key)}")
        index = _unique(table, found, f"{key!r}")
        header_unit = _split_header(table.names[index])[1]
        return _Column(key, table.names[index], index, header_unit, "header" if header_unit else "none")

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
                 or _split_header(n)[0].casefold() == header.strip().casefold()]
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise InputError(f"{table.label}: mapped {'header' if table.kind == 'csv' else 'variable'} "
                         f"{header!r} (for {key}) does not exist; {table.listing()}{hint}")
    index = _unique(table, found, f"mapping {key}={header!r}")
    if unit is not None:
        return _Column(key, table.names[index], index, unit, "mapping")
    header_unit = _split_header(table.names[index])[1]
    return _Column(key, table.names[index], index, header_unit, "header" if header_unit else "none")


# --------------------------------------------------------------------------- values


def _raw_values(table: _Table, column: _Column, n_expected: int | None) -> NDArray[np.float64]:
    """The column's numbers as floats (file units), or InputError naming the bad cell."""
    what = f"column {column.key!r} (header {column.name!r})" if table.kind == "csv" \
        else f"variable {column.name!r} ({column.key})"
    if table.kind == "csv":
        cells = [row[column.index] for row in table.rows]
        try:
            return np.array(cells, dtype=np.float64)
        except ValueError:
            for i, cell in enumerate(cells):
                try:
                    float(cell)
                except ValueError:
                    shown = "an empty cell" if not cell.strip() else f"{cell.strip()!r}"
                    raise InputError(f"{table.label}: {table.where(i)}, {what}: {shown} is not a number") from None
            raise  # pragma: no cover - numpy and float() disagree
    value = table.variables[column.name]
    if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
        kind = "text" if isinstance(value, np.ndarray) and value.dtype.kind in "US" else \
            ("complex" if isinstance(value, np.ndarray) and value.dtype.kind == "c" else "not numeric")
        raise InputError(f"{table.label}: {what} is {kind}, expected a real numeric vector")
    shape = value.shape
    if value.ndim > 2 or (value.ndim == 2 and min(shape) != 1) or value.size < 2:
        raise InputError(f"{table.label}: {what} has shape {shape}, expected a vector (N x 1 or 1 x N)")
    out = value.astype(np.float64).ravel()
    if n_expected is not None and out.size != n_expected:
        raise InputError(f"{table.label}: {what} has {out.size} samples, expected {n_expected} "
                         f"(the length of the time variable)")
    return out


def _to_si(table: _Table, column: _Column, raw: NDArray[np.float64], force_gain: float | None,
           ) -> tuple[NDArray[np.float64], dict]:
    """Convert ``raw`` to SI; returns the values and the column's notes for ``meta``."""
    where = f"{table.label}: column {column.key!r} (header {column.name!r})" if table.kind == "csv" \
        else f"{table.label}: variable {column.name!r} ({column.key})"
    note: dict = {"name": column.name, "unit": column.unit or _SI_UNIT[_DIMENSION[column.key]],
                  "unit_from": column.unit_from}
    values = raw
    if column.key == "force" and column.unit in _SIGNAL_UNITS:
        if force_gain is None:
            raise InputError(f"{where} is in {column.unit}, expected N; give --force-gain G "
                             f"(newtons per {column.unit})")
        mult, div = 1, 1
    elif column.unit is not None:
        mult, div = _unit_ratio(column.unit, column.key, where=where)
    else:
        mult, div = 1, 1
    if mult != 1:
        values = values * float(mult)
    if div != 1:
        values = values / float(div)
    note["factor_to_si"] = mult / div
    if column.key == "force" and force_gain is not None:
        values = values * force_gain
        note["force_gain"] = force_gain
    return np.ascontiguousarray(values, dtype=np.float64), note


def _check_finite(table: _Table, column: _Column, values: NDArray[np.float64]) -> None:
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        kind = "NaN" if math.isnan(values[i]) else "infinite"
        what = f"column {column.key!r} (header {column.name!r})" if table.kind == "csv" \
            else f"variable {column.name!r} ({column.key})"
        more = f" ({bad.size} non-finite values in all)" if bad.size > 1 else ""
        raise InputError(f"{table.label}: {table.where(i)}, {what} is {kind}{more}; expected finite numbers")


def _check_time(table: _Table, column: _Column, time: NDArray[np.float64]) -> None:
    steps = np.diff(time)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        i = int(bad[0]) + 1
        problem = "repeats" if time[i] == time[i - 1] else "goes backwards"
        raise InputError(f"{table.label}: {table.where(i)}, time (header {column.name!r}) {problem}: "
                         f"{float(time[i])!r} s after {float(time[i - 1])!r} s; expected strictly increasing time")


def _check_samples(label: str, n: int) -> None:
    if n < MIN_SAMPLES:
        raise InputError(f"{label}: {n} samples, expected at least {MIN_SAMPLES}")


def _check_plausible(table: _Table, columns: Mapping[str, _Column],
                     values: Mapping[str, NDArray[np.float64]]) -> None:
    """Constant position and units that cannot be SI for a precision axis."""
    pos = values["position"]
    if np.ptp(pos) == 0.0:
        raise InputError(f"{table.label}: position (header {columns['position'].name!r}) is constant "
                         f"({float(pos[0])!r} m); expected a moving axis")
    for key in ("position", "reference"):
        if key not in values:
            continue
        span, peak = float(np.ptp(values[key])), float(np.max(np.abs(values[key])))
        if span > MAX_POSITION_SPAN or peak > MAX_ABS_POSITION:
            col = columns[key]
            size = f"spans {span:.4g} m" if span > MAX_POSITION_SPAN else f"reaches {peak:.4g} m"
            raise InputError(f"{table.label}: {key} (header {col.name!r}) {size}, implausible for a precision "
                             f"axis in metres (limits {MAX_POSITION_SPAN:g} m span, {MAX_ABS_POSITION:g} m from zero); "
                             f"if the file holds millimetres use --column {key}={_shell(col.name)}:mm")
    if "velocity" in values:
        peak = float(np.max(np.abs(values["velocity"])))
        if peak > MAX_SPEED:
            col = columns["velocity"]
            raise InputError(f"{table.label}: velocity (header {col.name!r}) reaches {peak:.4g} m/s, implausible "
                             f"for a precision axis (limit {MAX_SPEED:g} m/s); if the file holds mm/s use "
                             f"--column velocity={_shell(col.name)}:mm/s")


def _shell(name: str) -> str:
    """``name`` quoted for a shell command line when it needs it."""
    return name if re.fullmatch(r"[A-Za-z0-9_.+/-]+", name) else repr(name)


def _velocity_warning(time: NDArray[np.float64], position: NDArray[np.float64],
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


# --------------------------------------------------------------------------- public loaders


def _check_force_gain(force_gain: float | None) -> float | None:
    if force_gain is None:
        return None
    try:
        gain = float(force_gain)
    except (TypeError, ValueError):
        raise InputError(f"--force-gain must be a positive finite number, got {force_gain!r}") from None
    if not math.isfinite(gain) or gain <= 0.0:
        raise InputError(f"--force-gain must be a positive finite number (newtons per unit of the force column), "
                         f"got {force_gain!r}")
    return gain


def _check_mapping(columns: Mapping[str, str] | None) -> dict[str, str]:
    if columns is None:
        return {}
    out: dict[str, str] = {}
    for key, spec in columns.items():
        if key not in CONTRACT_COLUMNS:
            close = difflib.get_close_matches(str(key), CONTRACT_COLUMNS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(f"--column: unknown key {key!r}{hint}; expected one of {', '.join(CONTRACT_COLUMNS)}")
        if not isinstance(spec, str) or not spec.strip():
            raise InputError(f"--column {key}=: expected a header or variable name, got {spec!r}")
        out[key] = spec
    return out


def _contract_dataset(table: _Table, mapping: Mapping[str, str], force_gain: float | None,
                      fmt: str, extra_meta: Mapping | None = None) -> Dataset:
    """Resolve, convert and check the contract columns of ``table``."""
    resolved: dict[str, _Column] = {}
    for key in CONTRACT_COLUMNS:
        col = _resolve(table, key, mapping.get(key), required=key in REQUIRED_COLUMNS or key in mapping)
        if col is not None:
            resolved[key] = col
    n_expected = None
    if table.kind == "mat":
        n_expected = _raw_values(table, resolved["time"], None).size
    values: dict[str, NDArray[np.float64]] = {}
    notes: dict[str, dict] = {}
    for key, col in resolved.items():
        raw = _raw_values(table, col, n_expected)
        values[key], notes[key] = _to_si(table, col, raw, force_gain)
    for key, col in resolved.items():
        _check_finite(table, col, values[key])
    _check_samples(table.label, values["time"].size)
    _check_time(table, resolved["time"], values["time"])
    _check_plausible(table, resolved, values)
    warnings: list[str] = []
    for key, col in resolved.items():
        header_unit = _split_header(col.name)[1]
        if col.unit_from == "mapping" and header_unit is not None and header_unit != col.unit:
            warnings.append(f"{key}: the mapping's unit {col.unit!r} overrides the header's unit {header_unit!r}")
    if "velocity" in values:
        message = _velocity_warning(values["time"], values["position"], values["velocity"])
        if message:
            warnings.append(message)
    used = {col.index for col in resolved.values()}
    meta: dict = {
        "format": fmt,
        "file": table.path.name,
        "columns": {key: col.name for key, col in resolved.items()},
        "units": {key: note["unit"] for key, note in notes.items()},
        "conversion": notes,
        "force_gain": force_gain,
        "ignored_columns": [n for i, n in enumerate(table.names) if i not in used],
        "comments": list(table.comments),
        "warnings": warnings,
    }
    if table.kind == "csv":
        meta["delimiter"] = table.delimiter
    if extra_meta:
        meta.update(extra_meta)
    return Dataset(source=str(table.path), meta=meta, **values)


def load_record(path: str | os.PathLike, columns: Mapping[str, str] | None = None,
                force_gain: float | None = None) -> Dataset:
    """Load a record (contract CSV, MATLAB ``.mat`` or the tribometer file) in SI units.

    The format is chosen by content: a file that starts with a MATLAB header (or ends in
    ``.mat``) is read with :func:`scipy.io.loadmat`, anything else as a text table: one
    header row, comma separated (tab or semicolon when the header holds no comma), lines
    starting with ``#`` are comments and blank lines are skipped. A text file whose header
    is that of the shipped tribometer record (``Time [s]``, ``Normal [uN]``,
    ``Position [mm]``, ``Friction [uN]``) and no ``columns`` mapping is loaded with
    :func:`load_tribometer` and its defaults; a MAT file with the EMPS variables (``t``,
    ``qm``, ``qg``, ``vir``, ``gtau``) and no mapping with :func:`load_emps`.

    Parameters
    ----------
    path : path-like
        The file. Only read, never modified.
    columns : mapping of str to str, optional
        Contract column -> header (CSV) or variable (MAT), optionally ``HEADER:UNIT``
        (e.g. ``{"position": "x:mm"}``). Unmapped contract columns are looked up by their
        contract name (case-insensitive, a ``[unit]`` in the header is honoured). Keys:
        ``time`` [s], ``position`` [m], ``force`` [N] (required); ``velocity`` [m/s],
        ``reference`` [m], ``friction`` [N] (optional).
    force_gain : float, optional
        Multiplies the force column after its unit conversion (e.g. N/V for a record of
        the controller output in volts). Must be positive and finite.

    Returns
    -------
    Dataset
        Columns in SI; ``source`` is the file name. ``meta`` holds ``format`` (``"csv"``,
        ``"mat"``), ``file``, ``columns`` (contract key -> header or variable),
        ``units`` (the file's unit of each column), ``conversion`` (per column: name,
        unit, where the unit came from, factor to SI, force gain), ``force_gain``,
        ``ignored_columns``, ``comments`` (the ``#`` lines, without ``# ``),
        ``warnings`` and, for text, ``delimiter``. A measured ``velocity`` column is kept
        as measured (``Dataset.velocity_estimate`` then returns it).

    Raises
    ------
    InputError
        File missing, unreadable, empty or neither text nor MAT; a missing or unknown
        column; a mapped header that does not exist; an unknown unit; a non-numeric
        cell; NaN or inf; time not strictly increasing; fewer than ``MIN_SAMPLES`` (20)
        samples; a constant position; a position spanning more than 5 m or farther than
        10 m from zero, or a velocity above 20 m/s (units suspected); a MAT variable that
        is not a vector or has the wrong length; a non-positive or non-finite force gain.
        The message is one line naming the file and the column, row or value.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = tempfile.TemporaryDirectory()
    >>> csv_file = pathlib.Path(folder.name) / "run.csv"
    >>> rows = [f"{0.001 * i},{0.05 * i},{2.0 + i}" for i in range(30)]
    >>> _ = csv_file.write_text("# axis 1\\nt [s],x,u [V]\\n" + "\\n".join(rows) + "\\n")
    >>> mapping = {"time": "t", "position": "x:mm", "force": "u"}
    >>> d = load_record(csv_file, columns=mapping, force_gain=10.0)
    >>> d.n_samples, float(d.position[2]), float(d.force[1]), d.meta["units"]["position"]
    (30, 0.0001, 30.0, 'mm')
    >>> d.meta["comments"], d.source == str(csv_file)
    (['axis 1'], True)
    >>> load_record(csv_file, columns=mapping)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: ...run.csv: column 'force' (header 'u [V]') is in V, expected N; give --force-gain G (newtons per V)
    >>> folder.cleanup()
    """
    gain = _check_force_gain(force_gain)
    mapping = _check_mapping(columns)
    table = _read_table(path)
    if table.kind == "mat" and not mapping and _is_emps(table):
        return _emps_dataset(table, gain)
    if table.kind == "csv" and not mapping and _is_tribometer(table):
        if gain is not None:
            raise InputError(f"{table.label}: the tribometer record measures friction in uN directly; "
                             f"a force gain does not apply")
        return _tribometer_dataset(table, loaded_only=True, load_fraction=DEFAULT_LOAD_FRACTION)
    return _contract_dataset(table, mapping, gain, fmt=table.kind)


def load_emps(path: str | os.PathLike, force_gain: float | None = None) -> Dataset:
    """Load an EMPS benchmark record (``DATA_EMPS.mat``, ``DATA_EMPS_PULSES.mat``) in SI.

    Maps ``t`` -> time [s], ``qm`` -> position [m], ``qg`` -> reference [m] and the
    controller output ``vir`` [V] -> force [N] = ``gtau * vir``, with the drive gain
    ``gtau`` [N/V] stored in the file (35.15065188 N/V).

    Parameters
    ----------
    path : path-like
        The MAT file (only read).
    force_gain : float, optional
        Override of the file's ``gtau`` [N/V].

    Returns
    -------
    Dataset
        As :func:`load_record`, with ``meta["emps"]`` holding ``gtau`` [N/V] and the
        controller gains ``kp``, ``kv`` of the file, and ``meta["force_gain_from"]``.

    Raises
    ------
    InputError
        As :func:`load_record`; also when the file holds no usable ``gtau`` and no
        ``force_gain`` is given.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from scipy.io import savemat
    >>> folder = tempfile.TemporaryDirectory()
    >>> mat = pathlib.Path(folder.name) / "emps.mat"
    >>> t = np.arange(50) * 1e-3
    >>> savemat(mat, {"t": t[:, None], "qm": 0.1 * t[:, None], "qg": 0.1 * t[:, None],
    ...               "vir": np.ones((50, 1)), "gtau": np.array([[35.15065188]])})
    >>> d = load_emps(mat)
    >>> d.n_samples, float(d.force[0]), d.meta["force_gain_from"]
    (50, 35.15065188, 'gtau in the file')
    >>> folder.cleanup()
    """
    gain = _check_force_gain(force_gain)
    table = _read_table(path)
    if table.kind != "mat":
        raise InputError(f"{table.label}: not a MATLAB .mat file, expected an EMPS record (DATA_EMPS.mat)")
    return _emps_dataset(table, gain)


_EMPS_COLUMNS = MappingProxyType({"time": "t", "position": "qm", "force": "vir", "reference": "qg"})


def _is_emps(table: _Table) -> bool:
    return {"t", "qm", "qg", "vir", "gtau"} <= set(table.names)


def _emps_dataset(table: _Table, gain: float | None) -> Dataset:
    scalars: dict[str, float] = {}
    for name in ("gtau", "kp", "kv"):
        value = table.variables.get(name)
        if isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind in "biuf":
            scalars[name] = float(value.ravel()[0])
    source = "force_gain argument"
    if gain is None:
        if "gtau" not in scalars:
            raise InputError(f"{table.label}: no scalar variable 'gtau' (drive gain, N/V); "
                             f"give the force gain explicitly (--force-gain 35.15065188)")
        gain = scalars["gtau"]
        if not (math.isfinite(gain) and gain > 0.0):
            raise InputError(f"{table.label}: variable 'gtau' (drive gain) is {gain!r}, expected a positive N/V")
        source = "gtau in the file"
    return _contract_dataset(table, _EMPS_COLUMNS, gain, fmt="mat",
                             extra_meta={"emps": scalars, "force_gain_from": source})


# --------------------------------------------------------------------------- tribometer

def _is_tribometer(table: _Table) -> bool:
    plain = sorted(_split_header(n)[0].casefold() for n in table.names)
    return plain == sorted(_TRIBOMETER_HEADERS)


def load_tribometer(path: str | os.PathLike, *, loaded_only: bool = True,
                    load_fraction: float = DEFAULT_LOAD_FRACTION) -> Dataset:
    """Load the reciprocating micro-tribometer record (``data/tribometer/test_data_2.txt``) in SI.

    The file is tab-separated with the header ``Time [s]``, ``Normal [uN]``,
    ``Position [mm]``, ``Friction [uN]``. The rig measures the friction force directly
    and has no motor force, so the returned dataset carries the measured friction in
    both ``force`` and ``friction`` [N], **with the sign flipped**: the file's friction
    column has the sign opposite to the velocity (checked on the data: during sliding
    ``-Friction`` has the sign of d(position)/dt), and the contract convention is friction
    with the sign of velocity. Position is converted from mm to m (kept as recorded, an
    absolute reading near -0.11 m with a 0.24 mm stroke), forces from uN to N.

    Parameters
    ----------
    path : path-like
        The tribometer file (only read).
    loaded_only : bool, default True
        Keep only the part at constant normal load: the samples from the first to the
        last one whose normal load is at least ``load_fraction`` times the plateau load
        (the median of the samples above half the largest load). For the shipped file
        this keeps 7.77-209.81 s at 5.00 N; the ramps 5.8-7.8 s and 209.8-211.8 s and the
        unloaded ends are dropped. ``False`` keeps the whole record.
    load_fraction : float, default 0.99
        Threshold of the loaded part as a fraction of the plateau load, in (0, 1].

    Returns
    -------
    Dataset
        ``time`` [s], ``position`` [m], ``force`` = ``friction`` [N] (sign flipped);
        ``meta`` holds ``format`` = ``"tribometer"``, the original ``columns`` and
        ``units``, ``sign`` (the flip, in words), ``normal_load`` [N] (plateau, mean, min,
        max over the kept samples), ``loaded_only``, ``loaded_window`` [s] and
        ``load_threshold`` [N].

    Raises
    ------
    InputError
        The file is missing, not the tribometer layout (headers found are listed), or
        has bad values (as :func:`load_record`); ``load_fraction`` outside (0, 1].

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = tempfile.TemporaryDirectory()
    >>> f = pathlib.Path(folder.name) / "tribo.txt"
    >>> rows = [f"{0.005 * i}\\t{5e6 if 5 <= i < 35 else 0.0}\\t{-110 + 1e-3 * i}\\t-2.0e6" for i in range(40)]
    >>> _ = f.write_text("Time [s]\\tNormal [uN]\\tPosition [mm]\\tFriction [uN]\\n" + "\\n".join(rows))
    >>> d = load_tribometer(f)
    >>> d.n_samples, float(d.friction[0]), float(d.force[0]), d.meta["loaded_window"]
    (30, 2.0, 2.0, [0.025, 0.17])
    >>> load_tribometer(f, loaded_only=False).n_samples
    40
    >>> folder.cleanup()
    """
    if not isinstance(loaded_only, bool):
        raise InputError(f"loaded_only must be True or False, got {loaded_only!r}")
    try:
        fraction = float(load_fraction)
    except (TypeError, ValueError):
        fraction = math.nan
    if not (0.0 < fraction <= 1.0):
        raise InputError(f"load_fraction must be in (0, 1], got {load_fraction!r}")
    table = _read_table(path)
    if table.kind != "csv" or not _is_tribometer(table):
        raise InputError(f"{table.label}: not the tribometer layout; {table.listing()}; expected headers "
                         f"'Time [s]', 'Normal [uN]', 'Position [mm]', 'Friction [uN]'")
    return _tribometer_dataset(table, loaded_only=loaded_only, load_fraction=fraction)


def _tribometer_dataset(table: _Table, *, loaded_only: bool, load_fraction: float) -> Dataset:
    roles = {_split_header(n)[0].casefold(): i for i, n in enumerate(table.names)}
    values: dict[str, NDArray[np.float64]] = {}
    columns: dict[str, _Column] = {}
    units: dict[str, str] = {}
    dimension_key = {"time": "time", "position": "position", "friction": "friction", "normal": "force"}
    for role, index in roles.items():
        name = table.names[index]
        unit = _split_header(name)[1]
        key = dimension_key[role]
        col = _Column(key, name, index, unit, "header" if unit else "none")
        si, note = _to_si(table, col, _raw_values(table, col, None), None)
        _check_finite(table, col, si)
        values[role], columns[role], units[role] = si, col, note["unit"]
    _check_samples(table.label, values["time"].size)
    _check_time(table, columns["time"], values["time"])
    normal = values["normal"]
    largest = float(np.max(normal))
    if largest <= 0.0:
        raise InputError(f"{table.label}: normal load (header {columns['normal'].name!r}) is never positive; "
                         f"expected a loaded contact")
    plateau = float(np.median(normal[normal >= 0.5 * largest]))
    threshold = load_fraction * plateau
    if loaded_only:
        loaded = np.flatnonzero(normal >= threshold)
        keep = slice(int(loaded[0]), int(loaded[-1]) + 1)
    else:
        keep = slice(0, normal.size)
    time, position = values["time"][keep], values["position"][keep]
    friction = -values["friction"][keep]
    kept_normal = normal[keep]
    _check_samples(f"{table.label} (loaded part)", time.size)
    if np.ptp(position) == 0.0:
        raise InputError(f"{table.label}: position (header {columns['position'].name!r}) is constant; "
                         f"expected a reciprocating pin")
    warnings = []
    if loaded_only and float(np.min(kept_normal)) < threshold:
        warnings.append(f"the normal load dips to {float(np.min(kept_normal)):.4g} N inside the loaded part "
                        f"(threshold {threshold:.4g} N)")
    meta: dict = {
        "format": "tribometer",
        "file": table.path.name,
        "columns": {"time": columns["time"].name, "position": columns["position"].name,
                    "force": columns["friction"].name, "friction": columns["friction"].name,
                    "normal_load": columns["normal"].name},
        "units": units,
        "sign": ("flipped: force = friction = -(file's friction column) so that friction has the sign of "
                 "velocity; the rig measures friction directly, there is no motor force"),
        "normal_load": {"plateau": plateau, "mean": float(np.mean(kept_normal)),
                        "min": float(np.min(kept_normal)), "max": float(np.max(kept_normal)), "unit": "N"},
        "loaded_only": loaded_only,
        "load_fraction": load_fraction,
        "load_threshold": threshold,
        "loaded_window": [float(time[0]), float(time[-1])],
        "comments": list(table.comments),
        "warnings": warnings,
        "delimiter": table.delimiter,
    }
    return Dataset(time=time, position=position, force=friction.copy(), friction=friction,
                   source=str(table.path), meta=meta)


# --------------------------------------------------------------------------- writing


def write_csv(dataset: Dataset, path: str | os.PathLike, comments: Iterable[str] = ()) -> Path:
    """Write ``dataset`` as a contract CSV, atomically, with repr-exact floats.

    Columns in contract order (``time``, ``position``, ``force``, then the optional
    ``velocity``, ``reference``, ``friction`` that are present), SI units, header row
    of contract names, each value written as Python's shortest repr so that
    :func:`load_record` reads back the identical floats.

    Parameters
    ----------
    dataset : Dataset
        The record; all values must be finite.
    path : path-like
        Output file; written to a temporary file and renamed into place.
    comments : iterable of str, optional
        Lines written first as ``# `` comments (a comment with line breaks gives several).

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    InputError
        A NaN or inf in the dataset (the file would not load).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = tempfile.TemporaryDirectory()
    >>> t = np.arange(25) * 0.1
    >>> d = Dataset(time=t, position=t / 3, force=np.full(25, 1.0))
    >>> out = write_csv(d, pathlib.Path(folder.name) / "d.csv", comments=["made by a doctest"])
    >>> out.read_text().splitlines()[:3]
    ['# made by a doctest', 'time,position,force', '0.0,0.0,1.0']
    >>> bool(np.array_equal(load_record(out).position, d.position))
    True
    >>> folder.cleanup()
    """
    if isinstance(comments, str):
        raise TypeError("comments must be a sequence of str (one per line), not a str")
    cols = dataset.columns()
    for name, values in cols.items():
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise InputError(f"{path}: cannot write column {name!r}: sample {int(bad[0]) + 1} is "
                             f"{float(values[int(bad[0])])!r}; expected finite numbers")
    lines: list[str] = []
    for comment in comments:
        parts = str(comment).splitlines() or [""]
        lines.extend(f"# {part}".rstrip() for part in parts)
    lines.append(",".join(cols))
    table = np.column_stack([np.asarray(v, dtype=np.float64) for v in cols.values()]).tolist()
    lines.extend(",".join(map(repr, row)) for row in table)
    text = "\n".join(lines) + "\n"
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8", newline="\n"))
