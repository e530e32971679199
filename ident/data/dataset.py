"""The :class:`Dataset`: one measured or generated record in SI units."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ident.data.preprocess import Preprocessing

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
        from ident.units import check_axis

        check_axis(self.axis)
        n = len(self.time)
        for name in ("time", "position", "force", *OPTIONAL_COLUMNS):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.asarray(value, dtype=float)
            if array.shape != (n,):
                raise ValueError(f"column '{name}' has shape {array.shape}, expected ({n},)")
            array.setflags(write=False)
            object.__setattr__(self, name, array)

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
                raise ValueError(f"column {key!r} is missing; Columns always hold time and position")
        n = len(self.values["time"])
        frozen: dict[str, NDArray[np.float64]] = {}
        for name, value in self.values.items():
            array = np.asarray(value, dtype=float)
            if array.shape != (n,):
                raise ValueError(f"column {name!r} has shape {array.shape}, expected ({n},)")
            array.setflags(write=False)
            frozen[name] = array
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
