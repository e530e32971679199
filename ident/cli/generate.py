"""``ident generate``: simulated identification records with their truth files."""

from __future__ import annotations

import argparse
from pathlib import Path

from ident.cli.common import add_plot_option, check_plot

DEFAULT_FILES = {"constant-velocity": "constant_velocity.csv", "presliding": "presliding.csv",
                 "presliding-heldout": "presliding_heldout.csv", "frf": "frf.csv"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    p = sub.add_parser(
        "generate",
        help="simulate identification records (constant-velocity, presliding, frf) on the default axis",
        description="Simulate identification records of the default illustrative axis in closed loop and write "
                    "each as a contract CSV plus FILE.truth.json (the true model in model-file format).",
    )
    p.add_argument("experiment", choices=[*DEFAULT_FILES, "all"],
                   help="which record (presliding-heldout: other reversals and speeds, for --validate-on); 'all' writes "
                        "every one into the --out folder")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="CSV file to write (default data/<experiment>.csv); with 'all', a folder (default data/)")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise and the multisine phases (default 0)")
    add_plot_option(p)
    p.set_defaults(run=run)


def truth_path(csv_path: Path) -> Path:
    """``data/frf.csv`` -> ``data/frf.truth.json``."""
    return csv_path.with_name(csv_path.stem + ".truth.json")


def run(args: argparse.Namespace) -> int:
    """Generate, write CSV + truth file, print a summary."""
    check_plot(args)
    from ident.data.generators import generate
    from ident.data.loaders import write_csv
    from ident.errors import InputError
    from ident.modelfile import write_model

    names = list(DEFAULT_FILES) if args.experiment == "all" else [args.experiment]
    if args.experiment == "all":
        folder = Path(args.out or "data")
        if folder.suffix:
            raise InputError(f"--out {folder}: with 'all' --out names a folder, not a file")
        targets = {name: folder / DEFAULT_FILES[name] for name in names}
    else:
        target = Path(args.out or Path("data") / DEFAULT_FILES[args.experiment])
        if target.suffix.lower() != ".csv":
            raise InputError(f"--out {target}: expected a .csv file name")
        targets = {args.experiment: target}
    experiments = []
    for name in names:
        exp = generate(name, seed=args.seed)
        csv_path = targets[name]
        comments = [
            f"friction-ident generated record: {name}, seed {args.seed}",
            "units: time s, position m (encoder, quantised), force N (motor force with noise), reference m, "
            "friction N (true friction)",
            f"truth: {truth_path(csv_path).name}",
        ]
        write_csv(exp.dataset, csv_path, comments=comments)
        write_model(truth_path(csv_path), exp.truth)
        d = exp.dataset
        print(f"{name}: {d.n_samples} samples, {d.duration:.1f} s at {1 / d.sample_time:.0f} Hz, "
              f"position {d.position.min() * 1e3:.3f}..{d.position.max() * 1e3:.3f} mm, "
              f"|force| <= {abs(d.force).max():.1f} N -> {csv_path} (+ {truth_path(csv_path).name})")
        experiments.append(exp)
    if args.plot:
        from ident.report.figures import plot_experiments, save_figure

        save_figure(plot_experiments(experiments), args.plot)
        print(f"plot -> {args.plot}")
    return 0
