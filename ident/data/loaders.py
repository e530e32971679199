"""Loading and writing records: the public front over tables, formats and column checks.

Every loader returns a :class:`~ident.data.dataset.Dataset` (or, for
:func:`load_columns`, :class:`~ident.data.dataset.Columns`) in SI units and checks its
input; anything wrong with the input raises :class:`~ident.errors.InputError` with one
line that names the file, the column or row, and what was expected. Suspect but valid
input warns with :class:`~ident.data.records.DataWarning`. Inputs are only ever opened
for reading; nothing is printed (the facts of reading are in ``meta`` and logged on the
``ident.data`` logger).

The pieces: :mod:`ident.data.units` (units and the ``HEADER:UNIT`` notation),
:mod:`ident.data.tables` (text tables: layout, pandas fast path, precise fallback),
:mod:`ident.data.formats` (MAT, EMPS, tribometer, detection) and
:mod:`ident.data.records` (column lookup, conversion, checks, warnings).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ident.data.dataset import COLUMN_UNITS, Columns, Dataset
from ident.data.formats import (
    DEFAULT_LOAD_FRACTION,
    _meta,
    contract_dataset,
    emps_dataset,
    is_emps,
    is_tribometer,
    read_table,
    tribometer_dataset,
)
from ident.data.records import (
    VELOCITY_MISMATCH_FACTOR,
    DataWarning,
    check_force_gain,
    check_mapping,
    check_required,
    contract_columns,
)
from ident.data.tables import MIN_SAMPLES, Table
from ident.data.units import CONTRACT_COLUMNS, REQUIRED_COLUMNS, UNITS, unit_factor
from ident.errors import InputError
from ident.fileio import atomic_write
from ident.units import check_axis

__all__ = [
    "CONTRACT_COLUMNS",
    "DEFAULT_LOAD_FRACTION",
    "MIN_SAMPLES",
    "REQUIRED_COLUMNS",
    "UNITS",
    "VELOCITY_MISMATCH_FACTOR",
    "DataWarning",
    "csv_text",
    "load_columns",
    "load_emps",
    "load_frame",
    "load_record",
    "load_tribometer",
    "unit_factor",
    "write_csv",
]


def load_record(path: str | os.PathLike, columns: Mapping[str, str] | None = None,
                force_gain: float | None = None, axis: str | None = None) -> Dataset:
    """Load a record (contract CSV, MATLAB ``.mat`` or the tribometer file) in SI units.

    The format is chosen by content: a file that starts with a MATLAB header (or ends in
    ``.mat``) is read with :func:`scipy.io.loadmat`, anything else as a text table: one
    header row, comma, tab or semicolon separated (detected, see :mod:`ident.data.tables`;
    with tab or semicolon, decimal commas are detected too), lines starting with ``#``
    are comments and blank lines are skipped. Only the columns used are parsed (pandas'
    C reader, falling back to a precise reader for the messages). A text file whose header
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
        the controller output in volts). Finite and non-zero; a negative gain flips the
        sign of a force recorded with the opposite convention.
    axis : {"linear", "rotary"}, optional
        Axis kind of the record (:mod:`ident.units`). None: rotary when its columns are in
        rotary units (``rad``, ``rad/s``, ``N m``: a mapping's ``HEADER:UNIT`` or a header's
        ``[unit]``), else linear. A rotary axis' angle and speed are not checked for
        plausibility in metres; units of the other kind are refused.

    Returns
    -------
    Dataset
        Columns in SI; ``source`` is the file name. ``meta`` holds ``format`` (``"csv"``,
        ``"mat"``), ``file``, ``columns`` (contract key -> header or variable),
        ``units`` (the file's unit of each column), ``conversion`` (per column: name,
        unit, where the unit came from, factor to SI, force gain), ``force_gain``,
        ``ignored_columns``, ``comments`` (the ``#`` lines, without ``# ``),
        ``warnings`` (also issued as :class:`~ident.data.records.DataWarning`), the facts
        ``samples``, ``duration_s`` [s] and ``sample_rate_hz`` [Hz] and, for text,
        ``delimiter``, ``decimal`` and ``reader`` (``"pandas"`` or ``"python"``). A
        measured ``velocity`` column is kept as measured (``Dataset.velocity_estimate``
        then returns it). :meth:`Dataset.describe` gives the one-line summary.

    Raises
    ------
    InputError
        File missing, unreadable, empty or neither text nor MAT; a missing or unknown
        column; a mapped header that does not exist; an unknown unit; a non-numeric
        cell; NaN or inf; time not strictly increasing; fewer than ``MIN_SAMPLES`` (20)
        samples; a constant position; a position spanning more than 5 m or farther than
        10 m from zero, a velocity above 20 m/s or a force above 1e15 N (units or gain
        suspected); values that overflow with the unit conversion or the force gain; a
        cell longer than the reader's field limit; a MAT variable that is not a vector or
        has the wrong length; a zero or non-finite force gain.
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
    >>> load_record(csv_file, columns=mapping)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: ...run.csv: column 'force' (header 'u [V]') is in V, expected N; give --force-gain G
        (newtons per V; force_gain=G in Python)
    >>> folder.cleanup()
    """
    gain = check_force_gain(force_gain)
    mapping = check_mapping(columns)
    if axis is not None:
        check_axis(axis)
    table = read_table(path)
    known = known_record(table, mapping, gain, axis)
    if known is not None:
        return known
    return contract_dataset(table, mapping, gain, fmt=table.kind, axis=axis)


def known_record(table: Table, mapping: Mapping[str, str], gain: float | None, axis: str | None) -> Dataset | None:
    """The dataset of a recognised record, as :func:`load_record` loads it; None for any other table.

    Without a ``mapping``, a MAT file with the EMPS variables is loaded with
    :func:`load_emps` (``gain`` overriding ``gtau`` [N/V]) and the tribometer's text file
    with :func:`load_tribometer` and its defaults (friction sign flipped, loaded part only).
    ``mapping``, ``gain`` and ``axis`` are checked already (:func:`load_record`'s
    parameters); the readers of records without a force (``ident predict``) share this.

    Raises
    ------
    InputError
        ``axis="rotary"`` on either record (both are of linear axes), a ``gain`` on the
        tribometer record.
    """
    if mapping and gain is None and is_emps(table) and mapping.get("force", "").strip() == "vir":
        # Mapped without a unit, the command would be taken as newtons: a mass 35 times too small.
        gtau = np.asarray(table.variables.get("gtau", np.nan), dtype=float).ravel()
        stored = f"the file's gtau: --force-gain {gtau[0]:.10g}; " if gtau.size == 1 and np.isfinite(gtau[0]) else ""
        raise InputError(f"{table.label}: variable 'vir' (for force) is the EMPS drive's command in V, force = "
                         f"gtau vir; give --force-gain G in N/V ({stored}force_gain=G in Python), or leave out "
                         "--column (the mapping in Python) to read the record as the file describes it")
    if mapping or not (is_emps(table) or is_tribometer(table)):
        return None
    if axis == "rotary":
        raise InputError(f"{table.label}: a record of a linear axis (the {'EMPS' if is_emps(table) else 'tribometer'} "
                         f"record, in m and N), but the 'axis' parameter declares a rotary record")
    if is_emps(table):
        return emps_dataset(table, gain)
    if gain is not None:
        raise InputError(f"{table.label}: the tribometer record measures friction in uN directly; "
                         f"a force gain does not apply")
    return tribometer_dataset(table, loaded_only=True, load_fraction=DEFAULT_LOAD_FRACTION)




class _FrameColumns(Mapping):
    """The columns of a DataFrame (or a mapping of arrays) by their names as text, made arrays when read."""

    def __init__(self, frame: Any, names: dict[str, Any]) -> None:
        self._frame, self._names = frame, names

    def __getitem__(self, name: str) -> np.ndarray:
        value = np.asarray(self._frame[self._names[name]])
        if value.dtype == object:  # a pandas column of a nullable type, or numbers as Python objects
            try:
                value = value.astype(float)
            except (TypeError, ValueError):
                pass  # left as it is: refused as "not numeric", naming the column
        return value

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def load_frame(frame: Any, columns: Mapping[str, str] | None = None, force_gain: float | None = None,
               axis: str | None = None, source: str = "DataFrame") -> Dataset:
    """A record from a pandas DataFrame (or a mapping of 1-D arrays) in memory, read and checked as a file is.

    The columns are looked up, converted to SI and checked exactly as :func:`load_record`
    does with a file's: a column is found by its contract name (case-insensitive, a unit
    in its name as ``position [mm]`` honoured) or by the ``columns`` mapping
    (``HEADER:UNIT``); then finite values, time strictly increasing, at least 20 samples,
    units plausible for SI, and the same warnings (time in ms, a non-uniform grid).
    Messages name the column and the index (0-based) of the first bad sample.

    Parameters
    ----------
    frame : pandas.DataFrame or mapping of str to array_like
        The table; only the columns used are read.
    columns, force_gain, axis :
        As in :func:`load_record`.
    source : str
        How the record and the messages name the table.

    Returns
    -------
    Dataset
        ``source`` as given; ``meta`` as :func:`load_record`'s (``format`` ``"frame"``).

    Raises
    ------
    InputError
        As :func:`load_record`; also a ``frame`` that is neither a DataFrame nor a mapping.

    Examples
    --------
    >>> import pandas as pd
    >>> t = np.arange(100) * 1e-3
    >>> df = pd.DataFrame({"time": t, "position (mm)": 5.0 * t, "force": np.full(100, 2.0)})
    >>> d = load_frame(df)
    >>> float(d.position[10]), d.meta["units"]["position"]
    (5e-05, 'mm')
    >>> df.loc[40, "force"] = np.nan
    >>> load_frame(df)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: DataFrame: index 40 (sample 41), column 'force' is NaN; expected finite numbers
    """
    gain = check_force_gain(force_gain)
    mapping = check_mapping(columns)
    if axis is not None:
        check_axis(axis)
    if not isinstance(source, str):
        raise InputError(f"The 'source' parameter must be a str. Got {source!r} instead.")
    keys = getattr(frame, "columns", None)
    if keys is None and isinstance(frame, Mapping):
        keys = list(frame.keys())
    if keys is None or isinstance(frame, (str, bytes, os.PathLike)):
        raise InputError(f"The 'frame' parameter must be a pandas DataFrame or a mapping of column names to arrays; "
                         f"got {type(frame).__name__} (for a file use load_record)")
    names = {str(key): key for key in keys}
    table = Table(path=Path(source), kind="frame", names=tuple(names), variables=_FrameColumns(frame, names),
                  name=source)
    return contract_dataset(table, mapping, gain, fmt="frame", axis=axis)


def load_columns(path: str | os.PathLike, required: Sequence[str] = ("time", "position"),
                 columns: Mapping[str, str] | None = None, force_gain: float | None = None) -> Columns:
    """Load only some contract columns of a CSV or MAT file (e.g. a position reference), in SI.

    The columns are looked up, converted and checked exactly as by :func:`load_record`
    (time strictly increasing, finite values, units, plausibility, the time-grid
    warnings), but only ``required`` and the keys of ``columns`` are read: a reference
    file with ``time`` and ``position`` needs no force column.

    Parameters
    ----------
    path : path-like
        The file. Only read, never modified.
    required : sequence of str, default ("time", "position")
        Contract columns that must be present; must include ``time`` and ``position``.
    columns : mapping of str to str, optional
        As in :func:`load_record`; a mapped key is read too.
    force_gain : float, optional
        As in :func:`load_record` (applies when ``force`` is read).

    Returns
    -------
    Columns
        ``values`` by contract key; ``meta`` as :func:`load_record`'s (``format``,
        ``columns``, ``units``, ``conversion``, ``warnings``, ``samples``,
        ``duration_s``, ``sample_rate_hz``, for text ``delimiter``, ``decimal``, ``reader``).

    Raises
    ------
    InputError
        As :func:`load_record`, and a ``required`` that is not a list of distinct
        contract columns with ``time`` and ``position``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = tempfile.TemporaryDirectory()
    >>> ref = pathlib.Path(folder.name) / "ref.csv"
    >>> _ = ref.write_text("time,position [mm]\\n" + "\\n".join(f"{0.01 * i},{i}" for i in range(30)))
    >>> c = load_columns(ref)
    >>> sorted(c.values), float(c.position[3]), c.describe()
    (['position', 'time'], 0.003, '30 samples, 0.3 s at 100 Hz')
    >>> folder.cleanup()
    """
    keys = check_required(required)
    gain = check_force_gain(force_gain)
    mapping = check_mapping(columns)
    table = read_table(path)
    resolved, values, notes, messages = contract_columns(table, mapping, gain, keys, ())
    meta = _meta(table, resolved, notes, gain, table.kind, messages, values["time"], None)
    return Columns(values=values, source=str(table.path), meta=meta)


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
    gain = check_force_gain(force_gain)
    table = read_table(path)
    if table.kind != "mat":
        raise InputError(f"{table.label}: not a MATLAB .mat file, expected an EMPS record (DATA_EMPS.mat)")
    return emps_dataset(table, gain)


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
    table = read_table(path)
    if not is_tribometer(table):
        raise InputError(f"{table.label}: not the tribometer layout; {table.listing()}; expected headers "
                         f"'Time [s]', 'Normal [uN]', 'Position [mm]', 'Friction [uN]'")
    return tribometer_dataset(table, loaded_only=loaded_only, load_fraction=fraction)


def write_csv(dataset: Dataset, path: str | os.PathLike, comments: Iterable[str] = ()) -> Path:
    """Write ``dataset`` as a contract CSV, atomically, with repr-exact floats.

    Columns in contract order (``time``, ``position``, ``force``, then the optional
    ``velocity``, ``reference``, ``friction`` that are present), SI units, header row
    of contract names (with their units, ``position [rad]``, for a rotary axis' record),
    each value written as Python's shortest repr so that
    :func:`load_record` reads back the identical floats.

    Parameters
    ----------
    dataset : Dataset
        The record (its values are finite: a Dataset refuses NaN and inf).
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
        An output path that cannot be written (see :func:`ident.fileio.atomic_write`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = tempfile.TemporaryDirectory()
    >>> t = np.arange(25) * 1e-3
    >>> d = Dataset(time=t, position=t / 3, force=np.full(25, 1.0))
    >>> out = write_csv(d, pathlib.Path(folder.name) / "d.csv", comments=["made by a doctest"])
    >>> out.read_text().splitlines()[:3]
    ['# made by a doctest', 'time,position,force', '0.0,0.0,1.0']
    >>> bool(np.array_equal(load_record(out).position, d.position))
    True
    >>> folder.cleanup()
    """
    text = csv_text(dataset, comments)

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8", newline="\n")

    return atomic_write(path, write)


def csv_text(dataset: Dataset, comments: Iterable[str] = ()) -> str:
    """The text of :func:`write_csv`'s file (comments, header, repr-exact rows).

    Examples
    --------
    >>> d = Dataset(time=np.array([0.0, 1e-3]), position=np.array([0.0, 1e-6]), force=np.array([1.0, 2.0]))
    >>> csv_text(d, ["a record"]).splitlines()
    ['# a record', 'time,position,force', '0.0,0.0,1.0', '0.001,1e-06,2.0']
    """
    if isinstance(comments, str):
        raise TypeError("comments must be a sequence of str (one per line), not a str")
    cols = dataset.columns()  # finite: a Dataset refuses NaN and inf when it is made
    lines: list[str] = []
    for comment in comments:
        parts = str(comment).splitlines() or [""]
        lines.extend(f"# {part}".rstrip() for part in parts)
    if dataset.axis == "linear":
        lines.append(",".join(cols))
    else:  # the units in the header: the file loads back as the record of that axis kind
        from ident.units import render_unit

        lines.append(",".join(f"{name} [{render_unit(COLUMN_UNITS[name], dataset.axis)}]" for name in cols))
    table = np.column_stack([np.asarray(v, dtype=np.float64) for v in cols.values()]).tolist()
    lines.extend(",".join(map(repr, row)) for row in table)
    return "\n".join(lines) + "\n"

