"""Gain tuning: the gains of one controller that minimise the mean glitch within limits.

The search runs many designs per batch on :func:`ident.simulation.batch.simulate_batch`:

1. a coarse log grid around the default gains (each gain from a quarter to four times its
   default: 9 values for one gain, 7 for two, 5 for three);
2. a local refinement from the best feasible design: every gain multiplied and divided by
   a step (all ``2 d`` neighbours in one batch), moving to the best improving neighbour and
   halving the log step when none improves, for :data:`REFINE_ROUNDS` rounds, and on past them
   while a round still improves (at most :data:`MAX_REFINE_ROUNDS`), so that the search does not
   end on a step that was still improving. A neighbour never goes beyond its gain's bound
   (:func:`gain_bounds`: a loop bandwidth within the sample time's rule, ``K`` below the motor limit).

The search converged when its last round improved on no neighbour and the tuned design is at no
bound; otherwise (the tuned design at a bound, or still improving at the last round) the result
says it did not converge (:attr:`TuneResult.converged`, :attr:`TuneResult.convergence`).

A design is feasible when its chattering index is at most ``max_chattering`` [N] and its
motor force never reaches the motor limit (no saturation) and its loop stays finite and keeps
the track (the rule of ``validate --sweep``: :func:`ident.validation.sweep.track_lost`). A feasible
design whose peak error is above :data:`FAR_OFF_FRACTION` of the move's half span is far off the
track: the search takes the least mean glitch among the feasible designs near the track, a far-off
one only when there is none (the report then marks it), and the figure draws them apart. With
``robust`` plants (:mod:`ident.validation.monte_carlo`), each design runs on every drawn
plant and its objective and limits are their 95th percentiles (the peak force: its maximum).
Manual tuning, one gain at a time, is :mod:`ident.validation.sweep`.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ident.control import registry
from ident.errors import FitError, InputError
from ident.simulation.batch import simulate_batch
from ident.simulation.engine import ClosedLoopResponse
from ident.units import axis_entry, render_unit, unit_system
from ident.validation.build import SAMPLES_PER_BANDWIDTH, ScenarioOptions, ScenarioSetup, build_scenario
from ident.validation.gains import DEFAULT_GAINS, gain_unit
from ident.validation.monte_carlo import (
    PlantDraws,
    check_count,
    draw_plants,
    held_fixed,
    plant_uncertainty,
    plants_per_batch,
)
from ident.validation.scenario import RunSpec, Scenario, axis_runs, build_controller, check_feasible, evaluate
from ident.validation.sweep import LOST_TRACK_FRACTION, track_lost

SPAN = 4.0
"""The coarse grid spans each gain's default divided and multiplied by this."""

GRID_POINTS = {1: 9, 2: 7, 3: 5}
"""Coarse grid values per gain, by the number of gains."""

REFINE_ROUNDS = 6
"""Rounds of the local refinement (more while the last one still improved: :data:`MAX_REFINE_ROUNDS`)."""

MAX_REFINE_ROUNDS = 30
"""Most rounds of the local refinement: past :data:`REFINE_ROUNDS` only while each round improves."""

SATURATION = 0.999
"""A peak motor force at or above this fraction of the motor limit counts as saturating."""

FAR_OFF_FRACTION = 0.01
"""A design on track whose peak error [m] is above this fraction of the move's half span is far off
the track (the figure draws it apart; it stays feasible, by the lost-track rule, but the search
never chooses it while a design nearer the track is feasible)."""


@dataclass(frozen=True)
class Evaluation:
    """One design's figures (over the drawn plants: p95, the peak force: max).

    Attributes
    ----------
    gains : dict
        The design's gains (names and units of :data:`ident.control.registry.GAINS`).
    glitch_mean : float
        Mean glitch height [m].
    chattering : float
        Chattering index [N].
    peak_force : float
        Largest |motor force| [N].
    rms_error : float
        RMS tracking error [m].
    feasible : bool
        Within the limits, finite, on track.
    lost_track : bool
        The loop lost the track: its peak error [m] above :data:`~ident.validation.sweep.LOST_TRACK_FRACTION`
        of the move's half span on any plant (:func:`~ident.validation.sweep.track_lost`); never feasible.
        False for a loop that diverged (not finite: outside the limits).
    max_error : float
        Peak tracking error [m] (over the drawn plants: the largest); nan where unknown.
    far_off : bool
        On track but far off it: a peak error above :data:`FAR_OFF_FRACTION` of the move's half span
        (on any plant). Such a design can be feasible; the figure draws it apart.
    """

    gains: dict[str, float]
    glitch_mean: float
    chattering: float
    peak_force: float
    rms_error: float
    feasible: bool
    lost_track: bool = False
    max_error: float = math.nan
    far_off: bool = False

    def to_dict(self, axis: str = "linear") -> dict[str, Any]:
        """``glitch_mean`` [m], ``chattering`` [N], ``peak_force`` [N], ``rms_error`` [m], ``max_error`` [m]
        (None where unknown), ``feasible``, ``far_off`` (rad and N m on a rotary ``axis``: the ``units``)."""
        u = unit_system(axis)
        return {"glitch_mean": self.glitch_mean, "chattering": self.chattering, "peak_force": self.peak_force,
                "rms_error": self.rms_error, "max_error": self.max_error if math.isfinite(self.max_error) else None,
                "feasible": self.feasible, "far_off": self.far_off,
                "units": {"glitch_mean": u.position, "chattering": u.force, "peak_force": u.force,
                          "rms_error": u.position, "max_error": u.position}}


@dataclass(frozen=True)
class TuneResult:
    """The tuned gains, the defaults' figures beside them and every design tried.

    Attributes
    ----------
    controller : str
        The tuned controller.
    best : Evaluation
        The tuned design.
    default : Evaluation
        The default gains on the same plants.
    designs : tuple of Evaluation
        Every design evaluated, coarse grid first.
    max_chattering : float or None
        Chattering limit [N].
    force_limit : float
        Motor force limit [N].
    robust : int
        Drawn plants per design (0: the nominal plant only).
    search : str
        How the search went (one line).
    axis : str
        Axis kind of the scenario (:mod:`ident.units`): the units named in the report, the
        figure and ``tuned.json`` (rad, N m on a rotary axis).
    converged : bool
        Whether the search converged: its last round improved on no neighbour and the tuned
        design is at no gain's bound (:func:`gain_bounds`).
    convergence : str
        One line saying so (``converged: ...``), or why not (``not converged: the best design is
        at the edge of the searched range: ...``); empty where unknown.
    """

    controller: str
    best: Evaluation
    default: Evaluation
    designs: tuple[Evaluation, ...] = field(repr=False)
    max_chattering: float | None = None
    force_limit: float = 0.0
    robust: int = 0
    search: str = ""
    axis: str = "linear"
    converged: bool = True
    convergence: str = ""

    @property
    def gains(self) -> dict[str, float]:
        """The tuned gains."""
        return dict(self.best.gains)

    def gain_flags(self) -> list[str]:
        """``validate`` options that set the tuned gains (``--lam 412.3 ...``), each to every digit of
        its float, so that the command gives the tuned figures exactly.

        Examples
        --------
        >>> e = Evaluation({"bandwidth": 42.5}, 1e-6, 0.1, 50.0, 1e-7, True)
        >>> TuneResult("pid", e, e, (e,)).gain_flags()
        ['--bandwidth', '42.5']
        """
        return [item for name, value in self.best.gains.items() for item in (f"--{name}", repr(float(value)))]

    def report(self) -> str:
        """The search, the tuned gains and their figures beside the defaults'."""
        what = "p95 over " + f"{self.robust} drawn plants" if self.robust else "nominal plant"
        u = unit_system(self.axis)
        n, um = u.force, render_unit("um", self.axis)
        # Wider columns for the longer rotary units; a linear axis' as they always were.
        wg, wf = (12, 11) if self.axis == "linear" else (15, 18)
        peak = "peak F" if self.axis == "linear" else f"peak {u.force_name}"
        limit = "none" if self.max_chattering is None else f"{self.max_chattering:g} {n}"
        lines = [f"tune {self.controller}: {self.search}",
                 f"limits: chattering {limit}, motor {u.force_name} {self.force_limit:g} {n} (no saturation); "
                 f"figures: {what}",
                 f"{'design':<10}{'gains':<44}{f'glitch [{um}]':>{wg}}{f'chatter [{n}]':>{wg}}"
                 f"{f'{peak} [{n}]':>{wf}}"]
        for name, e in (("default", self.default), ("tuned", self.best)):
            gains = _gain_text(e.gains, self.axis)
            lines.append(f"{name:<10}{gains:<44}{e.glitch_mean * 1e6:>{wg}.4f}{e.chattering:>{wg}.4f}"
                         f"{e.peak_force:>{wf}.2f}" + ("  (lost the track)" if e.lost_track
                                                       else "  (outside the limits)" if not e.feasible
                                                       else f"  (far off the track: {FAR_OFF})" if e.far_off else ""))
        if self.default.glitch_mean > 0:
            lines.append(f"tuned / default mean glitch: {self.best.glitch_mean / self.default.glitch_mean:.3f}")
        if self.convergence:
            lines.append(self.convergence)
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """``tuned.json``: ``controller``, ``gains``, ``metrics``, then the defaults, the limits, the search and
        whether it converged."""
        n = unit_system(self.axis).force
        return {"controller": self.controller, "gains": self.gains, "metrics": self.best.to_dict(self.axis),
                "gain_units": {k: gain_unit(k, self.axis) for k in self.best.gains},
                "default": {"gains": self.default.gains, "metrics": self.default.to_dict(self.axis)},
                "limits": {"max_chattering": self.max_chattering, "force_limit": self.force_limit,
                           "units": {"max_chattering": n, "force_limit": n}},
                "robust": self.robust, "search": self.search, "designs": len(self.designs),
                "converged": self.converged, "convergence": self.convergence,
                **axis_entry(self.axis)}

    def plot(self, ax: Any = None) -> Any:
        """Mean glitch against chattering of every design; feasible ones filled, feasible ones far off the
        track (:data:`FAR_OFF_FRACTION`) open diamonds, those outside the limits open circles, those that
        lost the track red crosses (each class with its rule in the legend), the chattering limit a
        labelled dashed line, tuned and default marked.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into these axes; default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ident.validation.plots import LEGEND_ROW, legend_below

        own = ax is None
        n = unit_system(self.axis).force
        shown = [e for e in self.designs if math.isfinite(e.glitch_mean) and math.isfinite(e.chattering)]
        ok = [e for e in shown if e.feasible and not e.far_off]
        far = [e for e in shown if e.feasible and e.far_off]
        bad = [e for e in shown if not e.feasible and not e.lost_track]
        lost = [e for e in shown if e.lost_track]
        if ax is None:
            from ident.plotting import inch_margins, new_figure

            # The legend in two columns below the axes (the classes' rules are long), where it covers
            # no point and no line; fixed margins with its rows' room.
            entries = 4 + bool(lost) + bool(far) + (self.max_chattering is not None)
            bottom = 0.6 + -(-entries // 2) * LEGEND_ROW + 0.05
            size = (8.0, 5.0 + bottom)
            _, axes = new_figure(size=size, margins=inch_margins(size, 1, 1, left=0.9, right=0.25, bottom=bottom,
                                                                 top=0.4))
            ax = axes[0, 0]
        ax.scatter([e.chattering for e in bad], [e.glitch_mean * 1e6 for e in bad], s=12, facecolors="none",
                   edgecolors="0.6", label="outside the limits")
        if lost:
            ax.scatter([e.chattering for e in lost], [e.glitch_mean * 1e6 for e in lost], s=24, marker="x",
                       color="C3", linewidths=1.0,
                       label=f"lost the track (peak error > {100 * LOST_TRACK_FRACTION:.0f} % of the move's half span)")
        if far:
            ax.scatter([e.chattering for e in far], [e.glitch_mean * 1e6 for e in far], s=22, marker="D",
                       facecolors="none", edgecolors="C0", label=f"within the limits but far off the track ({FAR_OFF})")
        ax.scatter([e.chattering for e in ok], [e.glitch_mean * 1e6 for e in ok], s=12, color="C0", label="feasible")
        ax.scatter([self.default.chattering], [self.default.glitch_mean * 1e6], marker="s", s=60, color="C1",
                   label="default gains")
        ax.scatter([self.best.chattering], [self.best.glitch_mean * 1e6], marker="*", s=140, color="C3",
                   label="tuned")
        if self.max_chattering is not None:
            ax.axvline(self.max_chattering, color="C3", linestyle="--", linewidth=1,
                       label=f"chattering limit {self.max_chattering:g} {n}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"chattering [{n}]" + (" (p95)" if self.robust else ""))
        ax.set_ylabel(f"mean glitch [{render_unit('um', self.axis)}]" + (" (p95)" if self.robust else ""))
        ax.set_title(f"tune {self.controller}: {len(self.designs)} designs"
                     + ("" if self.converged else " (not converged: the tuned design at the edge of the search)"))
        if own:
            handles, labels = ax.get_legend_handles_labels()
            legend_below(ax.figure, handles, labels, 0.6, columns=2)
        else:
            ax.legend(fontsize="small")
        return ax.figure


FAR_OFF = f"peak error > {100 * FAR_OFF_FRACTION:g} % of the move's half span"
"""The rule of a design far off the track (:attr:`Evaluation.far_off`), in the report and the figure."""


def check_limits(controller: str, max_chattering: float | None, force_limit: float,
                 axis: str = "linear") -> tuple[str, ...]:
    """The controller's gains; limits impossible on their face raise InputError (naming N, or N m on a
    rotary ``axis``).

    Examples
    --------
    >>> check_limits("smc-pseudo", 0.5, 400.0)
    ('lam', 'K', 'delta')
    >>> check_limits("pid", 0.0, 400.0)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'max_chattering' parameter must be a finite positive number [N]. Got 0.0 instead.
    >>> check_limits("pid", -1.0, 400.0, "rotary")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'max_chattering' parameter must be a finite positive number [N m]. Got -1.0 instead.
    """
    gains = registry.entry(controller).gains
    n = unit_system(axis).force
    if max_chattering is not None and not (isinstance(max_chattering, (int, float)) and math.isfinite(max_chattering)
                                           and max_chattering > 0):
        raise InputError(f"The 'max_chattering' parameter must be a finite positive number [{n}]. "
                         f"Got {max_chattering!r} instead.")
    if not (isinstance(force_limit, (int, float)) and math.isfinite(force_limit) and force_limit > 0):
        raise InputError(f"The 'force_limit' parameter must be a finite positive number [{n}]. Got {force_limit!r} "
                         "instead.")
    return gains


def gain_bounds(controller: str, gains: Sequence[str], sample_time: float,
                force_limit: float) -> dict[str, tuple[float, str]]:
    """The largest value the refinement may give each bounded gain, with the rule (one phrase).

    The gain that places the controller's fastest loop (its ``FASTEST_LOOP``: PID ``bandwidth``,
    a cascade's velocity loop at 4 x ``bandwidth``, SMC ``lam / (2 pi)``, the EMPS law's
    ``kp / (2 pi)``) within the sample time's rule of ``validate``
    (:data:`~ident.validation.build.SAMPLES_PER_BANDWIDTH` samples per period), the SMC switching
    gain ``K`` [N] below the motor limit ``force_limit`` [N] (a larger one alone saturates the motor).
    The other gains have no bound but the refinement's rounds.

    Parameters
    ----------
    controller : str
        Registered controller name.
    gains : sequence of str
        The tuned gains.
    sample_time : float
        Controller sample time [s].
    force_limit : float
        Motor force limit [N] (N m on a rotary axis).

    Returns
    -------
    dict
        Gain name -> (bound, rule), only for the bounded gains.

    Examples
    --------
    >>> gain_bounds("pid", ["bandwidth"], 1e-4, 400.0)
    {'bandwidth': (1000.0, '10 samples per period at the 0.0001 s sample time')}
    >>> gain_bounds("cascade", ["bandwidth"], 1e-3, 400.0)
    {'bandwidth': (25.0, 'velocity loop (4 x bandwidth) at 10 samples per period at the 0.001 s sample time')}
    >>> {g: round(b) for g, (b, _) in gain_bounds("smc-pseudo", ["lam", "K", "delta"], 1e-4, 400.0).items()}
    {'lam': 6283, 'K': 400}
    """
    from ident.control.registry import controller_class

    gain, per_unit, name = controller_class(controller).FASTEST_LOOP
    rate = 1.0 / (SAMPLES_PER_BANDWIDTH * sample_time)
    sampling = f"{SAMPLES_PER_BANDWIDTH:g} samples per period at the {sample_time:g} s sample time"
    rules = {gain: (rate / per_unit, sampling if name == gain else f"{name} at {sampling}"),
             "K": (float(force_limit), "the motor limit")}
    return {g: rules[g] for g in gains if g in rules}


def _past_bounds(gains: dict[str, float], bounds: dict[str, tuple[float, str]]) -> list[str]:
    """The gains of a design past their bound (:func:`gain_bounds`), beyond the rounding of a value set at it.

    Examples
    --------
    >>> _past_bounds({"bandwidth": 30.0, "K": 40.0}, {"bandwidth": (25.0, ""), "K": (400.0, "")})
    ['bandwidth']
    """
    return [g for g in bounds if gains[g] > bounds[g][0] * (1 + 1e-12)]


def _neighbours(gains: dict[str, float], factor: float,
                bounds: dict[str, tuple[float, str]]) -> list[dict[str, float]]:
    """Every gain multiplied and divided by ``factor``, a multiplied one held to its bound (none that would
    not move)."""
    out = []
    for g, value in gains.items():
        for f in (factor, 1 / factor):
            moved = value * f
            if g in bounds and f > 1:
                moved = min(moved, bounds[g][0])
                if moved <= value:
                    continue
            out.append({**gains, g: moved})
    return out


def coarse_grid(gains: Sequence[str]) -> list[dict[str, float]]:
    """The coarse log grid around the defaults (module docstring).

    Examples
    --------
    >>> [round(g["bandwidth"], 2) for g in coarse_grid(["bandwidth"])][:3]
    [7.5, 10.61, 15.0]
    >>> len(coarse_grid(["lam", "K", "delta"]))
    125
    """
    points = GRID_POINTS.get(len(gains), 4)
    axes = [DEFAULT_GAINS[g] * np.geomspace(1 / SPAN, SPAN, points) for g in gains]
    return [{g: float(v) for g, v in zip(gains, combo)} for combo in itertools.product(*axes)]


def _peak(response: ClosedLoopResponse, keep: slice) -> float:
    return float(np.max(np.abs(response.motor_force[keep])))


def evaluate_designs(scenario: Scenario, controller: str, designs: Sequence[dict[str, float]],
                     plants: PlantDraws | None = None, max_chattering: float | None = None,
                     executor: Executor | None = None,
                     progress: Callable[[int, int], None] | None = None) -> list[Evaluation]:
    """Each design on the nominal plant (or on every drawn plant: p95, max), many per batch.

    Parameters
    ----------
    scenario : Scenario
        Reference, design model, nominal plant, sampling, noise.
    controller : str
        Registered controller name.
    designs : sequence of dict
        Gains of each design.
    plants : PlantDraws, optional
        Drawn plants (robust figures); default the scenario's plant.
    max_chattering : float, optional
        Chattering limit [N].
    executor : concurrent.futures.Executor, optional
        Where :func:`simulate_batch` runs.
    progress : callable, optional
        ``progress(done, total)`` in design-plant runs after each batch.

    Returns
    -------
    list of Evaluation
    """
    base = axis_runs(scenario, RunSpec(controller))
    true_plants = plants.plants if plants is not None else (scenario.plant,)
    limit = scenario.plant.force_limit
    start = int(np.searchsorted(scenario.reference.t, scenario.reference.evaluate_from))
    keep = slice(start, None)
    per_batch = max(1, plants_per_batch(len(scenario.reference.t), len(designs) * len(true_plants)))
    jobs = [(d, p) for d in range(len(designs)) for p in range(len(true_plants))]
    figures = np.full((len(jobs), 5), np.nan)
    for first in range(0, len(jobs), per_batch):
        chunk = jobs[first:first + per_batch]
        runs = []
        for d, p in chunk:
            ctrl = build_controller(RunSpec(controller, gains=designs[d]), scenario.design, limit)
            runs += [replace(run, controller=ctrl, plant=true_plants[p]) for run in base]
        responses = simulate_batch(runs, executor, chunk_size=1)
        for j in range(len(chunk)):
            rx, ry = responses[2 * j], responses[2 * j + 1]
            with np.errstate(all="ignore"):
                m = evaluate(scenario, rx, ry)
            figures[first + j] = (m.glitch_mean, m.chattering, max(_peak(rx, keep), _peak(ry, keep)), m.rms_error,
                                  m.max_error)
        if progress:
            progress(first + len(chunk), len(jobs))
    out = []
    for d, gains in enumerate(designs):
        rows = figures[d * len(true_plants):(d + 1) * len(true_plants)]
        finite = bool(np.all(np.isfinite(rows)))
        if finite and len(rows) > 1:
            glitch, chatter, rms = (float(np.percentile(rows[:, i], 95)) for i in (0, 1, 3))
            peak = float(rows[:, 2].max())
        else:
            glitch, chatter, peak, rms = (float(v) for v in rows[0][:4]) if finite else (math.inf,) * 4
        # Lost on any drawn plant (as the force limit: the largest); a diverged loop is outside the limits.
        worst = float(rows[:, 4].max()) if finite else math.nan
        lost = finite and bool(track_lost(worst, scenario.reference))
        # Far off: the lost-track rule at FAR_OFF_FRACTION of the half span instead of LOST_TRACK_FRACTION.
        far = finite and not lost and bool(track_lost(worst * LOST_TRACK_FRACTION / FAR_OFF_FRACTION,
                                                      scenario.reference))
        feasible = (finite and not lost and peak < SATURATION * limit
                    and (max_chattering is None or chatter <= max_chattering))
        out.append(Evaluation(dict(gains), glitch, chatter, peak, rms, feasible, lost, worst, far))
    return out


def tune(
    scenario: Scenario,
    controller: str,
    max_chattering: float | None = None,
    plants: PlantDraws | None = None,
    executor: Executor | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> TuneResult:
    """Gains of ``controller`` minimising the mean glitch within the limits (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The scenario; its plant's ``force_limit`` [N] is the motor limit no design may reach.
    controller : str
        Registered controller name (:data:`ident.control.registry.CONTROLLERS`).
    max_chattering : float, optional
        Largest chattering index [N]; default none.
    plants : PlantDraws, optional
        Drawn plants: tune on the p95 over them (``--robust``).
    executor : concurrent.futures.Executor, optional
        Where the designs are simulated.
    progress : callable, optional
        ``progress(done, total, stage)`` after each batch (``done`` and ``total`` in designs).

    Returns
    -------
    TuneResult

    Raises
    ------
    InputError
        Limits impossible on their face (non-positive), a reference beyond the motor.
    FitError
        No design meets the limits (the message says the best reached).
    """
    gains = check_limits(controller, max_chattering, scenario.plant.force_limit, scenario.axis)
    check_feasible(scenario)
    defaults = {g: float(DEFAULT_GAINS[g]) for g in gains}
    bounds = gain_bounds(controller, gains, scenario.sample_time, scenario.plant.force_limit)
    # A grid value past a gain's bound (a slow sample time) is taken at the bound: no design the
    # search can choose breaks validate's sample-time rule.
    grid = []
    for point in coarse_grid(gains):
        held = {g: min(v, bounds[g][0]) if g in bounds else v for g, v in point.items()}
        if held not in grid:
            grid.append(held)
    total = len(grid) + 1 + 2 * len(gains) * REFINE_ROUNDS

    done = [0]

    def run(designs: list[dict[str, float]], stage: str) -> list[Evaluation]:
        nonlocal total
        total = max(total, done[0] + len(designs))  # the rounds past REFINE_ROUNDS

        def step(runs: int, of: int) -> None:
            if progress:
                progress(min(done[0] + len(designs) * runs // of, total), total, stage)

        found = evaluate_designs(scenario, controller, designs, plants, max_chattering, executor, step)
        done[0] += len(designs)
        return found

    default, *coarse = run([defaults, *grid], "grid")
    designs = [default, *coarse]
    # The defaults are the reference row; beyond a bound (a slow sample time) they are not a candidate.
    feasible = [e for e in designs if e.feasible and not _past_bounds(e.gains, bounds)]
    if not feasible:
        raise FitError(_best_reached(designs, max_chattering, scenario.plant.force_limit, scenario.axis))
    best = min(feasible, key=_rank)
    step = math.log(SPAN) / (GRID_POINTS.get(len(gains), 4) - 1)
    rounds = 0
    improved = False
    factor = math.exp(step)
    # REFINE_ROUNDS rounds, and on while the last one improved: never end on a step still improving.
    while rounds < REFINE_ROUNDS or (improved and rounds < MAX_REFINE_ROUNDS):
        rounds += 1
        factor = math.exp(step)
        neighbours = _neighbours(best.gains, factor, bounds)
        found = run(neighbours, "refine")
        designs += found
        better = [e for e in found if e.feasible and _rank(e) < _rank(best)]
        improved = bool(better)
        if better:
            best = min(better, key=_rank)
        else:
            step /= 2.0
    if progress:
        progress(total, total, "done")
    search = (f"coarse log grid of {len(grid)} designs (each gain x{1 / SPAN:g}..x{SPAN:g} its default), then "
              f"{rounds} rounds of local refinement (up to {2 * len(gains)} neighbours a round, step halved when none "
              f"improves); {len(designs)} designs in all")
    past = _past_bounds(defaults, bounds)
    if past:
        search += ("; the defaults are past their bound (" + ", ".join(
            f"{g} {defaults[g]:.4g} > {bounds[g][0]:.4g} {gain_unit(g, scenario.axis)}" for g in past)
            + "), a reference only, not a candidate")
    outside = sum(not e.feasible for e in found)  # the last round's neighbours outside the limits
    converged, convergence = _convergence(best, bounds, improved, rounds, factor, outside, scenario.axis)
    return TuneResult(controller, best, default, tuple(designs), max_chattering, scenario.plant.force_limit,
                      0 if plants is None else plants.n, search, scenario.axis, converged, convergence)


EDGE = "not converged: the best design is at the edge of the searched range"
"""The start of the line of a search that did not converge (:attr:`TuneResult.convergence`)."""


def _convergence(best: Evaluation, bounds: dict[str, tuple[float, str]], improved: bool, rounds: int, factor: float,
                 outside: int = 0, axis: str = "linear") -> tuple[bool, str]:
    """Whether the search converged, and the line saying so or why not (the tuned design at a gain's bound, or
    still improving at the last round); ``outside``: the last round's neighbours outside the limits.

    Examples
    --------
    >>> e = Evaluation({"bandwidth": 1000.0}, 1e-8, 1.0, 50.0, 1e-8, True)
    >>> print(_convergence(e, {"bandwidth": (1000.0, "10 samples per period")}, False, 8, 1.19)[1])
    ... # doctest: +NORMALIZE_WHITESPACE
    not converged: the best design is at the edge of the searched range: bandwidth 1000 Hz at its bound
        1000 Hz (10 samples per period); the search goes no further, a better design may lie beyond it
    >>> print(*_convergence(e, {}, False, 6, 1.09, outside=1))  # doctest: +NORMALIZE_WHITESPACE
    True converged: no neighbour of the tuned design improved at the last step (x1.09), after 6 refinement
        rounds (1 of its neighbours outside the limits)
    """
    at = [g for g in bounds if best.gains[g] >= bounds[g][0] * (1 - 1e-12)]
    if at:
        what = "; ".join(f"{g} {best.gains[g]:.4g} {gain_unit(g, axis)} at its bound "
                         f"{bounds[g][0]:.4g} {gain_unit(g, axis)} ({bounds[g][1]})" for g in at)
        return False, f"{EDGE}: {what}; the search goes no further, a better design may lie beyond it"
    if improved:
        return False, (f"{EDGE}: the mean glitch still fell at the last of the {rounds} refinement rounds "
                       f"(step x{factor:.4g}); a better design may lie further on")
    return True, (f"converged: no neighbour of the tuned design improved at the last step (x{factor:.4g}), "
                  f"after {rounds} refinement rounds" + (f" ({outside} of its neighbours outside the limits)"
                                                         if outside else ""))


def _rank(e: Evaluation) -> tuple[bool, float]:
    """The search's order of feasible designs: those near the track first (not :attr:`Evaluation.far_off`),
    then the least mean glitch: a design far off the track (a steady error, small glitches) is chosen
    only when no feasible design is near it."""
    return e.far_off, e.glitch_mean


def _best_reached(designs: Sequence[Evaluation], max_chattering: float | None, force_limit: float,
                  axis: str = "linear") -> str:
    """The FitError line when no design is feasible: what the best design reached (forces in N, N m on a
    rotary ``axis``)."""
    u = unit_system(axis)
    n = u.force
    finite = [e for e in designs if math.isfinite(e.chattering) and math.isfinite(e.peak_force)]
    if not finite:
        return f"no gains of the {len(designs)} designs tried gave a stable loop"
    finite = [e for e in finite if not e.lost_track]
    if not finite:
        return (f"no gains of the {len(designs)} designs tried kept the track (each loop's peak error above "
                f"{100 * LOST_TRACK_FRACTION:.0f} % of the move's half span)")
    unsaturated = [e for e in finite if e.peak_force < SATURATION * force_limit]
    if max_chattering is not None and unsaturated:
        e = min(unsaturated, key=lambda d: d.chattering)
        return (f"no gains meet the limits: the lowest chattering reached without saturation is {e.chattering:.3g} "
                f"{n} (limit {max_chattering:g} {n}; gains {_gain_text(e.gains, axis)}) over {len(designs)} designs")
    e = min(finite, key=lambda d: d.peak_force)
    return (f"no gains meet the limits: the lowest peak motor {u.force_name} reached is {e.peak_force:.4g} {n} "
            f"(motor limit {force_limit:g} {n}; gains {_gain_text(e.gains, axis)}) over {len(designs)} designs")


def _gain_text(gains: dict[str, float], axis: str = "linear") -> str:
    return ", ".join(f"{k} {v:.4g} {gain_unit(k, axis)}" for k, v in gains.items())



def tune_from_files(
    model: str | os.PathLike,
    controller: str,
    options: ScenarioOptions | None = None,
    max_chattering: float | None = None,
    robust: int | None = None,
    plant_params: str | os.PathLike | None = None,
    plant_model: str | os.PathLike | None = None,
    executor: Executor | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> tuple[ScenarioSetup, TuneResult]:
    """:func:`tune` on the scenario ``ident validate`` builds from the same files and options.

    Every argument is checked before any simulation; ``robust`` plants are drawn with
    ``options.seed`` (:func:`ident.validation.monte_carlo.draw_plants`).

    Returns
    -------
    (ScenarioSetup, TuneResult)
        The scenario with its notes, and the tuning.
    """
    if robust is not None:
        check_count(robust, "robust")
    options = options or ScenarioOptions()
    options.check()
    check_limits(controller, None, 1.0)  # the controller, before any file is read
    setup = build_scenario(model, options, plant_params, plant_model)
    # The limits once the axis kind is known (their unit: N, or N m on a joint), before any simulation.
    check_limits(controller, max_chattering, setup.scenario.plant.force_limit, setup.scenario.axis)
    plants = None
    if robust is not None:
        source = plant_uncertainty(model, plant_params, plant_model)
        plants = draw_plants(source, setup.scenario.plant, robust, options.seed)
        setup = replace(setup, notes=(*setup.notes, f"robust: {plants.n} plants drawn ({plants.rejected} rejected); "
                                      f"varied {', '.join(plants.names)}; "
                                      f"{held_fixed(plants.fixed, plants.not_determined)}"))
    return setup, tune(setup.scenario, controller, max_chattering, plants, executor, progress)
