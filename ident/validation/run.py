"""One validation as one call: scenario from files and options, the runs, an optional sweep."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

from ident.errors import InputError
from ident.models.base import is_dynamic
from ident.validation.build import (
    AxisFiles,
    ScenarioOptions,
    ScenarioSetup,
    build_scenario,
    check_sampling,
    loop_bandwidths,
)
from ident.validation.monte_carlo import MonteCarloResult, check_count, draw_plants, plant_uncertainty, run_monte_carlo
from ident.validation.scenario import (
    CONTROLLERS,
    RunSpec,
    ValidationResult,
    check_gains,
    run_validation,
)
from ident.validation.setup import AxisScale
from ident.validation.sweep import SweepResult, check_sweep, run_sweep

FEEDFORWARD = ("none", "static", "gms")




def run_specs(controller: str, compare: Sequence[str] = (), feedforward: str = "none",
              gains: dict | None = None, dynamic: bool = True) -> list[RunSpec]:
    """The runs of a comparison: ``controller`` with ``feedforward``, then each of ``compare``.

    A ``compare`` item is a controller name, optionally with ``+ff``: friction feedforward
    of kind ``feedforward``, or when that is ``none`` ``gms`` for a dynamic design model
    and ``static`` otherwise.

    Examples
    --------
    >>> [s.label for s in run_specs("pid", ["smc", "smc-pseudo+ff"])]
    ['pid', 'smc', 'smc-pseudo+ff']
    """
    gains = dict(gains or {})
    check_gains(gains)
    if controller not in CONTROLLERS:
        raise InputError(f"The 'controller' parameter must be one of {', '.join(CONTROLLERS)}. "
                         f"Got {controller!r} instead.")
    if feedforward not in FEEDFORWARD:
        raise InputError(f"The 'feedforward' parameter must be one of {', '.join(FEEDFORWARD)}. "
                         f"Got {feedforward!r} instead.")
    ff_default = feedforward if feedforward != "none" else ("gms" if dynamic else "static")
    specs = [RunSpec(controller, feedforward, gains)]
    for item in compare:
        name, plus, _ = item.partition("+")
        if name not in CONTROLLERS or (plus and item != name + "+ff"):
            raise InputError(f"The 'compare' parameter {item!r} is not a run; "
                             f"expected one of {', '.join(CONTROLLERS)}, "
                             "optionally with +ff.")
        specs.append(RunSpec(name, ff_default if plus else "none", gains))
    labels = [s.label for s in specs]
    if len(set(labels)) != len(labels):
        raise InputError(f"The 'compare' parameter must name each run once. Got {', '.join(labels)} instead.")
    return specs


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
    """

    setup: ScenarioSetup
    result: ValidationResult
    sweep: SweepResult | None = None
    monte_carlo: MonteCarloResult | None = None

    def report(self) -> str:
        """The notes, the table of the runs and, with a sweep or a Monte Carlo, their tables."""
        parts = ["\n".join(self.setup.notes), self.result.report()]
        if self.sweep is not None:
            parts.append(self.sweep.report())
        if self.monte_carlo is not None:
            parts.append(self.monte_carlo.report())
        return "\n".join(parts)

    def metrics(self) -> dict[str, Any]:
        """``metrics.json``: the runs' metrics, each with its ``monte_carlo`` block when one was run."""
        out = self.result.to_dict()
        if self.monte_carlo is not None:
            for label, block in self.monte_carlo.to_dict().items():
                out[label]["monte_carlo"] = block
        return out

    def to_dict(self) -> dict[str, Any]:
        """``{"metrics": ..., "sweep": ...}``: ``metrics.json`` and ``sweep.json`` contents."""
        return {"metrics": self.metrics(), "sweep": None if self.sweep is None else self.sweep.to_dict()}

    def plot(self, ax: Any = None) -> Any:
        """The overview figure of the runs (see :meth:`ValidationResult.plot`)."""
        return self.result.plot(ax)

    def files(self) -> dict[str, Any]:
        """File name -> content (text, or a matplotlib figure) of the result folder."""
        files: dict[str, Any] = {
            "metrics.json": json.dumps(self.metrics(), indent=2, allow_nan=False) + "\n",
            "report.txt": self.result.report() + "\n",
            "overview.png": self.result.plot(),
        }
        if self.sweep is not None:
            files["sweep.json"] = json.dumps(self.sweep.to_dict(), indent=2, allow_nan=False) + "\n"
            files["sweep.png"] = self.sweep.plot()
        if self.monte_carlo is not None:
            files["monte_carlo.png"] = self.monte_carlo.plot()
        return files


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
) -> ValidationRun:
    """Build the scenario from files and options, run the controllers and an optional sweep.

    Every argument is checked before any simulation.

    Parameters
    ----------
    model : path-like
        Friction model file the controllers are designed on.
    controller : str
        ``pid``, ``smc``, ``smc-pseudo`` or ``smc-sat``.
    compare : sequence of str
        More runs (see :func:`run_specs`).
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
    """
    if monte_carlo is not None:
        check_count(monte_carlo)
        if y is not None or scale_y is not None:
            raise InputError("The 'monte_carlo' parameter draws one plant for both axes: it cannot be combined "
                             "with a y axis of its own ('y' or 'scale_y').")
    options = options or ScenarioOptions()
    options.check()
    specs = run_specs(controller, compare, feedforward, gains, dynamic=True)
    if sweep is not None:
        check_sweep(specs[0], sweep[0], sweep[1])
    if baseline is not None and baseline not in [s.label for s in specs]:
        raise InputError(f"The 'baseline' parameter must be one of the run labels "
                         f"{[s.label for s in specs]}. Got {baseline!r} instead.")
    check_sampling(options.sample_time, loop_bandwidths(specs, options.observer_bandwidth_hz, sweep))
    n_runs = len(specs) + (0 if sweep is None else len(sweep[1]))
    setup = build_scenario(model, options, plant_params, plant_model, runs=n_runs, y=y, scale_y=scale_y)
    dynamic = all(is_dynamic(design.friction) for design in setup.scenario.designs)
    specs = run_specs(controller, compare, feedforward, gains, dynamic=dynamic)
    source = None if monte_carlo is None else plant_uncertainty(model, plant_params, plant_model)
    result = run_validation(setup.scenario, specs, baseline, progress=progress, executor=executor)
    swept = None
    if sweep is not None:
        swept = run_sweep(setup.scenario, specs[0], sweep[0], sweep[1], progress=progress, executor=executor)
    mc = None
    if source is not None and monte_carlo is not None:
        draws = draw_plants(source, setup.scenario.plant, monte_carlo, options.seed)
        mc = run_monte_carlo(setup.scenario, specs, draws, executor=executor, progress=progress)
    return ValidationRun(setup, result, swept, mc)
