"""``ident fit-static``: friction-velocity map (plateaus) or inverse dynamics (mass, offset)."""

from __future__ import annotations

import argparse

from ident.cli.common import (
    add_data_options,
    add_plot_option,
    check_outputs,
    data_axis,
    example_lines,
    load_data,
    parameter_rows,
    parse_columns,
    write_result,
)

DEFAULT_OUT = "fitting/static.json"

DESCRIPTION = """\
Fit the static (steady-state) friction map F_ss(v) = sgn(v) [F_c + (F_s - F_c) exp(-|v/v_s|^delta)]
+ sigma_2 v of an axis, by one of two routes:

  plateaus          constant-velocity segments of the record (found from the 'reference' column,
                    else from the measured position), transients dropped; each plateau's mean
                    force and velocity with standard errors; weighted bounded nonlinear least
                    squares (default for records without a mass option)
  inverse-dynamics  F_motor = mass a + F_ss(v) + offset on any trajectory, IDIM-LS style:
                    Butterworth filtfilt on the position, central differences, parallel
                    decimation of every column (chosen by --mass or --estimate-mass)

The report gives each parameter with its standard error and says what the data cannot
identify; both models are compared (rmse, AIC, BIC). A record whose sliding speeds span less
than a factor 2 (one speed, e.g. a reciprocating tribometer) cannot separate viscous from
Coulomb friction: it gives the friction level F_c at that speed with sigma_2 held at 0, as a
coulomb-viscous model, and says so. The model file is written atomically.
"""


def _epilog() -> str:
    from ident.modelfile import OFFSET_PARAMETER
    from ident.models.plant import PLANT_PARAMETERS
    from ident.models.static import STRIBECK_PARAMETERS

    rows = STRIBECK_PARAMETERS + (PLANT_PARAMETERS[0], OFFSET_PARAMETER)
    lines = ["parameters (suffixes _pos/_neg with --asymmetric):"]
    lines += parameter_rows((s.name, s.unit, s.description) for s in rows)
    lines += ["", "exit codes: 0 done, 1 the fit failed, 2 bad usage or bad input"]
    lines += example_lines("EMPS benchmark", "ident fit-static data/emps/DATA_EMPS.mat --column time=t --column "
                           "position=qm --column force=vir --force-gain 35.15065188 --model coulomb-viscous "
                           "--estimate-mass --offset --out fitting/emps_static.json")
    lines += example_lines("one-speed tribometer record, friction measured directly, no mass",
                           "ident fit-static data/tribometer/test_data_2.txt --out fitting/tribometer_static.json")
    return "\n".join(lines)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``fit-static``."""
    p = subparsers.add_parser(
        "fit-static", help="fit the static friction map (Stribeck / Coulomb-viscous), mass and offset",
        description=DESCRIPTION, epilog=_epilog,  # type: ignore[arg-type]  # built when help is shown (it loads the models)
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", metavar="DATA", help="record: contract CSV or MATLAB .mat")
    p.add_argument("--model", choices=("stribeck", "coulomb-viscous"), default=None,
                   help="static map: stribeck (F_c, F_s, v_s, delta, sigma_2) or coulomb-viscous (F_c, sigma_2) "
                        "[stribeck]")
    p.add_argument("--asymmetric", nargs="?", const=True, default=False, choices=("auto",), metavar="auto",
                   help="direction-dependent parameters (_pos for v > 0, _neg for v < 0); '--asymmetric auto': the "
                        "symmetric or the direction-dependent map, whichever has the lower BIC (both BICs "
                        "reported). Without it the fit tests the two directions against each other and warns "
                        "when they differ beyond their uncertainty")
    mass = p.add_mutually_exclusive_group()
    mass.add_argument("--mass", type=float, default=None, metavar="KG",
                      help="known moving mass [kg]: inverse-dynamics route with this mass")
    mass.add_argument("--estimate-mass", action="store_true",
                      help="estimate the moving mass [kg] (inverse-dynamics route)")
    p.add_argument("--offset", action="store_true",
                   help="estimate a constant force offset [N] (not with --asymmetric; with --asymmetric auto only "
                        "the symmetric candidate has it)")
    p.add_argument("--route", choices=("auto", "plateaus", "inverse-dynamics"), default="auto",
                   help="auto: inverse dynamics with --mass/--estimate-mass, else plateaus [auto]")
    p.add_argument("--cutoff", type=float, default=None, metavar="HZ",
                   help="inverse dynamics: Butterworth cut-off on the position [Hz] (default fs/10)")
    p.add_argument("--decimate", type=int, default=None, metavar="N",
                   help="inverse dynamics: decimation factor (default round(fs / cutoff))")
    p.add_argument("--position-force", choices=("none", "auto", "periodic", "table"), default="none",
                   help="fit a position-dependent force g(x) with the plateaus (cogging: pitch and harmonics found "
                        "from the data; table: a spline over the stroke; auto: periodic when one is found) and "
                        "store it in the model file; with none the plateau fit still searches the record for a "
                        "periodic one and warns when it finds one [none]")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="FILE", help=f"model file to write [{DEFAULT_OUT}]")
    p.add_argument("--validate-on", default=None, metavar="FILE",
                   help="another record: report the fitted model's relative force error 100 |F - F_hat| / |F| [%%]")
    p.add_argument("--closed-loop", default=None, metavar="LOOP.json", help="fit by the output error of the force "
                   "replayed in this loop file's loop (IDIM-LS start; candidates compared by BIC); with it, "
                   "--column KEY=HEADER names a loop column (time, reference, position, command) and --force-gain "
                   "the drive gain [N/cmd], in place of the loop file's")
    add_plot_option(p)
    add_data_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Load, fit, (validate), write, print."""
    check_outputs(args, inputs=[args.data, args.validate_on, args.closed_loop])
    if args.closed_loop:
        from ident.cli.replay import run_closed_loop_fit

        return run_closed_loop_fit(args)
    from ident.fitting.static import fit_static, validate_static

    columns = parse_columns(args.column)
    dataset = load_data(args.data, columns, args.force_gain, data_axis(args))
    validation_data = None
    if args.validate_on:
        validation_data = load_data(args.validate_on, columns, args.force_gain, data_axis(args))
        from ident.units import check_same_axis

        check_same_axis(dataset.axis, validation_data.axis, str(args.data), str(args.validate_on), "record")
    result = fit_static(dataset, model=args.model or "stribeck", asymmetric=args.asymmetric, mass=args.mass,
                        estimate_mass=args.estimate_mass, offset=args.offset, route=args.route,
                        cutoff_hz=args.cutoff, decimation=args.decimate, position_force=args.position_force)
    if validation_data is not None:
        from dataclasses import replace

        result = replace(result, validation=validate_static(result, validation_data))
    doc = result.to_dict()
    doc["fit"]["warnings"] = [cli_words(w) for w in doc["fit"]["warnings"]]
    write_result(args.out, doc, cli_words(result.report()), result.plot if args.plot else None, args.plot)
    return 0


def cli_words(text: str) -> str:
    """``text`` (the report, or a warning of the model file) in the command's words: its flags in
    place of the library's parameters and of the hints worded for a Python call.

    Examples
    --------
    >>> from ident.fitting.static.direction import DIRECTION_HINT
    >>> cli_words(f"the friction depends on the direction: ...; {DIRECTION_HINT}")
    'the friction depends on the direction: ...; fit with --asymmetric (or --asymmetric auto: the map of lower BIC)'
    """
    from ident.cli.flags import to_flags
    from ident.fitting.position import POSITION_HINT
    from ident.fitting.static.direction import DIRECTION_HINT

    return to_flags("fit-static", text.replace(
        DIRECTION_HINT, "fit with --asymmetric (or --asymmetric auto: the map of lower BIC)").replace(
        POSITION_HINT, "fit it with --position-force auto"))
