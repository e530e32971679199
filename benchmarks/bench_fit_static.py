"""Benchmark: time of ``ident fit-static`` on a 60k-sample record (not a timed test).

Run ``python benchmarks/bench_fit_static.py`` from the repository root. It generates a
constant-velocity record of about 60,000 samples (the default experiment with longer
plateaus), writes it as a contract CSV in a temporary folder and times

* the library fit alone (plateau route, Stribeck, with the Coulomb-viscous comparison),
* the whole command (CSV load, fit, model file, report),
* the inverse-dynamics route on the same record (``--estimate-mass --offset``),
* the EMPS benchmark fit (24,841 samples, IDIM-LS) when the data are available.

Each time is the median of ``--repeat`` runs (default 5), wall clock and CPU (process time;
the library rows only, the command rows run in process too), on the machine at hand, with the
load average. ``--record FILE`` times that record instead of the generated one (the demo's
``D/data/constant_velocity.csv`` after ``ident demo --out D``; the inverse-dynamics row is then
left out); ``--imports`` also times, each in a fresh interpreter, the imports a fit pays once
(``scipy.optimize``, ``pandas``, ``ident.fitting.static``, beyond ``numpy``), which the command
pays on every run and the demo once in all. Set ``OPENBLAS_NUM_THREADS=1`` for comparable
figures. Recorded results (2 cores, Python 3.11, numpy 2.4, scipy 1.17):

    record                                  samples   median [s]
    library fit_static, plateaus             59,995      0.083
    ident fit-static (CSV), plateaus         59,995      0.36
    ident fit-static --estimate-mass         59,995      3.1
    ident fit-static EMPS IDIM-LS            24,841      1.1

(the inverse-dynamics times include the Stribeck fit of the model comparison.)
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _median_time(fn, repeat: int) -> tuple[float, float]:
    """Median wall and CPU (process) seconds of ``repeat`` calls."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def _import_seconds(module: str) -> float:
    """Wall seconds of ``import numpy, module`` in a fresh interpreter, less ``import numpy``."""
    def run(code: str) -> float:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        return time.perf_counter() - t0
    return min(run(f"import numpy, {module}") for _ in range(3)) - min(run("import numpy") for _ in range(3))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--emps", default=None, help="folder with DATA_EMPS.mat (default: the repository's data/emps)")
    parser.add_argument("--record", default=None, help="time this constant-velocity record (CSV) instead")
    parser.add_argument("--imports", action="store_true", help="also time the imports in fresh interpreters")
    args = parser.parse_args(argv)
    print("load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    if args.imports:
        for module in ("scipy.optimize", "pandas", "ident.fitting.static"):
            print(f"import {module:<33} {_import_seconds(module):8.3f} s wall beyond numpy")

    import contextlib
    import io

    from ident.cli import main as ident
    from ident.data.generators import generate_constant_velocity
    from ident.data.loaders import load_record, write_csv
    from ident.fitting.static import fit_static

    d = load_record(args.record) if args.record else generate_constant_velocity(seed=0, hold_time=2.1).dataset
    fit_static(d)  # the first fit imports scipy.optimize: not timed
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(args.record) if args.record else write_csv(d, Path(tmp) / "cv60k.csv")
        out = str(Path(tmp) / "static.json")

        def cli(*extra: str) -> None:
            with contextlib.redirect_stdout(io.StringIO()):
                code = ident(["fit-static", str(csv), "--out", out, *extra])
            if code != 0:
                raise SystemExit(f"ident fit-static failed with exit code {code}")

        rows.append(("library fit_static, plateaus", d.n_samples, _median_time(lambda: fit_static(d), args.repeat)))
        rows.append(("ident fit-static (CSV), plateaus", d.n_samples, _median_time(cli, args.repeat)))
        if not args.record:
            rows.append(("ident fit-static --estimate-mass", d.n_samples,
                         _median_time(lambda: cli("--estimate-mass", "--offset"), args.repeat)))
        emps_dir = Path(args.emps) if args.emps else Path(__file__).resolve().parents[1] / "data" / "emps"
        emps = emps_dir if (emps_dir / "DATA_EMPS.mat").exists() else None
        if emps is not None and not args.record:
            def emps_fit() -> None:
                with contextlib.redirect_stdout(io.StringIO()):
                    code = ident(["fit-static", str(emps / "DATA_EMPS.mat"), "--column", "time=t", "--column",
                                  "position=qm", "--column", "force=vir", "--force-gain", "35.15065188",
                                  "--model", "coulomb-viscous", "--estimate-mass", "--offset", "--out", out])
                if code != 0:
                    raise SystemExit(f"EMPS fit failed with exit code {code}")

            rows.append(("ident fit-static EMPS IDIM-LS", 24841, _median_time(emps_fit, args.repeat)))
    print(f"{'record':<40}{'samples':>9}   median [s]   CPU [s]")
    for name, n, (seconds, cpu) in rows:
        print(f"{name:<40}{n:>9,}   {seconds:8.3f}   {cpu:8.3f}")
    print("load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
