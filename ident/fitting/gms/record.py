"""The friction of a record, ready for the GMS fit: measured friction and time-domain weights."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.fitting.reversals import Reversals

#: A branch with fewer samples than this is a reversal the sampling does not resolve.
MIN_BRANCH_SAMPLES = 5


@dataclass(frozen=True)
class FrictionRecord:
    """Friction of a record, ready for fitting.

    Attributes
    ----------
    time : ndarray
        Time [s].
    position : ndarray
        Measured (raw) position [m]: models are driven by it unfiltered, since the
        contact stiffness turns any position filtering error into force.
    friction : ndarray
        ``force - mass a - offset``, low-passed zero-phase [N].
    velocity : ndarray
        Zero-phase velocity estimate [m/s] (static model, Stribeck correction).
    mass : float
        Mass used [kg].
    offset : float
        Force offset removed [N].
    cutoff_hz : float
        Low-pass cut-off [Hz].
    source : str
        Where the record comes from.
    true_friction : ndarray or None
        Ground-truth friction of generated data [N].
    warnings : tuple of str
        What is suspect about the record (e.g. a non-uniform time step).
    preprocessing : dict or None
        How the record was filtered and differentiated
        (:meth:`ident.data.preprocess.Preprocessed.to_dict`).
    force : ndarray or None
        The force the friction came from, low-passed like it [N] (as logged, or the
        force that acted after :func:`drive_corrected`).
    drive : dict or None
        The drive correction applied (:meth:`ident.data.delay.DriveEstimate.to_dict`),
        None when the force is used as logged.
    axis : {"linear", "rotary"}
        Axis kind of the record (:mod:`ident.units`): rad, N m, kg m^2 on a rotary axis.
    """

    time: NDArray[np.float64]
    position: NDArray[np.float64]
    friction: NDArray[np.float64]
    velocity: NDArray[np.float64]
    mass: float
    offset: float
    cutoff_hz: float
    source: str = ""
    true_friction: NDArray[np.float64] | None = field(default=None, repr=False)
    warnings: tuple[str, ...] = ()
    preprocessing: dict[str, Any] | None = field(default=None, repr=False)
    force: NDArray[np.float64] | None = field(default=None, repr=False)
    drive: dict[str, Any] | None = field(default=None, repr=False)
    axis: str = "linear"

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return len(self.time)


def measured_friction(dataset: Any, mass: float, offset: float = 0.0, cutoff_hz: float | None = None,
                      position_force: Any = None) -> FrictionRecord:
    """Friction from a record: ``force - mass a - offset [- g(x)]``, filtered zero-phase.

    Force and position are low-passed by the same 4th-order Butterworth filter run
    forwards and backwards (default cut-off a tenth of the sampling rate), the
    acceleration is the second central difference of the filtered position
    (``Preprocessing(cutoff_hz, filter_force=True)`` of :mod:`ident.data.preprocess`).

    Parameters
    ----------
    dataset : Dataset
        The record.
    mass : float
        Moving mass [kg] (0 for a rig that measures friction directly).
    offset : float
        Constant force offset [N] (from the static fit).
    cutoff_hz : float, optional
        Cut-off [Hz].
    position_force : PeriodicForce or TabulatedForce, optional
        Position-dependent force ``g(x)`` [N] of the static fit (:mod:`ident.models.position`),
        removed from the friction at the filtered position.

    Returns
    -------
    FrictionRecord

    A time step that is not uniform (rows missing, logging gaps) is named in the
    record's ``warnings``: the filter and the derivatives assume uniform sampling.

    Raises
    ------
    InputError
        Negative or non-finite mass, a cut-off that is not positive or not below the Nyquist
        frequency, or one so low that the record is shorter than ten of the filter's time
        constants ``1 / cutoff_hz`` (plus 60 samples; the rule of the inverse-dynamics filter,
        :func:`ident.fitting.static.inverse_dynamics.prepare_inverse_dynamics`): the filter
        would smooth the reversals away.

    Examples
    --------
    >>> from ident.data.dataset import Dataset
    >>> t = np.arange(0, 2, 1e-3)
    >>> d = Dataset(time=t, position=1e-3 * t**2, force=20.0 * 2e-3 + 5.0 + 0 * t)
    >>> r = measured_friction(d, mass=20.0, offset=1.0)
    >>> round(float(r.friction[1000]), 6), round(r.cutoff_hz, 6)
    (4.0, 100.0)
    >>> measured_friction(d, mass=20.0, cutoff_hz=1.0)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'cutoff_hz' parameter must be at least 5.15 Hz: the record (2000 samples, 2 s)
        must last ten time constants 1 / cutoff of the zero-phase filter, plus 60 samples. Got 1.0 instead.
    """
    from ident.data.dataset import require_dataset
    from ident.data.preprocess import Preprocessing
    from ident.models.parameters import positive
    from ident.units import render_unit

    dataset = require_dataset(dataset, "measured_friction").check()
    mass = positive(mass, "mass", render_unit("kg", dataset.axis), zero=True)
    t = np.asarray(dataset.time, dtype=float)
    x = np.asarray(dataset.position, dtype=float)
    fs = 1.0 / float(np.median(np.diff(t)))
    fc = default_cutoff(fs) if cutoff_hz is None else cutoff_hz
    if cutoff_hz is not None:
        check_cutoff(cutoff_hz, len(t), fs, getattr(dataset, "source", "") or "the record")
    done = Preprocessing(cutoff_hz=fc, filter_force=True).apply(t, x, np.asarray(dataset.force, dtype=float))
    v, a, force = done.velocity, done.acceleration, np.asarray(done.force, dtype=float)
    friction = force - mass * a - offset
    if position_force is not None:
        friction = friction - position_force.force(done.position)
    true = getattr(dataset, "friction", None)
    source = getattr(dataset, "source", "")
    irregular = time_step_warning(t, source)
    if irregular is not None and not any("non-uniform" in str(m) for m in dataset.meta.get("warnings", ())):
        # A record made in memory has had no reader to warn of its grid: the caller hears it here.
        import warnings

        from ident.data.records import DataWarning

        warnings.warn(irregular, DataWarning, stacklevel=2)
    return FrictionRecord(t, x, friction, v, float(mass), float(offset), float(done.cutoff_hz or fc), source,
                          None if true is None else np.asarray(true, dtype=float),
                          () if irregular is None else (irregular,), done.to_dict(), force,
                          axis=getattr(dataset, "axis", "linear"))


def default_cutoff(fs: float) -> float:
    """The force filter's cut-off [Hz] when none is given: a tenth of the sample rate ``fs`` [Hz].

    Examples
    --------
    >>> default_cutoff(1000.0)
    100.0
    """
    return fs / 10.0


def check_cutoff(cutoff_hz: Any, n: int, fs: float, where: str = "the record") -> None:
    """Refuse a low-pass cut-off the record cannot use (InputError, one line): not a positive number below
    the Nyquist frequency ``fs / 2``, or so low that the ``n`` samples at ``fs`` [Hz] last fewer than ten
    time constants ``1 / cutoff_hz`` of the filter plus 60 samples (the transients of the zero-phase
    filter at both ends would fill the record).

    Examples
    --------
    >>> check_cutoff(100.0, 60000, 1000.0)
    >>> check_cutoff(1e-9, 60000, 1000.0)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'cutoff_hz' parameter must be at least 0.167 Hz: the record (60000 samples, 60 s)
        must last ten time constants 1 / cutoff of the zero-phase filter, plus 60 samples. Got 1e-09 instead.
    """
    import math

    from ident.models.parameters import is_real

    nyquist = 0.5 * fs
    lowest = 10.0 * fs / max(n - 60, 1)
    if not (is_real(cutoff_hz) and math.isfinite(cutoff_hz) and 0.0 < cutoff_hz < nyquist):
        low = f"[{lowest:.3g}" if lowest < nyquist else "(0"  # the bound below, where the record has one
        raise InputError(f"The 'cutoff_hz' parameter must be in {low}, {nyquist:g}) Hz (below the Nyquist frequency "
                         f"of {where}). Got {cutoff_hz!r} instead.")
    if cutoff_hz < lowest:
        raise InputError(f"The 'cutoff_hz' parameter must be at least {lowest:.3g} Hz: {where} ({n} samples, "
                         f"{n / fs:.3g} s) must last ten time constants 1 / cutoff of the zero-phase filter, plus "
                         f"60 samples. Got {cutoff_hz!r} instead.")


def drive_corrected(record: FrictionRecord, drive: Any) -> FrictionRecord:
    """The record with the force that acted in place of the logged one (delay and lag undone).

    ``friction + (F_acted - F_logged)``, with ``F_acted`` from
    :meth:`ident.data.delay.DriveEstimate.at_samples` on the low-passed force (the
    zero-phase filter commutes with the shift and the lag): the force at the sample
    instants, the hold's half sample included. The input is not modified.

    Parameters
    ----------
    record : FrictionRecord
        From :func:`measured_friction` (it carries the low-passed force).
    drive : DriveEstimate
        Delay and lag to undo.

    Examples
    --------
    >>> from ident.data.dataset import Dataset
    >>> from ident.data.delay import DriveEstimate
    >>> t = np.arange(0, 1, 1e-3)
    >>> rec = measured_friction(Dataset(time=t, position=1e-6 * t, force=np.sin(2 * np.pi * t)), mass=0.0)
    >>> out = drive_corrected(rec, DriveEstimate.fixed(2.5e-3, 0.0, 1e-3))
    >>> bool(np.allclose(out.friction[3:], rec.friction[:-3])), out.drive["delay"]
    (True, 0.0025)
    """
    from dataclasses import replace

    if record.force is None:
        raise InputError("The 'record' parameter must carry its force (a record from measured_friction).")
    acted = drive.at_samples(record.time, record.force)
    return replace(record, friction=record.friction + (acted - record.force), force=acted, drive=drive.to_dict())


def time_step_warning(t: NDArray[np.float64], source: str = "") -> str | None:
    """A one-line warning when the time grid of a record is not uniform, else None.

    The criterion is the loaders' (:func:`ident.data.records.time_warnings`: rows missing
    at the median step, or irregular steps); the fit adds what it means for the friction.

    Examples
    --------
    >>> t = np.arange(0, 1, 1e-3)
    >>> time_step_warning(t) is None
    True
    >>> print(time_step_warning(np.delete(t, np.arange(100, 400)), "rec.csv"))  # doctest: +ELLIPSIS
    rec.csv: time: non-uniform grid: 300 of the 1000 samples (30 %) ... are missing; the zero-phase filter, ...
    """
    from ident.data.records import Column, time_warnings

    t = np.asarray(t, dtype=float)
    if len(t) < 3:
        return None
    found = [m for m in time_warnings(Column("time", "time", 0, "s", "mapping"), t) if "non-uniform" in m]
    if not found:
        return None
    what = found[0].replace("time (header 'time'): ", "time: ", 1)
    return (f"{source or 'record'}: {what}; the zero-phase filter, the derivatives and the fitted elements assume "
            f"uniform sampling: resample the record")


def default_weights(record: FrictionRecord, reversals: Reversals) -> NDArray[np.float64]:
    """Time-domain weights: 1, except where the record cannot be reproduced at its sampling rate.

    Left out (weight 0): the samples before the first reversal of a record that does not
    start at rest (unknown initial state), and, after a branch shorter than
    ``MIN_BRANCH_SAMPLES`` samples (the axis turned round faster than the sampling
    resolves, e.g. hunting after an abrupt stop), everything up to the next branch long
    enough for a virgin-curve estimate: the model, driven by the sampled position,
    cannot follow those sub-sample reversals and its element states stay off until a
    large motion wipes them out.

    Examples
    --------
    >>> from ident.data.dataset import Dataset
    >>> from ident.fitting.reversals import find_reversals
    >>> t = np.linspace(0, 2, 2001); x = 1e-5 * np.sin(np.pi * t)
    >>> rec = measured_friction(Dataset(time=t, position=x, force=0 * t), 0.0)
    >>> w = default_weights(rec, find_reversals(t, x)); float(w[:400].sum()), float(w[600:].min())
    (0.0, 1.0)
    """
    w = np.ones(record.n_samples)
    if not reversals.starts_at_rest and reversals.reversals:
        w[:reversals.reversals[0].index + 1] = 0.0
    branches = reversals.branches
    j = 0
    while j < len(branches):
        b = branches[j]
        if b.stop - b.start < MIN_BRANCH_SAMPLES and not b.from_rest:
            nxt = next((c for c in branches[j + 1:] if c.usable and c.stop - c.start >= MIN_BRANCH_SAMPLES), None)
            stop = nxt.start if nxt is not None else record.n_samples
            w[b.start:stop] = 0.0
            j = branches.index(nxt) if nxt is not None else len(branches)
        else:
            j += 1
    return w
