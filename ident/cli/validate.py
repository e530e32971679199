"""``ident validate``: closed-loop validation of controllers on the identified model."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ident.cli.common import add_column_option, parse_columns


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    from ident.control.registry import CONTROLLERS
    from ident.validation.gains import DEFAULT_GAINS, GAINS

    p = sub.add_parser(
        "validate",
        help="run controllers on the identified model in closed loop (circle test) and compare them",
        description="Closed-loop validation: the identified friction model as the plant of a two-axis "
                    "circle test (R 30 mm, 0.1 Hz by default, 10 kHz controllers, 5 nm encoder). Writes "
                    "metrics.json (keyed by run label) and figures to --out.",
    )
    p.add_argument("--model", default="fitting/gms.json", help="friction model file the controllers are designed on "
                   "(default fitting/gms.json; static, LuGre, Dahl files work too)")
    p.add_argument("--plant-params", default=None, metavar="FILE",
                   help="plant file with mass [kg] and damping [N s/m]; must exist when given (default "
                        "fitting/plant.json when it exists, else the model file's mass, else the default axis)")
    p.add_argument("--plant-model", default=None, metavar="FILE",
                   help="true plant to run against (e.g. a *.truth.json): validation under model mismatch "
                        "(default: the design model itself)")
    runs = [f"{name}{suffix}" for suffix in ("", "+ff", "+rc", "+ff+rc") for name in CONTROLLERS]
    p.add_argument("--controller", required=True, choices=runs, metavar="CTRL",
                   help="; ".join(f"{name}: {entry.summary}" for name, entry in CONTROLLERS.items())
                   + "; append +rc for repetitive control (e.g. pid+rc)")
    p.add_argument("--compare", nargs="+", default=[], metavar="CTRL",
                   help="more runs on the same scenario; append +ff for friction feedforward (e.g. smc-pseudo+ff), "
                        "+rc for repetitive control (a memory loop of one revolution; circle or sine reference, "
                        "a whole number of samples a revolution, --duration of 2 revolutions or more), or +ff+rc")
    p.add_argument("--feedforward", default="none", choices=["none", "static", "gms"],
                   help="friction feedforward of --controller and of the +ff runs: static map at the reference "
                        "velocity, or the dynamic model driven by the reference (default none; +ff runs use gms "
                        "for a dynamic model, static otherwise)")
    p.add_argument("--baseline", default=None, metavar="LABEL",
                   help="run the glitch reductions refer to (default pid when among the runs, else the first)")
    p.add_argument("--reference", default="circle", metavar="circle|sine|FILE.csv",
                   help="circle test, one-axis sine, or a CSV with time and position (and y) columns [m]")
    add_column_option(p, "(time, position) of a --reference file")
    p.add_argument("--radius", type=float, default=0.03, help="circle radius / sine amplitude [m] (default 0.03)")
    p.add_argument("--frequency", type=float, default=0.1, help="revolutions (or sine periods) per second [Hz] "
                   "(default 0.1: feed 18.8 mm/s)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="evaluated duration after the 1 s run-in [s] (default one revolution)")
    p.add_argument("--sample-time", type=float, default=1e-4, metavar="S",
                   help="controller sample time [s] (default 1e-4)")
    p.add_argument("--substeps", type=int, default=1, help="plant integration steps per sample (default 1)")
    p.add_argument("--encoder", type=float, default=5e-9, metavar="M", help="encoder resolution [m] (default 5e-9)")
    p.add_argument("--noise", type=float, default=2e-9, metavar="M", help="encoder noise std [m] (default 2e-9)")
    p.add_argument("--seed", type=int, default=0, help="seed of the encoder noise (default 0)")
    p.add_argument("--observer", type=float, default=0.0, metavar="HZ",
                   help="disturbance-observer bandwidth [Hz] for every run (default 0: off)")
    p.add_argument("--force-limit", type=float, default=None, metavar="N",
                   help="motor force limit [N], > 0 (default: the plant model file's, else 400)")
    for name, (unit, meaning, ctrls) in GAINS.items():
        p.add_argument(f"--{name.replace('_', '-')}", dest=name, type=float, default=None,
                       help=f"{meaning} [{unit}] (default {DEFAULT_GAINS[name]:g}; {', '.join(ctrls)})")
    p.add_argument("--sweep", default=None, metavar="PARAM=START:STOP:N",
                   help=f"run --controller for N values of one gain ({', '.join(GAINS)}), log-spaced when the "
                        "range spans a decade or more; writes sweep.json and sweep.png")
    p.add_argument("--loop", default=None, metavar="LOOP.json",
                   help="loop file whose loop properties every run goes through: computational delay [samples of "
                        "this test], measurement FIR, drive gain and command saturation (not its controller, sample "
                        "grid or columns)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default validation/<controller>/); only "
                   "the command's own files (metrics.json, report.txt, overview.png, glitch_per_revolution.png, "
                   "sweep.*) are written there")
    p.add_argument("--plot", default=None, metavar="FILE", help="also write the overview figure here")
    p.set_defaults(run=run)


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``K=10:80:8`` -> ("K", values); bad text raises InputError.

    Examples
    --------
    >>> parse_sweep("K=10:40:4")[1]
    [10.0, 20.0, 30.0, 40.0]
    """
    from ident.errors import InputError
    from ident.validation.gains import GAINS
    from ident.validation.sweep import sweep_values

    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or name not in GAINS or len(parts) != 3:
        raise InputError(f"--sweep expects PARAM=START:STOP:N with PARAM one of {', '.join(GAINS)}; got {text!r}")
    try:
        start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise InputError(f"--sweep {text!r}: START and STOP must be numbers and N an integer") from None
    try:
        return name, sweep_values(start, stop, n).tolist()
    except InputError:
        raise InputError(f"--sweep {text!r}: expected distinct finite positive START and STOP and N >= 2") from None


def print_progress(done: int, total: int, label: str) -> None:
    """A one-line progress bar on stderr."""
    width = 20
    filled = int(width * done / total)
    end = "\n" if done == total else ""
    print(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {label:<16}", end=end, file=sys.stderr,
          flush=True)


def run(args: argparse.Namespace) -> int:
    """Parse, check the outputs, validate (one call), write the result folder, print the tables."""
    from ident.errors import InputError
    from ident.fileio import OutputSet, check_distinct, check_output_path
    from ident.validation.build import ScenarioOptions
    from ident.validation.gains import GAINS
    from ident.validation.run import validate

    sweep = parse_sweep(args.sweep) if args.sweep else None
    out = Path(args.out if args.out is not None else Path("validation") / args.controller)
    names = ["metrics.json", "report.txt", "overview.png", "glitch_per_revolution.png"] \
        + (["sweep.json", "sweep.png"] if sweep else [])
    inputs = [p for p in (args.model, args.plant_params, args.plant_model, args.reference, args.loop) if p]
    check_output_path(out, folder=True, inputs=inputs, names=names, flag="--out")
    if args.plot:
        check_output_path(args.plot, inputs=inputs, flag="--plot", suffixes={"png"})
        check_distinct({"--plot": args.plot, "--out overview.png": out / "overview.png"})
    gains = {name: getattr(args, name) for name in GAINS if getattr(args, name) is not None}
    columns = parse_columns(args.column)
    if columns and args.reference in ("circle", "sine"):
        raise InputError(f"--column maps the columns of a --reference file; --reference {args.reference} has none")
    options = ScenarioOptions(reference=args.reference, radius=args.radius, frequency=args.frequency,
                              duration=args.duration, sample_time=args.sample_time, substeps=args.substeps,
                              encoder_resolution=args.encoder, position_noise=args.noise,
                              observer_bandwidth_hz=args.observer, seed=args.seed, force_limit=args.force_limit,
                              reference_columns=tuple(columns.items()))
    run_ = validate(args.model, args.controller, args.compare, args.feedforward, gains, options,
                    plant_params=args.plant_params, plant_model=args.plant_model, baseline=args.baseline,
                    sweep=sweep, progress=print_progress, loop=args.loop)
    files = OutputSet()
    for name, content in run_.files().items():
        if isinstance(content, str):
            files.add_text(out / name, content)
        else:
            files.add_figure(out / name, content)
    if args.plot:
        files.add_figure(args.plot, run_.result.plot())
    files.commit()
    print(run_.report())
    print(f"metrics -> {out / 'metrics.json'}")
    return 0
