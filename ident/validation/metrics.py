"""Metrics of a validation run: tracking and contour error, quadrant glitches, chattering."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.data.filters import Workspace, compiled_recursion, highpass_mean_squares, sos_filtfilt
from ident.units import axis_entry, render_unit

CHATTER_CUTOFF_HZ = 100.0
"""Corner of the high-pass part of the control signal that the chattering index measures."""


def contour_error(x: NDArray[np.float64], y: NDArray[np.float64], radius: float,
                  out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Radial (contour) error of a circle test, ``sqrt(x^2 + y^2) - R`` [m], positive outwards
    (into ``out`` when given: an array of ``x``'s shape).

    The square root of the sum of squares, not ``hypot``: within an ulp of it (3.5e-18 m on a
    30 mm circle), at less than half its cost, and monotone in ``x^2 + y^2``, so that its peak
    follows from that sum's extremes (:func:`contour_peak`). Positions in metres lie far from
    where the squares overflow or underflow.

    Examples
    --------
    >>> contour_error(np.array([0.0301]), np.array([0.0]), 0.03).round(6)
    array([0.0001])
    """
    error = radius_squares(x, y, out)
    np.sqrt(error, out=error)
    error -= radius
    return error


def radius_squares(x: NDArray[np.float64], y: NDArray[np.float64],
                   out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """``x^2 + y^2`` [m^2] (into ``out``, which may be ``x`` or ``y``): the one operation order of
    :func:`contour_error` and :func:`contour_peak`, whose bits must agree.

    Examples
    --------
    >>> radius_squares(np.array([3.0]), np.array([4.0])).tolist()
    [25.0]
    """
    squares = np.square(y)  # first: ``out`` may be ``y``
    total = np.multiply(x, x, out=out)
    total += squares
    return total


EXTREME_MARGIN = 1e-12
"""Relative margin of :func:`norm_peak`'s candidates in ``x^2 + y^2`` (a thousand times the
rounding of ``hypot`` and of the sum of squares together)."""


def contour_peak(x: NDArray[np.float64], y: NDArray[np.float64], radius: float) -> float:
    """``max |contour_error(x, y, radius)|`` [m], bit for bit, from the extremes of ``x^2 + y^2``.

    The rounded ``sqrt(s) - R`` never decreases with ``s``, so its magnitude is largest at the
    largest or the smallest ``s``: two square roots instead of one a sample (a NaN gives NaN).

    Examples
    --------
    >>> x, y = np.array([0.0301, 0.03, 0.0299]), np.array([0.0, 1e-4, 0.0])
    >>> contour_peak(x, y, 0.03) == float(np.abs(contour_error(x, y, 0.03)).max())
    True
    """
    sq = radius_squares(x, y)
    ends = np.sqrt(np.array([sq.max(), sq.min()]))
    ends -= radius
    return float(np.abs(ends).max())


def norm_peak(x: NDArray[np.float64], y: NDArray[np.float64], sq: NDArray[np.float64] | None = None) -> float:
    """``max hypot(x, y)`` (in their unit), bit for bit, with ``hypot`` at the largest ``x^2 + y^2`` only.

    ``hypot`` is within an ulp of ``sqrt(x^2 + y^2)``, so its largest value lies among the samples
    whose ``x^2 + y^2`` is within :data:`EXTREME_MARGIN` of the largest; ``sq`` is ``x^2 + y^2``
    when the caller has it. Non-finite or tiny sums take the whole formula (a NaN gives NaN, as
    ``np.hypot(x, y).max()`` does).

    Examples
    --------
    >>> x, y = np.array([3e-6, -1e-6, 0.0]), np.array([4e-6, 0.0, -2e-6])
    >>> norm_peak(x, y) == float(np.hypot(x, y).max())
    True
    """
    if sq is None:
        sq = np.square(x)
        sq += np.square(y)
    high = float(sq.max()) if sq.size else math.nan
    if not (math.isfinite(high) and high > 1e-280):
        return float(np.hypot(x, y).max())
    near = sq >= high * (1.0 - EXTREME_MARGIN)
    return float(np.hypot(x[near], y[near]).max())


def abs_peak(values: NDArray[np.float64]) -> float:
    """``max |values|`` from the largest and the smallest value (no array of magnitudes; NaN gives NaN).

    Examples
    --------
    >>> abs_peak(np.array([1.0, -3.0, 2.0])), abs_peak(np.array([-0.0]))
    (3.0, 0.0)
    """
    # + 0.0: -0.0 (all values -0.0) becomes the 0.0 that np.abs(...).max() gives.
    return float(np.maximum(values.max(), -values.min())) + 0.0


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
    if is_sorted(t):  # a window is a slice: no pass over the whole record per reversal
        for tr in reversals:
            part = error[np.searchsorted(t, tr, side="left"):np.searchsorted(t, tr + window, side="right")]
            out.append(float(np.abs(part).max()) if part.size else float("nan"))
        return np.array(out)
    for tr in reversals:
        inside = (t >= tr) & (t <= tr + window)
        out.append(float(np.abs(error[inside]).max()) if inside.any() else float("nan"))
    return np.array(out)


def is_sorted(t: NDArray[np.float64]) -> bool:
    """Whether ``t`` never decreases (then time windows are slices found by bisection).

    Examples
    --------
    >>> is_sorted(np.array([0.0, 0.1, 0.1, 0.2])), is_sorted(np.array([0.0, 0.2, 0.1]))
    (True, False)
    """
    return bool(np.all(t[1:] >= t[:-1]))


PARALLEL_SAMPLES = 200_000
"""Rows at least this long are filtered in threads, one a row, where the filter runs in blocks
(numpy releases the GIL in the products, so the rows use the cores; the numbers are those of
one thread)."""


FUSED_ROWS = 4
"""Rows from which the compiled filter also sums the squares itself
(:func:`~ident.data.filters.highpass_mean_squares`), faster in one pass. It keeps each sample
with its forward pass in every vector lane, twice the memory of the filtered rows when the rows
fill the lanes and more when they do not: fewer rows, such as a validation's two long forces,
keep the filtered rows and subtract them."""


def chattering_indices(u: NDArray[np.float64] | Sequence[NDArray[np.float64]], sample_time: float,
                       cutoff_hz: float = CHATTER_CUTOFF_HZ, parallel: bool = True,
                       work: Workspace | None = None) -> NDArray[np.float64]:
    """:func:`chattering_index` of each row of ``u`` [N].

    The rows are filtered together, sample by sample in the compiled kernel (four rows at a
    time as the lanes of a vector with AVX2: pass many rows at once; scipy's recursion bit for
    bit); from :data:`FUSED_ROWS` rows on, the mean square of each row's part above the
    low-pass is summed there too, in numpy's order, eight rows at a time with AVX-512F from
    five rows on (:func:`~ident.data.filters.highpass_mean_squares`).
    Without a compiler the filter runs in blocks of matrix products (the same to rounding):
    short rows together, rows of :data:`PARALLEL_SAMPLES` or more one at a time, in threads
    unless ``parallel`` is False (then one after the other in this thread, reusing the memory:
    for a caller that keeps the other core busy). ``u`` may be a list of equally long rows
    (e.g. views of the runs' forces), filtered without a stacked copy. ``work`` is memory the
    filter reuses from call to call (:class:`~ident.data.filters.Workspace`; for a caller that
    filters many runs in one thread); default: a new one for this call, which rows filtered in
    turn share (threads each have their own). The numbers are the same either way.

    Examples
    --------
    >>> u = np.where(np.arange(2000) % 2 == 0, 10.0, -10.0)
    >>> chattering_indices(np.stack([u, 0.5 * u]), 1e-4).round(1).tolist()
    [10.0, 5.0]
    """
    fs = 1.0 / sample_time
    if cutoff_hz >= 0.5 * fs:
        return np.zeros(len(u))
    given_apart = isinstance(u, (list, tuple))
    rows = [np.asarray(row, dtype=float) for row in u] if given_apart else np.atleast_2d(np.asarray(u, dtype=float))
    width = len(rows[0])
    here = Workspace() if work is None else work
    sos = here.butter(4, cutoff_hz / (0.5 * fs))
    # Pad by several time constants of the filter, so the ends add no spurious content.
    padlen = min(width - 1, int(10 * fs / cutoff_hz))
    compiled = compiled_recursion() is not None
    workers = min(len(rows), os.cpu_count() or 1)
    # In blocks: long rows in threads, one a row; short ones, or on one core, filtered together (rows
    # given apart as if stacked, without the copy). Compiled: every row in one call (lanes of vectors).
    apart = not compiled and workers >= 2 and width >= PARALLEL_SAMPLES
    groups: list[Any] = [[row] for row in rows] if apart else [rows]

    def indices(group: Sequence[NDArray[np.float64]], memory: Workspace) -> NDArray[np.float64]:
        if compiled and len(group) >= FUSED_ROWS:  # the same numbers in one pass, without the filtered rows
            return np.sqrt(highpass_mean_squares(sos, group, padlen, memory))
        low = sos_filtfilt(sos, group, padlen, memory, compiled)  # a view of memory: used before its next call
        high = low if compiled else memory.take("high", low.shape)  # compiled: rows of its own, overwritten
        for r, row in enumerate(group):
            np.subtract(row, low[r], out=high[r])
        high *= high
        return np.sqrt(np.mean(high, axis=1))

    if not apart or not parallel:
        return np.concatenate([indices(group, here) for group in groups])
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=workers) as pool:
        return np.concatenate(list(pool.map(indices, groups, [here] + [Workspace() for _ in groups[1:]])))


def chattering_index(u: NDArray[np.float64], sample_time: float, cutoff_hz: float = CHATTER_CUTOFF_HZ) -> float:
    """RMS of the control signal's part above ``cutoff_hz`` [N].

    The high-frequency part is ``u`` minus its zero-phase low-pass (4th-order Butterworth
    run forwards and backwards, :func:`~ident.data.filters.sos_filtfilt`, sample by sample in
    the compiled kernel where it loads). Smooth control scores near 0;
    switching between ``+K`` and ``-K`` at the sample rate scores about ``K``.

    Examples
    --------
    >>> u = np.where(np.arange(2000) % 2 == 0, 10.0, -10.0)
    >>> round(chattering_index(u, 1e-4), 1)
    10.0
    >>> chattering_index(np.sin(np.linspace(0, 6, 2000)), 1e-4) < 1e-3
    True
    """
    return float(chattering_indices(np.asarray(u, dtype=float)[None], sample_time, cutoff_hz)[0])


METRIC_UNITS: dict[str, str] = {"rms_error": "m", "max_error": "m", "glitches": "m", "glitch_mean": "m",
                                "chattering": "N", "glitch_reduction_pct": "%",
                                "rms_error_x": "m", "rms_error_y": "m", "max_error_x": "m", "max_error_y": "m",
                                "contour_rms": "m", "contour_max": "m", "control_effort": "N",
                                "glitch_per_revolution": "m"}
"""Linear SI unit of each unit-bearing figure of a run (``metrics.json`` ``units``); a rotary
axis' are rendered from them (:func:`ident.units.render_unit`: rad, N m)."""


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
    glitch_per_revolution : tuple of float
        Mean glitch height of each whole revolution (or sine period) in the evaluation
        window [m] (:func:`glitch_per_revolution`; empty for a reference from a file).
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
    glitch_per_revolution: tuple[float, ...] = ()

    def to_dict(self, axis: str = "linear") -> dict:
        """JSON-ready values (contract keys of ``metrics.json`` first).

        ``axis``: the axis kind (:mod:`ident.units`); on a rotary axis the ``units`` are
        rad and N m and the entry ends with ``"axis_kind": "rotary"`` (a linear entry has
        no such key). The values are the same numbers either way.
        """
        return {
            "rms_error": self.rms_error, "max_error": self.max_error, "glitches": list(self.glitches),
            "glitch_mean": self.glitch_mean, "chattering": self.chattering,
            "glitch_reduction_pct": self.glitch_reduction_pct,
            "rms_error_x": self.rms_error_x, "rms_error_y": self.rms_error_y,
            "max_error_x": self.max_error_x, "max_error_y": self.max_error_y,
            "contour_rms": self.contour_rms, "contour_max": self.contour_max,
            "control_effort": self.control_effort,
            "glitch_per_revolution": list(self.glitch_per_revolution),
            # A percentage is the same on every axis kind (the unit table names only dimensional units).
            "units": {name: render_unit(unit, axis) for name, unit in METRIC_UNITS.items()},
            **axis_entry(axis),
        }


def reduction_pct(base: float, value: float) -> float | None:
    """``(base - value) / base * 100`` [%], None when the base is 0.

    Examples
    --------
    >>> reduction_pct(10.0, 4.0)
    60.0
    """
    return None if base == 0 else float((base - value) / base * 100.0)


def rms(values: NDArray[np.float64]) -> float:
    """Root mean square of ``values`` (in their unit).

    Examples
    --------
    >>> rms(np.array([3.0, -3.0]))
    3.0
    """
    return float(np.sqrt(np.mean(np.square(values))))


PAIRWISE_LEAF = 1 << 13
"""Samples of one chunk of :func:`pairwise_sums` (a node of numpy's pairwise summation tree: at
least its 128-sample block; small enough that a chunk's temporaries stay in the cache)."""


def pairwise_sums(n: int, leaf_sums: Callable[[int, int], tuple[float, ...]], leaf: int = PAIRWISE_LEAF,
                  start: int = 0) -> tuple[float, ...]:
    """Sums of ``n`` values, each bit for bit ``np.add.reduce`` of the whole, from chunks.

    numpy adds the values of a contiguous array pairwise: a stretch of more than 128
    values is split at half its length rounded down to a multiple of 8, and the two halves'
    sums are added. Stopping that recursion at stretches of at most ``leaf`` samples and
    summing each with ``np.add.reduce`` gives the same tree, so the same number, without the
    whole array: ``leaf_sums(lo, hi)`` returns the sums of stretch ``[lo, hi)`` of each
    quantity (one pass computes several).

    Examples
    --------
    >>> x = np.random.default_rng(0).standard_normal(100_003)
    >>> sq = pairwise_sums(len(x), lambda lo, hi: (float(np.add.reduce(np.square(x[lo:hi]))),), 1000)
    >>> sq[0] == float(np.sum(np.square(x)))
    True
    """
    if n <= max(leaf, 128):
        return leaf_sums(start, start + n)
    half = n // 2
    half -= half % 8
    left = pairwise_sums(half, leaf_sums, leaf, start)
    right = pairwise_sums(n - half, leaf_sums, leaf, start + half)
    return tuple(a + b for a, b in zip(left, right))


@dataclass(frozen=True)
class WindowFigures:
    """Error and force figures of a two-axis run over its evaluation window (SI units).

    Attributes
    ----------
    rms_error, max_error : float
        RMS and peak of the tracking-error norm [m].
    rms_error_x, max_error_x, rms_error_y, max_error_y : float
        RMS and peak of each axis' tracking error [m].
    contour_rms, contour_max : float
        RMS and peak of the contour error (circle) or of the x tracking error [m].
    control_effort : float
        RMS of both axes' motor forces pooled [N].
    glitches : tuple of float
        Peak contour error in each reversal window [m] (NaN for a window without samples).
    """

    rms_error: float
    max_error: float
    rms_error_x: float
    max_error_x: float
    rms_error_y: float
    max_error_y: float
    contour_rms: float
    contour_max: float
    control_effort: float
    glitches: tuple[float, ...]


def window_figures(t: NDArray[np.float64], start: int, reference: tuple[NDArray[np.float64], NDArray[np.float64]],
                   position: tuple[NDArray[np.float64], NDArray[np.float64]],
                   force: tuple[NDArray[np.float64], NDArray[np.float64]], radius: float | None,
                   reversals: tuple[float, ...], window: float) -> WindowFigures:
    """The figures of samples ``start:`` of an increasing time base, in chunks that stay in the cache.

    The same numbers, bit for bit, as the whole-record formulas: ``rms`` of each axis' error
    ``r - x``, of the contour error (:func:`contour_error`, or the x error when ``radius`` is
    None) and of the two forces one after the other; the RMS of the error norm from the two
    axes' sums of squares, ``sqrt((sum e_x^2 + sum e_y^2) / m)`` (:func:`norm_rms`); peaks of the
    magnitudes (the norm's ``hypot`` by :func:`norm_peak`); :func:`glitch_heights` of the contour
    error (sums by :func:`pairwise_sums`, peaks are exact in any order). No array of the
    record's length is made.

    Parameters
    ----------
    t : ndarray
        Time [s], never decreasing.
    start : int
        First sample of the evaluation window.
    reference, position : (ndarray, ndarray)
        Reference and true position of the x and the y axis [m].
    force : (ndarray, ndarray)
        Motor force of each axis [N].
    radius : float or None
        Circle radius [m]; None: the contour error is the x tracking error.
    reversals : tuple of float
        Reversal times [s] (inside the window).
    window : float
        Glitch window after each reversal [s].

    Examples
    --------
    >>> t = np.arange(6) * 0.1
    >>> z = np.zeros(6)
    >>> w = window_figures(t, 2, (z, z), (np.full(6, -1e-6), z), (np.ones(6), -np.ones(6)), None, (0.3,), 0.1)
    >>> w.rms_error, w.max_error_y, w.control_effort, w.glitches
    (1e-06, 0.0, 1.0, (1e-06,))
    """
    m = len(t) - start
    bounds = glitch_bounds(t, reversals, window)
    first, last = np.array([w0 for w0, _ in bounds], dtype=np.intp), np.array([w1 for _, w1 in bounds], dtype=np.intp)
    live = first < last  # windows with samples
    # Peaks of the norm, |e_x|, |e_y|, |contour| and of each glitch window (None: no sample yet);
    # np.maximum keeps a NaN, as the peak of the whole array would.
    peaks: list[float | None] = [None] * 4
    glitch: list[float | None] = [None] * len(bounds)
    (rx, ry), (px, py), (fx, fy) = reference, position, force
    # A chunk's temporaries, reused from chunk to chunk (they stay in the cache).
    size = min(m, PAIRWISE_LEAF)
    ex_buf, ey_buf, sq_buf, sy_buf = (np.empty(size) for _ in range(4))

    def leaf(lo: int, hi: int) -> tuple[float, ...]:
        a, b = start + lo, start + hi
        ex = np.subtract(rx[a:b], px[a:b], out=ex_buf[:b - a])
        ey = np.subtract(ry[a:b], py[a:b], out=ey_buf[:b - a])
        sq, sq_y = np.square(ex, out=sq_buf[:b - a]), np.square(ey, out=sy_buf[:b - a])
        sums = [float(np.add.reduce(sq)), float(np.add.reduce(sq_y))]
        sq += sq_y
        peaks[0] = _peak(peaks[0], norm_peak(ex, ey, sq))
        peaks[1], peaks[2] = _peak(peaks[1], abs_peak(ex)), _peak(peaks[2], abs_peak(ey))
        if radius is None:
            ce, sums_ce = ex, sums[0]
        else:
            ce = contour_error(px[a:b], py[a:b], radius, out=ex)  # e_x is done with
            sums_ce = float(np.add.reduce(np.square(ce, out=sq)))
        mag = np.abs(ce, out=sy_buf[:b - a])
        peaks[3] = _peak(peaks[3], mag)
        # The glitch windows that meet the chunk (mag: |contour error| of the chunk).
        for j in np.flatnonzero(live & (first < b) & (last > a)).tolist():
            glitch[j] = _peak(glitch[j], mag[max(int(first[j]), a) - a:min(int(last[j]), b) - a])
        return (*sums, sums_ce)

    def force_leaf(lo: int, hi: int) -> tuple[float, ...]:
        # The two forces one after the other: a chunk may straddle the end of the first.
        parts = [f[start + max(lo, off) - off:start + min(hi, off + m) - off]
                 for f, off in ((fx, 0), (fy, m)) if max(lo, off) < min(hi, off + m)]
        values = parts[0] if len(parts) == 1 else np.concatenate(parts)
        return (float(np.add.reduce(np.square(values))),)

    sum_x, sum_y, sum_ce = pairwise_sums(m, leaf)
    (effort,) = pairwise_sums(2 * m, force_leaf)
    r = [norm_rms(sum_x, sum_y, m), *(float(np.sqrt(s / m)) for s in (sum_x, sum_y, sum_ce))]
    p = [float("nan") if v is None else v for v in (*peaks, *glitch)]
    return WindowFigures(r[0], p[0], r[1], p[1], r[2], p[2], r[3], p[3], float(np.sqrt(effort / (2 * m))),
                         tuple(p[4:]))


def norm_rms(sum_x: float, sum_y: float, count: int) -> float:
    """RMS of the tracking-error norm from the sums of squares of its two axes' errors [m]:
    ``sqrt((sum_x + sum_y) / count)``, the definition of ``rms_error`` (the chunked and the
    whole-record figures and the Monte Carlo's: one formula, the same bits).

    Examples
    --------
    >>> norm_rms(9.0, 16.0, 1)
    5.0
    """
    return float(np.sqrt((sum_x + sum_y) / count))


def glitch_bounds(t: NDArray[np.float64], reversals: tuple[float, ...], window: float) -> list[tuple[int, int]]:
    """Sample range ``[lo, hi)`` of each glitch window ``[t_r, t_r + window]`` of an increasing time base.

    Examples
    --------
    >>> glitch_bounds(np.arange(10) * 0.1, (0.25,), 0.2)
    [(3, 5)]
    """
    return [(int(np.searchsorted(t, tr, side="left")), int(np.searchsorted(t, tr + window, side="right")))
            for tr in reversals]


@dataclass(frozen=True)
class SpreadFigures:
    """The figures a Monte Carlo summarises of a two-axis run (SI units).

    Attributes
    ----------
    rms_error : float
        RMS of the tracking-error norm over the evaluation window [m].
    glitches : tuple of float
        Peak contour error in each reversal window [m] (NaN for a window without samples).
    chattering : float
        Chattering index of both axes pooled by RMS [N].
    """

    rms_error: float
    glitches: tuple[float, ...]
    chattering: float

    @property
    def glitch_mean(self) -> float:
        """Mean glitch height [m]."""
        return float(np.mean(np.array(self.glitches)))


def spread_figures(t: NDArray[np.float64], start: int, reference: tuple[NDArray[np.float64], NDArray[np.float64]],
                   position: tuple[NDArray[np.float64], NDArray[np.float64]],
                   force: tuple[NDArray[np.float64], NDArray[np.float64]], radius: float | None,
                   reversals: tuple[float, ...], window: float, sample_time: float,
                   work: Workspace | None = None, indices: NDArray[np.float64] | None = None) -> SpreadFigures:
    """RMS error, glitches and chattering of samples ``start:`` alone, bit for bit those of a whole evaluation.

    The same numbers as :func:`window_figures` (``rms_error``, ``glitches``) and the pooled
    :func:`chattering_indices` of the two forces, computed with only the samples each needs:
    the two axes' sums of squares in one pass of the compiled kernel (numpy's pairwise order;
    without a compiler in chunks of :func:`pairwise_sums` through a buffer reused from chunk to
    chunk), the contour error only inside the glitch windows, the chattering filter in this
    thread (a caller that runs many of these, such as a Monte Carlo's workers, keeps the cores
    busy itself). Arguments as :func:`window_figures`; ``sample_time`` [s]; ``work`` the filter's
    reused memory (:func:`chattering_indices`); ``indices`` the two forces' chattering indices
    from ``start`` on [N] when the caller has them (e.g. filtered with other runs' forces in one
    call: the same numbers), else None.

    Examples
    --------
    >>> t = np.arange(6) * 0.1
    >>> z = np.zeros(6)
    >>> f = spread_figures(t, 2, (z, z), (np.full(6, -1e-6), z), (z, z), None, (0.3,), 0.1, 0.1)
    >>> f.rms_error, f.glitches, f.chattering
    (1e-06, (1e-06,), 0.0)
    """
    m = len(t) - start
    (rx, ry), (px, py) = reference, position
    lib = compiled_recursion()
    if lib is not None:  # numpy's sums in one pass, without the errors' arrays
        sum_x, sum_y = (float(v) for v in lib.sq_diff_sums((rx[start:], ry[start:]), (px[start:], py[start:])))
    else:
        buf = np.empty(min(m, PAIRWISE_LEAF))

        def leaf(lo: int, hi: int) -> tuple[float, ...]:
            a, b = start + lo, start + hi
            ex = np.subtract(rx[a:b], px[a:b], out=buf[:b - a])
            sum_x = float(np.add.reduce(np.square(ex, out=ex)))
            ey = np.subtract(ry[a:b], py[a:b], out=buf[:b - a])
            return sum_x, float(np.add.reduce(np.square(ey, out=ey)))

        sum_x, sum_y = pairwise_sums(m, leaf)
    glitches = []
    for w0, w1 in glitch_bounds(t, reversals, window):
        lo, hi = max(w0, start), min(w1, len(t))
        if lo >= hi:
            glitches.append(float("nan"))
            continue
        glitches.append(float(np.abs(rx[lo:hi] - px[lo:hi]).max()) if radius is None
                        else contour_peak(px[lo:hi], py[lo:hi], radius))
    if indices is None:
        indices = chattering_indices([force[0][start:], force[1][start:]], sample_time, parallel=False, work=work)
    pooled = math.sqrt(0.5 * float(np.sum(indices ** 2)))
    return SpreadFigures(norm_rms(sum_x, sum_y, m), tuple(glitches), pooled)


def _peak(so_far: float | None, values: NDArray[np.float64] | float) -> float:
    """The larger of ``so_far`` (None: none yet) and the peak of ``values`` (an array or a number;
    NaN wins, as in ``max``)."""
    peak = values if isinstance(values, float) else float(values.max())
    return peak if so_far is None else float(np.maximum(so_far, peak))


REVERSALS_PER_PERIOD = {"circle": 4, "sine": 2}
"""Reversals evaluated in one revolution (circle: the four quadrant crossings) or one sine period."""


def glitch_per_revolution(glitches: NDArray[np.float64] | tuple[float, ...], kind: str) -> tuple[float, ...]:
    """Mean glitch height of each revolution [m]: the glitches in consecutive groups of one period.

    Parameters
    ----------
    glitches : array_like
        Glitch height after each reversal, in time order [m] (:func:`glitch_heights`).
    kind : str
        Reference kind: ``circle`` (4 reversals a revolution), ``sine`` (2 a period); any
        other (a reference from a file, no period) gives an empty tuple.

    Returns
    -------
    tuple of float
        One mean per whole revolution; an incomplete last group is left out.

    Examples
    --------
    >>> [round(g * 1e6, 9) for g in glitch_per_revolution([4e-6, 2e-6, 4e-6, 2e-6, 1e-6, 1e-6, 1e-6, 1e-6, 9e-6],
    ...                                                   "circle")]
    [3.0, 1.0]
    >>> glitch_per_revolution([1e-6, 2e-6], "csv")
    ()
    """
    per = REVERSALS_PER_PERIOD.get(kind, 0)
    g = np.asarray(glitches, dtype=float)
    if per == 0 or len(g) < per:
        return ()
    whole = len(g) // per
    return tuple(float(v) for v in g[:whole * per].reshape(whole, per).mean(axis=1))


def per_revolution_text(values: tuple[float, ...], unit: str = "um") -> str:
    """The per-revolution glitches for a report line (in um, or ``unit``: urad on a rotary axis),
    empty below two revolutions.

    Examples
    --------
    >>> per_revolution_text((3e-6, 1.25e-6))
    '  per rev [um]: 3.000 1.250'
    >>> per_revolution_text((3e-6, 1.25e-6), "urad")
    '  per rev [urad]: 3.000 1.250'
    >>> per_revolution_text((3e-6,))
    ''
    """
    if len(values) < 2:
        return ""
    return f"  per rev [{unit}]: " + " ".join(f"{v * 1e6:.3f}" for v in values)
