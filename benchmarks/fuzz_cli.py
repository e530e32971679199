"""Fuzzing of the command line: random options and corrupted inputs for every command.

Every command of ``ident``'s parser is found by walking its subparsers; each case starts
from a cheap valid command line of that command (or, for a command this file does not
know, one built from the parser: its positionals given records), changes up to four of
its options to values drawn from valid, boundary (0, negative, NaN, inf, huge, tiny,
empty) and wrong-typed pools, may drop an option, and may replace an input file by a
corrupted copy (CSV: truncated, columns swapped or renamed, wrong units, NaN rows, binary
junk, time out of order; MAT: truncated, wrong variables; model JSON: truncated, wrong
kind, keys missing, wrong types). The command runs in-process (``ident.cli.main(argv)``)
in a fresh folder that already holds earlier outputs, and each case must end

* with exit 0, a sane result (files written, JSON finite, figures that are images), or
* with exit 2 and exactly one line on stderr apart from warnings, ``ident ...: error: ...``, or
* with exit 1 and ``ident CMD: failed: <reason>``;

never with a traceback (an exception out of ``main`` or ``Traceback`` in its output),
never with a file written, changed or left over (temporary) by a failed run, never with a
modified input. The whole ``demo`` runs for a minute: at most ``--demo-runs`` of its
cases may be valid (the others get at least one bad value).

Usage::

    nice python benchmarks/fuzz_cli.py [--cases 1200] [--seed S] [--commands fit-static ...] [--demo-runs 1] [--full]

The seed is printed; the same seed draws the same cases. The fast slice of these cases
is ``tests/test_fuzz.py``; interrupts (SIGINT, SIGTERM at random points) are
``benchmarks/kill_test.py``.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import hashlib
import io
import json
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# --------------------------------------------------------------------------- inputs

#: Rows of each shipped record kept for the fuzz inputs (shorter records, cheaper cases).
RECORD_ROWS = {"cv": ("constant_velocity.csv", 12000), "ps": ("presliding.csv", 30000), "frf": ("frf.csv", 12000)}
MODEL_FILES = {"static": "fitting/static.json", "gms": "fitting/gms.json", "plant": "fitting/plant.json",
               "truth": "data/frf.truth.json"}


@dataclasses.dataclass(frozen=True)
class Inputs:
    """The valid input files of the fuzz cases (a read-only folder) and their texts."""

    folder: Path
    files: dict[str, Path]

    def text(self, key: str) -> bytes:
        return self.files[key].read_bytes()


def make_inputs(folder: Path) -> Inputs:
    """Write the valid inputs: short records (CSV and MAT), model files, a reference CSV."""
    import numpy as np
    from scipy.io import savemat

    folder.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    for key, (name, rows) in RECORD_ROWS.items():
        lines = (ROOT / "data" / name).read_text().splitlines(keepends=True)
        head = [line for line in lines[:20] if line.startswith("#")]
        body = lines[len(head):len(head) + 1 + rows]
        files[key] = folder / f"{key}.csv"
        files[key].write_text("".join(head + body))
    for key, rel in MODEL_FILES.items():
        files[key] = folder / f"{key}.json"
        shutil.copy(ROOT / rel, files[key])
    _, header, rows = _csv_parts(files["cv"].read_bytes())
    names = header[0].strip().split(",")
    table = np.array([[float(c) for c in row.split(",")] for row in rows])
    files["mat"] = folder / "cv.mat"
    savemat(files["mat"], {n: table[:, names.index(n)] for n in ("time", "position", "force")})
    t = np.arange(0.0, 3.0, 1e-3)
    files["ref"] = folder / "ref.csv"
    files["ref"].write_text("time,position\n" + "".join(f"{a:.4f},{0.01 * math.sin(2 * math.pi * b):.9f}\n"
                                                        for a, b in zip(t, t)))
    return Inputs(folder, files)


# --------------------------------------------------------------------------- corruptions

CSV_CORRUPTIONS = ("truncate", "swap_columns", "rename_column", "position_mm", "time_ms", "nan_rows",
                   "binary_junk", "reverse_time", "duplicate_time", "empty", "header_only", "drop_column",
                   "text_cells", "semicolons")
MAT_CORRUPTIONS = ("truncate", "wrong_variables", "text_as_mat", "empty", "binary_junk")
JSON_CORRUPTIONS = ("truncate", "wrong_kind", "missing_key", "wrong_type", "not_json", "empty", "list",
                    "nan_value", "negative_value", "plant_as_model")
KIND = {"cv": "csv", "ps": "csv", "frf": "csv", "ref": "csv", "mat": "mat", "static": "json", "gms": "json",
        "plant": "json", "truth": "json"}


def _csv_parts(data: bytes) -> tuple[list[str], list[str], list[str]]:
    lines = data.decode().splitlines(keepends=True)
    head = [line for line in lines if line.startswith("#")]
    rest = [line for line in lines if not line.startswith("#")]
    return head, rest[:1], rest[1:]


def _scale_column(rows: list[str], index: int, factor: float) -> list[str]:
    out = []
    for row in rows:
        cells = row.rstrip("\n").split(",")
        if index < len(cells):
            try:
                cells[index] = repr(float(cells[index]) * factor)
            except ValueError:
                pass
        out.append(",".join(cells) + "\n")
    return out


def corrupt(data: bytes, kind: str, how: str, u: float) -> bytes:
    """A corrupted copy of ``data`` (a ``kind`` file: csv, mat, json); ``u`` in [0, 1) picks where."""
    if how == "empty":
        return b""
    if how == "truncate":
        return data[:int(u * len(data))]
    if how == "binary_junk":
        junk = bytes((i * 37 + int(u * 251)) % 256 for i in range(2048))
        cut = int(u * len(data))
        return data[:cut] + junk + data[cut + 2048:]
    if kind == "csv":
        head, header, rows = _csv_parts(data)
        names = header[0].rstrip("\n").split(",") if header else []
        i = int(u * max(len(names), 1)) % max(len(names), 1)
        j = (i + 1) % max(len(names), 1)
        if how == "swap_columns" and len(names) > 1:
            names[i], names[j] = names[j], names[i]
        elif how == "rename_column" and names:
            names[i] = names[i] + "_x"
        elif how == "drop_column" and names:
            names.pop(i)
            rows = [",".join(r.rstrip("\n").split(",")[:i] + r.rstrip("\n").split(",")[i + 1:]) + "\n" for r in rows]
        elif how == "position_mm" and "position" in names:
            rows = _scale_column(rows, names.index("position"), 1e3)
        elif how == "time_ms" and "time" in names:
            rows = _scale_column(rows, names.index("time"), 1e3)
        elif how == "nan_rows" and rows:
            k = int(u * len(rows))
            rows[k:k] = [",".join(["nan"] * len(names)) + "\n"] * 3
        elif how == "reverse_time" and rows:
            k = int(u * len(rows))
            rows = rows[:k] + rows[k:][::-1]
        elif how == "duplicate_time" and rows:
            k = int(u * len(rows))
            rows.insert(k, rows[k])
        elif how == "header_only":
            rows = []
        elif how == "text_cells" and rows:
            k = int(u * len(rows))
            rows[k] = ",".join(["abc"] * len(names)) + "\n"
        elif how == "semicolons":
            rows = [r.replace(",", ";") for r in rows]
        line = ",".join(names) + "\n" if header else ""
        return "".join(head + [line] + rows).encode()
    if kind == "mat":
        if how == "wrong_variables":
            import numpy as np
            from scipy.io import savemat

            buffer = io.BytesIO()
            savemat(buffer, {"a": np.arange(100.0), "b": np.ones((3, 3)), "position": np.array([1.0])})
            return buffer.getvalue()
        if how == "text_as_mat":
            return b"time,position,force\n0,0,0\n1,1,1\n"
        return data
    # json
    if how == "not_json":
        return b"{'model': gms}"
    try:
        document = json.loads(data)
    except ValueError:
        return data
    params = document.get("parameters", {}) if isinstance(document, dict) else {}
    names = sorted(params)
    name = names[int(u * len(names)) % len(names)] if names else None
    if how == "wrong_kind":
        document["model"] = ["lugre", "dahl", "bogus", "plant", "stribeck", 3, None][int(u * 7)]
    elif how == "missing_key":
        keys = sorted(document) + [f"parameters.{n}" for n in names]
        key = keys[int(u * len(keys)) % len(keys)]
        if key.startswith("parameters."):
            params.pop(key.split(".", 1)[1])
        else:
            document.pop(key)
    elif how == "wrong_type" and name is not None:
        params[name]["value"] = ["20", [1, 2], None, {"a": 1}, True, "nan"][int(u * 6)]
    elif how == "nan_value" and name is not None:
        return json.dumps(document).replace(json.dumps(params[name]["value"]), "NaN", 1).encode()
    elif how == "negative_value" and name is not None:
        value = params[name]["value"]
        params[name]["value"] = [-abs(v) for v in value] if isinstance(value, list) else -abs(value) - 1.0
    elif how == "list":
        document = [document]
    elif how == "plant_as_model":
        document = {"format": "ident-model", "version": 1, "model": "plant",
                    "parameters": {"mass": {"value": 20.0}, "damping": {"value": 0.0}}}
    return json.dumps(document).encode()


def corruption_names(key: str) -> tuple[str, ...]:
    return {"csv": CSV_CORRUPTIONS, "mat": MAT_CORRUPTIONS, "json": JSON_CORRUPTIONS}[KIND[key]]


# --------------------------------------------------------------------------- the parser

@dataclasses.dataclass(frozen=True)
class Option:
    """One argument of a command, as argparse knows it."""

    flag: str | None  # None: positional
    dest: str
    takes_value: bool
    many: bool  # nargs + / *
    kind: str  # float, int, choice, flag, text
    choices: tuple[str, ...] = ()
    required: bool = False
    repeat: bool = False  # action "append": each occurrence adds a value


def commands() -> dict[str, list[Option]]:
    """Every command of the parser and its arguments (help and version left out)."""
    from ident.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    found: dict[str, list[Option]] = {}
    for name, p in sub.choices.items():
        options = []
        for action in p._actions:
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
                continue
            takes = action.nargs != 0
            if action.choices is not None:
                kind = "choice"
            elif not takes:
                kind = "flag"
            elif action.type is float:
                kind = "float"
            elif action.type is int:
                kind = "int"
            else:
                kind = "text"
            options.append(Option(action.option_strings[-1] if action.option_strings else None, action.dest, takes,
                                  action.nargs in ("+", "*"), kind,
                                  tuple(str(c) for c in action.choices or ()), bool(action.required),
                                  isinstance(action, argparse._AppendAction)))
        found[name] = options
    return found


# --------------------------------------------------------------------------- value pools

#: Placeholders: ``@key`` a valid input, ``@bad`` the corrupted copy, ``@missing`` a file that
#: does not exist, ``@dir`` an existing folder, ``@old`` an existing earlier output.
BOUNDARY_NUMBERS = ("0", "-1", "-0.5", "nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "", "0.0", "5e-324")
WRONG_VALUES = ("abc", "1,5", "0x10", "[1]", "1 2", "None", "--", "1e", "true", "é", "-")
BOUNDARY_INTS = ("0", "-1", "99999999999999999999", "", "2147483648", "-2147483649", "1e3", "3.5")
PATHS_BAD = ("@missing", "@dir", "", "/dev/null", "@bad", "@old", "out", "@old/x", "a\x00b", "x" * 300)
OUT_VALID = ("out/new/file.json", "@old", "out/x.json")
PLOT_VALID = ("out/fig.png", "out/fig.svg", "out/fig.pdf")
PLOT_BAD = ("fig.xyz", "fig", "@dir", "", "/dev/null", "@old", "@input")

#: Valid values by (command, dest) and by dest alone.
VALID: dict[str, tuple[str, ...]] = {
    "force_gain": ("1", "2.5", "-1", "1e-6", "1e6"), "seed": ("0", "1", "7"),
    "mass": ("20", "19.5", "1e-9", "1e9"), "cutoff": ("50", "20", "499", "0.01"),
    "decimate": ("10", "5", "1", "1000"), "nperseg": ("256", "512", "32", "100"),
    "min_coherence": ("0.9", "0.5", "0.999", "1e-9"), "elements": ("auto", "3", "4", "1"),
    "radius": ("0.03", "0.01", "1e-6"), "frequency": ("1", "2", "0.5"), "duration": ("0.25", "0.5", "3"),
    "sample_time": ("1e-3", "5e-4", "2e-3", "5e-3"), "substeps": ("1", "3", "50"),
    "encoder": ("5e-9", "1e-6", "1e-3"), "noise": ("2e-9", "0", "1e-3"), "observer": ("0", "50", "2000"),
    "force_limit": ("400", "100", "1"), "bandwidth": ("30", "10", "300"), "lam": ("300", "100", "5000"),
    "K": ("40", "80", "1e4"), "delta": ("2e-4", "1e-3", "10"), "phi": ("2e-4", "1e-3", "10"),
    "column": ("time=time", "position=position", "force=force", "force=force:N", "position=position:m"),
    "sweep": ("K=10:40:2", "lam=100:300:2", "bandwidth=10:30:2", "lam=100:10000:2"),
    "compare": ("smc", "smc-pseudo+ff", "pid", "smc-sat"), "baseline": ("pid",),
    "reference": ("circle", "sine", "@ref"), "model": ("@gms", "@static", "@truth"),
    "plant_params": ("@plant",), "plant_model": ("@truth", "@gms"), "static": ("@static", "none", "@gms"),
    "out": OUT_VALID, "plot": PLOT_VALID,
}
WRONG_TEXT: dict[str, tuple[str, ...]] = {
    "column": ("bogus", "=x", "time=", "time=nonexistent", "velocity=v", "force=force:parsec", "time=time:ms",
               "position=position:mm", "force=force:kN", "time=position"),
    "sweep": ("bogus", "K=0:40:3", "K=nan:1:2", "K=10:10:2", "K=10:40:1", "K=10:40:100000000", "delta=1:2:2",
              "K=1e-300:1e300:3", "K=10:40", "phi=inf:1:2"),
    "compare": ("bogus", "smc+ff+ff", "pid+ff", "+ff", ""),
    "baseline": ("bogus", "smc", ""),
    "elements": ("0", "21", "x", "-3", "auto2", "1e1", ""),
    "reference": ("@bad", "@missing", "@dir", "", "Circle"),
}
#: Per command: the inputs its records and model files come from.
RECORD_OF = {"fit-static": ("cv", "mat"), "fit-plant": ("frf",), "fit-gms": ("ps",)}
#: Cheap valid command lines; a command not listed gets one built from its parser.
BASE: dict[str, list[str]] = {
    "generate": ["generate", "frf", "--out", "out/rec.csv"],
    "fit-static": ["fit-static", "@cv", "--out", "@old"],
    "fit-plant": ["fit-plant", "@frf", "--static", "@static", "--out", "@old"],
    "fit-gms": ["fit-gms", "@ps", "--static", "@static", "--mass", "20", "--elements", "4", "--no-refine",
                "--no-compare", "--quiet", "--out", "@old"],
    "validate": ["validate", "--controller", "pid", "--model", "@gms", "--plant-params", "@plant", "--frequency", "1",
                 "--duration", "0.25", "--sample-time", "1e-3", "--out", "out/val"],
    "demo": ["demo", "--out", "out/demo"],
}
#: Commands whose valid case takes long: their cases get at least one bad value (unless allowed).
EXPENSIVE = ("demo",)
PRINT_ONLY = ("predict",)  # without --out these commands print and write nothing
#: Options that keep a command cheap: never dropped in the fast slice (``cheap``).
KEEP_CHEAP = {"fit-gms": ("--no-refine", "--no-compare")}
#: Folder outputs (the --out of these commands names a folder).
FOLDER_OUT = ("validate", "demo")


def _pools(command: str, option: Option) -> dict[str, tuple[str, ...]]:
    """valid / boundary / wrong values of one option (argv strings, placeholders)."""
    dest = option.dest
    if option.kind == "flag":
        return {"valid": ("",), "boundary": (), "wrong": ()}
    if option.kind == "choice":
        return {"valid": option.choices, "boundary": ("",),
                "wrong": ("bogus", option.choices[0].upper(), option.choices[0] + " ")}
    valid = VALID.get(dest, ())
    if dest == "data" or dest == "validate_on":
        valid = tuple(f"@{k}" for k in RECORD_OF.get(command, ("cv",)))
    if dest == "out" and command in FOLDER_OUT:
        valid = ("out/run", "out/new/deeper", "out")
    if command == "generate" and dest == "out":
        valid = ("out/rec.csv", "out/new/rec.csv", "@old")
    if option.kind == "float":
        return {"valid": valid or ("1",), "boundary": BOUNDARY_NUMBERS, "wrong": WRONG_VALUES}
    if option.kind == "int":
        return {"valid": valid or ("1",), "boundary": BOUNDARY_INTS, "wrong": WRONG_VALUES}
    if dest == "plot":
        return {"valid": valid, "boundary": ("",), "wrong": PLOT_BAD}
    wrong = WRONG_TEXT.get(dest, PATHS_BAD + WRONG_VALUES[:3])
    if dest == "out":  # an existing file here is an earlier output (@old) or an input (@input), never @bad
        wrong = tuple(w for w in wrong if w != "@bad") + ("@input",)
    return {"valid": valid or ("@cv",), "boundary": ("", "@missing"), "wrong": wrong}


# --------------------------------------------------------------------------- cases

@dataclasses.dataclass(frozen=True)
class Case:
    """One command line (with placeholders) and the corruption of its ``@bad`` file."""

    command: str
    argv: tuple[str, ...]
    bad: tuple[str, str, float] | None  # (input key, corruption, where)
    old_outputs: bool  # the folder holds earlier outputs at the command's paths
    all_valid: bool  # no value was drawn from a boundary or wrong pool

    def describe(self) -> str:
        bad = f"  [@bad = {self.bad[0]} {self.bad[1]} at {self.bad[2]:.2f}]" if self.bad else ""
        return "ident " + " ".join(_quote(a) for a in self.argv) + bad


def _quote(word: str) -> str:
    return word if word and re.fullmatch(r"[\w@./:=+,-]+", word) else repr(word)


def base_argv(command: str, options: list[Option]) -> list[str]:
    """A valid command line: the known cheap one, else the required arguments filled in."""
    if command in BASE:
        return list(BASE[command])
    argv = [command]
    for option in options:
        if option.required or option.flag is None:
            value = _pools(command, option)["valid"][0]
            argv += ([option.flag] if option.flag else []) + ([value] if option.takes_value else [])
    return argv


def _split(argv: list[str], options: list[Option]) -> tuple[list[str], dict[str, list[str]]]:
    """``argv`` (after the command) -> positionals and {flag: values} (in order)."""
    flags = {o.flag: o for o in options if o.flag}
    positionals: list[str] = []
    given: dict[str, list[str]] = {}
    i = 0
    while i < len(argv):
        word = argv[i]
        if word in flags:
            option = flags[word]
            if not option.takes_value:
                given[word] = []
                i += 1
            elif option.many:
                j = i + 1
                while j < len(argv) and argv[j] not in flags:
                    j += 1
                given[word] = argv[i + 1:j]
                i = j
            else:
                given.setdefault(word, []).extend(argv[i + 1:i + 2])
                i += 2
        else:
            positionals.append(word)
            i += 1
    return positionals, given


@st.composite
def cases(draw: Callable[..., Any], command: str, options: list[Option], allow_valid_expensive: bool = True,
          cheap: bool = False) -> Case:
    """Hypothesis strategy: a case of ``command`` (see the module docstring).

    ``allow_valid_expensive`` False gives an :data:`EXPENSIVE` command at least one bad
    value; ``cheap`` keeps the :data:`KEEP_CHEAP` options.
    """
    argv = base_argv(command, options)
    positionals, given = _split(argv[1:], options)
    positional_options = [o for o in options if o.flag is None]
    all_valid = True
    mutable = [o for o in options if not (cheap and o.flag in KEEP_CHEAP.get(command, ()))]
    for _ in range(draw(st.integers(0, 4))):
        option = draw(st.sampled_from(mutable))
        pools = _pools(command, option)
        modes = [m for m in ("valid", "boundary", "wrong") if pools[m]] + ["drop"]
        mode = draw(st.sampled_from(modes))
        if mode != "valid":
            all_valid = False
        if option.flag is None:
            k = positional_options.index(option)
            if mode == "drop":
                if k < len(positionals):
                    positionals.pop(k)
                continue
            value = draw(st.sampled_from(pools[mode]))
            if k < len(positionals):
                positionals[k] = value
            else:
                positionals.append(value)
            continue
        if mode == "drop" or option.kind == "flag":
            if mode == "drop":
                given.pop(option.flag, None)
            else:
                given[option.flag] = []
            continue
        if option.many:
            values = draw(st.lists(st.sampled_from(pools[mode]), min_size=1, max_size=2))
        elif option.repeat:  # a repeatable option (--column): one more occurrence
            values = given.get(option.flag, []) + [draw(st.sampled_from(pools[mode]))]
        else:
            values = [draw(st.sampled_from(pools[mode]))]
        given[option.flag] = values
    bad = None
    files = [i for i, w in enumerate(positionals) if w.startswith("@") and w[1:] in KIND]
    files_in_options = [(flag, i) for flag, vals in given.items() for i, w in enumerate(vals)
                        if w.startswith("@") and w[1:] in KIND]
    if (files or files_in_options) and draw(st.booleans()):
        where = draw(st.sampled_from([("pos", i) for i in files] + [("opt", f) for f in files_in_options]))
        if where[0] == "pos":
            key = positionals[where[1]][1:]
            positionals[where[1]] = "@bad"
        else:
            flag, i = where[1]
            key = given[flag][i][1:]
            given[flag][i] = "@bad"
        bad = (key, draw(st.sampled_from(corruption_names(key))), draw(st.floats(0.0, 0.999)))
        all_valid = False
    if any(w == "@bad" for w in positionals + [v for vals in given.values() for v in vals]) and bad is None:
        key = (RECORD_OF.get(command) or ("cv",))[0]
        bad = (key, draw(st.sampled_from(corruption_names(key))), draw(st.floats(0.0, 0.999)))
    if command in EXPENSIVE and not allow_valid_expensive:
        # One value that is refused before any work: a wrong-typed number or an output that cannot be written.
        choices = [(o.flag, v) for o in options if o.flag and o.kind in ("int", "float") for v in WRONG_VALUES[:4]]
        choices += [(o.flag, v) for o in options if o.flag and o.dest == "out" for v in ("@old", "/dev/null", "")]
        flag, value = draw(st.sampled_from(choices))
        given[flag] = [value]
        all_valid = False
    words = [command] + positionals
    repeated = {o.flag for o in options if o.repeat}
    for flag, values in given.items():
        if flag in repeated:
            for v in values:
                words += [flag, v]
        else:
            words += [flag] + values
    return Case(command, tuple(words), bad, draw(st.booleans()), all_valid)


# --------------------------------------------------------------------------- running a case

@dataclasses.dataclass(frozen=True)
class Outcome:
    """What a case did and what it broke."""

    case: Case
    code: int | None
    stdout: str
    stderr: str
    seconds: float
    problems: tuple[str, ...]  # "traceback", "exit code", "output from a failed run", "modified input", ...

    def line(self) -> str:
        err = [w for w in self.stderr.splitlines() if w.strip()]
        return err[-1] if err else (self.stdout.strip().splitlines() or [""])[-1]


class CaseTimeout(BaseException):
    """A case ran longer than its limit."""


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def snapshot(folder: Path) -> dict[str, str]:
    """Every file (hash) and folder ("<dir>") under ``folder``; symlinks followed for files."""
    out: dict[str, str] = {}
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_dir():
            out[rel] = "<dir>"
        else:
            try:
                out[rel] = _digest(path)
            except OSError:
                out[rel] = "<unreadable>"
    return out


def _resolve(word: str, inputs: Inputs, folder: Path, bad_path: Path | None, first_input: str) -> str:
    def one(match: re.Match[str]) -> str:
        key = match.group(1)
        if key == "bad":
            return str(bad_path)
        if key == "missing":
            return str(folder / "missing.csv")
        if key == "dir":
            return str(folder / "out")
        if key == "old":
            return str(folder / "out" / "old.json")
        if key == "input":
            return first_input
        return str(inputs.files[key]) if key in inputs.files else match.group(0)

    return re.sub(r"@(\w+)", one, word)


_STRICT = re.compile(r"^ident(?: [\w-]+)?: error: \S.*$")
_FAILED = re.compile(r"^ident [\w-]+: failed: .{8,}$")
_WARNING = re.compile(r"^ident(?: [\w-]+)?: warning: ")
_RAW_WARNING = re.compile(r"\.py:\d+: \w*Warning: ")


def _finite_json(text: str) -> bool:
    def refuse(word: str) -> float:
        raise ValueError(word)

    try:
        json.loads(text, parse_constant=refuse)
    except ValueError:
        return False
    return True


def check(case: Case, code: int | None, out: str, err: str, raised: BaseException | None,
          before: dict[str, str], after: dict[str, str], inputs_before: dict[str, str],
          inputs_after: dict[str, str], input_names: set[str], folder: Path) -> list[str]:
    """The invariants of a case (see the module docstring); the problems found."""
    problems: list[str] = []
    if isinstance(raised, CaseTimeout):
        return ["timeout"]
    if raised is not None or "Traceback" in err or "Traceback" in out:
        problems.append("traceback")
    lines = [w for w in err.replace("\r", "\n").splitlines() if w.strip()]
    if any(_RAW_WARNING.search(w) for w in lines):
        problems.append("raw warning")  # a Python warning with its file and source line, not one line
    errors = [w for w in lines if w.startswith("ident") and not _WARNING.match(w)]
    if code == 2:
        if len(errors) != 1 or not _STRICT.match(errors[0]) or lines[-1] != errors[0]:
            problems.append("exit code")  # exit 2 without exactly one error line (progress lines may precede it)
    elif code == 1:
        if not any(_FAILED.match(w) for w in lines):
            problems.append("exit code")
    elif code == 0:
        changed = [k for k, v in after.items() if before.get(k) != v and v != "<dir>"]
        if not changed and not (case.command in PRINT_ONLY and "--out" not in case.argv):
            problems.append("no output from a run that succeeded")
        for rel in changed:
            if rel.endswith(".json") and not _finite_json((folder / rel).read_text(errors="replace")):
                problems.append(f"not finite JSON: {rel}")
            if rel.endswith(".png") and not (folder / rel).read_bytes().startswith(b"\x89PNG"):
                problems.append(f"not a PNG: {rel}")
        if not out.strip():
            problems.append("nothing printed")
        if "" in case.argv:
            problems.append("empty value accepted")  # an empty name or number is never a silent default
    else:
        problems.append("exit code")
    if code != 0 and after != before:
        problems.append("output from a failed run")
    temporaries = [k for k in after if Path(k).name.startswith(".") or ".ident-tmp-" in k]
    if temporaries:
        problems.append("temporary file left")
    if inputs_after != inputs_before or any(before.get(n) != after.get(n) for n in input_names):
        problems.append("modified input")
    return problems


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    def expire(signum: int, frame: object) -> None:
        raise CaseTimeout()

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_case(case: Case, inputs: Inputs, work: Path, timeout: float = 300.0) -> Outcome:
    """Run one case in a fresh folder under ``work``; check every invariant."""
    from ident.cli import main

    folder = Path(tempfile.mkdtemp(prefix=f"{case.command}-", dir=work))
    (folder / "out").mkdir()
    (folder / "out" / "notes.txt").write_text("the user's own file\n")
    if case.old_outputs:
        (folder / "out" / "old.json").write_text('{"an": "earlier output"}\n')
        (folder / "out" / "fig.png").write_bytes(b"\x89PNG earlier figure")
        (folder / "out" / "run").mkdir()
        (folder / "out" / "run" / "metrics.json").write_text('{"earlier": 1}\n')
    else:
        (folder / "out" / "old.json").write_text('{"an": "earlier output"}\n')
    bad_path = None
    if case.bad is not None:
        key, how, u = case.bad
        bad_path = folder / f"bad{inputs.files[key].suffix}"
        bad_path.write_bytes(corrupt(inputs.text(key), KIND[key], how, u))
    first_input = next((str(inputs.files[w[1:]]) for w in case.argv if w[1:] in inputs.files and w.startswith("@")),
                       str(inputs.files["cv"]))
    argv = [_resolve(w, inputs, folder, bad_path, first_input) for w in case.argv]
    input_names = {"out/notes.txt"} | ({bad_path.name} if bad_path is not None else set())
    before = snapshot(folder)
    inputs_before = snapshot(inputs.folder)
    out, err = io.StringIO(), io.StringIO()
    code: int | None = None
    raised: BaseException | None = None
    cwd = os.getcwd()
    t0 = time.perf_counter()
    try:
        os.chdir(folder)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), _time_limit(timeout):
            code = main(argv)
    except (Exception, CaseTimeout, SystemExit) as exc:  # a traceback for the user (or a hang)
        raised = exc
        import traceback

        err.write("".join(traceback.format_exception(exc)))
    finally:
        os.chdir(cwd)
    seconds = time.perf_counter() - t0
    after = snapshot(folder)
    problems = check(case, code, out.getvalue(), err.getvalue(), raised, before, after, inputs_before,
                     snapshot(inputs.folder), input_names, folder)
    shutil.rmtree(folder, ignore_errors=True)
    if code in (130, 143):  # the in-process command caught an interrupt meant for the fuzzing: stop
        raise KeyboardInterrupt
    return Outcome(case, code, out.getvalue(), err.getvalue(), seconds, tuple(problems))


# --------------------------------------------------------------------------- the long run

#: Share of the cases per command (a command not listed gets the average share).
WEIGHTS = {"generate": 1.0, "fit-static": 1.0, "fit-plant": 1.0, "fit-gms": 1.0, "validate": 1.2, "demo": 0.3}


def fuzz(command: str, n: int, seed: int, inputs: Inputs, work: Path, options: list[Option],
         record: Callable[[Outcome], None], demo_runs: int = 0, cheap: bool = True) -> None:
    """Run ``n`` hypothesis cases of ``command`` (seeded), passing each outcome to ``record``."""
    valid_expensive = [demo_runs]

    @hypothesis_seed(seed)
    @settings(max_examples=n, deadline=None, database=None, derandomize=False, phases=(Phase.generate,),
              suppress_health_check=list(HealthCheck))
    @given(st.data())
    def body(data: st.DataObject) -> None:
        allow = valid_expensive[0] > 0
        case = data.draw(cases(command, options, allow_valid_expensive=allow, cheap=cheap))
        if command in EXPENSIVE and case.all_valid:
            valid_expensive[0] -= 1
        record(run_case(case, inputs, work))

    body()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1200, help="cases in all, shared by the commands")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--commands", nargs="+", default=None, help="commands to fuzz (default: every one)")
    parser.add_argument("--demo-runs", type=int, default=1, help="valid (full, about a minute) demo runs allowed")
    parser.add_argument("--full", action="store_true", help="also drop the options that keep a case cheap "
                        "(fit-gms --no-refine, --no-compare: about 10 s a case)")
    parser.add_argument("--verbose", action="store_true", help="print every case")
    args = parser.parse_args()
    seed = args.seed if args.seed is not None else int(time.time()) % 100000
    found = commands()
    names = args.commands or list(found)
    weights = {n: WEIGHTS.get(n, 1.0) for n in names}
    total = sum(weights.values())
    share = {n: max(1, round(args.cases * w / total)) for n, w in weights.items()}
    print(f"fuzz: {sum(share.values())} cases over {', '.join(names)}, seed {seed}", flush=True)
    counts: dict[str, collections.Counter] = {n: collections.Counter() for n in names}
    bad: list[Outcome] = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ident-fuzz-") as tmp:
        inputs = make_inputs(Path(tmp) / "inputs")
        for i, name in enumerate(names):
            def record(outcome: Outcome, name: str = name) -> None:
                c = counts[name]
                c["cases"] += 1
                c[f"exit {outcome.code}"] += 1
                c["seconds"] += outcome.seconds
                for p in outcome.problems:
                    c[p] += 1
                if outcome.problems:
                    bad.append(outcome)
                if args.verbose or outcome.problems:
                    flag = "!! " + ", ".join(outcome.problems) if outcome.problems else ""
                    print(f"  {outcome.code} {outcome.seconds:5.2f}s {outcome.case.describe()[:200]} -> "
                          f"{outcome.line()[:200]} {flag}", flush=True)

            t1 = time.perf_counter()
            fuzz(name, share[name], seed + i, inputs, Path(tmp), found[name], record, args.demo_runs,
                 cheap=not args.full)
            c = counts[name]
            print(f"{name}: {c['cases']} cases in {time.perf_counter() - t1:.0f} s, exits "
                  f"{ {k: v for k, v in sorted(c.items()) if k.startswith('exit')} }", flush=True)
    kinds = ("traceback", "exit code", "output from a failed run", "modified input", "temporary file left",
             "timeout")
    print()
    print(f"seed {seed}: {sum(c['cases'] for c in counts.values())} cases in {time.perf_counter() - t0:.0f} s")
    print(f"{'command':<11} {'cases':>5} {'exit 0':>6} {'exit 1':>6} {'exit 2':>6} " +
          " ".join(f"{k[:14]:>14}" for k in kinds))
    for name in names:
        c = counts[name]
        print(f"{name:<11} {c['cases']:5d} {c['exit 0']:6d} {c['exit 1']:6d} {c['exit 2']:6d} " +
              " ".join(f"{c[k]:14d}" for k in kinds))
    others = sorted({p for o in bad for p in o.problems} - set(kinds))
    for p in others:
        print(f"also: {p}: {sum(p in o.problems for o in bad)}")
    for o in bad[:30]:
        print(f"FAILED CASE ({', '.join(o.problems)}): {o.case.describe()}\n    exit {o.code}: "
              + "\n    ".join(o.stderr.strip().splitlines()[-6:]))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
