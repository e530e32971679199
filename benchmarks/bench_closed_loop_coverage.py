"""Benchmark: which candidate the closed-loop fit chooses, and whether its standard errors cover the truth.

Run ``PYTHONPATH=TREE python benchmarks/bench_closed_loop_coverage.py [--seeds N] [--truth NAME]``
from the repository root. The records are built as
``tests/test_replay.py::test_closed_loop_standard_errors_cover_the_truth_under_coloured_noise``
builds them: the EMPS hardware loop (``data/emps/loop_hardware.json``) on the first 6,300
samples of the ``data/emps/DATA_EMPS.mat`` reference, a 95 kg plant with a -3 N offset and the
truth's friction, simulated once with 5 plant steps per sample; each seed ``0 .. N-1``
(default 10) adds AR(1) noise (pole 0.95, 2 N RMS) to the logged force. Every record is
fitted with ``fit_closed_loop`` on all candidates (chosen by BIC); the script prints each
seed's choice and, per chosen candidate and parameter, how many seeds have the truth within
3 standard errors and the largest ``|error| / stderr``. A candidate without an offset
(direction-dependent levels) takes it into its levels: its true ``F_pos`` is ``F + offset``,
its ``F_neg`` is ``F - offset``.

Truths (``--truth``; default all):

``cv``
    Symmetric Coulomb-viscous, F_c 20 N, sigma_2 200 N s/m (the ``symmetric`` candidate itself).
``asymvisc``
    One F_c of 20 N, a direction-dependent viscous coefficient (180 N s/m forward, 220 back).
``gms``
    The GMS of the project's default axis (its elements and C) on a Stribeck map F_c 20 N,
    F_s 25 N, v_s 10 mm/s, delta 2, sigma_2 200 N s/m: no candidate is the truth.

Time (2 shared cores, ``OPENBLAS_NUM_THREADS=1``): about 2 s per seed and truth (10 seeds:
about 20 s per truth, 62 s wall for all three).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.io import loadmat
from scipy.signal import lfilter

from ident.data.loop import LoopRecord, read_loop, simulate_record
from ident.fitting.closed_loop import fit_closed_loop
from ident.models import default_axis
from ident.models.dynamic import GMS
from ident.models.plant import AxisPlant
from ident.models.static import AsymmetricStribeck, CoulombViscous, Stribeck

EMPS = Path(__file__).resolve().parents[1] / "data" / "emps"
SAMPLES = 6300  # the first samples of the DATA_EMPS reference: one reversal
MASS, OFFSET = 95.0, -3.0  # true mass [kg] and force offset [N]
POLE, RMS = 0.95, 2.0  # AR(1) pole of the force noise and its RMS [N]
TRUTHS = ("cv", "asymvisc", "gms")


def friction_of(truth: str) -> CoulombViscous | AsymmetricStribeck | GMS:
    """The true friction model."""
    if truth == "cv":
        return CoulombViscous(20.0, 200.0)
    if truth == "asymvisc":
        return AsymmetricStribeck(Stribeck(20.0, 20.0, 1.0, 1.0, 180.0), Stribeck(20.0, 20.0, 1.0, 1.0, 220.0))
    g = default_axis().friction
    assert isinstance(g, GMS)  # the default axis' friction is a GMS
    return GMS.from_elements(np.asarray(g.k), np.asarray(g.W), g.C, Stribeck(20.0, 25.0, 0.01, 2.0, 200.0))


def true_values(truth: str) -> dict[str, float]:
    """True values of every candidate's parameters (a symmetric one: the mean of both directions)."""
    values = {"mass": MASS, "offset": OFFSET, "F_c": 20.0, "F_c_pos": 20.0, "F_c_neg": 20.0}
    sigma_pos, sigma_neg = (180.0, 220.0) if truth == "asymvisc" else (200.0, 200.0)
    values.update(sigma_2=0.5 * (sigma_pos + sigma_neg), sigma_2_pos=sigma_pos, sigma_2_neg=sigma_neg)
    f_s = 25.0 if truth == "gms" else 20.0
    values.update(F_s_pos=f_s, F_s_neg=f_s)
    return values


def run(truth: str, seeds: int, folder: Path) -> dict[tuple[str, str], list[float]]:
    """Fit every seed of one truth; ``|error| / stderr`` per (chosen candidate, parameter)."""
    mat = loadmat(EMPS / "DATA_EMPS.mat")
    t, qg = mat["t"].ravel()[:SAMPLES], mat["qg"].ravel()[:SAMPLES]
    doc = json.loads((EMPS / "loop_hardware.json").read_text())
    doc["sample_grid"] = {"step_of_samples": [0, SAMPLES - 1]}
    loop = folder / "loop.json"
    loop.write_text(json.dumps(doc))
    spec = read_loop(loop)
    zeros = np.zeros(SAMPLES)
    rec = LoopRecord(t=t, reference=qg, position=np.full(SAMPLES, qg[0]), command=zeros,
                     sample_time=(t[-1] - t[0]) / (SAMPLES - 1), disturbance=zeros, disturbance_held=zeros,
                     source="synthetic")
    plant = AxisPlant(mass=MASS, damping=0.0, friction=friction_of(truth), force_limit=math.inf)
    sim = simulate_record(rec, spec, plant, OFFSET, 5)
    z: dict[tuple[str, str], list[float]] = {}
    chosen = []
    for seed in range(seeds):
        e = np.random.default_rng(seed).normal(size=SAMPLES) * RMS * math.sqrt(1 - POLE**2)
        noise = lfilter([1.0], [1.0, -POLE], e)
        path = folder / f"record_{seed}.csv"
        np.savetxt(path, np.c_[t, qg, sim.position, sim.command + noise / spec.drive_gain], delimiter=",",
                   header="t,qg,qm,vir", comments="")
        best = fit_closed_loop(path, loop).best
        chosen.append(best.name)
        values = true_values(truth)
        if "offset" not in best.values:
            for level in ("F_c", "F_s"):
                values[level + "_pos"] += OFFSET
                values[level + "_neg"] -= OFFSET
        for name, value in best.values.items():
            se = best.stderr.get(name)
            if name in values:
                z.setdefault((best.name, name), []).append(abs(value - values[name]) / se if se else math.nan)
        print(f"  {truth} seed {seed}: {best.name}", file=sys.stderr, flush=True)
    counts = {c: chosen.count(c) for c in dict.fromkeys(chosen)}
    print(f"{truth} ({seeds} seeds): chosen " + ", ".join(f"{c} {n}/{seeds}" for c, n in counts.items()))
    return z


def main(argv: list[str] | None = None) -> int:
    """Run the truths and print the choices and coverage."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0 .. N-1 per truth (default 10)")
    parser.add_argument("--truth", choices=TRUTHS, help="one truth (default: all)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be at least 1, got {args.seeds}")
    with tempfile.TemporaryDirectory() as folder:
        for truth in [args.truth] if args.truth else TRUTHS:
            start = time.perf_counter()
            z = run(truth, args.seeds, Path(folder))
            print(f"  seeds within 3 SE (largest |err|/SE), {time.perf_counter() - start:.0f} s:")
            for (candidate, name), values in z.items():
                a = np.array(values)
                ok = np.isfinite(a)
                worst = f"{np.max(a[ok]):.2g}" if ok.any() else "-"
                held = f", {np.sum(~ok)} without SE" if (~ok).any() else ""
                print(f"  {candidate:<20} {name:<12} {np.sum(a[ok] <= 3)}/{len(a)} ({worst}){held}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
