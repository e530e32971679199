"""Figures of records and simulations (matplotlib, imported lazily, Agg backend), and saving.

The bare figure helper :func:`~ident.plotting.new_figure` lives in :mod:`ident.plotting`
(re-exported here for the report modules). :class:`BackgroundFiles` makes PNG figures
(and other file contents) in child processes while the caller goes on computing (the
second core of a machine).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from ident.fileio import BackgroundContents, figure_bytes, warm_figures
from ident.plotting import inch_margins, new_figure, plot_columns

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ident.data.generators import Experiment
    from ident.fileio import OutputSet


__all__ = ["FORMATS", "BackgroundFiles", "check_figure_path", "new_figure", "plot_experiments", "png_bytes",
           "save_figure"]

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


def png_bytes(fig: Figure, dpi: int = DPI) -> bytes:
    """The PNG file of a figure, in memory."""
    return figure_bytes(fig, "png", dpi)


class BackgroundFiles(BackgroundContents):
    """PNG figures and other file contents made in forked child processes, collected by name.

    :class:`~ident.fileio.BackgroundContents` (its :meth:`submit`, :meth:`get` and
    :meth:`collect`; a failed child's content made again in the caller, a timeout a
    :class:`~ident.errors.FitError`) with :meth:`submit_figure` at the demo's resolution.

    Parameters
    ----------
    dpi : int
        Resolution of the PNG figures [dots per inch].
    background : bool
        Make the contents in child processes (default) or in the caller.
    timeout : float
        Longest wait for one child [s].

    Examples
    --------
    >>> from ident.plotting import new_figure
    >>> with BackgroundFiles(dpi=50) as jobs:
    ...     jobs.submit_figure("empty", lambda: new_figure(size=(2.0, 2.0))[0])
    ...     jobs.submit("text", lambda: b"made in a child")
    ...     jobs.submit_group(["a", "b"], lambda: [b"one child", b"two files"])
    ...     png, text, b = jobs.get("empty"), jobs.get("text"), jobs.get("b")
    >>> png[1:4], text, b
    (b'PNG', b'made in a child', b'two files')
    """

    def __init__(self, dpi: int = DPI, background: bool = True, timeout: float = 600.0) -> None:
        super().__init__(background=background, timeout=timeout, prepare=warm_figures)
        self.dpi = dpi

    def submit_figure(self, name: str, build: Callable[[], Figure]) -> None:
        """Start drawing ``build()`` (a callable returning the figure) as a PNG under ``name``."""
        dpi = self.dpi
        self.submit(name, lambda: png_bytes(build(), dpi))


YLABEL_ROOM = 0.42
"""Room left of an Axes' widest y tick label in the records figure: ticks, pads and the y label [inch]."""


def plot_experiments(experiments: Sequence[Experiment]) -> Figure:
    """One column per generated record: position and reference, then motor force and friction.

    Every line is drawn through the extremes of each pixel column (:func:`~ident.plotting.plot_columns`):
    the look of every sample, each force spike kept, at a few thousand points a line. The units
    and words are the record's axis kind's (mm or um and N, "motor force"; mrad or urad and N m,
    "motor torque" on a rotary axis). Each panel's legend is a row above it, clear of the lines;
    the left margin and the gaps are sized to the widest tick labels.
    """
    from ident.plotting import LEGEND_ABOVE, LEGEND_PAD, legend_above, tick_label_width
    from ident.units import unit_system

    n = len(experiments)
    size = (5.0 * n, 6.4)
    # Fixed margins (no layout engine measuring every text twice): above each panel a legend
    # row, and the title above the top one; the left room follows the tick labels (below).
    room = {"top": 0.35 + LEGEND_ABOVE, "hgap": 0.4 + LEGEND_ABOVE}
    fig, axes = new_figure(2, n, size=size, margins=inch_margins(size, 2, n, left=0.7, wgap=0.85, **room))
    for j, exp in enumerate(experiments):
        d = exp.dataset
        u = unit_system(d.axis)
        top, bottom = axes[0, j], axes[1, j]
        scale, unit = (1e6, "um") if abs(d.position).max() < 1e-3 else (1e3, "mm")
        plot_columns(top, d.time, d.position * scale, label="position")
        if d.reference is not None:
            plot_columns(top, d.time, d.reference * scale, "--", lw=0.8, label="reference")
        top.set_ylabel(f"position [{u.render(unit)}]")
        top.set_title(exp.name, y=1.0, pad=LEGEND_PAD)  # above the legend row, at a fixed place (no layout engine)
        legend_above(top)
        plot_columns(bottom, d.time, d.force, lw=0.6, label=f"motor {u.force_name}")
        if d.friction is not None:
            plot_columns(bottom, d.time, d.friction, lw=0.8, label="true friction")
        bottom.set(xlabel="time [s]", ylabel=f"{u.force_name} [{u.force}]")
        legend_above(bottom)
    widths = [max(tick_label_width(ax) for ax in axes[:, j]) for j in range(n)]
    grid = axes[0, 0].get_gridspec()
    grid.update(**inch_margins(size, 2, n, left=widths[0] + YLABEL_ROOM,
                               wgap=max(widths[1:], default=0.0) + YLABEL_ROOM + 0.15, **room))
    for ax in axes.flat:  # the grid moves the Axes of pyplot's figures only
        ax.set_position(ax.get_subplotspec().get_position(fig))
    return fig
