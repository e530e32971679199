"""``ident validate``: closed-loop validation of controllers on the identified model."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
from pathlib import Path

CONTROLLER_HELP = "pid, smc (ideal sign), smc-pseudo (s/(|s|+delta)), smc-sat (boundary layer sat(s/phi))"


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    from ident.validation.scenario import DEFAULT_GAINS, GAINS

    p = sub.add_parser(
        "validate",
        help="run controllers on the identified model in closed loop (circle test) and compare them",
        description="Closed-loop validation: the identified friction model as the plant of a two-axis "
                    "circle test (R 30 mm, 0.1 Hz by default, 10 kHz controllers, 5 nm encoder). Writes "
                    "metrics.json (keyed by run label) and figures to --out.",
    )
    p.add_argument("--model", default="fitting/gms.json", help="friction model file the controllers are designed on "
                   "(default fitting/gms.json; static, LuGre, Dahl files work too)")
    p.add_argument("--plant-params", default="fitting/plant.json", metavar="FILE",
                   help="plant file with mass [kg] and damping [N s/m] (default fitting/plant.json; when missing, "
                        "the model file's mass, else the default axis)")
    p.add_argument("--plant-model", default=None, metavar="FILE",
                   help="true plant to run against (e.g. a *.truth.json): validation under model mismatch "
                        "(default: the design model itself)")
    p.add_argument("--controller", required=True, choices=["pid", "smc", "smc-pseudo", "smc-sat"], help=CONTROLLER_HELP)
    p.add_argument("--compare", nargs="+", default=[], metavar="CTRL",
                   help="more runs on the same scenario; append +ff for friction feedforward (e.g. smc-pseudo+ff)")
    p.add_argument("--feedforward", default="none", choices=["none", "static", "gms"],
                   help="friction feedforward of --controller and of the +ff runs: static map at the reference "
                        "velocity, or the dynamic model driven by the reference (default none; +ff runs use gms "
                        "for a dynamic model, static otherwise)")
    p.add_argument("--baseline", default=None, metavar="LABEL",
                   help="run the glitch reductions refer to (default pid when among the runs, else the first)")
    p.add_argument("--reference", default="circle", metavar="circle|sine|FILE.csv",
                   help="circle test, one-axis sine, or a CSV with time and position (and y) columns [m]")
    p.add_argument("--radius", type=float, default=0.03, help="circle radius / sine amplitude [m] (default 0.03)")
    p.add_argument("--frequency", type=float, default=0.1, help="revolutions (or sine periods) per second [Hz] "
                   "(default 0.1: feed 18.8 mm/s)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="evaluated duration after the 1 s run-in [s] (default one revolution)")
    p.add_argument("--sample-time", type=float, default=1e-4, metavar="S", help="controller sample time [s] (default 1e-4)")
    p.add_argument("--substeps", type=int, default=1, help="plant integration steps per sample (default 1)")
    p.add_argument("--encoder", type=float, default=5e-9, metavar="M", help="encoder resolution [m] (default 5e-9)")
    p.add_argument("--noise", type=float, default=2e-9, metavar="M", help="encoder noise std [m] (default 2e-9)")
    p.add_argument("--seed", type=int, default=0, help="seed of the encoder noise (default 0)")
    p.add_argument("--observer", type=float, default=0.0, metavar="HZ",
                   help="disturbance-observer bandwidth [Hz] for every run (default 0: off)")
    p.add_argument("--force-limit", type=float, default=None, metavar="N", help="motor force limit [N] (default 400)")
    for name, (unit, meaning, ctrls) in GAINS.items():
        p.add_argument(f"--{name}", type=float, default=None,
                       help=f"{meaning} [{unit}] (default {DEFAULT_GAINS[name]:g}; {', '.join(ctrls)})")
    p.add_argument("--sweep", default=None, metavar="PARAM=START:STOP:N",
                   help=f"run --controller for N values of one gain ({', '.join(GAINS)}), log-spaced when the "
                        "range spans a decade or more; writes sweep.json and sweep.png")
    p.add_argument("--out", default=None, help="output folder (default validation/<controller>/)")
    p.add_argument("--plot", default=None, metavar="FILE", help="also write the overview figure here")
    p.set_defaults(run=run)


def parse_sweep(text: str):
    """``K=10:80:8`` -> ("K", values); bad text raises InputError.

    Examples
    --------
    >>> parse_sweep("K=10:40:4")[1].tolist()
    [10.0, 20.0, 30.0, 40.0]
    """
    import numpy as np

    from ident.errors import InputError
    from ident.validation.scenario import GAINS

    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or name not in GAINS or len(parts) != 3:
        raise InputError(f"--sweep expects PARAM=START:STOP:N with PARAM one of {', '.join(GAINS)}; got {text!r}")
    try:
        start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise InputError(f"--sweep {text!r}: START and STOP must be numbers and N an integer") from None
    if n < 2 or start <= 0 or stop <= 0:
        raise InputError(f"--sweep {text!r}: expected positive START, STOP and N >= 2")
    values = np.geomspace(start, stop, n) if max(start, stop) / min(start, stop) >= 10 else np.linspace(start, stop, n)
    return name, values


def write_folder(target: Path, files: dict[str, object]) -> None:
    """Write every file into a temporary sibling folder, then swap it into place."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        for name, content in files.items():
            path = tmp / name
            if isinstance(content, str):
                path.write_text(content, encoding="utf-8")
            else:  # a matplotlib figure
                content.savefig(path, dpi=110)
        old = None
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
            os.replace(target, old / target.name)
        os.replace(tmp, target)
        if old is not None:
            shutil.rmtree(old)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def _specs(args: argparse.Namespace, gains: dict, design_is_dynamic: bool):
    from ident.errors import InputError
    from ident.validation.scenario import CONTROLLERS, RunSpec

    ff_default = args.feedforward if args.feedforward != "none" else ("gms" if design_is_dynamic else "static")
    specs = [RunSpec(args.controller, args.feedforward, gains)]
    for item in args.compare:
        name, plus, _ = item.partition("+")
        if name not in CONTROLLERS or (plus and item != name + "+ff"):
            raise InputError(f"--compare {item!r}: expected one of {', '.join(CONTROLLERS)}, optionally with +ff")
        specs.append(RunSpec(name, ff_default if plus else "none", gains))
    labels = [s.label for s in specs]
    if len(set(labels)) != len(labels):
        raise InputError(f"--compare: each run must appear once; got {', '.join(labels)}")
    return specs


def build_scenario(args: argparse.Namespace):
    """Design model, plant and scenario from the arguments (shared with ``demo``)."""
    import numpy as np

    from ident.errors import InputError
    from ident.validation.references import circle_reference, reference_from_samples, sine_reference
    from ident.validation.scenario import Scenario
    from ident.validation.setup import design_from_files, plant_from_design, plant_from_file

    for flag in ("sample_time", "radius", "frequency"):
        if not getattr(args, flag) > 0:
            raise InputError(f"--{flag.replace('_', '-')} must be positive; got {getattr(args, flag)!r}")
    if args.encoder < 0 or args.noise < 0 or args.observer < 0:
        raise InputError("--encoder, --noise and --observer must be >= 0")
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration must be positive; got {args.duration!r}")
    design = design_from_files(args.model, args.plant_params)
    if args.plant_model:
        plant, plant_note = plant_from_file(args.plant_model, args.plant_params, args.force_limit)
    else:
        plant, plant_note = plant_from_design(design, args.force_limit), "the design model (no mismatch)"
    periods = 1.0 if args.duration is None else args.duration * args.frequency
    if args.reference == "circle":
        ref = circle_reference(args.radius, args.frequency, args.sample_time, periods)
    elif args.reference == "sine":
        ref = sine_reference(args.radius, args.frequency, args.sample_time, periods)
    else:
        from ident.data.loaders import load_record

        data = load_record(args.reference)
        t = np.arange(data.time[0], data.time[-1], args.sample_time)
        x = np.interp(t, data.time, data.position)
        ref = reference_from_samples(t - t[0], x, None)
        if not ref.reversals:
            raise InputError(f"{args.reference}: the reference has no reversals to evaluate")
    window = 1.0 / (16 * args.frequency)
    scenario = Scenario(reference=ref, plant=plant, design=design, sample_time=args.sample_time,
                        substeps=args.substeps, encoder_resolution=args.encoder, position_noise=args.noise,
                        observer_bandwidth_hz=args.observer, seed=args.seed, glitch_window=window)
    return scenario, plant_note


def run(args: argparse.Namespace) -> int:
    """Build the scenario, run the controllers, write metrics and figures, print the table."""
    import numpy as np

    from ident.errors import InputError
    from ident.models.dynamic import _Dynamic
    from ident.report.validation_plots import plot_sweep
    from ident.validation.scenario import GAINS, RunSpec, print_progress, run_validation

    gains = {name: getattr(args, name) for name in GAINS if getattr(args, name) is not None}
    for name, value in gains.items():
        if not value > 0:
            raise InputError(f"--{name} must be positive [{GAINS[name][0]}]; got {value!r}")
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        raise InputError(f"--plot {args.plot}: validate writes a .png figure")
    sweep_values = parse_sweep(args.sweep) if args.sweep else None
    if sweep_values and args.controller not in GAINS[sweep_values[0]][2]:
        raise InputError(f"--sweep {sweep_values[0]} does not apply to {args.controller} (it applies to "
                         f"{', '.join(GAINS[sweep_values[0]][2])})")
    scenario, plant_note = build_scenario(args)
    design = scenario.design
    specs = _specs(args, gains, isinstance(design.friction, _Dynamic))
    print(f"design model: friction from {design.sources['friction']}, mass {design.mass:g} kg and damping "
          f"{design.damping:g} N s/m from {design.sources['mass and damping']}")
    print(f"plant: {plant_note}")
    ref = scenario.reference
    print(f"reference: {ref.kind}, {len(ref.reversals)} reversals evaluated, {ref.t[-1]:.1f} s at "
          f"{1 / scenario.sample_time:.0f} Hz")
    try:
        result = run_validation(scenario, specs, args.baseline, progress=print_progress)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    print(result.report())
    files: dict[str, object] = {
        "metrics.json": json.dumps(result.to_dict(), indent=2) + "\n",
        "report.txt": result.report() + "\n",
        "overview.png": result.plot(),
    }
    if sweep_values:
        name, values = sweep_values
        base = specs[0]
        sweep_specs = [RunSpec(base.controller, base.feedforward, {**base.gains, name: float(v)},
                               name=f"{name}={v:.4g}") for v in values]
        print(f"sweep of {name} over {len(values)} values:")
        sweep = run_validation(scenario, sweep_specs, progress=print_progress)
        print(sweep.report())
        table = {k: np.array([getattr(r.metrics, k) for r in sweep.runs.values()])
                 for k in ("glitch_mean", "rms_error", "chattering")}
        files["sweep.json"] = json.dumps({"parameter": name, "unit": GAINS[name][0], "values": values.tolist(),
                                          "runs": sweep.to_dict()}, indent=2) + "\n"
        files["sweep.png"] = plot_sweep(values, table, name, GAINS[name][0])
    out = Path(args.out or Path("validation") / args.controller)
    write_folder(out, files)
    if args.plot:
        from ident.fileio import atomic_write

        png = (out / "overview.png").read_bytes()
        atomic_write(args.plot, lambda tmp: tmp.write_bytes(png))
    print(f"metrics -> {out / 'metrics.json'}")
    return 0
