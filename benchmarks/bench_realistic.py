"""Benchmark: static fits on records of the realistic axis, and what each artifact costs.

Run ``python benchmarks/bench_realistic.py [--seeds N] [--gms]`` from the repository root.
For the realistic linear-motor axis (:mod:`ident.data.realistic`: direction-dependent
Stribeck map, 160-element distributed Maxwell-slip, cogging 2.4 N at 24 mm + 0.9 N at
12 mm, 600 Hz current loop, position logged one sample late, 10 nm encoder, 0.1 N force
noise, 0.1 N drift), and then with each artifact switched off in turn, it generates the
constant-velocity record for seeds 0..N-1, fits the direction-dependent Stribeck map
(``fit_static(..., asymmetric=True, position_force="auto")``, the plateau route; ``--position-force
none`` fits the map alone) and prints, per parameter:

* the truth, the mean estimate, the mean relative error and its spread over seeds [%],
* the mean standard error [%] and the largest ``|error| / stderr`` over seeds,

then one summary line per variant: the worst F_c, F_s error [%], the worst sigma_2 error
[%], the fraction of estimates within 3 standard errors, and whether the targets are met
(F_c, F_s within 1 %, sigma_2 within 5 %, every error within 3 standard errors). A
symmetric fit of each record gives the direction test's verdict (``differs``).

With ``--gms`` it also fits the GMS (``fit_gms``, ``--elements`` elements [4], no LuGre/Dahl
comparison, ``--delay``/``--lag`` as ``fit-gms``) on the realistic pre-sliding record of seed 0
with that variant's static fit and the true mass, and reports the held-out NRMSE (the
presliding-heldout record) twice: against the measured friction ``F - m a - g(x)`` (what
``fit-gms`` prints; it holds the record's noise, drift and drive artifacts) and against the
record's true ``friction`` column (what ``ident predict`` compares with: the model's own
error), with the measured friction's own NRMSE against the truth beside them, and the score
of the true model (the generator's 160 elements as a GMS with a fast attraction, driven by
the same logged position) in both columns: the floor of each figure. With a delay found
(``--delay auto``) the truth is compared at the instants the logged position was taken (the
measured friction is shifted alike by the drive correction). ``--gms-seeds N`` fits seeds
0..N-1 and the table shows the worst. About 30 s of CPU a variant and seed at 4 elements,
2-3 min at 14 elements with ``--delay auto`` (three fits).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

SIDE = ("F_c", "F_s", "v_s", "delta", "sigma_2")


def static_row(axis, seeds, position_force="auto"):  # -> (per-parameter stats, fits)
    from ident.data.realistic import realistic_record
    from ident.fitting.static import fit_static

    err, se, z, fits, verdicts, plateaus = {}, {}, {}, [], [], []
    for seed in seeds:
        exp = realistic_record("constant-velocity", axis, seed)
        res = fit_static(exp.dataset, asymmetric=True, compare=False, position_force=position_force)
        sym = fit_static(exp.dataset, model="coulomb-viscous", compare=False, position_force=position_force)
        verdicts.append(bool(sym.direction_test is not None and sym.direction_test.differs))
        plateaus.append(len(res.plateaus))
        fits.append(res)
        for name in SIDE:
            for suffix in ("_pos", "_neg"):
                key = name + suffix
                true = getattr(axis, key)
                est = res[key]
                err.setdefault(key, []).append(100 * (est.value / true - 1.0))
                s = est.stderr if est.stderr is not None else np.nan
                se.setdefault(key, []).append(100 * s / abs(true))
                z.setdefault(key, []).append((est.value - true) / s if s else np.nan)
    return err, se, z, fits, verdicts, plateaus


def print_table(label, axis, err, se, z, verdicts, plateaus) -> dict[str, float]:
    print(f"\n### {label}  (plateaus found {min(plateaus)}..{max(plateaus)} of 28; direction test: "
          f"{sum(verdicts)}/{len(verdicts)} records say the directions differ)")
    print(f"{'parameter':<12} {'truth':>10} {'mean est':>10} {'err %':>8} {'sd err %':>9} {'stderr %':>9} "
          f"{'max|err/se|':>11}")
    for key in err:
        e, s, zz = np.array(err[key]), np.array(se[key]), np.abs(np.array(z[key]))
        true = getattr(axis, key)
        est = true * (1 + np.mean(e) / 100)
        print(f"{key:<12} {true:>10.4g} {est:>10.4g} {np.mean(e):>+8.3f} {np.std(e):>9.3f} {np.nanmean(s):>9.3f} "
              f"{np.nanmax(zz):>11.2f}")
    main_keys = [k + s for k in ("F_c", "F_s", "sigma_2") for s in ("_pos", "_neg")]
    levels = max(np.max(np.abs(err[k])) for k in main_keys[:4])
    viscous = max(np.max(np.abs(err[k])) for k in main_keys[4:])
    all_z = np.abs(np.concatenate([np.array(z[k]) for k in main_keys]))
    within = float(np.mean(all_z <= 3.0))
    met = levels < 1.0 and viscous < 5.0 and within == 1.0
    print(f"summary: worst F_c/F_s error {levels:.2f} %, worst sigma_2 error {viscous:.2f} %, "
          f"{100 * within:.0f} % of F_c/F_s/sigma_2 estimates within 3 stderr (largest |error| / stderr "
          f"{np.nanmax(all_z):.2f}); targets {'met' if met else 'NOT met'}")
    return {"levels": levels, "viscous": viscous, "within": within, "z_max": float(np.nanmax(all_z))}


def gms_nrmse(axis, static_fit, delay="none", lag="none", elements="4", seed=0) -> dict[str, float]:
    from ident.data.compare import nrmse
    from ident.data.realistic import realistic_record
    from ident.fitting.gms import fit_gms, measured_friction
    from ident.models.dynamic import GMS

    fit_record = realistic_record("presliding", axis, seed)
    held = realistic_record("presliding-heldout", axis, seed)
    # The static fit's position force (if it found one) is removed from both records, as fit-gms does.
    g = getattr(getattr(static_fit, "position", None), "force", None)
    rec = measured_friction(fit_record.dataset, mass=axis.mass, position_force=g)
    rec_h = measured_friction(held.dataset, mass=axis.mass, position_force=g)
    fit = fit_gms(rec, static_fit.model, elements=elements if elements == "auto" else int(elements), compare=False,
                  held_out=[("held-out", rec_h)], delay=delay, lag=lag)
    held = fit.validations[fit.stage][-1]
    t, truth = rec_h.time, rec_h.true_friction
    # The model is driven by the logged position: with a delay found, its prediction belongs to the
    # instants that position was taken, so the truth is compared there (the measured friction is
    # shifted alike by the drive correction).
    shift = 0.0 if fit.drive is None else fit.drive.delay
    truth_at = np.interp(t - shift, t, truth)
    # The true model (the generator's elements as a GMS, fast attraction) along the same logged
    # position: what a perfect fit would score in the two columns.
    n_true = axis.elements
    true_model = GMS.from_elements(axis.stiffnesses(), np.full(n_true, axis.F_s_pos / n_true), 1e7, axis.static_map())
    F_true = true_model.simulate_displacement(t, rec_h.position).force
    held_friction = fit.held_out[-1].friction
    by_stage = {f"{stage}_true": 100 * nrmse(rows[-1].prediction, truth_at) for stage, rows in fit.validations.items()}
    return {**by_stage, "stage": fit.stage,
            "gms": 100 * held.nrmse, "gms_true": 100 * nrmse(held.prediction, truth_at),
            "floor": 100 * nrmse(held_friction, truth_at), "elements": fit.model.n_elements,
            "true_model": 100 * nrmse(F_true, held_friction), "true_model_true": 100 * nrmse(F_true, truth_at),
            "delay": shift}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4, help="seeds 0..N-1 per variant [4]")
    parser.add_argument("--gms", action="store_true", help="also the held-out GMS NRMSE (seed 0, ~30 s a variant)")
    parser.add_argument("--position-force", default="auto", choices=("auto", "none"),
                        help="fit a position force with the static map (fit-static --position-force) [auto]")
    parser.add_argument("--delay", default="none", choices=("auto", "none"),
                        help="estimate the drive delay in the GMS fit (fit-gms --delay) [none]")
    parser.add_argument("--lag", default="none", help="actuator lag of the GMS fit: auto, none or seconds "
                        "(fit-gms --lag) [none]")
    parser.add_argument("--elements", default="4", help="GMS elements: an int or auto (fit-gms --elements) [4]")
    parser.add_argument("--gms-seeds", type=int, default=1, help="GMS fits on seeds 0..N-1; the table shows the "
                        "worst [1]")
    parser.add_argument("--only", default=None, help="comma-separated variants (full, -asymmetry, -cogging, ..., "
                        "+spread: only that artifact on)")
    args = parser.parse_args(argv)

    from ident.data.realistic import ARTIFACTS, RealisticAxis

    base = RealisticAxis()
    variants = [("full", base)] + [(f"-{a}", base.without(a)) for a in ARTIFACTS]
    variants.append(("none (every artifact off)", base.without(*ARTIFACTS)))
    variants += [(f"+{a}", base.without(*(b for b in ARTIFACTS if b != a))) for a in ARTIFACTS]
    if args.only:
        keep = set(args.only.split(","))
        variants = [(label, axis) for label, axis in variants if label in keep]
    else:
        variants = [(label, axis) for label, axis in variants if not label.startswith("+")]
    seeds = range(args.seeds)
    summary = []
    t0, w0 = time.process_time(), time.perf_counter()
    for label, axis in variants:
        err, se, z, fits, verdicts, plateaus = static_row(axis, seeds, args.position_force)
        row = print_table(label, axis, err, se, z, verdicts, plateaus)
        if args.gms:
            runs = []
            for seed in range(args.gms_seeds):
                static_fit = fits[seed] if seed < len(fits) else static_row(axis, [seed], args.position_force)[3][0]
                runs.append(gms_nrmse(axis, static_fit, args.delay, args.lag, args.elements, seed))
                r = runs[-1]
                print(f"GMS held-out NRMSE (seed {seed}, {r['elements']} elements, this variant's static fit, delay "
                      f"{r['delay'] * 1e3:.3g} ms): {r['gms']:.2f} % against the measured friction, "
                      f"{r['gms_true']:.2f} % against the true friction (measured against true: {r['floor']:.2f} %; "
                      f"the true model: "
                      f"{r['true_model']:.2f} % against the measured, {r['true_model_true']:.2f} % against the true); "
                      f"stage kept: {r['stage']} (knots {r.get('knots_true', float('nan')):.2f} %, refined "
                      f"{r.get('refined_true', float('nan')):.2f} % against the true)")
                sys.stdout.flush()
            for key in ("gms", "gms_true", "floor", "true_model", "true_model_true"):
                row[key] = max(r[key] for r in runs)
            row["elements"] = "/".join(sorted({str(r["elements"]) for r in runs}))
        summary.append((label, row))
        sys.stdout.flush()
    print("\n| variant | worst F_c, F_s error [%] | worst sigma_2 error [%] | within 3 stderr [%] | "
          "largest abs(error) / stderr |"
          + (" N | GMS held-out NRMSE [%] | against true friction [%] | measured vs true [%] | true model [%] |"
             if args.gms else ""))
    print("| --- | --- | --- | --- | --- |" + (" --- | --- | --- | --- | --- |" if args.gms else ""))
    for label, row in summary:
        gms = (f" {row['elements']} | {row['gms']:.2f} | {row['gms_true']:.2f} | {row['floor']:.2f} | "
               f"{row['true_model']:.2f} / {row['true_model_true']:.2f} |") if args.gms else ""
        print(f"| {label} | {row['levels']:.2f} | {row['viscous']:.2f} | {100 * row['within']:.0f} | "
              f"{row['z_max']:.2f} |{gms}")
    import os

    print(f"\nCPU time {time.process_time() - t0:.0f} s, wall {time.perf_counter() - w0:.0f} s, load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
