"""The output policy of every command: check output paths first, commit result files together.

Rules
-----
* :func:`check_output_path` refuses, before any work, an output that cannot or must not be
  written: an empty name, an existing folder where a file is wanted (or a file where a folder
  is wanted), a device node, fifo or socket, a path equal to one of the command's inputs
  (resolved, symlinks followed, hard links compared by inode), an ancestor that is a file,
  or a folder that is not writable. Missing parent folders are fine: they are created when
  the files are committed.
* :class:`OutputSet` collects the files of one result and commits them together: each is
  written in full to a temporary file beside its target (``.NAME.ident-tmp-PID-RANDOM``);
  only when every file is written are they renamed into place, with SIGINT and SIGTERM
  blocked during the renames. An interrupt or a failure before that point leaves the old
  files untouched and removes every temporary file (and every folder the commit created).
  A kill therefore leaves the old set or the new set, never a mix (``SIGKILL`` or a power cut
  during the few renames excepted).
* Writing into a folder writes only the set's own named files; nothing else in the folder is
  deleted or replaced. Temporary files left by dead processes (``kill -9``) in a target
  folder are removed at the next commit into it.
* A symlinked output is written through: the link stays a link and its target receives the
  new content. An existing output keeps its permission bits; a new one gets ``0666 & ~umask``.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> out = OutputSet()
>>> out.add_text(d / "a.txt", "alpha\\n")
>>> out.add_bytes(d / "sub" / "b.bin", b"\\x00\\x01")
>>> [p.name for p in out.commit()]
['a.txt', 'b.bin']
>>> (d / "a.txt").read_text(), sorted(p.name for p in d.iterdir())
('alpha\\n', ['a.txt', 'sub'])
>>> check_output_path(d, flag="--out")
Traceback (most recent call last):
...
ident.errors.InputError: --out ...: is an existing folder; expected a file name
"""

from __future__ import annotations

import collections
import contextlib
import io
import os
import pickle
import re
import secrets
import signal
import stat
import sys
import tempfile
import threading
from collections.abc import Callable, Collection, Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from ident.errors import FitError, InputError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = [
    "TEMP_MARK",
    "BackgroundContents",
    "OutputSet",
    "Terminated",
    "atomic_write",
    "atomic_write_text",
    "check_distinct",
    "check_output_path",
    "figure_bytes",
    "signals_blocked",
    "warm_figures",
]

TEMP_MARK = ".ident-tmp-"
"""Marker in the name of every temporary output file: ``.NAME.ident-tmp-PID-RANDOM``."""

_TEMP_RE = re.compile(r"^\..+\.ident-tmp-(\d+)-[0-9a-f]+$")
_SIGNALS = {signal.SIGINT, signal.SIGTERM}
_Contents = TypeVar("_Contents", bound="BackgroundContents")


class Terminated(KeyboardInterrupt):
    """Raised by the command line's SIGTERM handler, so that cleanup code runs as for Ctrl-C."""


# --------------------------------------------------------------------------- checks


def _label(flag: str) -> str:
    return flag if flag.startswith("-") else f"The '{flag}' path"


def _is_inside(child: Path, folder: Path) -> bool:
    try:
        child.relative_to(folder)
    except ValueError:
        return False
    return True


def _same_file(a: Path, b: Path) -> bool:
    """``a`` and ``b`` resolve to one path, or are one existing file (hard links)."""
    if a == b:
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output_path(
    path: str | os.PathLike,
    *,
    folder: bool = False,
    inputs: Iterable[str | os.PathLike] = (),
    flag: str = "out",
    suffixes: Collection[str] | None = None,
    names: Iterable[str] | None = None,
) -> Path:
    """Refuse an output path that cannot or must not be written, before any work is done.

    Parameters
    ----------
    path : path-like
        The output file, or with ``folder=True`` the output folder.
    folder : bool, optional
        ``path`` names a folder that the command writes its files into.
    inputs : iterable of path-like, optional
        The command's input files; an output that is one of them is refused.
    flag : str, optional
        How messages name the path: a command-line flag (``"--out"``) is used as is, a
        parameter name (``"out"``) as "The 'out' path".
    suffixes : collection of str, optional
        Allowed file endings without the dot (``{"png", "svg", "pdf"}``), compared in lower case.
    names : iterable of str, optional
        With ``folder=True``: the file names (relative to the folder) the command writes; an
        input among them is refused. None: any input inside the folder is refused.

    Returns
    -------
    pathlib.Path
        ``path`` as given (not resolved).

    Raises
    ------
    InputError
        One line naming the path and what is wrong with it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> (d / "x.csv").write_text("time\\n")
    5
    >>> check_output_path(d / "new" / "model.json").name
    'model.json'
    >>> check_output_path(d / "x.csv", inputs=[d / "x.csv"], flag="--out")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: --out ...x.csv: is an input of this command; choose another file name
    >>> check_output_path(d / "x.csv" / "m.json", flag="--out")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: --out ...m.json: ...x.csv is a file, not a folder
    >>> check_output_path("", flag="--plot")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: --plot: empty file name
    """
    label = _label(flag)
    text = os.fspath(path)
    if not isinstance(text, str):
        text = os.fsdecode(text)
    if not text.strip():
        raise InputError(f"{label}: empty {'folder' if folder else 'file'} name")
    if "\0" in text:
        raise InputError(f"{label} {text!r}: the name holds a NUL character")
    target = Path(text)
    where = f"{label} {text}"
    if not folder and text.endswith((os.sep, os.altsep or os.sep)):
        # Path() drops the trailing separator: the file would be written under the folder's name.
        raise InputError(f"{where}: ends in a separator, so it names a folder; give a file name inside it")
    if suffixes is not None and not folder:
        allowed = [s.lower().lstrip(".") for s in suffixes]
        ending = target.suffix.lower().lstrip(".")
        if ending not in allowed:
            listed = ", ".join(f".{s}" for s in allowed[:-1]) + (" or " if len(allowed) > 1 else "") + f".{allowed[-1]}"
            raise InputError(f"{where}: expected a file name ending in {listed}")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        st = None  # an ancestor is a file: reported below
    except OSError as exc:
        raise InputError(f"{where}: cannot be examined ({exc.strerror})") from None
    if st is not None:
        if folder and not stat.S_ISDIR(st.st_mode):
            raise InputError(f"{where}: exists and is not a folder; expected a folder name")
        if not folder and stat.S_ISDIR(st.st_mode):
            raise InputError(f"{where}: is an existing folder; expected a file name")
        if not folder and not stat.S_ISREG(st.st_mode):
            raise InputError(f"{where}: is not a regular file (a device, fifo or socket); expected a file name")
    resolved = Path(os.path.realpath(target))
    # The folder that receives the file (or the folder itself): its first existing ancestor
    # must be a writable folder.
    probe = resolved if folder else resolved.parent
    while not os.path.lexists(probe):
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"{where}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK) or not _can_create_in(probe):
        raise InputError(f"{where}: the folder {probe} is not writable")
    for item in inputs:
        if item is None or os.fspath(item) == "":
            continue
        source = Path(os.path.realpath(item))
        if not folder:
            if _same_file(source, resolved):
                raise InputError(f"{where}: is an input of this command; choose another file name")
        elif names is None:
            if _is_inside(source, resolved):
                raise InputError(f"{where}: holds the input {item}, which must not be overwritten; "
                                 f"choose another folder")
        else:
            for name in names:
                if _same_file(source, Path(os.path.realpath(resolved / name))):
                    raise InputError(f"{where}: would overwrite the input {item} ({name}); choose another folder")
    return target


def _can_create_in(folder: Path) -> bool:
    """Whether a file can be created in ``folder``, tried: the permission bits do not tell for
    root, a read-only file system or a pseudo file system (/proc, /sys). The trial file is removed."""
    try:
        handle, name = tempfile.mkstemp(prefix=".ident-write-check-", dir=folder)
    except OSError:
        return False
    os.close(handle)
    with contextlib.suppress(OSError):
        os.unlink(name)
    return True


def check_distinct(paths: dict[str, str | os.PathLike | None]) -> None:
    """Refuse two outputs of one command that are one file (``--out a.png --plot a.png``).

    Parameters
    ----------
    paths : dict
        Flag or parameter name -> output path; None entries are skipped.

    Examples
    --------
    >>> check_distinct({"--out": "a.json", "--plot": "a.png"})
    >>> check_distinct({"--out": "a.png", "--plot": "./a.png"})
    Traceback (most recent call last):
    ...
    ident.errors.InputError: --plot ./a.png: is the same file as --out a.png
    """
    seen: dict[Path, tuple[str, str]] = {}
    for flag, path in paths.items():
        if path is None:
            continue
        key = Path(os.path.realpath(path))
        if key in seen:
            other_flag, other = seen[key]
            raise InputError(f"{flag} {os.fspath(path)}: is the same file as {other_flag} {other}")
        seen[key] = (flag, os.fspath(path))


# --------------------------------------------------------------------------- signals


@contextlib.contextmanager
def signals_blocked() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for the duration of the block (delivered after it).

    Only the main thread receives Python's signal handlers; in another thread the block
    is a no-op besides masking that thread.
    """
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _pending_interrupt() -> bool:
    return bool(_SIGNALS & signal.sigpending())


# --------------------------------------------------------------------------- contents made in children


def figure_bytes(figure: Figure, fmt: str = "png", dpi: int = 110) -> bytes:
    """The file of a matplotlib figure in format ``fmt`` at ``dpi`` [dots per inch], in memory.

    The same bytes as ``figure.savefig(path, format=fmt, dpi=dpi)`` writes to a file.
    """
    buffer = io.BytesIO()
    figure.savefig(buffer, format=fmt, dpi=dpi)
    return buffer.getvalue()


def warm_figures() -> None:
    """Import matplotlib's Agg drawing and load its default font (about 0.4 s), once in a parent
    rather than in each of its children; changes no figure.

    One text on a bare figure, saved as a PNG, loads all of that (the modules, the font file,
    the text layout, the PNG writer); an Axes would add about 20 ms a call and warm nothing
    more, and the call lies between a command's results and its first child.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1.0, 1.0))
    FigureCanvasAgg(fig)
    fig.text(0.5, 0.5, "0")
    figure_bytes(fig, "png", 10)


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


class BackgroundContents:
    """File contents (bytes) made in forked child processes, collected by name.

    :meth:`submit` forks a child that runs ``produce()`` on the parent's memory as it is at
    that moment (nothing is pickled but the bytes coming back) and returns at once;
    :meth:`get` waits for the bytes. Content whose child failed is made again in the
    caller, so an error is raised where it would be without children; off Linux, where
    ``fork`` does not exist or a child cannot be started (no memory or process left), while
    other threads run (a fork could copy a lock one of them holds) or with
    ``background=False``, everything is made at :meth:`submit` (its error raised at
    :meth:`get`, as a child's would be). Either way the bytes are those of ``produce()``.
    Used as a context manager, leaving the block (an interrupt included) ends every child
    still running. The children write nothing: the caller writes the bytes through its
    own :class:`OutputSet`, all files together.

    Parameters
    ----------
    background : bool
        Make the contents in child processes (default) or in the caller.
    timeout : float
        Longest wait for one child [s]; after it the child is ended and :meth:`get`
        raises :class:`~ident.errors.FitError` (a content that hangs would hang again).
    prepare : callable, optional
        Called once before the first fork (imports and caches every child would otherwise
        load again, such as matplotlib's fonts).

    Attributes
    ----------
    forked : int
        Children started so far (0 where everything is made in the caller).

    Examples
    --------
    >>> with BackgroundContents() as jobs:
    ...     jobs.submit("text", lambda: b"made in a child")
    ...     jobs.submit_group(["a", "b"], lambda: [b"one child", b"two files"])
    ...     text, b = jobs.get("text"), jobs.get("b")
    >>> text, b
    (b'made in a child', b'two files')
    """

    def __init__(self, background: bool = True, timeout: float = 600.0,
                 prepare: Callable[[], object] | None = None) -> None:
        import multiprocessing

        self.timeout = timeout
        # Only on Linux: elsewhere system libraries are not safe to use in a forked child.
        forks = background and sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
        self._context = multiprocessing.get_context("fork") if forks else None
        self._prepare = prepare if forks else None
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
        # Forking while other threads run may copy a lock one of them holds: then make it here,
        # as when no child can be started.
        if self._context is None or threading.active_count() > 1 or not self._fork(names, produce):
            self._order += names
            self._make_here(names, produce)

    def _fork(self, names: tuple[str, ...], produce: Callable[[], Sequence[bytes]]) -> bool:
        """Start the child that makes ``names``; False when none can be started (no memory or
        process left), for the caller to make them itself, with signals no longer blocked."""
        assert self._context is not None
        if self._prepare is not None:
            prepare, self._prepare = self._prepare, None
            prepare()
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
            try:
                child.start()
            except OSError:
                out.close()
                return False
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
        return True

    def make_here(self, name: str, produce: Callable[[], bytes]) -> None:
        """Make ``produce()`` in the caller now, kept under ``name`` as a child's content would be
        (its error raised by :meth:`get`): the caller's share of the work while the children run."""
        if name in self._jobs or name in self._done or name in self._failed:
            raise ValueError(f"content {name!r} submitted twice")
        self._order.append(name)
        self._make_here((name,), lambda: [produce()])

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
        late = False
        try:
            child.join(self.timeout)
            late = child.is_alive()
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
        if late:
            error = FitError(f"{', '.join(names)}: not made within {self.timeout:g} s; the child process "
                             f"making it was ended")
            for other in names:
                self._failed[other] = error
        elif contents is not None:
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

    def __enter__(self: _Contents) -> _Contents:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _figure_format(path: str | os.PathLike) -> str:
    """The figure format a path's ending names (``png``, ``svg``, ``pdf``...; InputError for none)."""
    fmt = Path(path).suffix.lower().lstrip(".")
    if not fmt:
        raise InputError(f"{path}: a figure file needs an ending that names its format (.png, .svg, .pdf)")
    return fmt


# --------------------------------------------------------------------------- commit


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(folder: str | os.PathLike[str]) -> list[Path]:
    """Delete the temporary output files that dead processes left in ``folder``.

    Returns
    -------
    list of pathlib.Path
        The files removed.
    """
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_RE.match(entry.name)
        if m is None or _pid_alive(int(m.group(1))):
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            pass
    return removed


def _new_mode(existing: Path) -> int:
    try:
        return stat.S_IMODE(os.stat(existing).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


class OutputSet:
    """The files of one result, written together by :meth:`commit`.

    Add each file with a ``add_*`` method (nothing is written yet; each path is checked
    with :func:`check_output_path`), then call :meth:`commit` once. Writers receive a
    temporary path whose name does not end like the target's, so they must not choose
    a format from the path's ending (:meth:`add_figure` passes it explicitly).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> (d / "old.txt").write_text("keep")
    4
    >>> s = OutputSet()
    >>> s.add_text(d / "new.txt", "hello")
    >>> def broken(tmp):
    ...     raise RuntimeError("disk full")
    >>> s.add_writer(d / "other.txt", broken)
    >>> s.commit()
    Traceback (most recent call last):
    ...
    RuntimeError: disk full
    >>> sorted(p.name for p in d.iterdir())   # nothing new, no temporary file
    ['old.txt']
    """

    def __init__(self, background: bool = True, timeout: float = 600.0) -> None:
        self._items: list[tuple[Path, Callable[[Path], object]]] = []
        self._committed = False
        self._background = background
        self._timeout = timeout
        self._made: BackgroundContents | None = None
        self._last: tuple[str, Callable[[], bytes]] | None = None  # made in the caller at commit

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End every child process still making a file of :meth:`add_made` (the set is not written)."""
        if self._made is not None:
            self._made.close()

    def __len__(self) -> int:
        return len(self._items)

    @property
    def paths(self) -> list[Path]:
        """The target paths, in the order they were added."""
        return [p for p, _ in self._items]

    def add_writer(self, path: str | os.PathLike, writer: Callable[[Path], object]) -> None:
        """Add a file written by ``writer(tmp_path)`` (it must write the complete file there)."""
        if self._committed:
            raise RuntimeError("this OutputSet has been committed already")
        target = check_output_path(path)
        key = Path(os.path.realpath(target))
        if any(Path(os.path.realpath(p)) == key for p, _ in self._items):
            raise InputError(f"{target}: the same file is written twice by one command")
        self._items.append((target, writer))

    def add_text(self, path: str | os.PathLike, text: str) -> None:
        """Add a UTF-8 text file (line ends written as given)."""
        self.add_writer(path, lambda tmp: tmp.write_text(text, encoding="utf-8", newline=""))

    def add_bytes(self, path: str | os.PathLike, data: bytes) -> None:
        """Add a binary file."""
        blob = bytes(data)
        self.add_writer(path, lambda tmp: tmp.write_bytes(blob))

    def add_figure(self, path: str | os.PathLike, figure: Figure, dpi: int = 110) -> None:
        """Add a matplotlib figure; the format follows the path's ending (png, svg, pdf...)."""
        fmt = _figure_format(path)
        self.add_writer(path, lambda tmp: figure.savefig(tmp, format=fmt, dpi=dpi))

    def add_made(self, path: str | os.PathLike, produce: Callable[[], bytes],
                 prepare: Callable[[], object] | None = None) -> None:
        """Add a file whose bytes ``produce()`` makes, in a forked child process or in the caller.

        Each such file but the last added is made in a child of its own, started as soon as
        the next one is added (:class:`BackgroundContents`; in the caller where ``fork`` does
        not exist or other threads run, with the same bytes), so that the children work while
        the caller adds the other files; the last is made by the caller at :meth:`commit`
        while the children work (rather than waiting idle; a single one needs no child), and
        :meth:`commit` then waits for the children. A failure is raised by
        :meth:`commit` as it would be without a child, an error other than
        :class:`~ident.errors.InputError` or :class:`~ident.errors.FitError` as a
        :class:`~ident.errors.FitError` naming the file (exit 1); nothing is written then.

        Parameters
        ----------
        path : path-like
            The target file.
        produce : callable
            Returns the file's complete contents.
        prepare : callable, optional
            Called once in the caller before the first child is forked (imports every child
            would otherwise repeat).
        """
        key = os.fspath(path)
        self.add_writer(path, lambda tmp: tmp.write_bytes(self._made_bytes(key)))
        if self._made is None:
            self._made = BackgroundContents(self._background, self._timeout, prepare)
        if self._last is not None:
            self._made.submit(*self._last)
        self._last = (key, produce)

    def add_figure_builder(self, path: str | os.PathLike, build: Callable[[], Figure], dpi: int = 110) -> None:
        """Add a figure drawn by ``build()`` in a child process (:meth:`add_made`); the format follows
        the path's ending; the same bytes as :meth:`add_figure` of ``build()``'s figure."""
        fmt = _figure_format(path)
        self.add_made(path, lambda: figure_bytes(build(), fmt, dpi), prepare=warm_figures)

    def _made_bytes(self, key: str) -> bytes:
        assert self._made is not None
        try:
            return self._made.get(key)
        except (InputError, FitError):
            raise
        except Exception as exc:
            raise FitError(f"{key}: could not be made ({type(exc).__name__}: {exc})") from exc

    def commit(self) -> list[Path]:
        """Write every file to a temporary beside its target, then rename all into place.

        Returns
        -------
        list of pathlib.Path
            The targets, in the order they were added.

        Raises
        ------
        KeyboardInterrupt
            SIGINT or SIGTERM (:class:`Terminated`) arrived before the renames: nothing was
            replaced, every temporary file is gone.
        Exception
            Whatever a writer raised; nothing was replaced, every temporary file is gone.
        """
        if self._committed:
            raise RuntimeError("this OutputSet has been committed already")
        self._committed = True
        temps: list[tuple[Path, Path]] = []  # (temporary, final target)
        created: list[Path] = []
        done = interrupted = False
        try:
            if self._made is not None and self._last is not None:
                self._made.make_here(*self._last)  # the caller's share, while the children work
                self._last = None
            for target, writer in self._items:
                real = Path(os.path.realpath(target))  # through a symlink: the link stays
                with signals_blocked():
                    missing = []
                    parent = real.parent
                    while not parent.exists():
                        missing.append(parent)
                        parent = parent.parent
                    for folder in reversed(missing):
                        folder.mkdir()
                        created.append(folder)
                    remove_stale_temporaries(real.parent)
                    while True:
                        tmp = real.parent / f".{real.name}{TEMP_MARK}{os.getpid()}-{secrets.token_hex(4)}"
                        try:
                            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
                        except FileExistsError:
                            continue
                        os.close(fd)
                        temps.append((tmp, real))
                        break
                writer(tmp)
                os.chmod(tmp, _new_mode(real))
            with signals_blocked():
                if _pending_interrupt():
                    # Interrupted while the last file was written: replace nothing. The
                    # interrupt is raised as soon as the mask is lifted.
                    _discard(temps, created)
                    interrupted = True
                else:
                    # The renames run inside one C-level loop: a signal another thread received
                    # just before the mask was set cannot run its Python handler between two of them.
                    collections.deque(map(os.replace, [t for t, _ in temps], [r for _, r in temps]), maxlen=0)
                done = True
        finally:
            if not done:
                with signals_blocked():
                    _discard(temps, created)
            self.close()
        return [] if interrupted else [p for p, _ in self._items]


def _discard(temps: list[tuple[Path, Path]], created: list[Path]) -> None:
    """Remove the temporary files and the (then empty) folders a failed commit made."""
    for tmp, _ in temps:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    for folder in reversed(created):
        with contextlib.suppress(OSError):
            folder.rmdir()


def atomic_write(path: str | os.PathLike, writer: Callable[[Path], object]) -> Path:
    """Call ``writer(tmp_path)`` and rename the result onto ``path`` (a one-file :class:`OutputSet`).

    Parameters
    ----------
    path : path-like
        Final file name; missing parent folders are created.
    writer : callable
        Writes the complete file at the temporary path it is given.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> atomic_write(d / "a.txt", lambda p: p.write_text("hello")).read_text()
    'hello'
    """
    out = OutputSet()
    out.add_writer(path, writer)
    out.commit()
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))
