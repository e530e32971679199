"""``ident generate``: simulated identification records with their truth files."""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ident.cli.common import add_plot_option, check_finite_document, check_outputs
from ident.fileio import OutputSet, check_distinct, check_output_path

if TYPE_CHECKING:  # pragma: no cover
    from ident.data.dataset import Dataset

DEFAULT_FILES = {"constant-velocity": "constant_velocity.csv", "presliding": "presliding.csv",
                 "presliding-heldout": "presliding_heldout.csv", "frf": "frf.csv"}
AXES = ("default", "realistic")


def default_file(experiment: str, axis: str) -> str:
    """File name of an experiment's record: ``frf.csv``, or ``realistic_frf.csv`` for the realistic axis."""
    return DEFAULT_FILES[experiment] if axis == "default" else f"{axis}_{DEFAULT_FILES[experiment]}"


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    p = sub.add_parser(
        "generate",
        help="simulate identification records (constant-velocity, presliding, presliding-heldout, frf, or all) on "
             "a simulated axis",
        description="Simulate identification records of the default illustrative axis (or, with --axis realistic, "
                    "of a realistic linear-motor axis) in closed loop and write each as a contract CSV plus "
                    "FILE.truth.json (the true model in model-file format).",
    )
    p.add_argument("experiment", choices=[*DEFAULT_FILES, "all"],
                   help="which record (presliding-heldout: other reversals and speeds, for --validate-on); "
                        "'all' writes every one into the --out folder")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="CSV file to write (default data/<experiment>.csv); with 'all', a folder (default data/)")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise and the multisine phases (default 0)")
    p.add_argument("--axis", choices=AXES, default="default",
                   help="which simulated axis: 'default' (the illustrative axis, simulated with the project's "
                        "GMS model) or 'realistic' (another simulator: direction-dependent friction, a spread of "
                        "160 pre-sliding elements, cogging, a 600 Hz current loop, the position logged one "
                        "sample late, 10 nm encoder, drift; files realistic_<experiment>.csv) (default default)")
    p.add_argument("--without", default=None, metavar="ARTIFACT[,ARTIFACT...]",
                   help="with --axis realistic: switch these artifacts off, among asymmetry, spread, cogging, "
                        "current-loop, delay, quantisation, noise, drift (e.g. --without cogging,drift), to see "
                        "what each costs a fit (default none)")
    p.add_argument("--plan", default=None, metavar="FILE.csv",
                   help="run this plan (from 'ident plan', of the same kind) instead of the default record, on "
                        "the default axis, the realistic one (--axis realistic, with --without) or --truth's; "
                        "needs --out")
    p.add_argument("--truth", default=None, metavar="MODEL.json",
                   help="with --plan: simulate the axis of this model file (friction, and mass, damping, force "
                        "limit where it has them) [the default axis]")
    p.add_argument("--rotary", action="store_true",
                   help="write the record as that of a rotary axis (a joint): the same numbers in rad, rad/s, N m "
                        "and kg m^2 (headers 'position [rad]', 'force [N m]'...; the truth file has \"axis_kind\": "
                        "\"rotary\")")
    add_plot_option(p)
    p.set_defaults(run=run)


def truth_path(csv_path: Path) -> Path:
    """``data/frf.csv`` -> ``data/frf.truth.json``."""
    return csv_path.with_name(csv_path.stem + ".truth.json")


def position_span(dataset: Dataset) -> str:
    """The summary line's position range, in mm (mrad on a rotary axis), without a negative zero.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> import numpy as np
    >>> position_span(NS(position=np.array([-1e-9, 0.0657]), axis="rotary"))
    'position 0.000..65.700 mrad'
    """
    from ident.units import render_unit

    lo, hi = (f"{v * 1e3:.3f}" for v in (dataset.position.min(), dataset.position.max()))
    lo, hi = (text.lstrip("-") if float(text) == 0.0 else text for text in (lo, hi))
    return f"position {lo}..{hi} {render_unit('mm', dataset.axis)}"


def _write_record(dataset: Dataset, comments: list[str], tmp: Path) -> None:
    from ident.data.loaders import write_csv

    write_csv(dataset, tmp, comments=comments)


def _write_truth(document: dict[str, Any], tmp: Path) -> None:
    from ident.modelfile import write_model

    write_model(tmp, document)


def without_artifacts(text: str | None, axis: str) -> tuple[str, ...]:
    """The artifacts ``--without`` names (InputError for a name not among the realistic axis', or
    without ``--axis realistic``).

    Examples
    --------
    >>> without_artifacts("cogging, drift", "realistic")
    ('cogging', 'drift')
    >>> without_artifacts(None, "default")
    ()
    """
    from ident.data.realistic import ARTIFACTS
    from ident.errors import InputError

    if text is None:
        return ()
    if axis != "realistic":
        raise InputError(f"--without applies with --axis realistic only (the default axis has no artifacts to "
                         f"switch off); got --axis {axis}")
    names = tuple(dict.fromkeys(part.strip() for part in text.split(",") if part.strip()))
    unknown = [name for name in names if name not in ARTIFACTS]
    if unknown or not names:
        raise InputError(f"--without {text}: expected artifacts among {', '.join(ARTIFACTS)}, separated by commas")
    return names


def run(args: argparse.Namespace) -> int:
    """Generate, commit every CSV + truth file (and the figure) together, print a summary."""
    from ident.errors import InputError

    artifacts = without_artifacts(args.without, args.axis)
    if args.plan is not None or args.truth is not None:
        from ident.cli.plan import run_generate_plan

        if args.axis != "default" and args.truth is not None:
            raise InputError(f"--axis {args.axis} and --truth name two axes: a plan runs on the default axis, on "
                             "the realistic one (--axis realistic) or on the --truth model file")
        if args.rotary:
            raise InputError("--rotary does not apply with --plan: the plan's units (and the --truth model "
                             "file's axis) say it")

        return run_generate_plan(args, artifacts)
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: expected a non-negative integer")
    names = list(DEFAULT_FILES) if args.experiment == "all" else [args.experiment]
    if args.experiment == "all":
        folder = Path(args.out or "data")
        if folder.suffix:
            raise InputError(f"--out {folder}: with 'all' --out names a folder, not a file")
        files = {name: default_file(name, args.axis) for name in names}
        targets = {name: folder / files[name] for name in names}
        written = [n for name in names for n in (files[name], truth_path(Path(files[name])).name)]
        check_outputs(args, inputs=(), out=str(folder), folder=True, names=written)
        if args.plot:
            check_distinct({"--plot": args.plot, **{f"--out {n}": folder / n for n in written}})
    else:
        target = Path(args.out or Path("data") / default_file(args.experiment, args.axis))
        if target.suffix.lower() != ".csv":
            raise InputError(f"--out {target}: expected a .csv file name")
        targets = {args.experiment: target}
        check_outputs(args, inputs=(), out=str(target))
        check_output_path(truth_path(target), flag="--out (truth file)")
    from ident.data.generators import generate, record_header
    from ident.data.realistic import RealisticAxis, realistic_header, realistic_record

    outputs = OutputSet()
    experiments = []
    lines = []
    for name in names:
        if args.axis == "realistic":
            exp = realistic_record(name, RealisticAxis().without(*artifacts), seed=args.seed)
            comments = realistic_header(name, args.seed, artifacts)
        else:
            exp = generate(name, seed=args.seed)
            comments = record_header(name, args.seed)
        if args.rotary:
            exp = exp.on_axis("rotary")
            comments[1] = ("units of a rotary axis (the same numbers): time s, position rad, force N m, reference "
                           "rad, friction N m; inertia in kg m^2")
        csv_path = targets[name]
        comments.append(f"truth: {truth_path(csv_path).name}")
        check_finite_document(exp.truth, truth_path(csv_path))
        outputs.add_writer(csv_path, partial(_write_record, exp.dataset, comments))
        outputs.add_writer(truth_path(csv_path), partial(_write_truth, exp.truth))
        d = exp.dataset
        from ident.units import unit_system

        u = unit_system(d.axis)
        lines.append(f"{name}: {d.describe()}, "
                     f"{position_span(d)}, "
                     f"|force| <= {abs(d.force).max():.1f} {u.force} -> {csv_path} (+ {truth_path(csv_path).name})")
        experiments.append(exp)
    if args.plot:
        from ident.report.figures import add_figure, plot_experiments

        add_figure(outputs, plot_experiments(experiments), args.plot)
    outputs.commit()
    for line in lines:
        print(line)
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
