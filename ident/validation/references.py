"""Position references for validation: circle test, sine, or a CSV."""

from __future__ import annotations

import contextlib
import math
import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError


@dataclass(frozen=True)
class Reference:
    """A sampled two-axis (or one-axis, ``y`` all zeros) position reference.

    Attributes
    ----------
    t : ndarray
        Time [s] at the controller samples.
    x, y : ndarray
        Positions [m].
    vx, vy, ax, ay : ndarray
        Velocities [m/s] and accelerations [m/s^2] (analytic where the reference is).
    reversals : tuple of float
        Times of the axis reversals (quadrant crossings) to evaluate [s].
    evaluate_from : float
        Start of the evaluation window, after the run-in [s].
    kind : str
        ``circle``, ``sine`` or ``csv``.
    radius : float
        Circle radius [m] (0 for other references).
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    vx: NDArray[np.float64]
    vy: NDArray[np.float64]
    ax: NDArray[np.float64]
    ay: NDArray[np.float64]
    reversals: tuple[float, ...]
    evaluate_from: float
    kind: str
    radius: float = 0.0

    @property
    def sample_time(self) -> float:
        """Sample time [s]."""
        return float(self.t[1] - self.t[0])


def _ramped_angle(t: NDArray[np.float64], omega: float, ramp_time: float):
    """Angle, rate and acceleration on the ramp (``0 <= t < ramp_time``): the rate rises from 0
    to ``omega`` along a raised cosine."""
    s = np.clip(t / ramp_time, 0.0, 1.0)
    rate = omega * 0.5 * (1.0 - np.cos(np.pi * s))
    acc = omega * 0.5 * np.pi / ramp_time * np.sin(np.pi * s)
    # Exact integral of the rate over the ramp.
    theta = omega * 0.5 * (t - ramp_time / np.pi * np.sin(np.pi * s))
    return theta, rate, acc


PARALLEL_SAMPLES = 200_000
"""References at least this long build their sine side (y, vx, ay) in a second thread beside the
cosine side (x, vy, ax)."""


def _sine_side(theta: NDArray[np.float64], ramp: int, radius: float, omega: float, sine_done: threading.Event
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The sine of the angle, then after the ramp ``y = R sin``, ``vx = -omega y`` and
    ``ay = -(sin omega^2) R``; returns ``(sin over the ramp, y, vx, ay)``.

    ``sine_done`` is set once ``theta`` is read: the cosine side may then write over it.
    """
    try:
        s = np.sin(theta)
    finally:
        sine_done.set()  # also on an error, which sine_side.result() then raises: no wait forever
    s_ramp = s[:ramp].copy()
    ay = np.empty_like(s)
    np.multiply(s[ramp:], omega * omega, out=ay[ramp:])
    ay[ramp:] *= radius
    np.subtract(0.0, ay[ramp:], out=ay[ramp:])  # -R sin(theta) omega^2 (+0 at theta = 0)
    y = s
    y *= radius
    vx = np.empty_like(s)
    np.multiply(y[ramp:], -omega, out=vx[ramp:])  # -R sin(theta) omega
    return s_ramp, y, vx, ay


def _positive(name: str, value: float, unit: str, zero: bool = False) -> None:
    """InputError unless ``value`` is finite and positive (or zero when allowed)."""
    ok = math.isfinite(value) and (value >= 0 if zero else value > 0)
    if not ok:
        kind = "non-negative" if zero else "positive"
        raise InputError(f"The {name!r} parameter must be a finite {kind} number [{unit}]. Got {value!r} instead.")


def _check_circle(radius: float, frequency: float, sample_time: float, revolutions: float, ramp_time: float,
                  tail: float, minimum: float = 0.25, what: str = "a quarter revolution",
                  name: str = "revolutions") -> None:
    """Refuse values for which the reference has no evaluated reversal (InputError)."""
    _positive("radius", radius, "m")
    _positive("frequency", frequency, "Hz")
    _positive("sample_time", sample_time, "s")
    _positive(name, revolutions, "-")
    _positive("ramp_time", ramp_time, "s", zero=True)
    _positive("tail", tail, "s", zero=True)
    if revolutions < minimum * (1.0 - 1e-9):  # a duration of exactly a quarter, times the frequency, may round below
        raise InputError(f"The {name!r} parameter must be at least {minimum:g} ({what}, one evaluated "
                         f"reversal). Got {revolutions!r} instead.")


def quarter_turns(revolutions: float) -> int:
    """Whole quarter revolutions (quarter periods of a sine) a reference of ``revolutions`` evaluates:
    ``4 revolutions`` to the nearest whole number, a half up, one quadrant crossing each.

    Examples
    --------
    >>> quarter_turns(0.3), quarter_turns(1.0)  # --duration 3 s and 10 s at 0.1 Hz
    (1, 4)
    >>> quarter_turns(0.625), quarter_turns(0.875)  # --duration 6.25 s and 8.75 s at 0.1 Hz
    (3, 4)
    """
    return math.floor(4 * revolutions + 0.5)


def _crossings(frequency: float, revolutions: float, ramp_time: float) -> tuple[float, ...]:
    """Times of the evaluated quadrant crossings (theta = k pi / 2 after the run-in) [s]."""
    omega = 2.0 * math.pi * frequency
    theta_ramp = omega * 0.5 * ramp_time
    k0 = math.floor(theta_ramp / (math.pi / 2)) + 1
    n_cross = quarter_turns(revolutions)
    return tuple(ramp_time + ((k0 + j) * math.pi / 2 - theta_ramp) / omega for j in range(n_cross))


def circle_samples(frequency: float, sample_time: float, revolutions: float = 1.0, ramp_time: float = 1.0,
                   tail: float = 0.5) -> int:
    """Samples of :func:`circle_reference` (and :func:`sine_reference`) for these arguments, without
    building it.

    Examples
    --------
    >>> circle_samples(0.1, 1e-3) == len(circle_reference(0.03, 0.1, 1e-3).t)
    True
    """
    _check_circle(1.0, frequency, sample_time, revolutions, ramp_time, tail)
    return math.floor((_crossings(frequency, revolutions, ramp_time)[-1] + tail) / sample_time + 0.5) + 1


def circle_reference(
    radius: float = 0.03,
    frequency: float = 0.1,
    sample_time: float = 1e-4,
    revolutions: float = 1.0,
    ramp_time: float = 1.0,
    tail: float = 0.5,
) -> Reference:
    """Circle test ``x = R cos(theta)``, ``y = R sin(theta)``, centred at the origin.

    The angular rate rises smoothly to ``2 pi frequency`` over ``ramp_time`` (no step
    in velocity at the start); the evaluated part is the following ``revolutions``, rounded to
    whole quarter revolutions (:func:`quarter_turns`), whose quadrant crossings (one axis
    reverses at each) are listed in ``reversals``; it runs from ``evaluate_from`` to ``tail``
    after the last crossing.

    Parameters
    ----------
    radius : float
        Circle radius R [m] (default test: 30 mm).
    frequency : float
        Revolutions per second [Hz]; the feed is ``2 pi R frequency`` [m/s].
    sample_time : float
        Controller sample time [s].
    revolutions : float
        Evaluated revolutions after the run-in (rounded to whole quarter revolutions).
    ramp_time : float
        Run-in of the angular rate [s].
    tail : float
        Time simulated after the last evaluated crossing [s].

    Examples
    --------
    >>> ref = circle_reference(0.03, 0.1, 1e-3)
    >>> len(ref.reversals), round(ref.reversals[0] - ref.evaluate_from, 3)
    (4, 2.0)
    >>> bool(np.allclose(np.hypot(ref.x, ref.y), 0.03))
    True
    """
    _check_circle(radius, frequency, sample_time, revolutions, ramp_time, tail)
    omega = 2.0 * math.pi * frequency
    times = _crossings(frequency, revolutions, ramp_time)
    t_end = times[-1] + tail
    t = np.arange(0.0, t_end + sample_time / 2, sample_time)
    # The ramp's samples (t < ramp_time) take its formulas; after it the rate is omega, the
    # angular acceleration zero, and each signal one or two products a sample.
    ramp = int(np.searchsorted(t, ramp_time, side="left")) if ramp_time > 0 else 0
    theta = np.empty_like(t)
    np.subtract(t[ramp:], ramp_time, out=theta[ramp:])
    theta[ramp:] *= omega
    theta[ramp:] += omega * 0.5 * ramp_time
    if ramp:
        theta_r, rate_r, acc_r = _ramped_angle(t[:ramp], omega, ramp_time)
        theta[:ramp] = theta_r
    # Seven arrays of the record in all (each new one costs its pages): ax takes theta's place
    # once the sine has read it, x and y are the cosine and the sine scaled in place. The two
    # sides in two threads for long references (numpy releases the GIL; the same numbers).
    sine_done = threading.Event()
    with contextlib.ExitStack() as stack:
        if len(t) >= PARALLEL_SAMPLES and (os.cpu_count() or 1) >= 2:
            sine_side = stack.enter_context(ThreadPoolExecutor(max_workers=1)).submit(
                _sine_side, theta, ramp, radius, omega, sine_done)
        else:
            sine_side = Future()
            sine_side.set_result(_sine_side(theta, ramp, radius, omega, sine_done))
        c = np.cos(theta)
        c_ramp = c[:ramp].copy()
        sine_done.wait()
        ax = theta
        np.multiply(c[ramp:], omega * omega, out=ax[ramp:])
        ax[ramp:] *= -radius  # -R cos(theta) omega^2
        x = c
        x *= radius
        vy = np.empty_like(t)
        np.multiply(x[ramp:], omega, out=vy[ramp:])  # R cos(theta) omega
        s_ramp, y, vx, ay = sine_side.result()
    if ramp:
        vx[:ramp], vy[:ramp] = -radius * s_ramp * rate_r, radius * c_ramp * rate_r
        ax[:ramp] = -radius * (c_ramp * rate_r**2 + s_ramp * acc_r)
        ay[:ramp] = radius * (-s_ramp * rate_r**2 + c_ramp * acc_r)
    evaluate_from = times[0] - (math.pi / 2) / omega
    return Reference(t, x, y, vx, vy, ax, ay, times, max(evaluate_from, ramp_time), "circle", radius)


def sine_reference(
    amplitude: float = 0.03, frequency: float = 0.1, sample_time: float = 1e-4, periods: float = 1.0,
    ramp_time: float = 1.0, tail: float = 0.5,
) -> Reference:
    """One-axis sine ``x = A sin(theta)`` (default test: 30 mm at 0.1 Hz), ``y = 0``.

    Reversals are at the peaks, ``theta = pi/2 + k pi``.

    Examples
    --------
    >>> ref = sine_reference(0.03, 0.1, 1e-3)
    >>> len(ref.reversals), float(abs(ref.y).max())
    (2, 0.0)
    """
    _check_circle(amplitude, frequency, sample_time, periods, ramp_time, tail, 0.5, "half a period", "periods")
    circle = circle_reference(amplitude, frequency, sample_time, periods, ramp_time, tail)
    zeros = np.zeros_like(circle.t)
    # The circle's y axis is a sine; its reversals are the evaluated crossings at its peaks, the odd
    # multiples of pi / 2 (a sine of 1.25 periods may hold three of its five crossings).
    omega = 2.0 * math.pi * frequency
    theta_ramp = omega * 0.5 * ramp_time
    k0 = math.floor(theta_ramp / (math.pi / 2)) + 1
    times = tuple(ramp_time + (k * math.pi / 2 - theta_ramp) / omega
                  for k in range(k0, k0 + quarter_turns(periods)) if k % 2 == 1)
    return Reference(circle.t, circle.y, zeros, circle.vy, zeros, circle.ay, zeros, times, circle.evaluate_from,
                     "sine", 0.0)


def reference_from_samples(t: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64] | None,
                           run_in: float = 0.0) -> Reference:
    """A reference from sampled positions (e.g. a CSV): derivatives by central differences.

    Reversals are the sign changes of each axis' velocity after ``run_in``.

    Examples
    --------
    >>> t = np.arange(0, 4, 1e-3)
    >>> ref = reference_from_samples(t, 1e-3 * np.sin(np.pi * t), None)
    >>> [round(r, 2) for r in ref.reversals]
    [0.5, 1.5, 2.5, 3.5]
    """
    if len(t) < 3:
        raise InputError(f"The 't' parameter must hold at least 3 samples. Got {len(t)} instead.")
    y = np.zeros_like(x) if y is None else y
    dt = float(t[1] - t[0])
    vx, vy = np.gradient(x, dt), np.gradient(y, dt)
    ax, ay = np.gradient(vx, dt), np.gradient(vy, dt)
    reversals: list[float] = []
    for v in (vx, vy):
        moving = np.abs(v) > 1e-3 * max(np.abs(v).max(), 1e-300)
        idx = np.flatnonzero(moving)
        sign = np.sign(v[idx])
        flips = idx[1:][np.diff(sign) != 0]
        reversals += [float(t[i]) for i in flips if t[i] >= run_in]
    return Reference(t, x, y, vx, vy, ax, ay, tuple(sorted(reversals)), run_in, "csv", 0.0)
