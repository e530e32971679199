"""Command line: ``ident <command>``. Parse, call one library function, write, print.

Each command lives in its own module of this package with two functions,
``add_parser(subparsers)`` and ``run(args) -> int``. Errors: an
:class:`~ident.errors.InputError` (bad usage or input) prints one line on stderr and
exits with 2; a :class:`~ident.errors.FitError` (a computation failed) exits with 1.
numpy, scipy, casadi and matplotlib are imported inside the commands, so that
``ident --help`` stays fast.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import os
import re
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, TextIO

COMMANDS = ("generate", "plan", "fit_static", "fit_plant", "fit_gms", "validate", "tune", "predict", "replay", "export",
            "demo")


EPILOG = """\
outputs: --out and --plot are checked before any work: an empty name, an existing folder where
  a file is wanted (or a file where a folder is wanted), a device such as /dev/null, an output
  that is one of the command's inputs, a parent that is a file, or a folder that is not
  writable exits 2. Missing folders are created. A command writes all its files together at
  the end (each to a temporary beside it, then renamed into place), so an interrupt leaves the
  earlier files, never a mix; into an output folder it writes only its own named files. A
  symlinked output is written through (the link stays, its target gets the new content).
exit codes: 0 done, 1 a computation failed, 2 bad usage or bad input, 130 interrupted
  (Ctrl-C), 143 terminated (SIGTERM); an interrupted command writes nothing.
  A closed standard output (| head -1) does not stop a command: it writes its files and exits 0.
"""


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line with exit code 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")

    def format_help(self) -> str:
        # An epilog may be a function: its text needs the models, which help alone should load.
        if callable(self.epilog):
            self.epilog = self.epilog()
        return super().format_help()


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The full argument parser with every available command.

    Parameters
    ----------
    only : str, optional
        A command name (``fit-static``): the parser with that command alone, for parsing
        its command line (the other commands' modules are not loaded).

    Examples
    --------
    >>> sub = next(a for a in build_parser("fit-static")._actions if isinstance(a, argparse._SubParsersAction))
    >>> list(sub.choices)
    ['fit-static']
    """
    parser = _Parser(
        prog="ident",
        description="Identify friction in precision drives and test friction compensators in closed loop.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from ident import __version__

    parser.add_argument("--version", action="version", version=f"friction-ident {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    names = COMMANDS if only is None else [only.replace("-", "_")]
    for name in names:
        try:
            module = importlib.import_module(f"ident.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"ident.cli.{name}":
                continue  # command not built yet
            raise
        module.add_parser(sub)
    return parser


BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")
"""Environment variables that set the number of BLAS threads; when none is set, the CLI sets one."""


def one_blas_thread() -> None:
    """Run BLAS on one thread unless the user chose otherwise (one of :data:`BLAS_THREAD_VARIABLES`).

    The fits' linear algebra is on tall, thin matrices (a 60,000 x 20 Jacobian), where a second
    BLAS thread costs more than it gives (benchmarks/RESULTS.md). Set before numpy loads, by
    the console command only (``main()`` without ``argv``): a Python caller's process is left
    as it is.
    """
    if "numpy" not in sys.modules and not any(os.environ.get(name) for name in BLAS_THREAD_VARIABLES):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ident`` console script.

    Exit codes: 0 done, 1 a computation failed, 2 bad usage or bad input, 130 interrupted
    (SIGINT, Ctrl-C), 143 terminated (SIGTERM). An interrupted command writes nothing: its
    outputs are committed together at the end (:class:`ident.fileio.OutputSet`). A closed
    standard output (``| head -1``) does not stop a command: its files are still written,
    the rest of its text is dropped, and it exits as it would have (0 when done).
    """
    import signal

    if argv is None:
        one_blas_thread()
    received: list[int] = []

    def on_signal(signum: int, frame: object) -> None:
        # Remembered: a library may turn the interrupt into another error (an interrupted
        # import raises ImportError), which is then still reported as the interrupt.
        received.append(signum)
        if argv is None:  # the console script's own process, which ends with this command
            # A worker thread that then fails on what the interrupt left half done (a module whose
            # import it cut short) must not print a traceback after the command's one line.
            import threading

            threading.excepthook = lambda args: None
            sys.unraisablehook = lambda unraisable: None
        if signum == signal.SIGTERM:
            from ident.fileio import Terminated

            raise Terminated(signum)
        raise KeyboardInterrupt

    previous: dict[int, Any] = {}
    if threading_is_main():
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, on_signal)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not when SIGINT is ignored
            previous[signal.SIGINT] = signal.signal(signal.SIGINT, on_signal)
    try:
        try:
            code = _main(argv)
        except (KeyboardInterrupt, Exception) as exc:  # an interrupt, or an error a library made of one
            if not isinstance(exc, KeyboardInterrupt) and not received:
                raise
            words = list(sys.argv[1:] if argv is None else argv)
            name = next((w for w in words if not w.startswith("-")), "")
            _say(f"ident {name}: interrupted" if name.replace("-", "_") in COMMANDS else "ident: interrupted")
            code = _interrupt_code(exc, received)
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)
        if argv is None and threading_is_main():
            # The process ends now, its files committed (or none written): an interrupt from here
            # on (or one still pending in a worker thread's wake-up) must not turn the exit into a
            # re-raised signal or a traceback during interpreter shutdown.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
    except KeyboardInterrupt as exc:  # a second interrupt while the first was being handled: said once
        code = _interrupt_code(exc, received)
        if argv is None and threading_is_main():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if argv is None and received:
        _forget_unhandled_interrupt()
    return code


def _interrupt_code(exc: BaseException, received: Sequence[int]) -> int:
    """130 for an interrupt (SIGINT), 143 for a termination (SIGTERM)."""
    import signal

    from ident.fileio import Terminated

    return 143 if isinstance(exc, Terminated) or signal.SIGTERM in received else 130


def _forget_unhandled_interrupt() -> None:
    """Clear CPython's note of an interrupt that hit code run through ``PyRun_String`` (some
    extension modules' imports do): although the interrupt was handled here, the interpreter
    would otherwise end by re-raising SIGINT on itself (exit -2 instead of 130 or 143).
    Running any string through the same call resets the note."""
    if sys.implementation.name != "cpython":
        return
    try:
        import ctypes

        ctypes.pythonapi.PyRun_SimpleString(b"pass")
    except (ImportError, AttributeError, OSError):  # pragma: no cover - no ctypes: the exit may say -2
        pass


def join_negative_values(words: Sequence[str]) -> list[str]:
    """``--opt -1e-4`` as ``--opt=-1e-4``: argparse takes a negative number in exponent form (or
    ``-inf``) after an option for another option ("expected one argument"); joined, the value
    reaches the option's own check and its message.

    Examples
    --------
    >>> join_negative_values(["validate", "--sample-time", "-1e-4", "--radius", "0.03", "-h"])
    ['validate', '--sample-time=-1e-4', '--radius', '0.03', '-h']
    >>> join_negative_values(["fit-gms", "--delay", "-inf", "--out", "-x.json"])
    ['fit-gms', '--delay=-inf', '--out', '-x.json']
    """
    out: list[str] = []
    i = 0
    while i < len(words):
        word = words[i]
        if word.startswith("--") and word != "--" and "=" not in word and i + 1 < len(words) \
                and _NEGATIVE_NUMBER.fullmatch(words[i + 1]):
            out.append(f"{word}={words[i + 1]}")
            i += 2
        else:
            out.append(word)
            i += 1
    return out


_NEGATIVE_NUMBER = re.compile(r"-(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|-inf(?:inity)?|-nan", re.IGNORECASE)


def _main(argv: Sequence[str] | None) -> int:
    from ident.errors import FitError, InputError

    words = join_negative_values(sys.argv[1:] if argv is None else argv)
    # A command line that starts with a command needs that command's parser only.
    parser = _parser_for(words[0] if words else "")
    try:
        args, extras = parser.parse_known_args(words)
        if extras:  # a command's unknown arguments are its usage error: "ident replay: error: ..."
            (_command_parser(parser, args.command) if args.command else parser).error(
                f"unrecognized arguments: {' '.join(extras)}")
    except SystemExit as exc:  # usage error (2) or --help / --version (0)
        return exc.code if isinstance(exc.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    from ident.cli.common import check_text_values
    from ident.cli.flags import to_flags

    stdout = _PipeSafe(sys.stdout)
    try:
        with contextlib.redirect_stdout(stdout), warnings.catch_warnings():
            warnings.showwarning = _one_line_warnings(args.command, warnings.showwarning)
            check_text_values(_command_parser(parser, args.command), args)
            return int(args.run(args) or 0)
    except InputError as exc:
        _say(f"ident {args.command}: error: {to_flags(args.command, str(exc))}")
        return 2
    except FitError as exc:
        _say(f"ident {args.command}: failed: {to_flags(args.command, str(exc))}")
        return 1
    except BrokenPipeError:  # standard error closed under a progress line: nobody to tell
        return 1
    finally:
        stdout.flush()


def _parser_for(word: str) -> argparse.ArgumentParser:
    """The parser of the command ``word`` alone when it is one, else the full parser."""
    if word.replace("-", "_") in COMMANDS and "_" not in word:
        parser = build_parser(word)
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        if word in sub.choices:
            return parser
    return build_parser()


def _command_parser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    """The subparser of ``command``."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command]


def _one_line_warnings(command: str, fallback: Callable[..., None]) -> Callable[..., None]:
    """A ``warnings.showwarning`` that prints a UserWarning as ``ident CMD: warning: <message>``.

    Data warnings (:class:`ident.data.records.DataWarning`) and the other warnings of the
    library (every class defined in ``ident``) are meant for the user: one line each, without the
    Python file and source line.
    A RuntimeWarning (numpy's overflow from values out of range, ...) is one line too, with
    the module and line it came from. Other warnings (a library's DeprecationWarning, ...)
    go to ``fallback``.
    """
    from ident.cli.flags import to_flags

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        # The library's own warning classes (a RuntimeWarning such as SimulationWarning or
        # CompiledBackendWarning among them) are meant for the user, as every UserWarning is.
        if issubclass(category, UserWarning) or category.__module__.partition(".")[0] == "ident":
            _say(f"ident {command}: warning: {to_flags(command, str(message))}")
        elif issubclass(category, RuntimeWarning):
            _say(f"ident {command}: warning: {message} ({os.path.basename(filename)} line {lineno})")
        else:
            fallback(message, category, filename, lineno, file, line)

    return show


def threading_is_main() -> bool:
    """Signal handlers can only be installed from the main thread."""
    import threading

    return threading.current_thread() is threading.main_thread()


def _say(line: str) -> None:
    """One line on stderr (a closed stderr is ignored)."""
    try:
        print(line, file=sys.stderr, flush=True)
    except (BrokenPipeError, OSError, ValueError):
        pass


class _PipeSafe(io.TextIOBase):
    """Standard output that goes quiet, instead of failing, once its reader has gone (``| head``).

    The command's work and its files do not depend on anyone reading what it prints.
    """

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.closed_pipe = False

    def write(self, text: str) -> int:
        if not self.closed_pipe:
            try:
                self.stream.write(text)
            except BrokenPipeError:
                self._close()
        return len(text)

    def flush(self) -> None:
        if not self.closed_pipe:
            try:
                self.stream.flush()
            except BrokenPipeError:
                self._close()

    def _close(self) -> None:
        self.closed_pipe = True
        # Point the descriptor at /dev/null so that the interpreter's final flush is quiet.
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self.stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass

    def isatty(self) -> bool:
        try:
            return bool(self.stream.isatty())
        except (OSError, ValueError, AttributeError):
            return False


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
