"""What ``ident validate`` costs end to end, per simulated second, beside its kernel.

Run: ``python benchmarks/bench_validate.py [--durations 3 23 103] [--repeat 5] [--other-tree DIR]``.

Measures, in one run:

1. ``ident validate --controller smc --duration D --out TMP`` in a child process (start-up,
   scenario, both axes' simulation, metrics, the figures, the files), ``--repeat`` rounds over
   the durations one after the other (so that a round's durations share one load), with the
   child's wall and CPU time and the wall time of its pieces (:data:`PIECES`, timed inside the
   child by wrapping the library functions the command calls: :data:`_TIMED_COMMAND`). The
   differences between durations give the cost of one more simulated second per axis (the
   fixed start-up and figure costs cancel): from the best and from the median time of each
   duration, and the best and the median of the rounds' own slopes (:func:`slope_lines`), wall
   and CPU; each piece's cost from the difference of its medians (:func:`piece_lines`).
2. The kernel alone and the plain-Python loop on the closed loop of
   ``benchmarks/bench_engine.py`` (one axis, GMS N = 4, SMC, 10 kHz), timed with its
   :func:`bench_engine.best_of`; the plain-Python loop of the command's own scenario (its
   x axis of the smc run, the first ``python_seconds`` of it, ``backend="python"``), beside the
   same samples compiled; and the command's own simulation (both axes of its smc run,
   observer, encoder and noise included, through ``simulate_batch`` as the command calls it).
3. Start-up: ``python -m ident --help``, ``validate --help``, ``fit-static --help``, and the
   fixed overhead of ``ident validate`` before its simulation (a process that runs the command
   up to its first simulation call and exits there), wall and CPU.
4. Where the time of one more simulated second goes: the command's steps timed one by one in
   this process (:data:`STAGES`: the scenario with the noise drawn beside it, and each alone;
   the feasibility check; the two axes' runs; the simulation in two threads and serially; the
   metrics with the chattering filter and the chunked figures apart; the overview figure and
   the glitch-per-revolution figure drawn and saved; metrics.json; the convergence check), at
   the shortest and the longest duration; each step's cost per axis per simulated second is
   the difference of the two over the difference of the durations (the glitch-per-revolution
   figure, made from two revolutions on, is a step between them, not a slope).

With ``--other-tree DIR`` (e.g. a checkout of the commit before a change), the command is
first timed in that checkout and in this one alternately, command by command, ``--repeat``
rounds, with the CPU, system time, peak memory, minor page faults and pieces of each child, best
and median, the slopes and the pieces of both trees side by side (:func:`compare_trees`).

The load average (``os.getloadavg``) is printed at the start and at the end: on a shared
machine, compare the ratios of one run, and CPU times beside wall times.

The commands run with a bytecode cache in a temporary folder (``PYTHONPYCACHEPREFIX``, with
``PYTHONDONTWRITEBYTECODE`` removed), warmed by one untimed run: start-up as an installed
package has it, not the compilation of every module at each start.

It prints each cost in ms per axis per simulated second and the ratios of interest: end to
end against the kernel, and each plain-Python loop (bench_engine's and the command's own)
against end to end (targets: end to end at most 1 ms per axis per simulated second and at
least 50x faster than the Python loop).
Results go in benchmarks/RESULTS.md with the command and the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
# This tree's package (not an installed one) for the in-process figures, and bench_engine.
sys.path[:0] = [str(ROOT), str(Path(__file__).resolve().parent)]

from bench_engine import TS, best_of, machine, sine  # noqa: E402

STARTUP_COMMANDS = (("--help",), ("validate", "--help"), ("fit-static", "--help"))
BEFORE_SIMULATION = "validate before simulation"
"""Start-up entry of ``ident validate --controller smc --duration 3`` up to its first simulation call."""

_STOP_AT_SIMULATION = (
    "import os, sys\n"
    "import ident.validation.scenario as scenario\n"
    "def _stop(*args, **kwargs):\n"
    "    sys.stdout.flush()\n"
    "    os._exit(0)\n"
    "scenario.simulate_batch = _stop\n"
    "from ident.cli import main\n"
    "main(['validate', '--controller', 'smc', '--duration', '3', '--out', sys.argv[1]])\n"
    "sys.exit(3)  # the simulation was never reached\n"
)


_TIMED_COMMAND = (
    "import json, os, resource, sys, threading, time\n"
    "T0 = time.perf_counter()\n"
    "spans = []\n"
    "def timed(module, name, piece):\n"
    "    real = getattr(module, name, None)\n"
    "    if real is None:  # an older tree without it: the piece counts 0\n"
    "        return\n"
    "    def call(*args, **kwargs):\n"
    "        t = time.perf_counter()\n"
    "        try:\n"
    "            return real(*args, **kwargs)\n"
    "        finally:\n"
    "            spans.append((piece, t - T0, time.perf_counter() - T0))\n"
    "    setattr(module, name, call)\n"
    "import ident.validation.run as run\n"
    "import ident.validation.scenario as scenario\n"
    "for module, name, piece in ((run, 'validate', 'validate'), (run, 'draw_encoder_noise', 'noise'),\n"
    "                            (run, 'build_scenario', 'scenario'), (scenario, 'check_feasible', 'feasibility'),\n"
    "                            (scenario, 'simulate_batch', 'simulation'), (scenario, '_evaluate', 'metrics')):\n"
    "    timed(module, name, piece)\n"
    "from ident.cli import main\n"
    "code = main(sys.argv[2:])\n"
    "end = time.perf_counter() - T0\n"
    "usage = resource.getrusage(resource.RUSAGE_SELF)\n"
    "with open(sys.argv[1], 'w') as out:\n"
    "    json.dump({'spans': spans, 'end': end, 'cpu': usage.ru_utime + usage.ru_stime}, out)\n"
    "sys.exit(code)\n"
)
"""``ident validate`` run from ``main`` with its pieces timed (wall, from the child's start), written
as JSON to ``argv[1]``; the command's arguments follow. A function a tree does not have (an older
one) is left out: its piece counts 0."""

PIECES = ("start-up", "noise", "scenario", "feasibility", "simulation", "metrics", "figures and files")
"""The pieces of :func:`command_split`: imports and parsing up to ``validate``; the noise draw (a
thread beside the scenario: its own span); the scenario (files and reference); the feasibility
check; the simulation (both axes); the metrics; everything after ``validate`` (matplotlib, the
figures in a child and here, the files)."""


def split_pieces(record: Mapping[str, Any]) -> dict[str, float]:
    """Wall time [s] of each of :data:`PIECES` from one :data:`_TIMED_COMMAND` record."""
    spans: dict[str, tuple[float, float]] = {}
    for piece, start, end in record["spans"]:
        spans.setdefault(piece, (start, end))  # the first call (the command makes one of each)
    v0, v1 = spans["validate"]
    out = {"start-up": v0, "figures and files": record["end"] - v1}
    out.update({k: spans[k][1] - spans[k][0] if k in spans else 0.0
                for k in ("noise", "scenario", "feasibility", "simulation", "metrics")})
    return out


def timed_command(tree: Path, duration: float, env: Mapping[str, str]) -> tuple[float, float, float, float,
                                                                                 dict[str, float], int]:
    """Wall, CPU (user + system of the child and its children), system time [s], peak memory [MB], the
    pieces' wall times [s] (:func:`split_pieces`) and the minor page faults (the child and its children:
    fresh memory; with huge pages one fault maps 2 MB) of one ``ident validate --controller smc
    --duration D`` in the checkout ``tree`` (run from ``main`` with its pieces timed: :data:`_TIMED_COMMAND`)."""
    with tempfile.TemporaryDirectory() as tmp:
        record = os.path.join(tmp, "pieces.json")
        args = ["validate", "--controller", "smc", "--duration", f"{duration:g}", "--out", os.path.join(tmp, "out")]
        t0 = time.perf_counter()
        child = subprocess.Popen([sys.executable, "-c", _TIMED_COMMAND, record, *args], cwd=tree,
                                 env={**env, "PYTHONPATH": str(tree)}, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - t0
        if status != 0:
            raise RuntimeError(f"ident validate failed in {tree} (status {status})")
        with open(record) as f:
            pieces = split_pieces(json.load(f))
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_stime, usage.ru_maxrss / 1024, pieces, usage.ru_minflt


def median(values: Sequence[float]) -> float:
    """The median of ``values`` (the mean of the middle two of an even count)."""
    ordered = sorted(values)
    k = len(ordered) // 2
    return ordered[k] if len(ordered) % 2 else 0.5 * (ordered[k - 1] + ordered[k])


def per_axis_second(seconds: float, d0: float, d1: float) -> float:
    """Seconds more between durations ``d0`` and ``d1`` -> ms per axis per simulated second (two axes)."""
    return seconds / (d1 - d0) / 2 * 1e3


def slope_lines(label: str, durations: Sequence[float], rounds: Sequence[Sequence[float]], what: str) -> list[str]:
    """Lines of the cost per axis per simulated second between the shortest and each longer duration and
    between neighbours: from the best and the median of each duration, and the best and the median of the
    slopes of each round (``rounds[r][i]``: the time of duration ``i`` in round ``r``, run one after the
    other, so that a round's slope is taken under one load)."""
    pairs = [(0, i) for i in range(1, len(durations))] + [(i - 1, i) for i in range(2, len(durations))]
    lines = []
    for i, j in pairs:
        d0, d1 = durations[i], durations[j]
        col = [[r[k] for r in rounds] for k in (i, j)]
        each = [per_axis_second(r[j] - r[i], d0, d1) for r in rounds]
        best = per_axis_second(min(col[1]) - min(col[0]), d0, d1)
        middle = per_axis_second(median(col[1]) - median(col[0]), d0, d1)
        lines.append(f"  {label}D = {d0:g} -> {d1:g}: {what} best-best {best:6.3f}, "
                     f"median-median {middle:6.3f}; per round: best "
                     f"{min(each):6.3f}, median {median(each):6.3f} ms per axis per simulated s ({len(each)} rounds)")
    return lines


def child_env(cache: str) -> dict[str, str]:
    """The environment of the timed commands: this one, with the bytecode cached in ``cache``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = cache
    return env


def command_time(args: Sequence[str], repeat: int, env: Mapping[str, str] | None = None) -> float:
    """Best wall time [s] of ``python -m ident ARGS`` run from the repository root."""
    return command_times(args, repeat, env)[0]


def command_times(args: Sequence[str], repeat: int, env: Mapping[str, str] | None = None) -> tuple[float, float]:
    """Best wall and best CPU time (user + system of the child) [s] of ``python -m ident ARGS``."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "ident", *args], cwd=ROOT, check=True, env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = min(wall, time.perf_counter() - t0)
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = min(cpu, c1.ru_utime - c0.ru_utime + c1.ru_stime - c0.ru_stime)
    return wall, cpu


def before_simulation_time(repeat: int, env: Mapping[str, str] | None = None) -> float:
    """Best wall time [s] of ``ident validate --controller smc --duration 3`` up to its first simulation call."""
    return before_simulation_times(repeat, env)[0]


def before_simulation_times(repeat: int, env: Mapping[str, str] | None = None) -> tuple[float, float]:
    """Best wall and CPU time [s] of ``ident validate --controller smc --duration 3`` up to its first
    simulation call."""
    wall = cpu = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", _STOP_AT_SIMULATION, os.path.join(tmp, "out")], cwd=ROOT,
                           check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wall = min(wall, time.perf_counter() - t0)
            c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = min(cpu, c1.ru_utime - c0.ru_utime + c1.ru_stime - c0.ru_stime)
    return wall, cpu


def validate_times(duration: float, env: Mapping[str, str] | None = None) -> tuple[float, float]:
    """Wall and CPU time [s] of one ``ident validate --controller smc --duration D`` into a fresh folder."""
    with tempfile.TemporaryDirectory() as tmp:
        return command_times(["validate", "--controller", "smc", "--duration", f"{duration:g}",
                              "--out", os.path.join(tmp, "out")], 1, env)


def loop_costs(backend: str, seconds: float, repeat: int) -> tuple[float, float]:
    """Wall and CPU milliseconds per simulated second of one axis of bench_engine's closed loop."""
    from ident.control import SMCController
    from ident.models import GMS, AxisPlant
    from ident.simulation.engine import simulate_closed_loop

    plant, controller, r = AxisPlant(friction=GMS()), SMCController("smc"), sine(seconds)
    wall, cpu = best_of(lambda: simulate_closed_loop(plant, controller, r, TS, substeps=1, backend=backend), repeat)
    return wall / seconds * 1e3, cpu / seconds * 1e3


def command_loop_costs(backend: str, seconds: float, repeat: int) -> tuple[float, float]:
    """Wall and CPU milliseconds per simulated second of the command's own x axis (``validate
    --controller smc``, observer, encoder and noise included), its first ``seconds`` only."""
    from dataclasses import replace

    from ident.validation.build import ScenarioOptions, build_scenario
    from ident.validation.scenario import RunSpec, axis_runs

    scenario = build_scenario(str(ROOT / "fitting" / "gms.json"), ScenarioOptions(duration=3.0)).scenario
    run = axis_runs(scenario, RunSpec("smc"))[0]
    n = min(len(run.reference), int(round(seconds / scenario.sample_time)))
    cut = {name: getattr(run, name)[:n] for name in ("reference", "reference_velocity", "reference_acceleration",
                                                      "feedforward_force", "position_noise")
           if getattr(run, name) is not None}
    short = replace(run, **cut)
    wall, cpu = best_of(lambda: short.run(backend), repeat)
    simulated = n * scenario.sample_time
    return wall / simulated * 1e3, cpu / simulated * 1e3


def command_kernel_ms(duration: float, repeat: int) -> float:
    """Wall milliseconds per axis per simulated second of the command's own two-axis simulation."""
    from ident.simulation.batch import simulate_batch
    from ident.validation.build import ScenarioOptions
    from ident.validation.run import validate
    from ident.validation.scenario import RunSpec, axis_runs

    scenario = validate(str(ROOT / "fitting" / "gms.json"), "smc",
                        options=ScenarioOptions(duration=duration)).result.scenario
    runs = axis_runs(scenario, RunSpec("smc"))
    wall, _ = best_of(lambda: simulate_batch(runs, None, chunk_size=1), repeat)
    return wall / duration / 2 * 1e3


SIMULATION_VARIANTS = ("simulation, 2 threads", "  simulation, serial", "  simulation, interleaved")
"""The steps of :data:`STAGES` that compute the same bits of both axes' simulation in other ways; the
cheapest in CPU stands for the simulation in :meth:`Figures.steps_cpu_ms`."""

PER_SECOND_STEPS = {"the noise and the simulation": ("  noise", SIMULATION_VARIANTS),
                    "with the reference and the metrics": ("scenario and noise", SIMULATION_VARIANTS, "metrics")}
"""Steps whose CPU one more simulated second needs as this implementation computes them
(:meth:`Figures.steps_cpu_ms`): numpy's normal draws of the encoder noise (the numbers must stay
the same) and the simulation (one chain of dependent operations a step per axis; its cheapest
variant), then with the reference and the metrics. Spread perfectly over the command's two
threads (two axes), with no figure and no fresh memory, they bound its end-to-end cost from
below; a cheaper implementation of them would lower the bound."""

COMMAND_THREADS = 2
"""Threads the command's per-second steps run on at once (its two axes)."""

STAGES = ("scenario and noise", "  scenario and reference", "  noise", "feasibility check", "axis runs",
          "simulation, 2 threads", "  simulation, serial",
          "  simulation, interleaved", "metrics", "  chattering filter", "  chunked figures",
          "overview figure", "glitch per revolution figure", "  both figures, as the command",
          "metrics.json and report", "convergence check")
"""The steps of ``ident validate`` timed apart by :func:`stage_times`, in the command's order. The
indented ones are shown beside, not added: the scenario and the noise drawn alone (the command
draws the noise in a thread while it builds the scenario), the serial simulation, the two parts
of the metrics (side by side in the command), and the figures drawn as the command draws them:
two one after the other in this process, three or more at once, each but the last in a forked
child (wall time; a child's CPU time is not the process's)."""


def _timed(call: Callable[[], Any], repeat: int) -> tuple[Any, float, float]:
    """The result of ``call`` and its best wall and CPU time [s] (process CPU: every thread)."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = call()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return out, wall, cpu


def stage_times(duration: float, repeat: int) -> dict[str, tuple[float, float]]:
    """Best wall and CPU time [s] of each step (:data:`STAGES`) of ``validate --controller smc``."""
    import io
    import json
    from concurrent.futures import ThreadPoolExecutor

    import numpy as np

    from ident.fileio import BackgroundContents
    from ident.simulation.batch import simulate_batch
    from ident.validation.build import ScenarioOptions, build_scenario
    from ident.validation.metrics import chattering_indices, window_figures
    from ident.validation.run import ValidationRun, drawn_in_children
    from ident.validation.scenario import (
        RunResult,
        RunSpec,
        ValidationResult,
        axis_runs,
        check_converged,
        check_feasible,
        draw_encoder_noise,
        evaluate,
    )

    model, spec, times = str(ROOT / "fitting" / "gms.json"), RunSpec("smc"), {}
    options = ScenarioOptions(duration=duration)
    samples = options.built_in_samples()

    def scenario_and_noise() -> Any:  # as validate does it: the noise in a thread beside the build
        with ThreadPoolExecutor(max_workers=1) as pool:
            drawing = pool.submit(draw_encoder_noise, options.seed, options.position_noise, samples)
            return build_scenario(model, options), drawing.result()

    (setup, noise), times[STAGES[0]] = _split(_timed(scenario_and_noise, repeat))
    _, times[STAGES[1]] = _split(_timed(lambda: build_scenario(model, options), repeat))
    _, times[STAGES[2]] = _split(_timed(lambda: draw_encoder_noise(options.seed, options.position_noise, samples),
                                        repeat))
    scenario = setup.scenario
    with ThreadPoolExecutor(max_workers=1) as helper:
        _, times[STAGES[3]] = _split(_timed(lambda: check_feasible(scenario, helper), repeat))
    runs, times[STAGES[4]] = _split(_timed(lambda: axis_runs(scenario, spec, noise), repeat))
    with ThreadPoolExecutor(max_workers=2) as pool:
        (rx, ry), times[STAGES[5]] = _split(_timed(lambda: simulate_batch(runs, pool, chunk_size=1), repeat))
    _, times[STAGES[6]] = _split(_timed(lambda: [run.run() for run in runs], repeat))
    together, times[STAGES[7]] = _split(_timed(lambda: simulate_batch(runs, None, chunk_size=2, interleave=2), repeat))
    if not all(np.array_equal(getattr(a, k), getattr(b, k)) for a, b in zip((rx, ry), together)
               for k in ("position", "motor_force")):
        raise RuntimeError("the interleaved runs differ from the runs alone")
    metrics, times[STAGES[8]] = _split(_timed(lambda: evaluate(scenario, rx, ry), repeat))
    ref = scenario.reference
    start = int(np.searchsorted(ref.t, ref.evaluate_from))
    forces = [rx.motor_force[start:], ry.motor_force[start:]]
    _, times[STAGES[9]] = _split(_timed(lambda: chattering_indices(forces, scenario.sample_time), repeat))
    window = scenario.glitch_window or 0.05 * (ref.t[-1] - ref.evaluate_from)
    _, times[STAGES[10]] = _split(_timed(lambda: window_figures(
        ref.t, start, (rx.reference, ry.reference), (rx.position, ry.position), (rx.motor_force, ry.motor_force),
        ref.radius, ref.reversals, window), repeat))
    result = ValidationResult(scenario, {spec.label: RunResult(spec, rx, ry, metrics)}, spec.label)
    run = ValidationRun(setup, result)
    _, times[STAGES[11]] = _split(_timed(lambda: result.plot().savefig(io.BytesIO(), format="png", dpi=110), repeat))
    glitches = run.revolution_glitches
    # Written from two revolutions on (D = 3 has none: a step between the durations, not a slope).
    _, times[STAGES[12]] = _split(_timed(
        lambda: glitches.plot().savefig(io.BytesIO(), format="png", dpi=110) if glitches.revolutions >= 2 else None,
        repeat))
    figures = {name: content for name, content in run.files().items() if callable(content)}

    def in_children() -> None:  # as the command's OutputSet does it: the last one here, or all in turn
        with BackgroundContents(background=drawn_in_children(figures)) as made:
            *first, last = figures
            for name in first:
                made.submit(name, partial(_png, figures[name]))
            made.make_here(last, partial(_png, figures[last]))
            made.collect()

    _, times[STAGES[13]] = _split(_timed(in_children, repeat))
    _, times[STAGES[14]] = _split(_timed(lambda: (json.dumps(run.metrics(), indent=2), result.report()), repeat))
    _, times[STAGES[15]] = _split(_timed(lambda: check_converged(result.runs), repeat))
    return times


def _png(build: Callable[[], Any]) -> bytes:
    from ident.fileio import figure_bytes

    return figure_bytes(build(), "png", 110)


def _split(timed: tuple[Any, float, float]) -> tuple[Any, tuple[float, float]]:
    return timed[0], (timed[1], timed[2])


def step_costs(duration: float, repeat: int) -> dict[str, float]:
    """Best CPU ns per step of one axis: the command's x axis (smc, and pid), the same with the
    model's Stribeck exponent set to exactly 2, and bench_engine's loop (GMS N = 4, SMC, sine)."""
    from dataclasses import replace

    from ident.control import SMCController
    from ident.models import GMS, AxisPlant
    from ident.simulation.engine import simulate_closed_loop
    from ident.validation.build import ScenarioOptions, build_scenario
    from ident.validation.scenario import RunSpec, axis_runs

    scenario = build_scenario(str(ROOT / "fitting" / "gms.json"), ScenarioOptions(duration=duration)).scenario
    friction = scenario.plant.friction
    runs = {"command's x axis, smc": axis_runs(scenario, RunSpec("smc"))[0],
            "command's x axis, pid": axis_runs(scenario, RunSpec("pid"))[0]}
    square = replace(friction, static=replace(friction.static, delta=2.0))
    runs[f"the same smc, delta {friction.static.delta:.4g} -> 2"] = replace(
        runs["command's x axis, smc"], plant=replace(scenario.plant, friction=square))
    costs = {}
    for name, run in runs.items():
        _, _, cpu = _timed(run.run, repeat)
        costs[name] = cpu / len(run.reference) * 1e9
    plant, controller, r = AxisPlant(friction=GMS()), SMCController("smc"), sine(duration)
    _, _, cpu = _timed(lambda: simulate_closed_loop(plant, controller, r, TS, substeps=1, backend="c"), repeat)
    costs["bench_engine loop (GMS(), SMC, sine)"] = cpu / len(r) * 1e9
    return costs


@dataclass(frozen=True)
class Figures:
    """The measured figures (wall times [s], costs [ms per axis per simulated second])."""

    durations: tuple[float, ...]
    walls: tuple[float, ...]
    cpus: tuple[float, ...]
    kernel_ms: float
    python_ms: float
    command_kernel_ms: float
    startup: dict[str, float]
    kernel_cpu_ms: float = float("nan")
    python_cpu_ms: float = float("nan")
    startup_cpu: dict[str, float] = field(default_factory=dict)
    stages: dict[float, dict[str, tuple[float, float]]] = field(default_factory=dict)
    load: tuple[float, float] = (float("nan"), float("nan"))
    repeat: int = 1
    steps: dict[str, float] = field(default_factory=dict)
    """CPU ns per step of one axis (:func:`step_costs`)."""
    own_python_ms: float = float("nan")
    """Wall ms per simulated second of the command's own x axis in the plain-Python loop."""
    own_python_cpu_ms: float = float("nan")
    own_kernel_ms: float = float("nan")
    """The same samples compiled (wall)."""
    rounds: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...] = ()
    """Wall and CPU time [s] of the command at each duration, per round (the durations run one after the other)."""
    pieces: dict[float, list[dict[str, float]]] = field(default_factory=dict)
    """The command's pieces (:func:`split_pieces`) of each run, by duration."""

    def stage_ms(self) -> dict[str, tuple[float, float]]:
        """Wall and CPU ms per axis per simulated second of each step, from the shortest and longest run."""
        if len(self.stages) < 2:
            return {}
        (d0, s0), (d1, s1) = min(self.stages.items()), max(self.stages.items())
        scale = 1e3 / (d1 - d0) / 2
        return {k: ((s1[k][0] - s0[k][0]) * scale, (s1[k][1] - s0[k][1]) * scale) for k in s0}

    def end_to_end_ms(self) -> float:
        """Cost of one more simulated second per axis: the longest against the shortest run."""
        return (self.walls[-1] - self.walls[0]) / (self.durations[-1] - self.durations[0]) / 2 * 1e3

    def end_to_end_cpu_ms(self) -> float:
        """The same from the CPU times (user + system) of the command."""
        return (self.cpus[-1] - self.cpus[0]) / (self.durations[-1] - self.durations[0]) / 2 * 1e3

    def python_ratio(self) -> float:
        """How many times faster than the plain-Python loop the command is per simulated second."""
        return self.python_ms / self.end_to_end_ms()

    def own_python_ratio(self) -> float:
        """The same against the plain-Python loop of the command's own scenario."""
        return self.own_python_ms / self.end_to_end_ms()

    def report(self) -> str:
        lines = [f"machine: {machine()}",
                 f"load average (1 min): {self.load[0]:.2f} at the start, {self.load[1]:.2f} at the end",
                 "ident validate --controller smc --duration D (best wall):"]
        lines += [f"  D = {d:5g} s: {w:6.2f} s wall, {c:6.2f} s CPU (best)"
                  + (f"; median {median([r[0][i] for r in self.rounds]):6.2f} s wall, "
                     f"{median([r[1][i] for r in self.rounds]):6.2f} s CPU" if self.rounds else "")
                  for i, (d, w, c) in enumerate(zip(self.durations, self.walls, self.cpus))]
        if self.rounds:
            lines.append(f"cost per axis per simulated s over {len(self.rounds)} rounds:")
            lines += slope_lines("", self.durations, [r[0] for r in self.rounds], "wall")
            lines += slope_lines("", self.durations, [r[1] for r in self.rounds], "CPU ")
        if self.pieces:
            lines += piece_lines({"this": self.pieces}, self.durations)
        lines.append("the same from the best times:")
        # From the shortest run, then between neighbours (the longer ones share the figure that
        # two revolutions or more add).
        pairs = [(0, i) for i in range(1, len(self.durations))] + [(i - 1, i) for i in range(2, len(self.durations))]
        for i, j in pairs:
            d0, d1, w0, w1 = self.durations[i], self.durations[j], self.walls[i], self.walls[j]
            c0, c1 = self.cpus[i], self.cpus[j]
            lines.append(f"  D = {d0:g} -> {d1:g}: {(w1 - w0) / (d1 - d0) / 2 * 1e3:6.3f} ms wall "
                         f"({(c1 - c0) / (d1 - d0) / 2 * 1e3:6.3f} ms CPU) per axis per simulated s")
        e2e = self.end_to_end_ms()
        lines += [f"kernel alone (compiled, one axis): {self.kernel_ms:6.3f} ms per simulated s",
                  (f"the command's simulation:          {self.command_kernel_ms:6.3f} ms per axis per simulated s "
                  f"(end to end / it: {e2e / self.command_kernel_ms:4.2f}x)"),
                  f"plain-Python loop (one axis):      {self.python_ms:6.2f} ms per simulated s (bench_engine's loop)",
                  (f"plain-Python loop, the command's own x axis: {self.own_python_ms:6.2f} ms wall, "
                   f"{self.own_python_cpu_ms:6.2f} ms CPU per simulated s (compiled: {self.own_kernel_ms:6.3f} ms; "
                   f"Python / compiled {self.own_python_ms / self.own_kernel_ms:5.1f}x)"),
                  (f"end to end ({self.durations[0]:g} -> {self.durations[-1]:g} s): {e2e:6.3f} ms wall, "
                   f"{self.end_to_end_cpu_ms():6.3f} ms CPU per axis per simulated s (target <= 1 ms)"),
                  (f"end to end / kernel: {e2e / self.kernel_ms:5.2f}x; Python loop / end to end: "
                   f"{self.python_ratio():5.1f}x (bench_engine's loop), {self.own_python_ratio():5.1f}x (the "
                   "command's own scenario) (target >= 50x)"),
                  (f"the same from CPU times: kernel {self.kernel_cpu_ms:6.3f} ms, Python loop "
                   f"{self.python_cpu_ms:6.2f} ms per simulated s; end to end / kernel "
                   f"{self.end_to_end_cpu_ms() / self.kernel_cpu_ms:5.2f}x, Python loop / end to end "
                   f"{self.python_cpu_ms / self.end_to_end_cpu_ms():5.1f}x (bench_engine's), "
                   f"{self.own_python_cpu_ms / self.end_to_end_cpu_ms():5.1f}x (the command's own)"),
                  "start-up (best wall, best CPU):"]
        lines += [f"  python -m ident {c:26s} {t:6.3f} s wall, {self.startup_cpu.get(c, float('nan')):6.3f} s CPU "
                  "(target < 0.5 s)" for c, t in self.startup.items()]
        if self.steps:
            lines.append("kernel per step, one axis (best CPU):")
            lines += [f"  {k:40s} {v:6.1f} ns" for k, v in self.steps.items()]
        stages = self.stage_ms()
        if stages:
            (d0, s0), (d1, s1) = min(self.stages.items()), max(self.stages.items())
            lines.append(f"steps of the command in this process (best of {self.repeat}), ms at D = {d0:g} and "
                         f"{d1:g}, and ms per axis per simulated s from the difference (wall, CPU):")
            for k, (wall, cpu) in stages.items():
                lines.append(f"  {k:30s} {s0[k][0] * 1e3:8.1f} {s1[k][0] * 1e3:8.1f} ms   {wall:6.3f} wall "
                             f"{cpu:6.3f} CPU")
            total = sum(v[0] for k, v in stages.items() if not k.startswith(" "))
            lines.append(f"  {'sum (2 threads)':30s} {'':17s}      {total:6.3f} wall")
            threads = min(os.cpu_count() or 1, COMMAND_THREADS)
            for what in PER_SECOND_STEPS:
                cpu = self.steps_cpu_ms(what)
                lines.append(f"this implementation's per-second steps, {what}: {cpu:6.3f} ms CPU per axis per "
                             f"simulated s; on its {threads} threads at best {cpu / threads:6.3f} ms wall, at most "
                             f"{self.own_python_ms * threads / cpu:5.1f}x the command's own Python loop")
        return "\n".join(lines)

    def steps_cpu_ms(self, what: str = "with the reference and the metrics") -> float:
        """CPU ms per axis per simulated second of the steps :data:`PER_SECOND_STEPS` names ``what``
        (the simulation's cheapest variant): the end-to-end cost cannot be below it divided by
        the command's threads (every step perfectly parallel, no figure, no fresh memory)."""
        stages = self.stage_ms()
        return sum(min(stages[k][1] for k in step) if isinstance(step, tuple) else stages[step][1]
                   for step in PER_SECOND_STEPS[what])


def measure(durations: Sequence[float] = (3.0, 23.0, 103.0), repeat: int = 3, python_seconds: float = 2.0,
            kernel_seconds: float = 20.0, with_stages: bool = True) -> Figures:
    """Time the command at each duration, the kernel, the Python loop, the start-up and (``with_stages``)
    the command's steps one by one."""
    with tempfile.TemporaryDirectory() as cache:
        return _measure(durations, repeat, python_seconds, kernel_seconds, child_env(cache), with_stages)


def _measure(durations: Sequence[float], repeat: int, python_seconds: float, kernel_seconds: float,
             env: Mapping[str, str], with_stages: bool = True) -> Figures:
    load = os.getloadavg()[0]
    for args in STARTUP_COMMANDS:  # warm the bytecode cache
        command_time(args, 1, env)
    validate_times(durations[0], env)
    # Round robin over the durations and the two loops, so that a load on the machine hits
    # every figure alike; the best of each.
    walls, cpus = [float("inf")] * len(durations), [float("inf")] * len(durations)
    kernel = python = kernel_cpu = python_cpu = own = own_cpu = own_c = float("inf")
    rounds: list[tuple[tuple[float, ...], tuple[float, ...]]] = []
    pieces: dict[float, list[dict[str, float]]] = {d: [] for d in durations}
    for _ in range(repeat):
        wall_round, cpu_round = [], []
        for i, d in enumerate(durations):
            wall, cpu, _, _, split, _ = timed_command(ROOT, d, env)
            walls[i], cpus[i] = min(walls[i], wall), min(cpus[i], cpu)
            wall_round.append(wall)
            cpu_round.append(cpu)
            pieces[d].append(split)
        rounds.append((tuple(wall_round), tuple(cpu_round)))
        wall, cpu = loop_costs("c", kernel_seconds, 1)
        kernel, kernel_cpu = min(kernel, wall), min(kernel_cpu, cpu)
        wall, cpu = loop_costs("python", python_seconds, 1)
        python, python_cpu = min(python, wall), min(python_cpu, cpu)
        wall, cpu = command_loop_costs("python", python_seconds, 1)
        own, own_cpu = min(own, wall), min(own_cpu, cpu)
        own_c = min(own_c, command_loop_costs("c", python_seconds, 3)[0])
    command = command_kernel_ms(durations[-1], repeat)
    timed = {" ".join(c): command_times(c, repeat, env) for c in STARTUP_COMMANDS}
    timed[BEFORE_SIMULATION] = before_simulation_times(repeat, env)
    stages = {d: stage_times(d, repeat) for d in (durations[0], durations[-1])} if with_stages else {}
    steps = step_costs(durations[0], 3 * repeat) if with_stages else {}
    return Figures(tuple(durations), tuple(walls), tuple(cpus), kernel, python, command,
                   {k: v[0] for k, v in timed.items()}, kernel_cpu, python_cpu, {k: v[1] for k, v in timed.items()},
                   stages, (load, os.getloadavg()[0]), repeat, steps, own, own_cpu, own_c, tuple(rounds), pieces)


def piece_lines(pieces: Mapping[str, Mapping[float, Sequence[Mapping[str, float]]]],
                durations: Sequence[float]) -> list[str]:
    """A table of the command's pieces (:data:`PIECES`): per tree the median wall time [ms] at each
    duration and the cost per axis per simulated second [ms] from the difference of the medians
    between the shortest and the longest duration and between the two longest (``pieces[tree][D]``:
    one :func:`split_pieces` a run)."""
    spans = [(durations[0], durations[-1])] + ([(durations[-2], durations[-1])] if len(durations) > 2 else [])
    head = "".join(f"{k[:5] + ' ' + format(d, 'g'):>11s}" for k in pieces for d in durations)
    head += "".join(f"{k[:5] + ' ' + format(a, 'g') + '->' + format(b, 'g'):>15s}" for k in pieces for a, b in spans)
    lines = [f"  the command's pieces: median wall [ms] at each D, then ms per axis per simulated s "
             f"({min(len(v) for p in pieces.values() for v in p.values())} runs each)", f"    {'piece':18s}{head}"]
    for piece in PIECES:
        med = {(k, d): median([run[piece] for run in pieces[k][d]]) for k in pieces for d in durations}
        row = "".join(f"{med[(k, d)] * 1e3:11.1f}" for k in pieces for d in durations)
        row += "".join(f"{per_axis_second(med[(k, b)] - med[(k, a)], a, b):15.3f}" for k in pieces for a, b in spans)
        lines.append(f"    {piece:18s}{row}")
    return lines


def compare_trees(other: Path, durations: Sequence[float], repeat: int) -> str:
    """The command in another checkout (e.g. the commit before a change) and in this one, run
    alternately command by command (the same load for both), ``repeat`` rounds: per tree and
    duration the best and the median wall and CPU time, system time, peak memory and minor page
    faults; the cost per axis per simulated second (:func:`slope_lines`, wall, CPU and system
    time); and the split of the command's wall time into its pieces (:data:`PIECES`, medians, and
    their cost per axis per simulated second between the shortest and the longest duration)."""
    trees = {"other": other.resolve(), "this": ROOT}
    runs: dict[tuple[str, float], list[tuple[float, float, float, float, dict[str, float], int]]] = {
        (k, d): [] for k in trees for d in durations}
    with tempfile.TemporaryDirectory() as cache:
        env = child_env(cache)
        for tree in trees.values():  # warm each tree's bytecode cache
            timed_command(tree, durations[0], env)
        load = os.getloadavg()
        for _ in range(repeat):
            for d in durations:
                for k, tree in trees.items():
                    runs[(k, d)].append(timed_command(tree, d, env))
    lines = [f"ident validate --controller smc --duration D in {other} (other) and here (this), alternately, "
             f"{repeat} rounds; load average {load[0]:.2f} -> {os.getloadavg()[0]:.2f}"]
    for k in trees:
        for d in durations:
            got = runs[(k, d)]
            walls, cpus = [g[0] for g in got], [g[1] for g in got]
            lines.append(f"  {k:5s} D = {d:5g} s: wall best {min(walls):6.2f} median {median(walls):6.2f} s; CPU best "
                         f"{min(cpus):6.2f} median {median(cpus):6.2f} s (system {median([g[2] for g in got]):5.2f}); "
                         f"maxrss {median([g[3] for g in got]):5.0f} MB; "
                         f"minor faults {median([g[5] for g in got]):7.0f}")
        walls_of = [[runs[(k, d)][r][0] for d in durations] for r in range(repeat)]
        cpus_of = [[runs[(k, d)][r][1] for d in durations] for r in range(repeat)]
        system_of = [[runs[(k, d)][r][2] for d in durations] for r in range(repeat)]
        lines += slope_lines(f"{k:5s} ", durations, walls_of, "wall")
        lines += slope_lines(f"{k:5s} ", durations, cpus_of, "CPU ")
        lines += slope_lines(f"{k:5s} ", durations, system_of, "sys ")
    lines += piece_lines({k: {d: [g[4] for g in runs[(k, d)]] for d in durations} for k in trees}, durations)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[3.0, 23.0, 103.0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--other-tree", type=Path, default=None, metavar="DIR",
                        help="also time the command in this checkout, alternately with this one")
    args = parser.parse_args()
    if args.other_tree is not None:
        print(compare_trees(args.other_tree, sorted(args.durations), args.repeat))
    print(measure(sorted(args.durations), args.repeat).report())


if __name__ == "__main__":
    main()
