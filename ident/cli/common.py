"""Options shared by the commands (data mapping, plots) and their parsing."""

from __future__ import annotations

import argparse

from ident.errors import InputError


def add_data_options(parser: argparse.ArgumentParser) -> None:
    """``--column KEY=HEADER[:UNIT]`` (repeatable) and ``--force-gain G``."""
    parser.add_argument(
        "--column", action="append", default=[], metavar="KEY=HEADER[:UNIT]",
        help="map a contract column (time, position, force, velocity, reference, friction) to a "
             "header or MAT variable of the file, optionally with its unit (mm, um, nm, uN, mN, kN, ms...); repeatable",
    )
    parser.add_argument(
        "--force-gain", type=float, default=None, metavar="G",
        help="multiply the force column by G (e.g. N/V of a drive whose record holds volts)",
    )


def add_plot_option(parser: argparse.ArgumentParser) -> None:
    """``--plot FILE``: write the command's figure (PNG, SVG or PDF by the file's ending)."""
    parser.add_argument("--plot", metavar="FILE", default=None, help="write a figure of the result (png, svg, pdf)")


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


def check_plot(args) -> None:
    """Refuse a bad ``--plot`` file name before any work is done (InputError)."""
    if getattr(args, "plot", None):
        from ident.report.figures import check_figure_path

        check_figure_path(args.plot)


def write_result(out: str, document: dict, report: str, make_figure, plot: str | None) -> None:
    """Draw the figure (if asked), write the model file, print the report, save the figure.

    The figure is drawn before anything is written, so a plotting failure leaves no file.
    """
    from ident.modelfile import write_model

    figure = make_figure() if make_figure is not None and plot else None
    write_model(out, document)
    print(report)
    print(f"wrote {out}")
    if figure is not None:
        from ident.report.figures import save_figure

        save_figure(figure, plot)
        print(f"wrote {plot}")
