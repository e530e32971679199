"""``ident export``: a model file's friction model as dependency-free C99 for a real-time target."""

from __future__ import annotations

import argparse

DESCRIPTION = """\
Write the friction model of a model file as C99 (libm only) for a drive's real-time loop:
DIR/ident_friction.h and DIR/ident_friction.c with

  ident_friction_state s;                          fixed-size state, no allocation
  void ident_friction_init(ident_friction_state *s);   at rest, no pre-sliding memory
  double ident_friction_step(ident_friction_state *s, double velocity, double dt);

which returns the friction force [N] after a step of dt [s] at constant velocity [m/s]: the
step kernel of the simulation engine, with the model's parameters as constant data, so the
numbers are those of the model in friction-ident. The header states the step's bound
(operations, libm calls, cycles). Every registered model (static maps, direction-dependent
ones included, Dahl, LuGre, Maxwell-slip, GMS, bristle) can be exported.

A model file of a rotary axis (a joint; "axis_kind": "rotary", e.g. fitted on a record with
--rotary) exports the same code and numbers, its comments in the joint's units: velocity
[rad/s], friction torque [N m], angle [rad], and the parameters' units (N m/rad...).
"""

EPILOG = "exit codes: 0 done, 2 bad usage or bad input (not a friction model file, --out not a folder)"


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``export``."""
    p = subparsers.add_parser(
        "export", help="write a model file's friction model as C99 (.h + .c) for a real-time target",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", metavar="MODEL.json", help="model file of a friction model (fit-static, fit-gms, truth)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder to write ident_friction.h and ident_friction.c into (created if missing)")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="also write a figure of the exported step's friction (against velocity, and along a slow "
                        "pre-sliding cycle) here (png, svg or pdf)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the folder, read the model file, generate (one call), write both files together, print."""
    from pathlib import Path

    from ident.cli.common import check_outputs
    from ident.errors import InputError
    from ident.export import HEADER_NAME, SOURCE_NAME, export_c
    from ident.fileio import OutputSet
    from ident.modelfile import read_model

    check_outputs(args, inputs=[args.model], folder=True, names=[HEADER_NAME, SOURCE_NAME])
    model_file = read_model(args.model)
    if model_file.model is None:
        raise InputError(f"{args.model}: a {model_file.name!r} model file has no friction model to export; "
                         "give a fit-static, fit-gms or truth model file")
    try:
        result = export_c(model_file.model, source=Path(args.model).name, axis=model_file.axis)
    except InputError as exc:
        raise InputError(f"{args.model}: {exc}") from None
    out = Path(args.out)
    files = OutputSet()
    for name, text in result.files().items():
        files.add_text(out / name, text)
    if args.plot:
        from ident.report.figures import add_figure

        add_figure(files, result.plot(), args.plot)
    files.commit()
    print(result.report())
    for name in result.files():
        print(f"wrote {out / name}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
