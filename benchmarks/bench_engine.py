"""Closed-loop simulation speed: one axis, GMS N = 4, controller and plant at 10 kHz.

Run: ``python benchmarks/bench_engine.py [--seconds S] [--repeat R]``. Prints wall seconds
per simulated second for each friction model (best of R runs) and the step rate.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from ident.control.pid import PIDController
from ident.models import GMS, AxisPlant, LuGre, Stribeck
from ident.simulation.engine import simulate_closed_loop


def measure(plant: AxisPlant, seconds: float, repeat: int, sample_time: float = 1e-4, substeps: int = 1) -> float:
    """Best wall time [s] per simulated second of a 30 mm, 0.5 Hz sine reference."""
    pid = PIDController.from_bandwidth(plant.mass, 30.0)
    t = np.arange(0, seconds, sample_time)
    r = 0.03 * np.sin(2 * np.pi * 0.5 * t)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate_closed_loop(plant, pid, r, sample_time, substeps=substeps)
        best = min(best, time.perf_counter() - t0)
    return best / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    for name, friction in (("GMS N=4", GMS()), ("LuGre", LuGre(static=Stribeck())), ("Stribeck (static)", Stribeck())):
        per_s = measure(AxisPlant(friction=friction), args.seconds, args.repeat)
        print(f"{name:18s} plain-Python engine, 10 kHz: {per_s * 1e3:8.2f} ms wall per simulated s "
              f"({1e4 / per_s:,.0f} steps/s)")


if __name__ == "__main__":
    main()
