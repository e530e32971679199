"""Figures of records and simulations (matplotlib, imported lazily, Agg backend), and saving.

The bare figure helper :func:`~ident.plotting.new_figure` lives in :mod:`ident.plotting`
(re-exported here for the report modules).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

from ident.plotting import new_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ident.data.generators import Experiment
    from ident.fileio import OutputSet


__all__ = ["FORMATS", "check_figure_path", "new_figure", "plot_experiments", "save_figure"]

FORMATS = ("png", "svg", "pdf")
"""Figure formats ``--plot FILE`` writes, chosen by the file's ending."""


def check_figure_path(path: str | os.PathLike) -> str:
    """The format of a ``--plot`` file name; an unknown ending raises InputError.

    Call it before the computation, so that a bad name fails before anything is written.

    Examples
    --------
    >>> check_figure_path("fit.svg")
    'svg'
    >>> check_figure_path("fit.gif")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: --plot fit.gif: unknown figure format 'gif'; expected a file ending in .png, .svg or .pdf
    """
    from pathlib import Path

    from ident.errors import InputError

    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise InputError(f"--plot {path}: unknown figure format {fmt!r}; expected a file ending in .png, .svg or .pdf")
    return fmt


DPI = 120
"""Resolution of saved raster figures [dots per inch]."""


def add_figure(outputs: OutputSet, fig: Figure, path: str | os.PathLike) -> None:
    """Add a figure to a set of result files (committed with the others; format by the ending)."""
    check_figure_path(path)
    outputs.add_figure(path, fig, dpi=DPI)


def save_figure(fig: Figure, path: str | os.PathLike) -> None:
    """Save one figure atomically; the format follows the file's ending (png, svg, pdf)."""
    from ident.fileio import OutputSet

    outputs = OutputSet()
    add_figure(outputs, fig, path)
    outputs.commit()


def plot_experiments(experiments: Sequence[Experiment]) -> Figure:
    """One column per generated record: position and reference, then motor force and friction."""
    fig, axes = new_figure(2, len(experiments), size=(5.0 * len(experiments), 6.0))
    for j, exp in enumerate(experiments):
        d = exp.dataset
        top, bottom = axes[0, j], axes[1, j]
        scale, unit = (1e6, "um") if abs(d.position).max() < 1e-3 else (1e3, "mm")
        top.plot(d.time, d.position * scale, label="position")
        if d.reference is not None:
            top.plot(d.time, d.reference * scale, "--", lw=0.8, label="reference")
        top.set(title=exp.name, ylabel=f"position [{unit}]")
        top.legend(loc="best", fontsize=8)
        bottom.plot(d.time, d.force, lw=0.6, label="motor force")
        if d.friction is not None:
            bottom.plot(d.time, d.friction, lw=0.8, label="true friction")
        bottom.set(xlabel="time [s]", ylabel="force [N]")
        bottom.legend(loc="best", fontsize=8)
    return fig
