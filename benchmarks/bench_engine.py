"""Closed-loop simulation speed: the compiled engine against the plain-Python reference.

Run: ``python benchmarks/bench_engine.py [--seconds S] [--repeat R] [--batch N] [--rounds K] [--per-core] [--lanes]
[--quick]``.

Measures, in one run:

1. Single scenario, one axis, GMS N = 4, SMC (ideal sign), controller and plant at
   10 kHz (one sub-step), 30 mm / 0.5 Hz sine reference: wall and CPU milliseconds per
   simulated second and steps per second of ``simulate_closed_loop`` with
   ``backend="c"`` and ``backend="python"`` (the plain-Python reference loop), their
   ratio, and the bare C call (preallocated buffers, no Python work) to show what the
   Python side costs. Then PID, LuGre and the static map.
2. The driven model simulation (``GMS.simulate_displacement``, used by the fits).
3. Batch throughput of ``simulate_batch``: axis-steps (plant integration steps of one
   axis) per second, on one core with 1, 2, 4 and 8 runs interleaved in one compiled loop
   (``interleave``; 4 and 8: the runs step as vector lanes, four at a time, where the CPU
   has AVX2), and over all cores for the default (a thread pool, four runs per
   loop), each run alone, a new and a warm process pool, a thread pool passed in, with
   ``reduce`` (a metric back) and without (full responses back, to show the cost of
   moving results between processes).
4. The batch's C loops alone (``simulate_many`` on prepared calls; ``--lanes``: this section
   alone): CPU time per axis-step of runs alone, in pairs, as four vector lanes, in groups of 3 and
   of 5 to 7 (padded to four and eight lanes where the kernel pads them, else a pair and one, a quad
   and the rest) and in eights (one 512-bit loop with AVX-512, else two quads), for GMS with SMC,
   SMC-pseudo, PID, a fitted Stribeck exponent (``pow``) and the static map with PID.
5. The per-core ratio timed alternately in one process (``--per-core``: this section alone): the
   same runs each alone, with ``interleave=1``, ``interleave=4`` and the default (eights where the
   kernel has 512-bit lanes, else four), in turn for ``--rounds`` rounds, CPU and wall, best and
   median; then the Python work per run (runs of 100 and 300 samples, extrapolated to none).

Timings are the best of ``--repeat`` runs; CPU time is the process's (it leaves out
time the OS gave to other programs, so it is steadier on a shared machine). Results go
in benchmarks/RESULTS.md with the command and the machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np

from ident.control import PIDController, SMCController
from ident.kernels import native
from ident.models import GMS, AxisPlant, LuGre, Stribeck
from ident.models.dynamic import kernel_of
from ident.simulation.batch import ClosedLoopRun, rms_error, simulate_batch
from ident.simulation.engine import observer_kernel, simulate_closed_loop

TS = 1e-4


def machine() -> str:
    """CPU model (lscpu), core count, Python and numpy versions, load average."""
    try:
        model = next(line.split(":", 1)[1].strip() for line in subprocess.run(
            ["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines() if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        model = platform.processor() or platform.machine()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}; "
            f"load average {load}")


def best_of(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Best wall and best CPU time [s] of ``repeat`` calls."""
    wall = cpu = np.inf
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - w0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def sine(seconds: float) -> np.ndarray:
    """The 30 mm, 0.5 Hz sine reference at 10 kHz [m]."""
    t = np.arange(0, seconds, TS)
    return 0.03 * np.sin(2 * np.pi * 0.5 * t)


def single(name: str, plant: AxisPlant, controller, seconds: float, repeat: int, python: bool = True) -> None:
    r = sine(seconds)
    row = {}
    for backend in ("c", "python") if python else ("c",):
        wall, cpu = best_of(
            lambda backend=backend: simulate_closed_loop(plant, controller, r, TS, substeps=1, backend=backend),
            repeat if backend == "c" else max(1, repeat // 2))
        row[backend] = (wall, cpu)
        print(f"  {name:24s} {backend:6s}: {wall / seconds * 1e3:8.3f} ms wall ({cpu / seconds * 1e3:7.3f} ms CPU) "
              f"per simulated s, {len(r) / wall:12,.0f} steps/s, {wall / len(r) * 1e9:7.1f} ns/step")
    if python:
        print(f"  {'':24s} ratio python/c: {row['python'][0] / row['c'][0]:5.1f}x wall, "
              f"{row['python'][1] / row['c'][1]:5.1f}x CPU")


def bare_kernel(seconds: float, repeat: int) -> None:
    """The C call alone on preallocated buffers: the floor under simulate_closed_loop."""
    lib = native.load(required=True)
    plant = AxisPlant(friction=GMS())
    fk, fp, fs = kernel_of(plant.friction)
    ck, cp, cs = SMCController("smc").kernel()
    ob, obs = observer_kernel(20.0, 0.0, 0.0)
    r = sine(seconds)
    n = len(r)
    vr, ar = lib.gradient(r, TS), lib.gradient(lib.gradient(r, TS), TS)
    out = np.empty((5, n))

    def run() -> None:
        lib.closed_loop(fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), plant.mass, plant.damping,
                        plant.force_limit, TS, 1, r, vr, ar, None, None, None, 0.0, 0.0, *out)

    wall, cpu = best_of(run, repeat)
    print(f"  {'bare C kernel call':24s} {'c':6s}: {wall / seconds * 1e3:8.3f} ms wall "
          f"({cpu / seconds * 1e3:7.3f} ms CPU) per simulated s, {n / wall:12,.0f} steps/s, "
          f"{wall / n * 1e9:7.1f} ns/step")


GROUPS = (1, 2, 3, 4, 5, 6, 7, 8)
"""Runs per ``simulate_many`` call of section 4."""


def batch_kernel(n_runs: int, seconds: float, repeat: int) -> None:
    """The batch's C loops alone (``simulate_many`` on prepared calls, preallocated buffers): runs
    alone and in groups of 2 to 8 (:data:`GROUPS`), per structure; CPU time per
    axis-step (the calls in turn in every round, best of ``repeat``)."""
    lib = native.load(required=True)
    r = sine(seconds)
    n = len(r)
    cases = [("GMS N=4, SMC", GMS(), "smc"), ("GMS N=4, SMC-pseudo", GMS(), "smc-pseudo"),
             ("GMS N=4, PID", GMS(), "pid"), ("GMS N=4 delta 1.6 (pow), SMC", GMS(static=Stribeck(delta=1.6)), "smc"),
             ("Stribeck (static), PID", Stribeck(), "pid")]
    for name, friction, law in cases:
        plant = AxisPlant(friction=friction)
        fk, fp, fs = kernel_of(plant.friction)
        ob, obs = observer_kernel(plant.mass, 0.0, 0.0)
        best = {}
        gains = np.linspace(20.0, 60.0, n_runs)
        controllers = [PIDController.from_bandwidth(plant.mass, 20.0 + g / 4) if law == "pid"
                       else SMCController(law, K=float(g), lam=150.0 + g) for g in gains]
        # Buffers made and touched once (fresh memory's page faults are not the loops' time).
        bufs = [np.zeros((native.many_rows(False, False, native.ALL_OUTPUTS), n)) for _ in controllers]
        for _ in range(repeat):
            for lanes in GROUPS:
                calls = []
                for controller in controllers:
                    ck, cp, cs = controller.kernel()
                    calls.append([fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), plant.mass, plant.damping,
                                  plant.force_limit, TS, 1, r, None, None, None, None, None, 0.0, 0.0])
                whole = len(calls) - len(calls) % lanes  # whole groups only
                c0 = time.process_time()
                for i in range(0, whole, lanes):
                    lib.simulate_many(calls[i:i + lanes], bufs[i:i + lanes])
                best[lanes] = min(best.get(lanes, np.inf), (time.process_time() - c0) / whole)
        ns = {lanes: t / n * 1e9 for lanes, t in best.items()}
        print(f"  {name:30s}: {' / '.join(f'{ns[k]:5.1f}' for k in GROUPS)} ns CPU per axis-step in groups of "
              f"{' / '.join(map(str, GROUPS))}: 4 x{ns[1] / ns[4]:.2f} of alone, x{ns[2] / ns[4]:.2f} of pairs; "
              f"8 x{ns[4] / ns[8]:.2f} of quads")


def driven(repeat: int) -> None:
    model = GMS()
    t = np.linspace(0.0, 2.0, 20001)
    x = 20e-6 * np.sin(2 * np.pi * 1.0 * t) + 1e-3 * np.sin(2 * np.pi * 0.25 * t)
    fast = best_of(lambda: model.simulate_displacement(t, x, substeps=4), repeat)[0]
    env = os.environ.get("IDENT_CC")
    os.environ["IDENT_CC"] = "none"
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", native.CompiledBackendWarning)
            slow = best_of(lambda: model.simulate_displacement(t, x, substeps=4), max(1, repeat // 2))[0]
    finally:
        if env is None:
            del os.environ["IDENT_CC"]
        else:
            os.environ["IDENT_CC"] = env
    steps = 4 * (len(t) - 1)
    print(f"  GMS.simulate_displacement, {steps} kernel steps: c {fast * 1e3:.2f} ms "
          f"({fast / steps * 1e9:.1f} ns/step), python {slow * 1e3:.1f} ms; ratio {slow / fast:.0f}x")


def batch(n_scenarios: int, seconds: float, repeat: int) -> None:
    r = sine(seconds)
    plant = AxisPlant(friction=GMS())
    # A gain sweep of the SMC: switching gain and surface slope.
    gains = np.linspace(20.0, 60.0, n_scenarios)
    scenarios = [ClosedLoopRun(plant, SMCController("smc", K=float(k), lam=150.0 + k), r, TS, substeps=1)
                 for k in gains]
    steps = sum(s.axis_steps for s in scenarios)
    workers = os.cpu_count() or 1
    serial = best_of(lambda: [rms_error(s.run()) for s in scenarios], repeat)[0]
    print(f"  {n_scenarios} scenarios x {seconds:g} s at 10 kHz = {steps:,} axis-steps; {workers} workers")
    print(f"  {'serial, one core, each run alone':48s}: {steps / serial:12,.0f} axis-steps/s")
    # One core, K runs stepped together in one compiled loop (round robin over K, best of repeat).
    lanes = (1, 2, 4, 8)
    one_core = {k: np.inf for k in lanes}
    one_cpu = {k: np.inf for k in lanes}
    for _ in range(repeat):
        for k in lanes:
            t0, c0 = time.perf_counter(), time.process_time()
            simulate_batch(scenarios, max_workers=1, interleave=k, reduce=rms_error)
            one_core[k] = min(one_core[k], time.perf_counter() - t0)
            one_cpu[k] = min(one_cpu[k], time.process_time() - c0)
    for k in lanes:
        print(f"  {f'serial, one core, interleave={k}':48s}: {steps / one_core[k]:12,.0f} axis-steps/s "
              f"(x{one_core[1] / one_core[k]:.2f} of interleave=1; CPU {steps / one_cpu[k]:12,.0f}, "
              f"x{one_cpu[1] / one_cpu[k]:.2f})")

    def new_process_pool() -> object:
        with ProcessPoolExecutor(workers) as fresh:
            return simulate_batch(scenarios, fresh, reduce=rms_error)

    cases: list[tuple[str, Callable[[], object]]] = [
        ("default (threads, default interleave), reduce", lambda: simulate_batch(scenarios, reduce=rms_error)),
        ("threads, interleave=1 (each run alone), reduce",
         lambda: simulate_batch(scenarios, reduce=rms_error, interleave=1)),
        ("new process pool (incl. start), reduce", new_process_pool),
    ]
    with ProcessPoolExecutor(workers) as pool, ThreadPoolExecutor(workers) as threads:
        simulate_batch(scenarios[:workers], pool, reduce=rms_error, chunk_size=1)  # start the workers
        cases += [
            ("warm process pool, reduce", lambda: simulate_batch(scenarios, pool, reduce=rms_error)),
            ("warm process pool, full responses", lambda: simulate_batch(scenarios, pool)),
            ("thread pool, reduce", lambda: simulate_batch(scenarios, threads, reduce=rms_error)),
            ("thread pool, full responses", lambda: simulate_batch(scenarios, threads)),
        ]
        for name, fn in cases:
            wall = best_of(fn, repeat)[0]
            print(f"  {name:48s}: {steps / wall:12,.0f} axis-steps/s ({wall * 1e3:7.1f} ms; "
                  f"x{serial / wall:.2f} of serial)")


def sweep(n_scenarios: int, seconds: float) -> list[ClosedLoopRun]:
    """The batch's SMC gain sweep (GMS N = 4, 10 kHz, one sub-step): ``n_scenarios`` runs of ``seconds``."""
    r = sine(seconds)
    plant = AxisPlant(friction=GMS())
    return [ClosedLoopRun(plant, SMCController("smc", K=float(k), lam=150.0 + k), r, TS, substeps=1)
            for k in np.linspace(20.0, 60.0, n_scenarios)]


def per_core(n_scenarios: int, seconds: float, rounds: int) -> None:
    """The per-core ratio, timed alternately in one process: the same runs each alone
    (``simulate_closed_loop``), through ``simulate_batch`` with ``interleave=1``, ``interleave=4`` (quads
    of vector lanes) and its default (no ``interleave`` given: eights where the kernel has 512-bit
    lanes), one after the other in every round; CPU and wall, best and median. Then the Python work
    per run: the same on runs of 100 and 300 samples (0.01 and 0.03 s), extrapolated to no samples
    (the compiled loop's part is the difference of the two)."""
    scenarios = sweep(n_scenarios, seconds)
    steps = sum(s.axis_steps for s in scenarios)
    ways: dict[str, Callable[[list[ClosedLoopRun]], object]] = {
        "each run alone": lambda runs: [rms_error(s.run()) for s in runs],
        "interleave=1": lambda runs: simulate_batch(runs, max_workers=1, interleave=1, reduce=rms_error),
        "interleave=4": lambda runs: simulate_batch(runs, max_workers=1, interleave=4, reduce=rms_error),
        "default": lambda runs: simulate_batch(runs, max_workers=1, reduce=rms_error),
    }
    lib = native.load(required=True)
    print(f"  the default interleave: {_default_interleave(lib)}")

    def alternate(runs: list[ClosedLoopRun], times: int) -> dict[str, tuple[list[float], list[float]]]:
        taken: dict[str, tuple[list[float], list[float]]] = {name: ([], []) for name in ways}
        for way in ways.values():
            way(runs[:8])  # warm: the kernel loaded, the first buffers made
        for _ in range(times):
            for name, way in ways.items():
                w0, c0 = time.perf_counter(), time.process_time()
                way(runs)
                taken[name][0].append(time.perf_counter() - w0)
                taken[name][1].append(time.process_time() - c0)
        return taken

    print(f"  {n_scenarios} runs of {seconds:g} s ({steps:,} axis-steps), {rounds} rounds, the three ways in turn; "
          f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    taken = alternate(scenarios, rounds)
    best = {name: (min(wall), min(cpu)) for name, (wall, cpu) in taken.items()}
    median = {name: (float(np.median(wall)), float(np.median(cpu))) for name, (wall, cpu) in taken.items()}
    for name in ways:
        print(f"  {name:16s}: CPU {best[name][1] * 1e3:7.1f} ms best, {median[name][1] * 1e3:7.1f} ms median; "
              f"wall {best[name][0] * 1e3:7.1f} / {median[name][0] * 1e3:7.1f} ms "
              f"({steps / best[name][1]:12,.0f} axis-steps/s CPU)")
    for name, base in (("each run alone", "interleave=4"), ("interleave=1", "interleave=4"),
                       ("each run alone", "default"), ("interleave=1", "default"), ("interleave=4", "default")):
        print(f"  {name} / {base}: CPU x{best[name][1] / best[base][1]:.2f} best, "
              f"x{median[name][1] / median[base][1]:.2f} median; wall "
              f"x{best[name][0] / best[base][0]:.2f} best, x{median[name][0] / median[base][0]:.2f} median")
    # The Python work per run: short runs, where the compiled loop is a few microseconds.
    short = {n: sweep(max(2048, n_scenarios), n * TS) for n in (100, 300)}
    per_run = {n: {name: min(cpu) / len(runs) for name, (_, cpu) in alternate(runs, rounds).items()}
               for n, runs in short.items()}
    for name in ways:
        t100, t300 = per_run[100][name], per_run[300][name]
        print(f"  {name:16s}: {t100 * 1e6:5.1f} us CPU per run of 100 samples, {t300 * 1e6:5.1f} of 300; "
              f"Python work per run {(t100 - (t300 - t100) / 2) * 1e6:5.1f} us")
    print(f"  load average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


def _default_interleave(lib: native.KernelLibrary) -> int:
    """simulate_batch's default interleave with ``lib`` (4 for a tree whose kernel has no wide lanes)."""
    wide = getattr(lib, "wide_lanes", None)
    return (wide() if wide is not None else 0) or native.VECTOR_LANES


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds of a single run")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--batch", type=int, default=256, help="scenarios of the batch (1 s each)")
    parser.add_argument("--quick", action="store_true", help="short runs (a smoke test of this script)")
    parser.add_argument("--per-core", action="store_true",
                        help="only the per-core ratio timed alternately (section 5)")
    parser.add_argument("--lanes", action="store_true", help="only the batch's C loops in groups (section 4)")
    parser.add_argument("--rounds", type=int, default=7, help="rounds of the alternating measurement")
    args = parser.parse_args()
    if args.quick:
        args.seconds, args.repeat, args.batch, args.rounds = 0.2, 2, 8, 2
    lib = native.load(required=True)
    print(f"machine: {machine()}")
    print(f"compiled kernel: {lib.path}; vector lanes: {lib.vector_lanes()}, default interleave: "
          f"{_default_interleave(lib)}")
    seconds = 1.0 if not args.quick else 0.2
    if args.per_core:
        print("\n5. per core, each run alone against the default interleave, alternately")
        per_core(args.batch, seconds, args.rounds)
        return
    if args.lanes:
        runs = max(56, args.batch // 4)
        print(f"\n4. the batch's C loops alone, {runs} runs of {seconds:g} s (vector lanes: {lib.vector_lanes()})")
        batch_kernel(runs, seconds, args.repeat)
        return
    print("\n1. single scenario, 30 mm / 0.5 Hz sine, 10 kHz, one sub-step")
    single("GMS N=4, SMC", AxisPlant(friction=GMS()), SMCController("smc"), args.seconds, args.repeat)
    bare_kernel(args.seconds, args.repeat)
    pid = PIDController.from_bandwidth(20.0, 30.0)
    single("GMS N=4, PID", AxisPlant(friction=GMS()), pid, args.seconds, args.repeat)
    single("LuGre, PID", AxisPlant(friction=LuGre(static=Stribeck())), pid, args.seconds, args.repeat)
    single("Stribeck (static), PID", AxisPlant(friction=Stribeck()), pid, args.seconds, args.repeat)
    print("\n2. driven model simulation")
    driven(args.repeat)
    print("\n3. batch, GMS N=4, SMC gain sweep")
    batch(args.batch, 1.0 if not args.quick else 0.2, max(1, args.repeat // 2))
    runs, seconds = max(4, args.batch // 4), 1.0 if not args.quick else 0.2
    print(f"\n4. the batch's C loops alone, {runs} runs of {seconds:g} s (vector lanes: {lib.vector_lanes()})")
    batch_kernel(runs, seconds, args.repeat)
    print("\n5. per core, each run alone against the default interleave, alternately")
    per_core(args.batch, seconds, args.rounds)
    print(f"\nload average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
