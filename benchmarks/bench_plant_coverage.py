"""Benchmark: do the plant fit's standard errors cover the truth over seeds?

Run ``PYTHONPATH=TREE python benchmarks/bench_plant_coverage.py [CASE ...] [--json FILE]``
from the repository root. For each record kind and seed it runs ``fit_plant`` (no static
map: the apparent damping is compared with the truth's ``damping + F_ss'(v0)``) and prints
one line per kind: how many masses and apparent dampings lie within 3 standard errors of
the truth, the largest ``|error| / stderr``, the range of the errors and of the standard
errors. ``--json FILE`` writes every seed's estimates, standard errors and (from trees that
have it) the ``uncertainty`` budget.

Kinds (``CASE``; default all):

``project``
    ``generate_frf(seed)``, seeds 0-9: the project's multisine on a constant-velocity move.
``from-rest``
    The record of the ``fit_plant`` docstring, seeds 1-8: 10 kg, 10 N s/m, 18 N friction,
    a 20 +/- 5 N white force from rest (the axis accelerates to 0.2 m/s through the record),
    stepped with the damping on the velocity at the start of each sample; fitted with
    ``integration_allowance`` (where the tree has it), as that record asks.
``from-rest-plain``
    The same record fitted without the allowance.
``steady``
    The same as ``from-rest``, started at its steady speed 0.2 m/s (no start-up).
``exact``, ``exact-steady``
    The same two, stepped by the exact zero-order-hold discretisation (the fit's own model).
``realistic-clean``, ``realistic-current``, ``realistic-delay``, ``realistic-drift``,
``realistic-noise``, ``realistic-no-cogging``, ``realistic``
    ``realistic_record("frf", axis, seed)``, seeds 0-7, with no artifact, one artifact
    (the 600 Hz current loop, the one-sample position delay, the drift, force noise with
    encoder quantisation), every artifact but cogging, or all of them.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ident.data.dataset import Dataset
from ident.errors import FitError, InputError
from ident.fitting.plant import fit_plant

Record = tuple[Dataset, float, float]  # record, true mass [kg], true apparent damping [N s/m]


def from_rest(seed: int, v0: float = 0.0, exact: bool = False) -> Record:
    """The ``fit_plant`` docstring's record (``exact``: stepped by the zero-order hold)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 20.0, 1e-3)
    u = 20.0 + 5.0 * rng.normal(0, 1, t.size)
    m, c, T = 10.0, 10.0, 1e-3
    a = c / m
    e = np.exp(-a * T)
    phi = (1 - e) / a
    x = np.zeros_like(t)
    v = v0
    for k in range(len(t) - 1):
        if exact:
            F = u[k] - 18.0
            x[k + 1] = x[k] + phi * v + (T - phi) / (a * m) * F
            v = e * v + phi / m * F
        else:
            acc = (u[k] - c * v - 18.0) / m
            x[k + 1] = x[k] + T * v + 0.5 * T**2 * acc
            v += T * acc
    return Dataset(time=t, position=x, force=u), m, c


def project(seed: int) -> Record:
    """The project's FRF record of ``seed`` (``generate_frf``), its true mass and apparent damping."""
    from ident.data.generators import generate_frf

    exp = generate_frf(seed=seed)
    return exp.dataset, exp.truth["parameters"]["mass"]["value"], exp.truth["generator"]["effective_damping"]


def realistic(seed: int, keep: tuple[str, ...] | None) -> Record:
    """A realistic-axis FRF record with only the artifacts in ``keep`` (None: all)."""
    from ident.data.realistic import ARTIFACTS, RealisticAxis, realistic_record
    from ident.modelfile import model_from_dict

    axis = RealisticAxis()
    if keep is not None:
        axis = axis.without(*[a for a in ARTIFACTS if a not in keep])
    exp = realistic_record("frf", axis, seed=seed)
    static: Any = model_from_dict(exp.truth).model
    v0, dv = exp.truth["generator"]["velocity"], 1e-7
    return exp.dataset, axis.mass, float((static.force(v0 + dv) - static.force(v0 - dv)) / (2 * dv))


NO_COGGING = ("asymmetry", "spread", "current-loop", "delay", "quantisation", "noise", "drift")
CASES: dict[str, tuple[Callable[[int], Record], range]] = {
    "project": (project, range(10)),
    "from-rest": (from_rest, range(1, 9)),
    "from-rest-plain": (from_rest, range(1, 9)),
    "steady": (lambda s: from_rest(s, 0.2), range(1, 9)),
    "exact": (lambda s: from_rest(s, exact=True), range(1, 9)),
    "exact-steady": (lambda s: from_rest(s, 0.2, exact=True), range(1, 9)),
    "realistic-clean": (lambda s: realistic(s, ()), range(8)),
    "realistic-current": (lambda s: realistic(s, ("current-loop",)), range(8)),
    "realistic-delay": (lambda s: realistic(s, ("delay",)), range(8)),
    "realistic-drift": (lambda s: realistic(s, ("drift",)), range(8)),
    "realistic-noise": (lambda s: realistic(s, ("noise", "quantisation")), range(8)),
    "realistic-no-cogging": (lambda s: realistic(s, NO_COGGING), range(8)),
    "realistic": (lambda s: realistic(s, None), range(8)),
}
STEPPED = ("from-rest", "steady")
"""Kinds whose simulator steps the damping within a sample: fitted with ``integration_allowance``."""


def run(name: str) -> list[dict[str, Any]]:
    """Fit every seed of one kind; print its line; the per-seed rows."""
    make, seeds = CASES[name]
    rows: list[dict[str, Any]] = []
    refused: list[str] = []
    for seed in seeds:
        data, mass, damping = make(seed)
        allowance = name in STEPPED and "integration_allowance" in inspect.signature(fit_plant).parameters
        try:
            res = fit_plant(data, **({"integration_allowance": True} if allowance else {}))
        except (FitError, InputError) as exc:
            refused.append(f"seed {seed}: {str(exc)[:90]}")
            continue
        m, c = res.parameters[0], res.apparent_damping
        budget = getattr(res, "uncertainty", None)
        rows.append({"seed": seed, "mass": m.value, "mass_se": m.stderr, "mass_truth": mass,
                     "damping": c.value, "damping_se": c.stderr, "damping_truth": damping,
                     "uncertainty": budget.to_dict() if budget is not None else None})
    if rows:
        def z(r: dict[str, Any], p: str) -> float:
            se = r[p + "_se"]
            return abs(r[p] - r[p + "_truth"]) / se if se else float("inf")

        parts = []
        for p in ("mass", "damping"):
            zs = [z(r, p) for r in rows]
            err = [r[p] - r[p + "_truth"] for r in rows]
            se = [r[p + "_se"] or float("nan") for r in rows]
            parts.append(f"{p} in 3 SE {sum(v < 3 for v in zs)}/{len(rows)}, max |err|/SE {max(zs):.2g}, "
                         f"err {min(err):+.2g}..{max(err):+.2g}, SE {min(se):.2g}-{max(se):.2g}")
        print(f"{name:21s} " + " | ".join(parts), flush=True)
    for line in refused:
        print(f"{name:21s} refused: {line}", flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("cases", nargs="*", metavar="CASE", help=f"record kinds [{', '.join(CASES)}]")
    p.add_argument("--json", metavar="FILE", help="write every seed's results to FILE")
    args = p.parse_args(argv)
    unknown = [c for c in args.cases if c not in CASES]
    if unknown:
        print(f"unknown case(s) {', '.join(unknown)}; choose from {', '.join(CASES)}", file=sys.stderr)
        return 2
    import ident

    print(f"tree {os.path.dirname(ident.__file__)}, load {os.getloadavg()[0]:.2f}")
    t0 = time.process_time()
    out = {name: run(name) for name in args.cases or CASES}
    print(f"{time.process_time() - t0:.1f} s CPU")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
