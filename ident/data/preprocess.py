"""Filtering and differentiation of a record, as one value: :class:`Preprocessing`.

A record's position is low-pass filtered with a zero-phase Butterworth filter (run
forwards and backwards, :func:`ident.data.filters.filtfilt`) and differentiated twice by central
differences (``numpy.gradient`` on the time stamps). Optionally the force is filtered
the same way, a border is dropped at each end (edge effects of the filter), and the
columns are decimated (:func:`ident.data.filters.decimate`, IIR, zero phase) for a regression at a
lower rate. Every fit that differentiates a record describes how with one
:class:`Preprocessing`; its :meth:`Preprocessing.to_dict` (or the resolved figures of
:meth:`Preprocessed.to_dict`) goes into the fit's result.

The settings the workbench uses:

=============================== ============================================================
use                             settings
=============================== ============================================================
velocity / acceleration         ``Preprocessing()``: 4th order, cut-off ``fs / 10``,
estimates of a record           ``padlen=150``, no border, no decimation
friction of a pre-sliding       ``Preprocessing(cutoff_hz=fc, filter_force=True)``: as
record (GMS fit)                above, the force filtered too with ``force_padlen=30``
inverse dynamics (IDIM-LS)      ``Preprocessing(cutoff_hz=fc, padlen=None, border=None,
                                decimation=None)``: scipy's default pad, ``5 fs / fc``
                                samples dropped each end, decimation ``round(fs / fc)``
=============================== ============================================================
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.filters import butter_lowpass_sos, decimate, filtfilt
from ident.errors import InputError

__all__ = ["METHODS", "Preprocessed", "Preprocessing"]

#: Filter methods: ``"butterworth"`` (zero-phase Butterworth low-pass) or ``"none"`` (raw position).
METHODS: tuple[str, ...] = ("butterworth", "none")

#: Records of at most this many samples are differentiated without filtering: the
#: filter's start and end transients would cover the whole record.
MIN_FILTER_SAMPLES = 27


@dataclass(frozen=True)
class Preprocessed:
    """Filtered position, its derivatives and the resolved settings that produced them.

    Parameters
    ----------
    time : ndarray
        Time [s] of the kept samples.
    position : ndarray
        Filtered position [m] (the raw position when nothing was filtered).
    velocity : ndarray
        Velocity [m/s], central differences of ``position``.
    acceleration : ndarray
        Acceleration [m/s^2], central differences of ``velocity``.
    force : ndarray or None
        Force [N] of the kept samples, filtered when the settings say so.
    sample_rate_hz : float
        Sampling rate [Hz] of the input (from the median time step).
    cutoff_hz : float or None
        Cut-off used [Hz]; None when nothing was filtered.
    order : int
        Filter order.
    border : int
        Samples dropped at each end.
    decimation : int
        Decimation factor :meth:`decimated` applies (1: at the final rate).
    """

    time: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    force: NDArray[np.float64] | None
    sample_rate_hz: float
    cutoff_hz: float | None
    order: int
    border: int
    decimation: int

    def decimated(self) -> Preprocessed:
        """The columns decimated by :attr:`decimation` (IIR, zero phase; time taken every q-th sample).

        The result's ``sample_rate_hz`` is divided by the factor and its ``decimation`` is 1.

        Examples
        --------
        >>> t = np.arange(0.0, 2.0, 1e-3)
        >>> p = Preprocessing(cutoff_hz=100.0, padlen=None, border=None, decimation=None)
        >>> d = p.apply(t, 0.01 * np.sin(2 * np.pi * t)).decimated()
        >>> len(d.time), round(d.sample_rate_hz, 6), d.decimation
        (190, 100.0, 1)
        """
        q = self.decimation
        if q <= 1:
            return self
        def dec(values: NDArray[np.float64]) -> NDArray[np.float64]:
            return decimate(values, q)

        return Preprocessed(
            time=self.time[::q], position=dec(self.position), velocity=dec(self.velocity),
            acceleration=dec(self.acceleration), force=None if self.force is None else dec(self.force),
            sample_rate_hz=self.sample_rate_hz / q, cutoff_hz=self.cutoff_hz, order=self.order,
            border=self.border, decimation=1)

    def to_dict(self) -> dict[str, Any]:
        """The resolved settings (no arrays), for a result file.

        Examples
        --------
        >>> t = np.arange(0.0, 1.0, 1e-3)
        >>> round(Preprocessing().apply(t, t**2).to_dict()["cutoff_hz"], 6)
        100.0
        """
        return {"sample_rate_hz": self.sample_rate_hz, "cutoff_hz": self.cutoff_hz, "order": self.order,
                "border": self.border, "decimation": self.decimation, "samples": int(self.time.size)}


@dataclass(frozen=True)
class Preprocessing:
    """How a record is filtered and differentiated (see the module table for the settings in use).

    Parameters
    ----------
    cutoff_hz : float, optional
        Cut-off of the low-pass filter [Hz], below the Nyquist frequency of the record.
        Default: ``cutoff_ratio`` times the sampling rate.
    order : int, default 4
        Order of the Butterworth filter (the response is squared by running it both ways).
    method : {"butterworth", "none"}, default "butterworth"
        ``"none"`` differentiates the raw position (and leaves the force raw).
    cutoff_ratio : float, default 0.1
        Cut-off as a fraction of the sampling rate when ``cutoff_hz`` is None, in (0, 0.5).
    padlen : int or None, default 150
        Pad length of ``filtfilt`` on the position (capped at the record length minus
        one); None: scipy's default ``3 * (order + 1)``.
    filter_force : bool, default False
        Filter the force with the same filter.
    force_padlen : int or None, default 30
        Pad length of ``filtfilt`` on the force (capped as above); None: scipy's default.
    border : int or None, default 0
        Samples dropped at each end after differentiation; None: ``round(5 fs / cutoff)``.
    decimation : int or None, default 1
        Factor used by :meth:`Preprocessed.decimated`; None: ``max(1, round(fs / cutoff))``.

    Raises
    ------
    InputError
        A setting outside its range (checked here; the cut-off against the record's
        Nyquist frequency in :meth:`apply`).

    Examples
    --------
    >>> t = np.arange(0, 2, 1e-3)
    >>> p = Preprocessing().apply(t, 0.01 * np.sin(2 * np.pi * t))
    >>> bool(abs(p.velocity[1000] - 0.02 * np.pi) < 1e-4), round(p.cutoff_hz, 6)
    (True, 100.0)
    >>> Preprocessing(order=0)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'order' parameter must be an int in [1, 10]. Got 0 instead.
    """

    cutoff_hz: float | None = None
    order: int = 4
    method: str = "butterworth"
    cutoff_ratio: float = 0.1
    padlen: int | None = 150
    filter_force: bool = False
    force_padlen: int | None = 30
    border: int | None = 0
    decimation: int | None = 1

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"The 'method' parameter must be one of {', '.join(map(repr, METHODS))}. "
                             f"Got {self.method!r} instead.")
        if isinstance(self.order, bool) or not isinstance(self.order, int) or not 1 <= self.order <= 10:
            raise InputError(f"The 'order' parameter must be an int in [1, 10]. Got {self.order!r} instead.")
        if self.cutoff_hz is not None:
            if not _is_real(self.cutoff_hz) or not (math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
                raise InputError(f"The 'cutoff_hz' parameter must be a positive finite frequency in Hz or None. "
                                 f"Got {self.cutoff_hz!r} instead.")
            object.__setattr__(self, "cutoff_hz", float(self.cutoff_hz))
        if not _is_real(self.cutoff_ratio) or not 0.0 < self.cutoff_ratio < 0.5:
            raise InputError(f"The 'cutoff_ratio' parameter must be a float in (0, 0.5). "
                             f"Got {self.cutoff_ratio!r} instead.")
        for name in ("padlen", "force_padlen", "border"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 0):
                raise InputError(f"The {name!r} parameter must be an int >= 0 or None. Got {value!r} instead.")
        if self.decimation is not None and (isinstance(self.decimation, bool) or not isinstance(self.decimation, int)
                                            or self.decimation < 1):
            raise InputError(f"The 'decimation' parameter must be an int >= 1 or None. "
                             f"Got {self.decimation!r} instead.")
        if not isinstance(self.filter_force, bool):
            raise InputError(f"The 'filter_force' parameter must be True or False. Got {self.filter_force!r} instead.")

    def resolved_cutoff(self, sample_rate_hz: float) -> float:
        """The cut-off [Hz] for a record sampled at ``sample_rate_hz``, checked against Nyquist.

        Examples
        --------
        >>> Preprocessing().resolved_cutoff(1000.0), Preprocessing(cutoff_ratio=0.05).resolved_cutoff(1000.0)
        (100.0, 50.0)
        """
        fc = self.cutoff_ratio * sample_rate_hz if self.cutoff_hz is None else self.cutoff_hz
        if not 0.0 < fc / (0.5 * sample_rate_hz) < 1.0:  # positive after normalising (5e-324 Hz is not)
            raise InputError(f"The 'cutoff_hz' parameter must be in (0, {0.5 * sample_rate_hz:g}) Hz (the Nyquist "
                             f"frequency of the record). Got {fc!r} instead.")
        return float(fc)

    def resolved(self, sample_rate_hz: float) -> Preprocessing:
        """These settings with the cut-off, border and decimation made concrete for ``sample_rate_hz``.

        Use it to check a record's length before the work, or to record the settings used.

        Examples
        --------
        >>> p = Preprocessing(padlen=None, border=None, decimation=None).resolved(1000.0)
        >>> p.cutoff_hz, p.border, p.decimation
        (100.0, 50, 10)
        """
        fc = self.resolved_cutoff(sample_rate_hz) if self.method == "butterworth" else None
        reference = fc if fc is not None else self.cutoff_ratio * sample_rate_hz
        border = round(5.0 * sample_rate_hz / reference) if self.border is None else self.border
        q = max(1, round(sample_rate_hz / reference)) if self.decimation is None else self.decimation
        return replace(self, cutoff_hz=fc if fc is not None else self.cutoff_hz, border=border, decimation=q)

    def apply(self, time: ArrayLike, position: ArrayLike, force: ArrayLike | None = None) -> Preprocessed:
        """Filter ``position`` (and ``force``), differentiate, drop the border.

        Parameters
        ----------
        time : array_like
            Time [s], increasing, about uniformly sampled (at least 3 samples).
        position : array_like
            Position [m], same length.
        force : array_like, optional
            Force [N], same length; filtered when ``filter_force``, else only trimmed.

        Returns
        -------
        Preprocessed
            Full-rate columns after the border; :meth:`Preprocessed.decimated` gives the
            decimated ones.

        Raises
        ------
        InputError
            Arrays of different lengths or fewer than 3 samples, a cut-off at or above the
            Nyquist frequency, or a border that leaves no samples.
        """
        t = np.asarray(time, dtype=np.float64)
        x = np.asarray(position, dtype=np.float64)
        f = None if force is None else np.asarray(force, dtype=np.float64)
        n = t.size
        if t.ndim != 1 or x.shape != t.shape or (f is not None and f.shape != t.shape):
            raise InputError(f"The 'time', 'position' and 'force' arrays must be 1-D of one length. Got shapes "
                             f"{t.shape}, {x.shape}{'' if f is None else ', ' + str(f.shape)} instead.")
        if n < 3:
            raise InputError(f"The 'time' array must hold at least 3 samples. Got {n} instead.")
        fs = 1.0 / float(np.median(np.diff(t)))
        plan = self.resolved(fs)
        fc = plan.cutoff_hz if self.method == "butterworth" else None
        nb, q = int(plan.border or 0), int(plan.decimation or 1)
        if n - 2 * nb < 1:
            raise InputError(f"The 'border' parameter leaves no samples: {nb} dropped at each end of {n}.")
        xf, ff = x, f
        if fc is not None and n > MIN_FILTER_SAMPLES:
            sos = butter_lowpass_sos(self.order, fc / (0.5 * fs))
            xf = filtfilt(sos, x, padlen=_pad(self.padlen, n))
            if f is not None and self.filter_force:
                ff = filtfilt(sos, f, padlen=_pad(self.force_padlen, n))
        v = np.gradient(xf, t)
        acc = np.gradient(v, t)
        keep = slice(nb, n - nb)
        return Preprocessed(time=t[keep], position=np.asarray(xf)[keep], velocity=v[keep], acceleration=acc[keep],
                            force=None if ff is None else np.asarray(ff)[keep], sample_rate_hz=fs, cutoff_hz=fc,
                            order=self.order, border=nb, decimation=q)

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain values, for a result file.

        Examples
        --------
        >>> Preprocessing(cutoff_hz=50.0).to_dict()["cutoff_hz"]
        50.0
        """
        out = asdict(self)
        out["differentiation"] = "central differences"
        return out


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _pad(padlen: int | None, n: int) -> int | None:
    """``filtfilt`` pad length: the setting capped at ``n - 1`` (None: scipy's default)."""
    return None if padlen is None else min(padlen, n - 1)
