"""Validation scenarios: the identified friction as the plant of a two-axis closed loop.

A scenario fixes the reference (circle test by default), the true plant of each axis and
the *design model* the controllers are built on (mass, damping, friction for the
feedforward). They may differ: a plant from a truth file and a design model from a fit is
validation under model mismatch. Each run is one controller (PID or an SMC variant, with
or without friction feedforward); the same noise draws serve every run.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Callable
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.control import registry
from ident.control.feedforward import friction_feedforward
from ident.control.repetitive import RepetitiveControl
from ident.data.filters import OUTPUT, Workspace
from ident.errors import FitError, InputError, SimulationWarning
from ident.models.dynamic import FrictionModel
from ident.models.plant import AxisPlant
from ident.models.static import AsymmetricStribeck, CoulombViscous, Stribeck
from ident.simulation.batch import ClosedLoopRun, simulate_batch
from ident.simulation.engine import ClosedLoopResponse
from ident.simulation.replay import LoopProperties
from ident.units import UnitSystem, render_unit, unit_system
from ident.validation.gains import CONTROLLERS as CONTROLLERS  # re-exported: the names validate accepts
from ident.validation.gains import DEFAULT_GAINS, GAINS, unit_help
from ident.validation.metrics import (
    RunMetrics,
    abs_peak,
    chattering_indices,
    contour_error,
    glitch_heights,
    glitch_per_revolution,
    is_sorted,
    norm_rms,
    per_revolution_text,
    reduction_pct,
    rms,
    window_figures,
)
from ident.validation.references import Reference


@dataclass(frozen=True)
class DesignModel:
    """What the controllers know about the axis.

    Attributes
    ----------
    mass : float
        Model mass [kg].
    damping : float
        Model damping [N s/m].
    friction : FrictionModel
        Model friction (feedforward).
    sources : dict
        Where each part came from (printed by ``validate``).
    axis : str
        Axis kind of its files (:mod:`ident.units`): ``linear`` (m, N, kg) or ``rotary`` (a
        joint: rad, N m, kg m^2; the same equations, only the unit names change).
    """

    mass: float
    damping: float
    friction: FrictionModel
    sources: dict = field(default_factory=dict)
    axis: str = "linear"


@dataclass(frozen=True)
class RunSpec:
    """One controller of a comparison.

    Attributes
    ----------
    controller : str
        ``pid``, ``smc``, ``smc-pseudo`` or ``smc-sat``.
    feedforward : str
        ``none``, ``static`` or ``gms``.
    gains : dict
        Overrides of :data:`DEFAULT_GAINS`.
    name : str, optional
        Label to use instead of the default one.
    repetitive : RepetitiveControl, optional
        Repetitive controller added to the controller (period in samples of the scenario).
    """

    controller: str
    feedforward: str = "none"
    gains: dict = field(default_factory=dict)
    name: str | None = None
    repetitive: RepetitiveControl | None = None

    @property
    def label(self) -> str:
        """Run label: the controller name, ``+ff`` appended for feedforward runs, ``+rc`` for repetitive control."""
        return self.name or (self.controller + ("" if self.feedforward == "none" else "+ff")
                             + ("" if self.repetitive is None else "+rc"))


@dataclass(frozen=True)
class Scenario:
    """Everything a validation run needs apart from the controller.

    Attributes
    ----------
    reference : Reference
        Two-axis reference.
    plant : AxisPlant
        True plant of the x axis, and of the y axis unless ``plant_y`` is given.
    design : DesignModel
        Model the controllers are designed on: of the x axis, and of the y axis unless
        ``design_y`` is given.
    sample_time : float
        Controller sample time [s].
    substeps : int
        Plant steps per sample.
    encoder_resolution : float
        Encoder quantum [m].
    position_noise : float
        Standard deviation of the encoder noise [m].
    observer_bandwidth_hz : float
        Disturbance-observer bandwidth [Hz] (0: none).
    seed : int
        Seed of the noise.
    glitch_window : float
        Window after each reversal for the glitch height [s].
    plant_y : AxisPlant, optional
        True plant of the y axis (an XY table's lower axis carries the upper one); None:
        the same as ``plant``.
    design_y : DesignModel, optional
        Design model of the y axis; None: the same as ``design``.
    plant_notes : tuple of str
        Where each axis' plant came from (x, y), for ``metrics.json``; may be empty.
    loop : LoopProperties, optional
        Loop properties of a drive every run goes through (delay, FIR on the encoder, drive
        gain, command saturation); the controller's force over the drive gain is the command.
    """

    reference: Reference
    plant: AxisPlant
    design: DesignModel
    sample_time: float = 1e-4
    substeps: int = 1
    encoder_resolution: float = 5e-9
    position_noise: float = 2e-9
    observer_bandwidth_hz: float = 0.0
    seed: int = 0
    glitch_window: float = 0.0
    plant_y: AxisPlant | None = None
    design_y: DesignModel | None = None
    plant_notes: tuple[str, ...] = ()

    loop: LoopProperties | None = None

    @property
    def plants(self) -> tuple[AxisPlant, AxisPlant]:
        """The true plants of the x and the y axis."""
        return self.plant, self.plant if self.plant_y is None else self.plant_y

    @property
    def designs(self) -> tuple[DesignModel, DesignModel]:
        """The design models of the x and the y axis."""
        return self.design, self.design if self.design_y is None else self.design_y

    @property
    def axis(self) -> str:
        """Axis kind of the scenario (its design model's: ``linear`` or ``rotary``)."""
        return self.design.axis

    @property
    def units(self) -> UnitSystem:
        """Names of the scenario's units (m, N or rad, N m: :func:`ident.units.unit_system`)."""
        return unit_system(self.axis)

    @property
    def axes_differ(self) -> bool:
        """Whether the y axis has a plant or a design model of its own, unlike the x axis'."""
        (px, py), (dx, dy) = self.plants, self.designs
        return px != py or (dx.mass, dx.damping, dx.friction) != (dy.mass, dy.damping, dy.friction)


def check_gains(gains: dict) -> None:
    """Refuse an unknown gain or a value that is not finite and positive (InputError).

    Examples
    --------
    >>> check_gains({"K": float("inf")})
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'K' parameter must be positive and finite [N; N m on a rotary axis]. Got inf instead.
    """
    for name, value in gains.items():
        if name not in GAINS:
            raise InputError(f"The 'gains' parameter has an unknown gain {name!r}; expected {', '.join(GAINS)}.")
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"The {name!r} parameter must be positive and finite [{unit_help(GAINS[name][0])}]. "
                             f"Got {value!r} instead.")


def build_controller(spec: RunSpec, design: DesignModel, u_max: float) -> Any:
    """The controller of a run, designed on the design model (:func:`ident.control.registry.build`)."""
    gains = {**DEFAULT_GAINS, **spec.gains}
    return registry.build(spec.controller, design.mass, design.damping, u_max, gains)


AXES = ("x", "y")
"""Names of the two axes, in the order of ``Scenario.plants`` and ``RunResult.axes``."""


@dataclass(frozen=True)
class AxisMetrics:
    """Figures of one axis of a run (SI units).

    Attributes
    ----------
    axis : str
        ``x`` or ``y``.
    glitches : tuple of float
        Glitch heights after this axis' reversals [m] (the run's glitches at the reversals
        where this axis' reference velocity changes sign; there the contour error is this
        axis' error). Empty when the axis has none (the y axis of a one-axis reference).
    glitch_mean : float or None
        Their mean [m]; None without reversals.
    rms_error, max_error : float
        RMS and peak of this axis' tracking error [m].
    chattering : float
        Chattering index of this axis' motor force [N].
    sources : dict
        Where the axis' design model came from (``design``: the design model's sources)
        and its plant (``plant``, when the scenario says).
    """

    axis: str
    glitches: tuple[float, ...]
    glitch_mean: float | None
    rms_error: float
    max_error: float
    chattering: float
    sources: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The ``axes`` entry of ``metrics.json`` (see docs/metrics.md)."""
        return {"glitch_mean": self.glitch_mean, "glitches": list(self.glitches), "rms_error": self.rms_error,
                "max_error": self.max_error, "chattering": self.chattering, "sources": self.sources}


@dataclass(frozen=True)
class RunResult:
    """One run: both axes' responses, the feedforward used and the metrics.

    ``axes`` holds the figures of each axis (x, y), None where a caller built the
    result without them.
    """

    spec: RunSpec
    x: ClosedLoopResponse
    y: ClosedLoopResponse
    metrics: RunMetrics
    axes: tuple[AxisMetrics, AxisMetrics] | None = None

    @property
    def label(self) -> str:
        """Run label."""
        return self.spec.label


def check_feasible(scenario: Scenario, executor: Executor | None = None) -> None:
    """Refuse a reference an axis cannot follow within its force limit (InputError): the last
    check before any simulation.

    The force needed is ``mass |a_ref| + damping |v_ref| + |F_ss(v_ref)|``, with each
    axis' true plant and its friction map; when the axes differ, the message names the
    axis that cannot follow. Each axis' need is first bounded from the reference's extremes
    (:func:`axis_need`); the peak is computed sample by sample only where that bound exceeds
    the limit, so the decision and the message are the peak's. With an ``executor``, the x
    axis' need is computed there while this thread computes the y axis' (numpy releases the
    GIL in its loops).
    """
    ref = scenario.reference
    plants = scenario.plants
    if executor is None:
        needs = [axis_need(plant, v, a) for plant, v, a in zip(plants, (ref.vx, ref.vy), (ref.ax, ref.ay))]
    else:
        first = executor.submit(axis_need, plants[0], ref.vx, ref.ax)
        second = axis_need(plants[1], ref.vy, ref.ay)
        needs = [first.result(), second]
    over = [i for i in range(2) if needs[i] > plants[i].force_limit]
    if over:
        i = max(over, key=lambda j: needs[j])
        where = f" on the {AXES[i]} axis" if scenario.axes_differ else ""
        unit = scenario.units.force
        raise InputError(
            f"the reference needs {needs[i]:.1f} {unit}{where} but the motor is limited to "
            f"{plants[i].force_limit:.1f} {unit}: lower the feed or the radius"
        )


def axis_need(plant: AxisPlant, v: NDArray[np.float64], a: NDArray[np.float64]) -> float:
    """:func:`force_needed`, or its :func:`force_bound` when that is within the plant's force limit [N].

    Either way the decision of :func:`check_feasible` is that of the exact peak (the peak is at
    most the bound); the peak itself, sample by sample, is computed only when the bound
    exceeds the limit, where the message quotes it.
    """
    bound = force_bound(plant, v, a)
    return bound if bound <= plant.force_limit else force_needed(plant, v, a)


BOUND_MARGIN = 1e-9
"""Relative margin of :func:`force_bound` over the rounding of the sample-wise sums [-]."""


def force_bound(plant: AxisPlant, v: NDArray[np.float64], a: NDArray[np.float64]) -> float:
    """An upper bound of :func:`force_needed` from the extremes of ``v`` and ``a`` [N] (inf where none is known).

    On a Stribeck, asymmetric Stribeck or Coulomb-viscous map with non-negative levels and
    viscous coefficients, ``|F_ss(v)| <= peak + sigma_2 |v|`` (the level lies between
    ``F_c`` and ``F_s``), so ``mass max|a| + damping max|v| + peak + sigma_2 max|v|`` bounds
    the peak force; four reductions instead of the map at every sample. Any other map (or
    a non-finite extreme) gives inf: then the peak is computed.

    Examples
    --------
    >>> from ident.models import AxisPlant
    >>> plant = AxisPlant()
    >>> v = np.linspace(-0.1, 0.1, 50_001); a = 0.5 * np.cos(40.0 * v)
    >>> need, bound = force_needed(plant, v, a), force_bound(plant, v, a)
    >>> bool(need <= bound), round(need, 3), round(bound, 6)  # 20 kg x 0.5 + 25 N + 50 N s/m x 0.1
    (True, 35.0, 40.0)
    """
    static = plant.friction.static
    sides = ((static.positive, static.negative) if type(static) is AsymmetricStribeck
             else (static,) if type(static) in (Stribeck, CoulombViscous) else ())
    levels = [level for side in sides for level in (side.F_c, getattr(side, "F_s", side.F_c), side.sigma_2)]
    if not sides or not all(level >= 0 for level in levels) or not len(v) or not len(a):
        return math.inf
    peak_v, peak_a = abs_peak(v), abs_peak(a)
    slope = max(side.sigma_2 for side in sides)
    bound = (max(plant.mass, 0.0) * peak_a + max(plant.damping, 0.0) * peak_v + float(static.peak)
             + slope * peak_v)
    return bound * (1.0 + BOUND_MARGIN) if math.isfinite(bound) else math.inf


FEASIBILITY_CHUNK = 1 << 14
"""Samples of one chunk of :func:`force_needed` (its temporaries stay in the cache)."""


def force_needed(plant: AxisPlant, v: NDArray[np.float64], a: NDArray[np.float64]) -> float:
    """Peak force ``mass |a| + damping |v| + |F_ss(v)|`` of a reference on a plant [N].

    Computed in chunks of :data:`FEASIBILITY_CHUNK` samples: the same number as over the
    whole record (a peak does not depend on the order), without its temporaries.

    Examples
    --------
    >>> from ident.models import AxisPlant
    >>> plant = AxisPlant()
    >>> v = np.linspace(-0.1, 0.1, 50_001)
    >>> force_needed(plant, v, np.zeros_like(v)) == float(np.max(np.abs(plant.friction.static.force(v))))
    True
    """
    peak = -math.inf
    for lo in range(0, len(v), FEASIBILITY_CHUNK):
        vc, ac = v[lo:lo + FEASIBILITY_CHUNK], a[lo:lo + FEASIBILITY_CHUNK]
        need = plant.mass * np.abs(ac) + plant.damping * np.abs(vc) + np.abs(plant.friction.static.force(vc))
        peak = float(np.maximum(peak, need.max()))
    return peak


def encoder_noise(scenario: Scenario) -> NDArray[np.float64]:
    """The encoder noise of the x and the y axis [m], shape (2, samples): the scenario's seed, the
    same draws for every run (:func:`draw_encoder_noise` of its seed, noise and length).

    Examples
    --------
    >>> from ident.validation.references import circle_reference
    >>> plant = AxisPlant()
    >>> scenario = Scenario(circle_reference(0.01, 0.25, 1e-3), plant, DesignModel(1.0, 0.0, plant.friction))
    >>> noise = encoder_noise(scenario)
    >>> noise.shape == (2, len(scenario.reference.t)), bool(np.array_equal(noise, encoder_noise(scenario)))
    (True, True)
    """
    return draw_encoder_noise(scenario.seed, scenario.position_noise, len(scenario.reference.t))


def draw_encoder_noise(seed: int, position_noise: float, samples: int) -> NDArray[np.float64]:
    """Encoder noise of two axes [m], shape (2, samples): ``position_noise`` times standard normal
    draws of ``default_rng(seed)``, the x axis' first.

    It needs no reference, so a caller that knows the length can draw it while the
    reference is built.

    Parameters
    ----------
    seed : int
        Seed of the draws.
    position_noise : float
        Standard deviation [m].
    samples : int
        Samples per axis [-].

    Examples
    --------
    >>> noise = draw_encoder_noise(0, 2e-9, 5)
    >>> noise.shape, bool(np.array_equal(noise, 2e-9 * np.random.default_rng(0).standard_normal((2, 5))))
    ((2, 5), True)
    """
    # Drawn into its array and scaled in place: the numbers of position_noise * standard_normal, one array.
    noise = np.empty((2, samples))
    np.random.default_rng(seed).standard_normal(out=noise)
    noise *= position_noise
    return noise


def axis_runs(scenario: Scenario, spec: RunSpec, noise: NDArray[np.float64] | None = None) -> list[ClosedLoopRun]:
    """The two single-axis closed-loop runs (x, y) of one controller on the scenario.

    Each axis' controller is designed on its own design model (gains placed by its mass),
    its feedforward computed from that model; ``noise`` is the scenario's
    :func:`encoder_noise` when the caller has it already (drawn here otherwise).
    """
    ref = scenario.reference
    noise = encoder_noise(scenario) if noise is None else noise
    runs = []
    controllers: dict[tuple[int, float], Any] = {}
    for axis, (plant, design, r, v, a) in enumerate(zip(scenario.plants, scenario.designs, (ref.x, ref.y),
                                                        (ref.vx, ref.vy), (ref.ax, ref.ay))):
        key = (id(design), plant.force_limit)
        if key not in controllers:
            controllers[key] = build_controller(spec, design, plant.force_limit)
        # No feedforward is no array (the engine adds none), not a record of zeros.
        ff = (None if spec.feedforward == "none"
              else friction_feedforward(design.friction, spec.feedforward, ref.t, r, v))
        runs.append(ClosedLoopRun(
            plant, controllers[key], r, scenario.sample_time, substeps=scenario.substeps, reference_velocity=v,
            reference_acceleration=a, feedforward_force=ff, position_noise=noise[axis],
            encoder_resolution=scenario.encoder_resolution, x0=float(r[0]),
            observer_bandwidth_hz=scenario.observer_bandwidth_hz, repetitive=spec.repetitive,
            loop=scenario.loop, command_scale=1.0 if scenario.loop is None else 1.0 / scenario.loop.drive_gain,
            # What the metrics, the figures and the convergence check read (the reference is kept):
            # the loop stores 2 rows instead of 6.
            signals=("position", "motor_force"),
        ))
    return runs


def run_one(scenario: Scenario, spec: RunSpec, executor: Executor | None = None,
            noise: NDArray[np.float64] | None = None, work: Workspace | None = None,
            spare: bool = False) -> RunResult:
    """Simulate both axes of one controller (in parallel on ``executor``) and evaluate it.

    ``noise``: the scenario's :func:`encoder_noise`, when the caller has it; ``work``: memory
    of the metrics' filter, reused from run to run (:class:`~ident.data.filters.Workspace`);
    ``spare``: the caller reads ``noise`` no more, so once the run is simulated its memory
    becomes the filter's output rows (no fresh pages for them).
    """
    rx, ry = simulate_batch(axis_runs(scenario, spec, noise), executor, chunk_size=1)
    if spare and noise is not None:
        work = Workspace() if work is None else work
        work.adopt(OUTPUT, noise)
    metrics, axes = _evaluate(scenario, rx, ry, work)
    return RunResult(spec, rx, ry, metrics, axes)


def evaluate(scenario: Scenario, rx: ClosedLoopResponse, ry: ClosedLoopResponse) -> RunMetrics:
    """Metrics of one run over the evaluation window."""
    return _evaluate(scenario, rx, ry)[0]


def reversal_axes(reference: Reference) -> tuple[str, ...]:
    """The axis (``x`` or ``y``) that reverses at each of the reference's reversals.

    The one whose reference speed, relative to its peak over the evaluation window, is
    the lower at the reversal; every reversal is the x axis' when the y reference does
    not move.

    Examples
    --------
    >>> from ident.validation.references import circle_reference
    >>> reversal_axes(circle_reference(0.03, 0.1, 1e-3))
    ('y', 'x', 'y', 'x')
    """
    ref = reference
    if not np.ptp(ref.y) > 0:
        return tuple("x" for _ in ref.reversals)
    if is_sorted(ref.t):  # the sample at (or just after) each reversal, by bisection
        keep: Any = slice(int(np.searchsorted(ref.t, ref.evaluate_from)), None)
        at = np.minimum(np.searchsorted(ref.t, ref.reversals), len(ref.t) - 1)
    else:
        keep = ref.t >= ref.evaluate_from
        at = np.array([int(np.argmin(np.abs(ref.t - tr))) for tr in ref.reversals], dtype=int)
    peak_x, peak_y = (abs_peak(v[keep]) or 1.0 for v in (ref.vx, ref.vy))
    return tuple("x" if abs(ref.vx[i]) / peak_x <= abs(ref.vy[i]) / peak_y else "y" for i in at)


def _evaluate(scenario: Scenario, rx: ClosedLoopResponse, ry: ClosedLoopResponse, work: Workspace | None = None
              ) -> tuple[RunMetrics, tuple[AxisMetrics, AxisMetrics]]:
    """The run's metrics and each axis' figures (one filtering pass for both, in ``work``'s memory
    when given)."""
    ref = scenario.reference
    window = scenario.glitch_window or 0.05 * (ref.t[-1] - ref.evaluate_from)
    if is_sorted(ref.t) and all(tr >= ref.evaluate_from for tr in ref.reversals):
        # The evaluation window is a slice: its figures in chunks, no array of the record's length,
        # while the chattering filter runs in another thread, one axis after the other (the forces
        # as views: no stacked copy; the second axis reuses the first one's memory).
        start = int(np.searchsorted(ref.t, ref.evaluate_from))
        with ThreadPoolExecutor(max_workers=1) as pool:
            filtering = pool.submit(chattering_indices, [rx.motor_force[start:], ry.motor_force[start:]],
                                    scenario.sample_time, parallel=False, work=work)
            w = window_figures(ref.t, start, (rx.reference, ry.reference), (rx.position, ry.position),
                               (rx.motor_force, ry.motor_force), ref.radius if ref.kind == "circle" else None,
                               ref.reversals, window)
            indices = filtering.result()
        figures = (w.rms_error, w.max_error, w.rms_error_x, w.rms_error_y, w.max_error_x, w.max_error_y,
                   w.contour_rms, w.contour_max, w.control_effort)
        glitches = np.array(w.glitches)
    else:
        keep = ref.t >= ref.evaluate_from
        ex, ey = rx.error[keep], ry.error[keep]
        ce = contour_error(rx.position, ry.position, ref.radius) if ref.kind == "circle" else rx.error
        glitches = glitch_heights(ref.t, ce, ref.reversals, window)
        forces = np.stack([rx.motor_force[keep], ry.motor_force[keep]])
        norm = norm_rms(float(np.sum(np.square(ex))), float(np.sum(np.square(ey))), len(ex))
        figures = (norm, float(np.hypot(ex, ey).max()), rms(ex), rms(ey), float(np.abs(ex).max()),
                   float(np.abs(ey).max()), rms(ce[keep]), float(np.abs(ce[keep]).max()), rms(forces.ravel()))
        indices = chattering_indices(forces, scenario.sample_time, work=work)
    # Both axes' chattering indices pooled by RMS.
    chatter = math.sqrt(0.5 * float(np.sum(indices ** 2)))
    rms_all, max_all, rms_x, rms_y, max_x, max_y, c_rms, c_max, effort = figures
    metrics = RunMetrics(
        rms_error=rms_all, max_error=max_all, rms_error_x=rms_x, rms_error_y=rms_y,
        max_error_x=max_x, max_error_y=max_y, contour_rms=c_rms, contour_max=c_max,
        glitches=tuple(float(g) for g in glitches), glitch_mean=float(np.mean(glitches)),
        chattering=chatter, control_effort=effort,
        glitch_per_revolution=glitch_per_revolution(glitches, ref.kind),
    )
    owners = reversal_axes(ref)
    notes = scenario.plant_notes
    axes = []
    for i, (name, error, peak, design) in enumerate(zip(AXES, (rms_x, rms_y), (max_x, max_y), scenario.designs)):
        own = tuple(float(g) for g, owner in zip(glitches, owners) if owner == name)
        sources: dict[str, Any] = {"design": dict(design.sources)}
        if len(notes) == 2:
            sources["plant"] = notes[i]
        axes.append(AxisMetrics(name, own, float(np.mean(own)) if own else None, error, peak, float(indices[i]),
                                sources))
    return metrics, (axes[0], axes[1])


@dataclass(frozen=True)
class ValidationResult:
    """Runs of one scenario with reductions against a baseline.

    Methods ``report()`` (text table), ``to_dict()`` (``metrics.json``) and ``plot()``.
    """

    scenario: Scenario
    runs: dict[str, RunResult]
    baseline: str

    @property
    def axis(self) -> str:
        """Axis kind of the runs (``linear`` or ``rotary``: :attr:`Scenario.axis`)."""
        return self.scenario.axis

    @property
    def units(self) -> UnitSystem:
        """Names of the runs' units: ``units.position`` (m or rad), ``units.force`` (N or N m)..."""
        return self.scenario.units

    @property
    def display_units(self) -> dict[str, str]:
        """Units the report and the figures show: ``small`` (um or urad: errors, glitches), ``large``
        (mm or mrad: positions, the circle), ``force`` (N or N m: chattering, effort, motor force)."""
        return {"small": render_unit("um", self.axis), "large": render_unit("mm", self.axis),
                "force": self.units.force}

    def report(self) -> str:
        """A table of the runs: errors in um (urad on a rotary axis), chattering and effort in N (N m)."""
        um, n = self.display_units["small"], self.display_units["force"]
        w = max(10, len(f"mean[{um}]") + 1)  # 10 on a linear axis: its columns as they always were
        head = (f"{'run':<16}{'rms err':>{w}}{'max err':>{w}}{'contour':>{w}}{'glitch':>{w}}{'reduct.':>9}"
                f"{'chatter':>9}{'effort':>9}")
        units = (f"{'':<16}{f'[{um}]':>{w}}{f'[{um}]':>{w}}{f'rms [{um}]':>{w}}{f'mean[{um}]':>{w}}{'[%]':>9}"
                 f"{f'[{n}]':>9}{f'[{n}]':>9}")
        lines = [head, units]
        for label, run in self.runs.items():
            m = run.metrics
            red = "base" if label == self.baseline else (
                "-" if m.glitch_reduction_pct is None else f"{m.glitch_reduction_pct:.1f}")
            lines.append(f"{label:<16}{m.rms_error * 1e6:>{w}.3f}{m.max_error * 1e6:>{w}.3f}"
                         f"{m.contour_rms * 1e6:>{w}.3f}{m.glitch_mean * 1e6:>{w}.3f}{red:>9}{m.chattering:>9.3f}"
                         f"{m.control_effort:>9.2f}" + per_revolution_text(m.glitch_per_revolution, um))
        if self.scenario.axes_differ:
            lines += self.axis_lines()
        return "\n".join(lines)

    def axis_lines(self) -> list[str]:
        """Per-axis lines of the runs: glitch mean, RMS and peak tracking error in um (urad), chattering in N
        (N m)."""
        um, n = self.display_units["small"], self.display_units["force"]
        w = max(10, len(f"mean[{um}]") + 1)
        lines = ["per axis", f"{'run':<16}{'axis':>5}{'glitch':>{w}}{'rms err':>{w}}{'max err':>{w}}{'chatter':>9}",
                 f"{'':<16}{'':>5}{f'mean[{um}]':>{w}}{f'[{um}]':>{w}}{f'[{um}]':>{w}}{f'[{n}]':>9}"]
        for label, run in self.runs.items():
            for a in run.axes or ():
                glitch = "-" if a.glitch_mean is None else f"{a.glitch_mean * 1e6:.3f}"
                lines.append(f"{label:<16}{a.axis:>5}{glitch:>{w}}{a.rms_error * 1e6:>{w}.3f}"
                             f"{a.max_error * 1e6:>{w}.3f}{a.chattering:>9.3f}")
        return lines

    def to_dict(self) -> dict:
        """``metrics.json``: an object keyed by run label (see docs/metrics.md); each run's
        ``axes`` holds the figures of the x and the y axis, its ``units`` those of the axis kind."""
        out = {}
        for label, run in self.runs.items():
            entry = run.metrics.to_dict(self.axis)
            if run.axes is not None:
                entry["axes"] = {a.axis: a.to_dict() for a in run.axes}
            out[label] = entry
        return out

    def plot(self, ax: Any = None) -> Any:
        """Draw the runs.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw the contour of every run (radial error magnified) into these axes.
            Without it, a new four-panel figure: contour, contour error against time,
            the x axis' motor force at its reversal, the glitch heights.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.
        """
        from ident.validation.plots import plot_contour, plot_validation

        if ax is None:
            return plot_validation(self)
        plot_contour(self, ax)
        return ax.figure


def run_validation(
    scenario: Scenario,
    specs: list[RunSpec],
    baseline: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    executor: Executor | None = None,
    noise: NDArray[np.float64] | None = None,
    spare_noise: bool = False,
) -> ValidationResult:
    """Run every controller on the scenario and compute glitch reductions against the baseline.

    Parameters
    ----------
    scenario : Scenario
        Reference, plant, design model, sampling and noise.
    specs : list of RunSpec
        Runs; labels must be distinct.
    baseline : str, optional
        Label of the baseline run (default ``pid`` when present, else the first run).
    progress : callable, optional
        Called as ``progress(done, total, label)`` after each run.
    executor : concurrent.futures.Executor, optional
        Where the two axes of each run are simulated (any executor, e.g. a Dask
        cluster's); default: a pool of two threads (the compiled kernel releases the GIL).
    noise : ndarray, shape (2, samples), optional
        The scenario's :func:`encoder_noise`, when the caller has drawn it already (e.g.
        while the reference was built); drawn here otherwise.
    spare_noise : bool
        The caller reads ``noise`` no more after this call: once the last run is simulated,
        its memory is overwritten (the metrics' filter writes there instead of fresh pages).
        The noise drawn here is always reused so.
    """
    for spec in specs:
        check_gains(spec.gains)
    labels = [s.label for s in specs]
    if len(set(labels)) != len(labels):
        raise InputError(f"The 'specs' parameter must have distinct labels. Got {labels} instead.")
    base = baseline or ("pid" if "pid" in labels else labels[0])
    if base not in labels:
        raise InputError(f"The 'baseline' parameter must be one of the run labels {labels}. Got {base!r} instead.")
    if noise is not None and noise.shape != (2, len(scenario.reference.t)):
        raise InputError(f"The 'noise' parameter must have shape (2, {len(scenario.reference.t)}) (two axes, the "
                         f"reference's samples). Got {noise.shape} instead.")
    runs: dict[str, RunResult] = {}
    with contextlib.ExitStack() as stack:
        helper = stack.enter_context(ThreadPoolExecutor(max_workers=1))
        if noise is None:
            # The noise of every run, drawn once, beside the feasibility check (numpy releases the GIL).
            drawing = helper.submit(encoder_noise, scenario)
            check_feasible(scenario)
            noise, spare_noise = drawing.result(), True
        else:
            check_feasible(scenario, helper)  # the two axes' peaks side by side
        pool = executor or stack.enter_context(ThreadPoolExecutor(max_workers=2))
        work = Workspace()  # the metrics' filter memory, shared by the runs
        for i, spec in enumerate(specs):
            runs[spec.label] = run_one(scenario, spec, pool, noise, work, spare=spare_noise and i == len(specs) - 1)
            if progress:
                progress(i + 1, len(specs), spec.label)
    check_converged(runs, min(plant.force_limit for plant in scenario.plants), scenario.axis)
    g0 = runs[base].metrics.glitch_mean
    runs = {label: replace(run, metrics=replace(run.metrics,
                                                glitch_reduction_pct=reduction_pct(g0, run.metrics.glitch_mean)))
            for label, run in runs.items()}
    return ValidationResult(scenario, runs, base)


SATURATED_EFFORT = 0.5
"""Fraction of the force limit above which a run's RMS motor force marks a loop that sits at
its limit (a limit cycle or a bang-bang loop, not a working one) [-]."""


def check_converged(runs: dict[str, RunResult], force_limit: float = math.inf, axis: str = "linear") -> None:
    """Raise FitError when a run's closed loop diverged (non-finite position or metrics); warn
    (:class:`~ident.errors.SimulationWarning`) when its RMS motor force exceeds
    :data:`SATURATED_EFFORT` of ``force_limit`` [N; N m on a rotary ``axis``, whose units the
    messages name].

    Examples
    --------
    >>> check_converged({})
    """
    u = unit_system(axis)
    for label, run in runs.items():
        m = run.metrics
        numbers = (m.rms_error, m.max_error, m.contour_rms, m.glitch_mean, m.chattering, m.control_effort)
        finite = all(math.isfinite(v) for v in numbers) and bool(np.isfinite(run.x.position).all()
                                                              and np.isfinite(run.y.position).all())
        if not finite:
            raise FitError(f"the closed loop diverged: run {label!r} gives an RMS error of {m.rms_error:.3g} "
                           f"{u.position}; "
                           "lower the gains or the observer bandwidth, or shorten the sample time")
        if m.control_effort > SATURATED_EFFORT * force_limit:
            warnings.warn(f"run {label!r}: its motor {u.force_name} is {m.control_effort:.4g} {u.force} RMS "
                          f"against the {force_limit:.4g} {u.force} limit: the loop sits at its {u.force_name} limit "
                          "(a limit cycle or chattering at saturation), so its errors and glitches are not those "
                          "of a working loop; lower the gains or shorten the sample time", SimulationWarning,
                          stacklevel=2)
