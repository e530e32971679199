"""Sweeps of one controller gain on a scenario."""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.validation.gains import gain_unit
from ident.validation.scenario import (
    GAINS,
    RunSpec,
    Scenario,
    ValidationResult,
    run_validation,
)


def sweep_values(start: float, stop: float, n: int) -> NDArray[np.float64]:
    """``n`` values from ``start`` to ``stop``: log-spaced when the range spans a decade or more.

    Examples
    --------
    >>> sweep_values(10, 40, 4).tolist()
    [10.0, 20.0, 30.0, 40.0]
    >>> sweep_values(1e-4, 1e-2, 3).tolist()
    [0.0001, 0.001, 0.01]
    """
    for name, value in (("start", start), ("stop", stop)):
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"The {name!r} parameter must be a finite positive number. Got {value!r} instead.")
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise InputError(f"The 'n' parameter must be an int >= 2. Got {n!r} instead.")
    if start == stop:
        raise InputError(f"The 'start' and 'stop' parameters must differ. Got {start!r} for both.")
    if max(start, stop) / min(start, stop) >= 10:
        return np.geomspace(start, stop, n)
    return np.linspace(start, stop, n)


@dataclass(frozen=True)
class SweepResult:
    """Runs of one controller for several values of one gain.

    Attributes
    ----------
    parameter : str
        The swept gain (a key of :data:`~ident.validation.scenario.GAINS`).
    unit : str
        Its unit.
    values : tuple of float
        Its values, in the order of the runs.
    result : ValidationResult
        The runs, labelled ``parameter=value``.
    """

    parameter: str
    unit: str
    values: tuple[float, ...]
    result: ValidationResult

    def metric(self, name: str) -> NDArray[np.float64]:
        """One metric of every run (e.g. ``glitch_mean``), in the order of ``values``."""
        return np.array([getattr(run.metrics, name) for run in self.result.runs.values()], dtype=float)

    def report(self) -> str:
        """A header line, the table of the runs, and a note naming the runs that lost the track."""
        text = f"sweep of {self.parameter} over {len(self.values)} values:\n" + self.result.report()
        lost = [f"{v:.4g}" for v, gone in zip(self.values, lost_track(self)) if gone]
        if lost:
            text += (f"\nnote: {self.parameter} = {', '.join(lost)} {self.unit}: the loop lost the track (peak error "
                     f"above {LOST_TRACK_FRACTION:.0%} of the move's half span, or not finite)")
        return text

    def to_dict(self) -> dict[str, Any]:
        """``sweep.json``: the parameter, its unit, the values, those whose loop lost the track, and each run's
        metrics."""
        return {"parameter": self.parameter, "unit": self.unit, "values": list(self.values),
                "lost_track": [v for v, gone in zip(self.values, lost_track(self)) if gone],
                "runs": self.result.to_dict()}

    def plot(self, ax: Any = None) -> Any:
        """Glitch mean, RMS error and chattering against the gain (a new figure), or the glitch
        mean alone into ``ax``; returns the figure."""
        from ident.validation.plots import SWEEP_PANELS, plot_sweep

        if ax is None:
            return plot_sweep(self)
        name, scale, ylabel = SWEEP_PANELS[0]
        ax.plot(self.values, self.metric(name) * scale, "o-")
        ax.set(xlabel=f"{self.parameter} [{self.unit}]", ylabel=ylabel.format(**self.result.display_units))
        return ax.figure


LOST_TRACK_FRACTION = 0.1
"""A run whose peak tracking error exceeds this fraction of the move's half span (the circle's
radius) has lost the track: it is marked in the sweep and tune figures, and a tuned design must
keep the track [-]."""


def lost_track(result: SweepResult) -> NDArray[np.bool_]:
    """Whether each run of a sweep lost the track: a peak error above :data:`LOST_TRACK_FRACTION`
    of the move's half span, or a metric that is not finite (a diverged loop).

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> ref = NS(x=np.array([-0.03, 0.03]), y=np.zeros(2))
    >>> runs = {k: NS(metrics=NS(max_error=e)) for k, e in (("a", 8e-3), ("b", 2e-6), ("c", np.nan))}
    >>> lost_track(NS(result=NS(scenario=NS(reference=ref), runs=runs))).tolist()
    [True, False, True]
    """
    peak = np.array([run.metrics.max_error for run in result.result.runs.values()], dtype=float)
    return track_lost(peak, result.result.scenario.reference)


def track_lost(peak_error: Any, reference: Any) -> NDArray[np.bool_]:
    """The lost-track rule (of :func:`lost_track`, and of the tune figure's designs): whether each
    peak tracking error [m] is above :data:`LOST_TRACK_FRACTION` of the move's half span (the
    larger of the reference's x and y spans, halved: a circle's radius), or is not finite.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> track_lost([8e-3, 2e-6, np.inf], NS(x=np.array([-0.03, 0.03]), y=np.zeros(2))).tolist()
    [True, False, True]
    """
    half_span = 0.5 * max(float(np.ptp(reference.x)), float(np.ptp(reference.y)))
    peak = np.asarray(peak_error, dtype=float)
    return np.asarray(~np.isfinite(peak) | (peak > LOST_TRACK_FRACTION * half_span), dtype=bool)


def check_sweep(spec: RunSpec, parameter: str, values: Any) -> tuple[float, ...]:
    """Refuse a sweep that does not apply to the run or has bad values (InputError)."""
    if parameter not in GAINS:
        raise InputError(f"The 'parameter' parameter must be one of {', '.join(GAINS)}. Got {parameter!r} instead.")
    applies = GAINS[parameter][2]
    if spec.controller not in applies:
        raise InputError(f"The 'parameter' parameter {parameter!r} does not apply to {spec.controller} "
                         f"(it applies to {', '.join(applies)}).")
    vals = tuple(float(v) for v in values)
    if len(vals) < 2 or len(set(vals)) != len(vals) or not all(math.isfinite(v) and v > 0 for v in vals):
        raise InputError(f"The 'values' parameter must hold at least two distinct finite positive numbers. "
                         f"Got {list(vals)} instead.")
    return vals


def run_sweep(scenario: Scenario, spec: RunSpec, parameter: str, values: Any,
              progress: Callable[[int, int, str], None] | None = None,
              executor: Executor | None = None) -> SweepResult:
    """Run ``spec`` once per value of one gain.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    spec : RunSpec
        The run whose gain is swept (its other gains stay).
    parameter : str
        The gain: a key of :data:`~ident.validation.scenario.GAINS` that applies to the controller.
    values : sequence of float
        Distinct positive values, in the gain's unit.
    progress : callable, optional
        ``progress(done, total, label)`` after each run.
    executor : concurrent.futures.Executor, optional
        Where the axes are simulated (see :func:`~ident.validation.scenario.run_validation`).
    """
    vals = check_sweep(spec, parameter, values)
    specs = [replace(spec, gains={**spec.gains, parameter: v}, name=f"{parameter}={v:.4g}")
             for v in vals]
    result = run_validation(scenario, specs, progress=progress, executor=executor)
    return SweepResult(parameter, gain_unit(parameter, scenario.axis), vals, result)
