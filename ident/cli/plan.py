"""``ident plan``: reference trajectories of the identification experiments for a real axis.

Also the ``--plan`` part of ``ident generate`` (:func:`run_generate_plan`): a plan run on
the simulated axis, so that it is tested before it goes to a machine.
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

from ident.cli.common import add_plot_option, check_finite_document, check_outputs

KINDS = ("constant-velocity", "presliding", "frf")

# Option destination -> the kinds it applies to (None: every kind).
_OPTIONS: dict[str, tuple[str, ...] | None] = {
    "stroke": None, "max_velocity": None, "max_acceleration": None, "max_jerk": None, "sample_time": None,
    "force_limit": None, "mass": None, "friction_force": None,
    "stribeck_velocity": ("constant-velocity",), "speeds": ("constant-velocity",),
    "hold_time": ("constant-velocity",), "min_hold_time": ("constant-velocity",), "pitch": ("constant-velocity",),
    "pitches": ("constant-velocity",),
    "max_displacement": ("presliding",), "frequency": ("presliding",), "gross_amplitude": ("presliding",),
    "gross_frequency": ("presliding",), "gross_cycles": ("presliding",),
    "velocity": ("frf",), "f_min": ("frf",), "f_max": ("frf",), "lines": ("frf",), "period": ("frf",),
    "periods": ("frf",), "seed": ("frf",),
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    p = sub.add_parser(
        "plan",
        help="reference trajectories of the identification experiments within an axis's limits",
        description="Write the reference trajectory of an identification experiment that a drive can run within "
                    "the given limits: a CSV with time, position, velocity, acceleration [s, m, m/s, m/s^2] whose "
                    "'#' header lines hold the plan's settings. Positions lie in [0, stroke], measured from the "
                    "start of the usable stroke. Test a plan with 'ident generate KIND --plan FILE'. Defaults "
                    "in brackets are the library's; an option that does not apply to the kind is refused.",
    )
    p.add_argument("kind", choices=KINDS,
                   help="constant-velocity (plateaus both ways, friction map), presliding (nested reversals from "
                        "rest, then gross sliding), frf (periodic multisine on a one-way move)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="plan file to write (.csv)")
    p.add_argument("--rotary", action="store_true",
                   help="a rotary axis (a joint): the stroke, positions and limits are in rad, rad/s, rad/s^2, "
                        "rad/s^3, the force limit a torque [N m], the mass an inertia [kg m^2]; named so in the "
                        "plan file ('# axis: rotary'), the report and the figure")
    limits = p.add_argument_group("limits of the axis (every kind)")
    limits.add_argument("--stroke", type=float, metavar="M", help="usable travel [m] [0.1]")
    limits.add_argument("--max-velocity", type=float, metavar="V", help="speed limit [m/s] [0.1]")
    limits.add_argument("--max-acceleration", type=float, metavar="A", help="acceleration limit [m/s^2] [1.0]")
    limits.add_argument("--max-jerk", type=float, metavar="J", help="jerk limit [m/s^3] [1000]")
    limits.add_argument("--sample-time", type=float, metavar="S",
                        help="sample time of the drive's reference [s], at most 0.1 [0.001]")
    limits.add_argument("--force-limit", type=float, metavar="N",
                        help="motor force limit [N]; with --mass it limits the acceleration to "
                             "(force limit - friction force) / mass")
    limits.add_argument("--mass", type=float, metavar="KG", help="moving mass [kg], with --force-limit")
    limits.add_argument("--friction-force", type=float, metavar="N",
                        help="largest friction force expected [N], kept out of --force-limit [0]")
    cv = p.add_argument_group("constant-velocity")
    cv.add_argument("--stribeck-velocity", type=float, metavar="V",
                    help="expected Stribeck velocity [m/s]; the slowest plateau runs 40 times slower [0.002]")
    cv.add_argument("--speeds", type=int, metavar="N", help="number of log-spaced plateau speeds, 2-100 [14]")
    cv.add_argument("--hold-time", type=float, metavar="S",
                    help="plateau duration [s] where the stroke allows [1.5]")
    cv.add_argument("--min-hold-time", type=float, metavar="S",
                    help="shortest plateau [s]; a stroke that cannot hold it is refused [0.5]")
    cv.add_argument("--pitch", type=float, metavar="M",
                    help="cogging pitch [m] (magnets, screw lead): every plateau travels --pitches of them")
    cv.add_argument("--pitches", type=int, metavar="N", help="pitches each plateau travels at least [3]")
    ps = p.add_argument_group("presliding")
    ps.add_argument("--max-displacement", type=float, metavar="M",
                    help="largest reversal amplitude [m], then 2/3, 0.4, 0.2, 0.1 of it [30e-6]")
    ps.add_argument("--frequency", type=float, metavar="HZ",
                    help="frequency of the nested strokes [Hz]; a stroke lasts half a period [0.1]")
    ps.add_argument("--gross-amplitude", type=float, metavar="M",
                    help="amplitude of the gross-sliding cycles [m]; 0 leaves them out [1e-3]")
    ps.add_argument("--gross-frequency", type=float, metavar="HZ", help="their frequency [Hz] [0.5]")
    ps.add_argument("--gross-cycles", type=int, metavar="N", help="their number [2]")
    frf = p.add_argument_group("frf")
    frf.add_argument("--velocity", type=float, metavar="V",
                     help="speed of the move [m/s], at most --max-velocity / 1.5 [0.01]")
    frf.add_argument("--f-min", type=float, metavar="HZ", help="lowest line [Hz] [2]")
    frf.add_argument("--f-max", type=float, metavar="HZ", help="highest line [Hz], below Nyquist [200]")
    frf.add_argument("--lines", type=int, metavar="N", help="log-spaced lines before rounding to harmonics [40]")
    frf.add_argument("--period", type=float, metavar="S", help="multisine period [s] [1.0]")
    frf.add_argument("--periods", type=int, metavar="N",
                     help="whole periods at steady state [as many as the stroke holds, at most 24]")
    frf.add_argument("--seed", type=int, metavar="N", help="seed of the multisine phases, >= 0 [0]")
    add_plot_option(p)
    p.set_defaults(run=run)


def _settings(args: argparse.Namespace) -> tuple[dict[str, object], dict[str, object]]:
    """The options given on the command line: the axis's limits, and the kind's keyword settings."""
    from ident.errors import InputError

    limits: dict[str, object] = {}
    settings: dict[str, object] = {}
    for name, kinds in _OPTIONS.items():
        value = getattr(args, name)
        if value is None:
            continue
        if kinds is None:
            limits[name] = value
            continue
        if args.kind not in kinds:
            flag = "--" + name.replace("_", "-")
            raise InputError(f"{flag} applies to the {' and '.join(kinds)} plan, not to {args.kind}")
        settings["n_lines" if name == "lines" else name] = value
    return limits, settings


def run(args: argparse.Namespace) -> int:
    """Check the outputs and the limits, build the plan, commit the CSV (and the figure), print."""
    from ident.errors import InputError

    check_outputs(args, inputs=())
    if Path(args.out).suffix.lower() != ".csv":
        raise InputError(f"--out {args.out}: expected a .csv file name")
    limits, settings = _settings(args)
    from ident.data.plan import MachineLimits, make_plan
    from ident.fileio import OutputSet

    axis = "rotary" if args.rotary else "linear"
    plan = make_plan(args.kind, MachineLimits(**limits, axis=axis), **settings)  # type: ignore[arg-type]
    outputs = OutputSet()
    outputs.add_text(args.out, plan.csv_text())
    if args.plot:
        from ident.report.figures import add_figure

        add_figure(outputs, plan.plot(), args.plot)
    from ident.cli.flags import to_flags

    print(to_flags("plan", plan.report()))
    outputs.commit()
    print(f"wrote {args.out}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0


def run_generate_plan(args: argparse.Namespace, artifacts: tuple[str, ...] = ()) -> int:
    """``ident generate KIND --plan FILE.csv [--truth MODEL.json | --axis realistic [--without ...]] --out X.csv``:
    a plan on the simulated axis (``artifacts``: those of the realistic axis switched off)."""
    from ident.cli.generate import _write_record, _write_truth, position_span, truth_path
    from ident.errors import InputError
    from ident.fileio import OutputSet, check_output_path

    if args.plan is None:
        raise InputError("--truth needs --plan: the default records always use the default axis")
    if args.experiment not in KINDS:
        raise InputError(f"--plan: a plan is one of {', '.join(KINDS)}; got the experiment {args.experiment!r}")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: expected a non-negative integer")
    if args.out is None:
        raise InputError("--plan needs --out FILE.csv (the shipped records in data/ stay as they are)")
    target = Path(args.out)
    inputs = [args.plan] + ([args.truth] if args.truth else [])
    check_outputs(args, inputs=inputs, out=str(target))
    if target.suffix.lower() != ".csv":
        raise InputError(f"--out {target}: expected a .csv file name")
    check_output_path(truth_path(target), inputs=inputs, flag="--out (truth file)")
    from ident.data.plan import plant_from_model, read_plan, simulate_plan

    plan = read_plan(args.plan)
    if plan.kind != args.experiment:
        raise InputError(f"--plan {args.plan}: a {plan.kind} plan, not {args.experiment}")
    if args.truth:
        from ident.modelfile import read_model
        from ident.units import check_same_axis

        check_same_axis(read_model(args.truth).axis, plan.axis, f"--truth {args.truth}", f"--plan {args.plan}",
                        what="model")
    realistic = args.axis == "realistic"
    if realistic:
        import numpy as np

        from ident.data.realistic import RealisticAxis, realistic_run

        axis = RealisticAxis().without(*artifacts)
        if plan.axis != "linear":
            raise InputError(f"--plan {args.plan}: a rotary plan; the realistic axis is linear (m, N)")
        if abs(plan.sample_time - axis.sample_time) > 1e-9 * axis.sample_time:
            raise InputError(f"--plan {args.plan}: planned at a {plan.sample_time:g} s sample time; the realistic "
                             f"axis samples at {axis.sample_time:g} s (ident plan --sample-time {axis.sample_time:g})")
        # The plan's velocity is the reference of the realistic axis's own loop, from the plan's first position.
        exp = realistic_run(axis, np.asarray(plan.velocity, dtype=float), seed=args.seed, name=plan.kind,
                            extra={"plan": str(args.plan)})
    else:
        plant = plant_from_model(args.truth) if args.truth else None
        exp = simulate_plan(plan, plant=plant, seed=args.seed).on_axis(plan.axis)
    from ident.units import unit_system

    u = unit_system(plan.axis)
    from ident.data.generators import GENERATED_RECORD

    if realistic:
        from ident.data.realistic import realistic_header

        comments = [*realistic_header(f"{plan.kind} plan {args.plan}", args.seed, artifacts),
                    f"truth: {truth_path(target).name}"]
    else:
        comments = [
            f"{GENERATED_RECORD}: {plan.kind} plan {args.plan}, seed {args.seed}"
            + (f", axis {args.truth}" if args.truth else ", default axis"),
            f"units: time s, position {u.position} (encoder, quantised, from the plan's first position), force "
            f"{u.force} (motor force with noise), reference {u.position}, friction {u.force} (true friction, without "
            "a position force)",
            f"truth: {truth_path(target).name}",
        ]
    check_finite_document(exp.truth, truth_path(target))
    outputs = OutputSet()
    outputs.add_writer(target, partial(_write_record, exp.dataset, comments))
    outputs.add_writer(truth_path(target), partial(_write_truth, exp.truth))
    if args.plot:
        from ident.report.figures import add_figure, plot_experiments

        add_figure(outputs, plot_experiments([exp]), args.plot)
    outputs.commit()
    d = exp.dataset
    print(f"{plan.kind} (plan {args.plan}): {d.describe()}, {position_span(d)}, |force| <= {abs(d.force).max():.1f} "
          f"{u.force} -> {target} (+ {truth_path(target).name})")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
