"""Velocity reversals of a measured displacement and the branches between them.

A reversal is confirmed by hysteresis (a zig-zag detector): while the axis moves up, the
running maximum is tracked; the maximum becomes a reversal once the position has come
back from it by more than ``hysteresis``. Encoder quantisation and noise smaller than
the band never make a reversal, and no filtering shifts the turning points. Branches
shorter than ``min_excursion`` are kept as reversals (they matter for the memory of the
model) but flagged as too short to give a virgin-curve estimate.

Each branch knows the extent over which the Masing rule holds for it: a branch that
starts at reversal ``r_k`` follows ``F_r - 2 F_vc(|x - x_r| / 2)`` until it reaches
the previous turning point ``r_{k-1}`` (there it joins the older branch, the
non-local memory of Maxwell-slip models); for the first branch after loading from rest
that limit is twice the virgin excursion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.units import UnitSystem, check_axis, unit_system

#: Hysteresis band in multiples of the position resolution (quantum or noise) by default.
HYSTERESIS_FACTOR = 5.0
#: Default minimum excursion of a branch used for virgin-curve estimates, in hysteresis bands.
EXCURSION_FACTOR = 40.0
#: A record starts at rest when it does not move (by more than the band) for this long [s].
REST_DURATION = 0.05


@dataclass(frozen=True)
class Reversal:
    """One confirmed velocity reversal (turning point).

    Attributes
    ----------
    index : int
        Sample index of the turning point (the last sample at the extreme position).
    time : float
        Its time [s].
    position : float
        Its position [m].
    kind : str
        ``"max"`` (motion was upwards) or ``"min"``.
    """

    index: int
    time: float
    position: float
    kind: str

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"index": self.index, "time": self.time, "position": self.position, "kind": self.kind}


@dataclass(frozen=True)
class Branch:
    """The motion between two turning points (or from rest to the first one).

    Attributes
    ----------
    start, stop : int
        Sample range ``[start, stop]`` (inclusive): ``start`` is the origin (the reversal
        or the last sample at rest), ``stop`` the next reversal or the record's end.
    direction : int
        +1 while the position increases, -1 while it decreases.
    origin : float
        Position of the origin [m].
    from_rest : bool
        True for the loading from rest (virgin branch), False after a reversal.
    excursion : float
        ``|x[stop] - origin|`` [m].
    masing_extent : float
        Displacement from the origin over which the Masing rule holds [m] (see module
        docstring; ``inf`` for the virgin branch).
    usable : bool
        True when the excursion reaches ``min_excursion`` (gives a virgin-curve estimate).
    """

    start: int
    stop: int
    direction: int
    origin: float
    from_rest: bool
    excursion: float
    masing_extent: float
    usable: bool

    def valid_stop(self, x: NDArray[np.float64]) -> int:
        """Last index (inclusive) of the branch inside its Masing extent."""
        d = self.direction * (np.asarray(x[self.start:self.stop + 1]) - self.origin)
        beyond = np.flatnonzero(d > self.masing_extent)
        return self.stop if len(beyond) == 0 else self.start + int(beyond[0]) - 1

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready; an infinite extent becomes None)."""
        return {"start": self.start, "stop": self.stop, "direction": self.direction, "origin": self.origin,
                "from_rest": self.from_rest, "excursion": self.excursion,
                "masing_extent": self.masing_extent if math.isfinite(self.masing_extent) else None,
                "usable": self.usable}


@dataclass(frozen=True)
class Reversals:
    """Result of :func:`find_reversals`.

    Attributes
    ----------
    reversals : tuple of Reversal
        Confirmed turning points, in time order.
    branches : tuple of Branch
        The branches (from rest if the record starts at rest, then one per reversal).
    hysteresis : float
        Band used to confirm a reversal [m].
    min_excursion : float
        Shortest branch used for virgin-curve estimates [m].
    resolution : float
        Position resolution seen in the data (quantum or noise) [m].
    starts_at_rest : bool
        Whether the record starts at rest (no pre-sliding memory).
    rest_stop : int
        Last index of the initial rest (``-1`` when not at rest).
    axis : {"linear", "rotary"}
        Axis kind of the record (:mod:`ident.units`): the report and the figure name um, or
        urad; the numbers are SI either way (m, or rad).
    time, position : ndarray
        The record the reversals were found in (time [s], position [m]), for the figure.
    """

    reversals: tuple[Reversal, ...]
    branches: tuple[Branch, ...]
    hysteresis: float
    min_excursion: float
    resolution: float
    starts_at_rest: bool
    rest_stop: int
    axis: str = "linear"
    time: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)
    position: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)

    @property
    def usable_branches(self) -> tuple[Branch, ...]:
        """Branches long enough for a virgin-curve estimate."""
        return tuple(b for b in self.branches if b.usable)

    def report(self, units: UnitSystem | None = None) -> str:
        """Short text summary (lengths in micro-units of the axis kind's position: um, or urad).

        ``units`` (default: those of :attr:`axis`) names the units of another axis kind.
        """
        micro = (units or unit_system(self.axis)).render("um")
        lines = [f"{len(self.reversals)} reversals (hysteresis {self.hysteresis * 1e6:.3g} {micro}, resolution "
                 f"{self.resolution * 1e6:.3g} {micro}), {len(self.branches)} branches, {len(self.usable_branches)} "
                 f"with excursion >= {self.min_excursion * 1e6:.3g} {micro}"
                 + ("; starts at rest" if self.starts_at_rest else "; does not start at rest")]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"hysteresis": self.hysteresis, "min_excursion": self.min_excursion, "resolution": self.resolution,
                "starts_at_rest": self.starts_at_rest, "rest_stop": self.rest_stop,
                "reversals": [r.to_dict() for r in self.reversals],
                "branches": [b.to_dict() for b in self.branches]}

    def plot(self, ax: Any = None, t: ArrayLike | None = None, x: ArrayLike | None = None) -> Any:
        """The position against time with the confirmed reversals marked.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into this Axes (or a sequence of one); default a new figure.
        t, x : array_like, optional
            Time [s] and position [m] of the record these reversals were found in; default
            the record :func:`find_reversals` was given (:attr:`time`, :attr:`position`).
            The position is drawn in micro-units of the axis kind (um, or urad).

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.

        Raises
        ------
        InputError
            ``ax`` is not one Axes, or no record to draw (none kept, none given).

        Examples
        --------
        >>> t = np.linspace(0, 2, 2001); x = 1e-5 * np.sin(np.pi * t)
        >>> find_reversals(t, x).plot().axes[0].get_ylabel()
        'position [um]'
        """
        from ident.fitting.plots import one_panel

        t = self.time if t is None else np.asarray(t, dtype=float)
        x = self.position if x is None else np.asarray(x, dtype=float)
        if t.shape != x.shape or not t.size or any(r.index >= t.size for r in self.reversals):
            raise InputError("Reversals.plot: no record of these reversals to draw; give t and x, the time and "
                             "position the reversals were found in")
        fig, ax = one_panel(ax, "the position against time with its reversals")
        micro = unit_system(self.axis).render("um")
        ax.plot(t, x * 1e6, lw=0.8, color="0.3")
        idx = [r.index for r in self.reversals]
        ax.plot(t[idx], x[idx] * 1e6, "o", ms=3, color="C3", label=f"{len(idx)} reversals")
        ax.set(xlabel="time [s]", ylabel=f"position [{micro}]")
        ax.legend(fontsize=8)
        return fig


def position_resolution(x: ArrayLike) -> float:
    """Resolution of a position record [m]: the larger of its quantum and its noise.

    The quantum is the smallest non-zero step between samples; the noise is a robust
    standard deviation of the second difference (``/ sqrt(6)``), which is zero for a
    smooth quantised record.

    Examples
    --------
    >>> x = np.round(np.sin(np.linspace(0, 6, 2000)) * 1e-3 / 5e-9) * 5e-9
    >>> round(position_resolution(x) * 1e9, 3)
    5.0
    """
    x = np.asarray(x, dtype=float)
    steps = np.abs(np.diff(x))
    positive = steps[steps > 0]
    if len(positive) == 0:
        return 0.0
    quantum = float(positive.min())
    # Steps within 1e-9 relative of the quantum are rounding of the same quantum.
    d2 = np.diff(x, 2)
    noise = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
    return max(quantum, noise)


def find_reversals(
    t: ArrayLike,
    x: ArrayLike,
    hysteresis: float | None = None,
    min_excursion: float | None = None,
    rest_duration: float = REST_DURATION,
    axis: str = "linear",
) -> Reversals:
    """Confirmed velocity reversals of a displacement record and the branches between them.

    Parameters
    ----------
    t : array_like
        Time [s], increasing.
    x : array_like
        Measured position [m] (raw: quantised and noisy is fine).
    hysteresis : float, optional
        The position must come back from an extreme by more than this to confirm a
        reversal [m]. Default: 5 times :func:`position_resolution`.
    min_excursion : float, optional
        Shortest branch that gives a virgin-curve estimate [m]. Default: 40 hysteresis bands.
    rest_duration : float
        The record starts at rest when it stays within the band for this long [s].
    axis : {"linear", "rotary"}
        Axis kind of the record (:mod:`ident.units`), for the units the result names.

    Returns
    -------
    Reversals
        Turning points and branches.

    Raises
    ------
    InputError
        Fewer than 3 samples, or a non-positive ``hysteresis``/``min_excursion``.

    Examples
    --------
    >>> t = np.linspace(0.0, 4.0, 4001)
    >>> x = 1e-5 * np.sin(np.pi * t) * (t > 0.0)
    >>> x = np.round(x / 5e-9) * 5e-9
    >>> rv = find_reversals(t, np.r_[np.zeros(100), x[:-100]])
    >>> [r.kind for r in rv.reversals], [round(r.time, 2) for r in rv.reversals]
    (['max', 'min', 'max', 'min'], [0.61, 1.61, 2.61, 3.61])
    >>> rv.starts_at_rest, rv.branches[0].from_rest, len(rv.branches)
    (True, True, 5)
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    axis = check_axis(axis)
    if x.ndim != 1 or len(x) < 3 or t.shape != x.shape:
        raise InputError("reversal detection needs time and position arrays of the same length, at least 3 samples")
    resolution = position_resolution(x)
    if hysteresis is None:
        hysteresis = HYSTERESIS_FACTOR * resolution if resolution > 0 else 1e-12
    if not (math.isfinite(hysteresis) and hysteresis > 0):
        raise InputError(f"The 'hysteresis' parameter must be a positive length in m. Got {hysteresis!r} instead.")
    if min_excursion is None:
        min_excursion = EXCURSION_FACTOR * hysteresis
    if not (math.isfinite(min_excursion) and min_excursion > 0):
        raise InputError(
            f"The 'min_excursion' parameter must be a positive length in m. Got {min_excursion!r} instead.")

    # Initial rest: the samples within the band around x[0].
    moved = np.flatnonzero(np.abs(x - x[0]) > hysteresis)
    first_move = int(moved[0]) if len(moved) else len(x)
    rest_stop = first_move - 1
    starts_at_rest = len(moved) > 0 and (t[rest_stop] - t[0]) >= rest_duration
    # Zig-zag with hysteresis.
    turning: list[tuple[int, str]] = []
    if len(moved):
        direction = 1 if x[first_move] > x[0] else -1
        ext = first_move
        xs = x.tolist()
        h = float(hysteresis)
        for i in range(first_move + 1, len(xs)):
            xi = xs[i]
            if direction > 0:
                if xi >= xs[ext]:
                    ext = i
                elif xi < xs[ext] - h:
                    turning.append((ext, "max"))
                    direction, ext = -1, i
            else:
                if xi <= xs[ext]:
                    ext = i
                elif xi > xs[ext] + h:
                    turning.append((ext, "min"))
                    direction, ext = 1, i
    reversals = tuple(Reversal(i, float(t[i]), float(x[i]), kind) for i, kind in turning)

    branches: list[Branch] = []
    last = len(x) - 1
    origins: list[tuple[int, bool]] = []
    if len(moved):
        if starts_at_rest:
            origins.append((0, True))
        origins += [(r.index, False) for r in reversals]
    for j, (start, from_rest) in enumerate(origins):
        stop = origins[j + 1][0] if j + 1 < len(origins) else last
        if stop <= start:
            continue
        # From rest the origin is the rest position (the band may hide a few quanta of creep).
        origin = float(np.median(x[:rest_stop + 1])) if from_rest else float(x[start])
        direction = 1 if x[stop] >= origin else -1
        excursion = abs(float(x[stop]) - origin)
        if from_rest:
            extent = math.inf
        elif j == 0:
            # Not from rest: the memory before the first reversal is unknown; the excursion
            # that led to it is the safe limit.
            extent = abs(origin - float(x[0]))
        else:
            prev_start, prev_rest = origins[j - 1]
            prev_origin = float(x[prev_start])
            extent = 2.0 * abs(origin - prev_origin) if prev_rest else abs(origin - prev_origin)
        branches.append(Branch(start, stop, direction, origin, from_rest, excursion, extent,
                               excursion >= min_excursion))
    return Reversals(reversals, tuple(branches), float(hysteresis), float(min_excursion), float(resolution),
                     bool(starts_at_rest), int(rest_stop if starts_at_rest else -1), axis, t, x)
