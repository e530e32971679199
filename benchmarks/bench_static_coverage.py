"""Benchmark: do the plateau fit's standard errors cover the truth on few, short or cogged plateaus?

Run ``PYTHONPATH=TREE python benchmarks/bench_static_coverage.py [--seeds N] [--case NAME]``
from the repository root. For each case and seed ``0 .. N-1`` (default 12) it simulates a
record of the realistic axis (:mod:`ident.data.realistic`), fits it with ``fit_static`` and
prints, per parameter, how many seeds have the truth within 3 standard errors and the
largest ``|error| / stderr`` (seeds whose parameter has no standard error, e.g. held at a
bound, are counted apart). Progress goes to stderr.

The plans are made by :func:`ident.data.plan.make_plan` (what ``ident plan constant-velocity``
writes), written to a temporary folder and read back with :func:`ident.data.plan.read_plan`;
the axis runs along their velocity with :func:`ident.data.realistic.realistic_run`.

Cases (``--case``; default all, in this order):

``s6``, ``s6-no-cogging-drift``
    ``--speeds 6`` (12 plateaus for the 10 parameters of a direction-dependent map), with every
    artifact or without cogging and drift; ``asymmetric=True, position_force="auto"``.
``short``, ``short-no-cogging``
    ``--hold-time 0.5 --min-hold-time 0.3`` (27 plateaus of 0.5 s), every artifact or no cogging.
``s4-cv``
    ``--speeds 4 --hold-time 0.6 --min-hold-time 0.3`` (8 plateaus), ``model="coulomb-viscous"``.
``realistic``
    ``realistic_record("constant-velocity", seed=S)``, every artifact.
``realistic-sym-noise``
    The same record with force noise only, fitted with the symmetric map (its truth: the mean
    of the two directions).

Time (2 shared cores, ``OPENBLAS_NUM_THREADS=1``, 12 seeds): 3-20 s per case (``s4-cv`` 3 s,
``s6`` 9 s, ``realistic`` 20 s); all seven cases 75 s wall.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ident.data.dataset import Dataset
from ident.data.plan import make_plan, read_plan
from ident.data.realistic import ARTIFACTS, RealisticAxis, realistic_record, realistic_run
from ident.errors import FitError, InputError
from ident.fitting.static import fit_static

ASYMMETRIC = {"asymmetric": True, "position_force": "auto"}


@dataclass(frozen=True)
class Case:
    """One row of the table: where the record comes from and how it is fitted."""

    plan: dict[str, Any] | None  # ``constant-velocity`` plan settings; None: the realistic record
    switched_off: tuple[str, ...]  # artifacts of :data:`ARTIFACTS` switched off
    fit: dict[str, Any]  # keywords of ``fit_static``


CASES: dict[str, Case] = {
    "s6": Case({"speeds": 6}, (), ASYMMETRIC),
    "s6-no-cogging-drift": Case({"speeds": 6}, ("cogging", "drift"), ASYMMETRIC),
    "short": Case({"hold_time": 0.5, "min_hold_time": 0.3}, (), ASYMMETRIC),
    "short-no-cogging": Case({"hold_time": 0.5, "min_hold_time": 0.3}, ("cogging",), ASYMMETRIC),
    "s4-cv": Case({"speeds": 4, "hold_time": 0.6, "min_hold_time": 0.3}, (),
                  {**ASYMMETRIC, "model": "coulomb-viscous"}),
    "realistic": Case(None, (), ASYMMETRIC),
    "realistic-sym-noise": Case(None, tuple(a for a in ARTIFACTS if a != "noise"), {"position_force": "auto"}),
}


def plan_velocity(settings: dict[str, Any], folder: Path) -> np.ndarray:
    """The velocity reference [m/s] of a constant-velocity plan, through its plan file."""
    path = folder / "plan.csv"
    path.write_text(make_plan("constant-velocity", **settings).csv_text())
    return read_plan(path).velocity


def truth_of(axis: RealisticAxis, name: str) -> float | None:
    """The true value of a fitted parameter; a symmetric one is the mean of the two directions."""
    if name == "offset":
        return 0.0
    if name.endswith(("_pos", "_neg")):
        return float(getattr(axis, name))
    if hasattr(axis, name + "_pos"):
        return 0.5 * (getattr(axis, name + "_pos") + getattr(axis, name + "_neg"))
    return None


def run(name: str, seeds: int, folder: Path) -> dict[str, list[float]]:
    """Fit every seed of one case; ``|error| / stderr`` per parameter (nan: no standard error)."""
    case = CASES[name]
    axis = RealisticAxis().without(*case.switched_off)
    record: Callable[[int], Dataset]
    if case.plan is None:
        def record(seed: int) -> Dataset:
            return realistic_record("constant-velocity", axis, seed).dataset
    else:
        velocity = plan_velocity(case.plan, folder)

        def record(seed: int) -> Dataset:
            return realistic_run(axis, velocity, seed=seed, name="constant-velocity").dataset
    z: dict[str, list[float]] = {}
    for seed in range(seeds):
        try:
            result = fit_static(record(seed), compare=False, **case.fit)
        except (InputError, FitError) as exc:
            print(f"  {name} seed {seed}: fit failed: {exc}", file=sys.stderr)
            continue
        for p in result.parameters:
            true = truth_of(axis, p.name)
            if true is not None:
                z.setdefault(p.name, []).append(abs(p.value - true) / p.stderr if p.stderr else np.nan)
        print(f"  {name} seed {seed}: {len(result.plateaus)} plateaus, {len(result.summary.warnings)} warnings",
              file=sys.stderr, flush=True)
    return z


def main(argv: list[str] | None = None) -> int:
    """Run the cases and print the table's cells."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=12, help="seeds 0 .. N-1 per case (default 12)")
    parser.add_argument("--case", choices=list(CASES), help="one case (default: all)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be at least 1, got {args.seeds}")
    names = [args.case] if args.case else list(CASES)
    with tempfile.TemporaryDirectory() as folder:
        for name in names:
            start = time.perf_counter()
            z = run(name, args.seeds, Path(folder))
            print(f"{name} ({args.seeds} seeds, {time.perf_counter() - start:.0f} s): "
                  "seeds within 3 SE (largest |err|/SE)")
            for parameter, values in z.items():
                a = np.array(values)
                ok = np.isfinite(a)
                worst = f"{np.max(a[ok]):.2g}" if ok.any() else "-"
                held = f", {np.sum(~ok)} without SE" if (~ok).any() else ""
                print(f"  {parameter:<12} {np.sum(a[ok] <= 3)}/{len(a)} ({worst}){held}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
