"""Plant fit: FRF of the axis from motor force to position, and ``1 / (mass s^2 + damping s)``.

:func:`estimate_frf` gives the H1 estimate ``S_fx / S_ff`` (Welch averages, Hann window,
linear detrend per segment) and the coherence, on the part of the record where the axis
moves in one direction (a multisine riding on a constant-velocity move). Friction then
acts as ``F_ss(v0) + F_ss'(v0) dv``: a constant, and extra damping. An axis that reverses
sees pre-sliding friction instead: the FRF is biased (mass typically 10-30 % low), so
:func:`fit_plant` counts reversals and warns.

:func:`fit_plant` fits the zero-order-hold discretisation of ``1 / (mass s^2 + damping s)``
(the force of a digital drive is held over each sample; the position is sampled at the
start of the sample) to the coherent FRF points by weighted nonlinear least squares on
``log H`` (relative errors in magnitude and phase). The fitted damping is the apparent
one, ``damping + F_ss'(v0)``; given a static friction map, its slope at the move's speed
is subtracted to give the plant's damping.

The standard errors do not trust the coherence alone (it knows the H1 estimate's random
error, not leakage, a transient or a model that is not the truth): each is the larger of
the residual covariance's (inflated by the residuals' bin-to-bin correlation) and the
leave-one-Welch-segment-out jackknife's; the mass's adds the half-band disagreement and
on request an allowance ``damping T / (2 sqrt 3)`` for a simulator's own integration
(:class:`PlantErrorBudget`). A bias every segment shares is not seen by these; the leakage
of segments shorter than the default is, by a comparison with the fit at the default
length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.dataset import Dataset, require_dataset
from ident.data.filters import cross_spectral_density, segment_spectra, welch_segments
from ident.errors import FitError, InputError
from ident.fitting.lsq import LeastSquaresResult, correlation_inflation, fit_least_squares
from ident.fitting.results import FitSummary, ParameterEstimate, information_criteria, on_axis
from ident.models.parameters import check_flag, is_real, positive, spec_by_name
from ident.models.plant import PLANT_PARAMETERS
from ident.models.position import PositionForce
from ident.models.static import StaticMap
from ident.units import axis_line, render_unit, unit_system

MASS_SPEC = spec_by_name(PLANT_PARAMETERS, "mass")
DAMPING_SPEC = spec_by_name(PLANT_PARAMETERS, "damping")
#: FRF points with a coherence below this are not fitted.
MIN_COHERENCE = 0.9
#: A one-direction run must cover this fraction of the record to be analysed alone.
MIN_RUN_FRACTION = 0.3
#: Fewest coherent FRF points at excited frequencies for a plant fit (else the record has
#: no broadband excitation: InputError).
MIN_FRF_POINTS = 10
#: Largest relative standard error of the fitted mass (else FitError: the record does not
#: determine the plant).
MAX_MASS_RELATIVE_STDERR = 0.10
#: Largest rms error of ``log H`` between the estimate and the fitted model (about the mean
#: relative error in magnitude and phase; else FitError: the FRF is not that of a mass).
MAX_RMS_LOG_ERROR = 0.3
#: What the fitted delay stands for (the report's and the model file's description).
DELAY_DESCRIPTION = ("delay between recorded force and position (negative: lead): a pure delay in full; a first-order "
                     "lag of the drive (a current loop) only in part, the mass taking the rest")
#: Fewest Welch segments for the leave-one-segment-out jackknife of the standard errors.
MIN_JACKKNIFE_SEGMENTS = 4
#: Most jackknife replicates: more segments are left out in this many groups of neighbours.
MAX_JACKKNIFE_GROUPS = 16


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """An estimated frequency response function.

    Parameters
    ----------
    frequency : ndarray
        Frequency [Hz].
    response : ndarray
        Complex FRF from motor force to position [m/N].
    coherence : ndarray
        Magnitude-squared coherence [-].
    input_psd : ndarray
        Power spectral density of the force [N^2/Hz].
    n_averages : int
        Number of Welch segments.
    sample_time : float
        Sample time of the record [s].

    Examples
    --------
    >>> frf = FrequencyResponse(np.array([1.0]), np.array([-1e-3 + 0j]), np.array([0.99]), np.array([1.0]), 8, 1e-3)
    >>> frf.magnitude_db.round(1), frf.phase_deg.round(1)
    (array([-60.]), array([180.]))
    """

    frequency: NDArray[np.float64]
    response: NDArray[np.complex128]
    coherence: NDArray[np.float64]
    input_psd: NDArray[np.float64]
    n_averages: int
    sample_time: float

    @property
    def magnitude_db(self) -> NDArray[np.float64]:
        """``20 log10 |H|`` [dB re 1 m/N]."""
        return 20.0 * np.log10(np.abs(self.response))

    @property
    def phase_deg(self) -> NDArray[np.float64]:
        """Phase [deg]."""
        return np.degrees(np.angle(self.response))


def zoh_response(
    frequency: ArrayLike, mass: float, damping: float, sample_time: float
) -> NDArray[np.complex128]:
    """FRF of ``1 / (mass s^2 + damping s)`` behind a zero-order hold, sampled [m/N].

    Exact discretisation of ``x' = v, mass v' = F - damping v`` with ``F`` held over each
    sample and ``x`` read at the start of the sample: ``H(z) = C (zI - A_d)^-1 B_d``.
    ``sample_time = 0`` gives the continuous-time response.

    Parameters
    ----------
    frequency : array_like
        Frequency [Hz].
    mass : float
        Mass [kg].
    damping : float
        Damping [N s/m] (a plant's is >= 0; a negative one is an unstable pole, computed
        the same way).
    sample_time : float
        Sample time [s] (0: continuous).

    Examples
    --------
    >>> H = zoh_response([1.0], 20.0, 0.0, 0.0)
    >>> bool(np.isclose(H[0], -1.0 / (20.0 * (2 * np.pi) ** 2)))
    True
    >>> Hd = zoh_response([1.0], 20.0, 0.0, 1e-3)
    >>> bool(abs(Hd[0] / H[0] - 1.0) < 0.01)
    True
    """
    f = np.asarray(frequency, dtype=float)
    w = 2.0 * np.pi * f
    if sample_time <= 0:
        s = 1j * w
        return np.asarray(1.0 / (mass * s**2 + damping * s), dtype=complex)
    T = float(sample_time)
    a = damping / mass
    # A = [[0, 1], [0, -a]], B = [0, 1/m]. The damping shows in the position gain b1 only
    # at the order aT of T^2 / (2 m): b1 = T^2 g(aT) / m with g(x) = (x - 1 + e^-x) / x^2,
    # by its series for |x| < 0.1 (the closed form loses 1e-16 / x^2 of it to cancellation,
    # enough to stop a fit of the damping by finite differences short of its optimum).
    aT = a * T
    e = math.exp(-aT)
    phi = -math.expm1(-aT) / a if aT != 0.0 else T  # int_0^T e^{-a t} dt
    if abs(aT) < 0.1:
        g = sum((-aT) ** k / math.factorial(k + 2) for k in range(12))
    else:
        g = (aT + math.expm1(-aT)) / aT**2
    b1 = T**2 * g / mass  # position gain of a held force
    b2 = phi / mass
    # A_d = [[1, phi], [0, e]], B_d = [b1, b2]
    z = np.exp(1j * w * T)
    # C (zI - A_d)^-1 B_d with C = [1, 0]: (b1 (z - e) + phi b2) / ((z - 1)(z - e))
    return (b1 * (z - e) + phi * b2) / ((z - 1.0) * (z - e))


def one_direction_window(
    dataset: Dataset, cutoff_hz: float | None = None
) -> tuple[int, int, int, NDArray[np.float64]]:
    """Longest run of samples moving in one direction, and the number of reversals.

    Parameters
    ----------
    dataset : Dataset
        The record.
    cutoff_hz : float, optional
        Cut-off of the velocity estimate [Hz] (default a twentieth of the sample rate).

    Returns
    -------
    start, stop : int
        Sample range of the longest one-direction run (trimmed by 50 ms at each end).
    reversals : int
        Number of velocity sign changes in the whole record (standstills do not count).
    velocity : ndarray
        The velocity estimate [m/s].

    Examples
    --------
    >>> t = np.arange(0.0, 4.0, 1e-3)
    >>> d = Dataset(time=t, position=0.01 * np.sin(2 * np.pi * 0.5 * t), force=np.zeros_like(t))
    >>> start, stop, reversals, _ = one_direction_window(d)
    >>> reversals
    4
    """
    fs = 1.0 / dataset.sample_time
    fc = fs / 20.0 if cutoff_hz is None else cutoff_hz
    from ident.data.dataset import derivatives

    v = derivatives(np.asarray(dataset.time), np.asarray(dataset.position, dtype=float), fc)[0]
    vmax = float(np.max(np.abs(v)))
    threshold = 0.02 * vmax
    sign = np.where(v > threshold, 1, np.where(v < -threshold, -1, 0))
    moving = sign[sign != 0]
    reversals = int(np.sum(moving[1:] != moving[:-1])) if len(moving) > 1 else 0
    best = (0, 0)
    start = None
    for i, s in enumerate(np.append(sign, 0)):
        if start is not None and s != sign[start]:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
        if start is None and s != 0 and i < len(sign):
            start = i
    trim = int(round(0.05 * fs))
    a, b = best[0] + trim, best[1] - trim
    if b <= a:
        a, b = best
    return a, b, reversals, v


def excited_bins(input_psd: NDArray[np.float64], contrast: float = 10.0) -> tuple[NDArray[np.bool_], bool]:
    """Frequency bins the force excites, and whether its spectrum is a line spectrum.

    A multisine shows as peaks of the input PSD standing ``contrast`` times above its
    median; only those peak bins are used (the bins between lines hold leakage, which
    biases the FRF where it is steep). Otherwise (broadband force) every bin within
    60 dB of the strongest is used.

    Examples
    --------
    >>> S = np.full(50, 1e-8); S[[5, 15, 30]] = 1.0; S[[4, 6]] = 0.3
    >>> mask, lines = excited_bins(S)
    >>> lines, np.nonzero(mask)[0].tolist()
    (False, [4, 5, 6, 15, 30])
    >>> S[[10, 20, 25, 40, 45]] = 1.0
    >>> mask, lines = excited_bins(S)
    >>> lines, np.nonzero(mask)[0].tolist()
    (True, [5, 10, 15, 20, 25, 30, 40, 45])
    """
    S = np.asarray(input_psd, dtype=float)
    peak = np.zeros(S.shape, dtype=bool)
    peak[1:-1] = (S[1:-1] >= S[:-2]) & (S[1:-1] >= S[2:])
    lines = peak & (S > contrast * float(np.median(S)))
    if int(lines.sum()) >= 8:
        return lines, True
    return S >= 1e-6 * float(np.max(S)), False


def estimate_frf(
    dataset: Dataset, start: int = 0, stop: int | None = None, nperseg: int | None = None
) -> FrequencyResponse:
    """H1 estimate ``S_fx / S_ff`` of the FRF from motor force to position, with coherence.

    Parameters
    ----------
    dataset : Dataset
        The record.
    start, stop : int
        Sample range to use.
    nperseg : int, optional
        Welch segment length; default the power of two giving at least 6 segments
        (50 % overlap), at most 8192.

    Returns
    -------
    FrequencyResponse

    Raises
    ------
    InputError
        A range too short for a spectral estimate.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(0.0, 20.0, 1e-3); u = rng.normal(0, 1, t.size)
    >>> x = np.zeros_like(t); v = 0.0
    >>> for k in range(len(t) - 1):
    ...     x[k + 1] = x[k] + 1e-3 * v + 0.5e-6 * u[k] / 10.0
    ...     v += 1e-3 * u[k] / 10.0
    >>> frf = estimate_frf(Dataset(time=t, position=x, force=u))
    >>> k = np.argmin(abs(frf.frequency - 10.0))
    >>> bool(abs(abs(frf.response[k]) * 10.0 * (2 * np.pi * frf.frequency[k]) ** 2 - 1) < 0.05)
    True
    """
    stop = dataset.n_samples if stop is None else stop
    x = np.asarray(dataset.position[start:stop], dtype=float)
    f = np.asarray(dataset.force[start:stop], dtype=float)
    n = len(x)
    nperseg = _segment_length(n, nperseg)
    if n < 64 or nperseg < 32:
        raise InputError(f"{dataset.source or 'record'}: {n} samples moving in one direction are too few for an FRF "
                         "estimate (need at least 64)")
    fs = 1.0 / dataset.sample_time
    freq, Sff_c = cross_spectral_density(f, f, fs, nperseg)
    _, Sxx_c = cross_spectral_density(x, x, fs, nperseg)
    _, Sfx = cross_spectral_density(f, x, fs, nperseg)
    Sff, Sxx = Sff_c.real, Sxx_c.real
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Sfx / Sff
        coh = np.abs(Sfx) ** 2 / (Sff * Sxx)
    n_avg = max(1, welch_segments(n, nperseg))
    keep = freq > 0
    return FrequencyResponse(freq[keep], H[keep], np.nan_to_num(coh[keep]), Sff[keep], n_avg, 1.0 / fs)


@dataclass(frozen=True)
class PlantErrorBudget:
    """Where the standard errors of a plant fit come from (see :func:`fit_plant`).

    The standard errors are in the units of the parameters (on a rotary axis the mass is an
    inertia [kg m^2] and the damping in N m s/rad); ``damping`` here is the apparent damping
    the FRF sees (the plant's carries the same standard error).

    Attributes
    ----------
    correlation_factor : float
        Variance factor of the residuals' correlation from bin to bin [-] (>= 1), in
        ``residual_stderr``.
    residual_stderr : dict of str to float or None
        Standard errors from the weighted residuals' covariance (scaled by the residual
        variance, inflated by ``correlation_factor``), by name: mass [kg], damping [N s/m],
        delay [s].
    jackknife_stderr : dict of str to float
        Delete-a-group jackknife standard errors over the Welch segments, by name and in the
        same units (empty with fewer than ``MIN_JACKKNIFE_SEGMENTS`` usable replicates).
    jackknife_groups : int
        Groups of neighbouring segments left out in turn (each segment alone up to
        ``MAX_JACKKNIFE_GROUPS`` segments) [-]; 0: too few segments to try.
    jackknife_replicates : int
        Those replicates whose fit succeeded [-] (the others count as missing in the
        formula; fewer than ``MIN_JACKKNIFE_SEGMENTS``: no jackknife).
    band_mass : float
        Systematic standard error of the mass from the disagreement of the lower and upper
        half-band fits beyond their own random error [kg; kg m^2 on a rotary axis] (0 when
        they agree or could not be compared).
    band_compared : bool
        Whether both half-band fits were made (each half has ``MIN_FRF_POINTS`` points and
        converges).
    integration_mass : float
        Allowance for a record whose simulator steps the damping within a sample, explicitly
        (reads as mass ``- damping T / 2``) or implicitly (``+ damping T / 2``):
        ``damping T / (2 sqrt 3)``, uniform over that span [kg; kg m^2 on a rotary axis]; 0
        unless asked (``integration_allowance``): a drive's damping acts continuously.
    segments_mass : float
        With Welch segments shorter than the default: the disagreement of the mass with the
        fit at the default segment length when it exceeds three of their combined standard
        errors (short segments bias the FRF at the lowest fitted lines by leakage) [kg; kg
        m^2 on a rotary axis]; else 0.
    band_delay : float
        Systematic standard error of the delay from the half-band fits, as ``band_mass`` [s]: a
        lag of the drive, which the pure delay stands for, gives each half another delay.
    """

    correlation_factor: float = 1.0
    residual_stderr: dict[str, float | None] = field(default_factory=dict)
    jackknife_stderr: dict[str, float] = field(default_factory=dict)
    jackknife_groups: int = 0
    jackknife_replicates: int = 0
    band_mass: float = 0.0
    band_compared: bool = False
    integration_mass: float = 0.0
    segments_mass: float = 0.0
    band_delay: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"correlation_factor": self.correlation_factor, "residual_stderr": dict(self.residual_stderr),
                "jackknife_stderr": dict(self.jackknife_stderr), "jackknife_groups": self.jackknife_groups,
                "jackknife_replicates": self.jackknife_replicates, "band_mass": self.band_mass,
                "band_compared": self.band_compared,
                "integration_mass": self.integration_mass, "segments_mass": self.segments_mass,
                "band_delay": self.band_delay,
                "rule": "stderr = max(residual, jackknife); the mass's in quadrature with band_mass, "
                        "integration_mass and segments_mass, the delay's with band_delay"}


@dataclass(frozen=True, eq=False)
class PlantFitResult:
    """Result of :func:`fit_plant`.

    Attributes
    ----------
    parameters : tuple of ParameterEstimate
        ``mass`` [kg] and ``damping`` [N s/m] (the plant's, friction slope removed when
        a static map was given; else the apparent damping).
    apparent_damping : ParameterEstimate
        Damping seen by the FRF, ``damping + F_ss'(v0)`` [N s/m].
    delay : ParameterEstimate
        Pure delay fitted between force and position [s] (negative: a lead).
    friction_slope : float or None
        ``F_ss'(v0)`` of the static map at the move's speed [N s/m].
    mean_velocity : float
        Mean velocity of the analysed run [m/s].
    frf : FrequencyResponse
        The H1 estimate.
    fitted : ndarray of bool
        FRF points used by the fit.
    reversals : int
        Velocity reversals in the record.
    window : tuple of float
        Time span analysed [s].
    summary : FitSummary
        Residuals, criteria, warnings.
    correlation : float
        Correlation of the mass and damping estimates.
    static_source : str
        Where the static map came from.
    notes : tuple of str
        What the user should know that is not a warning.
    one_direction : bool
        Whether a one-direction run was analysed (else the whole record).
    model_frf : ndarray or None
        The fitted FRF at ``frf.frequency`` (apparent damping and delay, as measured) [m/N],
        for :meth:`plot`.
    axis : str
        Axis kind (:mod:`ident.units`): on a rotary axis the mass is an inertia [kg m^2], the
        damping in N m s/rad, the FRF in rad/(N m), and the report, the figure and the model
        file name them so (:meth:`on_axis`).
    uncertainty : PlantErrorBudget
        Where the standard errors come from.
    min_coherence : float
        Lowest coherence of a fitted point [-] (the ``min_coherence`` the fit was given).
    """

    parameters: tuple[ParameterEstimate, ...]
    apparent_damping: ParameterEstimate
    delay: ParameterEstimate
    friction_slope: float | None
    mean_velocity: float
    frf: FrequencyResponse
    fitted: NDArray[np.bool_]
    reversals: int
    window: tuple[float, float]
    summary: FitSummary
    correlation: float = math.nan
    static_source: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    one_direction: bool = True
    model_frf: NDArray[np.complex128] | None = None
    axis: str = "linear"
    uncertainty: PlantErrorBudget = field(default_factory=PlantErrorBudget)
    min_coherence: float = MIN_COHERENCE

    def on_axis(self, axis: str) -> PlantFitResult:
        """This result with its units named for an axis kind (the numbers stay as fitted)."""
        if axis == self.axis:
            return self
        return replace(self, parameters=on_axis(self.parameters, axis),
                       apparent_damping=on_axis((self.apparent_damping,), axis)[0], axis=axis)

    def values(self) -> dict[str, float]:
        """Parameter values by name."""
        return {p.name: p.value for p in self.parameters}

    def stderr(self) -> dict[str, float | None]:
        """Standard errors by name."""
        return {p.name: p.stderr for p in self.parameters}

    @property
    def mass(self) -> float:
        """Mass [kg]."""
        return self.values()["mass"]

    @property
    def damping(self) -> float:
        """Damping [N s/m]."""
        return self.values()["damping"]

    def model_response(self, frequency: ArrayLike) -> NDArray[np.complex128]:
        """Fitted FRF (apparent damping and delay, as measured) [m/N]."""
        f = np.asarray(frequency, dtype=float)
        H = zoh_response(f, self.mass, self.apparent_damping.value, self.frf.sample_time)
        return H * np.exp(-1j * 2 * np.pi * f * self.delay.value)

    def report(self) -> str:
        """Human-readable fit report."""
        s = self.summary
        u = unit_system(self.axis)
        f = self.frf.frequency[self.fitted]
        lines = [
            f"plant fit: 1/(mass s^2 + damping s) behind a zero-order hold, H1 estimate "
            f"({self.frf.n_averages} Welch averages, {int(self.fitted.sum())} points with coherence >= "
            f"{self.min_coherence:g} from {f.min():.3g} to {f.max():.3g} Hz)" if len(f) else "plant fit",
            (f"data: {s.source}, {self.window[0]:.3g}-{self.window[1]:.3g} s moving one way at "
             f"{self.mean_velocity:.4g} {u.velocity}; {self.reversals} reversal(s) in the record"
             if self.one_direction else
             f"data: {s.source}, whole record {self.window[0]:.3g}-{self.window[1]:.3g} s analysed: the axis "
             f"reverses {self.reversals} times"),
        ]
        axis = axis_line(self.axis)
        if axis is not None:
            lines.append(axis)
        lines.append("parameters (value +/- standard error):")
        lines += ["  " + p.line() for p in self.parameters]
        lines.append("  " + self.delay.line())
        if self.friction_slope is not None:
            lines.append("  " + self.apparent_damping.line())
            lines.append(f"  friction slope F_ss'(v0) = {self.friction_slope:.5g} {u.damping} at v0 = "
                         f"{self.mean_velocity:.4g} {u.velocity} (from {self.static_source}), "
                         "subtracted from the apparent damping")
        lines.append(f"fit: {s.method}; rms log error {s.rmse:.3g}; condition number {s.condition:.3g}; "
                     f"C(mass, damping) = {self.correlation:.3f}")
        b = self.uncertainty
        if b.residual_stderr:
            residual = f"the residuals' (bin-to-bin correlation factor {b.correlation_factor:.2g})"
            if not b.jackknife_stderr:
                why = ("too few segments for a jackknife" if b.jackknife_groups == 0 else
                       f"no jackknife: {b.jackknife_replicates} of its {b.jackknife_groups} replicate fits succeeded")
                source = f"{residual}; {why}"
            else:
                left = (f"{b.jackknife_groups} groups of the {self.frf.n_averages} segments"
                        if b.jackknife_groups < self.frf.n_averages else f"each of the {self.frf.n_averages} segments")
                source = (f"the larger of {residual} and a jackknife leaving out {left} in turn "
                          f"({b.jackknife_replicates} fits)")
            extra = [f"{b.band_mass:.2g} {u.mass} (half-band disagreement)"] if b.band_mass > 0.0 else []
            if b.integration_mass > 0.0:
                extra.append(f"{b.integration_mass:.2g} {u.mass} (the integration allowance)")
            if b.segments_mass > 0.0:
                extra.append(f"{b.segments_mass:.2g} {u.mass} (disagreement with the default segments)")
            mass_part = (f"the mass's with {' and '.join(extra)} in quadrature" if extra
                         else "the half-band fits of the mass agree" if b.band_compared
                         else "no half-band comparison of the mass (a half with too few points or no fit)")
            if b.band_delay > 0.0:
                mass_part += f"; the delay's with {b.band_delay:.2g} s (half-band disagreement) in quadrature"
            lines.append(f"standard errors: {source}; {mass_part}")
        lines += [f"note: {n}" for n in self.notes]
        lines += [f"warning: {w}" for w in s.warnings]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The model-file document (``model: plant``, ``mass`` and ``damping``)."""
        from ident.modelfile import model_to_dict

        fit = self.summary.to_dict()
        fit.update({
            "apparent_damping": self.apparent_damping.to_dict(),
            "delay": self.delay.to_dict(),
            "friction_slope": self.friction_slope,
            "friction_slope_source": self.static_source or None,
            "mean_velocity": self.mean_velocity,
            "reversals": self.reversals,
            "one_direction": self.one_direction,
            "window_s": list(self.window),
            "frf": {"n_averages": self.frf.n_averages, "n_points_fitted": int(self.fitted.sum()),
                    "f_min_hz": float(self.frf.frequency[self.fitted].min()) if self.fitted.any() else None,
                    "f_max_hz": float(self.frf.frequency[self.fitted].max()) if self.fitted.any() else None,
                    "min_coherence": self.min_coherence, "model": "zero-order hold, 1/(mass s^2 + damping s)"},
            "correlation_mass_damping": self.correlation if math.isfinite(self.correlation) else None,
            "notes": list(self.notes),
            "uncertainty": self.uncertainty.to_dict(),
        })
        doc = model_to_dict(None, plant=self.values(), stderr=self.stderr(), fit=fit, axis=self.axis)
        for p in self.parameters:
            if p.note:
                doc["parameters"][p.name]["note"] = p.note
        return doc

    def fit_label(self) -> str:
        """Legend text of the fitted FRF: the mass and the apparent damping it was drawn with.

        The fitted curve is the FRF as measured, with the apparent damping ``damping +
        F_ss'(v0)``, not the plant's damping of the model file; with a static map the
        friction slope it includes follows.
        """
        u = unit_system(self.axis)
        text = (f"fit: {'inertia' if self.axis == 'rotary' else 'mass'} {self.mass:.4g} {u.mass}, "
                f"apparent damping {self.apparent_damping.value:.3g} {u.damping}")
        if self.friction_slope is not None:
            text += f" (friction slope {self.friction_slope:.3g} {u.damping} included)"
        return text

    def plot(self, ax: Any = None) -> Any:
        """Bode plot of the estimate with the fit, and the coherence below.

        Parameters
        ----------
        ax : sequence of three matplotlib Axes, optional
            Magnitude, phase and coherence axes to draw on (default: a new figure).

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        FitError
            A result without :attr:`model_frf` (not made by :func:`fit_plant`).
        """
        from ident.plotting import axes_figure, inch_margins, log_scale, new_figure
        if self.model_frf is None:
            raise FitError("this plant fit result carries no fitted FRF to draw (make it with fit_plant)")
        frf = self.frf
        size = (8.0, 8.0)
        # Fixed margins (no constrained layout measuring every text twice): the labels are
        # known, the tick labels short (powers of ten, angles, 0-1), the legend inside.
        fig, grid = (new_figure(3, 1, size=size, sharex=True, height_ratios=[3, 2, 1],
                                margins=inch_margins(size, 3, 1, left=0.95, right=0.2, bottom=0.55, top=0.4,
                                                     hgap=0.2))
                     if ax is None else axes_figure(ax, need=3, panels="magnitude, phase, coherence"))
        axes = list(grid[:, 0])
        f = frf.frequency
        used = self.fitted
        model = self.model_frf
        shown = f <= 0.45 / frf.sample_time
        axes[0].loglog(f, np.abs(frf.response), ".", ms=2, color="0.6", label="H1 estimate")
        axes[0].loglog(f[used], np.abs(frf.response[used]), "o", ms=3, color="C0", label="fitted points")
        axes[0].loglog(f[shown], np.abs(model[shown]), "-", color="C3", label=self.fit_label())
        axes[0].set_ylabel(f"|H| [{render_unit('m/N', self.axis)}]")
        axes[0].legend(fontsize=8)

        def phase(h: NDArray[np.complex128]) -> NDArray[np.float64]:
            return np.mod(np.degrees(np.angle(h)), 360.0) - 360.0  # in [-360, 0): a mass sits at -180

        axes[1].semilogx(f, phase(frf.response), ".", ms=2, color="0.6")
        axes[1].semilogx(f[used], phase(frf.response[used]), "o", ms=3, color="C0")
        # The fitted line unwrapped, cut where it leaves the panel (no vertical jump at -360).
        line = np.degrees(np.unwrap(np.angle(model[shown])))
        line = line - 360.0 * np.floor((line[0] + 360.0) / 360.0) if line.size else line
        axes[1].semilogx(f[shown], np.where(line >= -360.0, line, np.nan), "-", color="C3")
        axes[1].set_ylabel("phase [deg]")
        axes[1].set_ylim(-360, 0)
        axes[2].semilogx(f, frf.coherence, "-", color="C2")
        axes[2].set_ylim(0, 1.05)
        axes[2].set_ylabel("coherence [-]")
        axes[2].set_xlabel("frequency [Hz]")
        for a in axes:
            log_scale(a, "x")
            a.grid(True, which="both", alpha=0.3)
        log_scale(axes[0], "y")
        fig.suptitle("plant FRF: torque to angle" if self.axis == "rotary" else "plant FRF: force to position")
        return fig


def _log_sigma(coherence: NDArray[np.float64], n_averages: int) -> NDArray[np.float64]:
    """Standard deviation of ``log H`` from the coherence [-].

    ``sqrt((1 - coh) / (2 n coh))`` for ``n`` Welch averages (Bendat and Piersol), at least
    ``1e-4``: the random error of the H1 estimate alone (no leakage, no model error).
    """
    coh = np.clip(coherence, 0.0, 0.9999)
    sig = np.sqrt((1.0 - coh) / (2.0 * max(n_averages, 1) * coh))
    return np.asarray(np.maximum(sig, 1e-4), dtype=np.float64)


def _log_residual(frequency: NDArray[np.float64], response: NDArray[np.complex128], mass: float, damping: float,
                  delay: float, sample_time: float) -> NDArray[np.complex128]:
    """``log H - log H_model`` (phase wrapped to [-pi, pi)) [-]."""
    r = np.log(response) - np.log(zoh_response(frequency, mass, max(damping, 0.0), sample_time)) \
        + 1j * 2 * np.pi * frequency * delay
    return np.asarray(r.real + 1j * ((r.imag + np.pi) % (2 * np.pi) - np.pi), dtype=np.complex128)


def _fit_log(
    frequency: NDArray[np.float64], response: NDArray[np.complex128], sigma: NDArray[np.float64],
    sample_time: float, x0: tuple[float, ...], fit_delay: bool, damping: float | None = None,
) -> LeastSquaresResult:
    """Weighted NLS of ``log H`` in ``(mass, damping[, delay])``, the mass on a log scale;
    with ``damping`` given [N s/m], the damping is held at it and the fit is in ``(mass[, delay])``.

    The residuals are the real and imaginary parts of ``log H - log H_model`` (phase
    wrapped) over ``sigma``, the standard deviation of ``log H`` at each point.
    """
    f, T = frequency, sample_time
    m0, d0 = x0[0], x0[1]
    d_scale = max(abs(d0), m0 * 2 * np.pi * float(f.min()) * 0.01, 1e-9)
    names = tuple(n for n in ("mass", "damping", "delay")[:3 if fit_delay else 2] if n != "damping" or damping is None)
    weight = 1.0 / np.concatenate([sigma, sigma])

    def res(x: NDArray[np.float64]) -> NDArray[np.float64]:
        v = dict(zip(names, x))
        r = _log_residual(f, response, v["mass"], v.get("damping", damping or 0.0), v.get("delay", 0.0), T)
        return np.concatenate([r.real, r.imag]) * weight

    start = {"mass": m0, "damping": max(d0, 0.0), "delay": x0[2] if len(x0) > 2 else 0.0}
    lo = {"mass": math.exp(-30.0), "damping": 0.0, "delay": -np.inf}
    hi = {"mass": math.exp(30.0), "damping": np.inf, "delay": np.inf}
    scale = {"mass": 1.0, "damping": d_scale, "delay": T}
    sol = fit_least_squares(res, [start[n] for n in names], lower=[lo[n] for n in names], upper=[hi[n] for n in names],
                            names=names, log_scale=("mass",), scale=[scale[n] for n in names], scale_covariance=True,
                            bound_tolerance=1e-9, x_scale="jac", tr_solver="exact", xtol=1e-12, ftol=1e-12,
                            gtol=1e-12, max_nfev=500)
    if sol.status <= 0:
        raise FitError(f"the plant fit did not converge ({sol.message})")
    return sol


def _fitted_bins(frf: FrequencyResponse, min_coherence: float, top: float) -> tuple[NDArray[np.bool_], int]:
    """The FRF bins the fit uses, and the number of excited lines of a line spectrum (0 otherwise)."""
    excited, lines = excited_bins(frf.input_psd)
    mask = (frf.coherence >= min_coherence) & excited & (frf.frequency <= top) & np.isfinite(frf.response)
    mask &= frf.frequency >= 2.0 * frf.frequency[0]  # leave out the first bins (window leakage of the detrend)
    return mask, int(excited.sum()) if lines else 0


def _fit_frf(frf: FrequencyResponse, mask: NDArray[np.bool_], fit_delay: bool, where: str
             ) -> tuple[LeastSquaresResult, NDArray[np.float64], float]:
    """The fit of ``frf`` at the bins ``mask``: solution (inflated), ``sigma`` of ``log H``, inflation factor."""
    # linear start from 1/H = -m w^2 + j d w (continuous, low frequencies)
    w = 2 * np.pi * frf.frequency[mask]
    inv = 1.0 / frf.response[mask]
    m0 = float(np.sum(-inv.real * w**2) / np.sum(w**4))
    d0 = float(np.sum(inv.imag * w) / np.sum(w**2))
    if not (m0 > 0):
        raise FitError(f"{where}: the FRF does not look like a mass (negative real part of 1/H); no plant fit")
    sigma = _log_sigma(frf.coherence[mask], frf.n_averages)
    sol = _fit_log(frf.frequency[mask], frf.response[mask], sigma, frf.sample_time, (m0, max(d0, 0.0)), fit_delay)
    # Neighbouring bins of a Hann-windowed estimate share their errors, and a model error is
    # smooth in frequency: the residuals' correlation, real and imaginary parts apart.
    half = len(sol.residual) // 2
    factor = max(correlation_inflation(sol.residual[:half])[0], correlation_inflation(sol.residual[half:])[0])
    return sol.inflate(factor), sigma, factor


def _mass_fit(dataset: Dataset, start: int, stop: int, nperseg: int, min_coherence: float, top: float,
              fit_delay: bool, where: str) -> tuple[float, float] | None:
    """Mass [kg] and its residual standard error of the fit at segment length ``nperseg``
    (None when that FRF has too few coherent points or its fit fails)."""
    frf = estimate_frf(dataset, start, stop, nperseg)
    mask, _ = _fitted_bins(frf, min_coherence, top)
    if int(mask.sum()) < MIN_FRF_POINTS:
        return None
    try:
        sol = _fit_frf(frf, mask, fit_delay, where)[0]
    except FitError:
        return None
    se = sol.stderr_of("mass")
    return None if se is None else (float(sol.as_dict()["mass"]), float(se))


def _segment_length(n: int, nperseg: int | None) -> int:
    """Welch segment length of :func:`estimate_frf` for ``n`` samples [samples]."""
    if nperseg is None:
        nperseg = 1 << int(math.floor(math.log2(max(n / 3.5, 2))))
        nperseg = int(min(nperseg, 8192))
    return int(nperseg)


def _segment_spectra(dataset: Dataset, start: int, stop: int, nperseg: int, bins: NDArray[np.bool_]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128]]:
    """``S_ff``, ``S_xx`` and ``S_fx`` of each Welch segment of :func:`estimate_frf` at ``bins`` (rows: segments).

    Their mean over the segments is the Welch estimate (to rounding), for the
    leave-segments-out jackknife.
    """
    x = np.asarray(dataset.position[start:stop], dtype=float)
    f = np.asarray(dataset.force[start:stop], dtype=float)
    fs = 1.0 / dataset.sample_time
    keep = np.flatnonzero(bins) + 1  # estimate_frf drops the zero frequency
    _, Sff, Sxx, Sfx = segment_spectra(f, x, fs, nperseg)
    return Sff[:, keep], Sxx[:, keep], Sfx[:, keep]


def _jackknife(dataset: Dataset, start: int, stop: int, nperseg: int, frf: FrequencyResponse,
               mask: NDArray[np.bool_], min_coherence: float, sol: LeastSquaresResult, fit_delay: bool
               ) -> tuple[dict[str, float], int, int]:
    """Delete-a-group jackknife standard errors of the fit over the Welch segments.

    What differs from segment to segment (a start-up transient in the first ones, an
    excitation switched on inside one, drift, the leakage of each) moves the estimate; the
    residual covariance does not see it. Each replicate is the whole estimate without one
    segment: its own H1, coherence, weights and coherent points (the fitted ones of the
    full record that stay coherent). More than ``MAX_JACKKNIFE_GROUPS`` segments are left
    out in that many groups of neighbours. A replicate whose fit fails counts as missing:
    the variance is ``(g - 1) / k`` times the replicates' sum of squares for ``k`` of ``g``
    groups (``(g - 1) / g`` when all succeed).

    Returns
    -------
    stderr : dict of str to float
        By name (empty with fewer than ``MIN_JACKKNIFE_SEGMENTS`` segments or usable replicates).
    groups, replicates : int
        Groups left out in turn, and the replicates that gave a fit (0, 0: none tried).
    """
    Sff, Sxx, Sfx = _segment_spectra(dataset, start, stop, nperseg, mask)
    n = len(Sff)
    if n < MIN_JACKKNIFE_SEGMENTS:
        return {}, 0, 0
    f = frf.frequency[mask]
    total = (Sff.sum(axis=0), Sxx.sum(axis=0), Sfx.sum(axis=0))
    groups = np.array_split(np.arange(n), min(n, MAX_JACKKNIFE_GROUPS))
    draws = []
    for group in groups:
        ff, xx = total[0] - Sff[group].sum(axis=0), total[1] - Sxx[group].sum(axis=0)
        fx = total[2] - Sfx[group].sum(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            H, coh = fx / ff, np.abs(fx) ** 2 / (ff * xx)
        use = np.isfinite(H) & (np.nan_to_num(coh) >= min_coherence)
        if int(use.sum()) < MIN_FRF_POINTS:
            continue
        try:
            draws.append(_fit_log(f[use], H[use], _log_sigma(coh[use], n - len(group)), frf.sample_time,
                                  tuple(sol.values), fit_delay).values)
        except FitError:
            continue
    g, k = len(groups), len(draws)
    if k < MIN_JACKKNIFE_SEGMENTS:
        return {}, g, k
    d = np.array(draws)
    se = np.sqrt((g - 1) / k * np.sum((d - d.mean(axis=0)) ** 2, axis=0))
    return {name: float(v) for name, v in zip(sol.names, se)}, g, k


def _band_terms(frequency: NDArray[np.float64], response: NDArray[np.complex128], sigma: NDArray[np.float64],
                sample_time: float, sol: LeastSquaresResult, fit_delay: bool, factor: float) -> dict[str, float] | None:
    """Systematic standard errors of the mass [kg] and the delay [s] from the fits to the lower
    and upper half-bands (``mass``, and ``delay`` when it is fitted).

    A model that is not the truth (a current loop, a simulator's or drive's own
    integration, a resonance) makes the mass depend on the band, and a lag that the pure
    delay stands for makes the delay depend on it (a lag's phase grows slower than a delay's).
    Half the difference of the two halves' values, beyond what their own random errors explain
    (their standard errors inflated by the full fit's bin-to-bin correlation ``factor``), is
    taken as a systematic standard error: ``sqrt(max(0, (dp / 2)^2 - factor (se_lo^2 + se_hi^2) / 4))``
    (the moments' estimate: ``E[(dp / 2)^2] = b^2 + factor (se_lo^2 + se_hi^2) / 4``). A gain
    error common to the whole band cannot show here. The damping is not split: it lives in
    the lowest points only, so each half is fitted with it held at the full fit's value (free,
    it runs to its bound in the upper half, and the delay takes its phase). A parameter that a
    half leaves without a standard error (at a bound) is not compared: its term is 0. None
    when a half has fewer than ``MIN_FRF_POINTS`` points or does not converge (not compared).
    """
    split = float(np.median(frequency))
    halves = []
    for part in (frequency <= split, frequency > split):
        if int(part.sum()) < MIN_FRF_POINTS:
            return None
        try:
            halves.append(_fit_log(frequency[part], response[part], sigma[part], sample_time, tuple(sol.values),
                                   fit_delay, damping=float(sol.values[1])))
        except FitError:
            return None
    terms = {}
    for name in ("mass", "delay") if fit_delay else ("mass",):
        (lo, se_lo), (hi, se_hi) = ((float(h.values[h.names.index(name)]), h.stderr_of(name)) for h in halves)
        if se_lo is None or se_hi is None:
            terms[name] = 0.0
            continue
        excess = (0.5 * (lo - hi)) ** 2 - 0.25 * factor * (se_lo**2 + se_hi**2)
        terms[name] = math.sqrt(excess) if excess > 0.0 else 0.0
    return terms


def _gap_free(dataset: Dataset, start: int, stop: int, warnings: list[str]) -> tuple[int, int, str]:
    """The part of the samples ``start:stop`` the FRF is estimated on, given the gaps of the time grid.

    The Welch FFT assumes a uniform grid: a gap (samples missing,
    :func:`~ident.data.dataset.time_gaps`) is a jump of the force and the position that
    no mass explains. Without a gap the range is kept. With gaps the longest stretch
    without one is taken when it holds ``MIN_RUN_FRACTION`` of the record; else the range
    is kept. Either way a warning naming the gaps goes into ``warnings``.

    Returns
    -------
    start, stop : int
        The range to analyse.
    cause : str
        With gaps, the phrase naming them for a failed fit's message (else empty).
    """
    from ident.data.dataset import describe_gaps, time_gaps

    t = np.asarray(dataset.time, dtype=float)
    gaps = [g for g in time_gaps(t) if start <= g[0] < stop - 1]
    if not gaps:
        return start, stop, ""
    missing = sum(g[2] for g in gaps)
    found = (f"{missing} sample{'s' if missing != 1 else ''} of the {dataset.sample_time:.4g} s grid missing "
             f"{describe_gaps(gaps)}")
    edges = [start] + [g[0] + 1 for g in gaps] + [stop]
    a, b = max(zip(edges[:-1], edges[1:]), key=lambda r: r[1] - r[0])
    if b - a >= MIN_RUN_FRACTION * dataset.n_samples:
        warnings.append(f"the time grid of the analysed window is not uniform ({found}): the Welch FFT assumes a "
                        f"uniform grid, so only its longest stretch without a gap, {t[a]:.6g}-{t[b - 1]:.6g} s, is "
                        "analysed")
        return a, b, (f"the record has gaps ({found}); only its longest stretch without one, {t[a]:.6g}-"
                      f"{t[b - 1]:.6g} s, was analysed: a stretch cut from the middle of a move may start or end "
                      "off the excitation's pattern; fill the missing samples or record without gaps")
    warnings.append(f"the time grid of the analysed window is not uniform ({found}) and no stretch without a gap holds "
                    f"{100 * MIN_RUN_FRACTION:.0f} % of the record: the Welch FFT, which assumes a uniform grid, sees "
                    "a jump of the force and the position at each gap, which biases the FRF; fill the missing samples "
                    "or record without gaps")
    return start, stop, (f"the time grid has gaps ({found}), where the Welch FFT, which assumes a uniform grid, sees "
                         "jumps of the force and the position that no plant explains; fill the missing samples or "
                         "record without gaps")


def position_quantum(position: ArrayLike) -> float | None:
    """The step [m] a quantised position (an encoder's count) moves in, or None when it is not quantised.

    Quantised: every sample-to-sample change is a whole number of the smallest nonzero
    change (to 0.1 %), over at least 100 changes. A record that never moves by a single
    step (no standstill or slow part) is not seen as quantised.

    Examples
    --------
    >>> x = np.cumsum(np.tile([0, 1, 3, 250], 100)) * 1e-8  # counts of a 10 nm encoder
    >>> round(position_quantum(x) * 1e9, 6)
    10.0
    >>> position_quantum(np.linspace(0.0, 1e-3, 500) ** 1.5) is None
    True
    """
    d = np.abs(np.diff(np.asarray(position, dtype=float)))
    d = d[d > 0.0]
    if d.size < 100:
        return None
    q = float(np.min(d))
    ratio = d / q
    return q if bool(np.all(np.abs(ratio - np.round(ratio)) < 1e-3)) else None


def _quantisation_cause(quantum: float | None, axis: str) -> str:
    """The likely cause of a failed fit on a quantised position (empty when it is not quantised)."""
    if quantum is None:
        return ""
    step = unit_system(axis).render("um")
    return (f"the position is quantised in steps of {quantum * 1e6:.3g} {step} (an encoder's count): with little "
            "noise in the loop to dither it, the quantisation error is a deterministic signal whose tones the "
            "feedback puts into the force, coherent with the position but not through the plant, and they vary from "
            "Welch segment to segment (the likely cause when the record is already a multisine on a constant-velocity "
            "move); a record with noise in the loop, or a finer encoder, avoids it")


def _check_plausible(where: str, mass: float, mass_se: float | None, rms_log: float, n_points: int,
                     reversals: int, axis: str = "linear", cause: str = "") -> None:
    """Refuse a plant the record does not determine (FitError with the reason).

    ``cause``, when given, is the likely reason that replaces the advice on the excitation
    (gaps of the time grid, a quantised position).

    Examples
    --------
    >>> _check_plausible("rec.csv", 20.0, 0.01, 0.06, 89, 0)
    >>> _check_plausible("rec.csv", 2e-4, 1.2e3, 0.34, 12, 4)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.FitError: rec.csv: the record does not determine the plant: mass 0.0002 +/- 1.2e+03 kg (relative
        standard error 6e+08 %, at most 10 % accepted); the axis reverses 4 times in the analysed record, where
        pre-sliding friction shapes the response; excite with a multisine (or broadband force) riding on a
        constant-velocity move
    """
    hint = (f"; the axis reverses {reversals} times in the analysed record, where pre-sliding friction shapes the "
            "response" if reversals else "")
    advice = (f"; {cause}" if cause else
              "; excite with a multisine (or broadband force) riding on a constant-velocity move")
    rel = None if mass_se is None else abs(mass_se / mass)
    kg = unit_system(axis).mass
    if rel is None or not rel <= MAX_MASS_RELATIVE_STDERR:
        what = (f"mass {mass:.4g} {kg} without a standard error (singular Jacobian)" if mass_se is None or rel is None
                else f"mass {mass:.4g} +/- {mass_se:.2g} {kg} (relative standard error {100 * rel:.2g} %")
        raise FitError(f"{where}: the record does not determine the plant: {what}, at most "
                       f"{100 * MAX_MASS_RELATIVE_STDERR:.0f} % accepted{')' if mass_se is not None else ''}"
                       f"{hint}{advice}")
    if not rms_log <= MAX_RMS_LOG_ERROR:
        # A record that is already the advised excitation fails here for a force the model lacks.
        lacking = ("; or a force no mass explains is in the record: a position force (cogging: give a static file "
                   "fitted with --position-force, whose g(x) is then subtracted) or the pre-sliding of reversals")
        raise FitError(f"{where}: the FRF does not follow 1/(mass s^2 + damping s): rms log error {rms_log:.2g} over "
                       f"{n_points} points (at most {MAX_RMS_LOG_ERROR:g} accepted; the fit gave mass {mass:.4g} {kg})"
                       f"{hint}{advice}{lacking}")


def fit_plant(
    dataset: Dataset,
    *,
    static: StaticMap | None = None,
    static_source: str = "",
    nperseg: int | None = None,
    min_coherence: float = MIN_COHERENCE,
    f_max: float | None = None,
    fit_delay: bool = True,
    integration_allowance: bool = False,
    position_force: PositionForce | None = None,
) -> PlantFitResult:
    """Fit the axis plant ``1 / (mass s^2 + damping s)`` to the FRF of a record.

    Parameters
    ----------
    dataset : Dataset
        Record of a force excitation (e.g. a multisine on a constant-velocity move).
    static : StaticMap, optional
        Static friction map; its slope at the move's speed is subtracted from the
        apparent damping to give the plant's damping.
    static_source : str
        Where ``static`` comes from, for the report.
    nperseg : int, optional
        Welch segment length (see :func:`estimate_frf`).
    min_coherence : float
        Lowest coherence of a fitted point [-].
    f_max : float, optional
        Highest fitted frequency [Hz] (default 0.4 times the sample rate).
    fit_delay : bool
        Also fit a pure delay ``exp(-j w tau)`` between the recorded force and position
        (computation and measurement delays of a drive; without it such a phase error is
        read as damping). A first-order lag ``1 / (1 + s tau)`` of the drive (a current loop)
        is not a delay: its phase grows slower and its gain falls, so the fitted delay takes
        only part of ``tau`` and the mass comes out higher (a 0.27 ms lag on the realistic
        axis' 3-200 Hz multisine: the delay 0.09 ms, a third of it; the mass 0.6 % higher).
    integration_allowance : bool
        The record comes from a simulator that steps the damping within a sample (on the
        velocity at its start, or at its end): such a record is the FRF of this model with
        the mass lower (higher) by ``c T / 2``, ``c`` the apparent damping, a gain no
        residual shows, so the mass's standard error takes ``c T / (2 sqrt 3)`` in
        quadrature [kg]. Off for a drive, whose damping acts continuously.
    position_force : PeriodicForce or TabulatedForce, optional
        A force ``g(x)`` [N] of the axis' position (cogging, a cable), as fitted by the
        static fit: it is subtracted from the record's force before the FRF. On a move at
        speed ``v0`` a periodic ``g`` of pitch ``p`` is a force at ``v0 / p`` Hz and its
        harmonics, inside the band, that no mass explains.

    Returns
    -------
    PlantFitResult

    Raises
    ------
    InputError
        Not a :class:`~ident.data.dataset.Dataset` or a ``static`` that is not a static map;
        a record without motion, too short or one the file readers would refuse
        (:meth:`~ident.data.dataset.Dataset.check`), a bad ``nperseg`` or ``min_coherence``, or
        fewer than ``MIN_FRF_POINTS`` coherent FRF points at excited frequencies (no
        broadband excitation).
    FitError
        The fit does not converge, or gives an implausible plant: a relative standard
        error of the mass above ``MAX_MASS_RELATIVE_STDERR``, or an rms ``log H`` error
        above ``MAX_RMS_LOG_ERROR`` (the FRF is not that of a mass, e.g. a record
        without excitation of its own, or one where friction dominates).

    Examples
    --------
    >>> from ident.models.static import CoulombViscous
    >>> rng = np.random.default_rng(1)
    >>> t = np.arange(0.0, 20.0, 1e-3); u = 20.0 + 5.0 * rng.normal(0, 1, t.size)
    >>> x = np.zeros_like(t); v = 0.0
    >>> for k in range(len(t) - 1):
    ...     acc = (u[k] - 10.0 * v - 18.0) / 10.0
    ...     x[k + 1] = x[k] + 1e-3 * v + 0.5e-6 * acc
    ...     v += 1e-3 * acc
    >>> record = Dataset(time=t, position=x, force=u)
    >>> res = fit_plant(record, static=CoulombViscous(18.0, 10.0), integration_allowance=True)
    >>> bool(abs(res.mass - 10.0) < 0.05)
    True

    The axis starts from rest (it accelerates to 0.2 m/s through the record), and the
    loop above lets the damping act on the velocity at the start of each sample, which
    reads as a mass lower by ``c T / 2`` (5 g): the segment jackknife carries the first,
    ``integration_allowance`` the second, and the damping's corner ``c / (2 pi m)`` =
    0.16 Hz below the first fitted point (1 Hz) is warned about:

    >>> m, c = res.parameters[0], res.apparent_damping
    >>> bool(abs(m.value - 10.0) < 3 * m.stderr), bool(abs(c.value - 10.0) < 3 * c.stderr)
    (True, True)
    >>> any("damping is poorly determined" in w for w in res.summary.warnings)
    True
    """
    require_dataset(dataset, "fit_plant")
    for flag, value in (("fit_delay", fit_delay), ("integration_allowance", integration_allowance)):
        check_flag(value, flag)
    if not isinstance(static_source, str):
        raise InputError(f"The 'static_source' parameter must be a str. Got {static_source!r} instead.")
    if f_max is not None:
        positive(f_max, "f_max", "Hz")
    if not is_real(min_coherence):
        raise InputError(f"The 'min_coherence' parameter must be in (0, 1). Got {min_coherence!r} instead.")
    if static is not None and not callable(getattr(static, "force", None)):
        raise InputError(f"fit_plant: the 'static' parameter must be a static friction map (e.g. the model of "
                         f"fit_static, or read_model(path).model.static) or None; got {type(static).__name__}")
    where = dataset.source or "record"
    axis = getattr(dataset, "axis", "linear")
    u = unit_system(axis)
    x = np.asarray(dataset.position, dtype=float)
    removed = ""
    if position_force is not None:
        g = position_force.force(x)
        dataset = replace(dataset, force=np.asarray(dataset.force, dtype=float) - g)
        rms_g = float(np.sqrt(np.mean(g**2)))
        removed = f"the position force g(x) subtracted from the force ({rms_g:.3g} {u.force} rms)"
    if float(np.ptp(x)) == 0.0:
        raise InputError(f"{where}: column 'position' is constant ({x[0]:g} {u.position}): the axis never moves, so "
                         "the record holds no frequency response")
    dataset.check()
    if not (0.0 < min_coherence < 1.0):
        raise InputError(f"The 'min_coherence' parameter must be in (0, 1). Got {min_coherence!r} instead.")
    n = dataset.n_samples
    start, stop, reversals, v = one_direction_window(dataset)
    warnings: list[str] = []
    notes: list[str] = [removed] if removed else []
    if stop - start < MIN_RUN_FRACTION * n:
        start, stop = 0, n
    whole = (start, stop) == (0, n)
    one_direction = not (reversals > 0 and whole)  # else the whole record, reversals and all, is analysed
    if not one_direction:
        warnings.append(f"the axis reverses {reversals} times in the analysed record: pre-sliding friction biases "
                        "the FRF (mass typically 10-30 % low); excite with a multisine riding on a constant-velocity "
                        "move instead")
    elif reversals > 0:
        notes.append(f"the record reverses {reversals} times; only the longest one-direction run "
                     f"({dataset.time[start]:.3g}-{dataset.time[stop - 1]:.3g} s) is analysed")
    start, stop, gap_cause = _gap_free(dataset, start, stop, warnings)
    if nperseg is not None and not (isinstance(nperseg, (int, np.integer)) and not isinstance(nperseg, bool)
                                    and 32 <= nperseg <= stop - start):
        # one bound, the analysed part's: the whole record's would be refused below anyway
        raise InputError(f"The 'nperseg' parameter must be an int in [32, {stop - start}] (the samples of the "
                         f"analysed {'whole record' if whole else 'one-direction run'} of {where}). "
                         f"Got {nperseg!r} instead.")
    frf = estimate_frf(dataset, start, stop, nperseg)
    default_length = _segment_length(stop - start, None)
    fs = 1.0 / frf.sample_time
    top = 0.4 * fs if f_max is None else float(f_max)
    mask, excited_lines = _fitted_bins(frf, min_coherence, top)
    if excited_lines:
        chosen = frf.frequency[mask]
        span = f" from {chosen.min():.3g} to {chosen.max():.3g} Hz" if chosen.size else ""
        notes.append(f"line spectrum (multisine): only bins where the force has a line are fitted; {excited_lines} "
                     f"bins stand 10x above the force spectrum's median (the excitation's lines and any other peak of "
                     f"the force), {int(mask.sum())} of them with coherence >= {min_coherence:g}{span} (searched "
                     f"from {2.0 * frf.frequency[0]:.3g} to {top:.3g} Hz)")
    if int(mask.sum()) < MIN_FRF_POINTS:
        short = (f"; or the Welch segments of {nperseg} samples are too short for the band (the default is "
                 f"{default_length})" if nperseg is not None else "")
        cause = gap_cause or ("the force does not excite the position over a band (a broadband or multisine force "
                              f"excitation is needed){short}")
        raise InputError(f"{where}: only {int(mask.sum())} FRF points at excited frequencies have a coherence >= "
                         f"{min_coherence:g} (need at least {MIN_FRF_POINTS}); {cause}")
    try:
        sol, sigma, factor = _fit_frf(frf, mask, fit_delay, where)
    except FitError as error:
        if not gap_cause:
            raise
        raise FitError(f"{error}; {gap_cause}") from None
    fitted = sol.as_dict()
    m, d_app, tau = fitted["mass"], fitted["damping"], fitted.get("delay", 0.0)
    d_at_zero = "damping" in sol.at_bound
    cov, cond, res = sol.covariance, sol.condition, sol.residual
    residual_se = {name: sol.stderr_of(name) for name in sol.names}
    jack, groups, replicates = _jackknife(dataset, start, stop, _segment_length(stop - start, nperseg), frf, mask,
                                          min_coherence, sol, fit_delay)
    compared = _band_terms(frf.frequency[mask], frf.response[mask], sigma, frf.sample_time, sol, fit_delay, factor)
    band, band_delay = (0.0, 0.0) if compared is None else (compared["mass"], compared.get("delay", 0.0))

    def larger(name: str) -> float | None:
        se = residual_se[name]
        return None if se is None else max(se, jack.get(name, 0.0))

    # A simulator that steps the damping on the velocity at the start (end) of each sample gives
    # the FRF of this model with the mass lower (higher) by damping T / 2, a pure gain the record
    # cannot tell from a mass: asked for, the mass carries that span as a uniform uncertainty.
    integration = float(d_app) * frf.sample_time / (2.0 * math.sqrt(3.0)) if integration_allowance else 0.0
    m_stat, d_se = larger("mass"), larger("damping")
    segments = 0.0
    if nperseg is not None and nperseg < default_length and m_stat is not None:
        other = _mass_fit(dataset, start, stop, default_length, min_coherence, top, fit_delay, where)
        if other is not None and abs(m - other[0]) > 3.0 * math.hypot(m_stat, other[1]):
            segments = abs(m - other[0])
            warnings.append(f"with segments of {nperseg} samples the mass is {m:.5g} {u.mass}, with the default "
                            f"{default_length} {other[0]:.5g} +/- {other[1]:.2g}: segments this short bias the FRF at "
                            f"its lowest fitted lines (leakage); the difference is in the mass's standard error "
                            f"(use longer segments)")
    m_se = None if m_stat is None else math.sqrt(m_stat**2 + band**2 + integration**2 + segments**2)
    tau_stat = larger("delay") if fit_delay else None
    tau_se = None if tau_stat is None else math.hypot(tau_stat, band_delay)
    budget = PlantErrorBudget(factor, residual_se, jack, groups, replicates, band, compared is not None, integration,
                              segments, band_delay)
    if replicates < groups:
        notes.append(f"{groups - replicates} of the jackknife's {groups} replicate fits failed (too few coherent "
                     "points without their segments, or no convergence); they count as missing in its standard errors")
    corr = float(cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1])) if (cov is not None and m_se and d_se) else math.nan
    v0 = float(np.mean(v[start:stop]))
    slope = None
    if static is not None:
        dv = max(1e-6 * abs(v0), 1e-9)
        slope = float((static.force(v0 + dv) - static.force(v0 - dv)) / (2 * dv))
    apparent = ParameterEstimate("damping_apparent", float(d_app), d_se, DAMPING_SPEC.unit,
                                 "damping seen by the FRF: plant damping + friction slope at the move's speed",
                                 note=f"at the bound 0 {u.damping}: no standard error" if d_at_zero else "")
    delay = ParameterEstimate("delay", float(tau), tau_se, "s",
                              DELAY_DESCRIPTION,
                              fixed=not fit_delay, note="" if fit_delay else "not fitted")
    if slope is not None:
        plant_d = float(d_app - slope)
        note = "apparent damping minus the friction slope"
        if plant_d < 0.0:
            sigmas = (f"{-plant_d / d_se:.1f} standard errors below 0" if d_se
                      else "the apparent damping it comes from has no standard error")
            warnings.append(f"the plant damping estimate {plant_d:.4g} {u.damping} is negative ({sigmas}); the "
                            "model file holds 0 (a plant damping cannot be negative)")
            note = f"estimate {plant_d:.4g} {u.damping} is below 0: written as 0"
            plant_d = 0.0
        damping = ParameterEstimate("damping", plant_d, d_se, DAMPING_SPEC.unit, DAMPING_SPEC.description, note=note)
    else:
        damping = ParameterEstimate("damping", float(d_app), d_se, DAMPING_SPEC.unit, DAMPING_SPEC.description,
                                    note="apparent: includes the friction slope F_ss'(v0)"
                                         + (f"; at the bound 0 {u.damping}: no standard error" if d_at_zero else ""))
        if one_direction:
            warnings.append("no static friction map given: the damping includes the viscous friction slope at the "
                            "move's speed; give a fitted static map (--static FILE; static= in Python) to separate "
                            "them")
    mass = ParameterEstimate("mass", float(m), m_se, MASS_SPEC.unit, MASS_SPEC.description)
    f_lo = float(frf.frequency[mask].min())
    if d_at_zero:
        warnings.append(f"the apparent damping ended at its bound 0 {u.damping}: the fitted band (from {f_lo:.3g} Hz) "
                        "shows no damping, so the damping is not determined by this record and has no standard "
                        "error; excite lower frequencies (a longer record, longer segments) to determine it")
    corner = float(d_app) / (2.0 * math.pi * float(m))
    if 0.0 < corner < f_lo and not d_at_zero:
        if not d_se:
            se_text = "it has no standard error"
        else:
            by_segments = jack.get("damping", 0.0) >= (residual_se["damping"] or 0.0)
            source = "the scatter over the Welch segments" if by_segments else "the residuals' scatter"
            se_text = f"its standard error, {d_se:.2g} {u.damping} ({100 * d_se / d_app:.2g} %), is {source}"
        warnings.append(f"the damping is poorly determined by the excited band: its corner damping / (2 pi mass) = "
                        f"{corner:.3g} Hz lies below the lowest fitted frequency {f_lo:.3g} Hz, where it shows only as "
                        f"a phase lead of {corner / f_lo:.2g} rad, so an unmodelled lag of 0.01 rad there moves it by "
                        f"{100 * 0.01 * f_lo / corner:.2g} %; {se_text}; excite below the corner (a longer record) to "
                        "determine it")
    quarter = max((stop - start) // 4, 1)
    v_first, v_last = float(np.mean(v[start:start + quarter])), float(np.mean(v[stop - quarter:stop]))
    if abs(v_last - v_first) > 0.1 * abs(v0) and one_direction:
        carried = ("the jackknife over the Welch segments carries what that changes into the standard errors" if jack
                   else "no jackknife carries what that changes into the standard errors (too few segments or "
                   "replicate fits)")
        notes.append(f"the velocity is not steady in the analysed window ({v_first:.3g} {u.velocity} in its first "
                     f"quarter, {v_last:.3g} in its last: a start-up or a drift); {carried}")
    rss = float(np.sum(res**2))
    n_res = len(res)
    aic, bic = information_criteria(rss, n_res, 3 if fit_delay else 2)
    mf = frf.response[mask]
    log_err = np.log(mf / zoh_response(frf.frequency[mask], m, d_app, frf.sample_time)) \
        + 1j * 2 * np.pi * frf.frequency[mask] * tau
    rms = float(np.sqrt(np.mean(np.abs(log_err) ** 2)))
    cause = gap_cause or _quantisation_cause(position_quantum(dataset.position), axis)
    _check_plausible(where, m, m_se, rms, int(mask.sum()), reversals if whole else 0, axis, cause)
    summary = FitSummary(method="weighted nonlinear least squares on log H (weights from the coherence)",
                         n_samples=int(mask.sum()), rmse=rms, rss=rss, aic=aic, bic=bic, condition=cond,
                         source=where, warnings=tuple(warnings))
    result = PlantFitResult(
        parameters=(mass, damping), apparent_damping=apparent, delay=delay, friction_slope=slope, mean_velocity=v0,
        frf=frf, fitted=mask, reversals=reversals,
        window=(float(dataset.time[start]), float(dataset.time[stop - 1])), summary=summary, correlation=corr,
        static_source=static_source, notes=tuple(notes), one_direction=one_direction,
        uncertainty=budget, min_coherence=float(min_coherence))
    return replace(result, model_frf=result.model_response(frf.frequency)).on_axis(axis)
