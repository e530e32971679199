"""Constant-velocity plateaus of a record: where, at what speed, with what mean force.

A constant-velocity experiment drives the axis at a series of speeds; in each plateau
the motor force balances the steady-state friction, ``F_motor = F_ss(v)`` (the inertial
term vanishes). :func:`find_plateaus` finds those segments and gives each its mean
velocity and force with standard errors:

1. Segmentation. The record (the ``reference`` column when present, else the measured
   position) is cut into short blocks (about 10 ms) and each block gets its velocity (the
   least-squares slope of position over the block). Consecutive blocks whose velocities
   agree within ``tolerance`` (relative) plus the block noise (absolute) form a segment.
2. Transients. In each segment the leading part is dropped until the tracking error
   ``reference - position`` (when there is a reference), the measured velocity and the
   force have settled to their values of the second half of the segment.
3. Statistics. The mean force of the remaining samples, and the velocity (slope of the
   position), each with a batch-means standard error (10 consecutive batches), which stays
   honest when the noise is correlated.

A force that varies with the position (cogging, :mod:`ident.models.position`) makes the
force of a slow plateau drift over the part of a pitch it covers, which step 2 would take
for a transient. ``check_force=False`` keeps such constant-velocity passes (settling and
stationarity judged on velocity and tracking error only), and ``position_force`` removes a
known ``g(x)`` from the force before any test and mean (:mod:`ident.fitting.position`
fits it from those passes).

:func:`lost_plateaus` gives the constant-speed segments (at least ``min_duration`` long)
that gave no plateau and why (:class:`LostSegment`); :func:`lost_line` words them for a
report.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import Dataset
from ident.errors import InputError

BLOCK_DURATION = 0.01  # s, length of the blocks the segmentation works on
N_BATCHES = 10
#: A plateau's force counts as stationary when its two halves agree within this fraction of
#: ``tolerance`` (relative to its level) beyond their noise: the force's counterpart of the
#: speed test of :func:`_constant_speed`, so that a record with almost no force noise does not
#: lose its plateaus to a slow drift of a few hundredths of a newton.
FORCE_TOLERANCE_SHARE = 0.25


@dataclass(frozen=True)
class Plateau:
    """One constant-velocity segment, transients dropped.

    Parameters
    ----------
    t_start, t_stop : float
        Time span of the samples used [s].
    n_samples : int
        Number of samples used.
    velocity : float
        Mean velocity, slope of the position over the span [m/s].
    velocity_stderr : float
        Standard error of ``velocity`` [m/s] (batch means).
    force : float
        Mean motor force over the span [N].
    force_stderr : float
        Standard error of ``force`` [N] (batch means).
    reference_velocity : float or None
        Slope of the reference over the span [m/s] (None without a reference).

    Examples
    --------
    >>> p = Plateau(1.0, 3.0, 2001, 0.01, 1e-6, 20.5, 0.01, 0.01)
    >>> p.duration, p.direction
    (2.0, 1)
    """

    t_start: float
    t_stop: float
    n_samples: int
    velocity: float
    velocity_stderr: float
    force: float
    force_stderr: float
    reference_velocity: float | None = None

    @property
    def duration(self) -> float:
        """Length of the span used [s]."""
        return self.t_stop - self.t_start

    @property
    def direction(self) -> int:
        """+1 for positive, -1 for negative velocity."""
        return 1 if self.velocity > 0 else -1

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"t_start": self.t_start, "t_stop": self.t_stop, "n_samples": self.n_samples,
                "velocity": self.velocity, "velocity_stderr": self.velocity_stderr,
                "force": self.force, "force_stderr": self.force_stderr,
                "reference_velocity": self.reference_velocity}


@dataclass(frozen=True)
class LostSegment:
    """A constant-speed segment of at least ``min_duration`` that gave no plateau, and why.

    Parameters
    ----------
    t_start, t_stop : float
        Time span of the segment [s].
    velocity : float
        Its speed (median block slope of the reference, or of the position) [m/s].
    reason : {"short", "drift", "speed", "sign"}
        ``short``: too short once its transients (the start after a break-away, stick-slip)
        are dropped; ``drift``: its force does not settle (a position force drifts it, say);
        ``speed``: its measured speed is not constant; ``sign``: it moved against its speed.
    settled : float
        What was left once its transients were dropped [s] (``short``), else its length.
    signal : str
        ``short``: the signal that settled last (``speed``, ``force`` or ``tracking error``);
        else empty.
    needed : float
        The settled length a plateau needs: ``min_duration`` in whole blocks [s].
    transient : {"start", "end", ""}
        ``short``: where the longer of the transients dropped lies (``start``: after the segment's
        start, a break-away; ``end``: before its end, the signal leaving its level early); else empty.

    Examples
    --------
    >>> LostSegment(1.0, 1.5, 5e-5, "short", 0.12, "speed").reason
    'short'
    """

    t_start: float
    t_stop: float
    velocity: float
    reason: str
    settled: float
    signal: str = ""
    needed: float = 0.2
    transient: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"t_start": self.t_start, "t_stop": self.t_stop, "velocity": self.velocity, "reason": self.reason,
                "settled": self.settled, "signal": self.signal, "needed": self.needed, "transient": self.transient}


def lost_line(lost: Sequence[LostSegment], axis: str = "linear") -> str | None:
    """One report line naming the speeds of the segments lost and why, in the axis' units
    (mm/s, or mrad/s on a rotary axis); None when none was lost.

    Examples
    --------
    >>> lost = [LostSegment(0.2, 0.7, s * 5e-5, "short", 0.01, "tracking error", 0.2) for s in (1, -1)]
    >>> lost_line(lost + [LostSegment(5.0, 5.5, 0.01, "drift", 0.5)])  # doctest: +NORMALIZE_WHITESPACE
    'no plateau from 3 constant-speed segments of the record: +0.05, -0.05 mm/s too short after the start
    transient (break-away, stick-slip; the tracking error settles last): 0.01 s of the 0.20 s needed; +10 mm/s
    its force does not settle (it drifts, as a position force makes it)'
    """
    from ident.units import unit_system

    if not lost:
        return None
    speed = unit_system(axis).render("mm/s")
    groups: dict[tuple[str, bool, str], list[LostSegment]] = {}
    for segment in lost:  # a short segment whose force settled last drifted with the position, not at its start
        force = segment.signal == "force"
        groups.setdefault((segment.reason, force, "" if force else segment.transient), []).append(segment)
    parts = []
    for (reason, force, transient), segments in groups.items():
        speeds = _speeds(np.array([g.velocity for g in segments]), speed)
        if reason == "short":
            lo, hi = min(g.settled for g in segments), max(g.settled for g in segments)
            left = f"{lo:.2f}" if f"{lo:.2f}" == f"{hi:.2f}" else f"{lo:.2f} to {hi:.2f}"
            if force:
                why = "too short once the force settles (it drifts, as a position force makes it)"
            else:
                signals = " or the ".join(dict.fromkeys(g.signal for g in segments if g.signal))
                if transient == "end":
                    why = "too short before its end transient (" + (
                        f"the {signals} leaves its level early)" if signals else "a signal leaves its level early)")
                else:
                    why = "too short after the start transient (break-away, stick-slip" + (
                        f"; the {signals} settles last)" if signals else ")")
            parts.append(f"{speeds} {why}: {left} s of the {max(g.needed for g in segments):.2f} s needed")
        else:
            parts.append(f"{speeds} " + {"drift": "its force does not settle (it drifts, as a position force makes it)",
                                         "speed": "its measured speed is not constant",
                                         "sign": "it moved against its speed"}[reason])
    what = "segment" if len(lost) == 1 else "segments"
    return f"no plateau from {len(lost)} constant-speed {what} of the record: " + "; ".join(parts)


LISTED_SPEEDS = 6
"""Most speeds of one kind of lost segment the report lists; more are given as their number and range."""


def _speeds(velocity: NDArray[np.float64], unit: str) -> str:
    """The lost segments' speeds [m/s, rad/s] in the report's unit (mm/s, mrad/s): each, or how many and their range.

    Examples
    --------
    >>> _speeds(np.array([5e-5, -5e-5]), "mm/s")
    '+0.05, -0.05 mm/s'
    >>> _speeds(np.linspace(1e-5, 1e-3, 20) * np.resize([1, -1], 20), "mm/s")
    '20 segments at 0.01 to 1 mm/s (both ways)'
    """
    if len(velocity) <= LISTED_SPEEDS:
        return ", ".join(f"{1e3 * v:+.3g}" for v in velocity) + f" {unit}"
    low, high = (f"{1e3 * float(f(np.abs(velocity))):.3g}" for f in (np.min, np.max))
    way = "both ways" if np.any(velocity > 0) and np.any(velocity < 0) else (
        "positive" if velocity[0] > 0 else "negative")
    return f"{len(velocity)} segments at {low if low == high else f'{low} to {high}'} {unit} ({way})"


def _block_slopes(t: NDArray[np.float64], p: NDArray[np.float64], block: int) -> NDArray[np.float64]:
    """Least-squares slope of ``p(t)`` over consecutive blocks of ``block`` samples."""
    nb = len(t) // block
    tb = t[: nb * block].reshape(nb, block)
    pb = p[: nb * block].reshape(nb, block)
    tc = tb - tb.mean(axis=1, keepdims=True)
    pc = pb - pb.mean(axis=1, keepdims=True)
    return np.sum(tc * pc, axis=1) / np.sum(tc * tc, axis=1)


def _robust_sigma(x: NDArray[np.float64]) -> float:
    """White-noise level of a sequence: median absolute second difference / sqrt(6).

    Second differences cancel constant and linear trends, so slow variations of the
    signal itself are not taken for noise.
    """
    if len(x) < 4:
        return 0.0
    return float(1.4826 * np.median(np.abs(np.diff(x, 2))) / math.sqrt(6.0))


def _resolution(p: NDArray[np.float64]) -> float:
    """Smallest non-zero step of a (possibly quantised) signal."""
    steps = np.abs(np.diff(p))
    steps = steps[steps > 0]
    return float(steps.min()) if len(steps) else 0.0


def _segments(v: NDArray[np.float64], rtol: float, atol: float) -> list[tuple[int, int]]:
    """Runs of consecutive blocks whose velocities agree with their running mean."""
    out = []
    start = 0
    total = v[0]
    count = 1
    for j in range(1, len(v)):
        mean = total / count
        if abs(v[j] - mean) <= rtol * abs(mean) + atol:
            total += v[j]
            count += 1
        else:
            out.append((start, j))
            start, total, count = j, v[j], 1
    out.append((start, len(v)))
    return out


def _settled_from(x: NDArray[np.float64], floor: float) -> int:
    """First index after which ``x`` stays near its value of the second half.

    Only violations in the first half count, so that a late outlier does not discard the
    whole segment.
    """
    n = len(x)
    half = x[n // 2:]
    final = float(np.median(half))
    spread = 1.4826 * float(np.median(np.abs(half - final)))
    limit = max(4.0 * spread, floor)
    bad = np.nonzero(np.abs(x[: n // 2] - final) > limit)[0]
    return int(bad[-1] + 1) if len(bad) else 0


def _stationary_from(fb: NDArray[np.float64], start: int, stop: int, min_blocks: int,
                     floor: float = 0.0) -> int | None:
    """Start block from which the block forces ``fb[start:stop]`` look stationary.

    The means of the two halves must agree within four standard errors (batch means)
    plus ``floor`` [N]; when they do not, the leading third is dropped and the test
    repeated once. None when the segment never settles (a pre-sliding transition, a
    drifting force).
    """
    for _ in range(2):
        if stop - start < min_blocks:
            return None
        mid = (start + stop) // 2
        m1, s1 = batch_mean(fb[start:mid], 5)
        m2, s2 = batch_mean(fb[mid:stop], 5)
        if abs(m1 - m2) <= 4.0 * math.hypot(s1, s2) + floor:
            return start
        start += (stop - start) // 3
    return None


def _constant_speed(vb: NDArray[np.float64], tolerance: float, atol: float) -> bool:
    """True when the three thirds of a segment move at the same speed.

    Within ``tolerance / 4`` (relative) plus the block noise: a drifting or curved speed
    (the crest of a sine, a slow ramp) is not a plateau.
    """
    thirds = np.array([part.mean() for part in np.array_split(vb, 3)])
    mean = float(np.mean(vb))
    noise = atol / math.sqrt(max(len(vb) / 3.0, 1.0))
    return bool(np.max(np.abs(thirds - mean)) <= 0.25 * tolerance * abs(mean) + noise)


def batch_mean(x: NDArray[np.float64], n_batches: int = N_BATCHES) -> tuple[float, float]:
    """Mean of ``x`` and its batch-means standard error.

    The record is cut into ``n_batches`` consecutive batches; the standard error is the
    standard deviation of the batch means over ``sqrt(n_batches)``, which accounts for
    correlated noise as long as a batch is longer than the correlation time.

    Examples
    --------
    >>> x = np.random.default_rng(0).normal(5.0, 1.0, 10000)
    >>> m, se = batch_mean(x)
    >>> round(m, 1), bool(0.003 < se < 0.02)
    (5.0, True)
    """
    x = np.asarray(x, dtype=float)
    n_batches = int(min(n_batches, len(x)))
    if n_batches < 2:
        return float(np.mean(x)), math.nan
    means = np.array([b.mean() for b in np.array_split(x, n_batches)])
    return float(np.mean(x)), float(np.std(means, ddof=1) / math.sqrt(n_batches))


def _slope(t: NDArray[np.float64], p: NDArray[np.float64]) -> float:
    tc = t - t.mean()
    return float(np.dot(tc, p - p.mean()) / np.dot(tc, tc))


def _slope_with_stderr(
    t: NDArray[np.float64], p: NDArray[np.float64], n_batches: int = N_BATCHES
) -> tuple[float, float]:
    """Slope of ``p(t)`` and a batch-means standard error (slopes of the batches)."""
    slope = _slope(t, p)
    n_batches = int(min(n_batches, len(t) // 3))
    if n_batches < 2:
        return slope, math.nan
    parts = zip(np.array_split(t, n_batches), np.array_split(p, n_batches))
    slopes = np.array([_slope(tt, pp) for tt, pp in parts])
    # The slope of the whole span is far better determined than a batch mean of slopes:
    # sd(batch slope) / n_batches**1.5 for white position noise, / sqrt(n_batches) for
    # a random-walk velocity; the latter (conservative) is used.
    return slope, float(np.std(slopes, ddof=1) / math.sqrt(n_batches))


def find_plateaus(
    dataset: Dataset,
    *,
    tolerance: float = 0.02,
    min_duration: float = 0.2,
    settle: float = 0.0,
    use_reference: bool | None = None,
    position_force: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
    check_force: bool = True,
) -> tuple[Plateau, ...]:
    """Find the constant-velocity plateaus of a record.

    Parameters
    ----------
    dataset : Dataset
        The record (time, position, force; the ``reference`` column is used when present).
    tolerance : float
        Relative velocity variation [-] still counted as constant (on top of the noise).
    min_duration : float
        Shortest settled plateau kept [s].
    settle : float
        Time dropped at the start of every plateau in any case [s], on top of the
        automatic transient detection.
    use_reference : bool, optional
        Segment on the reference (True) or on the measured position (False); default:
        the reference when the record has one.
    position_force : callable, optional
        ``g(x)`` [N] of the positions [m]: subtracted from the force before the tests and
        the means, so the plateau forces are those of the friction alone.
    check_force : bool
        Require a settled, stationary force (default). False keeps every settled
        constant-velocity pass whatever its force does (passes whose force varies with
        the position, before ``g`` is known).

    Returns
    -------
    tuple of Plateau
        In time order; zero-velocity dwells are left out.

    Raises
    ------
    InputError
        For an invalid ``tolerance`` or ``min_duration``.

    Examples
    --------
    >>> t = np.arange(0.0, 4.0, 1e-3)
    >>> v = np.where(t < 2.0, 0.01, -0.02)
    >>> x = np.cumsum(v) * 1e-3
    >>> F = np.where(v > 0, 21.0, -22.0) + np.random.default_rng(1).normal(0, 0.1, t.size)
    >>> ps = find_plateaus(Dataset(time=t, position=x, force=F))
    >>> [(round(p.velocity, 4), round(p.force, 1)) for p in ps]
    [(0.01, 21.0), (-0.02, -22.0)]
    """
    return _scan(dataset, tolerance=tolerance, min_duration=min_duration, settle=settle, use_reference=use_reference,
                 position_force=position_force, check_force=check_force)[0]


def lost_plateaus(
    dataset: Dataset,
    *,
    tolerance: float = 0.02,
    min_duration: float = 0.2,
    settle: float = 0.0,
    use_reference: bool | None = None,
    position_force: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
    check_force: bool = True,
) -> tuple[LostSegment, ...]:
    """The constant-speed segments :func:`find_plateaus` (same parameters) gives no plateau for.

    A segment counts when it moves at one non-zero speed for at least ``min_duration``
    before its transients are dropped (a planned hold, not a ramp or a dwell).

    Returns
    -------
    tuple of LostSegment
        In time order.

    Examples
    --------
    >>> t = np.arange(0.0, 4.0, 1e-3)
    >>> v = np.where(t < 2.0, 0.01, -0.02)
    >>> x = np.cumsum(v) * 1e-3
    >>> F = np.where(v > 0, 21.0, -22.0) + np.where(t < 1.9, 0.0, 5.0 * (t - 1.9))
    >>> [(round(s.velocity, 3), s.reason) for s in lost_plateaus(Dataset(time=t, position=x, force=F))]
    [(-0.02, 'drift')]
    """
    return _scan(dataset, tolerance=tolerance, min_duration=min_duration, settle=settle, use_reference=use_reference,
                 position_force=position_force, check_force=check_force)[1]


def _scan(dataset: Dataset, *, tolerance: float, min_duration: float, settle: float, use_reference: bool | None,
          position_force: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None, check_force: bool
          ) -> tuple[tuple[Plateau, ...], tuple[LostSegment, ...]]:
    """The plateaus of :func:`find_plateaus` and the segments lost (:func:`lost_plateaus`)."""
    if not (0.0 < tolerance < 1.0):
        raise InputError(f"The 'tolerance' parameter must be in (0, 1). Got {tolerance!r} instead.")
    if not (min_duration > 0.0):
        raise InputError(f"The 'min_duration' parameter must be > 0 s. Got {min_duration!r} instead.")
    t = np.asarray(dataset.time, dtype=float)
    x = np.asarray(dataset.position, dtype=float)
    force = np.asarray(dataset.force, dtype=float)
    if position_force is not None:
        force = force - np.asarray(position_force(x), dtype=float)
    if use_reference is None:
        use_reference = dataset.reference is not None
    if use_reference and dataset.reference is None:
        raise InputError(f"{dataset.source or 'record'}: no 'reference' column to find the plateaus on")
    guide = np.asarray(dataset.reference if use_reference else x, dtype=float)

    dt = float(np.median(np.diff(t)))
    block = max(3, int(round(BLOCK_DURATION / dt)))
    nb = len(t) // block
    if nb < 4:
        return (), ()
    vb = _block_slopes(t, guide, block)
    tblock = block * dt
    atol = max(4.0 * _robust_sigma(vb), 2.0 * _resolution(guide) / tblock, 1e-12)
    # block statistics of the measured signals, for settling
    vmeas = _block_slopes(t, x, block) if use_reference else vb
    fb = force[: nb * block].reshape(nb, block).mean(axis=1)
    f_floor = 4.0 * _robust_sigma(fb)
    v_floor = max(4.0 * _robust_sigma(vmeas), 2.0 * _resolution(x) / tblock)
    err_b = None
    if use_reference:
        err = guide - x
        err_b = err[: nb * block].reshape(nb, block).mean(axis=1)
        e_floor = 4.0 * _robust_sigma(err_b) + _resolution(x)

    # Whole blocks, a rounding of the time step (0.2 s of 1 ms steps is 200.00000000000003 of them)
    # not counting as one more.
    min_blocks = max(4, int(math.ceil(min_duration / tblock * (1.0 - 1e-9))))
    settle_blocks = int(math.ceil(settle / tblock * (1.0 - 1e-9))) if settle > 0 else 0
    plateaus = []
    lost: list[LostSegment] = []

    def lose(j0: int, j1: int, v: float, reason: str, settled: float, signal: str = "", transient: str = "") -> None:
        lost.append(LostSegment(float(t[j0 * block]), float(t[min(j1 * block, len(t) - 1)]), v, reason,
                                float(settled), signal, min_blocks * tblock, transient))

    for j0, j1 in _segments(vb, tolerance, atol):
        j1 -= 1  # the last block may hold the start of the next move
        if j1 - j0 < min_blocks:
            continue
        v_seg = float(np.median(vb[j0:j1]))
        if abs(v_seg) <= atol or (np.any(np.sign(vb[j0:j1]) != np.sign(v_seg)) and abs(v_seg) < 3 * atol):
            continue  # a dwell, or a speed that cannot be told from zero
        start = j0 + settle_blocks
        if j1 - start < min_blocks:
            lose(j0, j1, v_seg, "short", max(j1 - start, 0) * tblock, transient="start")
            continue
        signals = [("speed", vmeas, max(v_floor, 0.5 * tolerance * abs(v_seg)))]
        f_level = FORCE_TOLERANCE_SHARE * tolerance * float(np.median(np.abs(fb[start:j1])))
        if check_force:
            signals.append(("force", fb, f_floor))
        if err_b is not None:
            signals.append(("tracking error", err_b, e_floor))
        heads = [_settled_from(sig[start:j1], floor) for _, sig, floor in signals]
        tails = [_settled_from(sig[start:j1][::-1], floor) for _, sig, floor in signals]
        j_end = j1
        start, j1 = start + max(heads), j1 - max(tails)
        if j1 - start < min_blocks:
            at_start = max(heads) >= max(tails)
            last = signals[int(np.argmax(heads if at_start else tails))][0]
            lose(j0, j_end, v_seg, "short", max(j1 - start, 0) * tblock, last, "start" if at_start else "end")
            continue
        stationary = _stationary_from(fb, start, j1, min_blocks, f_level) if check_force else start
        if stationary is None or not _constant_speed(vb[stationary:j1], tolerance, atol):
            lose(j0, j_end, v_seg, "drift" if stationary is None else "speed", (j_end - j0) * tblock)
            continue
        start = stationary
        i0, i1 = start * block, j1 * block
        ts, xs = t[i0:i1], x[i0:i1]
        velocity, velocity_se = _slope_with_stderr(ts, xs)
        if velocity == 0.0 or np.sign(velocity) != np.sign(v_seg):
            lose(j0, j_end, v_seg, "sign", (j_end - j0) * tblock)
            continue
        mean_force, force_se = batch_mean(force[i0:i1])
        ref_v = _slope(ts, guide[i0:i1]) if use_reference else None
        plateaus.append(Plateau(float(ts[0]), float(ts[-1]), int(i1 - i0), velocity, velocity_se,
                                mean_force, force_se, ref_v))
    return tuple(plateaus), tuple(lost)


def plateau_arrays(plateaus: tuple[Plateau, ...]) -> dict[str, NDArray[np.float64]]:
    """Columns of a plateau list: ``velocity``, ``velocity_stderr``, ``force``, ``force_stderr``.

    Examples
    --------
    >>> plateau_arrays((Plateau(0, 1, 10, 0.1, 0.0, 25.0, 0.1),))["force"]
    array([25.])
    """
    return {
        "velocity": np.array([p.velocity for p in plateaus], dtype=float),
        "velocity_stderr": np.array([p.velocity_stderr for p in plateaus], dtype=float),
        "force": np.array([p.force for p in plateaus], dtype=float),
        "force_stderr": np.array([p.force_stderr for p in plateaus], dtype=float),
    }
