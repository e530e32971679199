"""Metrics of a validation run: tracking and contour error, quadrant glitches, chattering."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

CHATTER_CUTOFF_HZ = 100.0
"""Corner of the high-pass part of the control signal that the chattering index measures."""


def contour_error(x: NDArray[np.float64], y: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
    """Radial (contour) error of a circle test, ``sqrt(x^2 + y^2) - R`` [m], positive outwards.

    Examples
    --------
    >>> contour_error(np.array([0.0301]), np.array([0.0]), 0.03).round(6)
    array([0.0001])
    """
    return np.hypot(x, y) - radius


def glitch_heights(
    t: NDArray[np.float64], error: NDArray[np.float64], reversals: tuple[float, ...], window: float
) -> NDArray[np.float64]:
    """Glitch height after each reversal: the peak of ``|error|`` in ``[t_r, t_r + window]`` [m].

    Parameters
    ----------
    t : ndarray
        Time [s].
    error : ndarray
        Contour error (circle) or tracking error (one axis) [m].
    reversals : tuple of float
        Reversal times [s].
    window : float
        Length of the window after each reversal [s].

    Examples
    --------
    >>> t = np.linspace(0, 1, 101)
    >>> e = np.where((t > 0.5) & (t < 0.55), 2e-6, 1e-7)
    >>> glitch_heights(t, e, (0.5,), 0.1).tolist()
    [2e-06]
    """
    out = []
    for tr in reversals:
        inside = (t >= tr) & (t <= tr + window)
        out.append(float(np.abs(error[inside]).max()) if inside.any() else float("nan"))
    return np.array(out)


def chattering_index(u: NDArray[np.float64], sample_time: float, cutoff_hz: float = CHATTER_CUTOFF_HZ) -> float:
    """RMS of the control signal's part above ``cutoff_hz`` [N].

    The high-frequency part is ``u`` minus its zero-phase low-pass (4th-order Butterworth
    run forwards and backwards). Smooth control scores near 0; switching between
    ``+K`` and ``-K`` at the sample rate scores about ``K``.

    Examples
    --------
    >>> u = np.where(np.arange(2000) % 2 == 0, 10.0, -10.0)
    >>> round(chattering_index(u, 1e-4), 1)
    10.0
    >>> chattering_index(np.sin(np.linspace(0, 6, 2000)), 1e-4) < 1e-3
    True
    """
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / sample_time
    if cutoff_hz >= 0.5 * fs:
        return 0.0
    sos = butter(4, cutoff_hz / (0.5 * fs), output="sos")
    # Pad by several time constants of the filter, so the ends add no spurious content.
    padlen = min(len(u) - 1, int(10 * fs / cutoff_hz))
    return float(np.sqrt(np.mean((u - sosfiltfilt(sos, u, padlen=padlen)) ** 2)))


@dataclass(frozen=True)
class RunMetrics:
    """Figures of one validation run (SI units).

    Attributes
    ----------
    rms_error, max_error : float
        RMS and peak of the tracking-error norm ``|(e_x, e_y)|`` [m].
    rms_error_x, rms_error_y, max_error_x, max_error_y : float
        The same per axis [m].
    contour_rms, contour_max : float
        RMS and peak of ``|contour error|`` [m] (circle tests; tracking error otherwise).
    glitches : tuple of float
        Glitch height after each reversal [m].
    glitch_mean : float
        Their mean [m].
    chattering : float
        Chattering index [N] (RMS of the control above 100 Hz, both axes pooled).
    control_effort : float
        RMS motor force [N] (both axes pooled).
    glitch_reduction_pct : float or None
        ``(G_base - G) / G_base * 100`` against the baseline run.
    """

    rms_error: float
    max_error: float
    rms_error_x: float
    rms_error_y: float
    max_error_x: float
    max_error_y: float
    contour_rms: float
    contour_max: float
    glitches: tuple[float, ...]
    glitch_mean: float
    chattering: float
    control_effort: float
    glitch_reduction_pct: float | None = None

    def to_dict(self) -> dict:
        """JSON-ready values (contract keys of ``metrics.json`` first)."""
        return {
            "rms_error": self.rms_error, "max_error": self.max_error, "glitches": list(self.glitches),
            "glitch_mean": self.glitch_mean, "chattering": self.chattering,
            "glitch_reduction_pct": self.glitch_reduction_pct,
            "rms_error_x": self.rms_error_x, "rms_error_y": self.rms_error_y,
            "max_error_x": self.max_error_x, "max_error_y": self.max_error_y,
            "contour_rms": self.contour_rms, "contour_max": self.contour_max,
            "control_effort": self.control_effort,
            "units": {"rms_error": "m", "max_error": "m", "glitches": "m", "glitch_mean": "m", "chattering": "N",
                      "control_effort": "N", "glitch_reduction_pct": "%"},
        }


def reduction_pct(base: float, value: float) -> float | None:
    """``(base - value) / base * 100`` [%], None when the base is 0.

    Examples
    --------
    >>> reduction_pct(10.0, 4.0)
    60.0
    """
    return None if base == 0 else float((base - value) / base * 100.0)
