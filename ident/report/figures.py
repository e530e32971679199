"""Figures of records and simulations (matplotlib, imported lazily, Agg backend), and saving.

The bare figure helper :func:`~ident.plotting.new_figure` lives in :mod:`ident.plotting`
(re-exported here for the report modules). :class:`BackgroundFiles` makes PNG figures
(and other file contents) in child processes while the caller goes on computing (the
second core of a machine).
"""

from __future__ import annotations

import io
import os
import pickle
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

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
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


_SIGNALS = {signal.SIGINT, signal.SIGTERM}
def _produce_in_child(produce: Callable[[], Sequence[bytes]], out: Any) -> None:
    """Body of a child: make the contents, put them in ``out`` (an unnamed temporary file), exit.

    The child ignores Ctrl-C (the parent, in the same process group, reports it and ends
    the child) and dies quietly on SIGTERM; it prints nothing and exits 1 when making the
    contents failed. It exits as soon as it is done, so that the parent's memory is no
    longer shared (every page the parent writes while a child lives is copied).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
    try:
        pickle.dump([bytes(b) for b in produce()], out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()
    except Exception:  # the parent makes them again and raises the error itself
        raise SystemExit(1) from None


class BackgroundFiles:
    """File contents (PNG figures, CSV text) made in forked child processes, collected by name.

    :meth:`submit` forks a child that runs ``produce()`` on the parent's memory as it is at
    that moment (nothing is pickled but the bytes coming back) and returns at once;
    :meth:`get` waits for the bytes. Content whose child failed is made again in the
    caller, so an error is raised where it would be without children; where ``fork`` does
    not exist, while other threads run (a fork could copy a lock one of them holds) or with
    ``background=False``, everything is made at :meth:`submit` (its error raised at
    :meth:`get`, as a child's would be). Used
    as a context manager, leaving the block (an interrupt included) ends every child
    still running. The children write nothing to the caller's outputs: the caller writes
    the bytes through its own :class:`~ident.fileio.OutputSet`, all files together.

    Parameters
    ----------
    dpi : int
        Resolution of the PNG figures [dots per inch].
    background : bool
        Make the contents in child processes (default) or in the caller.
    timeout : float
        Longest wait for one child [s]; after it the child is ended and the content made
        in the caller.

    Attributes
    ----------
    forked : int
        Children started so far (0 where everything is made in the caller).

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
        import multiprocessing

        self.dpi = dpi
        self.timeout = timeout
        forks = background and "fork" in multiprocessing.get_all_start_methods()
        self._context = multiprocessing.get_context("fork") if forks else None
        if forks:
            # matplotlib's imports and its font, once here rather than in every child.
            from ident.plotting import new_figure

            fig, axes = new_figure(size=(1.0, 1.0), margins={})
            axes[0, 0].set_title("0")
            png_bytes(fig, dpi=10)
        self._jobs: dict[str, tuple[tuple[str, ...], Callable[[], Sequence[bytes]], Any, Any]] = {}
        self._done: dict[str, bytes] = {}
        self._failed: dict[str, Exception] = {}
        self._order: list[str] = []
        self.forked = 0

    def submit(self, name: str, produce: Callable[[], bytes]) -> None:
        """Start making ``produce()`` (a callable returning the file's bytes) under ``name``."""
        self.submit_group([name], lambda: [produce()])

    def submit_group(self, names: Sequence[str], produce: Callable[[], Sequence[bytes]]) -> None:
        """Start making several contents in one child: ``produce()`` returns their bytes in the order of ``names``."""
        names = tuple(names)
        for name in names:
            if name in self._jobs or name in self._done or name in self._failed or names.count(name) > 1:
                raise ValueError(f"content {name!r} submitted twice")
        # Forking while other threads run may copy a lock one of them holds: then make it here.
        if self._context is None or threading.active_count() > 1:
            self._order += names
            self._make_here(names, produce)
            return
        # The contents come back in a temporary file without a name (it vanishes with the
        # last process that holds it), so the child can exit without waiting for a reader.
        out = tempfile.TemporaryFile(prefix="ident-")
        # The child inherits the parent's buffers: empty them, or the child prints them again.
        sys.stdout.flush()
        sys.stderr.flush()
        # Signals stay blocked until the child has set its own handlers (no traceback from
        # a Ctrl-C that lands between fork and those lines).
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        try:
            child = self._context.Process(target=_produce_in_child, args=(produce, out), daemon=True)
            child.start()
            # Registered while signals are blocked: an interrupt waiting for them finds the
            # child known, and close() ends it.
            job = (names, produce, child, out)
            for name in names:
                self._jobs[name] = job
            self._order += names
            self.forked += 1
        except BaseException:
            out.close()
            raise
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)

    def _make_here(self, names: tuple[str, ...], produce: Callable[[], Sequence[bytes]]) -> None:
        """Make contents in the caller; an error is kept and raised by :meth:`get` of each name."""
        try:
            self._store(names, produce())
        except Exception as error:
            for name in names:
                self._failed[name] = error

    def _store(self, names: tuple[str, ...], contents: Sequence[bytes]) -> None:
        contents = [bytes(b) for b in contents]
        if len(contents) != len(names):
            raise ValueError(f"{len(contents)} contents made for {len(names)} names")
        self._done.update(zip(names, contents))

    def submit_figure(self, name: str, build: Callable[[], Figure]) -> None:
        """Start drawing ``build()`` (a callable returning the figure) as a PNG under ``name``."""
        dpi = self.dpi
        self.submit(name, lambda: png_bytes(build(), dpi))

    def get(self, name: str) -> bytes:
        """The bytes of a submitted content (waits for its child)."""
        if name in self._done:
            return self._done[name]
        if name in self._failed:
            raise self._failed[name]
        names, produce, child, out = self._jobs[name]
        for other in names:
            del self._jobs[other]
        contents = None
        try:
            child.join(self.timeout)
            if child.exitcode == 0:
                out.seek(0)
                contents = pickle.load(out)
        except (EOFError, OSError, pickle.UnpicklingError):  # the child died before it was done
            contents = None
        finally:  # an interrupt while waiting, or the timeout, ends the child too
            if child.is_alive():
                child.terminate()
                child.join()
            out.close()
        if contents is not None:
            self._store(names, contents)
        else:
            self._make_here(names, produce)
        return self.get(name)

    def collect(self) -> dict[str, bytes]:
        """Wait for every content: name -> bytes, in the order submitted (the first failure raised)."""
        return {name: self.get(name) for name in self._order}

    def close(self) -> None:
        """End every child still working and forget its content."""
        for _, _, child, out in set(self._jobs.values()):
            if child.is_alive():
                child.terminate()
            child.join()
            out.close()
        self._jobs.clear()

    def __enter__(self) -> BackgroundFiles:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def plot_experiments(experiments: Sequence[Experiment]) -> Figure:
    """One column per generated record: position and reference, then motor force and friction.

    Every line is drawn through the extremes of each pixel column (:func:`~ident.plotting.plot_columns`):
    the look of every sample, each force spike kept, at a few thousand points a line.
    """
    from ident.plotting import pin_titles

    size = (5.0 * len(experiments), 6.0)
    # Fixed margins: the texts are short and known (titles, one axis label each side).
    fig, axes = new_figure(2, len(experiments), size=size,
                           margins=inch_margins(size, 2, len(experiments), left=0.7, wgap=0.85, hgap=0.45))
    for j, exp in enumerate(experiments):
        d = exp.dataset
        top, bottom = axes[0, j], axes[1, j]
        scale, unit = (1e6, "um") if abs(d.position).max() < 1e-3 else (1e3, "mm")
        plot_columns(top, d.time, d.position * scale, label="position")
        if d.reference is not None:
            plot_columns(top, d.time, d.reference * scale, "--", lw=0.8, label="reference")
        top.set(title=exp.name, ylabel=f"position [{unit}]")
        top.legend(loc="best", fontsize=8)
        plot_columns(bottom, d.time, d.force, lw=0.6, label="motor force")
        if d.friction is not None:
            plot_columns(bottom, d.time, d.friction, lw=0.8, label="true friction")
        bottom.set(xlabel="time [s]", ylabel="force [N]")
        bottom.legend(loc="best", fontsize=8)
    pin_titles(axes)
    return fig
