"""The fast slice of the command-line fuzzing (the long run is ``benchmarks/fuzz_cli.py``).

Every command of the parser gets random options (valid, boundary and wrong-typed values)
and corrupted input files; each case must end with exit 0 and a sane result, exit 2 and
one line, or exit 1 and a reason, never with a traceback, a file from a failed run or a
modified input. The cases are drawn by hypothesis from a fixed seed (``derandomize``),
the expensive commands (``demo``) with bad values only. One interrupt test per writing
command family checks SIGINT and SIGTERM at a random point (``benchmarks/kill_test.py``
runs many).
"""

from __future__ import annotations

import random
import re
import shutil
import signal
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import fuzz_cli  # noqa: E402  (benchmarks/ is not a package)
import kill_test  # noqa: E402

COMMANDS = fuzz_cli.commands()
#: Examples per command in the fast slice (a command not listed gets the default).
EXAMPLES = {"demo": 6, "fit-gms": 5, "fit-static": 6, "generate": 6, "validate": 6}
DEFAULT_EXAMPLES = 8


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> fuzz_cli.Inputs:
    return fuzz_cli.make_inputs(tmp_path_factory.mktemp("fuzz-inputs"))


def test_every_command_of_the_parser_is_fuzzed() -> None:
    from ident.cli import COMMANDS as MODULES

    assert set(COMMANDS) == {m.replace("_", "-") for m in MODULES}
    for name, options in COMMANDS.items():
        argv = fuzz_cli.base_argv(name, options)
        assert argv[0] == name
        assert all(fuzz_cli._pools(name, o)["valid"] for o in options), name


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_fuzz_command(command: str, inputs: fuzz_cli.Inputs, tmp_path: Path) -> None:
    options = COMMANDS[command]

    @settings(max_examples=EXAMPLES.get(command, DEFAULT_EXAMPLES), deadline=None, derandomize=True,
              database=None, suppress_health_check=list(HealthCheck))
    @given(fuzz_cli.cases(command, options, allow_valid_expensive=False, cheap=True))
    def case(c: fuzz_cli.Case) -> None:
        outcome = fuzz_cli.run_case(c, inputs, tmp_path, timeout=120)
        assert not outcome.problems, (f"{c.describe()}\nexit {outcome.code}, {', '.join(outcome.problems)}\n"
                                      f"stderr:\n{outcome.stderr[-3000:]}")

    case()


def test_the_checks_see_a_traceback_a_failed_run_that_wrote_and_a_modified_input(tmp_path: Path) -> None:
    """The invariants can fail: each broken behaviour is reported."""
    case = fuzz_cli.Case("fit-static", ("fit-static", "@cv"), None, False, True)
    before = {"out/old.json": "a", "in.csv": "b"}
    same = dict(before)
    assert fuzz_cli.check(case, 2, "", "ident fit-static: error: bad\n", None, before, same, {}, {}, {"in.csv"},
                          tmp_path) == []
    assert "traceback" in fuzz_cli.check(case, None, "", "", ValueError("x"), before, same, {}, {}, set(), tmp_path)
    assert "exit code" in fuzz_cli.check(case, 2, "", "one\ntwo\n", None, before, same, {}, {}, set(), tmp_path)
    assert "exit code" in fuzz_cli.check(case, 1, "", "ident fit-static: failed:\n", None, before, same, {}, {},
                                         set(), tmp_path)
    wrote = {**before, "out/new.json": "c"}
    assert "output from a failed run" in fuzz_cli.check(case, 1, "", "ident fit-static: failed: no fit here\n", None,
                                                        before, wrote, {}, {}, set(), tmp_path)
    changed = {**before, "in.csv": "z"}
    assert "modified input" in fuzz_cli.check(case, 0, "ok", "", None, before, changed, {}, {}, {"in.csv"}, tmp_path)
    left = {**before, "out/.old.json.ident-tmp-1-ab": "t"}
    assert "temporary file left" in fuzz_cli.check(case, 2, "", "ident fit-static: error: x\n", None, before, left,
                                                   {}, {}, set(), tmp_path)


@pytest.mark.parametrize("how", fuzz_cli.CSV_CORRUPTIONS)
def test_csv_corruptions_change_the_record(how: str, inputs: fuzz_cli.Inputs) -> None:
    data = inputs.text("cv")
    assert fuzz_cli.corrupt(data, "csv", how, 0.5) != data


@pytest.mark.parametrize("how", fuzz_cli.JSON_CORRUPTIONS)
def test_json_corruptions_change_the_model_file(how: str, inputs: fuzz_cli.Inputs) -> None:
    data = inputs.text("gms")
    assert fuzz_cli.corrupt(data, "json", how, 0.5) != data


@pytest.fixture(scope="module")
def fit_plant_template(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float, dict, dict]:
    """The kill test's fit-plant folder: inputs, an earlier (marked) output set, the undisturbed time."""
    base = tmp_path_factory.mktemp("kill")
    shutil.copy(ROOT / "fitting" / "static.json", base / "static.json")
    shutil.copy(ROOT / "fitting" / "gms.json", base / "gms.json")
    return kill_test.prepare(base, "fit-plant")


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_fit_plant_keeps_the_earlier_outputs(fit_plant_template: tuple[Path, float, dict, dict],
                                                          tmp_path: Path, sig: int, code: int) -> None:
    """SIGINT / SIGTERM at a random point of a writing command whose outputs exist: the old set or the new."""
    from test_outputs import wait_started

    template, duration, new, old = fit_plant_template
    # counted from the end of the interpreter's start-up (an interrupt inside Python's own start-up,
    # before the first line of the package runs, is Python's: it writes nothing)
    delay = random.Random(int(sig)).uniform(0.0, 0.7) * duration
    trial = kill_test.run_trial("fit-plant", template, tmp_path / "trial", new, old, sig, delay, wait=wait_started)
    assert trial.code in (0, code), (trial.code, trial.stderr)
    assert trial.state == ("new" if trial.code == 0 else "old"), (trial.kinds, delay)
    if trial.code == code:
        assert trial.stderr.strip().splitlines()[-1] == "ident fit-plant: interrupted"
    assert trial.leftovers == ()
    assert trial.modified == ()


# --------------------------------------------------------------------------- the cases found by hand and by fuzzing

def _run(argv: list[str], cwd: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> tuple[int, str]:
    from ident.cli import main

    monkeypatch.chdir(cwd)
    code = main(argv)
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return code, captured.err


SHORT = ["--model", str(ROOT / "fitting" / "gms.json"), "--plant-params", str(ROOT / "fitting" / "plant.json"),
         "--frequency", "1", "--duration", "0.25", "--out", "val"]


@pytest.mark.parametrize(("argv", "expected"), [
    (["--K", "inf"], "ident validate: error: --K must be positive and finite [N; N m on a rotary axis]. Got inf "
                     "instead."),
    (["--sample-time", "1e-9", "--duration", "0.001"],
     "ident validate: error: --duration must be at least 0.25 s (a quarter revolution at 1 Hz). Got 0.001 instead."),
    (["--encoder", "1"], "ident validate: error: --encoder (1 m; rad on a rotary axis) must be finer than a tenth of "
                         "the radius (0.003). Got 1.0 instead."),
    (["--sample-time", "5e-3"], "ident validate: error: --substeps must be at least 3 for a --sample-time of 0.005 s: "
                                "the integration step 0.005 s exceeds the stability limit 0.00246 s of the plant's "
                                "contact stiffness. Got 1 instead."),
])
def test_validate_refuses_meaningless_settings_in_one_line(argv: list[str], expected: str, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch,
                                                           capsys: pytest.CaptureFixture) -> None:
    code, err = _run(["validate", "--controller", "smc", *SHORT, *argv], tmp_path, monkeypatch, capsys)
    assert (code, err.strip().splitlines()[-1]) == (2, expected)
    assert len([w for w in err.splitlines() if ": error: " in w]) == 1
    assert list(tmp_path.iterdir()) == []


def test_sample_time_slow_for_the_loop_is_a_warning_naming_both(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                capsys: pytest.CaptureFixture) -> None:
    argv = ["validate", "--controller", "smc", *SHORT, "--sample-time", "5e-3", "--substeps", "3", "--compare", "pid"]
    code, err = _run(argv, tmp_path, monkeypatch, capsys)
    warning = ("ident validate: warning: --sample-time (0.005 s, a 200 Hz sample rate) is slow for the loop: smc lam "
               "/ (2 pi) 47.7 Hz needs a sample rate of at least 477 Hz (10 samples per period, --sample-time <= "
               "0.00209 s); expect a poor or unstable loop")
    assert warning in err.splitlines()
    assert code in (0, 1)
    # the default sampling gives no such warning
    argv = ["validate", "--controller", "smc", *SHORT, "--sample-time", "1e-3"]
    code, err = _run(argv, tmp_path, monkeypatch, capsys)
    assert code == 0 and "slow for the loop" not in err


def test_generate_refuses_an_empty_out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture) -> None:
    for experiment in ("frf", "all"):
        code, err = _run(["generate", experiment, "--out", ""], tmp_path, monkeypatch, capsys)
        assert (code, err.strip()) == (2, "ident generate: error: --out: empty file name")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("command", "flag"), [(name, o.flag or o.dest) for name, options in sorted(COMMANDS.items())
                                               for o in options if o.kind == "text"])
def test_an_empty_value_is_refused_not_taken_as_the_default(command: str, flag: str, tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch,
                                                            capsys: pytest.CaptureFixture) -> None:
    options = COMMANDS[command]
    positionals, given = fuzz_cli._split(fuzz_cli.base_argv(command, options)[1:], options)
    option = next(o for o in options if (o.flag or o.dest) == flag)
    if option.flag is None:
        positionals = [""] * max(1, len(positionals))
    else:
        given[flag] = [""]
    argv = [command, *positionals, *[w for k, v in given.items() for w in [k, *v]]]
    argv = [str(ROOT / "fitting" / "gms.json") if w.startswith("@") else w for w in argv]
    code, err = _run(argv, tmp_path, monkeypatch, capsys)
    assert code == 2
    assert re.fullmatch(rf"ident {command}: error: \S+: empty (file name|folder name|value)", err.strip()), err
    assert list(tmp_path.iterdir()) == []


GMS_CHEAP = ("--mass", "20", "--elements", "4", "--no-refine", "--no-compare", "--quiet", "--out", "out/gms.json")


@pytest.mark.parametrize(("case", "code", "line"), [
    (fuzz_cli.Case("fit-gms", ("fit-gms", "@ps", "--static", "@static", *GMS_CHEAP, "--cutoff", "5e-324"), None,
                   False, False), 2, "ident fit-gms: error: --cutoff must be at least "),
    (fuzz_cli.Case("validate", ("validate", "--controller", "pid", "--model", "@gms", "--plant-params", "@bad",
                                "--frequency", "1", "--duration", "0.25", "--sample-time", "1e-3", "--out", "out/val"),
                   ("plant", "negative_value", 0.36), False, False),
     2, "bad.json: The 'damping' parameter must be a number in [0, 1e+07] N s/m. Got -1.0 instead."),
    (fuzz_cli.Case("fit-plant", ("fit-plant", "@frf", "--static", "a\x00b", "--out", "@old"), None, True, False),
     2, "ident fit-plant: error: --static: a NUL character in 'a\\x00b'"),
    (fuzz_cli.Case("fit-gms", ("fit-gms", "@bad", "--static", "@static", *GMS_CHEAP[2:], "--mass", "1e300"),
                   ("ps", "rename_column", 0.66), False, False), 2, "the friction does not rise along the branches"),
], ids=["cutoff-underflow", "negative-plant-damping", "nul-in-path", "overflow-warning"])
def test_cases_the_fuzzing_found(case: fuzz_cli.Case, code: int, line: str, inputs: fuzz_cli.Inputs,
                                 tmp_path: Path) -> None:
    outcome = fuzz_cli.run_case(case, inputs, tmp_path)
    assert outcome.problems == () and outcome.code == code, (outcome.problems, outcome.stderr)
    assert line in outcome.stderr.strip().splitlines()[-1]
