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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.dataset import Dataset
from ident.data.filters import cross_spectral_density
from ident.errors import FitError, InputError
from ident.fitting.lsq import LeastSquaresResult, fit_least_squares
from ident.fitting.results import FitSummary, ParameterEstimate, information_criteria, on_axis
from ident.models.parameters import spec_by_name
from ident.models.plant import PLANT_PARAMETERS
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
        Damping [N s/m], >= 0.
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
    # A = [[0, 1], [0, -a]], B = [0, 1/m]; closed forms valid for a -> 0
    aT = a * T
    if aT > 1e-6:
        e = math.exp(-aT)
        phi = (1.0 - e) / a  # int_0^T e^{-a t} dt
        b1 = (T - phi) / (a * mass)  # position gain of a held force
    else:
        e = 1.0 - aT + 0.5 * aT**2
        phi = T * (1.0 - 0.5 * aT + aT**2 / 6.0)
        b1 = T**2 / (2.0 * mass) * (1.0 - aT / 3.0 + aT**2 / 12.0)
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
    if nperseg is None:
        nperseg = 1 << int(math.floor(math.log2(max(n / 3.5, 2))))
        nperseg = int(min(nperseg, 8192))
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
    n_avg = max(1, int((n - nperseg) // (nperseg // 2) + 1))
    keep = freq > 0
    return FrequencyResponse(freq[keep], H[keep], np.nan_to_num(coh[keep]), Sff[keep], n_avg, 1.0 / fs)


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
            f"{MIN_COHERENCE:g} from {f.min():.3g} to {f.max():.3g} Hz)" if len(f) else "plant fit",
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
                    "min_coherence": MIN_COHERENCE, "model": "zero-order hold, 1/(mass s^2 + damping s)"},
            "correlation_mass_damping": self.correlation if math.isfinite(self.correlation) else None,
            "notes": list(self.notes),
        })
        doc = model_to_dict(None, plant=self.values(), stderr=self.stderr(), fit=fit, axis=self.axis)
        for p in self.parameters:
            if p.note:
                doc["parameters"][p.name]["note"] = p.note
        return doc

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
        u = unit_system(self.axis)
        if self.model_frf is None:
            raise FitError("this plant fit result carries no fitted FRF to draw (make it with fit_plant)")
        frf = self.frf
        size = (8.0, 8.0)
        # Fixed margins (no constrained layout measuring every text twice): the labels are
        # known, the tick labels short (powers of ten, angles, 0-1), the legend inside.
        fig, grid = (new_figure(3, 1, size=size, sharex=True, height_ratios=[3, 2, 1],
                                margins=inch_margins(size, 3, 1, left=0.95, right=0.2, bottom=0.55, top=0.4,
                                                     hgap=0.2))
                     if ax is None else axes_figure(ax))
        axes = list(grid[:, 0])
        f = frf.frequency
        used = self.fitted
        model = self.model_frf
        shown = f <= 0.45 / frf.sample_time
        axes[0].loglog(f, np.abs(frf.response), ".", ms=2, color="0.6", label="H1 estimate")
        axes[0].loglog(f[used], np.abs(frf.response[used]), "o", ms=3, color="C0", label="fitted points")
        axes[0].loglog(f[shown], np.abs(model[shown]), "-", color="C3",
                       label=f"fit: {'inertia' if self.axis == 'rotary' else 'mass'} {self.mass:.4g} {u.mass}, "
                             f"damping {self.apparent_damping.value:.3g} {u.damping}")
        axes[0].set_ylabel(f"|H| [{render_unit('m/N', self.axis)}]")
        axes[0].legend(fontsize=8)

        def phase(h: NDArray[np.complex128]) -> NDArray[np.float64]:
            return np.mod(np.degrees(np.angle(h)), 360.0) - 360.0  # in [-360, 0): a mass sits at -180

        axes[1].semilogx(f, phase(frf.response), ".", ms=2, color="0.6")
        axes[1].semilogx(f[used], phase(frf.response[used]), "o", ms=3, color="C0")
        axes[1].semilogx(f[shown], phase(model[shown]), "-", color="C3")
        axes[1].set_ylabel("phase [deg]")
        axes[1].set_ylim(-360, 0)
        axes[2].semilogx(f, frf.coherence, "-", color="C2")
        axes[2].set_ylim(0, 1.05)
        axes[2].set_ylabel("coherence")
        axes[2].set_xlabel("frequency [Hz]")
        for a in axes:
            log_scale(a, "x")
            a.grid(True, which="both", alpha=0.3)
        log_scale(axes[0], "y")
        fig.suptitle("plant FRF: torque to angle" if self.axis == "rotary" else "plant FRF: force to position")
        return fig


def _fit_log(
    frf: FrequencyResponse, mask: NDArray[np.bool_], m0: float, d0: float, fit_delay: bool
) -> LeastSquaresResult:
    """Weighted NLS of ``log H`` in ``(mass, damping[, delay])``, the mass on a log scale.

    The residuals are the real and imaginary parts of ``log H - log H_model`` (phase
    wrapped) over their standard deviations from the coherence.
    """
    f = frf.frequency[mask]
    H = frf.response[mask]
    coh = np.clip(frf.coherence[mask], 0.0, 0.9999)
    # standard deviation of log H: sqrt((1 - coh) / (2 n coh)) (Bendat and Piersol)
    sig = np.sqrt((1.0 - coh) / (2.0 * max(frf.n_averages, 1) * coh))
    sig = np.maximum(sig, 1e-4)
    T = frf.sample_time
    lnH = np.log(H)
    d_scale = max(abs(d0), m0 * 2 * np.pi * float(f.min()) * 0.01, 1e-9)
    names = ("mass", "damping", "delay")[:3 if fit_delay else 2]

    def res(x: NDArray[np.float64]) -> NDArray[np.float64]:
        m, d = x[0], x[1]
        tau = x[2] if fit_delay else 0.0
        r = lnH - np.log(zoh_response(f, m, max(d, 0.0), T)) + 1j * 2 * np.pi * f * tau
        r = r.real + 1j * ((r.imag + np.pi) % (2 * np.pi) - np.pi)  # wrap the phase
        return np.concatenate([r.real, r.imag]) / np.concatenate([sig, sig])

    x0 = [m0, max(d0, 0.0), 0.0][:len(names)]
    lo = [math.exp(-30.0), 0.0, -np.inf][:len(names)]
    hi = [math.exp(30.0), np.inf, np.inf][:len(names)]
    sol = fit_least_squares(res, x0, lower=lo, upper=hi, names=names, log_scale=("mass",),
                            scale=[1.0, d_scale, T][:len(names)], scale_covariance=True, bound_tolerance=1e-9,
                            x_scale="jac", tr_solver="exact", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=500)
    if sol.status <= 0:
        raise FitError(f"the plant fit did not converge ({sol.message})")
    return sol


def _check_plausible(where: str, mass: float, mass_se: float | None, rms_log: float, n_points: int,
                     reversals: int, axis: str = "linear") -> None:
    """Refuse a plant the record does not determine (FitError with the reason).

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
    advice = "; excite with a multisine (or broadband force) riding on a constant-velocity move"
    rel = None if mass_se is None else abs(mass_se / mass)
    kg = unit_system(axis).mass
    if rel is None or not rel <= MAX_MASS_RELATIVE_STDERR:
        what = (f"mass {mass:.4g} {kg} without a standard error (singular Jacobian)" if mass_se is None or rel is None
                else f"mass {mass:.4g} +/- {mass_se:.2g} {kg} (relative standard error {100 * rel:.2g} %")
        raise FitError(f"{where}: the record does not determine the plant: {what}, at most "
                       f"{100 * MAX_MASS_RELATIVE_STDERR:.0f} % accepted{')' if mass_se is not None else ''}"
                       f"{hint}{advice}")
    if not rms_log <= MAX_RMS_LOG_ERROR:
        raise FitError(f"{where}: the FRF does not follow 1/(mass s^2 + damping s): rms log error {rms_log:.2g} over "
                       f"{n_points} points (at most {MAX_RMS_LOG_ERROR:g} accepted; the fit gave mass {mass:.4g} {kg})"
                       f"{hint}{advice}")


def fit_plant(
    dataset: Dataset,
    *,
    static: StaticMap | None = None,
    static_source: str = "",
    nperseg: int | None = None,
    min_coherence: float = MIN_COHERENCE,
    f_max: float | None = None,
    fit_delay: bool = True,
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
        read as damping).

    Returns
    -------
    PlantFitResult

    Raises
    ------
    InputError
        A record without motion, too short, a bad ``nperseg`` or ``min_coherence``, or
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
    >>> res = fit_plant(Dataset(time=t, position=x, force=u), static=CoulombViscous(18.0, 10.0))
    >>> bool(abs(res.mass - 10.0) < 0.05)
    True

    The damping's corner ``c / (2 pi m)`` = 0.16 Hz lies below the first FRF point (0.24 Hz):
    it is loosely determined (a change of the record in its 15th digit moves it by 1 N s/m):

    >>> bool(abs(res.apparent_damping.value - 10.0) < 3.0)
    True
    """
    where = dataset.source or "record"
    axis = getattr(dataset, "axis", "linear")
    u = unit_system(axis)
    x = np.asarray(dataset.position, dtype=float)
    if float(np.ptp(x)) == 0.0:
        raise InputError(f"{where}: column 'position' is constant ({x[0]:g} {u.position}): the axis never moves, so "
                         "the record holds no frequency response")
    if not (0.0 < min_coherence < 1.0):
        raise InputError(f"The 'min_coherence' parameter must be in (0, 1). Got {min_coherence!r} instead.")
    n = dataset.n_samples
    if nperseg is not None and not (isinstance(nperseg, (int, np.integer)) and not isinstance(nperseg, bool)
                                    and 32 <= nperseg <= n):
        raise InputError(f"The 'nperseg' parameter must be an int in [32, {n}] (the samples of {where}). "
                         f"Got {nperseg!r} instead.")
    start, stop, reversals, v = one_direction_window(dataset)
    warnings: list[str] = []
    notes: list[str] = []
    if stop - start < MIN_RUN_FRACTION * n:
        start, stop = 0, n
    if reversals > 0 and (start, stop) == (0, n):
        warnings.append(f"the axis reverses {reversals} times in the analysed record: pre-sliding friction biases "
                        "the FRF (mass typically 10-30 % low); excite with a multisine riding on a constant-velocity "
                        "move instead")
    elif reversals > 0:
        notes.append(f"the record reverses {reversals} times; only the longest one-direction run "
                     f"({dataset.time[start]:.3g}-{dataset.time[stop - 1]:.3g} s) is analysed")
    if nperseg is not None and nperseg > stop - start:
        raise InputError(f"The 'nperseg' parameter must be at most {stop - start}, the samples of the analysed "
                         f"one-direction run of {where}. Got {nperseg!r} instead.")
    frf = estimate_frf(dataset, start, stop, nperseg)
    fs = 1.0 / frf.sample_time
    top = 0.4 * fs if f_max is None else float(f_max)
    excited, lines = excited_bins(frf.input_psd)
    if lines:
        notes.append(f"line spectrum (multisine): only the {int(excited.sum())} bins at the excited lines are fitted")
    mask = (frf.coherence >= min_coherence) & excited & (frf.frequency <= top) & np.isfinite(frf.response)
    mask &= frf.frequency >= 2.0 * frf.frequency[0]  # leave out the first bins (window leakage of the detrend)
    if int(mask.sum()) < MIN_FRF_POINTS:
        raise InputError(f"{where}: only {int(mask.sum())} FRF points at excited frequencies have a coherence >= "
                         f"{min_coherence:g} (need at least {MIN_FRF_POINTS}); the force does not excite the position "
                         "over a band (a broadband or multisine force excitation is needed)")
    # linear start from 1/H = -m w^2 + j d w (continuous, low frequencies)
    w = 2 * np.pi * frf.frequency[mask]
    inv = 1.0 / frf.response[mask]
    m0 = float(np.sum(-inv.real * w**2) / np.sum(w**4))
    d0 = float(np.sum(inv.imag * w) / np.sum(w**2))
    if not (m0 > 0):
        raise FitError(f"{where}: the FRF does not look like a mass (negative real part of 1/H); no plant fit")
    sol = _fit_log(frf, mask, m0, max(d0, 0.0), fit_delay)
    fitted = sol.as_dict()
    m, d_app, tau = fitted["mass"], fitted["damping"], fitted.get("delay", 0.0)
    d_at_zero = "damping" in sol.at_bound
    cov, cond, res = sol.covariance, sol.condition, sol.residual
    m_se, d_se = sol.stderr_of("mass"), sol.stderr_of("damping")
    tau_se = sol.stderr_of("delay") if fit_delay else None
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
                              "pure delay between recorded force and position (negative: lead)",
                              fixed=not fit_delay, note="" if fit_delay else "not fitted")
    if slope is not None:
        plant_d = float(d_app - slope)
        note = "apparent damping minus the friction slope"
        if plant_d < 0.0:
            sigmas = f"{-plant_d / d_se:.1f} standard errors" if d_se else "no standard error"
            warnings.append(f"the plant damping estimate {plant_d:.4g} {u.damping} is negative ({sigmas} below 0); the "
                            "model file holds 0 (a plant damping cannot be negative)")
            note = f"estimate {plant_d:.4g} {u.damping} is below 0: written as 0"
            plant_d = 0.0
        damping = ParameterEstimate("damping", plant_d, d_se, DAMPING_SPEC.unit, DAMPING_SPEC.description, note=note)
    else:
        damping = ParameterEstimate("damping", float(d_app), d_se, DAMPING_SPEC.unit, DAMPING_SPEC.description,
                                    note="apparent: includes the friction slope F_ss'(v0)")
        if reversals == 0 or (start, stop) != (0, n):
            warnings.append("no static friction map given: the damping includes the viscous friction slope at the "
                            "move's speed; give the 'static' parameter (a fitted static map) to separate them")
    mass = ParameterEstimate("mass", float(m), m_se, MASS_SPEC.unit, MASS_SPEC.description)
    rss = float(np.sum(res**2))
    n_res = len(res)
    aic, bic = information_criteria(rss, n_res, 3 if fit_delay else 2)
    mf = frf.response[mask]
    log_err = np.log(mf / zoh_response(frf.frequency[mask], m, d_app, frf.sample_time)) \
        + 1j * 2 * np.pi * frf.frequency[mask] * tau
    rms = float(np.sqrt(np.mean(np.abs(log_err) ** 2)))
    _check_plausible(where, m, m_se, rms, int(mask.sum()), reversals if (start, stop) == (0, n) else 0, axis)
    summary = FitSummary(method="weighted nonlinear least squares on log H (weights from the coherence)",
                         n_samples=int(mask.sum()), rmse=rms, rss=rss, aic=aic, bic=bic, condition=cond,
                         source=where, warnings=tuple(warnings))
    result = PlantFitResult(
        parameters=(mass, damping), apparent_damping=apparent, delay=delay, friction_slope=slope, mean_velocity=v0,
        frf=frf, fitted=mask, reversals=reversals,
        window=(float(dataset.time[start]), float(dataset.time[stop - 1])), summary=summary, correlation=corr,
        static_source=static_source, notes=tuple(notes), one_direction=not (reversals > 0 and (start, stop) == (0, n)))
    return replace(result, model_frf=result.model_response(frf.frequency)).on_axis(axis)
