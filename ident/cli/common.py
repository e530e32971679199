"""Options shared by the commands (data mapping, plots) and their parsing."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ident.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from ident.data.dataset import Dataset


HELP_WIDTH = 79
"""Width of the hand-laid lines of a command's help (its parameter table, its examples) [characters]."""


def parameter_rows(rows: Iterable[tuple[str, str, str]]) -> list[str]:
    """A help epilog's parameter table: name, ``[unit]`` and meaning, the meaning wrapped under itself.

    Examples
    --------
    >>> for line in parameter_rows([("delay", "s", "delay between recorded force and position " * 3)]):
    ...     print(line.rstrip())
      delay    [s]      delay between recorded force and position delay between
                        recorded force and position delay between recorded force
                        and position
    """
    import textwrap

    lines = []
    for name, unit, meaning in rows:
        head = f"  {name:<8} {'[' + unit + ']':<8} "
        lines += textwrap.wrap(meaning, HELP_WIDTH, initial_indent=head, subsequent_indent=" " * len(head),
                               break_on_hyphens=False) or [head]
    return lines


def example_lines(what: str, command: str) -> list[str]:
    """A help epilog's example: ``example (what):`` and the command below it, wrapped at its options.

    Examples
    --------
    >>> for line in example_lines("EMPS", "ident fit-static DATA --column time=t --column position=qm "
    ...                                   "--column force=vir --force-gain 35.15065188 --model coulomb-viscous"):
    ...     print(line)
    example (EMPS):
      ident fit-static DATA --column time=t --column position=qm \\
        --column force=vir --force-gain 35.15065188 --model coulomb-viscous
    """
    lines = [f"example ({what}):", " "]
    # Break between options only, so that each keeps its value on its line; a backslash ends each
    # line but the last, so that the lines paste into a shell as one command.
    for piece in command.replace(" --", "\0--").split("\0"):
        if len(lines[-1]) + 3 + len(piece) > HELP_WIDTH and lines[-1].strip():
            lines[-1] += " \\"
            lines.append("   ")
        lines[-1] += " " + piece
    return lines


def add_column_option(parser: argparse.ArgumentParser,
                      what: str = "(time, position, force, velocity, reference, friction)",
                      units: str = "mm, um, nm, uN, mN, kN, ms...") -> None:
    """``--column KEY=HEADER[:UNIT]`` (repeatable); ``units`` gives examples of the units its columns take."""
    parser.add_argument(
        "--column", action="append", default=[], metavar="KEY=HEADER[:UNIT]",
        help=f"map a contract column {what} to a header or MAT variable of the file, optionally with its "
             f"unit ({units}); repeatable",
    )


def add_data_options(parser: argparse.ArgumentParser) -> None:
    """``--column KEY=HEADER[:UNIT]`` (repeatable), ``--force-gain G`` and ``--rotary``."""
    add_column_option(parser)
    parser.add_argument(
        "--force-gain", type=float, default=None, metavar="G",
        help="multiply the force column by G (e.g. N/V of a drive whose record holds volts)",
    )
    parser.add_argument(
        "--rotary", action="store_true",
        help="the record is of a rotary axis (a joint): angle in rad, velocity in rad/s, torque in N m, inertia "
             "in kg m^2, named so in the report and the model file (also found from columns in rad, rad/s or "
             "N m, e.g. --column position=q:rad or a header 'position [rad]')",
    )


def loop_overrides(args: argparse.Namespace) -> tuple[dict[str, str], float | None]:
    """``--column KEY=HEADER`` and ``--force-gain G`` of a command with a loop file: the record
    columns and the drive gain in place of the loop file's (:func:`ident.data.loop.with_overrides`).

    The loop file's columns are read in its own units, so a ``:UNIT`` suffix is refused.

    Examples
    --------
    >>> loop_overrides(argparse.Namespace(column=["position=q_motor"], force_gain=35.0))
    ({'position': 'q_motor'}, 35.0)
    """
    from ident.data.units import known_unit
    from ident.errors import InputError

    columns = parse_columns(getattr(args, "column", []) or [])
    for key, header in columns.items():
        name, sep, unit = header.rpartition(":")
        if sep and name and known_unit(unit.strip()):
            raise InputError(f"--column {key}={header}: a loop file's columns are read in its own units (s, m or rad, "
                             f"the command unit); give --column {key}={name}")
    return columns, getattr(args, "force_gain", None)


def data_axis(args: argparse.Namespace) -> str | None:
    """``"rotary"`` with ``--rotary``, else None (the axis kind from the record's units)."""
    return "rotary" if getattr(args, "rotary", False) else None


def add_plot_option(parser: argparse.ArgumentParser) -> None:
    """``--plot FILE``: write the command's figure (PNG, SVG or PDF by the file's ending)."""
    parser.add_argument("--plot", metavar="FILE", default=None, help="write a figure of the result (png, svg, pdf)")


PATH_OPTIONS = frozenset({"data", "out", "plot", "static", "model", "plant_params", "plant_model", "reference",
                          "validate_on"})
"""Destinations of the options that name a file or folder (for the wording of the empty-value refusal)."""


def check_text_values(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """An empty text value (``--out ''``, ``--static ''``) is never taken as the default: InputError.

    A value holding a NUL character (possible from Python, never from a shell) is refused too:
    no file name can hold one.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser (its actions name the options).
    args : argparse.Namespace
        The parsed command line.

    Examples
    --------
    >>> p = argparse.ArgumentParser(prog="x")
    >>> _ = p.add_argument("--static", default=None, metavar="FILE")
    >>> check_text_values(p, p.parse_args(["--static", "a.json"]))
    >>> check_text_values(p, p.parse_args(["--static", " "]))
    Traceback (most recent call last):
    ...
    ident.errors.InputError: --static: empty file name
    >>> check_text_values(p, p.parse_args(["--static", "a" + chr(0) + "b"]))
    Traceback (most recent call last):
    ...
    ident.errors.InputError: --static: a NUL character in 'a\\x00b'
    """
    for action in parser._actions:
        value = getattr(args, action.dest, None)
        if value == action.default:
            continue
        values = value if isinstance(value, list) else [value]
        name = max(action.option_strings, key=len) if action.option_strings else str(action.metavar or action.dest)
        for v in values:
            if isinstance(v, str) and "\x00" in v:
                raise InputError(f"{name}: a NUL character in {v!r}")
        if any(isinstance(v, str) and not v.strip() for v in values):
            what = "value"
            if action.dest in PATH_OPTIONS:
                what = "folder name" if action.metavar == "DIR" else "file name"
            raise InputError(f"{name}: empty {what}")


def parse_columns(items: list[str]) -> dict[str, str]:
    """``["position=qm", ...]`` -> ``{"position": "qm"}``; bad items raise InputError.

    Examples
    --------
    >>> parse_columns(["time=t", "position=Position [mm]:mm"])
    {'time': 't', 'position': 'Position [mm]:mm'}
    """
    out: dict[str, str] = {}
    for item in items:
        key, sep, header = item.partition("=")
        if not sep or not key or not header:
            raise InputError(f"--column expects KEY=HEADER, got {item!r}")
        out[key.strip()] = header
    return out


def load_data(path: str | os.PathLike, columns: dict[str, str], force_gain: float | None,
              axis: str | None = None) -> Dataset:
    """Load a record (:func:`ident.data.loaders.load_record`) and print its summary line.

    The line (``data/frf.csv: 26201 samples, 26.2 s at 1000 Hz, position 0..0.256 m,
    |force| <= 47.7 N``) comes before the command's work, so that a record in the wrong
    units (of time, position or force) shows at once.
    """

    from ident.data.loaders import load_record

    dataset = load_record(path, columns=columns or None, force_gain=force_gain, axis=axis)
    print(record_line(path, dataset.describe(), dataset.position, dataset.force, dataset.axis), flush=True)
    return dataset


def record_line(path: str | os.PathLike, description: str, position: Any, force: Any | None,
                axis: str = "linear") -> str:
    """The loaded-record line: ``PATH: DESCRIPTION, position LO..HI m, |force| <= F N``.

    Parameters
    ----------
    path : path-like
        The record's file.
    description : str
        Its samples, duration and rate (``Dataset.describe()``).
    position : array_like
        Position [m] (rad on a rotary axis).
    force : array_like or None
        Force [N] (N m), or None for a record without one.
    axis : str
        Axis kind (:mod:`ident.units`).

    Examples
    --------
    >>> record_line("r.csv", "3 samples, 0.002 s at 1000 Hz", [0.0, 0.5, 1.0], [-2.0, 1.0, 0.0])
    'r.csv: 3 samples, 0.002 s at 1000 Hz, position 0..1 m, |force| <= 2 N'
    """
    import numpy as np

    from ident.units import unit_system

    u = unit_system(axis)
    x = np.asarray(position, dtype=float)
    line = f"{path}: {description}, position {x.min():.4g}..{x.max():.4g} {u.position}"
    if force is not None:
        line += f", |force| <= {np.abs(np.asarray(force, dtype=float)).max():.4g} {u.force}"
    return line


def warn_truth_target(target: str | os.PathLike, inputs: Iterable[str | os.PathLike]) -> None:
    """Warn when ``target`` is the truth file of a record among ``inputs`` (``x.csv`` ->
    ``x.truth.json``, as ``ident generate`` names it): writing there replaces the record's true
    values, which nothing else holds.

    Examples
    --------
    >>> import tempfile, warnings
    >>> folder = Path(tempfile.mkdtemp())
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warn_truth_target(folder / "frf.truth.json", [folder / "frf.csv"])  # no truth file yet: nothing
    ...     _ = (folder / "frf.truth.json").write_text("{}")
    ...     warn_truth_target(folder / "frf.truth.json", [folder / "frf.csv"])
    >>> len(caught), str(caught[0].message).split(": ")[1].startswith("the fit replaces the record's true values")
    (1, True)
    """
    import warnings

    out = Path(os.path.realpath(target))
    for source in inputs:
        record = Path(source)
        truth = record.with_name(record.stem + ".truth.json")
        if record.suffix.lower() in (".csv", ".mat") and truth.exists() and out == Path(os.path.realpath(truth)):
            warnings.warn(f"--out {target} is the truth file of the record {source}: the fit replaces the "
                          "record's true values, which no other file holds (write the fit elsewhere to keep them)",
                          stacklevel=2)


def check_outputs(args, inputs: Iterable[str | os.PathLike | None], *, out: str | None = None,
                  folder: bool = False, names: Iterable[str] | None = None) -> None:
    """Refuse bad ``--out`` and ``--plot`` paths before any work is done (InputError, exit 2).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line; ``args.out`` (unless ``out`` is given) and ``args.plot`` are checked.
    inputs : iterable of path-like
        Every file the command reads; an output equal to one of them is refused.
    out : str, optional
        The output path when it is not ``args.out`` (a default filled in by the command).
    folder : bool, optional
        The output names a folder.
    names : iterable of str, optional
        With ``folder``: the file names written into it.
    """
    from ident.fileio import check_distinct, check_output_path
    from ident.report.figures import FORMATS

    sources = [p for p in inputs if p]
    target = out if out is not None else getattr(args, "out", None)
    if target is not None:
        check_output_path(target, folder=folder, inputs=sources, flag="--out", names=names)
        warn_truth_target(target, sources)
    plot = getattr(args, "plot", None)
    if plot is not None:
        check_output_path(plot, inputs=sources, flag="--plot", suffixes=FORMATS)
        if target is not None and not folder:
            check_distinct({"--out": target, "--plot": plot})


def check_finite_document(document: Any, path: str | os.PathLike) -> None:
    """Refuse to write a model file that holds inf or nan (JSON has no such numbers).

    Raises
    ------
    InputError
        Naming the first non-finite entry; such values come from inputs out of range
        (a force gain of 1e300, a record in the wrong units).

    Examples
    --------
    >>> check_finite_document({"parameters": {"F_c": {"value": 20.0}}}, "m.json")
    >>> check_finite_document({"parameters": {"F_c": {"value": float("inf")}}}, "m.json")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: m.json: the result's parameters.F_c.value is inf, not a finite number; ...
    """
    def walk(node: Any, where: str) -> None:
        if isinstance(node, float) and not math.isfinite(node):
            raise InputError(f"{path}: the result's {where} is {node!r}, not a finite number; the input's values are "
                             f"out of range (check the record's units and --force-gain)")
        if isinstance(node, dict):
            for key, value in node.items():
                walk(value, f"{where}.{key}" if where else str(key))
        elif isinstance(node, (list, tuple)):
            for i, value in enumerate(node):
                walk(value, f"{where}[{i}]")

    walk(document, "")


def check_readable_document(document: dict, path: str | os.PathLike) -> None:
    """Refuse to write a model file whose plant a validation or a replay would refuse (FitError, exit 1).

    A fit on a record in the wrong units (a time column in milliseconds, say) can give values
    outside the model file's bounds, such as a mass of 2e7 kg; written, the file would be
    refused by every command that reads it.

    Examples
    --------
    >>> check_readable_document({"format": "ident-model", "version": 1, "model": "plant",
    ...                          "parameters": {"mass": {"value": 2e7}}}, "p.json")
    Traceback (most recent call last):
    ...
    ident.errors.FitError: p.json: not written: the fit gave a value that a validation or a replay of the file ...
    """
    from ident.errors import FitError
    from ident.modelfile import PLANT_SPECS, model_from_dict
    from ident.units import render_unit

    try:
        mf = model_from_dict(document, str(path))
        for spec in PLANT_SPECS:  # the bounds the axis plant of a replay or a validation holds them to
            value = mf.plant_value(spec.name)
            rig = spec.name == "mass" and value == 0.0  # a rig that measures friction itself: no mass
            if value is not None and not rig and not spec.lower <= value <= spec.upper:
                unit = render_unit(spec.unit, mf.axis)
                raise InputError(f"{spec.name} {value:.6g} {unit}, outside [{spec.lower:g}, {spec.upper:g}] {unit}")
    except InputError as exc:
        raise FitError(f"{path}: not written: the fit gave a value that a validation or a replay of the file would "
                       f"refuse ({exc}); the record's units are probably wrong (check its time, position and force "
                       "units and --force-gain)") from None


def write_result(out: str, document: dict, report: str, make_figure, plot: str | None) -> None:
    """Draw the figure (if asked), then commit the model file and the figure together, print.

    The figure is drawn and the document checked before anything is written, so a plotting
    failure or an interrupt leaves no file; model file and figure are renamed into place
    together (:class:`ident.fileio.OutputSet`).
    """
    from ident.fileio import OutputSet
    from ident.modelfile import write_model

    check_finite_document(document, out)
    check_readable_document(document, out)
    figure = make_figure() if make_figure is not None and plot else None
    outputs = OutputSet()
    outputs.add_writer(out, lambda tmp: write_model(tmp, document))
    if figure is not None and plot is not None:
        from ident.report.figures import add_figure

        add_figure(outputs, figure, plot)
    print(report)
    outputs.commit()
    print(f"wrote {out}")
    if figure is not None:
        print(f"wrote {plot}")
