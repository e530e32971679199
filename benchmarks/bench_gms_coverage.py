"""Benchmark: do the GMS fit's standard errors cover the truth over seeds?

Run ``PYTHONPATH=TREE python benchmarks/bench_gms_coverage.py [CASE ...] [--seeds 0-9] [--json FILE]``
from the repository root. For each case and seed it fits the GMS of the project's default
axis (the model is the truth there: 4 elements, C = 2000 N/s) to
``generate_presliding(seed)`` with ``elements=4`` and prints, per parameter, how many
estimates lie within 3 standard errors of the truth and the largest ``|error| / stderr``;
``--json FILE`` writes every seed's values, standard errors and errors.

Cases (``CASE``; default both):

``true-static``
    The record's true static map and mass: the GMS fit alone.
``demo``
    What ``ident demo --seed S`` does: the static map fitted to ``generate("constant-velocity", S)``,
    the mass to ``generate("frf", S)`` (``fit_plant``), then the GMS fit with them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from ident.data.generators import generate, generate_presliding
from ident.fitting.gms import fit_gms, measured_friction
from ident.models.plant import default_axis

CASES = ("true-static", "demo")


def _seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def fitted_static_and_mass(seed: int) -> tuple[Any, float, float, Any]:
    """The demo's static map, mass and offset for ``seed`` (fit-static, then fit-plant), and the
    map's covariance (None from a tree without ``static_covariance``)."""
    from ident.fitting.plant import fit_plant
    from ident.fitting.static import fit_static
    from ident.modelfile import model_from_dict

    static_doc = fit_static(generate("constant-velocity", seed=seed).dataset, model="stribeck").to_dict()
    static = model_from_dict(static_doc, "static fit").model
    plant = model_from_dict(fit_plant(generate("frf", seed=seed).dataset, static=static).to_dict(), "plant fit")
    offset = float(model_from_dict(static_doc).plant_value("offset") or 0.0)
    try:
        from ident.fitting.gms.result import static_covariance
    except ImportError:
        return static, float(plant.plant_value("mass")), offset, None
    return static, float(plant.plant_value("mass")), offset, static_covariance(static_doc)


def run(case: str, seed: int) -> dict[str, Any]:
    """One fit: values, standard errors and errors against the truth of every element parameter and C."""
    truth = default_axis()
    exp = generate_presliding(seed=seed)
    extra = {}
    if case == "true-static":
        static, mass, offset = truth.friction.static, truth.mass, 0.0
    else:
        static, mass, offset, cov = fitted_static_and_mass(seed)
        if cov is not None:
            extra["static_covariance"] = cov
    t0 = time.process_time()
    fit = fit_gms(measured_friction(exp.dataset, mass, offset), static, elements=4, compare=False, max_workers=1,
                  **extra)
    seconds = time.process_time() - t0
    g = truth.friction
    true = {**{f"k_{i + 1}": k for i, k in enumerate(g.k)}, **{f"W_{i + 1}": w for i, w in enumerate(g.W)},
            **{f"alpha_{i + 1}": a for i, a in enumerate(g.alpha)}, "C": g.C}
    out: dict[str, Any] = {"seed": seed, "case": case, "cpu_s": seconds, "parameters": {}}
    for p in fit.parameters():
        if p.name in true and p.stderr:
            out["parameters"][p.name] = {"value": p.value, "stderr": p.stderr, "truth": true[p.name],
                                         "z": (p.value - true[p.name]) / p.stderr}
    r = fit.refinement
    out["timing"] = getattr(r, "timing", None)
    out["timing_stderr"] = getattr(r, "timing_stderr", None)
    return out


def summary(rows: list[dict[str, Any]]) -> str:
    """Per parameter: within 3 SE (count) and the largest |error| / SE."""
    names = list(rows[0]["parameters"])
    lines = []
    for name in names:
        z = np.array([r["parameters"][name]["z"] for r in rows if name in r["parameters"]])
        rel = np.array([r["parameters"][name]["stderr"] / r["parameters"][name]["truth"] for r in rows
                        if name in r["parameters"]])
        lines.append(f"  {name:<8} within 3 SE {int(np.sum(np.abs(z) <= 3))}/{len(z)}, max |err|/SE "
                     f"{np.max(np.abs(z)):.2g}, mean err/SE {np.mean(z):+.2g}, SE {100 * rel.min():.2g}-"
                     f"{100 * rel.max():.2g} %")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", metavar="CASE", help=f"{', '.join(CASES)} [all]")
    ap.add_argument("--seeds", default="0-9", help="seeds: 0-9 or 0,3,5 [0-9]")
    ap.add_argument("--json", default=None, metavar="FILE")
    args = ap.parse_args(argv)
    if not set(args.cases) <= set(CASES):
        ap.error(f"CASE must be one of {', '.join(CASES)}")
    args.cases = args.cases or list(CASES)
    every = []
    for case in args.cases:
        rows = []
        for seed in _seeds(args.seeds):
            rows.append(run(case, seed))
            print(f"{case} seed {seed}: {rows[-1]['cpu_s']:.1f} s CPU", file=sys.stderr, flush=True)
        print(f"{case} (seeds {args.seeds}):\n{summary(rows)}", flush=True)
        every += rows
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(every, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
