"""Monte Carlo through the closed loop: cost per axis per simulated second beside the Python loop.

Run: ``python benchmarks/bench_monte_carlo.py [--model FILE] [--plant-params FILE] [--plants N]
[--python-seconds S] [--rounds R] [--stages K]``.

Measures, in one run, on the default circle test (R 30 mm, 0.1 Hz, one revolution, 10 kHz):

1. ``N`` plants drawn from the model file's covariance (:mod:`ident.validation.monte_carlo`)
   and every one of pid, smc-pseudo and smc-pseudo+ff run on each through the batch path
   (simulation, metrics): wall and CPU time, and milliseconds per axis per simulated second
   (two axes per plant and run);
2. the plain-Python loop (``backend="python"`` of the engine), one axis of smc-pseudo on the
   nominal plant over the first ``S`` seconds of the same reference: milliseconds per
   simulated second;
3. their ratio (items 1 and 2 alternate ``R`` rounds, so that each ratio is of times taken
   seconds apart, under one load; the median round is the figure), the runs that stepped as
   vector lanes (the count ``simulate_many`` returns; the calls by the runs they held: 8 where
   the kernel has 512-bit lanes), and the p50 / p95 of the mean glitch and the chattering of
   each run;
4. with ``--stages K``, where one plant's time goes, on ``K`` plants (rounded up to whole groups of
   :data:`~ident.validation.monte_carlo.FILTER_PLANTS`) in
   this thread (best of them, CPU ms per axis per simulated second): drawing the plant, both
   axes in one compiled loop, the Monte Carlo's metrics of the run (``PlantMetrics`` of
   ``FILTER_PLANTS`` plants a call, its filter memory kept from call to call, as in the tasks),
   the chattering index among them (the forces of those plants in one call), and, for
   comparison, every figure of the run (``evaluate``).

CPU time is the process's (every thread), steadier than wall time on a shared machine.
"""

from __future__ import annotations

import argparse
import os
import time
from contextlib import nullcontext
from dataclasses import dataclass, fields, replace
from unittest import mock

import numpy as np

from ident.data.filters import Workspace, Workspaces
from ident.kernels import native
from ident.simulation.engine import simulate_interleaved
from ident.validation.build import ScenarioOptions, build_scenario
from ident.validation.metrics import chattering_indices
from ident.validation.monte_carlo import (
    FILTER_PLANTS,
    MonteCarloResult,
    PlantMetrics,
    draw_plants,
    plant_uncertainty,
    run_monte_carlo,
)
from ident.validation.run import run_specs
from ident.validation.scenario import axis_runs, evaluate

RUNS = ("pid", "smc-pseudo", "smc-pseudo+ff")


@dataclass(frozen=True)
class Figures:
    """What one benchmark run measured."""

    plants: int
    axis_seconds: float
    wall: float
    cpu: float
    python_ms: float
    python_cpu_ms: float
    result: MonteCarloResult
    lanes: tuple[int, int] = (0, 0)
    """Runs of the compiled loop that stepped as vector lanes, and all its runs."""
    calls: dict[int, int] | None = None
    """Calls of the compiled loop by the runs they held (8: one 512-bit loop where the kernel has it)."""
    rounds: tuple[tuple[float, float], ...] = ()
    """Each round's Monte Carlo wall time [s] and plain-Python loop [ms wall per simulated second]
    (the fields above are the median round's)."""

    @property
    def ms_per_axis_second(self) -> float:
        """Wall milliseconds per axis per simulated second of the Monte Carlo."""
        return 1e3 * self.wall / self.axis_seconds

    @property
    def ratio(self) -> float:
        """The plain-Python loop's wall time per simulated second over the Monte Carlo's per axis."""
        return self.python_ms / self.ms_per_axis_second

    def report(self) -> str:
        """The figures as text."""
        lines = [f"Monte Carlo: {self.plants} plants x {len(RUNS)} runs x 2 axes, {self.axis_seconds:.0f} axis-seconds "
                 f"simulated in {self.wall:.2f} s wall ({self.cpu:.2f} s CPU): {self.ms_per_axis_second:.3f} ms wall "
                 f"({1e3 * self.cpu / self.axis_seconds:.3f} ms CPU) per axis per simulated second",
                 f"plain-Python loop (one axis, smc-pseudo): {self.python_ms:.1f} ms wall ({self.python_cpu_ms:.1f} ms "
                 f"CPU) per simulated second; ratio {self.python_ms / self.ms_per_axis_second:.0f}x wall, "
                 f"{self.python_cpu_ms * self.axis_seconds / (1e3 * self.cpu):.0f}x CPU",
                 f"runs stepped as vector lanes: {self.lanes[0]} of {self.lanes[1]}; compiled-loop calls by runs: "
                 f"{', '.join(f'{k}: {v}' for k, v in sorted((self.calls or {}).items(), reverse=True))}",
                 f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}, {os.cpu_count()} cores"]
        if len(self.rounds) > 1:
            lines.insert(2, "rounds (Monte Carlo ms wall per axis per simulated second, Python loop ms, ratio): "
                         + "; ".join(f"{1e3 * w / self.axis_seconds:.3f}, {p:.1f}, "
                                     f"{p / (1e3 * w / self.axis_seconds):.0f}x" for w, p in self.rounds)
                         + " (sorted by ratio; the median round above)")
        for label in RUNS:
            b = self.result.block(label)
            lines.append(f"  {label:<14} glitch p50 {b['glitch_mean']['p50'] * 1e6:.3f} um, p95 "
                         f"{b['glitch_mean']['p95'] * 1e6:.3f} um; chattering p50 {b['chattering']['p50']:.3f} N, "
                         f"p95 {b['chattering']['p95']:.3f} N")
        lines.append(f"  {self.result.rejected} draws rejected; varied {', '.join(self.result.varied)}; held fixed "
                     f"{', '.join(self.result.fixed) or 'none'}")
        return "\n".join(lines)


def measure(model: str = "fitting/gms.json", plants: int = 200, python_seconds: float = 1.0,
            seed: int = 0, plant_params: str | None = None, rounds: int = 1) -> Figures:
    """Time the Monte Carlo and the plain-Python loop in one run, ``rounds`` times in turn (module
    docstring); the figures of the median round by ratio, with every round's times."""
    found = sorted((_measure_once(model, plants, python_seconds, seed, plant_params) for _ in range(rounds)),
                   key=lambda f: f.ratio)
    return replace(found[len(found) // 2], rounds=tuple((f.wall, f.python_ms) for f in found))


def _measure_once(model: str, plants: int, python_seconds: float, seed: int, plant_params: str | None) -> Figures:
    """One round of :func:`measure`."""
    setup = build_scenario(model, ScenarioOptions(seed=seed), plant_params)
    scenario = setup.scenario
    specs = run_specs(RUNS[0], RUNS[1:])
    draws = draw_plants(plant_uncertainty(model, plant_params), scenario.plant, plants, seed)
    lanes = [0, 0]
    sizes: dict[int, int] = {}
    lib = native.load()
    plain = native.KernelLibrary.simulate_many

    def counted(self, calls, out=None, outputs=None, vector_runs=None):  # type: ignore[no-untyped-def]
        found: list[int] = []
        filled = plain(self, calls, out, outputs, found)
        lanes[0], lanes[1] = lanes[0] + found[0], lanes[1] + len(calls)
        sizes[len(calls)] = sizes.get(len(calls), 0) + 1
        return filled

    # Counts what simulate_many returns (the runs it stepped as lanes), during this call only.
    with mock.patch.object(native.KernelLibrary, "simulate_many", counted) if lib is not None else nullcontext():
        w0, c0 = time.perf_counter(), time.process_time()
        result = run_monte_carlo(scenario, specs, draws)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    axis_seconds = plants * len(specs) * 2 * float(scenario.reference.t[-1])
    # The plain-Python loop: one axis of smc-pseudo over the first seconds of the same reference.
    run = axis_runs(scenario, specs[1])[0]
    n = int(round(python_seconds / scenario.sample_time))
    cut = {name: getattr(run, name)[:n] for name in ("reference", "reference_velocity", "reference_acceleration",
                                                     "feedforward_force", "position_noise")
           if getattr(run, name) is not None}
    short = replace(run, **cut)
    p0, q0 = time.perf_counter(), time.process_time()
    short.run(backend="python")
    python_ms = 1e3 * (time.perf_counter() - p0) / (n * scenario.sample_time)
    python_cpu_ms = 1e3 * (time.process_time() - q0) / (n * scenario.sample_time)
    return Figures(plants, axis_seconds, wall, cpu, python_ms, python_cpu_ms, result, (lanes[0], lanes[1]), sizes)


def stages(model: str = "fitting/gms.json", plants: int = 4, seed: int = 0, plant_params: str | None = None) -> str:
    """Where one plant's time goes (module docstring, item 4), as text."""
    scenario = build_scenario(model, ScenarioOptions(seed=seed), plant_params).scenario
    plants += -plants % FILTER_PLANTS  # whole groups: the tasks' metrics take FILTER_PLANTS plants a call
    c0 = time.process_time()
    draws = draw_plants(plant_uncertainty(model, plant_params), scenario.plant, plants, seed)
    draw_ms = 1e3 * (time.process_time() - c0) / plants
    seconds = 2 * float(scenario.reference.t[-1])
    ref = scenario.reference
    start = int(np.searchsorted(ref.t, ref.evaluate_from))
    reduce, work = PlantMetrics(scenario, work=Workspaces()), Workspace()  # kept from plant to plant, as the tasks do
    lines = ["where a plant's time goes (CPU ms per axis per simulated second, best of the plants or groups of "
             "plants; this thread):",
             f"  drawing and building a plant: {draw_ms:.2f} ms CPU a plant"]
    for spec in run_specs(RUNS[0], RUNS[1:]):
        best = {"both axes in one loop": float("inf"),
                f"its metrics (PlantMetrics, {FILTER_PLANTS} plants a call)": float("inf"),
                f"of which the chattering index ({2 * FILTER_PLANTS} forces a call)": float("inf"),
                "evaluate (every figure)": float("inf")}
        responses = []
        for plant in draws.plants:
            runs = [replace(run, plant=plant, signals=reduce.signals) for run in axis_runs(scenario, spec)]
            c0 = time.process_time()
            rx, ry = simulate_interleaved([{f.name: getattr(r, f.name) for f in fields(r)} for r in runs])
            c1 = time.process_time()
            evaluate(scenario, rx, ry)
            c2 = time.process_time()
            best["both axes in one loop"] = min(best["both axes in one loop"], c1 - c0)
            best["evaluate (every figure)"] = min(best["evaluate (every figure)"], c2 - c1)
            responses += [rx, ry]
        for i in range(0, len(responses), 2 * FILTER_PLANTS):
            group = responses[i:i + 2 * FILTER_PLANTS]
            c0 = time.process_time()
            reduce(*group)
            c1 = time.process_time()
            chattering_indices([r.motor_force[start:] for r in group], scenario.sample_time, parallel=False, work=work)
            c2 = time.process_time()
            for name, value in zip(list(best)[1:3], ((c1 - c0) / FILTER_PLANTS, (c2 - c1) / FILTER_PLANTS)):
                best[name] = min(best[name], value)
        lines.append(f"  {spec.label:<14} " + ", ".join(f"{name} {1e3 * v / seconds:.3f}" for name, v in best.items()))
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="fitting/gms.json")
    parser.add_argument("--plants", type=int, default=200)
    parser.add_argument("--python-seconds", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plant-params", default=None)
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the Monte Carlo and the Python loop in turn")
    parser.add_argument("--stages", type=int, default=0, help="plants of the breakdown of a plant's time (0: none)")
    args = parser.parse_args()
    if args.rounds < 1 or args.plants < 1:
        parser.error("--rounds and --plants must be at least 1")
    figures = measure(args.model, args.plants, args.python_seconds, args.seed, args.plant_params, args.rounds)
    print(figures.report())
    if args.stages:
        print(stages(args.model, args.stages, args.seed, args.plant_params))


if __name__ == "__main__":
    main()
