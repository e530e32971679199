"""``ident fit-gms``: GMS elements from the virgin curve, C, time-domain refinement, comparison."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from ident.data.dataset import Dataset
    from ident.modelfile import ModelFile

from ident.cli.common import (
    add_data_options,
    add_plot_option,
    check_outputs,
    data_axis,
    load_data,
    parse_columns,
    write_result,
)

DEFAULT_DATA = "data/presliding.csv"
DEFAULT_HELD_OUT = "data/presliding_heldout.csv"
DEFAULT_STATIC = "fitting/static.json"
DEFAULT_OUT = "fitting/gms.json"

DESCRIPTION = """\
Identify a Generalized Maxwell-Slip model (force-state form, docs/models.md) from a pre-sliding record:

  1. friction = force - mass a - offset (mass and offset from the static model file or --mass),
     force and position low-passed zero-phase at the same cut-off
  2. reversals by a hysteresis detector; a virgin-curve estimate from every branch (Masing rule,
     loading from rest directly), Stribeck-corrected, pooled with its spread
  3. knots-and-slopes fit of the pooled curve (bounded, scaled NLP, casadi/ipopt, three starts);
     --elements auto picks N at the knee of the residual curve; k_i, W_i, alpha_i from the knots
  1b. with --delay/--lag: the force that acted at each position sample in place of the logged
     command (delay and first-order lag undone; auto: estimated from the record's force balance
     with the GMS of two fit rounds), reported and stored in the model file's fit block
  4. C by a 1-D search, then k_i, W_i, C refined together by time-domain least squares
     (exact Jacobian of the kernel's recursion for its switching pattern, the pattern re-read
     at every evaluation; Gauss-Newton trust region on thinned rows, then on all rows)
  5. NRMSE of the friction predicted from the measured displacement, on the record and on
     --validate-on FILE; LuGre (sigma_0, sigma_1) and Dahl (sigma_0, delta_d) fitted on the same
     record and compared with the GMS and the static model

sum W is the static model's F_s. The model file (k, alpha, W, C and the static parameters, with
standard errors) is written atomically.
"""

EPILOG = """\
exit codes: 0 done, 1 a fit failed, 2 bad usage or bad input (missing static model, no reversals,
no pre-sliding range, more elements than the data support)
examples:
  ident generate all && ident fit-static data/constant_velocity.csv && \\
    ident fit-plant data/frf.csv && ident fit-gms
  ident fit-gms data/tribometer/test_data_2.txt --static fitting/tribometer_static.json
    (mass 0: the rig measures friction directly)
"""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``fit-gms``."""
    p = subparsers.add_parser(
        "fit-gms", help="identify the GMS model (virgin curve, elements, C) and compare with LuGre/Dahl",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", metavar="DATA", nargs="?", default=None,
                   help=f"pre-sliding record: contract CSV, MATLAB .mat or the tribometer file [{DEFAULT_DATA}]")
    p.add_argument("--static", default=DEFAULT_STATIC, metavar="FILE",
                   help=f"static model file from `ident fit-static` (sets F_s = sum W, s(v), mass, offset) "
                        f"[{DEFAULT_STATIC}]")
    p.add_argument("--elements", default="auto", metavar="N|auto",
                   help="number of Maxwell-slip elements, 1..20, or auto (knee of the residual curve of the knots fits "
                        "N = 1..16, stopped when two more elements gain less than 1 %% each; then one fewer while the "
                        "refinement leaves an element's k or W with a relative standard error above 100 %%) [auto]")
    p.add_argument("--mass", type=float, default=None, metavar="KG",
                   help="moving mass [kg; the inertia in kg m^2 on a rotary axis] (default: the static model file's, "
                        "else plant.json beside it; 0 for the tribometer, which measures friction)")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="FILE", help=f"model file to write [{DEFAULT_OUT}]")
    p.add_argument("--validate-on", default=None, metavar="FILE",
                   help="a second record for validation only (same column mapping and force gain) [without DATA: "
                        f"{DEFAULT_HELD_OUT} when it exists]")
    p.add_argument("--cutoff", type=float, default=None, metavar="HZ",
                   help="zero-phase low-pass of force and position [Hz], below the Nyquist frequency; the record "
                        "must last ten time constants 1 / cutoff plus 60 samples (default fs/10)")
    p.add_argument("--no-refine", action="store_true", help="stop after the knots fit and C (stage 1)")
    p.add_argument("--no-compare", action="store_true", help="skip the LuGre and Dahl fits")
    p.add_argument("--free-sum-w", action="store_true",
                   help="let the refinement move sum W (and so F_s) away from the static model")
    p.add_argument("--delay", default="none", metavar="auto|none|SECONDS",
                   help="delay of the logged position behind the logged force [s]: auto estimates it (GMS fit and "
                        "force balance, two rounds), a number undoes that value, none for no delay; the force is "
                        "taken at the position samples (the half sample of the hold) unless --mass is 0 and --delay "
                        "and --lag are none [none]")
    p.add_argument("--lag", default="none", metavar="auto|none|SECONDS",
                   help="time constant of a first-order actuator (current-loop) lag between the commanded and the "
                        "acting force [s]: a number (1/(2 pi f) of a current loop of bandwidth f), auto (weakly "
                        "determined by a pre-sliding record) or none [none]")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_plot_option(p)
    add_data_options(p)
    p.set_defaults(run=run)


def _load(path: str, columns: dict[str, str], force_gain: float | None, axis: str | None = None) -> Dataset:
    from ident.errors import InputError

    if not Path(path).exists():
        if path == DEFAULT_DATA:
            raise InputError(f"{path}: the shipped pre-sliding record is missing; run `ident generate presliding` "
                             f"(or give DATA.csv)")
        raise InputError(f"{path}: file not found")
    return load_data(path, columns, force_gain, axis)


def _static_model(path: str) -> tuple[ModelFile, Any]:
    from ident.errors import InputError
    from ident.modelfile import read_model

    if not Path(path).exists():
        raise InputError(f"{path}: static model not found; run `ident fit-static DATA.csv` first (or pass "
                         f"--static FILE)")
    mf = read_model(path)
    static = None if mf.model is None else mf.model.static
    if static is None:
        raise InputError(f"{path}: a '{mf.name}' model file has no static friction map; expected the output of "
                         f"`ident fit-static`")
    return mf, static


def run(args: argparse.Namespace) -> int:
    """Load, fit, validate, write, print."""
    data_path = args.data or DEFAULT_DATA
    validate_on = args.validate_on
    if validate_on is None and args.data is None and Path(DEFAULT_HELD_OUT).exists():
        # The shipped record comes with a held-out twin: validate on it unasked.
        validate_on = DEFAULT_HELD_OUT
    check_outputs(args, inputs=[data_path, args.static, validate_on,
                               Path(args.static).with_name("plant.json") if args.mass is None else None])
    import math
    import sys

    from ident.data.delay import check_drive_setting
    from ident.errors import InputError
    from ident.fitting.gms import fit_gms, measured_friction
    from ident.fitting.gms.fit import check_elements
    from ident.fitting.gms.result import static_covariance
    from ident.modelfile import read_model

    check_elements(args.elements)  # before the record loads
    for flag, name, value in (("--delay", "delay", args.delay), ("--lag", "lag", args.lag)):
        try:
            check_drive_setting(name, value)
        except InputError:
            raise InputError(f"{flag} {value}: expected auto, none or a number of seconds"
                             + (" >= 0" if name == "lag" else "")) from None
    columns = parse_columns(args.column)
    mf, static = _static_model(args.static)
    dataset = _load(data_path, columns, args.force_gain, data_axis(args))
    from ident.units import check_same_axis

    check_same_axis(mf.axis, dataset.axis, str(args.static), str(data_path))
    direct = dataset.meta.get("format") == "tribometer"
    plant_file = Path(args.static).with_name("plant.json")
    if args.mass is not None:
        mass, mass_from = float(args.mass), "--mass"
        if not (math.isfinite(mass) and mass >= 0):
            from ident.units import unit_system

            raise InputError(f"--mass {args.mass}: expected a non-negative "
                             f"{'mass' if dataset.axis == 'linear' else 'inertia'} in {unit_system(dataset.axis).mass}")
    elif direct:
        mass, mass_from = 0.0, "none: the rig measures friction directly"
    elif (file_mass := mf.plant_value("mass")) is not None:
        mass, mass_from = float(file_mass), str(args.static)
    elif plant_file.exists() and (plant_mass := read_model(plant_file).plant_value("mass")) is not None:
        mass, mass_from = float(plant_mass), str(plant_file)
    else:
        raise InputError(f"{args.static}: the static model file has no mass and there is no {plant_file}; pass "
                         f"--mass KG (or run `ident fit-plant`, or fit-static with --mass/--estimate-mass)")
    offset = float(mf.plant_value("offset") or 0.0)
    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    from ident.models.position import split_position

    # A position force of the static fit is removed from the records and kept in the GMS file.
    g = split_position(mf.model)[1] if mf.model is not None else None
    record = measured_friction(dataset, mass, offset, args.cutoff, position_force=g)
    held_out = []
    if validate_on:
        other = _load(validate_on, columns, args.force_gain, data_axis(args))
        check_same_axis(mf.axis, other.axis, str(args.static), str(validate_on))
        held_out.append((Path(validate_on).name, measured_friction(other, mass, offset, args.cutoff, position_force=g)))
    try:
        fit = fit_gms(record, static, elements=args.elements, refine=not args.no_refine, fit_sum_W=args.free_sum_w,
                      held_out=held_out, compare=not args.no_compare, progress=progress, delay=args.delay, lag=args.lag,
                      static_covariance=static_covariance(mf.document))
    except InputError as exc:
        text = str(exc)
        for flag, name in (("--delay", "'delay'"), ("--lag", "'lag'")):
            if text.startswith(f"The {name} parameter"):
                raise InputError(f"{data_path}: {flag}: {text.split(' parameter ', 1)[1]}") from None
        raise
    document = fit.model_document(plant={"mass": mass, "offset": offset}, static=mf.document)
    document["fit"]["source"] = str(data_path)
    document["fit"]["static_file"] = str(args.static)
    from ident.units import unit_system

    units = unit_system(dataset.axis)
    report = (f"mass {mass:g} {units.mass} ({mass_from}), offset {offset:g} {units.force} ({args.static})\n"
              + fit.report())
    write_result(args.out, document, report, fit.plot, args.plot)
    return 0
