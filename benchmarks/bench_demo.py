"""``ident demo`` end to end: wall and CPU seconds, the figures in child processes and in turn.

Usage: ``python benchmarks/bench_demo.py [--rounds N] [--out DIR]``. Each round runs
:func:`ident.pipeline.run_demo` twice, in a fresh process each (imports included): with the
figures and record CSVs made in child processes (the default) and with everything in one
process. It prints the wall time, the CPU seconds of the parent (the critical path when the
second core is free) and of the children, each step's wall time and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = """
import json, os, sys, time
w0, c0 = time.perf_counter(), time.process_time()
from ident.pipeline import run_demo
r = run_demo(sys.argv[1], background=sys.argv[2] == "1")
t = os.times()
print(json.dumps({"wall": time.perf_counter() - w0, "parent_cpu": time.process_time() - c0,
                  "children_cpu": t.children_user + t.children_system,
                  "steps": {s.title: s.seconds for s in r.steps}, "files": len(r.files)}))
"""


def run(out: str, background: bool) -> dict:
    """One demo in a fresh process; its timings."""
    done = subprocess.run([sys.executable, "-c", CHILD, out, "1" if background else "0"], check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    """Run the rounds and print one line per demo."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=2, help="rounds of both variants (default 2)")
    p.add_argument("--out", default=None, help="output folder (default: a temporary one)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or os.path.join(tmp, "demo")
        for round_ in range(1, args.rounds + 1):
            for background in (True, False):
                load = os.getloadavg()[0]
                r = run(out, background)
                steps = ", ".join(f"{k.split(' (')[0][:24]} {v:.2f}" for k, v in r["steps"].items())
                print(f"round {round_} {'children ' if background else 'in turn  '} wall {r['wall']:6.2f} s, "
                      f"CPU parent {r['parent_cpu']:6.2f} s children {r['children_cpu']:5.2f} s, {r['files']} files, "
                      f"load {load:.1f} -> {os.getloadavg()[0]:.1f}; steps [s]: {steps}", flush=True)


if __name__ == "__main__":
    main()
