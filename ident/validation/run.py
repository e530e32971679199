"""One validation as one call: scenario from files and options, the runs, an optional sweep."""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Any

from ident.control.repetitive import RepetitiveControl, period_samples
from ident.data.loop import loop_axis, read_loop
from ident.errors import InputError
from ident.models.base import is_dynamic
from ident.simulation.replay import LoopProperties
from ident.units import render_unit, unit_system
from ident.validation.build import (
    REFERENCE_KINDS,
    AxisFiles,
    ScenarioOptions,
    ScenarioSetup,
    build_scenario,
    check_memory,
    check_sampling,
    loop_bandwidths,
)
from ident.validation.gains import DEFAULT_GAINS
from ident.validation.monte_carlo import MonteCarloResult, check_count, draw_plants, plant_uncertainty, run_monte_carlo
from ident.validation.scenario import (
    CONTROLLERS,
    RunSpec,
    ValidationResult,
    check_gains,
    draw_encoder_noise,
    run_validation,
)
from ident.validation.setup import AxisScale
from ident.validation.sweep import SweepResult, check_sweep, run_sweep

FEEDFORWARD = ("none", "static", "gms")




def parse_run(item: str, parameter: str = "compare") -> tuple[str, bool, bool]:
    """``CTRL[+ff][+rc]`` -> (controller, feedforward, repetitive); anything else: InputError.

    Examples
    --------
    >>> parse_run("smc-pseudo+ff+rc")
    ('smc-pseudo', True, True)
    >>> parse_run("pid+rc+ff")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'compare' parameter 'pid+rc+ff' is not a run; ... optionally with +ff, +rc or +ff+rc.
    """
    name, _, rest = item.partition("+")
    suffix = "+" + rest if rest else ""
    if name not in CONTROLLERS or suffix not in ("", "+ff", "+rc", "+ff+rc"):
        raise InputError(f"The {parameter!r} parameter {item!r} is not a run; "
                         f"expected one of {', '.join(CONTROLLERS)}, optionally with +ff, +rc or +ff+rc.")
    return name, suffix.startswith("+ff"), suffix.endswith("+rc")


def run_specs(controller: str, compare: Sequence[str] = (), feedforward: str = "none",
              gains: dict | None = None, dynamic: bool = True, period: int | None = None) -> list[RunSpec]:
    """The runs of a comparison: ``controller`` with ``feedforward``, then each of ``compare``.

    A run is a controller name, optionally with ``+ff``: friction feedforward of kind
    ``feedforward``, or when that is ``none`` ``gms`` for a dynamic design model and
    ``static`` otherwise; and with ``+rc``: repetitive control
    (:class:`~ident.control.repetitive.RepetitiveControl`, gains ``rc_gain`` and
    ``rc_lead``) of ``period`` samples a revolution, which a ``+rc`` run requires.

    Examples
    --------
    >>> [s.label for s in run_specs("pid", ["smc", "smc-pseudo+ff"])]
    ['pid', 'smc', 'smc-pseudo+ff']
    >>> [s.label for s in run_specs("pid", ["pid+rc", "smc-pseudo+ff+rc"], period=100000)]
    ['pid', 'pid+rc', 'smc-pseudo+ff+rc']
    """
    gains = dict(gains or {})
    check_gains(gains)
    if feedforward not in FEEDFORWARD:
        raise InputError(f"The 'feedforward' parameter must be one of {', '.join(FEEDFORWARD)}. "
                         f"Got {feedforward!r} instead.")
    if controller not in CONTROLLERS and "+" not in str(controller):
        raise InputError(f"The 'controller' parameter must be one of {', '.join(CONTROLLERS)}. "
                         f"Got {controller!r} instead.")
    ff_default = feedforward if feedforward != "none" else ("gms" if dynamic else "static")
    items = [(*parse_run(controller, "controller"), True), *((*parse_run(item), False) for item in compare)]
    if any(rc for _, _, rc, _ in items) and period is None:
        raise InputError("The 'period' parameter must be given for a +rc run: repetitive control needs a "
                         "periodic reference (circle or sine).")
    rc_gains = {**DEFAULT_GAINS, **gains}
    specs = []
    for name, plus_ff, rc, first in items:
        ff = (feedforward if not plus_ff else ff_default) if first else (ff_default if plus_ff else "none")
        repetitive = RepetitiveControl.for_design(period, rc_gains) if rc and period is not None else None
        specs.append(RunSpec(name, ff, gains, repetitive=repetitive))
    labels = [s.label for s in specs]
    if len(set(labels)) != len(labels):
        own = labels[0]
        if own in labels[1:] and specs[0].feedforward != "none" and "+ff" not in str(controller):
            # The controller's own run takes '+ff' from the feedforward option: a second '+ff' run
            # of the same controller is the same label (one feedforward model per command).
            raise InputError(f"The 'compare' parameter names {own} again: the 'controller' {controller} with "
                             f"'feedforward' {feedforward} is the run {own} (every +ff run of a validation takes "
                             "that one feedforward model; compare static and GMS feedforward in two runs of "
                             "validate).")
        raise InputError(f"The 'compare' parameter must name each run once. Got {', '.join(labels)} instead.")
    return specs


def reference_period(options: ScenarioOptions) -> int:
    """Samples per revolution of the scenario's reference, for repetitive control (InputError if none).

    The reference must be the circle or the sine (a file has no period), the period
    ``1 / frequency`` a whole number of samples, and the evaluated duration at least two
    revolutions.

    Examples
    --------
    >>> reference_period(ScenarioOptions(duration=50.0))
    100000
    >>> reference_period(ScenarioOptions())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'duration' parameter must cover at least 2 revolutions ... Got the default of one \
revolution instead.
    """
    if options.reference not in ("circle", "sine"):
        raise InputError(f"The 'reference' parameter must be circle or sine for repetitive control (a +rc run "
                         f"needs a periodic reference). Got {options.reference!r} instead.")
    n = period_samples(options.frequency, options.sample_time)
    revolutions = 1.0 if options.duration is None else options.duration * options.frequency
    if revolutions < 2.0 - 1e-9:
        got = ("the default of one revolution instead" if options.duration is None
               else f"{options.duration!r} instead")
        raise InputError(f"The 'duration' parameter must cover at least 2 revolutions for repetitive control "
                         f"({2.0 / options.frequency:g} s at {options.frequency:g} Hz). Got {got}.")
    return n


def circle_loop(path: str | os.PathLike, substeps: int, axis: str = "linear") -> tuple[LoopProperties, str]:
    """The loop properties of a loop file for the circle test, and a note saying which.

    Delay, measurement filter, drive gain and saturation are read (not the file's
    controller, sample grid, columns or disturbances); the delay counts samples of the
    circle test's controller. The fraction of a delay must be whole plant sub-steps.

    Parameters
    ----------
    path : path-like
        Loop file (:func:`ident.data.loop.read_loop`).
    substeps : int
        Plant steps per sample of the circle test.
    axis : str
        Axis kind of the scenario: the note names the drive gain in N (N m on a rotary axis) per command unit.
    """
    spec = read_loop(path)
    try:  # units of the other axis kind (a drive gain in N/V for a joint) are refused, as in a replay
        loop_axis(spec, axis)
    except InputError:
        own = loop_axis(spec)  # units of both kinds: its own message
        force = unit_system(axis).force
        raise InputError(f"{path}: its units are a {own} axis' (the drive gain or the columns), the model file's "
                         f"a {axis} axis': give the loop file's units of a {axis} axis (the drive gain in "
                         f"{force}/{spec.command_unit})") from None
    props = LoopProperties(spec.drive_gain, spec.saturation, spec.delay, spec.measurement_filter)
    lag = (spec.delay - math.floor(spec.delay)) * substeps
    if abs(lag - round(lag)) > 1e-9:
        need = Fraction(spec.delay % 1.0).limit_denominator(1000).denominator
        raise InputError(f"The 'substeps' parameter must make the delay of {path} ({spec.delay:g} samples) whole "
                         f"sub-steps; use a multiple of {need}. Got {substeps!r} instead.")
    unit, force = spec.command_unit, unit_system(axis).force
    note = (f"loop properties from {path}: delay {spec.delay:g} sample{'' if spec.delay == 1 else 's'} of the circle "
            f"test's controller, measurement filter "
            f"{list(spec.measurement_filter)}, drive gain {spec.drive_gain:g} {force}/{unit}, saturation "
            f"{spec.saturation:g} {unit} ({spec.drive_gain * spec.saturation:.4g} {force})")
    return props, note


def loop_dict(props: LoopProperties, source: str, axis: str = "linear") -> dict[str, Any]:
    """The loop properties a run went through, for ``metrics.json`` (``loop_properties``); the drive
    gain in N/cmd (N m/cmd on a rotary ``axis``).

    Examples
    --------
    >>> loop_dict(LoopProperties(35.0, 10.0, 1, (1.0,)), "loop.json")["drive_gain"]
    35.0
    """
    return {"source": source, "delay": props.delay, "measurement_filter": list(props.measurement_filter),
            "drive_gain": props.drive_gain, "saturation": None if math.isinf(props.saturation) else props.saturation,
            "units": {"delay": "samples", "drive_gain": f"{unit_system(axis).force}/cmd", "saturation": "cmd"}}


@dataclass(frozen=True)
class RevolutionGlitches:
    """Mean glitch height of each revolution, per run (the learning of repetitive control).

    Attributes
    ----------
    runs : dict
        Run label -> mean glitch of each revolution [m] ([rad] on a rotary axis)
        (:attr:`~ident.validation.metrics.RunMetrics.glitch_per_revolution`).
    axis : str
        Axis kind (:mod:`ident.units`): the table and the figure are in um, or urad on a
        rotary axis.

    Examples
    --------
    >>> g = RevolutionGlitches({"pid": (8e-6, 8e-6), "pid+rc": (8e-6, 5e-6)})
    >>> print(g.report())
    glitch per revolution [um]
    run                    1       2
    pid                8.000   8.000
    pid+rc             8.000   5.000
    >>> len(g.plot().axes)
    1
    >>> RevolutionGlitches({"pid": (8e-6, 8e-6)}, "rotary").report().splitlines()[0]
    'glitch per revolution [urad]'
    """

    runs: dict[str, tuple[float, ...]]
    axis: str = "linear"

    @property
    def unit(self) -> str:
        """Unit of the table and the figure: ``um`` (``urad`` on a rotary axis)."""
        return render_unit("um", self.axis)

    @property
    def revolutions(self) -> int:
        """Most revolutions of any run."""
        return max((len(v) for v in self.runs.values()), default=0)

    def report(self) -> str:
        """A table: one row per run, one column per revolution [um] ([urad] on a rotary axis)."""
        lines = [f"glitch per revolution [{self.unit}]",
                 f"{'run':<16}" + "".join(f"{i + 1:>8}" for i in range(self.revolutions))]
        lines += [f"{label:<16}" + "".join(f"{v * 1e6:>8.3f}" for v in values) for label, values in self.runs.items()]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """``{label: [glitch of each revolution]}`` [m]."""
        return {label: list(values) for label, values in self.runs.items()}

    def plot(self, ax: Any = None) -> Any:
        """The glitch of each run against the revolution (into ``ax``, or a new figure); returns the figure
        (:func:`~ident.validation.plots.plot_revolution_glitches`)."""
        from ident.validation.plots import plot_revolution_glitches

        return plot_revolution_glitches(self, ax)


DRAWN_IN_TURN = frozenset({"overview.png", "glitch_per_revolution.png"})
"""Figures a validation draws one after the other in its own process when they are all it draws
(:func:`drawn_in_children`): a child process would cost more (the fork, then every page either
process touches copied) than the small glitch figure it would draw beside the overview."""


def drawn_in_children(names: Iterable[str]) -> bool:
    """Whether figures ``names`` (file names; any other name, such as a ``--plot`` copy, counts as
    another figure) are drawn at once in child processes where fork exists, not in turn here.

    Examples
    --------
    >>> drawn_in_children(["overview.png", "glitch_per_revolution.png"]), drawn_in_children(["overview.png", "x.png"])
    (False, True)
    """
    return not set(names) <= DRAWN_IN_TURN


OPTIONAL_FILES = ("glitch_per_revolution.png", "sweep.json", "sweep.png", "monte_carlo.png")
"""Files of a validation's folder that only some runs write (:meth:`ValidationRun.files`: two
revolutions or more, a sweep, a Monte Carlo)."""


@dataclass(frozen=True)
class ValidationRun:
    """A validation as the ``validate`` command runs it.

    Attributes
    ----------
    setup : ScenarioSetup
        The scenario and where its parts came from.
    result : ValidationResult
        The compared runs.
    sweep : SweepResult or None
        The gain sweep of the first run, when asked for.
    monte_carlo : MonteCarloResult or None
        The runs over drawn plants, when asked for.
    loop_source : str or None
        The loop file the runs went through, when given.
    loop_note : str
        Its properties in one line (empty without a loop file).
    warnings : tuple of str
        The warnings the run gave (the caller saw them as they came); ``report.txt`` ends with them.
    """

    setup: ScenarioSetup
    result: ValidationResult
    sweep: SweepResult | None = None
    monte_carlo: MonteCarloResult | None = None
    loop_source: str | None = None
    loop_note: str = ""
    warnings: tuple[str, ...] = ()

    def report(self) -> str:
        """The notes, the table of the runs and, with a sweep or a Monte Carlo, their tables."""
        parts = ["\n".join(self.setup.notes), self.result.report()]
        if self.sweep is not None:
            parts.append(self.sweep.report())
        if self.monte_carlo is not None:
            parts.append(self.monte_carlo.report())
        return "\n".join(parts)

    def metrics(self) -> dict[str, Any]:
        """``metrics.json``: the runs' metrics, each with its ``monte_carlo`` block when one was run,
        ``loop_properties`` when a loop file ran and ``observer_bandwidth_hz`` [Hz] when the
        disturbance observer was on."""
        out = self.result.to_dict()
        observer = self.setup.scenario.observer_bandwidth_hz
        if observer > 0:
            for values in out.values():
                values["observer_bandwidth_hz"] = observer
                if isinstance(values.get("units"), dict):
                    values["units"]["observer_bandwidth_hz"] = "Hz"
        if self.monte_carlo is not None:
            for label, block in self.monte_carlo.to_dict().items():
                out[label]["monte_carlo"] = block
        loop = self.setup.scenario.loop
        if loop is not None:
            for values in out.values():
                values["loop_properties"] = loop_dict(loop, str(self.loop_source), self.result.axis)
        return out

    def to_dict(self) -> dict[str, Any]:
        """``{"metrics": ..., "sweep": ...}``: ``metrics.json`` and ``sweep.json`` contents."""
        return {"metrics": self.metrics(), "sweep": None if self.sweep is None else self.sweep.to_dict()}

    def plot(self, ax: Any = None) -> Any:
        """The overview figure of the runs (see :meth:`ValidationResult.plot`)."""
        return self.result.plot(ax)

    @property
    def revolution_glitches(self) -> RevolutionGlitches:
        """The mean glitch of each revolution of every run."""
        return RevolutionGlitches({label: run.metrics.glitch_per_revolution for label, run in self.result.runs.items()},
                                  self.result.axis)

    def files(self) -> dict[str, str | Callable[[], Any]]:
        """File name -> content of the result folder: text, or for a figure a callable that draws it.

        A figure's callable (``build() -> matplotlib Figure``) needs nothing but this result,
        so the caller can draw it in a child process (:meth:`~ident.fileio.OutputSet.add_figure_builder`)
        while it writes the text files.
        """
        files: dict[str, str | Callable[[], Any]] = {
            "metrics.json": json.dumps(self.metrics(), indent=2, allow_nan=False) + "\n",
            # the printed report, its notes included: a saved report says what it ran against, and
            # the warnings printed meanwhile
            "report.txt": self.report() + "".join(f"\nwarning: {w}" for w in self.warnings) + "\n",
            "overview.png": self.result.plot,
        }
        glitches = self.revolution_glitches
        if glitches.revolutions >= 2:
            files["glitch_per_revolution.png"] = glitches.plot
        if self.sweep is not None:
            files["sweep.json"] = json.dumps(self.sweep.to_dict(), indent=2, allow_nan=False) + "\n"
            files["sweep.png"] = self.sweep.plot
        if self.monte_carlo is not None:
            files["monte_carlo.png"] = self.monte_carlo.plot
        return files


def check_arguments(model: Any, controller: Any, compare: Any, gains: Any, options: Any, sweep: Any, baseline: Any,
                    **paths: Any) -> tuple[str, ...]:
    """The types of :func:`validate`'s arguments (InputError naming the one that is wrong); returns ``compare``.

    ``compare`` may be one run label (a str) or a sequence of them.

    Examples
    --------
    >>> check_arguments("m.json", "pid", "smc-pseudo", None, None, None, None)
    ('smc-pseudo',)
    >>> from ident.models import GMS
    >>> check_arguments(GMS(), "pid", (), None, None, None, None)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: validate: the 'model' parameter must be a model file's path; got GMS (write a model
        object to a file first: write_model(path, model_to_dict(model)), from ident.modelfile)
    """
    def path_like(value: Any) -> bool:
        return isinstance(value, (str, os.PathLike))

    if not path_like(model):
        hint = (" (write a model object to a file first: write_model(path, model_to_dict(model)), from "
                "ident.modelfile)" if callable(getattr(model, "kernel", None)) else "")
        raise InputError(f"validate: the 'model' parameter must be a model file's path; got "
                         f"{type(model).__name__}{hint}")
    for name, value in paths.items():
        if value is not None and not path_like(value):
            raise InputError(f"validate: the {name!r} parameter must be a file's path or None; got "
                             f"{type(value).__name__}")
    if not isinstance(controller, str):
        raise InputError(f"validate: the 'controller' parameter must be a run label (a str such as 'pid'); got "
                         f"{type(controller).__name__}")
    runs = (compare,) if isinstance(compare, str) else compare
    if not isinstance(runs, Sequence) or not all(isinstance(item, str) for item in runs):
        raise InputError(f"validate: the 'compare' parameter must be a run label or a sequence of them (str); "
                         f"got {compare!r}")
    if gains is not None and not isinstance(gains, dict):
        raise InputError(f"validate: the 'gains' parameter must be a dict of gain name -> value or None; got "
                         f"{type(gains).__name__}")
    if options is not None and not isinstance(options, ScenarioOptions):
        raise InputError(f"validate: the 'options' parameter must be a ScenarioOptions (e.g. "
                         f"ScenarioOptions(radius=0.03)) or None; got {type(options).__name__}")
    if sweep is not None and not (isinstance(sweep, (tuple, list)) and len(sweep) == 2 and isinstance(sweep[0], str)
                                  and hasattr(sweep[1], "__len__") and not isinstance(sweep[1], str)):
        raise InputError(f"validate: the 'sweep' parameter must be (gain name, sequence of values), e.g. "
                         f"('bandwidth', [10.0, 20.0]); got {sweep!r}")
    if baseline is not None and not isinstance(baseline, str):
        raise InputError(f"validate: the 'baseline' parameter must be a run label (a str) or None; got {baseline!r}")
    return tuple(runs)


def _keeping_warnings(run: Callable[..., ValidationRun]) -> Callable[..., ValidationRun]:
    """``run`` whose warnings are shown as they come (the caller's filters and display) and
    whose result keeps the ones meant for the user (:attr:`ValidationRun.warnings`, for the
    saved report)."""
    import functools

    @functools.wraps(run)
    def keeping(*args: Any, **kwargs: Any) -> ValidationRun:
        import warnings

        from ident.errors import SimulationWarning

        said: list[str] = []
        shown = warnings.showwarning

        def show_and_keep(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                          file: Any = None, line: str | None = None) -> None:
            if issubclass(category, (UserWarning, SimulationWarning)) and str(message) not in said:
                said.append(str(message))
            shown(message, category, filename, lineno, file, line)

        warnings.showwarning = show_and_keep
        try:
            run_ = run(*args, **kwargs)
        finally:
            warnings.showwarning = shown
        return replace(run_, warnings=tuple(said))

    return keeping


@_keeping_warnings
def validate(
    model: str | os.PathLike,
    controller: str,
    compare: Sequence[str] = (),
    feedforward: str = "none",
    gains: dict | None = None,
    options: ScenarioOptions | None = None,
    plant_params: str | os.PathLike | None = None,
    plant_model: str | os.PathLike | None = None,
    baseline: str | None = None,
    sweep: tuple[str, Sequence[float]] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    executor: Executor | None = None,
    y: AxisFiles | None = None,
    scale_y: AxisScale | None = None,
    monte_carlo: int | None = None,
    loop: str | os.PathLike | None = None,
) -> ValidationRun:
    """Build the scenario from files and options, run the controllers and an optional sweep.

    Every argument is checked before any simulation.

    Parameters
    ----------
    model : path-like
        Friction model file the controllers are designed on (a fitted model object is
        written first: :func:`ident.modelfile.write_model`).
    controller : str
        A controller of :data:`~ident.control.registry.CONTROLLERS` (``pid``, ``smc``,
        ``smc-pseudo``, ``smc-sat``, ``cascade``, ``emps``), with ``+ff`` for friction
        feedforward and ``+rc`` for repetitive control (``smc-pseudo+ff+rc``).
    compare : str or sequence of str
        More runs, each named as ``controller`` is (see :func:`run_specs`); one label is one run.
    feedforward : str
        ``none``, ``static`` or ``gms``: feedforward of ``controller`` and of the ``+ff`` runs.
    gains : dict, optional
        Gains of every run (keys of :data:`~ident.validation.scenario.GAINS`).
    options : ScenarioOptions, optional
        Reference, sampling, sensor and motor options (default: the circle test).
    plant_params, plant_model : path-like, optional
        See :func:`~ident.validation.build.build_scenario`.
    baseline : str, optional
        Run label the glitch reductions refer to.
    sweep : (str, sequence of float), optional
        A gain and its values: ``controller`` is run once per value.
    progress : callable, optional
        ``progress(done, total, label)`` after each run.
    executor : concurrent.futures.Executor, optional
        Where the axes are simulated.
    y, scale_y : AxisFiles, AxisScale, optional
        The y axis' own files, or factors of its mass and friction (see
        :func:`~ident.validation.build.build_scenario`); None: the y axis as the x axis.
    monte_carlo : int, optional
        Also run every controller on this many plants drawn from the true plant's file's
        covariance (:mod:`ident.validation.monte_carlo`), seeded by ``options.seed``.
    loop : path-like, optional
        Loop file whose loop properties (delay, measurement filter, drive gain,
        saturation: :func:`circle_loop`) every run goes through.

    Returns
    -------
    ValidationRun
        The runs' metrics, figures and files (``report()``, ``metrics()``, ``files()``,
        ``plot()``), with the sweep and the Monte Carlo when asked for.

    Raises
    ------
    InputError
        A bad argument, file or option, before any simulation.
    FitError
        A closed loop that diverged (non-finite position or metrics).
    """
    compare = check_arguments(model, controller, compare, gains, options, sweep, baseline,
                              plant_params=plant_params, plant_model=plant_model, loop=loop)
    if monte_carlo is not None:
        check_count(monte_carlo)
        if y is not None or scale_y is not None:
            raise InputError("The 'monte_carlo' parameter draws one plant for both axes: it cannot be combined "
                             "with 'y' or 'scale_y' (a y axis of its own).")
    options = options or ScenarioOptions()
    options.check()
    rc = any(parse_run(item, parameter)[2] for item, parameter in
             ((controller, "controller"), *((c, "compare") for c in compare)))
    period = reference_period(options) if rc else None
    specs = run_specs(controller, compare, feedforward, gains, dynamic=True, period=period)
    if sweep is not None:
        check_sweep(specs[0], sweep[0], sweep[1])
    if baseline is not None and baseline not in [s.label for s in specs]:
        raise InputError(f"The 'baseline' parameter must be one of the run labels "
                         f"{[s.label for s in specs]}. Got {baseline!r} instead.")
    check_sampling(options.sample_time, loop_bandwidths(specs, options.observer_bandwidth_hz, sweep))
    n_runs = len(specs) + (0 if sweep is None else len(sweep[1]))
    with contextlib.ExitStack() as stack:
        drawing = None
        if options.reference in REFERENCE_KINDS:
            # The encoder noise needs the options alone: drawn in a thread while the files are read
            # and the reference is built (after the memory check, which the build repeats).
            samples = options.built_in_samples()
            check_memory(samples, n_runs)
            drawing = stack.enter_context(ThreadPoolExecutor(max_workers=1)).submit(
                draw_encoder_noise, options.seed, options.position_noise, samples)
        setup = build_scenario(model, options, plant_params, plant_model, runs=n_runs, y=y, scale_y=scale_y)
        noise = None if drawing is None else drawing.result()
    if noise is not None and noise.shape[1] != len(setup.scenario.reference.t):
        noise = None  # not the reference's length: run_validation draws its own
    # The loop file is read once the axis kind is known (its note names the drive gain's unit).
    loop_props, loop_note = (None, "") if loop is None else circle_loop(loop, options.substeps,
                                                                         setup.scenario.axis)
    if loop_props is not None:
        setup = replace(setup, scenario=replace(setup.scenario, loop=loop_props), notes=(*setup.notes, loop_note))
    dynamic = all(is_dynamic(design.friction) for design in setup.scenario.designs)
    specs = run_specs(controller, compare, feedforward, gains, dynamic=dynamic, period=period)
    source = None if monte_carlo is None else plant_uncertainty(model, plant_params, plant_model)
    # The noise is read no more after the runs: its memory then serves their metrics.
    result = run_validation(setup.scenario, specs, baseline, progress=progress, executor=executor, noise=noise,
                            spare_noise=True)
    del noise  # freed: the sweep and the Monte Carlo draw their own
    swept = None
    if sweep is not None:
        swept = run_sweep(setup.scenario, specs[0], sweep[0], sweep[1], progress=progress, executor=executor)
    mc = None
    if source is not None and monte_carlo is not None:
        draws = draw_plants(source, setup.scenario.plant, monte_carlo, options.seed)
        mc = run_monte_carlo(setup.scenario, specs, draws, executor=executor, progress=progress)
    return ValidationRun(setup, result, swept, mc, None if loop is None else str(loop), loop_note)
