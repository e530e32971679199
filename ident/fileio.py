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
import os
import re
import secrets
import signal
import stat
from collections.abc import Callable, Collection, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from ident.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = [
    "TEMP_MARK",
    "OutputSet",
    "Terminated",
    "atomic_write",
    "atomic_write_text",
    "check_distinct",
    "check_output_path",
    "signals_blocked",
]

TEMP_MARK = ".ident-tmp-"
"""Marker in the name of every temporary output file: ``.NAME.ident-tmp-PID-RANDOM``."""

_TEMP_RE = re.compile(r"^\..+\.ident-tmp-(\d+)-[0-9a-f]+$")
_SIGNALS = {signal.SIGINT, signal.SIGTERM}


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
    if not os.access(probe, os.W_OK | os.X_OK):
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

    def __init__(self) -> None:
        self._items: list[tuple[Path, Callable[[Path], object]]] = []
        self._committed = False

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
        fmt = Path(path).suffix.lower().lstrip(".")
        if not fmt:
            raise InputError(f"{path}: a figure file needs an ending that names its format (.png, .svg, .pdf)")
        self.add_writer(path, lambda tmp: figure.savefig(tmp, format=fmt, dpi=dpi))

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
