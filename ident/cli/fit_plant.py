"""``ident fit-plant``: FRF of the axis (H1, coherence) and its mass and damping."""

from __future__ import annotations

import argparse
import os

from ident.cli.common import (
    add_data_options,
    add_plot_option,
    check_outputs,
    data_axis,
    load_data,
    parameter_rows,
    parse_columns,
    write_result,
)

DEFAULT_OUT = "fitting/plant.json"
DEFAULT_STATIC = "fitting/static.json"

DESCRIPTION = """\
Estimate the frequency response from motor force to position (H1 = S_fx / S_ff, Welch
averages, with coherence) on the part of the record where the axis moves one way, and fit
1/(mass s^2 + damping s) behind a zero-order hold (plus a pure delay) to the coherent
points. Excite with a multisine riding on a constant-velocity move: an axis that reverses
sees pre-sliding friction, which biases the FRF (mass typically 10-30 % low); reversals are
detected and reported.

The FRF sees damping + F_ss'(v0), the friction slope at the move's speed; with a static
model file (--static, default fitting/static.json when it exists) that slope is subtracted,
so the model file holds the plant's own damping.
"""


def _epilog() -> str:
    from ident.models.plant import PLANT_PARAMETERS

    rows = [s for s in PLANT_PARAMETERS if s.name in ("mass", "damping")]
    lines = ["parameters:"]
    lines += parameter_rows([*((s.name, s.unit, s.description) for s in rows), (
        "delay", "s", "delay between recorded force and position (fit section of the file): a pure delay shows in "
        "full; a first-order lag of the drive (a current loop) only in part, the mass taking the rest (a 0.27 ms lag "
        "on a 3-200 Hz multisine: a delay of 0.09 ms and a mass 0.6 % higher)")])
    lines += ["", "exit codes: 0 done, 1 the fit failed, 2 bad usage or bad input"]
    return "\n".join(lines)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``fit-plant``."""
    p = subparsers.add_parser(
        "fit-plant", help="fit the plant's mass and damping to the FRF of a force excitation",
        description=DESCRIPTION, epilog=_epilog,  # type: ignore[arg-type]  # built when help is shown (it loads the models)
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", metavar="DATA", help="record of a force excitation: contract CSV or MATLAB .mat")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="FILE", help=f"model file to write [{DEFAULT_OUT}]")
    p.add_argument("--static", default=None, metavar="FILE",
                   help=f"static friction model file whose slope is subtracted from the damping, and its "
                        f"position force g(x) [N], if it has one, from the force "
                        f"[{DEFAULT_STATIC} if it exists; 'none' to keep the apparent damping]")
    p.add_argument("--nperseg", type=int, default=None, metavar="N",
                   help="Welch segment length in samples (default: a power of two giving >= 6 segments)")
    p.add_argument("--min-coherence", type=float, default=0.9, metavar="C",
                   help="lowest coherence of a fitted FRF point [0.9]")
    p.add_argument("--no-delay", action="store_true", help="do not fit a pure delay")
    p.add_argument("--integration-allowance", action="store_true",
                   help="the record comes from a simulator that steps the damping within a sample: the mass's "
                        "standard error takes c T / (2 sqrt 3) in quadrature, c the apparent damping [kg; kg m^2 on "
                        "a rotary axis] (off: a drive's damping acts continuously)")
    add_plot_option(p)
    add_data_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Load, fit, write, print."""
    static_path = args.static
    if static_path is None and os.path.exists(DEFAULT_STATIC):
        static_path = DEFAULT_STATIC
    check_outputs(args, inputs=[args.data, static_path if static_path and static_path.lower() != "none" else None])
    from ident.errors import InputError
    from ident.fitting.plant import fit_plant
    from ident.modelfile import read_model
    from ident.models.position import split_position

    static = position_force = None
    if static_path and static_path.lower() != "none":
        model_file = read_model(static_path)
        static = None if model_file.model is None else model_file.model.static
        position_force = None if model_file.model is None else split_position(model_file.model)[1]
        if static is None or not hasattr(static, "force"):
            raise InputError(f"{static_path}: a {model_file.name!r} model file has no static friction map; "
                             "give a fit-static or fit-gms model file")
    else:
        static_path = ""
    if args.nperseg is not None and args.nperseg < 32:
        raise InputError(f"The 'nperseg' parameter must be an int >= 32. Got {args.nperseg} instead.")
    columns = parse_columns(args.column)
    dataset = load_data(args.data, columns, args.force_gain, data_axis(args))
    if static is not None:
        from ident.units import check_same_axis

        named = static_path if args.static is not None else (f"{static_path} (the default: pass --static FILE, or "
                                                              "--static none)")
        check_same_axis(model_file.axis, dataset.axis, named, args.data)
    result = fit_plant(dataset, static=static, static_source=static_path, nperseg=args.nperseg,
                       min_coherence=args.min_coherence, fit_delay=not args.no_delay,
                       integration_allowance=args.integration_allowance, position_force=position_force)
    write_result(args.out, result.to_dict(), result.report(), result.plot if args.plot else None, args.plot)
    return 0
