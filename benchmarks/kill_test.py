"""Kill test of the output policy: random SIGTERM/SIGINT points over the writing commands.

Each trial copies a prepared folder (the inputs and an earlier, complete output set of the
command, marked so that old and new files can be told apart), starts the command, sends
SIGTERM or SIGINT after a random delay in [0, 1.1 T] (T: the command's duration when
undisturbed) and then classifies what is on disk:

* mixed set: some of the command's output files are from the earlier set, others new;
* torn file: an output file that is neither the earlier nor the new version;
* temporary leftovers: hidden files or folders (no output is hidden) or names like temporaries
  (``.ident-tmp-``, ``.tmp``, ``.res.``) anywhere in the folder;
* modified input: an input file changed;
* the exit code (0 when the command finished first, 130 for SIGINT, 143 for SIGTERM).

Usage::

    nice python benchmarks/kill_test.py [--trials 100] [--seed N] [--commands fit-static ... demo]

The seed is printed; the same seed gives the same kill points.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import hashlib
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: command name -> (argv, output files relative to the trial folder, input files)
COMMANDS: dict[str, tuple[list[str], list[str], list[str]]] = {
    "fit-static": (["fit-static", "data/constant_velocity.csv", "--out", "out/static.json", "--plot", "out/static.png"],
                   ["out/static.json", "out/static.png"], ["data/constant_velocity.csv"]),
    "fit-gms": (["fit-gms", "data/presliding.csv", "--static", "fitting/static.json", "--mass", "20", "--elements", "4",
                 "--no-refine", "--no-compare", "--quiet", "--out", "out/gms.json", "--plot", "out/gms.png"],
                ["out/gms.json", "out/gms.png"], ["data/presliding.csv", "fitting/static.json"]),
    "validate": (["validate", "--controller", "pid", "--model", "fitting/gms.json",
                  "--duration", "3", "--out", "out/val", "--plot", "out/val.png"],
                 ["out/val/metrics.json", "out/val/report.txt", "out/val/overview.png", "out/val.png"],
                 ["fitting/gms.json"]),
    "fit-plant": (["fit-plant", "data/frf.csv", "--static", "fitting/static.json", "--out", "out/plant.json",
                   "--plot", "out/plant.png"],
                  ["out/plant.json", "out/plant.png"], ["data/frf.csv", "fitting/static.json"]),
    "generate": (["generate", "all", "--out", "out/data", "--seed", "3", "--plot", "out/records.png"],
                 [f"out/data/{n}{e}" for n in ("constant_velocity", "presliding", "presliding_heldout", "frf")
                  for e in (".csv", ".truth.json")] + ["out/records.png"], []),
    "demo": (["demo", "--out", "out/demo", "--seed", "1"], ["out/demo/report.html"], []),
}

TEMP_PATTERNS = (".ident-tmp-", ".tmp", ".res.")


def digest(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except FileNotFoundError:
        return None


def run(argv: list[str], cwd: Path, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "ident", *argv], cwd=cwd, env=env, capture_output=True, text=True,
                          **kw)


def prepare(base: Path, name: str) -> tuple[Path, float, dict[str, str], dict[str, str]]:
    """A template folder for one command: inputs, the earlier set (marked), and T."""
    argv, outputs, inputs = COMMANDS[name]
    tpl = base / f"template-{name}"
    (tpl / "data").mkdir(parents=True)
    (tpl / "fitting").mkdir()
    for f in ("constant_velocity.csv", "presliding.csv", "frf.csv"):
        shutil.copy(ROOT / "data" / f, tpl / "data" / f)
    shutil.copy(base / "static.json", tpl / "fitting" / "static.json")
    shutil.copy(base / "gms.json", tpl / "fitting" / "gms.json")
    (tpl / "out").mkdir()
    (tpl / "out" / "notes.txt").write_text("the user's own file\n")
    t0 = time.perf_counter()
    r = run(argv, tpl)
    duration = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{name}: the undisturbed run failed ({r.returncode}): {r.stderr.strip()}")
    new = {o: digest(tpl / o) for o in outputs}
    missing = [o for o, h in new.items() if h is None]
    if missing:
        raise SystemExit(f"{name}: the undisturbed run did not write {missing}")
    # Mark the earlier set: one extra byte at the end of each file (still readable).
    for o in outputs:
        with open(tpl / o, "ab") as fh:
            fh.write(b"\n")
    old = {o: digest(tpl / o) for o in outputs}
    return tpl, duration, new, old


def default_sigint() -> None:
    """In the child: SIGINT as at a terminal (a shell's background job inherits it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def snapshot_inputs(folder: Path, inputs: list[str]) -> dict[str, str | None]:
    return {i: digest(folder / i) for i in inputs + ["out/notes.txt"]}


def leftovers(folder: Path) -> list[str]:
    """Temporary files or folders: hidden names (no output is hidden) or temporary-looking ones."""
    return [str(p.relative_to(folder)) for p in folder.rglob("*")
            if p.name.startswith(".") or any(t in p.name for t in TEMP_PATTERNS)]


@dataclasses.dataclass(frozen=True)
class Trial:
    """What one interrupted run left: exit code, each output's state, leftovers, changed inputs."""

    code: int
    kinds: tuple[str, ...]  # per output: new, old or torn
    leftovers: tuple[str, ...]
    modified: tuple[str, ...]
    stderr: str

    @property
    def state(self) -> str:
        kinds = set(self.kinds)
        return "new" if kinds == {"new"} else "old" if kinds == {"old"} else "mixed/torn"


def run_trial(name: str, template: Path, folder: Path, new: dict[str, str], old: dict[str, str], sig: int,
              delay: float, wait: Callable[[subprocess.Popen, float], None] | None = None) -> Trial:
    """Copy ``template`` to ``folder``, run ``name`` there, send ``sig`` after ``delay`` s, classify, clean up.

    ``wait(process, delay)``, when given, replaces the plain sleep (e.g. to count the delay
    from the end of the interpreter's start-up).
    """
    argv, outputs, inputs = COMMANDS[name]
    shutil.copytree(template, folder, symlinks=True)
    before = snapshot_inputs(folder, inputs)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "ident", *argv], cwd=folder, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         preexec_fn=default_sigint)
    if wait is None:
        time.sleep(delay)
    else:
        wait(p, delay)
    if p.poll() is None:
        p.send_signal(sig)
    _, err = p.communicate(timeout=600)
    kinds = []
    for o in outputs:
        h = digest(folder / o)
        kinds.append("new" if h == new[o] else "old" if h == old[o] else "torn")
    junk = leftovers(folder)
    changed = [i for i, h in snapshot_inputs(folder, inputs).items() if h != before[i]]
    shutil.rmtree(folder)
    return Trial(p.returncode, tuple(kinds), tuple(junk), tuple(changed), err)


def prepare_models(base: Path) -> None:
    """The shared inputs of the trials in ``base``: the records, a static and a GMS model file."""
    shutil.copytree(ROOT / "data", base / "data", ignore=shutil.ignore_patterns("emps", "tribometer"))
    r = run(["fit-static", "data/constant_velocity.csv", "--out", "static.json"], base)
    assert r.returncode == 0, r.stderr
    r = run(["fit-gms", "data/presliding.csv", "--static", "static.json", "--mass", "20", "--elements", "4",
             "--no-refine", "--no-compare", "--quiet", "--out", "gms.json"], base)
    assert r.returncode == 0, r.stderr


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--commands", nargs="+", default=list(COMMANDS), choices=list(COMMANDS))
    args = parser.parse_args()
    seed = args.seed if args.seed is not None else int(time.time()) % 100000
    print(f"kill test: {args.trials} trials over {', '.join(args.commands)}, seed {seed}", flush=True)
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="ident-kill-") as tmp:
        base = Path(tmp)
        prepare_models(base)
        templates = {}
        for name in args.commands:
            templates[name] = prepare(base, name)
            print(f"  {name}: undisturbed run {templates[name][1]:.1f} s", flush=True)
        codes: dict[str, collections.Counter] = {n: collections.Counter() for n in args.commands}
        mixed = torn = left = modified = 0
        states: dict[str, collections.Counter] = {n: collections.Counter() for n in args.commands}
        for trial in range(args.trials):
            name = rng.choice(args.commands)
            tpl, duration, new, old = templates[name]
            sig = rng.choice([signal.SIGTERM, signal.SIGINT])
            delay = rng.uniform(0.0, 1.1 * duration)
            folder = base / f"trial-{trial}"
            t = run_trial(name, tpl, folder, new, old, sig, delay)
            codes[name][t.code] += 1
            torn += "torn" in t.kinds
            mixed += "new" in t.kinds and "old" in t.kinds
            states[name][t.state] += 1
            left += bool(t.leftovers)
            modified += bool(t.modified)
            note = f" leftovers {t.leftovers}" if t.leftovers else ""
            note += f" modified {t.modified}" if t.modified else ""
            if t.code not in (0, 130, 143, -sig):
                # An exit the policy does not foresee: show what the command said.
                note += " | " + " / ".join(t.stderr.strip().splitlines()[-3:])
            print(f"{trial:3d} {name:<10} {signal.Signals(sig).name:<7} at {delay:6.2f} s -> exit {t.code:4d}, "
                  f"{t.state}{note}", flush=True)
        print()
        print(f"seed {seed}: {args.trials} trials; mixed sets {mixed}, torn files {torn}, trials with temporary "
              f"leftovers {left}, trials with a modified input or user file {modified}")
        for name in args.commands:
            print(f"  {name:<10} exit codes {dict(sorted(codes[name].items()))}, sets {dict(states[name])}")
    return 0 if mixed == torn == left == modified == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
