"""``ident tune``: the gains of one controller that minimise the mean glitch within limits."""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    from ident.control.registry import CONTROLLERS

    p = sub.add_parser(
        "tune",
        help="choose a controller's gains: least mean glitch within chattering and force limits",
        description="Gain tuning on the validation scenario (circle test by default): a coarse log grid around "
                    "the default gains, then a local refinement (on while a round still improves; the report says "
                    "when the search did not converge), many designs per batch. Writes DIR/tuned.json "
                    "and tune.png and prints the `ident validate` command that reproduces the tuned run. "
                    "One gain at a time by hand: `ident validate --sweep`. On a rotary model file (a joint) "
                    "every [m] below is rad and [N] N m, as in validate.",
        epilog="exit codes: 0 done, 1 no gains meet the limits (the best reached is printed), 2 bad input "
               "(limits impossible on their face, a reference beyond the motor limit)",
    )
    p.add_argument("--controller", required=True, choices=list(CONTROLLERS),
                   help="the controller to tune; its gains: " + "; ".join(
                       f"{name}: {', '.join(e.gains)}" for name, e in CONTROLLERS.items()))
    p.add_argument("--max-chattering", type=float, default=None, metavar="N",
                   help="largest chattering index [N; N m on a rotary axis] (RMS of the motor force above 100 Hz), "
                        "> 0 (default none)")
    p.add_argument("--force-limit", type=float, default=None, metavar="N",
                   help="motor force limit [N; N m on a rotary axis], > 0, that no design may reach (default: the "
                        "plant model file's, else 400)")
    p.add_argument("--robust", type=int, default=None, metavar="N",
                   help="tune on the p95 over N >= 1 plants drawn from the model file's standard errors and "
                        "correlations (as validate --monte-carlo; --seed seeds the draw) (default off: the nominal "
                        "plant only)")
    p.add_argument("--model", default="fitting/gms.json", help="friction model file the controllers are designed on "
                   "(default fitting/gms.json)")
    p.add_argument("--plant-params", default=None, metavar="FILE",
                   help="plant file with mass [kg] and damping [N s/m] (kg m^2, N m s/rad on a rotary axis; as "
                        "validate)")
    p.add_argument("--plant-model", default=None, metavar="FILE", help="true plant to tune against (as validate)")
    p.add_argument("--radius", type=float, default=0.03, help="circle radius [m; rad on a rotary axis] (default 0.03)")
    p.add_argument("--frequency", type=float, default=0.1, help="revolutions per second [Hz] (default 0.1)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="evaluated duration after the 1 s run-in [s] (default one revolution)")
    p.add_argument("--sample-time", type=float, default=1e-4, metavar="S",
                   help="controller sample time [s] (default 1e-4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the encoder noise and of the plant draw (default 0)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default tuning/<controller>/): tuned.json and tune.png")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="also write the tuning figure here (png, svg or pdf by the file's ending); DIR/tune.png "
                        "is written in any case")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Parse, check the outputs, tune (one call), write tuned.json, print the report and the command."""
    from ident.cli.common import check_outputs
    from ident.cli.validate import progress_printer
    from ident.errors import InputError
    from ident.fileio import OutputSet, check_distinct
    from ident.validation.build import ScenarioOptions
    from ident.validation.tune import tune_from_files

    if args.robust is not None and args.robust < 1:
        raise InputError(f"--robust must be an integer >= 1 (plants to draw); got {args.robust}")
    out = Path(args.out if args.out is not None else Path("tuning") / args.controller)
    inputs = [p for p in (args.model, args.plant_params, args.plant_model) if p]
    check_outputs(args, inputs, out=str(out), folder=True, names=["tuned.json", "tune.png"])
    if args.plot:
        check_distinct({"--out tune.png": out / "tune.png", "--plot": args.plot})
    options = ScenarioOptions(radius=args.radius, frequency=args.frequency, duration=args.duration,
                              sample_time=args.sample_time, seed=args.seed, force_limit=args.force_limit)
    setup, result = tune_from_files(args.model, args.controller, options, args.max_chattering, args.robust,
                                    plant_params=args.plant_params, plant_model=args.plant_model,
                                    progress=progress_printer())
    command = ["ident", "validate", "--model", args.model, "--controller", args.controller, *result.gain_flags()]
    for flag, value, default in (("--plant-params", args.plant_params, None), ("--plant-model", args.plant_model, None),
                                 ("--radius", args.radius, 0.03), ("--frequency", args.frequency, 0.1),
                                 ("--duration", args.duration, None), ("--sample-time", args.sample_time, 1e-4),
                                 ("--seed", args.seed, 0), ("--force-limit", args.force_limit, None)):
        if value is not None and value != default:
            command += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    if args.robust is not None:
        command += ["--monte-carlo", str(args.robust)]
    document = {**result.to_dict(), "command": shlex.join(command)}
    files = OutputSet()
    files.add_text(out / "tuned.json", json.dumps(document, indent=2, allow_nan=False) + "\n")
    figure = result.plot()
    files.add_figure(out / "tune.png", figure)
    if args.plot:
        from ident.report.figures import add_figure

        add_figure(files, figure, args.plot)
    files.commit()
    print("\n".join(setup.notes))
    print(result.report())
    print(f"tuned -> {out / 'tuned.json'}")
    print(f"reproduce: {shlex.join(command)}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
