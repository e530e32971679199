"""Reading text tables (CSV, TXT): layout detection, a pandas fast path and a precise fallback.

A text table is one header row, then data rows; lines starting with ``#`` are comments
and blank lines are skipped. The separator is detected from the header and the first
data rows: tab, semicolon or comma, whichever splits the header and every sampled row
into the same number of fields (in that order of preference); failing that, the first
of comma, tab, semicolon found in the header. With a tab or semicolon separator, data
cells written with a decimal comma and no point (``0,5``) make the decimal mark a
comma (a European scope export: ``time;position;force`` / ``0,000;0,0;1,5``).

Only the columns asked for are parsed. The fast path is :func:`pandas.read_csv` (C
engine, float64, ``usecols``), which reads in bounded memory (the result plus the
parser's buffers). It is used when a scan of the file shows nothing it would read
differently from the precise reader: no ``#`` after the header, no decimal point in a
decimal-comma file, and exactly ``fields - 1`` separators on every data row (checked
by count). Whenever the fast path
fails or finds a non-finite value, the precise reader runs instead: a streaming pass
with Python's :mod:`csv` that names the first line with the wrong number of fields and
the first cell of each column that is not a number. Both give identical floats.

Files are decoded as UTF-8 (a byte-order mark is skipped), else as Windows-1252.
"""

from __future__ import annotations

import codecs
import csv
import math
import re
from array import array
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError

__all__ = ["ENGINES", "Table", "read_columns", "text_table"]

#: Readers of :func:`read_columns`: ``"auto"`` (pandas, falling back to Python), ``"pandas"``, ``"python"``.
ENGINES: tuple[str, ...] = ("auto", "pandas", "python")
#: Data rows after the header used to detect the separator and the decimal mark.
SAMPLE_ROWS = 20
#: Fewest samples a record may have: below this no fit or filter makes sense.
MIN_SAMPLES = 20

_MAX_LISTED = 12
_CHUNK = 1 << 20  # bytes per block of the scan
_SEPARATORS = ("\t", ";", ",")
_DECIMAL_COMMA_CELL = re.compile(r"^\s*[+-]?\d*,\d+(?:[eE][+-]?\d+)?\s*$")


@dataclass(frozen=True)
class Table:
    """A file's layout and names, values not yet read (text) or raw arrays (MAT).

    Parameters
    ----------
    path : pathlib.Path
        The file (for arrays in memory: their name).
    kind : {"csv", "mat", "frame", "memory"}
        Text table, MAT file, a table in memory (a pandas DataFrame or a mapping of
        arrays, :func:`ident.data.load_frame`) or the columns of a
        :class:`~ident.data.dataset.Dataset` (checked as a file's would be).
    names : tuple of str
        Headers (text), variable names (MAT) or column names (in memory), in order.
    comments : tuple of str
        Comment lines before the header (all of them when the precise reader ran).
    delimiter, decimal : str
        Separator and decimal mark of a text table.
    encoding : str
        Text encoding (``"utf-8-sig"`` or ``"cp1252"``).
    header_line : int
        File line of the header (1-based); the data start on the next line.
    fast : bool
        Whether the scan allows the pandas fast path.
    variables : mapping
        MAT and in memory: the raw arrays by name.
    name : str
        How messages name arrays in memory (``"DataFrame"``, a dataset's source); "": the path.
    """

    path: Path
    kind: str
    names: tuple[str, ...]
    comments: tuple[str, ...] = ()
    delimiter: str = ""
    decimal: str = "."
    encoding: str = ""
    header_line: int = 0
    fast: bool = False
    variables: Mapping[str, Any] = field(default_factory=dict)
    name: str = ""
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def label(self) -> str:
        """The file (or the arrays in memory), as named in messages."""
        return self.name or str(self.path)

    def where(self, index: int) -> str:
        """Human position of sample ``index`` (0-based): the file line, the MAT row, or the array index."""
        if self.kind == "csv":
            return f"line {self.line_numbers()[index]} (sample {index + 1})"
        if self.kind == "mat":
            return f"row {index + 1}"
        return f"index {index} (sample {index + 1})"

    def line_numbers(self) -> NDArray[np.int64]:
        """File line (1-based) of each data row of a text table (found by a pass over the file when needed)."""
        if "lines" not in self._cache:
            numbers = array("q")
            with _open_text(self) as handle:
                for number, _ in _data_lines(handle, self.header_line):
                    numbers.append(number)
            self._cache["lines"] = np.frombuffer(numbers, dtype=np.int64)
        return self._cache["lines"]

    def listing(self) -> str:
        """The headers or variables found, quoted, for messages."""
        noun = {"csv": "headers", "mat": "variables"}.get(self.kind, "columns")
        if not self.names:
            return f"no {noun} found"
        shown = ", ".join(repr(n) for n in self.names[:_MAX_LISTED])
        more = len(self.names) - _MAX_LISTED
        return f"{noun} found: {shown}" + (f" (and {more} more)" if more > 0 else "")

    def comment_lines(self) -> tuple[str, ...]:
        """All comment lines: those before the header and, once the precise reader ran, those after it."""
        return self.comments + self._cache.get("all_comments", ())

    @property
    def noun(self) -> str:
        """What one of :attr:`names` is, for messages: ``header``, ``variable`` or ``column``."""
        return {"csv": "header", "mat": "variable"}.get(self.kind, "column")

    @property
    def separator_name(self) -> str:
        """``"tab"``, ``"';'"`` or ``"','"``, for messages."""
        return "tab" if self.delimiter == "\t" else repr(self.delimiter)


# --------------------------------------------------------------------------- layout


def text_table(path: Path) -> Table:
    """Read the layout of the text table ``path``: comments, header, separator, decimal mark.

    Parameters
    ----------
    path : pathlib.Path
        The file (only read).

    Returns
    -------
    Table
        ``kind="csv"``; values are read by :func:`read_columns`.

    Raises
    ------
    InputError
        Binary content, an encoding that is neither UTF-8 nor Windows-1252, only
        comments, no header or no data rows.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = tempfile.TemporaryDirectory()
    >>> f = pathlib.Path(folder.name) / "scope.csv"
    >>> _ = f.write_text("time;position;force\\n0,000;0,0;1,5\\n0,001;0,1;1,6\\n")
    >>> t = text_table(f)
    >>> t.names, t.delimiter, t.decimal
    (('time', 'position', 'force'), ';', ',')
    >>> [float(v[1]) for v in read_columns(t, [(0, "time"), (2, "force")])]
    [0.001, 1.6]
    >>> folder.cleanup()
    """
    with open_binary(path) as handle:
        binary = b"\x00" in handle.read(_CHUNK)
    if binary:
        raise InputError(f"{path}: neither a text table (CSV) nor a MATLAB .mat file (binary content)")
    layout = _preamble(path, "utf-8-sig")
    if layout is None:
        layout = _preamble(path, "cp1252")
        if layout is None:
            raise InputError(f"{path}: neither a text table (CSV, UTF-8) nor a MATLAB .mat file")
    if not layout.header:
        if layout.comments:
            raise InputError(f"{path}: only comment lines, expected a header row and data rows")
        raise InputError(f"{path}: the file is empty, expected a header row and data rows")
    # the separator and decimal mark depend on ASCII characters only, the same in either encoding
    delimiter = _separator(layout.header, layout.sample)
    decimal = _decimal(delimiter, layout.sample)
    scan = _scan(path, (delimiter, "#", ".") if decimal == "," else (delimiter, "#"))
    if scan["nul"]:
        raise InputError(f"{path}: neither a text table (CSV) nor a MATLAB .mat file (binary content)")
    if not scan["utf8"] or layout.encoding == "cp1252":
        cp1252 = _preamble(path, "cp1252") if _decodes(path, "cp1252") else None
        if cp1252 is None:
            raise InputError(f"{path}: neither a text table (CSV, UTF-8) nor a MATLAB .mat file")
        layout = cp1252
    names = tuple(cell.strip() for cell in next(csv.reader([layout.header], delimiter=delimiter)))
    if not layout.sample:
        raise InputError(f"{path}: a header row but no data rows, expected at least {MIN_SAMPLES} samples")
    before = layout.before
    # pandas would read a '#' as a comment and, with decimal commas, accept decimal points too
    fast = scan["#"] == before.count("#") and (decimal == "." or scan["."] == before.count("."))
    table = Table(path=path, kind="csv", names=names, comments=layout.comments, delimiter=delimiter,
                  decimal=decimal, encoding=layout.encoding, header_line=layout.header_line, fast=fast)
    table._cache["separators_after_header"] = scan[delimiter] - before.count(delimiter)
    return table


@dataclass(frozen=True)
class _Preamble:
    encoding: str
    comments: tuple[str, ...]
    header: str            # "" when the file holds no header
    header_line: int
    sample: tuple[str, ...]  # the first data rows
    before: str            # the text up to and including the header line


def _preamble(path: Path, encoding: str) -> _Preamble | None:
    """Comments, header and first data rows decoded with ``encoding``; None when they do not decode."""
    comments: list[str] = []
    header, header_line = "", 0
    sample: list[str] = []
    before: list[str] = []
    try:
        with path.open("r", encoding=encoding, newline=None) as handle:
            for number, line in enumerate(iter(handle.readline, ""), start=1):
                before.append(line)
                kind = _classify(line)
                if kind is not None and kind[0]:
                    comments.append(kind[1])
                elif kind is not None:
                    header, header_line = kind[1], number
                    break
            if header:
                for _, line in _data_lines(handle, header_line):
                    sample.append(line)
                    if len(sample) >= SAMPLE_ROWS:
                        break
    except UnicodeDecodeError:
        return None
    return _Preamble(encoding, tuple(comments), header, header_line, tuple(sample), "".join(before))


def _scan(path: Path, characters: Sequence[str]) -> dict[str, Any]:
    """One pass over the bytes: NUL present, valid UTF-8, the count of each of ``characters`` (ASCII)."""
    counts = dict.fromkeys(characters, 0)
    decoder = codecs.getincrementaldecoder("utf-8")()
    utf8, nul = True, False
    with open_binary(path) as handle:
        while block := handle.read(_CHUNK):
            if b"\x00" in block:
                nul = True
                break
            for key in counts:
                counts[key] += block.count(key.encode())
            if utf8 and not (block.isascii() and not decoder.getstate()[0]):
                try:
                    decoder.decode(block)
                except UnicodeDecodeError:
                    utf8 = False
        if utf8 and not nul:
            try:
                decoder.decode(b"", final=True)
            except UnicodeDecodeError:
                utf8 = False
    out: dict[str, Any] = dict(counts)
    out["utf8"], out["nul"] = utf8, nul
    return out


def _decodes(path: Path, encoding: str) -> bool:
    decoder = codecs.getincrementaldecoder(encoding)()
    with open_binary(path) as handle:
        try:
            while block := handle.read(_CHUNK):
                decoder.decode(block)
            decoder.decode(b"", final=True)
        except UnicodeDecodeError:
            return False
    return True


def open_binary(path: Path) -> IO[bytes]:
    try:
        return path.open("rb")
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a data file (CSV or MAT)") from None
    except PermissionError:
        raise InputError(f"{path}: cannot read the file (permission denied)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the file ({exc.strerror or exc})") from None


def _open_text(table: Table) -> IO[str]:
    return table.path.open("r", encoding=table.encoding, newline=None)


def _comment(stripped: str) -> str:
    body = stripped[1:]
    return body.removeprefix(" ")


def _classify(line: str) -> tuple[bool, str] | None:
    """None for a blank line, else ``(is_comment, text)``: a comment without ``#``, a row without its newline."""
    stripped = line.strip()
    if not stripped:
        return None
    if stripped.startswith("#"):
        return True, _comment(stripped)
    return False, line.rstrip("\r\n")


def _lines(handle: IO[str], start: int) -> Iterator[tuple[int, str, bool]]:
    """``(file line, text, is_comment)`` of the non-blank lines after line ``start`` (see :func:`_classify`)."""
    number = start
    for line in iter(handle.readline, ""):
        number += 1
        kind = _classify(line)
        if kind is not None:
            yield number, kind[1], kind[0]


def _data_lines(handle: IO[str], header_line: int) -> Iterator[tuple[int, str]]:
    """``(file line, text)`` of the data rows after a handle positioned past line ``header_line``."""
    return ((number, text) for number, text, comment in _lines(handle, header_line) if not comment)


def _skip_to_data(handle: IO[str], header_line: int) -> None:
    for _ in range(header_line):
        handle.readline()


def _separator(header: str, sample: Sequence[str]) -> str:
    for candidate in _SEPARATORS:
        fields = header.count(candidate)
        if fields and all(line.count(candidate) == fields for line in sample):
            return candidate
    return next((d for d in (",", "\t", ";") if d in header), ",")


def _decimal(delimiter: str, sample: Sequence[str]) -> str:
    if delimiter == ",":
        return "."
    cells = [cell for line in sample for cell in line.split(delimiter)]
    if any(_DECIMAL_COMMA_CELL.match(cell) for cell in cells) and not any("." in cell for cell in cells):
        return ","
    return "."


# --------------------------------------------------------------------------- values


def read_columns(table: Table, columns: Sequence[tuple[int, str]], engine: str = "auto",
                 ) -> list[NDArray[np.float64]]:
    """The float64 values of text columns, in file units.

    Parameters
    ----------
    table : Table
        A text table from :func:`text_table`.
    columns : sequence of (int, str)
        Column index (0-based, in ``table.names``) and how to name it in messages
        (``"column 'force' (header 'u')"``), in the order non-numbers are reported.
    engine : {"auto", "pandas", "python"}, default "auto"
        ``"auto"``: pandas when the scan allows it, the precise reader otherwise or when
        pandas fails or finds a non-finite value. ``"pandas"`` fails with InputError
        where ``"auto"`` would fall back; ``"python"`` is the precise reader only.

    Returns
    -------
    list of ndarray
        One array per entry of ``columns``.

    Raises
    ------
    InputError
        A row with a different number of fields than the header (the first such line),
        a cell that is not a number (the first of the first column in ``columns`` order
        that has one), a field too large for the reader.
    """
    if engine not in ENGINES:
        raise InputError(f"The 'engine' parameter must be one of {', '.join(map(repr, ENGINES))}. "
                         f"Got {engine!r} instead.")
    indices = sorted({index for index, _ in columns})
    if engine != "python":
        values = _read_fast(table, indices) if table.fast else None
        if values is None and engine == "pandas":
            raise InputError(f"{table.label}: the pandas reader cannot read the file exactly; "
                             f"read it with the 'python' engine")
        if values is not None:
            table._cache["reader"] = "pandas"
            return [values[index] for index, _ in columns]
    values = _read_precise(table, columns, indices)
    table._cache["reader"] = "python"
    return [values[index] for index, _ in columns]


def _read_fast(table: Table, indices: list[int]) -> dict[int, NDArray[np.float64]] | None:
    """pandas' C reader; None when it fails or the result could differ from the precise reader's."""
    import pandas as pd

    with _open_text(table) as handle:
        _skip_to_data(handle, table.header_line)
        try:
            frame = pd.read_csv(handle, sep=table.delimiter, decimal=table.decimal, header=None, usecols=indices,
                                dtype=np.float64, engine="c", skip_blank_lines=True, quotechar='"',
                                index_col=False)
        except UnicodeDecodeError:
            return None
        except (ValueError, TypeError, OverflowError, IndexError, pd.errors.ParserError, pd.errors.EmptyDataError):
            return None
    rows = len(frame)
    if table._cache.get("separators_after_header") != (len(table.names) - 1) * rows:
        return None
    out: dict[int, NDArray[np.float64]] = {}
    for index in indices:
        column = np.ascontiguousarray(frame[index].to_numpy(dtype=np.float64))
        if not np.all(np.isfinite(column)):
            return None
        out[index] = column
    return out


def _read_precise(table: Table, columns: Sequence[tuple[int, str]], indices: list[int],
                  ) -> dict[int, NDArray[np.float64]]:
    """Streaming reader with Python's csv: exact messages for the first bad line or cell."""
    n_fields = len(table.names)
    values = {index: array("d") for index in indices}
    bad: dict[int, tuple[int, int, str]] = {}  # column -> (sample, line, cell)
    numbers = array("q")
    comments: list[str] = []
    current = [0]
    comma = table.decimal == ","

    def lines() -> Iterator[str]:
        for number, text, comment in _lines(handle, table.header_line):
            if comment:
                comments.append(text)
                continue
            current[0] = number
            yield text

    with _open_text(table) as handle:
        _skip_to_data(handle, table.header_line)
        reader = csv.reader(lines(), delimiter=table.delimiter)
        sample = 0
        while True:
            try:
                row = next(reader)
            except StopIteration:
                break
            except csv.Error as exc:
                reason = (f"a cell longer than {csv.field_size_limit()} characters" if "field larger" in str(exc)
                          else f"not a readable table row ({exc})")
                raise InputError(f"{table.label}: line {current[0]}: {reason}; "
                                 f"expected numbers") from None
            number = current[0]
            if len(row) != n_fields:
                raise InputError(f"{table.label}: line {number} has {len(row)} fields, the header has {n_fields} "
                                 f"({table.separator_name}-separated)")
            for index in indices:
                cell = row[index]
                try:
                    if comma and "." in cell:
                        raise ValueError(cell)  # a point in a decimal-comma file
                    value = float(cell.replace(",", ".") if comma else cell)
                except ValueError:
                    value = math.nan
                    if index not in bad:
                        bad[index] = (sample, number, cell)
                values[index].append(value)
            numbers.append(number)
            sample += 1
    units_row = len(bad) == len(indices) and all(sample == 0 for sample, _, _ in bad.values())
    for index, what in columns:
        if index in bad:
            _, number, cell = bad[index]
            shown = "an empty cell" if not cell.strip() else f"{cell.strip()!r}"
            hint = " (the file uses decimal commas)" if comma and "." in cell else ""
            if units_row:
                cells = ", ".join(repr(bad[i][2].strip()) for i in indices)
                hint = (f"; line {number} looks like a row of units under the header ({cells}): write each "
                        f"unit into its header as 'position [mm]', or make the line a comment with '#'")
            raise InputError(f"{table.label}: line {number} (sample {bad[index][0] + 1}), {what}: "
                             f"{shown} is not a number{hint}")
    table._cache["lines"] = np.frombuffer(numbers, dtype=np.int64)
    table._cache["all_comments"] = tuple(comments)
    return {index: np.frombuffer(values[index], dtype=np.float64).copy() for index in indices}
