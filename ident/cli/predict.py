"""``ident predict``: a model file's force along a record (friction, position force, total)."""

from __future__ import annotations

import argparse

from ident.cli.common import add_data_options, add_plot_option, check_outputs, parse_columns, record_line

DESCRIPTION = """\
Drive a model file's friction model along a record and write its force: each sample advances
the model one step at that sample's velocity (the record's 'velocity' column when present, else
the backward differences of the position) over the interval from the previous sample; the
position force g(x) of the model file (cogging, a tabulated force; zero without one) is added at
the record's position. The record needs 'time' and 'position'; it is read as the fit commands read
it, so the EMPS MAT files and the tribometer record are recognised without --column (the
tribometer's friction with the sign of the velocity, its loaded part only). When it has a
'friction' column, the NRMSE ||friction - column|| / ||column - mean|| of the friction part is
printed first (a generated record's friction column is the friction without the position
force), then, for a model with a position force, the total's against it (which then measures
g(x)); without one, the total's against its 'force' column.

output columns (CSV): time [s], position [m], velocity [m/s], friction [N], position_force [N],
total [N] (total = friction + position_force)
"""

EPILOG = "exit codes: 0 done, 1 a computation failed, 2 bad usage or bad input (a record without position)"


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``predict``."""
    p = subparsers.add_parser(
        "predict", help="a model file's friction and position force along a record, with its NRMSE",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", metavar="MODEL", help="model file (JSON) of any registered model")
    p.add_argument("data", metavar="DATA", help="record: contract CSV or MATLAB .mat with time and position")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="CSV of time, position, velocity, friction, position_force, total (default: none)")
    add_plot_option(p)
    add_data_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Read, predict, write, print."""
    from ident.errors import InputError

    if args.out and not str(args.out).lower().endswith(".csv"):
        raise InputError(f"--out {args.out}: expected a .csv file name")
    check_outputs(args, inputs=[args.model, args.data])
    from ident.fileio import OutputSet
    from ident.modelfile import read_model
    from ident.validation.predict import load_prediction_record, predict

    model_file = read_model(args.model)
    if model_file.model is None:
        raise InputError(f"{args.model}: a {model_file.name!r} model file has no friction model to predict with")
    from ident.units import check_same_axis

    record = load_prediction_record(args.data, parse_columns(args.column) or None, args.force_gain,
                                    "rotary" if args.rotary else None)
    axis = record.meta.get("axis", "linear")
    force = record.values.get("force")
    print(record_line(args.data, record.describe(), record["position"], force, axis)
          + ("" if axis == "linear" else f", {axis} axis"), flush=True)
    check_same_axis(model_file.axis, axis, str(args.model), str(args.data))
    result = predict(model_file.model, record, model_source=str(args.model), axis=axis)
    outputs = OutputSet()
    if args.out:
        outputs.add_text(args.out, result.csv_text())
    if args.plot:
        from ident.report.figures import add_figure

        add_figure(outputs, result.plot(), args.plot)
    print(result.report())
    outputs.commit()
    for path in (args.out, args.plot):
        if path:
            print(f"wrote {path}")
    return 0
