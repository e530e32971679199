"""``ident validate``: closed-loop validation of controllers on the identified model."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ident.cli.common import add_column_option, parse_columns

if TYPE_CHECKING:  # pragma: no cover
    from ident.validation.build import AxisFiles


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    from ident.control.registry import CONTROLLERS
    from ident.validation.gains import DEFAULT_GAINS, GAINS, unit_help

    p = sub.add_parser(
        "validate",
        help="run controllers on the identified model in closed loop (circle test) and compare them",
        description="Closed-loop validation: the identified friction model as the plant of a two-axis "
                    "circle test (R 30 mm, 0.1 Hz by default, 10 kHz controllers, 5 nm encoder). Writes "
                    "metrics.json (keyed by run label) and figures to --out. On rotary model files (\"axis_kind\": "
                    "\"rotary\") the two axes are joints tracing the circle in joint space: every [m] below is "
                    "then rad, [N] N m and [kg] kg m^2 (R 30 mrad by default); files of mixed axis kinds are "
                    "refused.",
    )
    p.add_argument("--model", default=None, help="friction model file the controllers of both axes are designed on "
                   "(default fitting/gms.json; static, LuGre, Dahl files work too)")
    p.add_argument("--plant-params", default=None, metavar="FILE",
                   help="plant file with mass [kg; kg m^2 on a rotary axis] and damping [N s/m; N m s/rad]; must "
                        "be of the model file's axis kind and exist when given (default "
                        "fitting/plant.json when it exists, else the model file's mass, else the default axis)")
    p.add_argument("--plant-model", default=None, metavar="FILE",
                   help="true plant to run against (e.g. a *.truth.json): validation under model mismatch "
                        "(default: the design model itself)")
    p.add_argument("--controller", required=True, metavar="CTRL",
                   help="; ".join(f"{name}: {entry.summary}" for name, entry in CONTROLLERS.items())
                   + "; append +ff for friction feedforward (as in --compare), +rc for repetitive control (e.g. "
                     "pid+rc), or +ff+rc")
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
                   help="circle test, one-axis sine, or a CSV with time and position (and y) columns [m; rad on a "
                        "rotary axis: a position unit of the other axis kind is refused]")
    add_column_option(p, "(time, position) of a --reference file", units="s, ms, mm, um, nm, mrad, urad...")
    p.add_argument("--radius", type=float, default=0.03,
                   help="circle radius / sine amplitude [m; rad on a rotary axis, a joint angle] (default 0.03)")
    p.add_argument("--frequency", type=float, default=0.1, help="revolutions (or sine periods) per second [Hz] "
                   "(default 0.1: feed 18.8 mm/s, or mrad/s on a rotary axis)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="evaluated duration after the 1 s run-in [s] (default one revolution)")
    p.add_argument("--sample-time", type=float, default=1e-4, metavar="S",
                   help="controller sample time [s] (default 1e-4)")
    p.add_argument("--substeps", type=int, default=1, help="plant integration steps per sample (default 1)")
    p.add_argument("--encoder", type=float, default=5e-9, metavar="M",
                   help="encoder resolution [m; rad on a rotary axis] (default 5e-9)")
    p.add_argument("--noise", type=float, default=2e-9, metavar="M",
                   help="encoder noise std [m; rad on a rotary axis] (default 2e-9)")
    p.add_argument("--seed", type=int, default=0, help="seed of the encoder noise and of the --monte-carlo plant draw "
                   "(default 0)")
    p.add_argument("--observer", type=float, default=0.0, metavar="HZ",
                   help="disturbance-observer bandwidth [Hz] for every run (default 0: off)")
    p.add_argument("--force-limit", type=float, default=None, metavar="N",
                   help="motor force limit [N; N m on a rotary axis], > 0 (default: the plant model file's, else 400)")
    for name, (unit, meaning, ctrls) in GAINS.items():
        p.add_argument(f"--{name.replace('_', '-')}", dest=name, type=float, default=None,
                       help=f"{meaning} [{unit_help(unit)}] (default {DEFAULT_GAINS[name]:g}; {', '.join(ctrls)})")
    p.add_argument("--sweep", default=None, metavar="PARAM=START:STOP:N",
                   help=f"run --controller for N values of one gain ({', '.join(GAINS)}), log-spaced when the "
                        "range spans a decade or more; writes sweep.json and sweep.png")
    p.add_argument("--loop", default=None, metavar="LOOP.json",
                   help="loop file whose loop properties every run goes through: computational delay [samples of "
                        "this test], measurement FIR, drive gain and command saturation (not its controller, sample "
                        "grid or columns)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default validation/<controller>/); only "
                   "the command's own files (metrics.json, report.txt, overview.png, glitch_per_revolution.png, "
                   "sweep.json and sweep.png with --sweep, monte_carlo.png with --monte-carlo) are written there")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="also write the overview figure here (a .png file, as the figures in --out)")
    for axis in AXES:
        p.add_argument(f"--model-{axis}", default=None, metavar="FILE",
                       help=f"friction model file the {axis} axis' controller is designed on (its gains placed by "
                            f"its own mass, its feedforward from its own model); instead of --model "
                            f"(default fitting/gms.json)")
        p.add_argument(f"--plant-params-{axis}", default=None, metavar="FILE",
                       help=f"plant file with the {axis} axis' mass [kg] and damping [N s/m] (kg m^2, N m s/rad on a "
                            "rotary axis); instead of "
                            "--plant-params")
        p.add_argument(f"--plant-model-{axis}", default=None, metavar="FILE",
                       help=f"true plant of the {axis} axis (e.g. a *.truth.json); instead of --plant-model "
                            f"(default: the {axis} axis' design model)")
    p.add_argument("--scale-y", default=None, metavar="mass=M,friction=F",
                   help="the y axis as the x axis (or as --model-y etc. give it) with its moving mass times M and "
                        "every friction force times F, in its design model and its plant [-] (e.g. mass=0.6,"
                        "friction=0.7: 40 %% lighter, friction 30 %% lower; a factor left out is 1)")
    p.add_argument("--monte-carlo", type=int, default=None, metavar="N",
                   help="also run every controller on N >= 1 plants drawn from the true plant's file's standard "
                        "errors and correlations (--seed seeds the draw; parameters without a standard error, "
                        "or that the fit did not determine, are held fixed); adds a monte_carlo block per run to "
                        "metrics.json and monte_carlo.png")
    p.set_defaults(run=run)


AXES = ("x", "y")
"""Axes of the circle test that take files of their own."""


def parse_scale(text: str) -> tuple[float, float]:
    """``mass=0.6,friction=0.7`` -> (0.6, 0.7); a factor left out is 1; bad text raises InputError.

    Examples
    --------
    >>> parse_scale("friction=0.7")
    (1.0, 0.7)
    """
    from ident.errors import InputError

    factors = {"mass": 1.0, "friction": 1.0}
    seen = set()
    for item in text.split(","):
        name, sep, value = item.strip().partition("=")
        if not sep or name not in factors or name in seen:
            raise InputError(f"--scale-y expects mass=M,friction=F (each at most once); got {text!r}")
        try:
            factors[name] = float(value)
        except ValueError:
            raise InputError(f"--scale-y {text!r}: {name} must be a number; got {value!r}") from None
        seen.add(name)
    return factors["mass"], factors["friction"]


def axis_files(args: argparse.Namespace) -> tuple[AxisFiles, AxisFiles | None]:
    """The x axis' model, plant-params and plant-model files, and the y axis' own (None: as x).

    A per-axis option replaces the shared one for its axis; the two together are refused
    (InputError), as is nothing else.
    """
    from ident.errors import InputError
    from ident.validation.build import AxisFiles

    chosen: dict[str, list[str | None]] = {}
    for shared, default in (("model", "fitting/gms.json"), ("plant_params", None), ("plant_model", None)):
        both = getattr(args, shared)
        own = [getattr(args, f"{shared}_{axis}") for axis in AXES]
        flag = "--" + shared.replace("_", "-")
        if both is not None and any(value is not None for value in own):
            given = " and ".join(f"{flag}-{axis}" for axis, value in zip(AXES, own) if value is not None)
            raise InputError(f"{flag} sets both axes and cannot be combined with {given}; give {flag}-x and "
                             f"{flag}-y instead")
        chosen[shared] = [value if value is not None else (both if both is not None else default) for value in own]
    x, y = (AxisFiles(str(chosen["model"][i]), chosen["plant_params"][i], chosen["plant_model"][i]) for i in (0, 1))
    return x, (None if y == x else y)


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


def progress_printer() -> Callable[[int, int, str], None]:
    """A one-line progress bar on stderr; into a file or a pipe, a plain line at each tenth of
    the work and at its end (a log gets no carriage returns)."""
    shown = [-1]  # the last tenth written to a file or pipe

    def show(done: int, total: int, label: str) -> None:
        width = 20
        filled = int(width * done / total)
        if not sys.stderr.isatty():
            tenth = 10 * done // total
            if tenth != shown[0]:
                shown[0] = tenth
                print(f"{done}/{total} {label}", file=sys.stderr, flush=True)
            return
        end = "\n" if done == total else ""
        print(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {label:<16}", end=end, file=sys.stderr,
              flush=True)

    return show


def run(args: argparse.Namespace) -> int:
    """Parse, check the outputs, validate (one call), write the result folder, print the tables."""
    from ident.errors import InputError
    from ident.fileio import OutputSet, check_distinct, check_output_path
    from ident.validation.build import ScenarioOptions
    from ident.validation.gains import GAINS
    from ident.validation.run import parse_run, validate
    from ident.validation.setup import AxisScale

    parse_run(args.controller, "controller")  # before it names the output folder
    sweep = parse_sweep(args.sweep) if args.sweep else None
    out = Path(args.out if args.out is not None else Path("validation") / args.controller)
    names = ["metrics.json", "report.txt", "overview.png", "glitch_per_revolution.png"] \
        + (["sweep.json", "sweep.png"] if sweep else []) + (["monte_carlo.png"] if args.monte_carlo is not None else [])
    x, y = axis_files(args)
    scale = parse_scale(args.scale_y) if args.scale_y is not None else None
    axes_files = [x] if y is None else [x, y]
    inputs = [p for f in axes_files for p in (f.model, f.plant_params, f.plant_model)] + [args.reference, args.loop]
    inputs = [p for p in inputs if p]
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
    scale_y = None if scale is None else AxisScale(*scale)
    run_ = validate(x.model, args.controller, args.compare, args.feedforward, gains, options,
                    plant_params=x.plant_params, plant_model=x.plant_model, baseline=args.baseline,
                    sweep=sweep, progress=progress_printer(), y=y, scale_y=scale_y, monte_carlo=args.monte_carlo,
                    loop=args.loop)
    # The saved report's warnings in the words printed (the command's flags).
    from dataclasses import replace

    from ident.cli.flags import to_flags

    run_ = replace(run_, warnings=tuple(to_flags("validate", w) for w in run_.warnings))
    # The figures are drawn at once, in child processes where fork exists, the last one here; the
    # overview with the small glitch figure alone in turn (drawn_in_children).
    from ident.validation.run import drawn_in_children

    written = run_.files()
    figures = [name for name, content in written.items() if not isinstance(content, str)]
    with OutputSet(background=drawn_in_children(figures + (["--plot"] if args.plot else []))) as files:
        for name, content in written.items():
            if isinstance(content, str):
                files.add_text(out / name, content)
            else:
                files.add_figure_builder(out / name, content)
        if args.plot:
            files.add_figure_builder(args.plot, run_.result.plot)
        report = run_.report()
        files.commit()
    print(report)
    print(f"metrics -> {out / 'metrics.json'}")
    if args.plot:
        print(f"wrote {args.plot}")
    # Files a run of other options writes, left in the folder from an earlier run: say so (never deleted).
    from ident.validation.run import OPTIONAL_FILES

    earlier = [name for name in OPTIONAL_FILES if name not in written and (out / name).exists()
               and not (args.plot and Path(args.plot).resolve() == (out / name).resolve())]
    if earlier:
        print(f"note: {', '.join(earlier)} in {out} {'is' if len(earlier) == 1 else 'are'} of an earlier run "
              "(this run wrote none), left as it was")
    return 0
