"""The output policy: refused output paths, files committed together, interrupts, closed pipes.

Every case checks the exit code, the one line on stderr and what is on disk afterwards
(old files intact, no temporary file, inputs unchanged byte for byte).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ident.errors import InputError
from ident.fileio import TEMP_MARK, OutputSet, check_output_path

ROOT = Path(__file__).resolve().parents[1]


def run_ident(*argv: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "ident", *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


def start_ident(*argv: str, cwd: Path, stdout=subprocess.DEVNULL) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "ident", *argv], cwd=cwd, stdout=stdout,
                            stderr=subprocess.PIPE, text=True, env=env, preexec_fn=default_sigint)


def default_sigint() -> None:
    """In the child: SIGINT as at a terminal (a shell's background job inherits it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wait_started(p: subprocess.Popen, extra: float) -> None:
    """Wait until the interpreter has started and imported numpy (the command runs), then ``extra`` s."""
    maps = Path(f"/proc/{p.pid}/maps")
    if not maps.exists():
        time.sleep(1.5 + extra)
        return
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < 30 and p.poll() is None:
        try:
            if "_multiarray_umath" in maps.read_text():
                break
        except OSError:
            break
        time.sleep(0.05)
    time.sleep(extra)


def snapshot(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file below ``folder`` (symlinks by their target's name)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_symlink():
            out[str(p.relative_to(folder))] = "link:" + os.readlink(p)
        elif p.is_file():
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if TEMP_MARK in p.name]


def one_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip() and "Warning" not in line
             and not line.startswith("  ")]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """A folder with a generated constant-velocity record and a complete earlier fit-static result.

    The fit runs with its standard output closed from the start (``| head -0``) and writes
    under folders that do not exist yet: the files must be written all the same, exit 0.
    """
    d = tmp_path_factory.mktemp("outputs")
    r = run_ident("generate", "constant-velocity", "--out", "rec/cv.csv", cwd=d)
    assert r.returncode == 0, r.stderr
    assert (d / "rec" / "cv.csv").is_file() and (d / "rec" / "cv.truth.json").is_file()
    p = start_ident("fit-static", "rec/cv.csv", "--out", "new/deeper/static.json", "--plot", "new/fig/static.png",
                    cwd=d, stdout=subprocess.PIPE)
    assert p.stdout is not None
    p.stdout.close()  # the reader has gone before the first line
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert err == ""
    assert json_ok(d / "new" / "deeper" / "static.json")
    assert (d / "new" / "fig" / "static.png").read_bytes()[:4] == b"\x89PNG"
    assert temporaries(d) == []
    return d


def json_ok(path: Path) -> bool:
    import json

    from ident.modelfile import FORMAT

    return json.loads(path.read_text())["format"] == FORMAT


# --------------------------------------------------------------------------- refusals before any work


@pytest.mark.parametrize(("argv", "expected"), [
    (["fit-static", "rec/cv.csv", "--out", "rec/cv.csv"], "--out rec/cv.csv: is an input of this command"),
    (["fit-static", "rec/cv.csv", "--out", "./rec/../rec/cv.csv"], "is an input of this command"),
    (["fit-static", "rec/cv.csv", "--out", "link.csv"], "is an input of this command"),
    (["fit-static", "rec/cv.csv", "--validate-on", "rec/cv.truth.json", "--out", "rec/cv.truth.json"],
     "is an input of this command"),
    (["fit-static", "rec/cv.csv", "--plot", "rec/cv.csv"], "--plot rec/cv.csv: expected a file name ending in"),
    (["fit-static", "rec/cv.csv", "--out", "/dev/null"], "--out /dev/null: is not a regular file"),
    (["fit-static", "rec/cv.csv", "--out", ""], "--out: empty file name"),
    (["fit-static", "rec/cv.csv", "--out", "rec"], "--out rec: is an existing folder; expected a file name"),
    (["fit-static", "rec/cv.csv", "--out", "rec/cv.csv/static.json"], "cv.csv is a file, not a folder"),
    (["fit-static", "rec/cv.csv", "--plot", "rec/cv.csv/a/b.png"], "cv.csv is a file, not a folder"),
    (["fit-static", "rec/cv.csv", "--plot", "fig.gif"], "--plot fig.gif: expected a file name ending in .png"),
    (["fit-static", "rec/cv.csv", "--out", "a.png", "--plot", "./a.png"], "--plot ./a.png: is the same file as"),
    (["fit-gms", "rec/cv.csv", "--static", "new/deeper/static.json", "--out", "new/deeper/static.json"],
     "--out new/deeper/static.json: is an input of this command"),
    (["fit-gms", "rec/cv.csv", "--static", "new/deeper/static.json", "--out", "rec/cv.csv/gms.json"],
     "is a file, not a folder"),
    (["fit-plant", "rec/cv.csv", "--static", "new/deeper/static.json", "--out", "new/deeper/static.json"],
     "is an input of this command"),
    (["generate", "frf", "--seed", "-1"], "--seed -1: expected a non-negative integer"),
    (["fit-static", "rec/cv.csv", "--out", "newdir/"], "--out newdir/: ends in a separator, so it names a folder"),
    (["fit-plant", "rec/cv.csv", "--plot", "figs/"], "--plot figs/: ends in a separator"),
    (["fit-static", "rec/cv.csv", "--out", "/proc/static.json"], "the folder /proc is not writable"),
    (["validate", "--controller", "smc", "--seed", "-1", "--out", "v"], "--seed must be an int >= 0"),
    (["tune", "--controller", "smc-pseudo", "--seed", "-1", "--out", "t"], "--seed must be an int >= 0"),
    (["validate", "--controller", "smc", "--sample-time", "-1e-4", "--out", "v"],
     "--sample-time must be a finite positive number [s]. Got -0.0001 instead."),
    (["generate", "frf", "--out", "rec/cv.csv/frf.csv"], "is a file, not a folder"),
    (["generate", "all", "--out", "rec/cv.csv"], "with 'all' --out names a folder"),
    (["generate", "all", "--out", "rec/cv.csv/data"], "is a file, not a folder"),
])
def test_refused_before_any_work(work: Path, argv: list[str], expected: str, monkeypatch: pytest.MonkeyPatch,
                                 capsys: pytest.CaptureFixture) -> None:
    from ident.cli import main

    monkeypatch.chdir(work)
    if not (work / "link.csv").is_symlink():
        (work / "link.csv").symlink_to("rec/cv.csv")
    before = snapshot(work)
    t0 = time.perf_counter()
    assert main(argv) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"ident {argv[0]}: error: ")
    assert expected in line
    assert snapshot(work) == before  # nothing written, inputs and earlier outputs intact
    assert time.perf_counter() - t0 < 5  # refused before the fit (fit-gms fits for 20 s and more)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_refusal_exit_code_of_the_command(work: Path) -> None:
    """The same through the interpreter: exit status 2 and one line on stderr."""
    before = snapshot(work)
    r = run_ident("fit-static", "rec/cv.csv", "--out", "rec/cv.csv", cwd=work)
    assert r.returncode == 2
    assert one_line(r.stderr) == "ident fit-static: error: --out rec/cv.csv: is an input of this command; choose " \
                                 "another file name"
    assert r.stdout == ""
    assert snapshot(work) == before


def test_refusals_in_process(work: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """A read-only output folder (checked through os.access, which root always passes)."""
    from ident.cli import main

    monkeypatch.chdir(work)
    ro = work / "readonly"
    ro.mkdir(exist_ok=True)
    ro.chmod(0o555)
    try:
        if os.geteuid() == 0:
            real_access = os.access
            monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if Path(p) == ro else real_access(p, mode))
        assert main(["fit-static", "rec/cv.csv", "--out", "readonly/static.json"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.endswith("the folder " + str(ro) + " is not writable") and "\n" not in err
        assert main(["generate", "all", "--out", "readonly/sub"]) == 2
        assert "is not writable" in capsys.readouterr().err
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_out_of_range_force_gain_is_refused_in_one_line(work: Path) -> None:
    """A gain that makes the forces implausible (or inf) is refused before the fit: one line, no numpy warning."""
    before = snapshot(work)
    for gain in ("1e300", "1e308"):
        proc = run_ident("fit-static", "rec/cv.csv", "--force-gain", gain, "--out", "huge.json", cwd=work)
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1, proc.stderr
        assert lines[0].startswith("ident fit-static: error: rec/cv.csv: ") and "force gain" in lines[0]
        assert snapshot(work) == before


def test_failed_plot_writes_no_model(work: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The figure is drawn before anything is written: a plotting failure leaves no model file."""
    from ident.cli import common

    calls = []

    def broken_figure() -> None:
        calls.append(1)
        raise RuntimeError("plotting failed")

    target = work / "plotfail" / "static.json"
    with pytest.raises(RuntimeError, match="plotting failed"):
        from ident.modelfile import model_to_dict
        from ident.models import Stribeck

        common.write_result(str(target), model_to_dict(Stribeck()), "report", broken_figure,
                            str(work / "plotfail" / "p.png"))
    assert calls and not (work / "plotfail").exists()


# --------------------------------------------------------------------------- OutputSet


def test_output_set_keeps_other_files_and_replaces_its_own(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("user notes")
    (tmp_path / "metrics.json").write_text("old")
    (tmp_path / "metrics.json").chmod(0o640)
    s = OutputSet()
    s.add_text(tmp_path / "metrics.json", "new")
    s.add_bytes(tmp_path / "deep" / "er" / "fig.png", b"png")
    assert s.commit() == [tmp_path / "metrics.json", tmp_path / "deep" / "er" / "fig.png"]
    assert (tmp_path / "notes.txt").read_text() == "user notes"
    assert (tmp_path / "metrics.json").read_text() == "new"
    assert stat.S_IMODE((tmp_path / "metrics.json").stat().st_mode) == 0o640  # the old file's permissions
    assert temporaries(tmp_path) == []


def test_output_set_failure_leaves_the_old_set_and_no_folder(tmp_path: Path) -> None:
    (tmp_path / "a.json").write_text("old a")
    (tmp_path / "b.png").write_text("old b")
    before = snapshot(tmp_path)
    s = OutputSet()
    s.add_text(tmp_path / "a.json", "new a")
    s.add_text(tmp_path / "new" / "c.txt", "new c")

    def fail(tmp: Path) -> None:
        tmp.write_text("half")
        raise OSError("disk full")

    s.add_writer(tmp_path / "b.png", fail)
    with pytest.raises(OSError, match="disk full"):
        s.commit()
    assert snapshot(tmp_path) == before
    assert not (tmp_path / "new").exists()
    with pytest.raises(RuntimeError):
        s.commit()  # one commit per set


def test_output_set_writes_through_a_symlink(tmp_path: Path) -> None:
    (tmp_path / "real.json").write_text("old")
    (tmp_path / "link.json").symlink_to("real.json")
    s = OutputSet()
    s.add_text(tmp_path / "link.json", "new")
    s.commit()
    assert (tmp_path / "link.json").is_symlink()
    assert (tmp_path / "real.json").read_text() == "new"


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".m.json{TEMP_MARK}{dead.pid}-0a1b2c3d"
    alive = tmp_path / f".m.json{TEMP_MARK}{os.getpid()}-0a1b2c3d"
    stale.write_text("left by kill -9")
    alive.write_text("another writer at work")
    s = OutputSet()
    s.add_text(tmp_path / "m.json", "{}")
    s.commit()
    assert not stale.exists() and alive.exists()


def test_output_set_refuses_one_file_twice(tmp_path: Path) -> None:
    s = OutputSet()
    s.add_text(tmp_path / "a.txt", "1")
    with pytest.raises(InputError, match="written twice"):
        s.add_text(tmp_path / "." / "a.txt", "2")


def test_check_output_path_folder_rules(tmp_path: Path) -> None:
    (tmp_path / "keep").mkdir()
    (tmp_path / "keep" / "gms.json").write_text("{}")
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder"):
        check_output_path(tmp_path / "file", folder=True, flag="--out")
    # A folder that holds an input is fine when the command writes other names into it ...
    check_output_path(tmp_path / "keep", folder=True, inputs=[tmp_path / "keep" / "gms.json"],
                      names=["metrics.json", "overview.png"])
    # ... and refused when it would overwrite the input, or when the names are unknown.
    with pytest.raises(InputError, match="would overwrite the input"):
        check_output_path(tmp_path / "keep", folder=True, inputs=[tmp_path / "keep" / "gms.json"],
                          names=["gms.json"])
    with pytest.raises(InputError, match="holds the input"):
        check_output_path(tmp_path / "keep", folder=True, inputs=[tmp_path / "keep" / "gms.json"])
    os.link(tmp_path / "keep" / "gms.json", tmp_path / "hard.json")
    with pytest.raises(InputError, match="is an input"):
        check_output_path(tmp_path / "hard.json", inputs=[tmp_path / "keep" / "gms.json"])


def test_commit_interrupted_before_the_renames_replaces_nothing(tmp_path: Path) -> None:
    """SIGINT while the last file is written: KeyboardInterrupt, the old set, no temporary."""
    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "b.txt").write_text("old b")
    before = snapshot(tmp_path)
    s = OutputSet()
    s.add_text(tmp_path / "a.txt", "new a")

    def slow(tmp: Path) -> None:
        tmp.write_text("new b, half")
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.5)

    s.add_writer(tmp_path / "b.txt", slow)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # also when run with SIGINT ignored
    try:
        with pytest.raises(KeyboardInterrupt):
            s.commit()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert snapshot(tmp_path) == before


# --------------------------------------------------------------------------- interrupts


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_fit_keeps_the_old_set(work: Path, sig: int, code: int) -> None:
    before = snapshot(work)
    p = start_ident("fit-static", "rec/cv.csv", "--out", "new/deeper/static.json", "--plot", "new/fig/static.png",
                    cwd=work)
    wait_started(p, 0.5)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == code, err
    assert one_line(err) == "ident fit-static: interrupted"
    assert snapshot(work) == before
    assert temporaries(work) == []


def test_interrupted_generate_all_writes_nothing(tmp_path: Path) -> None:
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "notes.txt").write_text("mine")
    before = snapshot(tmp_path)
    # The realistic axis's records take seconds to simulate (the default ones can finish
    # within a second of start-up on a fast machine, before the signal).
    p = start_ident("generate", "all", "--axis", "realistic", "--out", "data", cwd=tmp_path)
    wait_started(p, 1.0)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    assert one_line(err) == "ident generate: interrupted"
    assert snapshot(tmp_path) == before


def test_ctrl_c_inside_ipopt_is_not_swallowed() -> None:
    """casadi turns Ctrl-C during an ipopt solve into a failed start; the knots fit must stop instead."""
    from ident.fitting.reversals import Branch
    from ident.fitting.virgin import VirginEstimate, fit_knots, pool_virgin_curves

    u = np.linspace(0, 6e-5, 6001)
    y = np.sum([np.minimum(k * u, w) for k, w in [(1e7, 10), (2e6, 8), (5e5, 5), (1e5, 2), (3e4, 1)]], axis=0)
    pooled = pool_virgin_curves([VirginEstimate(Branch(0, 6000, 1, 0.0, True, 6e-5, math.inf, True), u, y)],
                                resolution=5e-9)
    import casadi

    # The interrupt arrives inside ipopt: from its third iteration's callback, whatever the
    # machine's speed (a timer could fire before the solve, or after a fast one).
    solve = casadi.Opti.solve
    iterations: list[int] = []

    def interrupted_solve(opti: casadi.Opti) -> object:
        def at_iteration(i: int) -> None:
            iterations.append(i)
            if i == 2:
                os.kill(os.getpid(), signal.SIGINT)

        opti.callback(at_iteration)
        return solve(opti)

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # also when run with SIGINT ignored
    t0 = time.perf_counter()
    try:
        casadi.Opti.solve = interrupted_solve
        with pytest.raises(KeyboardInterrupt):
            fit_knots(pooled, 5)
        assert 2 in iterations  # the signal came from inside the solve
        assert time.perf_counter() - t0 < 10  # stopped at the interrupt (an undisturbed fit: about 3 s unloaded)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the fit's own handler is gone
    finally:
        casadi.Opti.solve = solve
        signal.signal(signal.SIGINT, previous)


def test_data_warning_is_one_line_and_the_summary_comes_first(work: Path, tmp_path: Path) -> None:
    """A record in ms: the warning is one line ``ident CMD: warning: ...``; the summary line is printed first."""
    lines = [line for line in (work / "rec" / "cv.csv").read_text().splitlines() if not line.startswith("#")]
    header, rows = lines[0].split(","), [line.split(",") for line in lines[1:]]
    i = header.index("time")
    ms = tmp_path / "cv_ms.csv"
    ms.write_text("\n".join([",".join(header)] + [",".join(r[:i] + [repr(float(r[i]) * 1e3)] + r[i + 1:])
                                                  for r in rows]) + "\n")
    proc = run_ident("fit-static", str(ms), "--out", str(tmp_path / "ms.json"), cwd=work)
    assert proc.returncode == 0, proc.stderr
    warnings_ = proc.stderr.strip().splitlines()
    assert len(warnings_) == 1, proc.stderr
    assert warnings_[0].startswith(f"ident fit-static: warning: {ms}: time (header 'time'): median step 1 s")
    assert "--column time=time:ms" in warnings_[0]
    first = proc.stdout.splitlines()[0]
    assert first.startswith(f"{ms}: {len(rows)} samples, ") and " s at 1 Hz, position " in first
    proc = run_ident("fit-static", "rec/cv.csv", "--out", str(tmp_path / "s.json"), cwd=work)
    assert proc.returncode == 0 and proc.stderr == ""
    from ident.data.loaders import load_record

    described = load_record(work / "rec" / "cv.csv").describe()
    assert described.startswith(f"{len(rows)} samples, ") and described.endswith(" s at 1000 Hz")
    assert proc.stdout.splitlines()[0].startswith(f"rec/cv.csv: {described}, position ")  # its ranges show wrong units


@pytest.mark.parametrize(("argv", "message"), [
    (["--asymmetric", "--offset"], "--offset cannot be estimated with --asymmetric"),
    (["--mass", "20", "--cutoff", "-1"], "--cutoff (cut-off frequency) must be in (0, 500) Hz"),
    (["--mass", "20", "--decimate", "0"], "--decimate must be an int >= 1"),
])
def test_library_parameter_names_become_flags(work: Path, capsys: pytest.CaptureFixture, argv: list[str],
                                              message: str) -> None:
    from ident.cli import main

    assert main(["fit-static", str(work / "rec" / "cv.csv"), *argv, "--out", str(work / "never.json")]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith("ident fit-static: error: ") and message in line
    assert "'" + argv[-2].lstrip("-") + "'" not in line
    assert not (work / "never.json").exists()


def test_validate_commits_its_folder_and_plot_together_and_keeps_the_fits(tmp_path: Path,
                                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """``--model fitting/gms.json --out fitting --plot FILE``: one commit; the fits stay byte for byte."""
    from ident.cli import main
    from ident.fileio import OutputSet

    (tmp_path / "fitting").mkdir()
    fits = {name: (ROOT / "fitting" / name).read_bytes() for name in ("static.json", "plant.json", "gms.json")}
    for name, content in fits.items():
        (tmp_path / "fitting" / name).write_bytes(content)
    commits: list[list[str]] = []
    real_commit = OutputSet.commit

    def commit(self: OutputSet) -> None:
        commits.append(sorted(str(Path(p).resolve().relative_to(tmp_path.resolve())) for p in self.paths))
        real_commit(self)

    monkeypatch.setattr(OutputSet, "commit", commit)
    monkeypatch.chdir(tmp_path)
    assert main(["validate", "--model", "fitting/gms.json", "--controller", "pid", "--out", "fitting",
                 "--plot", "figures/overview.png", "--radius", "0.01", "--frequency", "0.5",
                 "--sample-time", "2e-4"]) == 0
    assert commits == [["figures/overview.png", "fitting/metrics.json", "fitting/overview.png",
                        "fitting/report.txt"]]
    assert {name: (tmp_path / "fitting" / name).read_bytes() for name in fits} == fits
    assert (tmp_path / "figures" / "overview.png").read_bytes().startswith(b"\x89PNG")
    assert sorted(p.name for p in (tmp_path / "fitting").iterdir()) == sorted(
        [*fits, "metrics.json", "overview.png", "report.txt"])
    assert temporaries(tmp_path) == []


def test_validate_reference_in_ms_with_column(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture) -> None:
    """The ms hint of a reference file names an option validate has: ``--column time=HEADER:ms`` works."""
    from ident.cli import main

    t = np.arange(0.0, 6.0, 1e-3)
    csv = tmp_path / "ref_ms.csv"
    np.savetxt(csv, np.c_[t * 1e3, 0.005 * np.sin(2 * np.pi * 0.5 * t)], delimiter=",", header="t,position",
               comments="")
    monkeypatch.chdir(tmp_path)
    common = ["validate", "--model", str(ROOT / "fitting" / "gms.json"), "--controller", "pid", "--reference",
              str(csv), "--frequency", "0.5", "--sample-time", "2e-4"]
    assert main([*common, "--column", "time=t:ms", "--out", "ms"]) == 0
    out = capsys.readouterr().out
    assert f"reference file: {csv}: 6000 samples, 6.0 s at 1000 Hz" in out
    assert len(json.loads((tmp_path / "ms" / "metrics.json").read_text())["pid"]["glitches"]) == 6
    assert main([*common[:5], "--column", "time=t:ms", "--out", "circle"]) == 2
    assert "--column maps the columns of a --reference file" in capsys.readouterr().err
    assert not (tmp_path / "circle").exists()


@pytest.mark.parametrize("forget", [False, True])
def test_an_interrupt_handled_inside_an_extension_import_does_not_turn_the_exit_into_sigint(
        tmp_path: Path, forget: bool) -> None:
    # CPython notes an interrupt that hits code run through PyRun_String (some extension
    # modules' imports do) and, at the exit of `python -m`, re-raises SIGINT on itself even
    # though the interrupt was handled. The command line clears that note; without it the
    # exit status is -2.
    (tmp_path / "interrupted_import.py").write_text(
        "import ctypes, sys\n"
        "ctypes.pythonapi.PyRun_SimpleString(b'raise KeyboardInterrupt')\n"
        + ("from ident.cli import _forget_unhandled_interrupt\n_forget_unhandled_interrupt()\n" if forget else "")
        + "sys.exit(130)\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(tmp_path)])}
    p = subprocess.run([sys.executable, "-m", "interrupted_import"], env=env, capture_output=True, text=True,
                       timeout=60, preexec_fn=default_sigint)
    assert p.returncode == (130 if forget else -signal.SIGINT)


# --------------------------------------------------------------------------- contents made in children

_CHILDREN_SCRIPT = r"""
import sys, time
from pathlib import Path
from ident.errors import FitError
from ident.fileio import BackgroundContents, OutputSet
from ident.plotting import new_figure

def figure():
    fig, axes = new_figure(size=(3.0, 2.0))
    axes[0, 0].plot([0.0, 1.0, 0.5], label="line")
    axes[0, 0].set_title("made where?")
    axes[0, 0].legend()
    return fig

def broken():
    raise RuntimeError("the drawing failed")

out = Path(sys.argv[1])
for background in (True, False):
    with OutputSet(background=background) as files:
        files.add_figure_builder(out / f"child-{background}.png", figure)
        files.add_text(out / f"text-{background}.txt", "text")
        files.add_figure_builder(out / f"last-{background}.png", figure)  # made in the caller
        forked = files._made.forked
        files.commit()
    print("forked", background, forked)
files = OutputSet()
files.add_figure(out / "in-caller.png", figure())
files.commit()
# A failing builder: a FitError naming the file, nothing written.
with OutputSet() as files:
    files.add_text(out / "failed" / "a.txt", "a")
    files.add_figure_builder(out / "failed" / "b.png", broken)
    files.add_figure_builder(out / "failed" / "c.png", figure)
    try:
        files.commit()
    except FitError as exc:
        print("error", exc)
# No process left for a child (fork fails): the content is made in the caller, the same bytes.
import multiprocessing.process
start = multiprocessing.process.BaseProcess.start
def no_fork(self):
    raise OSError(11, "Resource temporarily unavailable")
multiprocessing.process.BaseProcess.start = no_fork
with BackgroundContents() as made:
    made.submit("nofork", lambda: b"made anyway")
    print("nofork", made.forked, made.get("nofork").decode())
multiprocessing.process.BaseProcess.start = start
# A child that hangs is ended after the timeout and reported, not waited for.
t0 = time.perf_counter()
with BackgroundContents(timeout=0.3) as made:
    made.submit("slow", lambda: time.sleep(60) or b"")
    try:
        made.get("slow")
    except FitError as exc:
        print("late", round(time.perf_counter() - t0), exc)
"""


def test_figures_made_in_children_are_the_callers_bytes_and_failures_are_fit_errors(tmp_path: Path) -> None:
    """In a fresh process (the suite's threads would make everything in the caller): a figure
    drawn in a forked child, by the caller as the last one added, with ``background=False`` and
    by ``add_figure`` is the same file; a failing builder is a FitError naming the file, with nothing written; a
    child that cannot be started is made in the caller; a child that hangs is ended after the timeout."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", _CHILDREN_SCRIPT, str(tmp_path)], capture_output=True, text=True,
                          timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert "forked True 1" in lines and "forked False 0" in lines, done.stdout
    assert "nofork 0 made anyway" in lines, done.stdout
    child, here, caller = (tmp_path / n for n in ("child-True.png", "child-False.png", "in-caller.png"))
    assert child.read_bytes() == here.read_bytes() == caller.read_bytes() == (tmp_path / "last-True.png").read_bytes()
    assert child.read_bytes()[1:4] == b"PNG"
    assert f"error {tmp_path / 'failed' / 'b.png'}: could not be made (RuntimeError: the drawing failed)" in lines
    assert not (tmp_path / "failed").exists()
    late = [line for line in lines if line.startswith("late")]
    assert late and late[0].startswith("late 0 slow: not made within 0.3 s"), done.stdout


def test_writing_over_a_records_truth_file_warns(tmp_path: Path, capsys) -> None:
    # `--out x.truth.json` for the record x.csv replaces its true values (the command's right, as cp's):
    # one warning says so; another name gives none.
    import shutil

    from ident.cli import main

    root = Path(__file__).resolve().parents[1] / "data"
    for name in ("constant_velocity.csv", "constant_velocity.truth.json"):
        shutil.copy(root / name, tmp_path / name)
    record, truth = tmp_path / "constant_velocity.csv", tmp_path / "constant_velocity.truth.json"
    assert main(["fit-static", str(record), "--out", str(truth)]) == 0
    said = [line for line in capsys.readouterr().err.splitlines() if "truth file" in line]
    assert said == [f"ident fit-static: warning: --out {truth} is the truth file of the record {record}: the fit "
                    "replaces the record's true values, which no other file holds (write the fit elsewhere to keep "
                    "them)"]
    assert main(["fit-static", str(record), "--out", str(tmp_path / "fit.json")]) == 0
    assert "truth file" not in capsys.readouterr().err


def test_the_librarys_own_runtime_warnings_print_without_a_file_and_line(capsys: pytest.CaptureFixture) -> None:
    # The compiled-backend warning is a RuntimeWarning of the library's own, meant for the user: one line
    # without the Python file and line; numpy's RuntimeWarning keeps them (a place to look).
    from ident.cli import _one_line_warnings
    from ident.kernels.native import CompiledBackendWarning

    show = _one_line_warnings("validate", lambda *args: None)
    show("compiled simulation backend unavailable (no C compiler)", CompiledBackendWarning, "/x/batch.py", 262)
    show("overflow encountered in exp", RuntimeWarning, "/x/numpy/core.py", 12)
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["ident validate: warning: compiled simulation backend unavailable (no C compiler)",
                     "ident validate: warning: overflow encountered in exp (core.py line 12)"]
