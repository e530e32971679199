"""The compiled closed-loop step alone: CPU nanoseconds per axis-step.

Run: ``PYTHONPATH=. python benchmarks/bench_kernel_step.py [--runs N] [--repeat R] [--seconds S]``.

The C loops of ``simulate_many`` on prepared calls and preallocated buffers (no Python work
inside the timing), GMS N = 4 with the SMC (ideal sign; a gain sweep of ``--runs`` runs, 10 kHz,
one sub-step, the x axis of the circle test, see ``calls_of``): four runs a call (the AVX2 vector
lanes), eight a call (one 512-bit vector loop where the CPU has AVX-512, else two quads) and each run
alone (the scalar single-axis loop), once with the
Stribeck exponent delta = 2 (the square) and once with a fitted delta = 2.0021 (``pow``), all
six output rows stored (as bench_engine's C loops) and, with delta = 2, only the position and
the motor force (the rows the Monte Carlo keeps).
Then the driven GMS of the fits (``ident_drive`` of ``simulate_displacement``). Best and median
CPU time of ``--repeat`` rounds. ``--against OTHER/ident/kernels/ckernel.c`` builds another tree's
kernel too and times the two alternately in each round, in this one process (same ABI).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

from ident.control import SMCController
from ident.kernels import native
from ident.kernels.layout import c_header
from ident.models import GMS, AxisPlant, Stribeck
from ident.models.dynamic import kernel_of
from ident.simulation.engine import observer_kernel, output_mask

TS = 1e-4
LEAN = output_mask(("position", "motor_force"))


def calls_of(delta: float, runs: int, seconds: float) -> list[list[object]]:
    """The prepared calls of a gain sweep of the SMC on GMS N = 4 with Stribeck exponent ``delta``.

    The reference is the x axis of the default circle test (30 mm, 0.1 Hz: a peak speed of 18.8 mm/s,
    below the speed where the Stribeck level is exactly F_c for 44 % of the time), started at its
    peak speed, with the test's encoder (5 nm steps, 2 nm noise, seed 0).
    """
    plant = AxisPlant(friction=GMS(static=Stribeck(delta=delta)))
    fk, fp, fs = kernel_of(plant.friction)
    ob, obs = observer_kernel(plant.mass, 0.0, 0.0)
    t = np.arange(0, seconds, TS)
    r = 0.03 * np.sin(2 * np.pi * 0.1 * t)
    noise = np.random.default_rng(0).normal(0.0, 2e-9, len(t))
    calls = []
    for g in np.linspace(20.0, 60.0, runs):
        ck, cp, cs = SMCController("smc", K=float(g), lam=150.0 + g).kernel()
        calls.append([fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), plant.mass, plant.damping,
                      plant.force_limit, TS, 1, r, None, None, None, None, noise, 5e-9, 0.0])
    return calls


def step_ns(lib: native.KernelLibrary, calls: list[list[object]], bufs: list[np.ndarray], lanes: int,
            outputs: int = native.ALL_OUTPUTS) -> float:
    """CPU nanoseconds per axis-step of one round of the calls stepped ``lanes`` at a time (into ``bufs``),
    storing the rows of ``outputs``."""
    n = len(calls[0][13])  # type: ignore[arg-type]
    fresh = [[*c[:2], list(c[2]), *c[3:5], list(c[5]), *c[6:]] for c in calls]  # type: ignore[misc]
    c0 = time.process_time()
    for i in range(0, len(fresh), lanes):
        lib.simulate_many(fresh[i:i + lanes], bufs[i:i + lanes], [outputs] * len(bufs[i:i + lanes]))
    return (time.process_time() - c0) / (len(calls) * n) * 1e9


def driven_ns(lib: native.KernelLibrary) -> float:
    """CPU nanoseconds per kernel step of one driven GMS record (the fits' simulation)."""
    fk, fp, fs = kernel_of(GMS())
    t = np.linspace(0.0, 2.0, 20001)
    x = 20e-6 * np.sin(2 * np.pi * 1.0 * t) + 1e-3 * np.sin(2 * np.pi * 0.25 * t)
    v, h = np.diff(x) / np.diff(t) , np.diff(t) / 4
    c0 = time.process_time()
    lib.drive(fk, fp, list(fs), v, h, 4)
    return (time.process_time() - c0) / (4 * len(v)) * 1e9


def other_library(source_file: Path) -> native.KernelLibrary:
    """The kernel of another tree's ckernel.c, built into the cache like this tree's."""
    cc = native.compiler()
    if cc is None:
        raise SystemExit("no C compiler")
    source = c_header() + source_file.read_text(encoding="utf-8")
    path = native.library_path(cc, source, native.cache_dir())
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        native.build(cc, source, path)
    return native.KernelLibrary.open(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=32, help="runs of the gain sweep (a multiple of 8)")
    parser.add_argument("--repeat", type=int, default=7, help="rounds; best and median CPU time")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated time of each run [s]")
    parser.add_argument("--against", type=Path, help="another tree's ident/kernels/ckernel.c, timed alternately")
    args = parser.parse_args()
    libs = {"this": native.load(required=True)}
    if args.against:
        libs["other"] = other_library(args.against)
    cases = {}
    for delta in (2.0, 2.0020937923353115):
        calls = calls_of(delta, args.runs, args.seconds)
        n = len(calls[0][13])  # type: ignore[arg-type]
        # Buffers reused from round to round: fresh memory's page faults would swamp the step.
        bufs = [np.empty((native.many_rows(False, False, native.ALL_OUTPUTS), n)) for _ in calls]
        cases[f"delta {delta:.6g}, 4 a call"] = lambda lib, calls=calls, bufs=bufs: step_ns(lib, calls, bufs, 4)
        cases[f"delta {delta:.6g}, 8 a call"] = lambda lib, calls=calls, bufs=bufs: step_ns(lib, calls, bufs, 8)
        cases[f"delta {delta:.6g}, alone   "] = lambda lib, calls=calls, bufs=bufs: step_ns(lib, calls, bufs, 1)
        if delta == 2.0:
            # The Monte Carlo's runs keep the position and the motor force only.
            lean = [np.empty((native.many_rows(False, False, LEAN), n)) for _ in calls]
            cases["delta 2, 4 a call, x u"] = lambda lib, calls=calls, bufs=lean: step_ns(lib, calls, bufs, 4, LEAN)
            cases["delta 2, 8 a call, x u"] = lambda lib, calls=calls, bufs=lean: step_ns(lib, calls, bufs, 8, LEAN)
            cases["delta 2, alone, x u   "] = lambda lib, calls=calls, bufs=lean: step_ns(lib, calls, bufs, 1, LEAN)
    cases["driven GMS (fits)   "] = driven_ns
    times: dict[tuple[str, str], list[float]] = {(c, name): [] for c in cases for name in libs}
    for _ in range(args.repeat):
        for case, fn in cases.items():
            for name, lib in libs.items():
                times[case, name].append(fn(lib))
    wide = int(libs["this"].cdll.ident_wide_lanes()) if hasattr(libs["this"].cdll, "ident_wide_lanes") else 0
    print(f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}; vector lanes: "
          f"{libs['this'].vector_lanes()} (wide: {wide}); GMS N=4, SMC; CPU ns per axis-step, best / median of "
          f"{args.repeat}")
    for case in cases:
        row = "  ".join(f"{name} {min(times[case, name]):6.2f} / {statistics.median(times[case, name]):6.2f}"
                        for name in libs)
        ratio = ""
        if "other" in libs:
            ratio = (f"  other/this x{min(times[case, 'other']) / min(times[case, 'this']):.2f} best, "
                     f"x{statistics.median(times[case, 'other']) / statistics.median(times[case, 'this']):.2f} median")
        print(f"  {case}: {row}{ratio}")


if __name__ == "__main__":
    main()
