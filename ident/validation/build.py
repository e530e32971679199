"""Scenario building from plain options: checks first, then model files and the reference.

Every option is checked before any file is read or any sample simulated: bad values
raise :class:`~ident.errors.InputError` naming the parameter, and a run too large for
the machine is refused with the memory it would need.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ident.errors import InputError, ParameterError
from ident.models.plant import AxisPlant
from ident.units import axis_line, unit_system
from ident.validation.gains import DEFAULT_GAINS, unit_help
from ident.validation.references import (
    Reference,
    circle_reference,
    circle_samples,
    quarter_turns,
    reference_from_samples,
    sine_reference,
)
from ident.validation.scenario import DesignModel, RunSpec, Scenario
from ident.validation.setup import (
    DEFAULT_PLANT,
    AxisScale,
    check_axis_kinds,
    design_from_files,
    plant_from_design,
    plant_from_file,
    scale_axis,
)

REFERENCE_KINDS = ("circle", "sine")
"""Built-in references; anything else names a CSV file."""

RAMP_TIME = 1.0
"""Run-in of the built-in references [s]."""

TAIL = 0.5
"""Time simulated after the last evaluated reversal [s]."""

ARRAYS_SHARED = 9
"""Arrays of one sample length held once per scenario (reference: 7, noise: 2)."""

ARRAYS_PER_AXIS = 10
"""Arrays of one sample length per axis and run (8 response signals, feedforward, error)."""

MEMORY_FRACTION = 0.25
"""Largest share of the machine's physical memory a run may ask for."""

SAMPLES_PER_BANDWIDTH = 10.0
"""Fewest controller samples per period of the loop's fastest bandwidth before a warning."""


class PlausibilityWarning(UserWarning):
    """A valid setting that makes the result doubtful (the message names the value and the expectation)."""


@dataclass(frozen=True)
class ScenarioOptions:
    """Reference, sampling, sensor and motor options of a validation run.

    Attributes
    ----------
    reference : str
        ``circle``, ``sine`` or the path of a CSV with ``time`` and ``position`` [m].
    radius : float
        Circle radius or sine amplitude [m].
    frequency : float
        Revolutions (or sine periods) per second [Hz].
    duration : float or None
        Evaluated duration after the run-in [s], rounded to whole quarter revolutions (quarter
        periods of a sine: :func:`~ident.validation.references.quarter_turns`); None: one
        revolution.
    sample_time : float
        Controller sample time [s].
    substeps : int
        Plant integration steps per sample.
    encoder_resolution : float
        Encoder quantum [m] (0: none).
    position_noise : float
        Encoder noise standard deviation [m].
    observer_bandwidth_hz : float
        Disturbance-observer bandwidth [Hz] (0: none).
    seed : int
        Seed of the encoder noise.
    force_limit : float or None
        Motor force limit [N]; None: the plant file's, else the default axis' 400 N.
    reference_columns : tuple of (str, str)
        Column mapping of a reference file, ``(key, "HEADER[:UNIT]")`` pairs as the
        ``columns`` of :func:`ident.data.loaders.load_columns` (e.g. ``(("time", "t:ms"),)``).
    """

    reference: str = "circle"
    radius: float = 0.03
    frequency: float = 0.1
    duration: float | None = None
    sample_time: float = 1e-4
    substeps: int = 1
    encoder_resolution: float = 5e-9
    position_noise: float = 2e-9
    observer_bandwidth_hz: float = 0.0
    seed: int = 0
    force_limit: float | None = None
    reference_columns: tuple[tuple[str, str], ...] = ()

    @property
    def glitch_window(self) -> float:
        """Window after each reversal for the glitch height: a sixteenth of a revolution [s]."""
        return 1.0 / (16.0 * self.frequency)

    def check(self) -> None:
        """Refuse bad values (InputError naming the parameter); reads no file.

        Examples
        --------
        >>> ScenarioOptions(duration=1.0).check()  # doctest: +NORMALIZE_WHITESPACE
        Traceback (most recent call last):
        ...
        ident.errors.InputError: The 'duration' parameter must be at least 2.5 s (a quarter revolution at 0.1 Hz).
            Got 1.0 instead.
        """
        # Checked before a model file gives the axis kind: the units of both kinds are named.
        for name, unit in (("radius", "m"), ("frequency", "Hz"), ("sample_time", "s")):
            _finite(name, getattr(self, name), unit_help(unit), positive=True)
        for name, unit in (("encoder_resolution", "m"), ("position_noise", "m"), ("observer_bandwidth_hz", "Hz")):
            _finite(name, getattr(self, name), unit_help(unit), positive=False)
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise InputError(f"The 'seed' parameter must be an int >= 0. Got {self.seed!r} instead.")
        if not isinstance(self.substeps, int) or isinstance(self.substeps, bool) or not 1 <= self.substeps <= 1000:
            raise InputError(f"The 'substeps' parameter must be an int in [1, 1000]. Got {self.substeps!r} instead.")
        if self.force_limit is not None:
            _finite("force_limit", self.force_limit, unit_help("N"), positive=True)
        if self.duration is not None:
            _finite("duration", self.duration, "s", positive=True)
            minimum = (0.5 if self.reference == "sine" else 0.25) / self.frequency
            if self.duration < minimum:
                what = "half a period" if self.reference == "sine" else "a quarter revolution"
                raise InputError(f"The 'duration' parameter must be at least {minimum:g} s ({what} at "
                                 f"{self.frequency:g} Hz). Got {self.duration!r} instead.")
        longest = self.glitch_window / 10.0
        if self.sample_time > longest:
            raise InputError(f"The 'sample_time' parameter must be at most {longest:g} s (ten samples in the "
                             f"glitch window of a sixteenth of a revolution). Got {self.sample_time!r} instead.")
        if self.reference in REFERENCE_KINDS:
            _check_encoder(self.encoder_resolution, self.radius, "radius")
            _check_noise(self.position_noise, self.radius, "radius")

    def built_in_samples(self) -> int:
        """Samples of the built-in reference, from the options alone."""
        periods = 1.0 if self.duration is None else self.duration * self.frequency
        return circle_samples(self.frequency, self.sample_time, periods, RAMP_TIME, TAIL)


def _finite(name: str, value: float, unit: str, positive: bool) -> None:
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (value > 0 if positive else value >= 0)
    if not ok:
        kind = "positive" if positive else "non-negative"
        raise InputError(f"The {name!r} parameter must be a finite {kind} number [{unit}]. Got {value!r} instead.")


def _check_encoder(resolution: float, size: float, what: str) -> None:
    """An encoder coarser than a tenth of the path's size measures nothing useful (InputError)."""
    if resolution > 0.1 * size:
        raise InputError(f"The 'encoder_resolution' parameter ({resolution:g} m; rad on a rotary axis) must be finer "
                         f"than a tenth of the {what} ({0.1 * size:g}). Got {resolution!r} instead.")


def loop_bandwidths(specs: Sequence[RunSpec], observer_bandwidth_hz: float = 0.0,
                    sweep: tuple[str, Sequence[float]] | None = None) -> dict[str, float]:
    """The bandwidths [Hz] of the runs' loops: each controller's fastest loop (its ``FASTEST_LOOP``:
    PID ``bandwidth``, a cascade's velocity loop, :data:`~ident.control.cascade.VELOCITY_RATIO`
    times its ``bandwidth``, SMC ``lam / (2 pi)``, the EMPS law's position loop ``kp / (2 pi)``), the
    observer.

    Examples
    --------
    >>> loop_bandwidths([RunSpec("pid"), RunSpec("smc", gains={"lam": 600.0})])  # doctest: +ELLIPSIS
    {'pid bandwidth': 30.0, 'smc lam / (2 pi)': 95.49...}
    >>> loop_bandwidths([RunSpec("cascade", gains={"bandwidth": 50.0}), RunSpec("emps")])  # doctest: +ELLIPSIS
    {'cascade velocity loop (4 x bandwidth)': 200.0, 'emps kp / (2 pi)': 25.49...}
    """
    from ident.control.registry import controller_class

    found: dict[str, float] = {}
    for i, spec in enumerate(specs):
        gains = {**DEFAULT_GAINS, **spec.gains}
        gain, per_unit, name = controller_class(spec.controller).FASTEST_LOOP
        # A sweep of that gain (in the first run) runs it up to its largest value.
        if sweep is not None and i == 0 and sweep[0] == gain and len(sweep[1]):
            gains[gain] = max(float(v) for v in sweep[1])
        found[f"{spec.label} {name}"] = per_unit * float(gains[gain])
    if observer_bandwidth_hz > 0:
        found["observer"] = float(observer_bandwidth_hz)
    return found


def check_sampling(sample_time: float, bandwidths: dict[str, float]) -> None:
    """Warn (:class:`PlausibilityWarning`) when a loop's bandwidth is too fast for the sample time.

    A sampled loop needs about :data:`SAMPLES_PER_BANDWIDTH` samples per period of its
    bandwidth; slower sampling gives a poor or unstable loop whose metrics say little.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     check_sampling(1e-4, {"pid bandwidth": 30.0})
    ...     check_sampling(5e-3, {"pid bandwidth": 30.0})
    >>> print(caught[0].message)  # doctest: +NORMALIZE_WHITESPACE
    The 'sample_time' parameter (0.005 s, a 200 Hz sample rate) is slow for the loop: pid bandwidth 30 Hz
        needs a sample rate of at least 300 Hz (10 samples per period, 'sample_time' <= 0.00333 s); expect a
        poor or unstable loop
    >>> len(caught)
    1
    """
    if not bandwidths:
        return
    name, fastest = max(bandwidths.items(), key=lambda item: item[1])
    rate = 1.0 / sample_time
    # A loop placed at the rule itself (tune's bound) passes: the rounding of the product is no margin.
    if fastest * SAMPLES_PER_BANDWIDTH > rate * (1.0 + 1e-12):
        need = fastest * SAMPLES_PER_BANDWIDTH
        warnings.warn(f"The 'sample_time' parameter ({sample_time:g} s, a {rate:.3g} Hz sample rate) is slow for the "
                      f"loop: {name} {fastest:.3g} Hz needs a sample rate of at least {need:.3g} Hz "
                      f"({SAMPLES_PER_BANDWIDTH:g} samples per period, 'sample_time' <= {1.0 / need:.3g} s); expect "
                      "a poor or unstable loop", PlausibilityWarning, stacklevel=2)


def check_step(plant: AxisPlant, sample_time: float, substeps: int) -> None:
    """Refuse an integration step beyond the plant's stability limit (InputError naming what to raise).

    Examples
    --------
    >>> check_step(AxisPlant(), 1e-4, 1)
    >>> check_step(AxisPlant(), 5e-3, 1)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'substeps' parameter must be at least 3 for a 'sample_time' of 0.005 s: the
        integration step 0.005 s exceeds the stability limit 0.00246 s of the plant's contact stiffness. Got 1
        instead.
    """
    from ident.simulation.engine import step_limit

    h_max = step_limit(plant)
    if sample_time / substeps >= h_max:
        need = math.ceil(sample_time / h_max * 1.25)
        raise InputError(f"The 'substeps' parameter must be at least {need} for a 'sample_time' of {sample_time:g} s: "
                         f"the integration step {sample_time / substeps:.3g} s exceeds the stability limit "
                         f"{h_max:.3g} s of the plant's contact stiffness. Got {substeps!r} instead.")


def _check_noise(noise: float, size: float, what: str) -> None:
    """Encoder noise above a tenth of the path's size buries the response (InputError)."""
    if noise > 0.1 * size:
        raise InputError(f"The 'position_noise' parameter ({noise:g} m; rad on a rotary axis) must be below a tenth "
                         f"of the {what} ({0.1 * size:g}). Got {noise!r} instead.")


def memory_bound() -> int:
    """The most memory a run may ask for [bytes]: a quarter of the physical memory.

    Examples
    --------
    >>> memory_bound() > 0
    True
    """
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - no sysconf
        total = 8 * 2**30
    return int(MEMORY_FRACTION * total)


def estimate_memory(samples: int, runs: int) -> int:
    """Memory of a validation [bytes]: samples x (shared + runs x 2 axes x per-axis arrays) x 8 bytes.

    Examples
    --------
    >>> estimate_memory(10**6, 1) / 2**20
    221.2524...
    """
    return int(samples) * (ARRAYS_SHARED + int(runs) * 2 * ARRAYS_PER_AXIS) * 8


def check_memory(samples: int, runs: int, lower: str = "'sample_time' or the 'duration'") -> None:
    """Refuse a run whose memory estimate exceeds :func:`memory_bound` (InputError).

    Parameters
    ----------
    samples : int
        Controller samples of the reference.
    runs : int
        Controller runs kept in memory.
    lower : str
        What the caller can change, named in the message.
    """
    need, bound = estimate_memory(samples, runs), memory_bound()
    if need > bound:
        raise InputError(f"the run needs about {need / 2**30:.1f} GiB of memory ({samples:.3g} samples x {runs} "
                         f"run{'s' if runs > 1 else ''} x 2 axes); this machine allows {bound / 2**30:.1f} GiB "
                         f"(a quarter of its memory): raise the {lower}")


def _load_positions(path: str, columns: tuple[tuple[str, str], ...] = (),
                    axis: str = "linear") -> tuple[np.ndarray, np.ndarray, str]:
    """Time and position [s, m] of a reference CSV or MAT file (no force column needed), and its summary line.

    A position with a unit of the other axis kind than ``axis`` (``position [rad]`` for a linear
    axis, ``position [m]`` for a rotary one) is refused; a position without a unit is in the
    axis kind's unit (m or rad).
    """
    from ident.data.loaders import load_columns

    if not Path(path).exists():
        raise InputError(f"The 'reference' file {path} does not exist.")
    loaded = load_columns(path, required=("time", "position"), columns=dict(columns) or None)
    if loaded.meta.get("units", {}).get("position"):
        check_axis_kinds([("the design model", axis),
                          (f"reference file {path}", str(loaded.meta.get("axis", "linear")))])
    return np.asarray(loaded.values["time"]), np.asarray(loaded.values["position"]), f"{path}: {loaded.describe()}"


def make_reference(options: ScenarioOptions, runs: int = 1) -> Reference:
    """The reference of the options, after the memory check.

    Examples
    --------
    >>> ref = make_reference(ScenarioOptions(sample_time=1e-3))
    >>> ref.kind, len(ref.reversals)
    ('circle', 4)
    """
    return _reference(options, runs)[0]


def _reference(options: ScenarioOptions, runs: int, axis: str = "linear") -> tuple[Reference, str | None]:
    """The reference and, for a file, its summary line (``path: samples, duration at rate``)."""
    options.check()
    if options.reference in REFERENCE_KINDS:
        check_memory(options.built_in_samples(), runs)
        periods = 1.0 if options.duration is None else options.duration * options.frequency
        make = circle_reference if options.reference == "circle" else sine_reference
        return make(options.radius, options.frequency, options.sample_time, periods, RAMP_TIME, TAIL), None
    time, position, summary = _load_positions(options.reference, options.reference_columns, axis)
    span = float(time[-1] - time[0])
    check_memory(int(span / options.sample_time) + 1, runs, "'sample_time' or give a shorter reference "
                 f"({span:.6g} s long; a time column in ms?)")
    t = np.arange(time[0], time[-1], options.sample_time)
    step = float(np.median(np.diff(time))) if len(time) > 1 else options.sample_time
    if step > 1.01 * options.sample_time and len(time) >= 4:
        # A file coarser than the controllers: a cubic spline, so that the reference's velocity and
        # acceleration (the feedforward) have no steps at the file's samples for the loop to chatter on.
        from scipy.interpolate import CubicSpline

        x = CubicSpline(time, position)(t)
        summary += (f"; interpolated by a cubic spline from its {1.0 / step:.4g} Hz to the controllers' "
                    f"{1.0 / options.sample_time:.4g} Hz")
    else:
        x = np.interp(t, time, position)
    _check_encoder(options.encoder_resolution, 0.5 * float(np.ptp(x)), "reference's half stroke")
    _check_noise(options.position_noise, 0.5 * float(np.ptp(x)), "reference's half stroke")
    ref = reference_from_samples(t - t[0], x, None)
    if not ref.reversals:
        raise InputError(f"The 'reference' file {options.reference} has no reversals to evaluate.")
    return ref, summary


@dataclass(frozen=True)
class ScenarioSetup:
    """A scenario and where its parts came from.

    Attributes
    ----------
    scenario : Scenario
        The scenario to run.
    notes : tuple of str
        One line each: design model, plant, reference.
    """

    scenario: Scenario
    notes: tuple[str, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class AxisFiles:
    """The files of one axis: its design model and, optionally, its plant.

    Attributes
    ----------
    model : path-like
        Friction model file the axis' controller is designed on.
    plant_params : path-like, optional
        Plant file with the axis' mass [kg] and damping [N s/m]; must exist when given.
        None: ``fitting/plant.json`` when it exists, else the model file's mass, else the
        default axis.
    plant_model : path-like, optional
        True plant of the axis (validation under model mismatch); None: its design model.
    """

    model: str | os.PathLike
    plant_params: str | os.PathLike | None = None
    plant_model: str | os.PathLike | None = None


def _note(design: DesignModel) -> str:
    u = unit_system(design.axis)
    mass = "mass" if design.axis == "linear" else "inertia"
    return (f"friction from {design.sources.get('friction', 'memory')}, {mass} {design.mass:g} {u.mass} and "
            f"damping {design.damping:g} {u.damping} from {design.sources.get('mass and damping', 'memory')}")


def reference_note(ref: Reference, options: ScenarioOptions) -> str:
    """The report's line on the reference: its reversals, the span evaluated and the sample rate; for
    a built-in reference, the duration when it was rounded to whole quarter revolutions.

    Examples
    --------
    >>> options = ScenarioOptions(duration=3.0, sample_time=1e-3)
    >>> reference_note(make_reference(options), options)  # doctest: +NORMALIZE_WHITESPACE
    'reference: circle, 1 reversal (at 3 s) evaluated from 1.0 to 3.5 s at 1000 Hz (the duration, 3 s,
        rounded to whole quarter revolutions: 1, 2.5 s)'
    >>> options = ScenarioOptions(frequency=1.0, duration=2.4, sample_time=1e-3)
    >>> reference_note(make_reference(options), options)  # doctest: +NORMALIZE_WHITESPACE
    'reference: circle, 10 reversals (1.25 to 3.5 s) evaluated from 1.0 to 4.0 s at 1000 Hz (the duration,
        2.4 s, rounded to whole quarter revolutions: 10, 2.5 s)'
    """
    n = len(ref.reversals)
    # The reversals' own span beside the window's: the window runs from the run-in's end, before the
    # first, to the tail after the last.
    first, last = (f"{round(t, 3):g}" for t in (ref.reversals[0], ref.reversals[-1])) if n else ("", "")
    at = "none" if not n else f"at {first} s" if n == 1 else f"{first} to {last} s"
    line = (f"reference: {ref.kind}, {n} reversal{'s' if n != 1 else ''} ({at}) evaluated from "
            f"{ref.evaluate_from:.1f} to {ref.t[-1]:.1f} s at {1 / options.sample_time:.0f} Hz")
    if options.reference in REFERENCE_KINDS and options.duration is not None:
        quarters = quarter_turns(options.duration * options.frequency)
        span = quarters / (4.0 * options.frequency)
        if not math.isclose(span, options.duration, rel_tol=1e-9):
            turn = "revolutions" if options.reference == "circle" else "periods"
            line += f" (the duration, {options.duration:g} s, rounded to whole quarter {turn}: {quarters}, {span:g} s)"
    return line


def warn_position_range(scenario: Scenario) -> None:
    """Warn (:class:`PlausibilityWarning`, one line) when the reference runs a moving axis beyond the
    knots of a tabulated position force of its design model or its plant.

    A table holds ``g`` at its end values beyond its knots, where it was not identified; a
    periodic force is periodic by its definition and gives no warning.

    Examples
    --------
    >>> import warnings
    >>> from ident.models import Stribeck
    >>> from ident.models.position import PositionDependent, TabulatedForce
    >>> from ident.validation.references import circle_reference
    >>> table = PositionDependent(Stribeck(), TabulatedForce((0.0, 0.06), (1.0, -1.0)))
    >>> plant = AxisPlant(friction=table)
    >>> scenario = Scenario(circle_reference(0.03, 0.1, 1e-3), plant, DesignModel(20.0, 0.0, table))
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warn_position_range(scenario)
    >>> print(caught[0].message)  # doctest: +NORMALIZE_WHITESPACE
    a tabulated position force is held at its end values beyond its knots, where it was not identified, and
        the reference runs there: the design model and the plant have knots from 0 to 60 mm; the reference's x
        spans -30 to 30 mm, its y -30 to 30 mm
    """
    from ident.models.position import TabulatedForce, split_position

    ref = scenario.reference
    mm = scenario.units.render("mm")
    differ = scenario.axes_differ
    knots: dict[tuple[float, float], list[str]] = {}
    spans: list[str] = []
    for axis, positions, design, plant in zip(("x", "y"), (ref.x, ref.y), scenario.designs, scenario.plants):
        lo, hi = float(np.min(positions)), float(np.max(positions))
        if not hi > lo:
            continue  # an axis at rest: g at one position, a constant
        outside = False
        for role, model in (("design model", design.friction), ("plant", plant.friction)):
            g = split_position(model)[1]
            if isinstance(g, TabulatedForce) and (lo < g.knots[0] or hi > g.knots[-1]):
                outside = True
                name = f"the {axis} axis' {role}" if differ else f"the {role}"
                names = knots.setdefault((g.knots[0], g.knots[-1]), [])
                if name not in names:
                    names.append(name)
        if outside:
            spans.append(f"{axis}{'' if spans else ' spans'} {lo / 1e-3:.4g} to {hi / 1e-3:.4g} {mm}")
    if not knots:
        return
    held = "; ".join(f"{' and '.join(names)} {'has' if len(names) == 1 else 'have'} knots from {k0 / 1e-3:.4g} "
                     f"to {k1 / 1e-3:.4g} {mm}" for (k0, k1), names in knots.items())
    warnings.warn("a tabulated position force is held at its end values beyond its knots, where it was not "
                  f"identified, and the reference runs there: {held}; the reference's {', its '.join(spans)}",
                  PlausibilityWarning, stacklevel=2)


def make_scenario(design: DesignModel, plant: AxisPlant, options: ScenarioOptions, runs: int = 1,
                  plant_note: str = "the design model (no mismatch)", design_y: DesignModel | None = None,
                  plant_y: AxisPlant | None = None, plant_note_y: str | None = None) -> ScenarioSetup:
    """A scenario from a design model and a plant in memory (no files).

    Parameters
    ----------
    design : DesignModel
        What the controllers are designed on (the x axis', and the y axis' unless
        ``design_y`` is given).
    plant : AxisPlant
        The true plant of the x axis (and of the y axis unless ``plant_y`` is given).
    options : ScenarioOptions
        Reference, sampling, sensor.
    runs : int
        Controller runs that will be kept in memory (for the memory check).
    plant_note : str
        Where the plant came from (for the notes).
    design_y, plant_y : DesignModel, AxisPlant, optional
        The y axis' own design model and plant; None: as the x axis'.
    plant_note_y : str, optional
        Where the y axis' plant came from; None: ``plant_note``.
    """
    if design_y is not None:
        check_axis_kinds([("the x axis' design model", design.axis), ("the y axis' design model", design_y.axis)])
    ref, summary = _reference(options, runs, design.axis)
    check_step(plant, options.sample_time, options.substeps)
    if plant_y is not None:
        check_step(plant_y, options.sample_time, options.substeps)
    note_y = plant_note if plant_note_y is None else plant_note_y
    scenario = Scenario(reference=ref, plant=plant, design=design, sample_time=options.sample_time,
                        substeps=options.substeps, encoder_resolution=options.encoder_resolution,
                        position_noise=options.position_noise, observer_bandwidth_hz=options.observer_bandwidth_hz,
                        seed=options.seed, glitch_window=options.glitch_window, plant_y=plant_y,
                        design_y=design_y, plant_notes=(plant_note, note_y))
    notes: tuple[str, ...]
    if scenario.axes_differ:
        dy = scenario.designs[1]
        notes = (f"design model x: {_note(design)}", f"design model y: {_note(dy)}",
                 f"plant x: {plant_note}", f"plant y: {note_y}")
    else:
        notes = (f"design model: {_note(design)}", f"plant: {plant_note}")
    if design.axis != "linear":
        notes = (f"{axis_line(design.axis)}: two joints tracing the reference in joint space", *notes)
    notes += (reference_note(ref, options),)
    if summary is not None:
        notes += (f"reference file: {summary}",)
    warn_position_range(scenario)
    if options.observer_bandwidth_hz > 0:  # it changes every run: the saved report says so
        notes += (f"disturbance observer: {options.observer_bandwidth_hz:g} Hz bandwidth on every run, with the "
                  f"design model's {'mass' if design.axis == 'linear' else 'inertia'} and damping",)
    return ScenarioSetup(scenario, notes)


def _axis(files: AxisFiles, options: ScenarioOptions) -> tuple[DesignModel, AxisPlant, str]:
    """Design model, true plant and the plant's note of one axis from its files."""
    required = files.plant_params is not None
    plant_path = files.plant_params if required else DEFAULT_PLANT
    design = design_from_files(files.model, plant_path, plant_required=required)
    try:
        if files.plant_model is not None:
            plant, note = plant_from_file(files.plant_model, plant_path, options.force_limit, plant_required=required,
                                          design=(f"model file {files.model}", design.axis))
        else:
            plant, note = plant_from_design(design, options.force_limit), "the design model (no mismatch)"
    except ValueError as exc:  # a plant value out of its bounds (a negative damping in a plant file, ...)
        if isinstance(exc, InputError) and not isinstance(exc, ParameterError):
            raise  # it names its file already
        where = files.plant_model if files.plant_model is not None else design.sources.get(
            "mass and damping", "the design model")
        raise InputError(f"{where}: {exc}") from None
    return design, plant, note


def build_scenario(model: str | os.PathLike, options: ScenarioOptions, plant_params: str | os.PathLike | None = None,
                   plant_model: str | os.PathLike | None = None, runs: int = 1, y: AxisFiles | None = None,
                   scale_y: AxisScale | None = None) -> ScenarioSetup:
    """A scenario from model files and options; every option is checked before a file is read.

    Parameters
    ----------
    model : path-like
        Friction model file the controllers are designed on (the x axis', and the y
        axis' unless ``y`` is given).
    options : ScenarioOptions
        Reference, sampling, sensor and motor options.
    plant_params : path-like, optional
        Plant file with mass [kg] and damping [N s/m]; must exist when given. Without it
        ``fitting/plant.json`` is used when it exists, else the model file's mass, else
        the default axis (the notes say which).
    plant_model : path-like, optional
        True plant to run against (validation under model mismatch); default: the
        design model itself.
    runs : int
        Controller runs kept in memory (for the memory check).
    y : AxisFiles, optional
        The y axis' own files (design model, plant file, true plant); None: the y axis is
        the x axis' copy.
    scale_y : AxisScale, optional
        The y axis made from the one ``y`` (or else the x axis' files) gives: its mass and
        every friction force (design model and plant) multiplied by the factors.
    """
    options.check()
    if scale_y is not None:
        scale_y.check()
    design, plant, note = _axis(AxisFiles(model, plant_params, plant_model), options)
    design_y = plant_y = note_y = None
    if y is not None:
        design_y, plant_y, note_y = _axis(y, options)
        check_axis_kinds([(f"the x axis' model file {model}", design.axis),
                          (f"the y axis' model file {y.model}", design_y.axis)])
    if scale_y is not None:
        design_y, plant_y = scale_axis(design_y or design, plant_y or plant, scale_y)
        note_y = f"{note if note_y is None else note_y}, scaled ({scale_y.describe()})"
    return make_scenario(design, plant, options, runs, note, design_y, plant_y, note_y)
