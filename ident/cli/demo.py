"""``ident demo``: the whole pipeline on the default axis, ending in report.html."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    p = sub.add_parser(
        "demo",
        help="the whole pipeline on the default axis: generate, fit, validate, report.html",
        description="Generate the default records, fit the static map, the plant and the GMS, validate PID and SMC "
                    "variants on the circle test (on the fitted model and against the true plant), and write one "
                    "self-contained report.html. Every file of the run is written together at the end; only the "
                    "run's own files in --out are replaced.",
    )
    p.add_argument("--out", default="demo", metavar="DIR", help="output folder (default demo/)")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated records, >= 0 (default 0)")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="also write the circle test on the fitted model (DIR/validation/circle/overview.png) here "
                        "(png, svg or pdf by the file's ending)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the pipeline (one call), print the summary."""
    from ident.pipeline import run_demo

    result = run_demo(args.out, seed=args.seed, progress=lambda line: print(line, flush=True), background=True,
                      plot=args.plot)
    print(result.report())
    print(f"report -> {result.out_dir / 'report.html'} ({result.seconds:.1f} s in all, {len(result.files)} files)")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
