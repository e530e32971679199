"""GMS identification study: recovery over seeds, held-out NRMSE, comparison, timing, tribometer.

Run: ``python benchmarks/bench_fit_gms.py [--seeds 5] [--skip-seeds] [--skip-timing] [--skip-tribometer]
[--tribometer FILE]``.

1. Five seeds (force noise 0.05 N, encoder 5 nm) of the default pre-sliding record
   (``generate_presliding(seed)``: nested reversals 30..3 um at 0.1 Hz, two 1 mm cycles).
   The static model comes from ``fit_static`` on ``generate_constant_velocity(seed)``
   (the plateaus route), the mass is the true 20 kg. For the knots stage and the refined
   model: RMS error of the virgin curve rebuilt from the elements against the true one
   over u = 0..30 um in % of F_s, sum W, each k_i and W_i and C against the truth (N = 4),
   and the friction NRMSE on a held-out record with other nested reversals
   (``generate_presliding(100 + seed, amplitudes=(25, 15, 8, 4, 2) um, frequency=0.2,
   gross_amplitude=0)``). Then the comparison table GMS / LuGre / Dahl / static on the
   held-out record (seed 0), and the element count chosen by ``auto``.
2. Time of ``fit_gms`` (refinement on, comparison off) for N = 4 and N = 10 on the
   default record, wall and CPU, with its threads and in one thread (``max_workers=1``).
3. The tribometer record (default data/tribometer/test_data_2.txt, or ``--tribometer FILE``):
   GMS, LuGre, Dahl, static, fitted on the first half of the loaded part and validated on
   the second half. Its static map is ``fit_static`` on the first half: a single-speed
   record cannot separate Coulomb from viscous friction, so fit-static gives the friction
   level F_c with sigma_2 held at 0 (and says so).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ident.data.generators import generate_constant_velocity, generate_presliding
from ident.fitting.gms import fit_gms, measured_friction
from ident.models import GMS, Stribeck

HELD_OUT = dict(amplitudes=(25e-6, 15e-6, 8e-6, 4e-6, 2e-6), frequency=0.2, gross_amplitude=0.0)
U_EVAL = np.linspace(0.0, 30e-6, 601)


def static_of(seed: int) -> Stribeck:
    """Static map fitted on the constant-velocity record of the same seed."""
    from ident.fitting.static import fit_static

    return fit_static(generate_constant_velocity(seed=seed).dataset).model


def metrics(model: GMS, true: GMS) -> dict[str, object]:
    """Virgin-curve RMS [% F_s], sum W error [%], element and C errors [%]."""
    F_s = true.static.F_s
    out: dict[str, object] = {
        "vc_rms_pct": 100 * float(np.sqrt(np.mean((model.virgin_curve(U_EVAL) - true.virgin_curve(U_EVAL)) ** 2)))
        / F_s,
        "sumW_pct": 100 * (sum(model.W) / sum(true.W) - 1),
        "C_pct": 100 * (model.C / true.C - 1),
    }
    if model.n_elements == true.n_elements:
        out["k_pct"] = [100 * (a / b - 1) for a, b in zip(model.k, true.k)]
        out["W_pct"] = [100 * (a / b - 1) for a, b in zip(model.W, true.W)]
    return out


def fmt(values: object) -> str:
    if isinstance(values, list):
        return "[" + ", ".join(f"{v:+.2f}" for v in values) + "]"
    return f"{values:+.3f}"


def seed_study(n_seeds: int) -> None:
    true = GMS()
    rows = []
    for seed in range(n_seeds):
        t0 = time.perf_counter()
        static = static_of(seed)
        rec = measured_friction(generate_presliding(seed=seed).dataset, mass=20.0)
        held = measured_friction(generate_presliding(seed=100 + seed, **HELD_OUT).dataset, mass=20.0)
        fit = fit_gms(rec, static, elements=4, held_out=[("held-out", held)], compare=(seed == 0))
        row = {"seed": seed, "F_s_static": static.F_s, "time_s": time.perf_counter() - t0}
        for stage, m in (("knots", fit.knots_model), ("refined", fit.model)):
            row[stage] = metrics(m, true)
            row[stage]["heldout_nrmse_pct"] = 100 * fit.validations[stage][1].nrmse
            row[stage]["fit_nrmse_pct"] = 100 * fit.validations[stage][0].nrmse
        rows.append(row)
        print(f"seed {seed}: F_s (static fit) {static.F_s:.4f} N, {row['time_s']:.1f} s", flush=True)
        for stage in ("knots", "refined"):
            r = row[stage]
            print(f"  {stage:<8} virgin RMS {r['vc_rms_pct']:.4f} % F_s | sum W {fmt(r['sumW_pct'])} % | "
                  f"k {fmt(r['k_pct'])} % | W {fmt(r['W_pct'])} % | C {fmt(r['C_pct'])} % | NRMSE fit "
                  f"{r['fit_nrmse_pct']:.3f} % held-out {r['heldout_nrmse_pct']:.3f} %", flush=True)
        if seed == 0:
            print(fit.comparison.report(), flush=True)
    print("\nsummary over seeds (max |error|):")
    for stage in ("knots", "refined"):
        vc = max(r[stage]["vc_rms_pct"] for r in rows)
        sw = max(abs(r[stage]["sumW_pct"]) for r in rows)
        k = max(max(abs(v) for v in r[stage]["k_pct"]) for r in rows)
        w = max(max(abs(v) for v in r[stage]["W_pct"]) for r in rows)
        c = max(abs(r[stage]["C_pct"]) for r in rows)
        h = max(r[stage]["heldout_nrmse_pct"] for r in rows)
        print(f"  {stage:<8} virgin RMS <= {vc:.4f} % F_s, |sum W| <= {sw:.3f} %, |k_i| <= {k:.2f} %, "
              f"|W_i| <= {w:.2f} %, |C| <= {c:.1f} %, held-out NRMSE <= {h:.3f} %")
    # Free sum W (knots fit without the F_s constraint): what the pre-sliding data say alone.
    rec = measured_friction(generate_presliding(seed=0).dataset, mass=20.0)
    free = fit_gms(rec, static_of(0), elements=4, compare=False, fit_sum_W=True)
    print(f"  seed 0 with sum W free in the refinement: sum W {sum(free.model.W):.4f} N "
          f"({100 * (sum(free.model.W) / 25.0 - 1):+.3f} %)")
    auto = fit_gms(rec, static_of(0), elements="auto", compare=False, refine=False)
    print(f"  elements=auto on seed 0: N = {auto.knots.n_elements} ({auto.selection.rule})")


def timing() -> None:
    rec = measured_friction(generate_presliding(seed=0).dataset, mass=20.0)
    static = static_of(0)
    for n in (4, 10):
        for workers, label in ((None, "threads"), (1, "one thread")):
            w0, c0 = time.perf_counter(), time.process_time()
            fit = fit_gms(rec, static, elements=n, compare=False, max_workers=workers)
            print(f"fit_gms N = {n:>2} ({label}): {time.perf_counter() - w0:.1f} s wall, "
                  f"{time.process_time() - c0:.1f} s CPU ({rec.n_samples} samples; refined fit NRMSE "
                  f"{100 * fit.validations['refined'][0].nrmse:.3f} %)", flush=True)


def tribometer(path: Path) -> None:
    from ident.data.loaders import load_tribometer
    from ident.fitting.static import fit_static

    d = load_tribometer(path)
    mid = 0.5 * (d.time[0] + d.time[-1])
    first, second = d.window(d.time[0], mid), d.window(mid, d.time[-1])
    w0 = time.perf_counter()
    static_fit = fit_static(first)  # one sliding speed: F_c = the level there, sigma_2 held at 0
    rec = measured_friction(first, mass=0.0)
    held = measured_friction(second, mass=0.0)
    fit = fit_gms(rec, static_fit.model, elements="auto", held_out=[("second half", held)])
    print(f"tribometer: fit on {first.time[0]:.1f}..{mid:.1f} s, validated on {mid:.1f}..{d.time[-1]:.1f} s "
          f"({time.perf_counter() - w0:.1f} s)")
    print(static_fit.report())
    print(fit.report())
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--skip-seeds", action="store_true")
    p.add_argument("--skip-timing", action="store_true")
    p.add_argument("--skip-tribometer", action="store_true")
    p.add_argument("--tribometer", default=None)
    args = p.parse_args(argv)
    if not args.skip_seeds:
        seed_study(args.seeds)
    if not args.skip_timing:
        timing()
    if not args.skip_tribometer:
        here = Path(__file__).resolve().parent.parent
        path = Path(args.tribometer) if args.tribometer else here / "data" / "tribometer" / "test_data_2.txt"
        if not path.exists():
            print("tribometer record not found; skipped", file=sys.stderr)
        else:
            tribometer(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
