"""``ident demo``: the whole pipeline on the default axis, ending in report.html."""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import time
from pathlib import Path

from ident.report.html import Step

CONTROLLERS = ["pid", "smc", "smc-pseudo", "smc-pseudo+ff"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the command."""
    p = sub.add_parser(
        "demo",
        help="the whole pipeline on the default axis: generate, fit, validate, report.html",
        description="Generate the default records, fit the static map, the plant and the GMS, validate PID and SMC "
                    "variants on the circle test (on the fitted model and against the true plant), and write one "
                    "self-contained report.html.",
    )
    p.add_argument("--out", default="demo", metavar="DIR", help="output folder (default demo/)")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated records (default 0)")
    p.set_defaults(run=run)


class _Tee(io.TextIOBase):
    """Writes to the console and keeps a copy."""

    def __init__(self, console: io.TextIOBase) -> None:
        self.console, self.buffer_ = console, io.StringIO()

    def write(self, text: str) -> int:
        self.console.write(text)
        self.buffer_.write(text)
        return len(text)

    def flush(self) -> None:
        self.console.flush()


def _step(title: str, argv: list[str], steps: list[Step]) -> None:
    from ident.cli import main
    from ident.errors import FitError

    print(f"\n== {title}: ident {' '.join(argv)}", flush=True)
    tee = _Tee(sys.stdout)
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(tee):
        try:
            code = main(argv)
        except SystemExit as exc:  # a usage error inside a step
            code = exc.code if isinstance(exc.code, int) else 2
    steps.append(Step(title, "ident " + " ".join(argv), tee.buffer_.getvalue(), time.perf_counter() - t0))
    if code != 0:
        raise FitError(f"step '{title}' failed with exit code {code}; see the message above")


def run(args: argparse.Namespace) -> int:
    """Run the steps, then write the report."""
    from ident.fileio import atomic_write_text

    out = Path(args.out)
    data, fit, val, fig = out / "data", out / "fitting", out / "validation", out / "figures"
    fig.mkdir(parents=True, exist_ok=True)
    seed = str(args.seed)
    steps: list[Step] = []
    t0 = time.perf_counter()
    _step("Generate the identification records", ["generate", "all", "--out", str(data), "--seed", seed,
                                                  "--plot", str(fig / "records.png")], steps)
    _step("Static friction map (constant-velocity plateaus)",
          ["fit-static", str(data / "constant_velocity.csv"), "--model", "stribeck", "--out", str(fit / "static.json"),
           "--plot", str(fig / "static.png")], steps)
    _step("Plant mass and damping (FRF)", ["fit-plant", str(data / "frf.csv"), "--static", str(fit / "static.json"),
                                           "--out", str(fit / "plant.json"),
                                           "--plot", str(fig / "plant.png")], steps)
    _step("GMS from pre-sliding (virgin curve, knots, C)",
          ["fit-gms", str(data / "presliding.csv"), "--static", str(fit / "static.json"), "--out", str(fit / "gms.json"),
           "--validate-on", str(data / "presliding_heldout.csv"),
           "--plot", str(fig / "gms.png")], steps)
    common = ["--model", str(fit / "gms.json"), "--plant-params", str(fit / "plant.json"),
              "--controller", CONTROLLERS[0], "--compare", *CONTROLLERS[1:]]
    _step("Circle test on the fitted model", ["validate", *common, "--out", str(val / "circle"),
                                               "--plot", str(fig / "circle.png")], steps)
    _step("Circle test against the true plant (model mismatch)",
          ["validate", *common, "--plant-model", str(data / "presliding.truth.json"), "--out",
           str(val / "circle-mismatch"), "--plot", str(fig / "circle-mismatch.png")], steps)
    page = build_report(out, steps)
    atomic_write_text(out / "report.html", page)
    print(f"\nreport -> {out / 'report.html'} ({time.perf_counter() - t0:.1f} s in all)")
    return 0


def build_report(out: Path, steps: list[Step]) -> str:
    """The report page from the files the steps wrote."""
    from ident.report import html as report

    data, fit, val, fig = out / "data", out / "fitting", out / "validation", out / "figures"
    truth = report.read_json(data / "presliding.truth.json")
    intro = ("<p>The whole pipeline of friction-ident on the default illustrative axis (20 kg linear-motor table, "
             "Stribeck friction F_c 20 N, F_s 25 N, v_s 2 mm/s, a 4-element GMS with a 1-20 um pre-sliding range; "
             "not from a paper). Every record is simulated in closed loop with encoder quantisation and force noise; "
             "the fits see only what a drive would measure, and their results are compared with the truth.</p>")
    sections = [("Summary", summary(fit, val, truth)),
                ("Records", report.figure(fig / "records.png", "generated records: position and force"))]
    for name, title, plot in (("static.json", "Static friction map", "static.png"),
                              ("plant.json", "Plant", "plant.png"), ("gms.json", "GMS", "gms.png")):
        doc = report.read_json(fit / name)
        body = report.parameter_table(doc, truth) if doc else "<p class=warn>not produced</p>"
        warnings = (doc or {}).get("fit", {}).get("warnings") or []
        body += "".join(f"<p class=warn>warning: {w}</p>" for w in warnings)
        sections.append((title, body + report.figure(fig / plot, title)))
    for folder, title in (("circle", "Circle test on the fitted model"),
                          ("circle-mismatch", "Circle test against the true plant (designed on the fitted model)")):
        metrics = report.read_json(val / folder / "metrics.json") or {}
        baseline = next((k for k, m in metrics.items() if m.get("glitch_reduction_pct") == 0.0), None)
        sections.append((title, report.metrics_table(metrics, baseline)
                         + report.figure(fig / f"{folder}.png", title + ": contour with magnified radial error")))
    return report.render("friction-ident demo", intro, sections, steps)


def summary(fit: Path, val: Path, truth: dict | None) -> str:
    """The page's first lines: what was identified, how close to the truth, what the controllers did."""
    import html

    from ident.report.html import read_json

    items = []
    truth_values = {k: v["value"] for k, v in (truth or {}).get("parameters", {}).items()}
    shown = {"static.json": ("F_c", "F_s", "v_s", "delta", "sigma_2"), "plant.json": ("mass",),
             "gms.json": ("k", "W", "C")}
    for name, label in (("static.json", "static map"), ("plant.json", "plant"), ("gms.json", "GMS")):
        doc = read_json(fit / name)
        if not doc:
            continue
        errors = []
        for key, entry in doc["parameters"].items():
            if key not in shown[name]:
                continue
            t, v = truth_values.get(key), entry.get("value")
            if isinstance(t, (int, float)) and isinstance(v, (int, float)) and t:
                errors.append(f"{key} {100 * (v - t) / t:+.2f} %")
            elif isinstance(t, list) and isinstance(v, list) and len(t) == len(v) and key in ("k", "W"):
                worst = max(abs(a - b) / abs(b) for a, b in zip(v, t) if b)
                errors.append(f"{key} within {100 * worst:.2f} %")
        if errors:
            items.append(f"<li>{label}: error against the truth {html.escape(', '.join(errors))}</li>")
    for folder, title in (("circle", "on the fitted model"), ("circle-mismatch", "against the true plant")):
        metrics = read_json(val / folder / "metrics.json")
        if not metrics:
            continue
        parts = [f"{html.escape(label)} {m['glitch_mean'] * 1e6:.2f} um"
                 + ("" if not m.get("glitch_reduction_pct") else f" ({m['glitch_reduction_pct']:.0f} % less)")
                 for label, m in metrics.items()]
        items.append(f"<li>circle test {title}, glitch mean: {'; '.join(parts)}</li>")
    return "<ul>" + "".join(items) + "</ul>"
