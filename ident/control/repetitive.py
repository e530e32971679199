"""Repetitive control: a memory loop of one reference period added to any controller.

A periodic reference (a circle test revolution after revolution) meets the same friction at
the same places each period, so the periodic part of the tracking error can be learnt. The
repetitive controller stores its own output and the measured position error of the last
period and adds

    u_rc(k) = sum_j q_j [u_rc(k - N + j) + k_rc e(k - N + lead + j)],    e = r - y

to the controller's force before the saturation (``N`` samples per period, ``q`` a short
symmetric FIR: the robustness filter that stops the learning at high frequencies, ``lead``
samples of phase advance for the lag of the closed loop, ``k_rc`` the learning gain [N/m]).
Both engine backends run :func:`repetitive_step` on the same ring buffer (kernel form
:meth:`RepetitiveControl.kernel`), with no allocation per sample.

Examples
--------
>>> rc = RepetitiveControl(period=4, gain=10.0, lead=1)
>>> rp, rs = rc.kernel()
>>> [repetitive_step(rp, rs, 1.0) for _ in range(7)]
[0.0, 0.0, 2.5, 7.5, 10.0, 10.625, 13.125]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ident.errors import InputError

ROBUSTNESS_FILTER = (0.25, 0.5, 0.25)
"""Default robustness filter ``q``: the zero-phase FIR ``[1 2 1] / 4`` (gain ``cos^2(w Ts / 2)``)."""


def period_samples(frequency: float, sample_time: float, tolerance: float = 1e-6) -> int:
    """Samples of one period ``1 / (frequency sample_time)``: a whole number or InputError.

    Parameters
    ----------
    frequency : float
        Revolutions (or periods) per second of the reference [Hz].
    sample_time : float
        Controller sample time [s].
    tolerance : float
        Largest distance of the period from a whole number of samples [samples].

    Examples
    --------
    >>> period_samples(0.1, 1e-4)
    100000
    >>> period_samples(0.3, 1e-4)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'frequency' parameter must give a whole number ... Got 0.3 instead (33333.33 samples).
    """
    if not (math.isfinite(frequency) and frequency > 0):
        raise InputError(f"The 'frequency' parameter must be a positive number [Hz]. Got {frequency!r} instead.")
    n = 1.0 / (frequency * sample_time)
    whole = round(n)
    if abs(n - whole) > tolerance or whole < 8:
        raise InputError(f"The 'frequency' parameter must give a whole number of samples per period for "
                         f"repetitive control (sample time {sample_time:g} s). Got {frequency!r} instead "
                         f"({n:.2f} samples).")
    return int(whole)


@dataclass(frozen=True)
class RepetitiveControl:
    """Repetitive controller added to a closed loop (units: samples, N/m).

    Attributes
    ----------
    period : int
        Samples per period of the reference ``N`` (:func:`period_samples`).
    gain : float
        Learning gain ``k_rc`` [N/m]: force learnt per metre of position error per period
        (0: the memory stays empty and the loop is exactly the plain controller's).
    lead : int
        Phase advance [samples]: the error ``lead`` samples later in the last period is used.
    filter : tuple of float
        Robustness filter ``q``: odd length, symmetric, non-negative taps of sum at most 1.

    Notes
    -----
    The learning converges where ``|q (1 - k_rc z^lead PS)| < 1``, ``PS`` the closed loop's
    response of the position to a force. The defaults are placed on the default 20 kg axis
    at 10 kHz: ``k_rc = 2e6 N/m`` is about the proportional gain of the 30 Hz PID
    (``3 m w^2 = 2.1e6 N/m``), so the error near the loop bandwidth falls by about 40 % a
    period, and 25 samples (2.5 ms) of lead offset the loop's phase lag there; the
    pseudo-sliding SMC (stiffer, smaller ``PS``) learns more slowly with the same gain.
    Twice the gain makes the PID's learning diverge on that axis.

    Examples
    --------
    >>> RepetitiveControl(period=100000).kernel()[0][:5]
    [1.0, 100000.0, 25.0, 2000000.0, 3.0]
    >>> RepetitiveControl(period=10, lead=9)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'lead' parameter must be an int in [0, 8] for a period of 10 samples. Got 9 instead.
    """

    period: int
    gain: float = 2e6
    lead: int = 25
    filter: tuple[float, ...] = ROBUSTNESS_FILTER

    def __post_init__(self) -> None:
        q = tuple(float(v) for v in self.filter)
        object.__setattr__(self, "filter", q)
        if len(q) % 2 != 1 or any(not (math.isfinite(v) and v >= 0) for v in q) or q != q[::-1] \
                or sum(q) > 1.0 + 1e-12:
            raise InputError(f"The 'filter' parameter must be an odd number of symmetric non-negative taps "
                             f"of sum at most 1. Got {list(self.filter)!r} instead.")
        m = len(q) // 2
        if not (isinstance(self.period, int) and self.period >= 2 * m + 2):
            raise InputError(f"The 'period' parameter must be an int >= {2 * m + 2} [samples]. "
                             f"Got {self.period!r} instead.")
        if not (isinstance(self.gain, (int, float)) and math.isfinite(self.gain) and self.gain >= 0):
            raise InputError(f"The 'gain' parameter must be a finite number >= 0 [N/m]. Got {self.gain!r} instead.")
        top = self.period - m - 1
        if not (isinstance(self.lead, int) and 0 <= self.lead <= top):
            raise InputError(f"The 'lead' parameter must be an int in [0, {top}] for a period of "
                             f"{self.period} samples. Got {self.lead!r} instead.")

    @classmethod
    def for_design(cls, period: int, gains: dict[str, float]) -> RepetitiveControl:
        """From the gains ``rc_gain`` [N/m] and ``rc_lead`` [samples] of the gain table."""
        lead = gains["rc_lead"]
        top = period - len(ROBUSTNESS_FILTER) // 2 - 1
        if float(lead) != round(lead) or not 0 <= lead <= top:
            raise InputError(f"The 'rc_lead' parameter must be a whole number of samples in [0, {top}] "
                             f"(a period of {period} samples). Got {lead!r} instead.")
        return cls(period=period, gain=float(gains["rc_gain"]), lead=int(round(lead)))

    @property
    def memory(self) -> int:
        """Length of each ring buffer (samples of output and of error kept): ``N + m + 1``."""
        return self.period + len(self.filter) // 2 + 1

    def kernel(self) -> tuple[list[float], list[float]]:
        """Kernel form ``(rp, rs)``.

        ``rp = [1, N, lead, k_rc, len(q), q...]``; ``rs = [slot, u_rc ring (memory),
        e ring (memory)]``, all zero at the start (no memory before the first sample).
        """
        rp = [1.0, float(self.period), float(self.lead), float(self.gain), float(len(self.filter)), *self.filter]
        return rp, [0.0] * (1 + 2 * self.memory)


def repetitive_step(rp: list[float], rs: list[float], e: float) -> float:
    """One sample of the repetitive controller: its force [N] for error ``e`` [m]; updates ``rs``.

    The ring slot of sample ``k`` is ``k mod memory``; the output and the error of the
    sample are stored after the output is computed from those of the last period.
    """
    n, lead, k_rc, nq = int(rp[1]), int(rp[2]), rp[3], int(rp[4])
    m = nq // 2
    size = n + m + 1
    slot = int(rs[0])
    u = 0.0
    for i in range(nq):
        iu = slot - n + i - m
        if iu < 0:
            iu += size
        ie = iu + lead
        if ie >= size:
            ie -= size
        u += rp[5 + i] * (rs[1 + iu] + k_rc * rs[1 + size + ie])
    rs[1 + slot] = u
    rs[1 + size + slot] = e
    rs[0] = float(slot + 1 if slot + 1 < size else 0)
    return u
