"""Drive dynamics in the data path: the delay between force and position, and an actuator lag.

A drive logs the force it *commands* (the current set-point times the force constant)
and a position that may reach the log late (encoder read-out, bus transfer). The force
that acts on the axis follows the command through the current loop, here a first-order
lag of time constant ``lag`` [s], and the logged position is ``delay`` [s] late. The
force that acted at the instant of each logged position sample is then

    F_acted(t) = L_lag[F_logged](t - delay)

with ``L_lag`` the first-order lag of a command held over each sample interval (the
exact solution of ``lag dF/dt + F = u`` for a zero-order-held ``u``, taken as the mean
over each interval, the convention of the workbench's records: ``lag = 0`` gives the
command itself). :func:`acting_force` computes it; :func:`estimate_drive` fits
``delay`` (at sub-sample resolution) and ``lag`` so that ``F_acted`` matches a reference
force (mass times acceleration plus a friction prediction, for example) in least
squares, with standard errors; :class:`DriveEstimate` holds the result and applies it
to a record (:meth:`DriveEstimate.correct`).

Conventions: ``delay > 0`` is a position logged late (or a force logged early); the
fractional shift is cubic Lagrange interpolation; samples shifted in from outside the
record take the first (or last) value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.filters import first_order_filter
from ident.errors import InputError

__all__ = [
    "DRIVE_MODES",
    "DriveEstimate",
    "acting_force",
    "autocorrelation_inflation",
    "check_drive_setting",
    "estimate_drive",
    "estimate_record_drive",
    "first_order_lag",
    "fractional_shift",
    "held_force_average",
    "sampled_friction_average",
]

#: The words a delay or lag setting may be instead of a number of seconds.
DRIVE_MODES: tuple[str, ...] = ("auto", "none")

#: Largest delay searched by ``"auto"`` [samples] (the record's tenth caps it further).
DEFAULT_MAX_DELAY_SAMPLES = 20.0


def check_drive_setting(name: str, value: object, duration: float | None = None) -> str | float:
    """A delay or lag setting checked: ``"auto"``, ``"none"`` or a number of seconds.

    Parameters
    ----------
    name : str
        The parameter's name (``"delay"`` or ``"lag"``), for the message.
    value : str or float
        ``"auto"`` (estimate), ``"none"`` (0, not estimated) or seconds (a string of a
        number is read as one). A lag must not be negative.
    duration : float, optional
        Length of the record [s]: a value longer than a tenth of it is refused.

    Returns
    -------
    str or float
        ``"auto"``, ``"none"`` or the value in seconds.

    Raises
    ------
    InputError
        Anything else, a negative lag, or a value longer than a tenth of ``duration``.

    Examples
    --------
    >>> check_drive_setting("delay", "auto"), check_drive_setting("delay", "-1e-3"), check_drive_setting("lag", 0)
    ('auto', -0.001, 0.0)
    >>> check_drive_setting("lag", -1e-3)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'lag' parameter must be 'auto', 'none' or a time constant >= 0 in s. Got ...
    """
    what = "a time constant >= 0 in s" if name == "lag" else "a delay in s"
    if isinstance(value, str) and value.strip().lower() in DRIVE_MODES:
        return value.strip().lower()
    number: float | None = None
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        number = float(value)
    elif isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            number = None
    if number is None or not math.isfinite(number) or (name == "lag" and number < 0):
        raise InputError(f"The {name!r} parameter must be 'auto', 'none' or {what}. Got {value!r} instead.")
    if duration is not None and abs(number) > 0.1 * duration:
        raise InputError(f"The {name!r} parameter must be at most a tenth of the record ({0.1 * duration:.4g} s). "
                         f"Got {number:.4g} s instead.")
    return number


def fractional_shift(values: ArrayLike, shift: float) -> NDArray[np.float64]:
    """``values`` delayed by ``shift`` samples (may be fractional or negative): ``y[n] = v[n - shift]``.

    Cubic Lagrange interpolation between samples; samples taken from before the start
    (after the end) are the first (last) value.

    Examples
    --------
    >>> fractional_shift([0.0, 1.0, 2.0, 3.0, 4.0], 1.0).tolist()
    [0.0, 0.0, 1.0, 2.0, 3.0]
    >>> fractional_shift(np.arange(6.0), 0.5).round(3).tolist()
    [0.0, 0.438, 1.5, 2.5, 3.5, 4.562]
    """
    v = np.asarray(values, dtype=np.float64)
    n = v.size
    s = np.arange(n) - float(shift)
    i0 = np.floor(s)
    mu = s - i0
    i0 = i0.astype(np.int64)
    w = (-mu * (mu - 1) * (mu - 2) / 6, (mu + 1) * (mu - 1) * (mu - 2) / 2,
         -(mu + 1) * mu * (mu - 2) / 2, (mu + 1) * mu * (mu - 1) / 6)
    out = np.zeros(n)
    for j, wj in enumerate(w):
        out += wj * v[np.clip(i0 - 1 + j, 0, n - 1)]
    # Outside the record: hold the end values (no extrapolation of the cubic).
    out[s <= 0] = v[0]
    out[s >= n - 1] = v[-1]
    return out


def first_order_lag(values: ArrayLike, lag: float, sample_time: float) -> NDArray[np.float64]:
    """Mean over each sample interval of a first-order lag driven by a zero-order-held input.

    ``lag dF/dt + F = u`` with ``u = values[n]`` held over interval ``n``, starting at rest
    at ``values[0]``; ``lag = 0`` returns the input.

    Parameters
    ----------
    values : array_like
        The held input (a force command) [N].
    lag : float
        Time constant [s], >= 0.
    sample_time : float
        Sample interval [s].

    Examples
    --------
    >>> u = np.r_[np.zeros(3), np.ones(5)]
    >>> first_order_lag(u, 1e-3, 1e-3).round(3).tolist()
    [0.0, 0.0, 0.0, 0.368, 0.767, 0.914, 0.969, 0.988]

    A record that starts at rest stays there:

    >>> first_order_lag(np.full(3, 2.0), 1e-3, 1e-3).tolist()
    [2.0, 2.0, 2.0]
    """
    u = np.asarray(values, dtype=np.float64)
    if lag <= 0.0 or u.size == 0:
        return u.copy()
    a = math.exp(-sample_time / lag)
    beta = lag / sample_time * (1.0 - a)
    # F at the interval starts: F[n] = a F[n-1] + (1 - a) u[n-1], F[0] = u[0].
    start = first_order_filter((0.0, 1.0 - a), -a, u, u[0])  # the delay holding u[0]: at rest there
    return u - beta * (u - start)


def acting_force(time: ArrayLike, force: ArrayLike, delay: float = 0.0, lag: float = 0.0) -> NDArray[np.float64]:
    """The force that acted at each logged position sample: ``L_lag[force](t - delay)``.

    Parameters
    ----------
    time : array_like
        Time [s], about uniform (the median step is used).
    force : array_like
        Logged (commanded) force [N].
    delay : float
        Delay of the logged position behind the logged force [s] (negative: a lead).
    lag : float
        Time constant of the first-order actuator lag [s] (:func:`first_order_lag`).

    Examples
    --------
    >>> t = np.arange(6) * 1e-3
    >>> acting_force(t, [0.0, 0.0, 1.0, 1.0, 1.0, 1.0], delay=1e-3).tolist()
    [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    """
    t = np.asarray(time, dtype=np.float64)
    f = np.asarray(force, dtype=np.float64)
    ts = float(np.median(np.diff(t)))
    out = first_order_lag(f, lag, ts)
    return fractional_shift(out, delay / ts) if delay != 0.0 else out


def held_force_average(force: ArrayLike) -> NDArray[np.float64]:
    """What the acceleration estimate of a record sees of a zero-order-held force.

    :class:`~ident.data.preprocess.Preprocessing` differentiates twice by central
    differences; for a force held over each sample interval, ``mass`` times that
    acceleration is the force averaged with the weights ``[1, 3, 3, 1] / 8`` over the
    four intervals around the sample (the hold's two-interval mean, then ``[1, 2, 1] / 4``).
    Compare it with ``mass a`` plus :func:`sampled_friction_average` of the friction.

    Examples
    --------
    >>> held_force_average([0.0, 0.0, 8.0, 8.0, 8.0]).tolist()
    [0.0, 1.0, 4.0, 7.0, 8.0]
    """
    f = np.asarray(force, dtype=np.float64)
    if f.size < 3:
        return f.copy()
    m = np.r_[f[0], 0.5 * (f[1:] + f[:-1])]
    return _tri(m)


def sampled_friction_average(friction: ArrayLike) -> NDArray[np.float64]:
    """The friction at the samples as the acceleration estimate of a record weighs it.

    A friction force that varies continuously (linearly between samples) enters the
    second central difference of the position with the weights ``[1, 4, 1] / 6``, and
    the twice-applied central difference adds ``[1, 2, 1] / 4``
    (see :func:`held_force_average`).

    Examples
    --------
    >>> sampled_friction_average([0.0, 0.0, 24.0, 0.0, 0.0]).tolist()
    [0.0, 6.0, 10.0, 6.0, 0.0]
    """
    f = np.asarray(friction, dtype=np.float64)
    if f.size < 3:
        return f.copy()
    return _tri(np.r_[f[0], (f[:-2] + 4.0 * f[1:-1] + f[2:]) / 6.0, f[-1]])


def _tri(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.r_[v[0], (v[:-2] + 2.0 * v[1:-1] + v[2:]) / 4.0, v[-1]]


def autocorrelation_inflation(residual: ArrayLike, max_lag: int = 200) -> float:
    """Standard-error factor for correlated residuals: ``sqrt(1 + 2 sum rho_k)``.

    The sum runs over the lags until the autocorrelation ``rho_k`` first drops to 0 or
    below (at most ``max_lag``).

    Examples
    --------
    >>> round(autocorrelation_inflation(np.repeat(np.random.default_rng(0).normal(size=5000), 4)), 2)
    2.0
    """
    r = np.asarray(residual, dtype=np.float64)
    r = r - r.mean()
    den = float(np.dot(r, r))
    if den <= 0 or len(r) < 4:
        return 1.0
    lags = min(max_lag, len(r) // 4)
    size = 1 << math.ceil(math.log2(2 * len(r)))
    spectrum = np.fft.rfft(r, size)
    rho = np.fft.irfft(spectrum * np.conj(spectrum), size)[1:lags] / den
    negative = np.flatnonzero(rho <= 0)
    total = float(np.sum(rho[:negative[0]] if len(negative) else rho))
    return math.sqrt(1.0 + 2.0 * total)


@dataclass(frozen=True)
class DriveEstimate:
    """Delay and first-order lag between a record's logged force and position.

    Attributes
    ----------
    delay : float
        Delay of the logged position behind the logged force [s] (negative: a lead).
    delay_stderr : float or None
        Its standard error [s] (None when not estimated).
    lag : float
        Time constant of the first-order actuator lag [s].
    lag_stderr : float or None
        Its standard error [s] (None when not estimated).
    delay_setting, lag_setting : str
        ``"auto"`` (estimated), ``"none"`` (0) or ``"given"`` (a value from the user).
    sample_time : float
        Median sample interval of the record [s].
    n_samples : int
        Samples compared.
    rms_uncorrected : float or None
        RMS of the reference minus the logged force [N] (None when nothing was compared).
    rms : float or None
        RMS of the reference minus the corrected force [N].
    stderr_inflation : float
        Factor applied to the standard errors for the residuals' autocorrelation.
    scan_delay : tuple of float
        Delays of the coarse scan [s] (lag at its start value).
    scan_rms : tuple of float
        RMS residual at each of them [N].
    method : str
        How the figures were found.
    scan_minimum : float or None
        The delay [s] that the scan's least squares found, where ``scan_rms`` and ``rms``
        belong, when the estimate was moved off it (the fixed point of several rounds of
        :func:`~ident.fitting.gms.estimate_gms_drive`, each round's scan against a model
        fitted to the previous round's correction); None: the estimate is that delay.

    Examples
    --------
    >>> e = DriveEstimate.fixed(1e-3, 0.0, 1e-3)
    >>> e.delay_samples, e.is_identity, e.report()
    (1.0, False, 'drive: delay 1 ms (1 samples, given), lag 0 (none)')
    """

    delay: float
    delay_stderr: float | None
    lag: float
    lag_stderr: float | None
    delay_setting: str
    lag_setting: str
    sample_time: float
    n_samples: int = 0
    rms_uncorrected: float | None = None
    rms: float | None = None
    stderr_inflation: float = 1.0
    scan_delay: tuple[float, ...] = field(default=(), repr=False)
    scan_rms: tuple[float, ...] = field(default=(), repr=False)
    method: str = "given"
    scan_minimum: float | None = None

    @classmethod
    def fixed(cls, delay: float, lag: float, sample_time: float) -> DriveEstimate:
        """An estimate made of given values (``0`` reads as ``"none"``)."""
        return cls(float(delay), None, float(lag), None, "given" if delay else "none", "given" if lag else "none",
                   float(sample_time))

    @property
    def delay_samples(self) -> float:
        """The delay in sample intervals."""
        return self.delay / self.sample_time

    @property
    def is_identity(self) -> bool:
        """True when the correction changes nothing (no delay, no lag)."""
        return self.delay == 0.0 and self.lag == 0.0

    def apply(self, time: ArrayLike, force: ArrayLike) -> NDArray[np.float64]:
        """The force that acted, at the logged position samples [N] (:func:`acting_force`)."""
        if self.is_identity:
            return np.asarray(force, dtype=np.float64).copy()
        return acting_force(time, force, self.delay, self.lag)

    def at_samples(self, time: ArrayLike, force: ArrayLike) -> NDArray[np.float64]:
        """The force that acted at the instants of the logged position samples [N].

        :meth:`apply` plus the half sample of the hold: a command held over each interval
        acts at a sample instant as the mean of the intervals either side of it, the
        command half a sample late (:func:`held_force_average`). This is the force that
        balances ``mass a`` plus the friction at each sample.

        Examples
        --------
        >>> t = np.arange(6) * 1e-3
        >>> DriveEstimate.fixed(0.0, 0.0, 1e-3).at_samples(t, np.arange(6.0)).round(3).tolist()
        [0.0, 0.438, 1.5, 2.5, 3.5, 4.562]
        """
        return acting_force(time, force, self.delay + 0.5 * self.sample_time, self.lag)

    def correct(self, dataset: Any) -> Any:
        """A copy of a :class:`~ident.data.dataset.Dataset` whose force is the force that acted (:meth:`at_samples`).

        The input is not modified; the copy's ``meta["drive_correction"]`` holds :meth:`to_dict`.
        """
        meta = {**dataset.meta, "drive_correction": self.to_dict()}
        return replace(dataset, force=self.at_samples(dataset.time, dataset.force), meta=meta)

    def report(self) -> str:
        """One line: delay and lag with their standard errors and how they were found."""

        def part(name: str, value: float, se: float | None, setting: str) -> str:
            if setting == "none":
                return f"{name} 0 (none)"
            notes = [f"{value / self.sample_time:.3g} samples"] if name == "delay" else []
            if setting == "auto":
                notes.append("estimated" if se is None else f"+/- {_ms(se)}, estimated")
            else:
                notes.append("given")
            return f"{name} {_ms(value)} ({', '.join(notes)})"

        line = f"drive: {part('delay', self.delay, self.delay_stderr, self.delay_setting)}, " \
               f"{part('lag', self.lag, self.lag_stderr, self.lag_setting)}"
        if self.rms is not None and self.rms_uncorrected is not None:
            line += f"; residual RMS {self.rms_uncorrected:.4g} -> {self.rms:.4g} N over {self.n_samples} samples"
        return line

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready; seconds and newtons)."""
        return {"delay": self.delay, "delay_stderr": self.delay_stderr, "delay_samples": self.delay_samples,
                "delay_setting": self.delay_setting, "lag": self.lag, "lag_stderr": self.lag_stderr,
                "lag_setting": self.lag_setting, "sample_time": self.sample_time, "n_samples": self.n_samples,
                "rms_uncorrected": self.rms_uncorrected, "rms": self.rms, "stderr_inflation": self.stderr_inflation,
                "method": self.method, "scan_minimum": self.scan_minimum}

    def plot(self, ax: Any = None) -> Any:
        """RMS residual against the delay of the coarse scan, the estimate marked (a new figure when ``ax`` is None).

        The star is where the scan's least squares ended, on the scan; an estimate moved
        off it (:attr:`scan_minimum`: the fixed point of several rounds) is the red line,
        labelled as such, with no residual of its own on this scan.

        Examples
        --------
        >>> e = DriveEstimate(1e-3, 1e-5, 0.0, None, "auto", "none", 1e-3, 10, 2.0, 1.0, 1.0,
        ...                   (0.0, 1e-3, 2e-3), (2.0, 1.0, 2.0), "scan")
        >>> type(e.plot()).__name__
        'Figure'
        >>> moved = replace(e, delay=3e-3, scan_minimum=1e-3)
        >>> [t.get_text() for t in moved.plot().axes[0].get_legend().get_texts()][1:]
        ['minimum of the scan, lag 0', 'estimate: fixed point of the rounds (3 samples), off this scan']
        """
        if ax is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(6.0, 4.0), layout="constrained")
            FigureCanvasAgg(fig)
            target = fig.add_subplot(1, 1, 1)
        else:
            target, fig = ax, ax.figure
        ts = self.sample_time
        moved = self.scan_minimum is not None
        if self.scan_delay:
            target.plot(np.asarray(self.scan_delay) / ts, self.scan_rms, "o-", ms=3,
                        label="scan of the last round (lag at start)" if moved else "scan (lag at start)")
        if self.rms is not None:
            at = self.scan_minimum if self.scan_minimum is not None else self.delay
            target.plot([at / ts], [self.rms], "r*" if not moved else "k*", ms=12,
                        label=f"{'minimum of the scan' if moved else 'estimate'}, lag {_ms(self.lag)}")
        target.axvline(self.delay_samples, color="r", lw=0.8,
                       label=f"estimate: fixed point of the rounds ({self.delay_samples:.3g} samples), off this scan"
                       if moved else None)
        target.set_xlabel("delay of the position behind the force [samples]")
        target.set_ylabel("RMS residual [N]")
        target.set_title(self.report().split(";")[0], fontsize=8)
        if self.scan_delay or self.rms is not None or moved:
            target.legend(fontsize=8)
        return fig


JACKKNIFE_SPARE_BRANCHES = 2
"""Branches more than free parameters a delete-one-branch jackknife needs (:func:`branch_jackknife`)."""


def branch_labels(n: int, reversals: Sequence[int]) -> NDArray[np.intp]:
    """The branch of each of ``n`` samples: 0 up to the first of the ``reversals`` (sample
    indices), then one more from each reversal on.

    Examples
    --------
    >>> branch_labels(6, [2, 4]).tolist()
    [0, 0, 1, 1, 2, 2]
    """
    cuts = np.unique(np.clip(np.asarray(list(reversals), dtype=np.intp), 1, max(n - 1, 1)))
    return np.searchsorted(cuts, np.arange(n), side="right").astype(np.intp)


def branch_jackknife(J: ArrayLike, r: ArrayLike, label: ArrayLike) -> NDArray[np.float64] | None:
    """Delete-one-branch jackknife covariance of a least-squares solution, linearised.

    Leaving out the rows of branch ``g`` moves the Gauss-Newton solution by
    ``d_g = -(H - M_g)^-1 (s - s_g)`` (``H = J^T J``, ``M_g = J_g^T J_g``, ``s = J^T r``,
    ``s_g = J_g^T r_g``); the covariance is ``(G - 1) / G sum (d_g - mean)(d_g - mean)^T`` over
    the ``G`` branches. Unlike ``s^2 (J^T J)^-1`` it does not assume the residuals' error to be
    the same kind in every branch, nor independent from sample to sample: an error that moves
    the fit differently from one branch to the next is carried whatever its time structure.

    Parameters
    ----------
    J : array_like, shape (n, k)
        Jacobian of the (weighted) residuals.
    r : array_like, shape (n,)
        The (weighted) residuals at the solution.
    label : array_like of int, shape (n,)
        Branch of each row (:func:`branch_labels`).

    Returns
    -------
    ndarray or None
        ``(k, k)`` covariance; None with fewer than ``k + JACKKNIFE_SPARE_BRANCHES`` branches,
        or when leaving one out leaves a parameter undetermined.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = np.linspace(0, 1, 400); J = np.c_[np.ones(400), x]
    >>> r = 0.1 * rng.standard_normal(400); r -= J @ np.linalg.lstsq(J, r, rcond=None)[0]
    >>> cov = branch_jackknife(J, r, np.repeat(np.arange(20), 20))
    >>> s2 = r @ r / 398 * np.linalg.inv(J.T @ J)
    >>> bool(0.5 < cov[0, 0] / s2[0, 0] < 2.0)
    True
    """
    J = np.asarray(J, dtype=float)
    r = np.asarray(r, dtype=float)
    label = np.asarray(label)
    groups = np.unique(label)
    k = J.shape[1]
    if len(groups) < k + JACKKNIFE_SPARE_BRANCHES:
        return None
    H = J.T @ J
    s = J.T @ r
    norms = np.sqrt(np.maximum(np.diag(H), 1e-300))
    steps = []
    for g in groups:
        rows = label == g
        Jg = J[rows]
        A = (H - Jg.T @ Jg) / np.outer(norms, norms)  # column-scaled: its condition is the data's
        if not np.all(np.isfinite(A)) or np.linalg.cond(A) > 1e12:
            return None
        steps.append(-np.linalg.solve(A, (s - Jg.T @ r[rows]) / norms) / norms)
    D = np.array(steps)
    D = D - D.mean(axis=0)
    return np.asarray(D.T @ D * (len(groups) - 1) / len(groups))


def widened(cov: NDArray[np.float64] | None, jack: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
    """``cov + P(jack - cov)``, ``P`` the difference's positive part (its eigenvalues below 0 set to
    0): at least ``cov`` and ``jack`` in every direction, so that each value's standard error,
    and that of any combination of them (a break-away displacement ``W_i / k_i``, the sum of the
    ``k_i``, a Monte Carlo's draw), is at least the residuals' and the jackknife's; the rule of
    :func:`refine_gms`. None when ``cov`` is; ``cov`` when ``jack`` is None or not finite.

    Examples
    --------
    >>> wide = widened(np.array([[1.0, 0.5], [0.5, 1.0]]), np.diag([4.0, 0.25]))
    >>> [round(float(v), 3) for v in np.diag(wide)]
    [4.014, 1.052]
    >>> a = np.array([1.0, -1.0])  # a direction where the residuals' variance is the larger
    >>> bool(a @ wide @ a >= a @ np.array([[1.0, 0.5], [0.5, 1.0]]) @ a)
    True
    """
    if cov is None or jack is None or not np.all(np.isfinite(jack)):
        return cov
    diff = 0.5 * ((jack - cov) + (jack - cov).T)
    values, vectors = np.linalg.eigh(diff)
    return np.asarray(cov + (vectors * np.maximum(values, 0.0)) @ vectors.T)


def estimate_drive(
    time: ArrayLike,
    force: ArrayLike,
    reference: ArrayLike,
    delay: str | float = "auto",
    lag: str | float = "none",
    weights: ArrayLike | None = None,
    max_delay: float | None = None,
    hold: bool = True,
    branches: Sequence[int] | None = None,
) -> DriveEstimate:
    """Fit the delay and lag that turn a logged force into a reference force, in least squares.

    Minimises ``sum w (acting_force(force; delay, lag) - reference)^2``: a scan of the delay
    in whole samples, then quarter samples around the best (lag at its start value), then
    a bounded least-squares refinement of the free ones (scipy's ``least_squares``),
    standard errors from its Jacobian times the residuals' autocorrelation factor (:func:`autocorrelation_inflation`).

    Parameters
    ----------
    time : array_like
        Time [s], about uniform.
    force : array_like
        Logged force [N] (low-passed zero-phase if it is noisy: the filter commutes with
        the delay and the lag).
    reference : array_like
        What the acting force should be at each position sample [N]: mass times
        acceleration plus a friction prediction plus offset, for example.
    delay, lag : "auto", "none" or float
        Estimate, 0, or a given value [s] (:func:`check_drive_setting`).
    weights : array_like, optional
        Weight of each sample (0 leaves it out) [-].
    max_delay : float, optional
        Largest delay (and lag) searched [s]: default 20 samples, at most a tenth of the record.
    hold : bool
        The force is a command held over each sample interval and the reference is
        ``mass a`` (from :class:`~ident.data.preprocess.Preprocessing`) plus
        :func:`sampled_friction_average` of a friction: the acting force is compared
        through :func:`held_force_average`, and a record without delay or lag gives 0.
        False compares the acting force itself.
    branches : sequence of int, optional
        Sample indices of the record's reversals: the standard errors are then the residuals'
        raised to a delete-one-branch jackknife's over the runs between them (:func:`widened`),
        which carries an error that differs from turn to turn (a quantised position near each
        turn); None: the residuals' alone.

    Returns
    -------
    DriveEstimate

    Raises
    ------
    InputError
        Arrays of different lengths or fewer than 20 samples, a bad setting, a delay or
        ``max_delay`` longer than a tenth of the record.

    Examples
    --------
    >>> t = np.arange(4000) * 1e-3
    >>> f = np.sin(2 * np.pi * 3 * t) + 0.5 * np.sin(2 * np.pi * 40 * t)
    >>> e = estimate_drive(t, f, acting_force(t, f, delay=1.5e-3), hold=False)
    >>> round(e.delay_samples, 3), e.lag
    (1.5, 0.0)
    """
    t = np.asarray(time, dtype=np.float64)
    f = np.asarray(force, dtype=np.float64)
    g = np.asarray(reference, dtype=np.float64)
    if t.ndim != 1 or f.shape != t.shape or g.shape != t.shape:
        raise InputError(f"The 'time', 'force' and 'reference' arrays must be 1-D of one length. Got shapes "
                         f"{t.shape}, {f.shape}, {g.shape} instead.")
    if t.size < 20:
        raise InputError(f"The 'time' array must hold at least 20 samples. Got {t.size} instead.")
    ts = float(np.median(np.diff(t)))
    duration = float(t[-1] - t[0]) + ts
    d_set = check_drive_setting("delay", delay, duration)
    l_set = check_drive_setting("lag", lag, duration)
    if max_delay is None:
        limit = min(DEFAULT_MAX_DELAY_SAMPLES * ts, 0.1 * duration)
    else:
        if not (isinstance(max_delay, (int, float)) and math.isfinite(max_delay) and max_delay > 0):
            raise InputError(f"The 'max_delay' parameter must be a positive time in s. Got {max_delay!r} instead.")
        if max_delay > 0.1 * duration:
            raise InputError(f"The 'max_delay' parameter must be at most a tenth of the record ({0.1 * duration:.4g} "
                             f"s). Got {max_delay:.4g} s instead.")
        limit = float(max_delay)
    w = np.ones(t.size) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != t.shape or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise InputError("The 'weights' parameter must be finite, >= 0, not all 0, one per sample.")
    keep = w > 0
    sw = np.sqrt(w[keep])
    d_fixed = 0.0 if d_set == "none" else (None if d_set == "auto" else float(d_set))
    l_fixed = 0.0 if l_set == "none" else (None if l_set == "auto" else float(l_set))

    if not isinstance(hold, bool):
        raise InputError(f"The 'hold' parameter must be True or False. Got {hold!r} instead.")
    seen = held_force_average if hold else (lambda values: values)

    def resid(d: float, tau: float, lagged: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        out = first_order_lag(f, tau, ts) if lagged is None else lagged
        if d != 0.0:
            out = fractional_shift(out, d / ts)
        return sw * (seen(out)[keep] - g[keep])

    def rms_of(r: NDArray[np.float64]) -> float:
        return float(np.sqrt(np.sum(r**2) / np.sum(sw**2)))

    rms0 = rms_of(resid(0.0, 0.0))
    setting = {"auto": "auto", "none": "none"}
    d_name = setting.get(str(d_set), "given")
    l_name = setting.get(str(l_set), "given")
    if d_fixed is not None and l_fixed is not None:
        r = resid(d_fixed, l_fixed)
        return DriveEstimate(d_fixed, None, l_fixed, None, d_name, l_name, ts, int(keep.sum()), rms0, rms_of(r),
                             1.0, (), (), "given values")
    tau0 = l_fixed if l_fixed is not None else 0.0
    scan: list[float] = []
    costs: list[float] = []
    if d_fixed is None:
        # Whole samples over the range, then quarter samples around the best.
        lagged = first_order_lag(f, tau0, ts)
        n_max = math.floor(limit / ts)
        whole = (np.arange(-n_max, n_max + 1) * ts).tolist()
        cost = {d: rms_of(resid(d, tau0, lagged)) for d in whole}
        best = min(cost, key=lambda d: cost[d])
        for q in (-0.75, -0.5, -0.25, 0.25, 0.5, 0.75):
            d = best + q * ts
            if abs(d) <= limit:
                cost[d] = rms_of(resid(d, tau0, lagged))
        scan = sorted(cost)
        costs = [cost[d] for d in scan]
        d0 = float(scan[int(np.argmin(costs))])
    else:
        d0 = d_fixed
    from scipy.optimize import least_squares

    free = [name for name, fixed in (("delay", d_fixed), ("lag", l_fixed)) if fixed is None]

    def unpack(p: NDArray[np.float64]) -> tuple[float, float]:
        values = dict(zip(free, p.tolist(), strict=True))
        return values.get("delay", d0 if d_fixed is None else d_fixed), values.get("lag", tau0)

    start = np.array([d0 if name == "delay" else max(tau0, 0.0) for name in free])
    lower = np.array([-limit if name == "delay" else 0.0 for name in free])
    upper = np.array([limit for _ in free])
    start = np.clip(start, lower, upper)
    sol = least_squares(lambda p: resid(*unpack(p)), start, bounds=(lower, upper), x_scale=ts, diff_step=1e-3,
                        method="trf")
    d_hat, tau_hat = unpack(sol.x)
    r = sol.fun
    inflation = autocorrelation_inflation(r)
    dof = max(r.size - len(free), 1)
    stderr: dict[str, float | None] = dict.fromkeys(free)
    J = np.asarray(sol.jac, dtype=np.float64)
    jack = None
    try:
        cov = np.linalg.inv(J.T @ J) * float(np.sum(r**2)) / dof * inflation**2
        if branches is not None:
            jack = branch_jackknife(J, r, branch_labels(t.size, branches)[keep])
            wide = widened(cov, jack)
            cov = cov if wide is None else wide
        for i, name in enumerate(free):
            stderr[name] = float(math.sqrt(max(cov[i, i], 0.0)))
    except np.linalg.LinAlgError:
        pass
    method = ("delay scanned in whole, then quarter samples, then " if d_fixed is None else "") + \
        f"bounded least squares of {' and '.join(free)} (acting force against the reference), standard errors " \
        f"from the Jacobian x {inflation:.2f} for residual autocorrelation" + \
        ("" if jack is None else ", raised to a delete-one-branch jackknife's over the runs between reversals")
    return DriveEstimate(float(d_hat), stderr.get("delay"), float(tau_hat), stderr.get("lag"), d_name, l_name, ts,
                         int(keep.sum()), rms0, rms_of(r), inflation, tuple(scan), tuple(costs), method)


def estimate_record_drive(
    dataset: Any,
    mass: float,
    friction: ArrayLike | None = None,
    offset: float = 0.0,
    delay: str | float = "auto",
    lag: str | float = "none",
    cutoff_hz: float | None = None,
    max_delay: float | None = None,
) -> DriveEstimate:
    """Delay and lag of a record from its force balance: ``force -> mass a + friction + offset``.

    Force and position are low-passed zero-phase and differentiated by one
    :class:`~ident.data.preprocess.Preprocessing` (``filter_force=True``, the cut-off a
    tenth of the sampling rate by default). Without a ``friction`` prediction the
    reference is mass times acceleration plus offset: enough on a record where inertia
    dominates (a multisine on a steady move), not on a pre-sliding record, where the
    friction of a model fitted to the record must be given.

    Parameters
    ----------
    dataset : Dataset
        The record.
    mass : float
        Moving mass [kg].
    friction : array_like, optional
        Friction predicted at each sample [N] (a model driven by the logged position).
    offset : float
        Constant force offset [N].
    delay, lag, max_delay
        As :func:`estimate_drive`.
    cutoff_hz : float, optional
        Cut-off of the zero-phase filter [Hz].

    Examples
    --------
    >>> from ident.data.dataset import Dataset
    >>> t = np.arange(6000) * 1e-3
    >>> u = np.sin(2 * np.pi * 3 * t) + np.sin(2 * np.pi * 41 * t)       # a held force [N] on 20 kg
    >>> v = np.r_[0.0, np.cumsum(u[:-1])] * 1e-3 / 20.0
    >>> x = np.r_[0.0, np.cumsum(v[:-1] * 1e-3 + u[:-1] * 1e-6 / 40.0)]
    >>> logged = acting_force(t, u, -2e-3)                               # the position 2 ms late
    >>> round(estimate_record_drive(Dataset(time=t, position=x, force=logged), 20.0).delay_samples, 2)
    2.0
    """
    from ident.data.preprocess import Preprocessing

    if not (isinstance(mass, (int, float)) and math.isfinite(mass) and mass >= 0):
        from ident.units import unit_system

        raise InputError(f"The 'mass' parameter must be a non-negative number in {unit_system(dataset.axis).mass}. "
                         f"Got {mass!r} instead.")
    t = np.asarray(dataset.time, dtype=np.float64)
    steps = Preprocessing(cutoff_hz=cutoff_hz, filter_force=True)
    done = steps.apply(t, dataset.position, dataset.force)
    g = mass * done.acceleration + float(offset)
    if friction is not None:
        fr = np.asarray(friction, dtype=np.float64)
        if fr.shape != t.shape:
            raise InputError(f"The 'friction' array must hold one value per sample ({t.size}). Got shape {fr.shape} "
                             f"instead.")
        g = g + np.asarray(steps.apply(t, dataset.position, sampled_friction_average(fr)).force)
    return estimate_drive(t, np.asarray(done.force), g, delay, lag, max_delay=max_delay)


def _ms(value: float | None) -> str:
    """A time in ms (or us below 0.1 ms) with 4 significant digits."""
    if value is None:
        return "-"
    if value == 0.0:
        return "0"
    return f"{value * 1e3:.4g} ms" if abs(value) >= 1e-4 else f"{value * 1e6:.4g} us"
