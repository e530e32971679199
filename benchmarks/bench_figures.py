"""CPU cost of drawing and saving each figure of the demo (build + PNG at the demo's resolution).

Runs the demo once in this process (figures made in turn, ``background=False``) and keeps
every figure's build function, then times each build and its PNG ``repeat`` times (least
CPU and wall time kept). ``--png DIR`` writes the PNGs to look at.

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 python benchmarks/bench_figures.py [--repeat 3] [--png DIR]
    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 python benchmarks/bench_figures.py --children
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def demo_builds() -> tuple[dict[str, object], float]:
    """Every figure build of one demo run (name -> callable returning the figure), and the run's wall time [s]."""
    from ident import pipeline
    from ident.report import figures

    builds: dict[str, object] = {}
    submit = figures.BackgroundFiles.submit_figure

    def keep(self: figures.BackgroundFiles, name: str, build: object) -> None:
        builds[name] = build
        submit(self, name, build)  # type: ignore[arg-type]

    figures.BackgroundFiles.submit_figure = keep  # type: ignore[method-assign]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        pipeline.run_demo(Path(tmp) / "D", seed=0, background=False)
        demo = time.perf_counter() - t0
    figures.BackgroundFiles.submit_figure = submit  # type: ignore[method-assign]
    return builds, demo


def children() -> None:
    """One ``run_demo(background=True)``: wall time, CPU of this process and of the children it waited for."""
    import resource

    from ident import pipeline

    w0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        pipeline.run_demo(Path(tmp) / "D", seed=0, background=True)
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"wall {time.perf_counter() - w0:5.2f} s  parent user {me.ru_utime:5.2f} sys {me.ru_stime:4.2f} s  "
          f"children user {kids.ru_utime:5.2f} sys {kids.ru_stime:4.2f} s  load {os.getloadavg()[0]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--png", type=Path, default=None)
    parser.add_argument("--profile", default=None, help="print the cProfile of this figure's build and PNG")
    parser.add_argument("--children", action="store_true",
                        help="only run the demo (figures in child processes); print the parent and children CPU")
    args = parser.parse_args()
    if args.children:
        children()
        return

    from ident import pipeline
    from ident.report import figures

    builds, demo = demo_builds()
    print(f"load {os.getloadavg()[0]:.2f}; demo in process {demo:.2f} s (figures included)")
    total_cpu = 0.0
    for name, build in builds.items():
        if "/" in name and not name.endswith("overview.png"):
            continue
        best_cpu = best_wall = float("inf")
        for _ in range(args.repeat):
            c0, w0 = time.process_time(), time.perf_counter()
            fig = build()  # type: ignore[operator]
            png = figures.png_bytes(fig, pipeline.DPI)
            best_cpu = min(best_cpu, time.process_time() - c0)
            best_wall = min(best_wall, time.perf_counter() - w0)
        total_cpu += best_cpu
        print(f"{name:32s} cpu {best_cpu:6.3f} s  wall {best_wall:6.3f} s  {len(png) / 1e3:7.1f} kB")
        if name == args.profile:
            import cProfile
            import pstats

            profile = cProfile.Profile()
            profile.runcall(lambda b=build: figures.png_bytes(b(), pipeline.DPI))  # type: ignore[misc, operator]
            pstats.Stats(profile).sort_stats(os.environ.get("SORT", "cumulative")).print_stats(25)
        if args.png is not None:
            args.png.mkdir(parents=True, exist_ok=True)
            (args.png / (name.replace("/", "-"))).with_suffix(".png").write_bytes(png)
    print(f"{'sum':32s} cpu {total_cpu:6.3f} s   load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
