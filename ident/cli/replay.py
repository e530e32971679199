"""``ident replay``: simulate a measured experiment in its closed loop with a model and compare."""

from __future__ import annotations

import argparse
from pathlib import Path

DESCRIPTION = """\
Simulate the measured experiment: the loop file's controller, drive gain, saturation, delay
and filters on the record's reference (and its added disturbances), with the model file's
plant (mass, friction of any model, offset). Compares simulated with measured position,
velocity, acceleration and force: relative error 100 ||y - y_sim|| / ||y|| [%] and NRMSE,
over the samples the loop file names. Writes DIR/metrics.json, DIR/report.txt and
DIR/replay.png (and the same figure to --plot FILE when given). The record's axis kind is the
loop file's (rotary for columns named in rad or a drive gain in N m/V, else linear); a model
file of the other kind is refused.
"""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``replay``."""
    p = subparsers.add_parser("replay", help="replay a measured closed-loop experiment with a model and compare",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
                              epilog="exit codes: 0 done, 1 the simulation failed, 2 bad usage or bad input")
    p.add_argument("data", metavar="DATA", help="record (MATLAB .mat or CSV) with the loop file's columns")
    p.add_argument("--model", required=True, metavar="MODEL.json",
                   help="model file: friction model with mass [kg] (offset [N], damping [N s/m] when present)")
    p.add_argument("--loop", required=True, metavar="LOOP.json", help="loop file of the experiment")
    p.add_argument("--substeps", type=int, default=None, metavar="N",
                   help="plant steps per controller sample, in [1, 10000] (default: the loop file's "
                        "integrator steps, else 10; static maps are integrated exactly unless the loop file "
                        "or --integrator names another integrator)")
    p.add_argument("--integrator", default=None, metavar="METHOD",
                   help="the plant's integrator in place of the loop file's: exact (any model; a state's own step, "
                        "static maps exactly) or euler, heun, bogacki-shampine, rk4, dormand-prince (static maps "
                        "only); needed to replay a GMS, LuGre or Dahl model in a loop file that names a Runge-Kutta "
                        "method, as the shipped EMPS loop does")
    p.add_argument("--out", default="validation/replay", metavar="DIR",
                   help="output folder (default validation/replay); only metrics.json, report.txt and "
                        "replay.png are written there")
    p.add_argument("--column", action="append", default=[], metavar="KEY=HEADER",
                   help="read the loop column KEY (time, reference, position, command) from the record's HEADER "
                        "(a header or MAT variable) in place of the loop file's; repeatable")
    p.add_argument("--force-gain", type=float, default=None, metavar="G",
                   help="drive gain G [N/cmd; N m/cmd on a rotary axis] (force per command unit) in place of the "
                        "loop file's")
    p.add_argument("--rotary", action="store_true",
                   help="the record is of a rotary axis (a joint: rad, N m), as columns in rad or a drive gain in "
                        "N m/V of the loop file also say")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="also write the replay figure here (png, svg or pdf by the file's ending); DIR/replay.png "
                        "is written in any case")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the outputs, replay (one call), write the folder, print the table."""
    import json

    from ident.cli.common import check_outputs
    from ident.fileio import OutputSet, check_distinct
    from ident.validation.replay import replay

    if args.integrator is not None:
        from ident.errors import InputError
        from ident.simulation.replay import INTEGRATORS

        # Checked here: the library's message names its parameter, as a loop file names its key.
        if args.integrator not in INTEGRATORS:
            raise InputError(f"--integrator {args.integrator}: expected one of {', '.join(INTEGRATORS)}")
    out = Path(args.out)
    check_outputs(args, [args.data, args.model, args.loop], folder=True,
                  names=["metrics.json", "report.txt", "replay.png"])
    if args.plot:
        check_distinct({"--out replay.png": out / "replay.png", "--plot": args.plot})
    from ident.cli.common import data_axis, loop_overrides

    columns, force_gain = loop_overrides(args)
    result = replay(args.data, args.model, args.loop, substeps=args.substeps, columns=columns, force_gain=force_gain,
                    axis=data_axis(args), integrator=args.integrator)
    files = OutputSet()
    files.add_text(out / "metrics.json", json.dumps(result.to_dict(), indent=2, allow_nan=False) + "\n")
    files.add_text(out / "report.txt", result.report() + "\n")
    figure = result.plot()
    files.add_figure(out / "replay.png", figure)
    if args.plot:
        from ident.report.figures import add_figure

        add_figure(files, figure, args.plot)
    files.commit()
    print(result.report())
    print(f"metrics -> {out / 'metrics.json'}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0


def run_closed_loop_fit(args: argparse.Namespace) -> int:
    """``ident fit-static DATA --closed-loop LOOP.json``: fit (one call), write the model file, print."""
    from ident.cli.common import data_axis, loop_overrides, write_result
    from ident.errors import InputError
    from ident.fitting.closed_loop import CANDIDATES, fit_closed_loop

    if args.mass:
        raise InputError("--mass does not apply with --closed-loop: the mass is fitted")
    columns, force_gain = loop_overrides(args)
    # --model and --asymmetric narrow the candidates; without them the criterion chooses among all.
    if args.model == "stribeck":
        models: tuple[str, ...] = ("stribeck",)
    elif args.model == "coulomb-viscous":
        models = ("direction-dependent",) if args.asymmetric is True else ("symmetric", "direction-dependent")
    else:
        models = ("direction-dependent", "stribeck") if args.asymmetric is True else CANDIDATES
    result = fit_closed_loop(args.data, args.closed_loop, models=models, validate_on=args.validate_on,
                             axis=data_axis(args), columns=columns, force_gain=force_gain)
    write_result(args.out, result.to_dict(), result.report(), result.plot if args.plot else None, args.plot)
    return 0
