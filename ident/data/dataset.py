"""The :class:`Dataset`: one measured or generated record in SI units."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ident.data.preprocess import Preprocessing
from ident.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

OPTIONAL_COLUMNS = ("velocity", "reference", "friction")
COLUMN_UNITS = {"time": "s", "position": "m", "force": "N", "velocity": "m/s", "reference": "m", "friction": "N"}


def derivatives(
    t: NDArray[np.float64], x: NDArray[np.float64], cutoff_hz: float | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Velocity and acceleration of ``x(t)`` by zero-phase low-pass filtering and central differences.

    The default :class:`~ident.data.preprocess.Preprocessing` with the given cut-off.

    Parameters
    ----------
    t : ndarray
        Time [s], increasing, about uniformly sampled.
    x : ndarray
        Position [m].
    cutoff_hz : float, optional
        Cut-off of the 4th-order Butterworth filter run forwards and backwards
        (``filtfilt``, no phase lag), below the Nyquist frequency. Default: a tenth of
        the sampling rate, the usual choice of IDIM-LS for a 1 kHz drive record (100 Hz).

    Returns
    -------
    velocity, acceleration : ndarray
        [m/s] and [m/s^2], same length as ``t``.

    Raises
    ------
    InputError
        A cut-off at or above the Nyquist frequency.

    Examples
    --------
    >>> t = np.arange(0, 2, 1e-3)
    >>> v, a = derivatives(t, 0.01 * np.sin(2 * np.pi * t))
    >>> bool(abs(v[1000] - 0.02 * np.pi) < 1e-4), bool(abs(a[1250] + 0.04 * np.pi**2) < 1e-3)
    (True, True)
    """
    out = Preprocessing(cutoff_hz=cutoff_hz).apply(t, x)
    return out.velocity, out.acceleration


@dataclass(frozen=True)
class Dataset:
    """A record of an axis: time, position, motor force and optional columns, in SI.

    Every column must be finite and ``time`` strictly increasing: a NaN, an inf or time
    that repeats or goes backwards is refused when the dataset is made, in the words the
    file readers use (:func:`ident.data.load_record`). :meth:`check` runs the readers'
    remaining checks (enough samples, a moving axis, units plausible for SI) and the fits
    run it on their record; :meth:`from_frame` makes a checked dataset of a pandas
    DataFrame the way :func:`ident.data.load_record` reads a file.

    Parameters
    ----------
    time : ndarray
        Time [s], strictly increasing.
    position : ndarray
        Measured position [m].
    force : ndarray
        Motor force on the axis [N].
    velocity : ndarray, optional
        Measured velocity [m/s]; estimated from position when absent.
    reference : ndarray, optional
        Position reference of the closed loop [m].
    friction : ndarray, optional
        Ground-truth friction [N] (generated data only).
    source : str
        Where the record comes from (file name or generator).
    meta : dict
        Free-form notes (generator settings, units of the original file).
    axis : {"linear", "rotary"}
        Axis kind (:mod:`ident.units`): a rotary axis' columns are in rad, rad/s and N m
        in the places of m, m/s and N.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 1001)
    >>> d = Dataset(time=t, position=1e-3 * t, force=np.full_like(t, 20.0))
    >>> d.n_samples, round(d.sample_time, 6), round(float(d.velocity_estimate()[500]), 6)
    (1001, 0.001, 0.001)
    >>> Dataset(time=t, position=1e-3 * t, force=np.where(t > 0.5, np.nan, 20.0))
    Traceback (most recent call last):
    ...
    ident.errors.InputError: Dataset: index 501 (sample 502), column 'force' is NaN (500 non-finite values in all); \
expected finite numbers
    """

    time: NDArray[np.float64]
    position: NDArray[np.float64]
    force: NDArray[np.float64]
    velocity: NDArray[np.float64] | None = None
    reference: NDArray[np.float64] | None = None
    friction: NDArray[np.float64] | None = None
    source: str = ""
    meta: dict = field(default_factory=dict)
    axis: str = "linear"

    def __post_init__(self) -> None:
        from ident.data.records import check_arrays
        from ident.units import check_axis

        check_axis(self.axis)
        if not isinstance(self.source, str):
            raise InputError(f"The 'source' parameter must be a str (where the record comes from). "
                             f"Got {self.source!r} instead.")
        columns: dict[str, NDArray[np.float64]] = {}
        for name in ("time", "position", "force", *OPTIONAL_COLUMNS):
            value = getattr(self, name)
            if value is None:
                continue
            got = type(value).__name__
            try:
                raw = np.asarray(value)
                if raw.dtype.kind in "bc":  # a complex or boolean column is no measurement: not cast silently
                    got += f" of dtype {raw.dtype}"
                    raise TypeError
                # A read-only view: the caller's own array stays writable.
                array = np.asarray(raw, dtype=float).view()
            except (TypeError, ValueError):
                raise InputError(f"{self.source or 'Dataset'}: column {name!r} must be a 1-D array of real numbers "
                                 f"[{COLUMN_UNITS[name]}]; got {got}") from None
            n = len(columns["time"]) if columns else array.size
            if array.shape != (n,):
                raise InputError(f"{self.source or 'Dataset'}: column {name!r} has shape {array.shape}, expected "
                                 f"({n},) (1-D, the length of time)")
            columns[name] = array
        check_arrays(self.source or "Dataset", columns)
        for name, array in columns.items():
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @classmethod
    def from_frame(cls, frame: Any, columns: Mapping[str, str] | None = None, force_gain: float | None = None,
                   axis: str | None = None, source: str = "DataFrame") -> Dataset:
        """A checked dataset of a pandas DataFrame (or a mapping of 1-D arrays), read as a file is.

        The same path as :func:`ident.data.load_record`: columns by contract name
        (case-insensitive, a ``[unit]`` in the name honoured) or by ``columns``
        (``HEADER:UNIT``), converted to SI, and every check of a file (finite values, time
        strictly increasing, at least 20 samples, units plausible for SI) naming the column
        and the index. See :func:`ident.data.load_frame`.

        Examples
        --------
        >>> import pandas as pd
        >>> t = np.arange(100) * 1e-3
        >>> df = pd.DataFrame({"t": t, "x [mm]": 5.0 * t, "u": np.full(100, 2.0)})
        >>> d = Dataset.from_frame(df, columns={"time": "t", "position": "x [mm]", "force": "u"})
        >>> float(d.position[10]), d.source
        (5e-05, 'DataFrame')
        """
        from ident.data.loaders import load_frame

        return load_frame(frame, columns=columns, force_gain=force_gain, axis=axis, source=source)

    def check(self) -> Dataset:
        """The dataset itself after the file readers' remaining checks; InputError naming the column otherwise.

        Besides what every dataset passes when it is made (finite values, time strictly
        increasing): at least 20 samples, a position that is not constant, and, on a
        linear axis, a position within 5 m span and 10 m of zero, a velocity below 20 m/s
        and a force below 1e15 N, the limits :func:`ident.data.load_record` puts on a file
        in SI (a column in millimetres given as metres is refused). The fits run it on
        their record.

        Examples
        --------
        >>> t = np.arange(0.0, 10.0, 1e-3)
        >>> Dataset(time=t, position=0.01 * t, force=np.full_like(t, 20.0)).check().n_samples
        10000
        >>> Dataset(time=t, position=10.0 * t, force=np.full_like(t, 20.0)).check()  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ident.errors.InputError: Dataset: column 'position' spans 99.99 m, implausible ... (divide by 1000)
        """
        from ident.data.records import check_record, milliseconds_warning, warn

        check_record(self.source or "Dataset", self.columns(), self.axis)
        found = milliseconds_warning("time", self.sample_time, "divide it by 1000")
        if found and not self.meta.get("warnings"):
            # A file's reader warns of this (the dataset's meta holds its warnings); one made in memory here.
            warn(self.source or "Dataset", [found])
        return self

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return len(self.time)

    @property
    def sample_time(self) -> float:
        """Median sample interval [s]."""
        return float(np.median(np.diff(self.time)))

    @property
    def duration(self) -> float:
        """Length of the record [s]."""
        return float(self.time[-1] - self.time[0])

    @property
    def sample_rate(self) -> float:
        """Sampling rate [Hz], the inverse of the median sample interval."""
        return 1.0 / self.sample_time

    def describe(self) -> str:
        """One line: samples, the time they cover [s] and the sampling rate [Hz] (see :func:`describe_time`).

        Examples
        --------
        >>> t = np.arange(12000) * 1e-3
        >>> Dataset(time=t, position=t, force=t).describe()
        '12000 samples, 12.0 s at 1000 Hz'
        >>> Dataset(time=t, position=t, force=t, axis="rotary").describe()
        '12000 samples, 12.0 s at 1000 Hz, rotary axis (rad, N m)'
        """
        text = describe_time(self.time)
        if self.axis != "linear":
            from ident.units import unit_system

            units = unit_system(self.axis)
            text += f", {self.axis} axis ({units.position}, {units.force})"
        return text

    def velocity_estimate(self, cutoff_hz: float | None = None) -> NDArray[np.float64]:
        """Measured velocity if present, else the zero-phase estimate from position [m/s]."""
        if self.velocity is not None:
            return self.velocity
        return derivatives(self.time, self.position, cutoff_hz)[0]

    def acceleration_estimate(self, cutoff_hz: float | None = None) -> NDArray[np.float64]:
        """Zero-phase estimate of the acceleration [m/s^2] (from velocity when measured)."""
        if self.velocity is not None:
            return derivatives(self.time, np.cumsum(np.r_[0.0, np.diff(self.time)] * self.velocity), cutoff_hz)[1]
        return derivatives(self.time, self.position, cutoff_hz)[1]

    def columns(self) -> dict[str, NDArray[np.float64]]:
        """The columns that are present, contract names as keys."""
        out = {"time": self.time, "position": self.position, "force": self.force}
        out.update({name: getattr(self, name) for name in OPTIONAL_COLUMNS if getattr(self, name) is not None})
        return out

    def to_pandas(self) -> pd.DataFrame:
        """The columns as a DataFrame (contract names, SI units)."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def window(self, t_start: float, t_stop: float) -> Dataset:
        """The samples with ``t_start <= time <= t_stop``."""
        keep = (self.time >= t_start) & (self.time <= t_stop)
        cols: dict[str, Any] = {name: (None if getattr(self, name) is None else getattr(self, name)[keep])
                for name in ("time", "position", "force", *OPTIONAL_COLUMNS)}
        return replace(self, **cols)


def require_dataset(record: object, caller: str, parameter: str = "dataset") -> Dataset:
    """``record`` when it is a :class:`Dataset`; else InputError saying how to make one.

    Parameters
    ----------
    record : object
        What the caller was given.
    caller : str
        The function, for the message (``"fit_static"``).
    parameter : str
        Its parameter's name.

    Examples
    --------
    >>> require_dataset("run.csv", "fit_static")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: fit_static: the 'dataset' parameter must be a Dataset (load_record(path) reads a file,
        Dataset.from_frame(df) a pandas DataFrame); got str 'run.csv'
    """
    if not isinstance(record, Dataset):
        shown = f" {record!r}" if isinstance(record, (str, os.PathLike)) else ""
        raise InputError(f"{caller}: the {parameter!r} parameter must be a Dataset (load_record(path) reads a file, "
                         f"Dataset.from_frame(df) a pandas DataFrame); got {type(record).__name__}{shown}")
    return record


def describe_time(time: NDArray[np.float64]) -> str:
    """One line for a time column: samples, the time they cover [s], the sampling rate [Hz].

    The time covered is the number of samples times the median step (each sample stands
    for one interval): the span from first to last sample plus one step.

    Examples
    --------
    >>> describe_time(np.arange(500) * 2e-3)
    '500 samples, 1.0 s at 500 Hz'
    """
    step = float(np.median(np.diff(time)))
    covered = float(time[-1] - time[0]) + step
    return f"{len(time)} samples, {_figure(covered, 4)} s at {1.0 / step:.5g} Hz"


#: A step of at least this many median steps holds missing samples (a gap of the time grid).
GAP_STEP = 1.5


def time_gaps(time: NDArray[np.float64]) -> list[tuple[int, float, int]]:
    """The gaps of a time grid: where samples are missing at the median step.

    A step of at least :data:`GAP_STEP` (1.5) median steps is a gap of
    ``round(step / median) - 1`` missing samples (jitter of a few per cent is not a gap).

    Parameters
    ----------
    time : ndarray
        Strictly increasing time [s].

    Returns
    -------
    list of (int, float, int)
        For each gap in time order: the index of the sample before it (0-based), that
        sample's time [s], and the number of samples missing [-].

    Examples
    --------
    >>> t = np.delete(np.arange(1000.0), [10, 500, 501, 502]) / 1000
    >>> time_gaps(t)
    [(9, 0.009, 1), (498, 0.499, 3)]
    >>> time_gaps(np.arange(100) * 1e-3)
    []
    """
    t = np.asarray(time, dtype=float)
    if t.size < 3:
        return []
    steps = np.diff(t)
    step = float(np.median(steps))
    at = np.flatnonzero(steps >= GAP_STEP * step)
    return [(int(i), float(t[i]), max(int(round(float(steps[i]) / step)) - 1, 1)) for i in at]


def describe_gaps(gaps: list[tuple[int, float, int]], shown: int = 3) -> str:
    """Where the gaps of :func:`time_gaps` are, in one phrase (``in 2 gaps (...)``).

    The ``shown`` largest are named by the 1-based number of the sample before them (the
    data row, header lines apart), its time and the samples missing after it.

    Examples
    --------
    >>> describe_gaps([(9, 0.009, 1), (498, 0.499, 3)])
    'in 2 gaps (3 after sample 499 at t = 0.499 s, 1 after sample 10 at t = 0.009 s)'
    >>> describe_gaps([(i, i * 1e-3, 1) for i in range(5)], shown=2)
    'in 5 gaps (1 after sample 1 at t = 0 s, 1 after sample 2 at t = 0.001 s, and 3 more)'
    """
    largest = sorted(gaps, key=lambda g: (-g[2], g[0]))[:shown]
    named = [f"{m} after sample {i + 1} at t = {t:.6g} s" for i, t, m in largest]
    if len(gaps) > shown:
        named.append(f"and {len(gaps) - shown} more")
    return f"in {len(gaps)} gap{'s' if len(gaps) != 1 else ''} ({', '.join(named)})"


@dataclass(frozen=True)
class Columns:
    """Some contract columns of a file in SI, e.g. a position reference (time and position only).

    Parameters
    ----------
    values : mapping of str to ndarray
        Contract column -> values in SI (``time`` [s] and ``position`` [m] always).
    source : str
        The file.
    meta : dict
        As :attr:`Dataset.meta`.

    Examples
    --------
    >>> t = np.arange(100) * 1e-3
    >>> c = Columns(values={"time": t, "position": 1e-3 * t})
    >>> c.describe(), float(c["position"][10])
    ('100 samples, 0.1 s at 1000 Hz', 1e-05)
    """

    values: dict[str, NDArray[np.float64]]
    source: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ("time", "position"):
            if key not in self.values:
                raise InputError(f"column {key!r} is missing; Columns always hold time and position")
        n = len(self.values["time"])
        frozen: dict[str, NDArray[np.float64]] = {}
        for name, value in self.values.items():
            array = np.asarray(value, dtype=float).view()  # read-only below; the caller's array stays writable
            if array.shape != (n,):
                raise InputError(f"column {name!r} has shape {array.shape}, expected ({n},)")
            frozen[name] = array
        from ident.data.records import check_arrays

        check_arrays(self.source or "Columns", frozen)
        for array in frozen.values():
            array.setflags(write=False)
        object.__setattr__(self, "values", frozen)

    def __getitem__(self, key: str) -> NDArray[np.float64]:
        return self.values[key]

    @property
    def time(self) -> NDArray[np.float64]:
        """Time [s]."""
        return self.values["time"]

    @property
    def position(self) -> NDArray[np.float64]:
        """Position [m]."""
        return self.values["position"]

    def describe(self) -> str:
        """One line: samples, the time they cover [s] and the sampling rate [Hz]."""
        return describe_time(self.time)


def _figure(value: float, digits: int) -> str:
    """``value`` to ``digits`` significant digits; whole numbers below 1000 keep one decimal (``12.0``)."""
    text = f"{value:.{digits}g}"
    if abs(value) < 1e3 and "e" not in text and "." not in text:
        text += ".0"
    return text
